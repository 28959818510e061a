"""``manipctl export LAW --scenario S --out DIR``: a compiled law as a C library.

Layer: ``manipctl.cli`` (a command module); imports ``export``, ``scenario``, ``output`` and
``controllers`` below. Used by ``cli/__init__.py`` only.
"""

from __future__ import annotations

import click

from .. import controllers
from ..errors import ConfigError
from ..output import prepare_output
from ..scenario import load
from .options import input_paths, load_laws, overwrite_option, set_option
from .progress import compile_status
from .tables import say


def _law(spec: str):
    """The law of LAW: FILE.py[:NAME] (the file's one law, or the one named), or the
    name of a registered law (a built-in)."""
    if spec.endswith(".py") or ".py:" in spec:
        try:
            laws = load_laws([spec])
        except ConfigError as err:          # named as LAW here, not as --law
            raise ConfigError(str(err).removeprefix("--law ")) from None
        if len(laws) > 1:
            raise ConfigError(f"{spec}: the file defines {len(laws)} laws "
                              f"({', '.join(c.name for c in laws)}): pick one with FILE.py:NAME")
        return laws[0], spec
    return controllers.get(spec, "LAW"), ""


@click.command("export")
@click.argument("law", metavar="FILE.py[:NAME]")
@click.option("--scenario", "scenario", default="paper", show_default=True,
              help="The scenario whose gains, nominal model, reference and funnel are baked "
                   "in (a shipped name or a TOML file).")
@click.option("--out", "out", type=click.Path(file_okay=False), required=True,
              help="The folder to write (absent or empty): lib<prefix>.so, <prefix>.h, "
                   "export.json.")
@click.option("--rate-hz", "rate_hz", type=float, default=None,
              help="The call rate (default: the scenario's control.rate_hz).")
@set_option
@overwrite_option
def export_command(law, scenario, out, rate_hz, overrides, overwrite):
    """Write the compiled law of FILE.py (or a built-in law's name) on a scenario as a
    shared library with a plain C interface: the same compiled code as manipctl.policy,
    for a C or C++ host (libfranka, ros2_control; docs/export.md)."""
    from ..export import compiler, export_law, refuse_python_law

    compiler()                                  # no C compiler: one line, before any work
    picked, origin = _law(law)
    refuse_python_law(picked, origin)
    sc = load(scenario, (*overrides, f'control.controller="{picked.name}"'))
    directory = prepare_output(out, out, overwrite=overwrite,
                               inputs=input_paths(scenario, sc, [picked]))
    if rate_hz is not None and not rate_hz > 0:
        raise ConfigError(f"--rate-hz: must be a positive number (got {rate_hz:g})")
    done = export_law(sc, picked.name, out=directory, rate_hz=rate_hz, origin=origin,
                      on_compile=compile_status, overwrite=overwrite)
    say(f"wrote {done.library.name} and {done.header.name} ({done.prefix}_create, _step, "
        f"...) in {done.directory}")


COMMANDS = (export_command,)
