"""Figures of a study: metric histograms, the envelope of the error trajectories against
the funnel, time to failure against the sampling rate, and sweep heat maps.

Layer: ``manipctl.studies``; imports ``figures``, ``metrics``, ``style``, ``io`` and
``scenario.scenario`` (the funnel), and matplotlib. Used by ``study``.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from .. import figures, io, style  # noqa: E402
from ..metrics import worst_joint  # noqa: E402
from ..scenario.scenario import from_table  # noqa: E402

HIST_METRICS = (("max_abs_error_after_Ts", r"max $|x_1|$ after $T_s$ (rad)"),
                ("rms_error_after_Ts", r"RMS $x_1$ after $T_s$ (rad)"),
                ("max_abs_torque", r"peak $|\tau_n|$ (N m)"),
                ("rms_torque", r"RMS $\tau_n$ (N m)"))
#: what the summary keys drawn in a sweep mean (colour bar, y axis, title)
SUMMARY_LABELS = {
    "funnel_kept_rate": "runs that kept the funnel (%)",
    "max_abs_error_after_Ts_p50": r"median of max $|x_1|$ after $T_s$ (rad)",
}
#: the unit of a scenario key, by its last part (a grid axis says it)
UNITS = {"rho0": "rad", "rho_T": "rad", "T_s": "s", "T_f": "s", "rate_hz": "Hz", "dt": "s",
         "horizon": "s", "m1": "kg", "m2": "kg", "r1": "m", "r2": "m", "J1": "kg m$^2$",
         "J2": "kg m$^2$", "gravity": "m/s$^2$", "amplitude": "N m", "omega": "rad/s",
         "start": "s"}
#: how a key's last part is written in mathematics
SYMBOLS = {"rho0": r"$\rho_0$", "rho_T": r"$\rho_T$", "kappa": r"$\kappa$", "T_s": "$T_s$",
           "gamma": r"$\gamma$", "alpha": r"$\alpha$", "beta": r"$\beta$", "k0": "$k_0$",
           "k1": "$k_1$", "k2": "$k_2$", "w1": "$w_1$", "w2": "$w_2$", "eta_max":
           r"$\eta_{max}$", "rate_hz": "controller rate", "dt": "step dt"}


def key_label(key: str) -> str:
    """An axis label for the scenario key ``key``: its symbol, the key itself (as given on
    the command line) and its unit, e.g. ``$\\rho_T$: ppf.rho_T (rad)``."""
    last = key.rsplit(".", 1)[-1]
    unit = UNITS.get(last)
    head = f"{SYMBOLS[last]}: {key}" if last in SYMBOLS else key
    return f"{head} ({unit})" if unit else head


def histograms(rows, controllers, title=""):
    """One panel per metric, one histogram per controller on shared bins (logarithmic
    when the values span more than a decade and a half, e.g. torque peaks)."""
    fig, axes = plt.subplots(2, 2, figsize=(7.0, 5.2), squeeze=False, layout="constrained")
    for ax, (key, label) in zip(axes.flat, HIST_METRICS, strict=True):
        data = {}
        for c in controllers:
            vals = np.array([worst_joint(r["metrics"][key], missing="skip") for r in rows
                             if r["controller"] == c and r["metrics"]], float)
            data[c] = vals[np.isfinite(vals) & (vals > 0)]
        every = np.concatenate(list(data.values())) if data else np.zeros(0)
        if every.size:
            count = min(40, max(5, every.size // (5 * len(controllers))))
            lo, hi = every.min(), every.max()
            log = hi > 30 * lo
            bins = (np.geomspace(lo, hi, count + 1) if log
                    else np.linspace(lo, hi if hi > lo else lo + 1e-12, count + 1))
            for c, vals in data.items():
                if vals.size:       # an outline in the law's dashes: readable in grey too
                    ax.hist(vals, bins=bins, alpha=0.25, color=style.colour(c))
                    ax.hist(vals, bins=bins, histtype="step", lw=1.3, color=style.colour(c),
                            linestyle=style.pattern(c)[0])
            if log:
                ax.set_xscale("log")
            else:
                ax.ticklabel_format(axis="x", style="sci", scilimits=(-2, 3))
        else:                          # e.g. no run reached T_s, or none was simulated
            ax.text(0.5, 0.5, "no finite value", ha="center", va="center",
                    transform=ax.transAxes, color="0.4")
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
    handles = [Patch(facecolor=matplotlib.colors.to_rgba(style.colour(c), 0.25),
                     edgecolor=style.colour(c), linestyle=style.pattern(c)[0], lw=1.3,
                     label=c) for c in controllers]
    figures.legend_below(fig, handles)
    fig.suptitle(title or "Monte Carlo: distribution of the metrics (worst joint)")
    return fig


def envelope(spec, point, rows, trajectories, controller):
    times = spec.envelope_times()
    runs = [r["run"] for r in rows if r["controller"] == controller and r["run"] in trajectories]
    if not runs:
        return None
    stack = np.stack([trajectories[k] for k in runs])           # runs x T x n
    scenario = from_table(spec.point_table(point))          # a fresh copy
    rho = np.array([scenario.rho(t) for t in times])
    n = stack.shape[2]
    t_s = scenario.settle_time()
    fig, axes = plt.subplots(n, 2, figsize=(7.0, 1.9 * n + 1.3), squeeze=False,
                             layout="constrained")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)     # instants after every run stopped
        lo, hi = np.nanmin(stack, axis=0), np.nanmax(stack, axis=0)
        p5, p95 = np.nanpercentile(stack, 5, axis=0), np.nanpercentile(stack, 95, axis=0)
    colour = style.colour(controller)
    for j in range(n):
        for ax, zoom in zip(axes[j], (False, True), strict=True):
            ax.fill_between(times, -rho[:, j], rho[:, j], color=style.FUNNEL_FILL, lw=0,
                            zorder=0)
            ax.plot(times, rho[:, j], color=style.FUNNEL, lw=0.8, label=r"funnel $\pm\rho$")
            ax.plot(times, -rho[:, j], color=style.FUNNEL, lw=0.8)
            ax.fill_between(times, lo[:, j], hi[:, j], color=colour, alpha=0.3, lw=0,
                            label=f"min-max of {len(runs)} runs")
            ax.fill_between(times, p5[:, j], p95[:, j], color=colour, alpha=0.65, lw=0,
                            label="5-95 % of the runs")
            if zoom:
                ax.set_xlim(0.8 * t_s, times[-1])
                ax.set_ylim(-1.6 * rho[-1, j], 1.6 * rho[-1, j])
                ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))
            ax.set_ylabel(f"$x_{{1,{j + 1}}}$ (rad)")
    axes[0, 0].set_title("whole run")
    axes[0, 1].set_title(f"after $T_s$ = {t_s:g} s (zoom)")
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=3)
    fig.suptitle(f"Envelope of the error trajectories against the funnel: {controller}")
    return fig


def failure_vs_rate(summary_rows, spec):
    """Time to failure against the sampling rate (a run that kept the funnel is drawn at
    the horizon with an open marker; a rate without a simulated run is left out, not
    drawn as kept)."""
    fig, ax = plt.subplots(figsize=(figures.WIDTH, 3.6), layout="constrained")
    horizon = spec.horizon()
    every_rate = set()
    for c in spec.controllers:
        pts = [(float(s["control.rate_hz"]), s) for s in summary_rows
               if s["controller"] == c and s["control.rate_hz"] != "continuous"
               and s["simulated"]]
        pts.sort(key=lambda p: p[0])
        if not pts:
            continue
        rates = np.array([p[0] for p in pts])
        every_rate.update(rates)
        ttf = np.array([p[1]["time_to_failure_median"] if p[1]["time_to_failure_median"]
                        is not None else horizon for p in pts], float)
        kept = np.array([p[1]["time_to_failure_median"] is None for p in pts])
        look = style.marker_style(c)
        ax.plot(rates, ttf, label=c, linestyle=style.pattern(c)[0], **look)
        ax.plot(rates[kept], ttf[kept], linestyle="none", mfc="white", **look)
    ax.axhline(horizon, color=style.REFERENCE, lw=0.8, ls="--",
               label="horizon (open marker: funnel kept)")
    ax.set_xscale("log")
    ax.set_xticks(sorted(every_rate), [f"{r:g}" for r in sorted(every_rate)])
    ax.minorticks_off()
    ax.set_xlabel("controller rate (Hz)")
    ax.set_ylabel("median time to failure (s)")
    handles, _ = ax.get_legend_handles_labels()
    figures.legend_below(fig, handles)
    fig.suptitle("Sampled-data control: first exit from the funnel")
    return fig


def _summary_value(s, key):
    v = s[key]
    return None if v is None else 100.0 * v if key == "funnel_kept_rate" else v


def heat_norm(grid, key):
    """The colour scale of a heat map: a share on its whole linear scale (so that 100 %
    everywhere looks like 100 %); values over more than a decade (errors, torques) on a log
    scale; else linear over their range."""
    if key == "funnel_kept_rate":
        return matplotlib.colors.Normalize(0.0, 100.0)
    values = grid[np.isfinite(grid)]
    positive = values[values > 0]
    if positive.size and positive.size == values.size and positive.max() > 10 * positive.min():
        return LogNorm(positive.min(), positive.max())
    return matplotlib.colors.Normalize(*(values.min(), values.max()) if values.size else (0, 1))


def heatmap(summary_rows, spec, controller, key="funnel_kept_rate"):
    (k1, v1), (k2, v2) = spec.grid[:2]
    grid = np.full((len(v2), len(v1)), np.nan)
    for s in summary_rows:
        if s["controller"] != controller or s[key] is None:
            continue
        grid[v2.index(s[k2]), v1.index(s[k1])] = _summary_value(s, key)
    fig, ax = plt.subplots(figsize=(min(7.0, 1.0 * len(v1) + 3.2), 0.6 * len(v2) + 2.2),
                           layout="constrained")
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis",
                   norm=heat_norm(grid, key))
    ax.set_xticks(range(len(v1)), v1)
    ax.set_yticks(range(len(v2)), v2)
    ax.grid(False)
    ax.set_xlabel(key_label(k1))
    ax.set_ylabel(key_label(k2))
    for (i, j), val in np.ndenumerate(grid):
        if np.isfinite(val):
            # dark text on viridis' light (yellow) end, white on its dark end
            ax.text(j, i, f"{val:.3g}", ha="center", va="center", fontsize="small",
                    color="black" if im.norm(val) > 0.5 else "white")
    fig.colorbar(im, ax=ax, label=SUMMARY_LABELS.get(key, key))
    ax.set_title(f"{controller}: {SUMMARY_LABELS.get(key, key)}")
    return fig


def line(summary_rows, spec, controller, key):
    k1, v1 = spec.grid[0]
    ys = [next((_summary_value(s, key) for s in summary_rows if s["controller"] == controller
                and s[k1] == v), None) for v in v1]
    fig, ax = plt.subplots(figsize=(figures.WIDTH, 3.4), layout="constrained")
    values = np.array([np.nan if y is None else y for y in ys], float)
    ax.plot(range(len(v1)), values, linestyle=style.pattern(controller)[0],
            **style.marker_style(controller))
    if isinstance(heat_norm(values, key), LogNorm):      # over decades: a log axis
        ax.set_yscale("log")
    ax.set_xticks(range(len(v1)), v1)
    ax.set_xlabel(key_label(k1))
    ax.set_ylabel(SUMMARY_LABELS.get(key, key))
    ax.set_title(controller)
    return fig


def study_figures(spec, rows, summary, trajectories, directory: Path,
                  formats=style.DEFAULT_FORMATS, dpi=style.DEFAULT_DPI) -> None:
    """Every figure of a finished study (``summary``: ``study.summarize(spec, rows)``), in
    every format of ``formats`` at ``dpi``."""
    formats, dpi = style.formats(formats), style.dpi(dpi)
    directory = Path(directory)
    multi = len(spec.points) > 1

    def save(path, fig):
        if fig is not None:
            io.write_figure(path, fig, formats=formats, dpi=dpi, **figures.SAVE)

    with style.style():
        if spec.draws:
            for point in range(len(spec.points)):
                mine = [r for r in rows if r["point"] == point]
                sub = directory / (f"point-{point:03d}" if multi else "")
                save(sub / "histograms", histograms(mine, spec.controllers))
                for c in spec.controllers:
                    save(sub / f"envelope-{c}", envelope(spec, point, mine, trajectories, c))
        elif spec.kind != "sampling":
            for c in spec.controllers:
                save(directory / f"envelope-{c}",
                     envelope(spec, 0, [r for r in rows if r["point"] == 0], trajectories, c))
        if spec.kind == "sampling":
            save(directory / "time_to_failure_vs_rate", failure_vs_rate(summary, spec))
        elif spec.kind == "sweep":
            for c in spec.controllers:
                for key in SUMMARY_LABELS:
                    fig = (heatmap(summary, spec, c, key) if len(spec.grid) >= 2
                           else line(summary, spec, c, key))
                    save(directory / f"sweep-{key}-{c}", fig)
