"""The letter's figures (Figs. 1-10) for one run or an overlay of several.

Figs. 1-2 tracking, 3-4 errors inside +-rho, 5-6 their zooms after T_s, 7-8 commanded
torques, 9 |z| on a log scale, 10 the running energy ratio against gamma (with the
Lemma-1 bound; on a log axis where its transient rises above 2.5 gamma: no curve is
clipped), then, fig11 on, one figure per state block and signal the laws declare. Arms with
more than two joints get one figure per kind with a panel per joint. Every function takes a
list of results, optional labels, optional colours (by default each controller's own colour
and line pattern, ``style.line_style``) and ``highlight`` (those in their style, the others
light grey); a run that stopped early is drawn up to where it stopped, marked with a cross,
and its legend entry says when. A legend below the panels takes at most ``LEGEND_SHARE`` of
the figure's height.

Layer: results, below ``result``, ``output`` and ``figures_arm``; imports ``metrics``,
``style`` and ``io`` (foundation) and matplotlib. Used by ``result``, ``output``,
``studies.plots`` and the paper.
"""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from . import metrics, style  # noqa: E402
from .controllers.base import PARAMETERS  # noqa: E402
from .plants import access  # noqa: E402

MAX_POINTS = 4000
WIDTH = 6.4                  # inches: one column of panels
PANEL_HEIGHT = 2.0           # inches per row of a multi-joint figure
#: savefig options of every figure: the canvas grows to whatever a long label needs
SAVE = {"bbox_inches": "tight", "pad_inches": 0.04}


def decimate(t: np.ndarray, y: np.ndarray, points: int = MAX_POINTS):
    """At most ~``points`` points per line: each bucket of samples is drawn by its minimum
    and maximum, so peaks and chattering bands survive the decimation."""
    if t.size <= points:
        return t, y
    buckets = points // 2
    size = t.size // buckets
    cut = buckets * size
    yb = y[:cut].reshape(buckets, size)
    tb = t[:cut].reshape(buckets, size)
    lo, hi = np.argmin(yb, axis=1), np.argmax(yb, axis=1)
    first = np.minimum(lo, hi)
    second = np.maximum(lo, hi)
    rows = np.arange(buckets)
    tt = np.column_stack([tb[rows, first], tb[rows, second]]).ravel()
    yy = np.column_stack([yb[rows, first], yb[rows, second]]).ravel()
    return np.append(tt, t[cut:]), np.append(yy, y[cut:])


def _line(ax, t, y, *args, semilog=False, **kwargs):
    tt, yy = decimate(np.asarray(t), np.asarray(y))
    if isinstance(kwargs.get("markevery"), tuple):
        # (start, step) as fractions of the line's points: markers evenly spaced in time
        start, step = kwargs["markevery"]
        every = max(1, int(step * tt.size))
        kwargs["markevery"] = (int(start * every), every)
    return (ax.semilogy if semilog else ax.plot)(tt, yy, *args, **kwargs)


def stopped_at(result) -> float | None:
    """The last recorded instant of a run that stopped before the horizon (the instant it
    stopped, when it recorded nothing), else None."""
    if result.horizon_reached:
        return None
    return float(result.t[-1]) if result.t.size else float(result.final_time)


