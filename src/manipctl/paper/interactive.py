"""The report's zoomable figures (Plotly): the tracking errors inside the funnel, the
commanded torques and the Pareto trade-offs, each law in the colour, dashes and marker of
its static figures (``style``). report.html embeds plotly.js once and each figure as JSON
(``document.Interactive``); the static PNG/PDF figures stay for print.

Layer: ``manipctl.paper``, beside ``plots``; imports the results layer (``figures``: the
decimation of a line), ``style``, ``extras``, ``ranking`` (the Pareto objectives) and
``document`` (its blocks), and plotly (the ``report`` extra) inside its functions. Used by
``report``.
"""

from __future__ import annotations

import numpy as np

from .. import figures, style
from ..extras import MissingExtra, require
from .document import Heading, Interactive, Para
from .ranking import layer_of, objectives

#: points per trace (min/max decimation: a chattering band survives); float32 on the wire
POINTS = 1500
#: matplotlib's marker -> Plotly's symbol
SYMBOLS = {"o": "circle", "s": "square", "^": "triangle-up", "v": "triangle-down",
           "D": "diamond", "P": "cross", "X": "x", "*": "star", "<": "triangle-left",
           ">": "triangle-right", "p": "pentagon", "d": "diamond-tall", "8": "octagon",
           "|": "line-ns", "H": "hexagon2", None: "hexagon2"}


def plotly():
    """plotly's graph_objects and subplots, or ``MissingExtra`` naming the report extra."""
    require("report", "plotly")
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    return go, make_subplots


def available() -> str | None:
    """None where plotly imports, else the one-line hint that installs it."""
    try:
        plotly()
    except MissingExtra as err:
        return str(err)
    return None


def section(study) -> list:
    """The report's blocks of one study's zoomable figures (or, without plotly, the line
    that installs it): tracking errors, torques, the Pareto trade-offs."""
    hint = available()
    if hint is not None:
        return [Heading("Zoomable figures", 3),
                Para(f"Not in this report: {hint}. The static figures below are.")]
    shown = [e for e in study.entries if e.result is not None and e.result.t.size > 1]
    if not shown:
        return []
    return [Heading("Zoomable figures", 3),
            Para("Drag to zoom, double-click to reset, click a law in the legend to hide it "
                 "(in every panel); the buttons zoom on the time after T_s. Each law has "
                 "the colour and line pattern of the static figures."),
            Interactive(per_joint(shown, "error"), "tracking errors x1 inside the funnel"),
            Interactive(per_joint(shown, "torque"), "commanded torques tau_n"),
            Interactive(pareto(study.entries, layer_of(study.entries)),
                        "tracking after T_s against peak torque and against the local "
                        "bandwidth; filled markers: the Pareto front")]


def plotly_js() -> str:
    """plotly.js itself, to embed once in a self-contained page (no network)."""
    from plotly.offline import get_plotlyjs

    return get_plotlyjs()


def dash(pattern) -> str:
    """A matplotlib line style (``style.pattern``'s dashes) as Plotly's ``dash``: "solid",
    or the on/off lengths in pixels (matplotlib's are in line widths)."""
    if pattern in ("-", "solid"):
        return "solid"
    _, seq = pattern
    return ", ".join(f"{1.4 * x:.3g}px" for x in seq) if seq else "solid"


def _line(label: str, controller: str) -> dict:
    dashes, marker = style.pattern(controller)
    return {"color": style.colour(controller), "dash": dash(dashes), "width": 1.4}


def _series(r, values, j):
    t, y = figures.decimate(np.asarray(r.t), np.asarray(values[:, j]), POINTS)
    return t.astype(np.float32), y.astype(np.float32)


