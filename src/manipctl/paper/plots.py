"""Figures of the comparison: the Pareto trade-offs of the laws, and the gamma study (Figs.
9-10 of the letter, and effort against gamma).

Layer: ``manipctl.paper``, above ``ranking`` (the Pareto objectives it draws); imports the
results layer (``figures``) and the foundation (``style``, ``io``), never ``compare``: the
entries it draws are handed to it. Used by ``compare.write_study``."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .. import figures, style  # noqa: E402
from ..io import write_figure  # noqa: E402
from .ranking import objectives  # noqa: E402


def _gamma_axis(ax, gs):
    ax.set_xscale("log", base=2)
    ax.set_xticks(gs, [f"{g:g}" for g in gs])
    ax.minorticks_off()
    ax.set_xlabel(r"$\gamma$ (attenuation level of the letter's law)")


def ratio_against_gamma(gammas, metrics_list):
    """Final raw L2 ratio of the letter's z = [w1 x1; w2 xi] and its Lemma-1 bound for each
    gamma, against gamma itself."""
    fig, ax = plt.subplots(figsize=(figures.WIDTH, 3.4), layout="constrained")
    gs = np.asarray(gammas, float)
    own = [m.get("law") or {} for m in metrics_list]       # the letter's z = [w1 x1; w2 xi]
    ratio = [m.get("l2_gain_ratio") or np.nan for m in own]
    bound = [m.get("l2_lemma1_bound") or np.nan for m in own]
    colour = style.colour("ftnhc-ppc")
    ax.plot(gs, gs, "--", color=style.REFERENCE, lw=1.0, label=r"$\gamma$ itself")
    ax.plot(gs, ratio, "o-", color=colour, label="raw ratio at the horizon")
    ax.plot(gs, bound, "s:", color=colour, label="Lemma-1 bound at the horizon")
    _gamma_axis(ax, gs)
    ax.set_ylabel(r"$\left(\int_0^T\|z\|^2/\int_0^T\|w\|^2\right)^{1/2}$ (SI units)")
    fig.legend(loc="outside lower center", ncols=3)
    fig.suptitle(r"Energy ratio of the letter's $z = [w_1 x_1;\ w_2 \xi]$ against gamma")
    return fig


def effort_against_gamma(gammas, metrics_list):
    """Peak |tau_n| per joint and the control energy against gamma."""
    fig, ax = plt.subplots(figsize=(figures.WIDTH, 3.4), layout="constrained")
    gs = np.asarray(gammas, float)
    peaks = np.array([[np.nan if v is None else v for v in (m.get("max_abs_torque") or [])]
                      for m in metrics_list], dtype=float)
    for j in range(peaks.shape[1] if peaks.ndim == 2 else 0):
        ax.plot(gs, peaks[:, j], "o-", color=f"C{j}", label=rf"peak $|\tau_{{{j + 1}}}|$")
    _gamma_axis(ax, gs)
    ax.set_ylabel("peak torque (N m)")
    ax2 = ax.twinx()
    ax2.spines["right"].set_visible(True)
    ax2.grid(False)
    energy = [sum(m.get("control_energy") or [np.nan]) for m in metrics_list]
    ax2.plot(gs, energy, "^--", color=style.REFERENCE,
             label=r"control energy $\int_0^T\|\tau\|^2 dt$")
    ax2.set_ylabel(r"control energy (N$^2$ m$^2$ s)")
    fig.legend(loc="outside lower center", ncols=3)
    fig.suptitle("Control effort against gamma")
    return fig


def gamma_figures(entries, directory: Path, formats=style.DEFAULT_FORMATS,
                  dpi=style.DEFAULT_DPI) -> dict[str, Path]:
    """Figs. 9-10 overlaid over gamma, and ratio / effort against gamma, written in every
    format of ``formats``; returns each figure's path in the first format, keyed by name
    (the other formats lie beside it, with the same stem)."""
    formats = style.formats(formats)
    dpi = style.dpi(dpi)
    directory = Path(directory)
    ok = [e for e in entries if e.result is not None and e.result.t.size]
    gammas = [e.scenario.gains(e.controller).gamma for e in entries]
    mets = [e.metrics for e in entries]
    with style.style():
        figs = {}
        if ok:
            results = [e.result for e in ok]
            labels = [e.label for e in ok]
            # one law at increasing gamma: an ordered palette, not the controllers' colours
            colours = style.sequence(len(ok))
            figs["z_norm"] = figures.z_norm(results, labels, colours)
            figs["attenuation"] = figures.attenuation(results, labels, colours)
        figs["ratio"] = ratio_against_gamma(gammas, mets)
        figs["effort"] = effort_against_gamma(gammas, mets)
        return {name: write_figure(directory / f"gamma_{name}", fig, formats=formats, dpi=dpi,
                                   **figures.SAVE)[0]
                for name, fig in figs.items()}


def pareto_figure(entries, layers: dict):
    """The Pareto trade-offs: tracking after T_s against peak torque and against the local
    bandwidth, one marker per law in its colour, filled on the front (layer 1), log axes.
    Runs without the four objectives (stopped, diverged) are not drawn."""
    fig, axes = plt.subplots(1, 2, figsize=(7.0, 3.6), layout="constrained", sharey=True)
    handles = []
    for e in entries:
        point = objectives(e.document())
        if point is None:
            continue
        error, peak, _, omega = point
        front = layers.get(e.label) == 1
        look = style.marker_style(e.label)
        for ax, x in zip(axes, (peak, omega), strict=True):
            line, = ax.plot([x], [error], linestyle="none", ms=7, mew=1.5, label=e.label,
                            mfc=look["color"] if front else "white", **look)
        handles.append(line)
    axes[0].set_xlabel(r"peak $|\tau_n|$, worst joint (N m)")
    axes[1].set_xlabel(r"bandwidth $\omega_{max}$ (rad/s)")
    axes[1].set_xscale("log")
    axes[0].set_ylabel(r"max $|x_1|$ after $T_s$, worst joint (rad)")
    axes[0].set_yscale("log")
    figures.legend_below(fig, handles, title="filled: Pareto front (layer 1)",
                         title_fontsize="small")
    fig.suptitle("Trade-offs of the laws (lower left is better)")
    return fig


def comparison_figures(entries, layers: dict, directory: Path, formats=style.DEFAULT_FORMATS,
                       dpi=style.DEFAULT_DPI) -> dict[str, Path]:
    """The Pareto figure, written in every format of ``formats``; its path in the first."""
    with style.style():
        fig = pareto_figure(entries, layers)
        return {"pareto": write_figure(Path(directory) / "pareto", fig,
                                       formats=style.formats(formats), dpi=style.dpi(dpi),
                                       **figures.SAVE)[0]}