class _Runs:
    """The runs of one figure: each with its label (saying where it stopped, if it did)
    and its line style (``style.line_style``: colour, dashes, marker; with ``colours``,
    those colours with the patterns in order). ``highlight``: the labels (by default the
    controllers' names) drawn in their style over the others, which are light grey (one
    legend entry)."""

    def __init__(self, results, labels=None, colours=None, highlight=()):
        self.results = list(results)
        names = labels or [r.controller for r in self.results]
        marked = set(highlight or ())
        self.dimmed = [bool(marked) and name not in marked for name in names]
        self.styles = [style.indexed_style(i, colours[i]) if colours and not dim
                       else style.line_style(r.controller, i, dimmed=dim)
                       for i, (r, dim) in enumerate(zip(self.results, self.dimmed,
                                                        strict=True))]
        self.colours = [s["color"] for s in self.styles]
        self.stops = [stopped_at(r) for r in self.results]
        self.labels = [name if stop is None else f"{name} (stopped at {stop:.3g} s)"
                       for name, stop in zip(names, self.stops, strict=True)]

    def __iter__(self):
        return iter(zip(self.results, self.labels, self.styles, self.stops, strict=True))

    def finished(self):
        return [r for r, stop in zip(self.results, self.stops, strict=True) if stop is None]

    @property
    def reference(self):
        """The run whose record draws the reference and the funnel: the longest one (a
        run that stopped at its first step recorded none of them)."""
        return max(self.results, key=lambda r: r.t.size)

    def extra_handles(self) -> list:
        """The legend entry of the dimmed runs (none without ``highlight``)."""
        if not any(self.dimmed):
            return []
        return [Line2D([], [], color=style.DIMMED, lw=1.0,
                       label=f"other laws ({sum(self.dimmed)}, grey)")]

    def draw(self, ax, series, semilog=False, mask=None, lw=1.0):
        """One line per run of ``series(result)`` (per record instant), a cross where a
        stopped run ends; the first run (the law under study) on top, the dimmed ones
        below every other. A run with fewer than two instants recorded has no line (its
        legend entry says where it stopped); a panel where no run has one says so, on the
        time axis of the scenario."""
        for i, (r, lab, look, stop) in enumerate(self):
            y = series(r)
            keep = slice(None) if mask is None else mask(r)
            dim = self.dimmed[i]
            z = (1.5 if dim else 3) - i / len(self.results)
            _line(ax, r.t[keep], y[keep], lw=0.8 * lw if dim else lw,
                  label="_dimmed" if dim else lab, semilog=semilog, zorder=z, **look)
            if stop is not None and y.size and np.isfinite(y[-1]):
                ax.plot(r.t[-1], y[-1], "x", color=look["color"], ms=6, mew=1.5, zorder=z)
        if self.reference.t.size < 2:
            ax.set_xlim(0.0, self.reference.scenario.sim.horizon)
            ax.text(0.5, 0.5, "no curve: every run stopped before recording two instants",
                    transform=ax.transAxes, ha="center", va="center", color="0.4")


