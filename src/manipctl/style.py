"""One look for every figure manipctl draws: the matplotlib style, one colour and one line
pattern (dashes and a marker) per controller, the same in every figure and the report, so
that ten laws stay apart in grey scale too; the light grey of the laws ``--highlight`` does
not name; and the formats a figure is written in.

Figures are sized for print: at their own size (6.4 in wide for one panel column, the text
width of a one-column page) the text is 8-9 pt, so they print readably without scaling and
stay readable scaled to a two-column page's 7 in.

Layer: foundation; imports only ``errors``, and matplotlib inside its functions. Used by
``io``, ``figures``, ``figures_arm``, ``studies.plots``, the paper's plots and the options of
the command line.
"""

from __future__ import annotations

import hashlib

from .errors import ConfigError

#: matplotlib rcParams of every manipctl figure (``style()`` applies them)
RC = {
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "legend.fontsize": 8,
    "figure.titlesize": 10,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "lines.linewidth": 1.1,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.frameon": False,
}
#: rcParams read when a figure is saved (``io.write_figure`` applies them)
SAVE_RC = {
    "pdf.fonttype": 42,          # TrueType in PDF: text a journal's checker can read
    "svg.hashsalt": "manipctl",  # reproducible SVG ids (text is drawn as paths: portable)
}

#: the colour of each registered controller: Okabe-Ito's colour-blind-safe set first, the
#: letter's law and its guarded variant in two blues; black is kept for the reference
CONTROLLER_COLOURS = {
    "ftnhc-ppc": "#0072B2",
    "ftnhc-ppc-guarded": "#56B4E9",
    "ftnhc": "#009E73",
    "hinf-chen1994": "#E69F00",
    "ntsm-feng2002": "#D55E00",
    "atntsm": "#CC79A7",
    "fast-tsm-yu2005": "#8C564B",
    "nftsm-yang2011": "#393B79",
    "ppc-br2014": "#9467BD",
    "ctc": "#7F7F00",
}
#: for any other name (a user's law), picked by a stable hash of the name
_SPARE = ("#1F77B4", "#FF7F0E", "#2CA02C", "#D62728", "#17BECF", "#BCBD22", "#E377C2",
          "#393B79", "#637939", "#843C39")
#: the line pattern of each registered controller, (dashes, marker): with the colour it
#: tells ten laws apart in grey scale too (a print, a colour-blind reader). Dashes are
#: matplotlib's (offset, (on, off, ...)) in line widths; plain "--" is kept for q_d.
CONTROLLER_PATTERNS = {
    "ftnhc-ppc": ("-", None),                  # the letter's law: solid, no marker
    "ftnhc-ppc-guarded": ((0, (6, 2)), "o"),
    "ftnhc": ((0, (1, 1.5)), "s"),
    "hinf-chen1994": ((0, (5, 1.5, 1, 1.5)), "^"),
    "ntsm-feng2002": ("-", "v"),
    "atntsm": ((0, (3, 1.5)), "D"),
    "fast-tsm-yu2005": ((0, (8, 2, 1, 2, 1, 2)), "P"),
    "nftsm-yang2011": ((0, (1, 1.5)), "X"),
    "ppc-br2014": ((0, (5, 1.5, 1, 1.5)), "*"),
    "ctc": ((0, (10, 3)), "<"),
}
_SPARE_PATTERNS = (((0, (4, 1.5, 1, 1.5, 1, 1.5)), ">"), ((0, (2, 2)), "p"),
                   ((0, (7, 1.5)), "d"), ("-", "8"), ((0, (1, 1)), "|"))
#: how many markers a line carries (spaced along it, each law starting at its own offset)
MARKERS_PER_LINE = 9
#: what ``--highlight`` draws the other laws in: light grey, thin, behind
DIMMED = "0.78"
REFERENCE = "black"          # q_d
FUNNEL = "0.45"              # the +-rho boundary, over a light band
FUNNEL_FILL = "0.88"

FORMATS = ("png", "pdf", "svg")
DEFAULT_FORMATS = ("png",)
DEFAULT_DPI = 150


def _pick(controller: str, choices):
    digest = hashlib.sha1(controller.encode()).digest()      # not hash(): salted per process
    return choices[digest[0] % len(choices)]


