"""Options and printing shared by the commands."""

from __future__ import annotations

import contextlib
import csv
import io as _io
import json
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import click
from rich.cells import cell_len
from rich.console import Console, Group
from rich.progress import BarColumn, ProgressColumn, TextColumn, TimeElapsedColumn
from rich.progress import Progress as Bar
from rich.table import Table
from rich.text import Text

from .. import controllers, io
from ..errors import ConfigError

console = Console(stderr=False, highlight=False)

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


# ---------------------------------------------------------------------- printing
# What a command prints: its result (a summary table, in the format of --format) on
# stdout, and everything else -- progress, notes, "wrote DIR" -- on stderr, so that
# `manipctl run --format json > metrics.json` keeps only the JSON.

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


#: messages (progress, notes, where output went): stderr
messages = Console(stderr=True, highlight=False)


def say(text: str, style: str | None = None) -> None:
    """A message on stderr, one line however long (no markup: names and paths print as
    they are)."""
    messages.print(text, style=style, markup=False, soft_wrap=True)


def fmt(value, digits=4) -> str:
    """A value as a table shows it: numbers to ``digits`` significant digits, lists
    comma-separated, None as '-'."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, list | tuple):
        return ", ".join(fmt(v, digits) for v in value)
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


@dataclass(frozen=True)
class Column:
    """A column of a printed summary: its header and its cell, the record's value at the
    key ``cell`` or ``cell(record)``, shown as it is if text, else through ``fmt``.
    ``key`` columns name a record: the heading of its block in the long layout, and the
    column headers of a transposed table; they align left, others by ``align``."""

    header: str
    cell: str | Callable[[dict], object]
    key: bool = False
    align: str = "right"

    @property
    def left(self) -> bool:
        return self.key or self.align == "left"

    def render(self, record: dict) -> str:
        value = record.get(self.cell) if isinstance(self.cell, str) else self.cell(record)
        return value if isinstance(value, str) else fmt(value)


def show(records: list[dict], columns: list[Column], *, print_as: str = "table",
         title: str = "", transpose: bool = False, long: bool = False,
         width: int | None = None) -> None:
    """Print a summary on stdout: ``records`` (dicts of plain values) through ``columns``.

    ``print_as`` (see --format): "table" -- a table as wide as the terminal (``width``, else
    the console's: $COLUMNS, 80 in a pipe); names and numbers are never cut: headers, then
    cells wrap at spaces, and where even that does not fit (or with ``long``), each record
    is a block of "header value" lines; ``transpose``: one column per record (the run's
    metrics). "markdown": a pipe table (the title goes to stderr). "csv", "json": the
    records themselves, complete and at full precision (nested values flattened for CSV
    as "a.b" and "a_1", "a_2"), and nothing else on stdout."""
    if print_as == "json":
        click.echo(json.dumps(io.clean_json(records), indent=2, allow_nan=False,
                              default=_plain))
        return
    if print_as == "csv":
        click.echo(_csv(records), nl=False)
        return
    keys = [c for c in columns if c.key]
    if transpose:
        headers = [" ".join(k.header for k in keys),                # what the heads are
                   *(" ".join(k.render(r) for k in keys) for r in records)]
        rows = [[c.header, *(c.render(r) for r in records)] for c in columns if not c.key]
        left = [True] + [False] * len(records)
    else:
        headers = [c.header for c in columns]
        rows = [[c.render(r) for c in columns] for r in records]
        left = [c.left for c in columns]
    if print_as == "markdown":
        if title:
            say(title)
        click.echo(_markdown(headers, rows, left))
        return
    out = Console(highlight=False, width=width)       # made now: $COLUMNS as it is now
    table = None if long else _fitted(headers, rows, left, title, out.width)
    with out.capture() as captured:
        out.print(table if table is not None else _long(records, columns, title))
    # rich pads every line to its column's width: the spaces at the ends go
    click.echo("\n".join(line.rstrip() for line in captured.get().splitlines()))


def _plain(value):
    """JSON for numpy scalars (json.dumps's default)."""
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _csv(records: list[dict]) -> str:
    from ..studies.store import flatten

    flat = []
    for r in records:
        row: dict = {}
        flatten("", r, row)
        flat.append(row)
    names = list(dict.fromkeys(k for row in flat for k in row))
    buf = _io.StringIO()
    writer = csv.DictWriter(buf, names, lineterminator="\n")
    writer.writeheader()
    writer.writerows(flat)
    return buf.getvalue()


def _markdown(headers, rows, left) -> str:
    def cells(items):
        return "| " + " | ".join(str(x).replace("|", r"\|") for x in items) + " |"

    rule = ["---" if is_left else "---:" for is_left in left]
    return "\n".join([cells(headers), "|" + "|".join(rule) + "|", *map(cells, rows)])


def _longest_word(text: str) -> int:
    return max((cell_len(w) for w in text.split()), default=0)


def _lines(text: str, width: int) -> int:
    """How many lines ``text`` takes wrapped at spaces to ``width`` (no word is wider)."""
    lines, used = 1, 0
    for word in text.split():
        size = cell_len(word)
        if used and used + 1 + size > width:
            lines, used = lines + 1, size
        else:
            used += size + (1 if used else 0)
    return lines


def _fitted(headers, rows, left, title, width) -> Table | None:
    """The table within ``width`` columns, or None where that would cut a word. Widths:
    the first plan that fits of (nothing wraps), (headers wrap at spaces), (cells wrap
    too); the room left goes, a column at a time, to the one whose cells take the most
    lines (then whose header does)."""
    n = len(headers)
    room = width - (3 * n + 1)                 # a space either side and a rule per column
    cells = [[r[c] for r in rows] for c in range(n)]
    full = [max(cell_len(x) for x in [headers[c], *cells[c]]) for c in range(n)]
    plans = (full,
             [max([_longest_word(headers[c]), *map(cell_len, cells[c])]) for c in range(n)],
             [max([1, *map(_longest_word, [headers[c], *cells[c]])]) for c in range(n)])
    widths = next((list(p) for p in plans if sum(p) <= room), None)
    if widths is None:
        return None

    def height(c):
        return (max(_lines(x, widths[c]) for x in cells[c]) if rows else 1,
                _lines(headers[c], widths[c]))

    for _ in range(room - sum(widths)):
        growing = [c for c in range(n) if widths[c] < full[c]]
        if not growing:
            break
        widths[max(growing, key=height)] += 1
    table = Table(title=Text(title) if title else None)     # Text: no markup in names
    for c in range(n):
        table.add_column(Text(headers[c]), width=widths[c], overflow="fold",
                         justify="left" if left[c] else "right")
    for r in rows:
        table.add_row(*map(Text, r))
    return table


def _long(records, columns, title) -> Group:
    """Each record a block: its key cells as a heading, then a "header value" line per
    other column with a value (values wrap at spaces; a word longer than the line folds,
    never cut)."""
    keys = [c for c in columns if c.key]
    parts = [Text(title, style="bold")] if title else []
    for r in records:
        heading = (keys[0].render(r) if len(keys) == 1 else
                   ", ".join(f"{k.header} = {k.render(r)}" for k in keys))
        grid = Table.grid(padding=(0, 2))
        grid.add_column(overflow="fold")
        grid.add_column(overflow="fold")
        for c in columns:
            if not c.key and (text := c.render(r)):         # an empty cell has no line
                grid.add_row(Text("  " + c.header), Text(text))
        parts += [Text(heading, style="bold"), grid, Text("")]
    return Group(*parts[:-1] if records else parts)


@contextlib.contextmanager
def compile_status(eng):
    """Around a call that compiles an engine: on a terminal a bar that fills with the
    expected time, elsewhere one line before and one after (for logs and CI)."""
    estimate = eng.compile_estimate()
    what = (f"compiling the closed loop for {eng.title} (once, about {estimate:.0f} s; "
            "later runs load it from the cache)")
    err = Console(stderr=True, highlight=False)
    start = time.perf_counter()
    if not err.is_terminal:
        print(f"manipctl: {what}", file=sys.stderr, flush=True)
        yield
        print(f"manipctl: compiled in {time.perf_counter() - start:.0f} s", file=sys.stderr,
              flush=True)
        return
    # the sentence on a line of its own (in a bar's text column a narrow terminal cut it)
    err.print(what, markup=False, soft_wrap=True)
    done = threading.Event()
    with Bar(TextColumn("compiling"), BarColumn(), TimeElapsedColumn(),
             TextColumn(f"of about {_clock(estimate)}"), console=err, transient=True) as bar:
        task = bar.add_task("compile", total=estimate)

        def tick():
            while not done.wait(0.5):
                bar.update(task, completed=min(time.perf_counter() - start, 0.99 * estimate))

        ticker = threading.Thread(target=tick, daemon=True)
        ticker.start()
        try:
            yield
        finally:
            done.set()
            ticker.join()
    err.print(f"compiled the closed loop for {eng.title} in "
              f"{time.perf_counter() - start:.0f} s")


# ---------------------------------------------------------------------- progress
#: in a log (stderr not a terminal) a count prints a line each time another 1/PLAIN_LINES
#: of its total is done (at most about PLAIN_LINES lines: 20 for a 1000-run study, not
#: 1000; every item of a count below PLAIN_LINES) and one at the end
PLAIN_LINES = 20


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


class Progress:
    """n of m items done, with an ETA (made by ``progress``): ``update(done)`` with the
    count done so far, the first call with what was done before (0, or the runs a resumed
    study already has); ``update(done, total)`` is the shape of a study's progress
    callback. ``note(text)``: what happens now ("starting workers", the item being
    computed; "" clears it)."""

    def __init__(self, total: int | None, description: str, unit: str, lines: int | None,
                 bar=None, quiet: bool = False):
        self.total, self.description, self.unit = total, description, unit
        self.done: int | None = None      # None until the first update
        self.text = ""
        self._bar, self._task, self._quiet = bar, None, quiet
        self._lines = lines
        self._printed = 0                 # the count of the last plain line
        self._first: tuple[float, int] | None = None  # (when, count) at the first item done
        self._start = time.perf_counter()

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self._start

    def eta(self) -> float | None:
        """Seconds left at the rate of the items finished after the first one, so that the
        time before it (starting workers, loading compiled code) does not count."""
        if self._first is None or not self.total or self.done <= self._first[1]:
            return None
        when, count = self._first
        return (time.perf_counter() - when) / (self.done - count) * (self.total - self.done)

    def update(self, done: int, total: int | None = None) -> None:
        if total is not None:
            self.total = total
        if self._first is None and self.done is not None and done > self.done:
            self._first = (time.perf_counter(), done)
        resumed = self.done is None and done > 0
        self.done = done
        if self._bar is not None:
            self._show()
        elif not self._quiet and self._lines and self.total and done != self._printed and (
                resumed or done == self.total or
                done >= self._printed + -(-self.total // self._lines)):
            self._line()

    def note(self, text: str) -> None:
        """What happens now: beside the bar; in a log a line of its own while nothing is
        counted yet (so a slow start is never silent), later part of the count lines."""
        self.text = text
        if self._bar is not None:
            self._show()
        elif text and not self.done and not self._quiet:
            print(f"manipctl: {self.description}: {text}", file=sys.stderr, flush=True)

    def close(self) -> None:
        """In a log, the last line where the count lines did not end at it (a run that
        stopped early; ``lines=None``)."""
        if self._bar is None and not self._quiet and self._printed != self.done:
            self._line()

    def _counted(self) -> str:
        done = self.done or 0
        return f"{done}/{self.total} {self.unit}" if self.total else f"{done} {self.unit}"

    def _line(self) -> None:
        if self._lines and self.total and self.done != self.total:
            eta = self.eta()
            tail = (f" ({self.done / self.total:.0%}), {_clock(self.elapsed)} elapsed"
                    + (f", ETA {_clock(eta)}" if eta is not None else ""))
            note = f" [{self.text}]" if self.text else ""
        else:                                # the last line: the note is over
            tail, note = f" in {self.elapsed:.1f} s", ""
        counted = "done" if self.done is None else self._counted()
        print(f"manipctl: {self.description}: {counted}{tail}{note}",
              file=sys.stderr, flush=True)
        self._printed = self.done

    def _show(self) -> None:
        eta = self.eta()
        waiting = self._first is None                 # nothing done yet in this call
        if self._task is None:
            self._bar.start()
            self._task = self._bar.add_task(self.description, total=self.total, info="",
                                            eta="", note="", phase="")
        self._bar.update(self._task, completed=self.done or 0, total=self.total,
                         info=self._counted(), eta="" if eta is None else f"ETA {_clock(eta)}",
                         phase=self.text if waiting else "",
                         note="" if waiting else self.text)


class _BarOrPhase(ProgressColumn):
    """The bar; while nothing is done yet, in its place the note of what happens meanwhile
    (the bar is empty then, and a long note and the bar would not fit 80 columns)."""

    def __init__(self):
        super().__init__()
        self.bar = BarColumn(bar_width=24)

    def render(self, task):
        phase = task.fields.get("phase")
        return Text(phase) if phase else self.bar.render(task)


@contextlib.contextmanager
def progress(total: int | None, description: str, *, unit: str = "runs",
             lines: int | None = PLAIN_LINES, bar: bool = True):
    """Yield a ``Progress`` that shows a count of ``total`` items (None: unknown) on stderr.

    On a terminal, a bar: description, bar, n/m, elapsed time, ETA and the note (until an
    item is done, the note in the bar's place); drawn from the first update or note (not
    before: a compilation announced before it has its own bar) and gone at the end. With
    ``bar=False``, nothing on a terminal (a short run).
    Elsewhere (a log, CI) plain lines: a note while nothing is counted yet, the count
    (with percentage, elapsed time and ETA) each time another 1/``lines`` of the total is
    done (every item where there are fewer than ``lines``), and a last line
    "n/m unit in T s" when the count is complete or, if it stopped short, when the block
    ends (``lines=None``: that line only). Nothing more after an exception."""
    err = Console(stderr=True, highlight=False)
    shown = None
    if err.is_terminal and bar:
        shown = Bar(TextColumn("{task.description}"), _BarOrPhase(),
                    TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                    TextColumn("{task.fields[eta]}"), TextColumn("{task.fields[note]}"),
                    console=err, transient=True)
    p = Progress(total, description, unit, lines, bar=shown,
                 quiet=err.is_terminal and not bar)
    try:
        yield p
    finally:
        if shown is not None and shown.live.is_started:  # (stop prints a line if never started)
            shown.stop()
    p.close()