def _axes(n_panels: int, title: str):
    """A figure of ``n_panels`` panels (one column up to two, else two), laid out by the
    constrained engine so that no label is clipped."""
    cols = 1 if n_panels <= 2 else 2
    rows = (n_panels + cols - 1) // cols
    height = 3.0 if n_panels == 1 else PANEL_HEIGHT * rows + 1.2
    fig, axes = plt.subplots(rows, cols, figsize=(WIDTH if cols == 1 else 7.0, height),
                             squeeze=False, sharex=True, layout="constrained")
    flat = list(axes.flat)
    for ax in flat[n_panels:]:
        ax.set_axis_off()
    # the last panel of each column carries the time axis (sharex hides the inner ones;
    # a column one panel short would otherwise lose its ticks)
    for c in range(cols):
        column = [ax for ax in flat[c::cols][: (n_panels - c + cols - 1) // cols]]
        if column:
            column[-1].xaxis.set_tick_params(labelbottom=True)
            column[-1].set_xlabel("t (s)")
    fig.suptitle(title)
    return fig, flat[:n_panels], flat[n_panels:]


#: the largest share of a figure's height a legend below its panels takes (the figure
#: grows where more rows are needed)
LEGEND_SHARE = 0.15


def legend_below(fig, handles, labels=None, **kwargs):
    """The figure's legend below its panels (constrained layout), in as many columns as
    its width holds, the figure made taller where the legend would take more than
    LEGEND_SHARE of its height."""
    labels = [h.get_label() for h in handles] if labels is None else list(labels)
    renderer = fig.canvas.get_renderer()
    width = fig.get_figwidth() * fig.dpi
    legend = None
    for ncols in range(max(1, len(handles)), 0, -1):
        if legend is not None:
            legend.remove()
        legend = fig.legend(handles, labels, loc="outside lower center", ncols=ncols,
                            handlelength=3.0, columnspacing=1.2, **kwargs)
        if legend.get_window_extent(renderer).width <= 0.98 * width or ncols == 1:
            break
    height = legend.get_window_extent(renderer).height / fig.dpi + 0.1   # + the pad
    if height > LEGEND_SHARE * fig.get_figheight():
        fig.set_figheight(height / LEGEND_SHARE)
    return legend


def _legend(fig, axes, spare, extra=(), runs=None):
    """One legend for the figure, outside the data: in an unused panel slot if there is
    one, else below the panels (``legend_below``)."""
    handles, labels = axes[0].get_legend_handles_labels()
    extra = list(extra) + (runs.extra_handles() if runs is not None else [])
    handles, labels = list(extra) + handles, [h.get_label() for h in extra] + labels
    if spare:
        spare[0].legend(handles, labels, loc="center", ncols=1, handlelength=3.0)
    else:
        legend_below(fig, handles, labels)


def _reference_handle():
    return Line2D([], [], color=style.REFERENCE, ls="--", lw=1.2, label="reference $q_d$")


def _funnel_handle():
    return Patch(facecolor=style.FUNNEL_FILL, edgecolor=style.FUNNEL, lw=0.8,
                 label=r"funnel $\pm\rho$")


def _funnel(ax, t, rho):
    tt, hi = decimate(np.asarray(t), np.asarray(rho))
    ax.fill_between(tt, -hi, hi, color=style.FUNNEL_FILL, lw=0, zorder=0)
    ax.plot(tt, hi, color=style.FUNNEL, lw=0.8, zorder=1)
    ax.plot(tt, -hi, color=style.FUNNEL, lw=0.8, zorder=1)


def _scale_to_finished(ax, runs, series, unit):
    """Keep the axis on the runs that reached the horizon when a stopped run went far off
    them (a diverging law's last torques would flatten every other line), and say so."""
    done = runs.finished()
    if not done or len(done) == len(runs.results):
        return
    lo = min(float(np.nanmin(series(r))) for r in done)
    hi = max(float(np.nanmax(series(r))) for r in done)
    pad = 0.08 * (hi - lo or 1.0)
    lo, hi = lo - pad, hi + pad
    ax.set_ylim(lo, hi)
    off = []
    for r, stop in zip(runs.results, runs.stops, strict=True):
        y = series(r)[np.isfinite(series(r))]
        if stop is not None and y.size and (y.min() < lo or y.max() > hi):
            peak = y.max() if y.max() > hi else y.min()
            off.append(f"{r.controller} leaves the axis (to {peak:.3g} {unit})")
    if off:
        ax.text(0.99, 0.97, "\n".join(off), transform=ax.transAxes, ha="right", va="top",
                fontsize="small", color="0.25",
                bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 1})


def tracking(results, joints, labels=None, colours=None, highlight=()):
    runs = _Runs(results, labels, colours, highlight)
    fig, axes, spare = _axes(len(joints), "Joint trajectories and reference")
    ref = runs.reference
    for ax, j in zip(axes, joints, strict=True):
        runs.draw(ax, lambda r, j=j: r.q[:, j])
        _line(ax, ref.t, ref.q_ref[:, j], "--", color=style.REFERENCE, lw=1.2, zorder=5)
        _scale_to_finished(ax, runs, lambda r, j=j: r.q[:, j], "rad")
        ax.set_ylabel(f"$q_{j + 1}$ (rad)")
    _legend(fig, axes, spare, [_reference_handle()], runs)
    return fig


def errors(results, joints, labels=None, zoom=False, colours=None, highlight=()):
    runs = _Runs(results, labels, colours, highlight)
    ref = runs.reference
    t_s = ref.scenario.settle_time()
    title = (f"Tracking errors after $T_s$ = {t_s:g} s (zoom on the funnel's final width)"
             if zoom else "Tracking errors in the funnel")
    fig, axes, spare = _axes(len(joints), title)
    late = (lambda r: r.t >= 0.8 * t_s) if zoom else None
    for ax, j in zip(axes, joints, strict=True):
        _funnel(ax, ref.t, ref.rho[:, j])
        runs.draw(ax, lambda r, j=j: r.e[:, j], mask=late)
        if zoom:
            rho_t = float(ref.rho[-1, j]) if ref.t.size else 1.0
            ax.set_xlim(0.8 * t_s, ref.scenario.sim.horizon)
            ax.set_ylim(-1.6 * rho_t, 1.6 * rho_t)
            ax.axvline(t_s, color=style.FUNNEL, lw=0.8, ls=":")
        ax.set_ylabel(f"$x_{{1,{j + 1}}}$ (rad)")
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))
    _legend(fig, axes, spare, [_funnel_handle()], runs)
    return fig


