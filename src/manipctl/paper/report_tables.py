"""The report's tables of one comparison study: the Pareto table of the laws, the detail
table, the gains and where they come from, each law's departures from its source, and the
gamma study; ``cell`` is how a metric reads in them.

Layer: ``manipctl.paper``, above ``compare`` (a gains' origin), ``ranking`` and
``verdicts``; imports ``controllers`` and ``config`` of the core. Used by ``report``.
"""

from __future__ import annotations

import inspect
import math
import sys

from .. import controllers
from ..config import as_table
from .compare import origin
from .document import Table
from .ranking import layer_of, ranked, status_text
from .verdicts import g, worst

#: the laws with a page in docs/laws/
LAW_PAGES = ("ftnhc", "ftnhc-ppc-guarded", "hinf-chen1994", "ntsm-feng2002", "atntsm",
             "fast-tsm-yu2005", "nftsm-yang2011", "ppc-br2014", "ctc")


def cell(m: dict, key: str, how=None) -> str:
    v = m.get(key)
    if v is None:
        return "-"
    if how == "worst":
        w = worst(v)
        return g(w) if math.isfinite(w) else "-"
    if how == "sum":
        return g(sum(x for x in v if x is not None))
    if how == "list":
        return ", ".join(g(x, 3) for x in v)
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return g(v)
    return str(v)


def _peak(m: dict) -> str:
    peaks, times = m.get("max_abs_torque") or [], m.get("peak_torque_time") or []
    if not peaks or None in peaks:
        return "-"
    return ", ".join(f"{g(p, 3)} ({g(t, 3)} s)" for p, t in zip(peaks, times, strict=True))


def _montecarlo(rob, label) -> str:
    mc = (rob.montecarlo if rob else {}).get(label)
    if not mc or not mc.get("simulated"):
        return "-"
    return f"{100.0 * mc['kept'] / mc['simulated']:.0f}% of {mc['simulated']}"


def main_table(study) -> Table:
    """The comparison: every law, layer by layer of the Pareto front."""
    from .robustness import SAMPLING_RATE

    rob = study.robustness
    layers = layer_of(study.entries)
    rows = []
    for e in ranked(study.entries):
        m = e.document()
        sampled = (rob.sampled if rob else {}).get(e.label)
        rows.append((str(layers[e.label]) if layers[e.label] else "not ranked", e.label,
                     status_text(m, short=True), cell(m, "meets_specification"),
                     cell(m, "max_abs_error_after_Ts", "worst"), _peak(m),
                     cell(m, "torque_tv_rate", "worst"), cell(m, "omega_max"),
                     status_text(sampled, short=True) if sampled else "-",
                     _montecarlo(rob, e.label), cell(m, "chattering"),
                     cell(m, "l2_gain_ratio")))
    return Table(("Pareto layer", "controller", "status", "meets the letter's spec",
                  "max|x1| after T_s (rad)", "peak |tau_n| (N m) (at s)", "TV rate (N m/s)",
                  "bandwidth omega_max (rad/s)", f"{SAMPLING_RATE / 1000:g} kHz ZOH",
                  "Monte Carlo: funnel kept", "chattering", "L2 ratio, z = [w1 x1; w2 x2]"),
                 tuple(rows))


def detail_table(study) -> Table:
    rows = []
    for e in ranked(study.entries):
        m = e.document()
        settle = (cell(m, "settling_time", "worst") if m.get("horizon_reached")
                  else f"n/a ({status_text(m, short=True)})")
        rows.append((e.label, cell(m, "rms_error_after_Ts", "worst"), settle,
                     cell(m, "first_violation_time"), cell(m, "control_energy_transient", "sum"),
                     cell(m, "control_energy_steady", "sum"),
                     cell(m, "max_abs_error_fault_window", "worst"),
                     cell(m, "position_gain_max"), cell(m, "omega_max_after_Ts")))
    return Table(("controller", "RMS x1 after T_s (rad)", "settling (s)",
                  "first funnel exit (s)", "energy on [0, T_s)", "energy on [T_s, end]",
                  "fault window max|x1| (rad)", "position gain max (N m/rad)",
                  "omega_max after T_s (rad/s)"), tuple(rows))


def gains_table(study) -> Table:
    rows = []
    for e in study.entries:
        ctrl = controllers.get(e.controller)
        values = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                           for k, v in as_table(e.scenario.gains(e.controller)).items())
        law = ctrl.title + (f" -- {ctrl.stand_in_note}" if ctrl.stand_in_note else "")
        rows.append((e.label, law, ctrl.source, values, origin(e.law, e.scenario)))
    return Table(("controller", "law", "source", "gains", "gains from"), tuple(rows))


def departures(controller) -> str:
    """The departures from its source that a law states: the paragraph of its module's
    docstring that starts with "Departures:" (the one place they are written), or ""."""
    module = sys.modules.get(getattr(controller.law, "py_func", controller.law).__module__)
    for para in inspect.cleandoc(getattr(module, "__doc__", None) or "").split("\n\n"):
        if para.startswith(("Departures", "Departure")) and ":" in para:
            return " ".join(para.split()).split(":", 1)[1].strip()
    return ""


def departures_table(study) -> Table:
    rows = []
    for e in study.entries:
        ctrl = controllers.get(e.controller)
        text = departures(ctrl) or ("none: the letter's law" if ctrl.source.startswith(
            "the letter") else ctrl.source)
        rows.append((e.label, text, f"docs/laws/{e.controller}.md"
                     if e.controller in LAW_PAGES else "-"))
    return Table(("controller", "departures from the source (the law's docstring)", "page"),
                 tuple(rows))


def gamma_table(study) -> Table:
    rows = []
    for e in study.gammas:
        m = e.document()
        own = m.get("law") or {}
        rows.append((e.label, status_text(m, short=True),
                     cell(m, "max_abs_error_after_Ts", "worst"),
                     cell(own, "z_rms"), cell(own, "z_rms_after_Ts"),
                     cell(own, "l2_gain_ratio"), cell(own, "l2_lemma1_bound"),
                     cell(own, "l2_ratio_above_gamma_until"),
                     cell(m, "max_abs_torque", "list"), cell(m, "control_energy", "sum"),
                     cell(m, "torque_tv_rate", "worst"), cell(m, "omega_max")))
    return Table(("run", "status", "max|x1| after T_s", "RMS |z|", "RMS |z| after T_s",
                  "L2 ratio", "Lemma-1 bound", "ratio > gamma until (s)", "peak |tau|",
                  "energy", "TV rate", "omega_max (rad/s)"), tuple(rows))
