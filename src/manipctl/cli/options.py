"""The options the commands share and their checks: the scenario argument, ``--set``,
``--law``, ``-c/--controller``, ``--out``, ``--overwrite``, ``--format`` and ``--dpi`` (figure
formats, and how a summary is printed), each checked into a one-line ``ConfigError`` before
any work.

Layer: ``manipctl.cli`` (the top: nothing but the commands import it); imports click and
the core below it (``controllers``, ``style``, ``errors``). Used by the command modules
(``run``, ``compare``, ``study``, ``crosscheck``).
"""

from __future__ import annotations

from pathlib import Path

import click

from .. import controllers
from ..errors import ConfigError

scenario_argument = click.argument("scenario", default="paper", required=False)
set_option = click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
                          help="Override a scenario key, e.g. --set ppf.rho0=1.2 (repeatable).")


law_option = click.option(
    "--law", "laws", multiple=True, metavar="FILE.py[:NAME]",
    help="Load control laws from a Python file (repeatable; FILE.py:NAME picks one).")
controller_option = click.option(
    "--controller", "-c", "names", multiple=True, metavar="NAME[,NAME...]",
    help="Controller(s) to run (repeatable, or a comma list).")


overwrite_option = click.option("--overwrite", is_flag=True,
                                help="Replace what --out holds (once the new output is "
                                     "complete).")


def input_paths(scenario_arg, scenario=None, laws=()) -> list[Path]:
    """The files a command reads (its scenario file, the URDF of its arm, its law files):
    an output folder must not hold them if it is to be replaced."""
    paths = []
    if scenario_arg and Path(scenario_arg).exists():
        paths.append(Path(scenario_arg))
    urdf = getattr(getattr(scenario, "plant", None), "urdf", None)
    if urdf is not None and urdf.path:
        paths.append(Path(urdf.path))
    from ..controllers import plugins

    paths += [p for p in (plugins.origin_of(c) for c in laws) if p is not None]
    return paths


dpi_option = click.option("--dpi", default=None, type=str, metavar="N",
                          help="Resolution of raster figures (default 150).")


def figure_options(f):
    """--format and --dpi of the commands that draw."""
    f = dpi_option(f)
    f = click.option("--format", "formats", default="png", show_default=True,
                     metavar="png,pdf,svg", help="Figure formats (a comma list).")(f)
    return f


def figure_settings(formats, dpi, embed: bool = False) -> tuple[tuple[str, ...], float]:
    """The checked --format and --dpi (a one-line error before any work). With ``embed``
    (a report embeds the first format) png or svg comes first, png added if neither is
    asked for."""
    from .. import style

    chosen = list(style.formats(formats))
    if embed and chosen[0] == "pdf":
        web = [f for f in chosen if f != "pdf"]
        chosen = (web[:1] or ["png"]) + [f for f in chosen if f not in web[:1]]
    return tuple(dict.fromkeys(chosen)), style.dpi(150 if dpi is None else dpi)


def load_laws(specs) -> list:
    """Import and register the laws of every ``--law`` argument (before the scenario is
    loaded, so that its [controllers.NAME] tables and --set overrides reach them)."""
    out = []
    for spec in specs:
        for law in controllers.load_laws(spec):
            if law not in out:
                out.append(law)
    return out


def controller_names(values, laws=()) -> list[str]:
    """The names of ``-c``/``--controller`` (repeatable, or comma lists), each checked; a
    name given twice is an error."""
    names = [n.strip() for v in values for n in str(v).split(",")]
    if any(not n for n in names):
        raise ConfigError("--controller: empty name (expected NAME or NAME,NAME,...)")
    for n in names:
        controllers.get(n, "--controller")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ConfigError(f"--controller: {', '.join(twice)} given twice")
    return names


def out_option(help: str = "Output directory (default runs/<scenario>-<timestamp>/)."):
    """The ``--out`` folder option (``help``: what the command writes there)."""
    return click.option("--out", "out", type=click.Path(file_okay=False), default=None,
                        help=help)


#: how a summary can be printed (--format)
PRINT_FORMATS = ("table", "markdown", "csv", "json")

print_format_option = click.option(
    "--format", "print_as", default="table", show_default=True,
    metavar="|".join(PRINT_FORMATS),
    help="How to print the summary on stdout: a table that fits the terminal (a long layout "
         "where it would not), Markdown, CSV or JSON (messages go to stderr).")


def output_options(f):
    """--format and --dpi of a command that draws figures and prints a summary: --format
    takes the figure formats and the print format in one comma list (e.g. pdf,svg,json)."""
    f = dpi_option(f)
    f = click.option(
        "--format", "formats", default="png", show_default=True,
        metavar="png,pdf,svg,PRINT",
        help="Figure formats (png, pdf, svg) and how to print the summary (table, "
             "markdown, csv or json; default table), one comma list, e.g. pdf,json.")(f)
    return f


def print_format(value) -> str:
    """The checked print format of --format (a one-line error otherwise)."""
    chosen = str(value).strip().lower()
    if chosen not in PRINT_FORMATS:
        raise ConfigError(f"--format: {value!r}: expected one of {', '.join(PRINT_FORMATS)}")
    return chosen


def output_settings(formats, dpi) -> tuple[tuple[str, ...], float, str]:
    """The checked --format and --dpi of ``output_options``: (figure formats, dpi, print
    format); png and table where none of their kind is given."""
    from .. import style

    words = [w.strip().lower().lstrip(".") for w in str(formats).split(",") if w.strip()]
    bad = [w for w in words if w not in style.FORMATS and w not in PRINT_FORMATS]
    printed = [w for w in dict.fromkeys(words) if w in PRINT_FORMATS]
    if bad or not words:
        raise ConfigError(f"--format: {', '.join(map(repr, bad)) or 'nothing given'}: "
                          f"expected a comma list of figure formats ({', '.join(style.FORMATS)})"
                          f" and at most one of {', '.join(PRINT_FORMATS)}")
    if len(printed) > 1:
        raise ConfigError(f"--format: {', '.join(printed)}: give at most one of "
                          f"{', '.join(PRINT_FORMATS)}")
    figures, dpi = figure_settings(",".join(w for w in words if w in style.FORMATS) or "png",
                                   dpi)
    return figures, dpi, printed[0] if printed else "table"