def torques(results, joints, labels=None, colours=None, highlight=()):
    runs = _Runs(results, labels, colours, highlight)
    fig, axes, spare = _axes(len(joints), r"Commanded torques $\tau_n$")
    for ax, j in zip(axes, joints, strict=True):
        runs.draw(ax, lambda r, j=j: r.tau[:, j], lw=0.8)
        _scale_to_finished(ax, runs, lambda r, j=j: r.tau[:, j], "N m")
        ax.set_ylabel(rf"$\tau_{{{j + 1}}}$ (N m)")
    _legend(fig, axes, spare, runs=runs)
    return fig


def _performance(r, common: bool) -> dict:
    """The series of Figs. 9-10 of run ``r``: the common z = [w1 x1; w2 x2] with
    ``common`` (one vector for every law, as a comparison needs), else ``metrics.series``."""
    return dict(r.l2.series) if common else metrics.series(r)


def z_norm(results, labels=None, colours=None, common=False, highlight=()):
    """|z| of each run: the law's own performance vector where it has one (the letter's
    z = [w1 x1; w2 xi]), else the common z = [w1 x1; w2 x2] (``metrics.series``); with
    ``common``, the common z for every run."""
    runs = _Runs(results, labels, colours, highlight)
    own = not common and all(r.law.performance is not None for r in runs.results)
    vector = (r"$z = [w_1 x_1;\ w_2 \xi]$" if own else
              r"$z = [w_1 x_1;\ w_2 x_2]$"
              if common or not any(r.law.performance for r in runs.results)
              else r"$z$ (each law's own)")
    fig, axes, spare = _axes(1, f"Norm of the performance vector {vector} (Fig. 9)")
    ax = axes[0]
    runs.draw(ax, lambda r: np.maximum(_performance(r, common)["z_norm"], 1e-12),
              semilog=True, lw=0.9)
    # short: a longer label outgrows the panel's height (the blocks' units, in order)
    ax.set_ylabel(r"$\|z\|$ (rad, rad/s)")
    _legend(fig, axes, spare, runs=runs)
    return fig


