"""Progress on stderr: a count of items with an ETA (``progress``: a bar on a terminal,
plain lines in a log) and the announcement of an engine's first compilation
(``compile_status``: a bar that fills with the expected time, or a line before and after).

Layer: ``manipctl.cli`` (the top); imports rich and nothing of manipctl: ``compile_status``
is a plain function of what is being compiled (its ``title`` and estimate) returning
a context manager, handed to the simulation layer by ``cli/__init__.py``. Used by
the command modules.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time

from rich.console import Console
from rich.progress import BarColumn, ProgressColumn, TextColumn, TimeElapsedColumn
from rich.progress import Progress as Bar
from rich.table import Column
from rich.text import Text

#: set by ``manipctl --debug``: ``compile_status`` then prints what each part took
DEBUG = False
#: the seconds this process spent inside ``compile_status`` (a count's elapsed time and
#: ETA leave them out: compiling is not stepping)
_compiling = {"seconds": 0.0}
_compiling_lock = threading.Lock()


def compile_seconds() -> float:
    """The seconds this process has spent compiling so far (``compile_status``)."""
    with _compiling_lock:
        return _compiling["seconds"]


@contextlib.contextmanager
def compile_status(job):
    """Around a call that compiles (``job``: the engine's ``Compilation``, its ``title``,
    ``seconds`` and ``estimate_text()``): on a terminal a bar that fills with the expected
    time, elsewhere one line before and one after (for logs and CI). With ``DEBUG`` the
    line after gives each part's time."""
    estimate = job.seconds
    what = (f"compiling {job.title} (once, {job.estimate_text()}; later runs load it from "
            "the cache)")
    err = Console(stderr=True, highlight=False)
    start = time.perf_counter()

    def done_line():
        line = f"compiled {job.title} in {time.perf_counter() - start:.1f} s"
        return line + (f" ({job.times_text()})" if DEBUG and job.times_text() else "")

    try:
        if not err.is_terminal:
            print(f"manipctl: {what}", file=sys.stderr, flush=True)
            yield
            print(f"manipctl: {done_line()}", file=sys.stderr, flush=True)
            return
        yield from _compile_bar(err, what, estimate, start)
        err.print(done_line(), markup=False)            # a terminal: wrapped at spaces
    finally:
        with _compiling_lock:
            _compiling["seconds"] += time.perf_counter() - start


def _compile_bar(err, what, estimate, start):
    """The bar of ``compile_status`` on a terminal (a generator: yields once)."""
    # the sentence on a line of its own (in a bar's text column a narrow terminal cut it)
    err.print(what, markup=False)                   # wrapped at spaces, never mid-word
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
        self._compiled_before = compile_seconds()

    @property
    def compiling(self) -> float:
        """The seconds spent compiling since the count began."""
        return compile_seconds() - self._compiled_before

    @property
    def elapsed(self) -> float:
        """The seconds since the count began, but those spent compiling."""
        return time.perf_counter() - self._start - self.compiling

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
            if self.compiling >= 0.05:
                tail += f" (and {self.compiling:.1f} s compiling before)"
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


#: the bar's width on a wide terminal (narrower ones get a shorter bar, down to 10), and
#: the narrowest a description is cut to
BAR_WIDTH = 24
MIN_DESCRIPTION = 10


def bar_width(width: int) -> int:
    """The bar's width on a terminal ``width`` columns wide: what the texts leave of 24."""
    return max(10, min(BAR_WIDTH, width - 66))


def fit_texts(width: int, fixed: int, description: str, phase: str, note: str):
    """The description, phase and note of a bar line ``width`` columns wide, of which
    ``fixed`` go to the count, the clock, the ETA, the bar (when no phase is shown) and the
    spaces between: the texts shortened (ending in "…") so that the line fits, the
    description kept whole up to two thirds of the room (at least MIN_DESCRIPTION
    columns), the note (then the phase) cut first. The count, the clock and the ETA are
    never cut."""
    room = max(0, width - fixed)
    # the description first (what is counted: a steadier text than the note), up to two
    # thirds of the room
    keep = min(len(description),
               max(MIN_DESCRIPTION, 2 * room // 3, room - len(phase) - len(note)))
    description = _shorten(description, keep)
    room -= len(description)
    phase = _shorten(phase, max(0, room))
    note = _shorten(note, max(0, room - len(phase)))
    return description, phase, note


def _shorten(text: str, width: int) -> str:
    if len(text) <= width:
        return text
    return "" if width <= 0 else text[:width - 1].rstrip() + "…"


class _Line(ProgressColumn):
    """One of the bar line's texts (``part``: "description", "phase" or "note"), shortened
    by ``fit_texts`` to the console's width, so that rich never squeezes the count, the
    clock or the ETA (at 80 columns it cut them to "12…" and "ET…")."""

    def __init__(self, console: Console, part: str):
        super().__init__(table_column=Column(no_wrap=True))
        self.console, self.part = console, part

    def render(self, task):
        f = task.fields
        phase = f.get("phase") or ""
        # the count, elapsed H:MM:SS, the ETA, the bar unless a phase stands in its place,
        # and a space between each of the six columns
        fixed = (len(f.get("info") or "") + 7 + len(f.get("eta") or "")
                 + (0 if phase else bar_width(self.console.width)) + 5)
        texts = fit_texts(self.console.width - 1, fixed, task.description, phase,
                          f.get("note") or "")
        return Text(dict(zip(("description", "phase", "note"), texts, strict=True))[self.part])


class _BarOrPhase(ProgressColumn):
    """The bar; while nothing is done yet, in its place the note of what happens meanwhile
    (the bar is empty then, and a long note and the bar would not fit 80 columns)."""

    def __init__(self, console: Console):
        super().__init__(table_column=Column(no_wrap=True))
        self.bar = BarColumn(bar_width=bar_width(console.width))
        self.phase = _Line(console, "phase")

    def render(self, task):
        return self.phase.render(task) if task.fields.get("phase") else self.bar.render(task)


def count_bar(console: Console, **kwargs) -> Bar:
    """The bar of a count on ``console``: description, bar (or the phase), n/m, elapsed
    time, ETA and the note, fitted to the console's width (``fit_texts``)."""
    fixed = Column(no_wrap=True)
    return Bar(_Line(console, "description"), _BarOrPhase(console),
               TextColumn("{task.fields[info]}", table_column=fixed),
               TimeElapsedColumn(table_column=fixed),
               TextColumn("{task.fields[eta]}", table_column=fixed), _Line(console, "note"),
               console=console, transient=True, **kwargs)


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
        shown = count_bar(err)
    p = Progress(total, description, unit, lines, bar=shown,
                 quiet=err.is_terminal and not bar)
    try:
        yield p
    finally:
        if shown is not None and shown.live.is_started:  # (stop prints a line if never started)
            shown.stop()
    p.close()
