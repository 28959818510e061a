"""One look for every figure manipctl draws: the matplotlib style, one colour per controller
(the same in every figure and the report), and the formats a figure is written in.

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
REFERENCE = "black"          # q_d
FUNNEL = "0.45"              # the +-rho boundary, over a light band
FUNNEL_FILL = "0.88"

FORMATS = ("png", "pdf", "svg")
DEFAULT_FORMATS = ("png",)
DEFAULT_DPI = 150


def colour(controller: str) -> str:
    """The colour of ``controller``, identical in every figure and every process."""
    if controller in CONTROLLER_COLOURS:
        return CONTROLLER_COLOURS[controller]
    digest = hashlib.sha1(controller.encode()).digest()      # not hash(): salted per process
    return _SPARE[digest[0] % len(_SPARE)]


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
