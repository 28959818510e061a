"""What a command prints: its result, a summary of records through ``Column``s (``show``:
a table that fits the terminal, a long layout where it would not, Markdown, CSV or JSON), on
stdout; and everything else -- progress, notes, "wrote DIR" -- on stderr (``say``), so that
`manipctl run --format json > metrics.json` keeps only the JSON.

Layer: ``manipctl.cli`` (the top); imports click, rich and the foundation's
``records`` (the CSV and JSON of a list of records). Used by the command modules.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import click
from rich.cells import cell_len
from rich.console import Console, Group
from rich.table import Table
from rich.text import Text

from ..records import to_csv, to_json

#: the command's result (a summary, a table of controllers): stdout
console = Console(stderr=False, highlight=False)

#: messages (progress, notes, where output went): stderr
messages = Console(stderr=True, highlight=False)


def say(text: str, style: str | None = None) -> None:
    """A message on stderr (no markup: names and paths print as they are): one line
    however long in a log or a pipe; on a terminal wrapped at spaces to its width, so that
    no word is cut in two at its edge."""
    messages.print(text, style=style, markup=False, soft_wrap=not messages.is_terminal)


def error(text: str) -> None:
    """``text`` (one line: "error: ...") on stderr: in a log or a pipe as it is; on a
    terminal wrapped at spaces to its width, the lines after the first indented, so that
    no word is cut in two at the terminal's edge."""
    if messages.is_terminal and len(text) > messages.width:
        text = wrapped(text, messages.width)
    click.echo(text, err=True)


def wrapped(text: str, width: int) -> str:
    """``text`` wrapped at spaces to ``width`` columns, the lines after the first indented
    by two (a word longer than a line stays whole on its own)."""
    import textwrap

    return "\n".join(textwrap.wrap(text, width=max(20, width), subsequent_indent="  ",
                                    break_long_words=False, break_on_hyphens=False))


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
        click.echo(to_json(records))
        return
    if print_as == "csv":
        click.echo(to_csv(records), nl=False)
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


def _markdown(headers, rows, left) -> str:
    def cells(items):
        return "| " + " | ".join(str(x).replace("|", r"\|") for x in items) + " |"

    rule = ["---" if is_left else "---:" for is_left in left]
    return "\n".join([cells(headers), "|" + "|".join(rule) + "|", *map(cells, rows)])


def _header_words(text: str) -> list[str]:
    """A header's words: a unit in parentheses is one ("(N m)" never breaks in two); the
    words joined by single spaces are the header (nothing is lost)."""
    words: list[str] = []
    depth = 0
    for word in text.split():
        if depth > 0:
            words[-1] += " " + word
        else:
            words.append(word)
        depth = max(0, depth + word.count("(") - word.count(")"))
    return words


def _longest_word(text: str, header: bool = False) -> int:
    words = _header_words(text) if header else text.split()
    return max((cell_len(w) for w in words), default=0)


def _wrapped(text: str, width: int, header: bool = False) -> list[str]:
    """``text`` wrapped at spaces to ``width`` (no word is wider), a header's units whole."""
    lines: list[str] = []
    for word in _header_words(text) if header else text.split():
        if lines and cell_len(lines[-1]) + 1 + cell_len(word) <= width:
            lines[-1] += " " + word
        else:
            lines.append(word)
    return lines or [""]


def _lines(text: str, width: int, header: bool = False) -> int:
    """How many lines ``text`` takes wrapped at spaces to ``width`` (no word is wider)."""
    return len(_wrapped(text, width, header))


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
             [max([_longest_word(headers[c], True), *map(cell_len, cells[c])])
              for c in range(n)],
             [max([1, _longest_word(headers[c], True), *map(_longest_word, cells[c])])
              for c in range(n)])
    widths = next((list(p) for p in plans if sum(p) <= room), None)
    if widths is None:
        return None

    def height(c):
        return (max(_lines(x, widths[c]) for x in cells[c]) if rows else 1,
                _lines(headers[c], widths[c], True))

    for _ in range(room - sum(widths)):
        growing = [c for c in range(n) if widths[c] < full[c]]
        if not growing:
            break
        widths[max(growing, key=height)] += 1
    table = Table(title=Text(title) if title else None)     # Text: no markup in names
    for c in range(n):
        # the header wrapped here (its units whole), so that rich has nothing to break
        table.add_column(Text("\n".join(_wrapped(headers[c], widths[c], True))),
                         width=widths[c], overflow="fold",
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