def attenuation(results, labels=None, colours=None, common=False, highlight=()):
    """The running ratio of each run; gamma drawn once per distinct value (in black when
    every run has the same, else in each run's colour) for laws whose theory gives one;
    the Lemma-1 bound for one run. With ``common``, the ratio of the common z for every
    run, and no gamma (no law's theory bounds that vector's ratio by it)."""
    runs = _Runs(results, labels, colours, highlight)
    fig, axes, spare = _axes(1, "Disturbance attenuation (Fig. 10)" + (
        r", $z = [w_1 x_1;\ w_2 x_2]$" if common else ""))
    ax = axes[0]
    series = {id(r): _performance(r, common) for r in runs.results}
    runs.draw(ax, lambda r: series[id(r)]["l2_ratio"])
    gammas = [float(series[id(r)]["gamma"][0]) if r.t.size and "gamma" in series[id(r)]
              else np.nan for r in runs.results]
    extra = []
    levels = {g for g in gammas if np.isfinite(g)}
    if len(levels) == 1 and all(np.isfinite(gammas)):
        ax.axhline(gammas[0], color=style.REFERENCE, ls="--", lw=0.9)
        extra.append(Line2D([], [], color=style.REFERENCE, ls="--", lw=0.9,
                            label=rf"$\gamma$ = {gammas[0]:g}"))
    elif levels:
        for g, col in zip(gammas, runs.colours, strict=True):
            if np.isfinite(g):
                ax.axhline(g, color=col, ls="--", lw=0.8)
        extra.append(Line2D([], [], color="0.3", ls="--", lw=0.8,
                            label=r"$\gamma$ (dashed, in each run's colour)"))
    if len(runs.results) == 1 and "l2_bound" in series[id(runs.results[0])]:
        r = runs.results[0]
        _line(ax, r.t, series[id(r)]["l2_bound"], ":", color=runs.colours[0], lw=1.0)
        extra.append(Line2D([], [], color=runs.colours[0], ls=":", lw=1.0,
                            label="Lemma-1 bound"))
    ax.set_ylabel(r"$\left(\int_0^t\|z\|^2 / \int_0^t\|w\|^2\right)^{1/2}$ (SI units)")
    if levels:
        level = 2.5 * max(levels)
    else:
        tails = [float(np.nanmax(series[id(r)]["l2_ratio"][r.t.size // 2:]))
                 for r in runs.results if r.t.size > 1]
        level = 2.5 * max([t for t in tails if np.isfinite(t)], default=1.0)
    drawn = [series[id(r)]["l2_ratio"] for r in runs.results]
    if len(runs.results) == 1 and "l2_bound" in series[id(runs.results[0])]:
        drawn.append(series[id(runs.results[0])]["l2_bound"])
    ratio_axis(ax, drawn, level)
    _legend(fig, axes, spare, extra, runs)
    return fig


def ratio_axis(ax, curves, level: float) -> None:
    """The y axis of Fig. 10: from 0 to ``level`` (2.5 gamma) where every point of
    ``curves`` lies below it, else on a log scale from their lowest positive point to their
    highest (the ratio's early transient, often ten times gamma: no curve is clipped, and
    the tail against gamma stays readable)."""
    values = [c[np.isfinite(c) & (c > 0)] for c in map(np.asarray, curves)]
    values = [v for v in values if v.size]
    peak = max((float(v.max()) for v in values), default=0.0)
    if peak <= level:
        ax.set_ylim(0, level)
        return
    low = min(float(v.min()) for v in values)
    ax.set_yscale("log")
    ax.set_ylim(max(low, peak * 1e-6) / 1.3, 1.3 * peak)


#: the most panels of one law series (a block longer than this is shown as one norm)
MAX_PANELS = 12


def law_series(results, kind: str, name: str, labels=None, colours=None, highlight=()):
    """A law's own state block (``kind`` "state") or recorded signal ("signal") ``name``,
    one panel per joint (per value for a block of its own length), for the runs whose law
    declares it (the others are left out)."""
    keep = [i for i, r in enumerate(results)
            if name in (r.law.state if kind == "state" else r.law.signals)]
    chosen = [results[i] for i in keep]
    runs = _Runs(chosen, [labels[i] for i in keep] if labels else None,
                 [colours[i] for i in keep] if colours else None, highlight)
    what = ("adaptive gain" if kind == "state" and chosen[0].law.adaptive_gain == name
            else "state block" if kind == "state" else "signal")

    def block(r):
        return (r.state_blocks if kind == "state" else r.law_signals)[name]

    # a block of its own length (theta_hat: the arm's parameters) has a panel per value,
    # or, when too many to read, one panel of its distance from its start
    width = block(chosen[0]).shape[1]
    many = width > MAX_PANELS
    names = _parameter_names(chosen[0], kind, name, width)
    fig, axes, spare = _axes(1 if many else width, f"The law's {what} ${_symbol(name)}$")
    for j, ax in enumerate(axes):
        if many:
            runs.draw(ax, lambda r: np.linalg.norm(block(r) - block(r)[:1], axis=1))
            ax.set_ylabel(f"$|{_symbol(name)}(t) - {_symbol(name)}(0)|$ ({width} values)")
        else:
            runs.draw(ax, lambda r, j=j: block(r)[:, j])
            ax.set_ylabel(f"${{{_symbol(name)}}}_{{{j + 1}}}$" + (
                f" ({names[j]})" if names else ""))
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))
    _legend(fig, axes, spare, runs=runs)
    return fig


def _parameter_names(result, kind: str, name: str, width: int) -> tuple[str, ...]:
    """The arm's parameter names of a state block of the arm's parameter count (theta_hat:
    J1, m1, ...), else none."""
    law = result.law
    if kind != "state" or not result.models or \
            law.block_sizes[law.state.index(name)] != PARAMETERS:
        return ()
    names = access.parameter_names(result.models[1])
    return names if len(names) == width else ()


def _symbol(name: str) -> str:
    """A state or signal name as mathematics: a Greek letter's name as the letter."""
    greek = {"eta", "xi", "rho", "sigma", "theta", "lambda", "mu", "nu", "zeta", "kappa",
             "alpha", "beta", "gamma", "delta", "epsilon", "phi", "psi", "omega", "tau"}
    head, _, rest = name.partition("_")
    body = f"\\{head}" if head in greek else rf"\mathrm{{{head}}}"
    return body + (rf"_{{\mathrm{{{rest}}}}}" if rest else "")


def law_series_names(results) -> list[tuple[str, str]]:
    """The (kind, name) of every state block and signal the runs' laws declare, in order."""
    seen = {}
    for r in results:
        for name in r.law.state:
            seen.setdefault(("state", name), None)
        for name in r.law.signals:
            seen.setdefault(("signal", name), None)
    return list(seen)


#: what each figure of ``letter_figures`` shows, for captions (``{joints}``: "joint 1" or
#: "every joint")
CAPTIONS = {
    "tracking": "Tracking of {joints}: each controller's q against the reference q_d.",
    "error": "Tracking error x1 = q - q_d of {joints} inside the funnel +-rho (shaded: the "
             "prescribed performance bound).",
    "error_zoom": "Tracking error of {joints} from 0.8 T_s on, zoomed to the funnel's final "
                  "width rho_T: how closely each law holds the error after T_s.",
    "torque": "Commanded torque tau_n of {joints}.",
    "z_norm": "Norm of the performance vector z on a log scale (Fig. 9): the letter's "
              "z = [w1 x1; w2 xi] for its law, the common z = [w1 x1; w2 x2] for a law "
              "without its own, or for every law where the title says so.",
    "attenuation": "Running energy ratio (int |z|^2 / int |w|^2)^(1/2) (Fig. 10), of the "
                   "vector of Fig. 9, against gamma for a law whose theory gives one; for a "
                   "single run, with the bound that Lemma 1 gives.",
    "state": "The law's own state block {name} (integrated with the plant), per joint, for "
             "each law that declares it.",
    "signal": "The signal {name} the law records at each step, per joint, for each law that "
              "declares it.",
}
_KINDS = {"errors": "error", "errors_zoom": "error_zoom", "torques": "torque"}


def caption(name: str) -> str:
    """The caption of the figure ``name`` (its file name or stem) of ``letter_figures``."""
    stem = Path(name).stem
    law = re.fullmatch(r"fig\d+_(state|signal)_(.+)", stem)
    if law is not None:
        return CAPTIONS[law[1]].format(name=law[2])
    m = re.fullmatch(r"fig\d+_(.+?)(?:_q(\d+))?", stem)
    if m is None:
        raise KeyError(name)
    kind = _KINDS.get(m[1], m[1])
    return CAPTIONS[kind].format(joints=f"joint {m[2]}" if m[2] else "every joint")


def letter_figures(results, directory=None, labels=None, colours=None,
                   formats=style.DEFAULT_FORMATS, dpi=style.DEFAULT_DPI,
                   common_performance=False, highlight=()) -> list:
    """Figs. 1-10 of the letter, then one figure per state block and signal the laws
    declare (fig11 on): the figures, or, when ``directory`` is given, written there in
    every format of ``formats`` (png, pdf, svg) at ``dpi``: then each figure's path in the
    first format is returned (the other formats lie beside it, with the same stem).
    ``common_performance``: Figs. 9-10 of every run with the common z = [w1 x1; w2 x2]
    (``z_norm``). ``highlight``: controllers (or labels) drawn in colour over the others
    in light grey."""
    formats = style.formats(formats)
    dpi = style.dpi(dpi)
    n = results[0].dof
    look = {"labels": labels, "colours": colours, "highlight": highlight}
    with style.style():
        figs = {}
        if n <= 2:
            for j in range(n):
                figs[f"fig{1 + j:02d}_tracking_q{j + 1}"] = tracking(results, [j], **look)
                figs[f"fig{3 + j:02d}_error_q{j + 1}"] = errors(results, [j], **look)
                figs[f"fig{5 + j:02d}_error_zoom_q{j + 1}"] = errors(results, [j],
                                                                     zoom=True, **look)
                figs[f"fig{7 + j:02d}_torque_q{j + 1}"] = torques(results, [j], **look)
        else:
            joints = list(range(n))
            figs = {"fig01_tracking": tracking(results, joints, **look),
                    "fig03_errors": errors(results, joints, **look),
                    "fig05_errors_zoom": errors(results, joints, zoom=True, **look),
                    "fig07_torques": torques(results, joints, **look)}
        figs["fig09_z_norm"] = z_norm(results, common=common_performance, **look)
        figs["fig10_attenuation"] = attenuation(results, common=common_performance, **look)
        for k, (kind, name) in enumerate(law_series_names(results)):
            figs[f"fig{11 + k:02d}_{kind}_{name}"] = law_series(results, kind, name, **look)
        figs = dict(sorted(figs.items()))
        if directory is None:
            return list(figs.values())
        from .io import write_figures

        return write_figures({Path(directory) / name: fig for name, fig in figs.items()},
                             formats=formats, dpi=dpi, **SAVE)