def per_joint(entries, kind: str):
    """The tracking errors (``kind`` "error", with the funnel) or the commanded torques
    ("torque") of every entry, a panel per joint; a law's traces share a legend entry (a
    click hides it in every panel); buttons to zoom on the time after T_s."""
    go, make_subplots = plotly()
    runs = [e for e in entries if e.result is not None and e.result.t.size > 1]
    ref = max((e.result for e in runs), key=lambda r: r.t.size)
    n = ref.dof
    unit = "rad" if kind == "error" else "N m"
    fig = make_subplots(rows=n, cols=1, shared_xaxes=True, vertical_spacing=0.04,
                        subplot_titles=[f"joint {j + 1}" for j in range(n)])
    for j in range(n):
        if kind == "error":
            t, rho = _series(ref, ref.rho, j)
            for sign, show in ((1, j == 0), (-1, False)):
                fig.add_trace(go.Scatter(x=t, y=sign * rho, name="funnel ±rho",
                                         legendgroup="funnel", showlegend=show,
                                         line={"color": "#737373", "width": 1},
                                         hoverinfo="skip"), row=j + 1, col=1)
        for e in runs:
            r = e.result
            t, y = _series(r, r.e if kind == "error" else r.tau, j)
            fig.add_trace(go.Scatter(x=t, y=y, name=e.label, legendgroup=e.label,
                                     showlegend=j == 0, line=_line(e.label, r.controller),
                                     hovertemplate=f"{e.label}<br>t = %{{x:.4g}} s<br>"
                                                   f"%{{y:.4g}} {unit}<extra></extra>"),
                          row=j + 1, col=1)
        symbol = "x_1" if kind == "error" else "tau"
        fig.update_yaxes(title_text=f"{symbol},{j + 1} ({unit})", row=j + 1, col=1,
                         exponentformat="power")
    fig.update_xaxes(title_text="t (s)", row=n, col=1)
    title = ("Tracking errors in the funnel" if kind == "error"
             else "Commanded torques tau_n")
    _zoom_buttons(fig, ref, kind)
    return _layout(fig, title, 260 * n + 140)


def _zoom_buttons(fig, ref, kind: str) -> None:
    """Two buttons: the whole run, and from 0.8 T_s on (the errors then on the funnel's
    final width, as the static zoom figure)."""
    t_s = ref.scenario.settle_time()
    horizon = ref.scenario.sim.horizon
    late = {"xaxis.range": [0.8 * t_s, horizon]}
    if kind == "error":
        for j in range(ref.dof):
            top = 1.6 * float(ref.rho[-1, j])
            late[f"yaxis{'' if j == 0 else j + 1}.range"] = [-top, top]
    else:
        for j in range(ref.dof):
            late[f"yaxis{'' if j == 0 else j + 1}.autorange"] = True
    whole = {"xaxis.autorange": True,
             **{f"yaxis{'' if j == 0 else j + 1}.autorange": True for j in range(ref.dof)}}
    fig.update_layout(updatemenus=[{
        "type": "buttons", "direction": "left", "x": 0.0, "y": 1.0, "xanchor": "left",
        "yanchor": "bottom", "pad": {"b": 28}, "showactive": True,
        "buttons": [{"label": "whole run", "method": "relayout", "args": [whole]},
                    {"label": f"after T_s = {t_s:g} s", "method": "relayout",
                     "args": [late]}]}])


def pareto(entries, layers: dict):
    """The Pareto trade-offs: tracking after T_s against peak torque and against the local
    bandwidth, a marker per law (filled on the front), log axes; hover names the law."""
    go, make_subplots = plotly()
    fig = make_subplots(rows=1, cols=2, shared_yaxes=True, horizontal_spacing=0.06)
    for e in entries:
        point = objectives(e.document())
        if point is None:
            continue
        error, peak, _, omega = point
        look = style.marker_style(e.label)
        front = layers.get(e.label) == 1
        marker = {"symbol": SYMBOLS.get(look["marker"], "circle") + ("" if front else "-open"),
                  "color": look["color"], "size": 11, "line": {"width": 1.5,
                                                               "color": look["color"]}}
        for col, x, what in ((1, peak, "peak |tau_n| %{x:.4g} N m"),
                             (2, omega, "omega_max %{x:.4g} rad/s")):
            fig.add_trace(go.Scatter(x=[x], y=[error], mode="markers", name=e.label,
                                     legendgroup=e.label, showlegend=col == 1, marker=marker,
                                     hovertemplate=f"{e.label} (layer {layers.get(e.label)})"
                                                   f"<br>{what}<br>max |x1| after T_s "
                                                   "%{y:.3g} rad<extra></extra>"),
                          row=1, col=col)
    fig.update_xaxes(title_text="peak |tau_n|, worst joint (N m)", row=1, col=1)
    fig.update_xaxes(title_text="bandwidth omega_max (rad/s)", type="log", row=1, col=2)
    fig.update_yaxes(type="log", exponentformat="power")          # both panels
    fig.update_yaxes(title_text="max |x1| after T_s, worst joint (rad)", row=1, col=1)
    return _layout(fig, "Trade-offs of the laws (lower left is better; filled: the Pareto "
                        "front)", 540, legend_y=-0.24)


def _layout(fig, title: str, height: int, legend_y: float = -0.12) -> str:
    """The figure as the JSON report.html embeds (no template: a small page; arrays as
    base64 float32)."""
    fig.update_layout(template="none", title={"text": title, "x": 0.5}, height=height,
                      margin={"l": 70, "r": 20, "t": 90, "b": 50},
                      legend={"orientation": "h", "y": legend_y, "yanchor": "top"},
                      font={"size": 12}, hovermode="closest")
    return fig.to_json(validate=False)