def colour(controller: str) -> str:
    """The colour of ``controller``, identical in every figure and every process."""
    return CONTROLLER_COLOURS.get(controller) or _pick(controller, _SPARE)


def pattern(controller: str) -> tuple:
    """The (dashes, marker) of ``controller``, identical in every figure and every process
    (a user's law: picked by a stable hash of its name, like its colour)."""
    return CONTROLLER_PATTERNS.get(controller) or _pick(controller[::-1], _SPARE_PATTERNS)


def line_style(controller: str, index: int = 0, dimmed: bool = False) -> dict:
    """The matplotlib keywords of ``controller``'s line: its colour, dashes and marker, the
    markers spaced along the line from an offset of its own (``index``: its place in the
    figure, so that two laws' markers do not sit on each other); ``dimmed``: light grey,
    solid, no marker (the laws ``--highlight`` does not name)."""
    if dimmed:
        return {"color": DIMMED, "linestyle": "-", "marker": None}
    dashes, marker = pattern(controller)
    return {"color": colour(controller), "linestyle": dashes, "marker": marker,
            "markevery": marker_spacing(index), "markersize": 4.0}


def marker_style(controller: str) -> dict:
    """The keywords of ``controller``'s marker in a scatter (a Pareto front, a rate study):
    its colour and marker (a hexagon for a law whose lines carry none)."""
    return {"color": colour(controller), "marker": pattern(controller)[1] or "H"}


def indexed_style(index: int, colour_: str) -> dict:
    """The keywords of the ``index``-th line of a family drawn in an ordered palette (one
    law at increasing values of a gain): ``colour_`` with the ``index``-th pattern."""
    dashes, marker = list(CONTROLLER_PATTERNS.values())[index % len(CONTROLLER_PATTERNS)]
    return {"color": colour_, "linestyle": dashes, "marker": marker,
            "markevery": marker_spacing(index), "markersize": 4.0}


def marker_spacing(index: int) -> tuple[float, float]:
    """Where the ``index``-th line's markers sit: (start, step) as fractions of its points,
    MARKERS_PER_LINE markers evenly spaced in time, each line's first one a little further
    along (``figures`` turns them into matplotlib's ``markevery``)."""
    step = 1.0 / MARKERS_PER_LINE
    return (step * ((0.37 * index) % 1.0), step)


def highlight(value) -> tuple[str, ...]:
    """The names of ``--highlight a,b`` (a comma list or a sequence), checked: a one-line
    ConfigError for an empty one."""
    items = value.split(",") if isinstance(value, str) else list(value or ())
    names = tuple(dict.fromkeys(str(x).strip() for x in items if str(x).strip()))
    if value is not None and not names:
        raise ConfigError("--highlight: expected a comma list of controller names")
    return names


def sequence(n: int) -> list:
    """``n`` ordered colours (one law at increasing values of a gain): viridis, light end cut."""
    import matplotlib

    cmap = matplotlib.colormaps["viridis"]
    return [cmap(0.85 * k / max(1, n - 1)) for k in range(n)]


def style():
    """A context in which matplotlib draws with ``RC``: ``with style(): fig = ...``."""
    import matplotlib

    return matplotlib.rc_context(RC)


def formats(value) -> tuple[str, ...]:
    """The figure formats of ``value`` ("png,pdf", or a sequence), checked: a one-line
    ConfigError naming --format and the rule."""
    items = value.split(",") if isinstance(value, str) else list(value)
    out = tuple(dict.fromkeys(f for f in (str(x).strip().lower().lstrip(".") for x in items)
                              if f))
    bad = [f for f in out if f not in FORMATS]
    if bad or not out:
        raise ConfigError(f"--format: {', '.join(map(repr, bad)) or 'nothing given'}: "
                          f"expected a comma list of {', '.join(FORMATS)}")
    return out


def dpi(value) -> float:
    """A resolution in dots per inch, checked (> 0 and finite): else a one-line ConfigError."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"--dpi: expected a number (got {value!r})") from None
    if not 0 < v < float("inf"):
        raise ConfigError(f"--dpi: must be > 0 (got {value!r})")
    return v
