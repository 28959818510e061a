"""The rules of the letter's claims and of the implementation checks: each a function of an
``Evidence`` returning a ``Verdict`` (see ``claims`` for what each claim states and where).

Layer: ``manipctl.paper``, above ``verdicts`` and ``ranking``; imports ``controllers`` (the
stand-ins, inside ``stand_ins``) and the foundation (``metrics`` through ``verdicts``).
Used by ``claims``.
"""

from __future__ import annotations

import math

from .ranking import status_text
from .verdicts import (
    CAVEAT,
    FAILS,
    HOLDS,
    NOT_CHECKED,
    Evidence,
    Verdict,
    family,
    g,
    kept,
    ran,
    ratio,
    worst,
)

#: how much worse than the best (or the median) comparison law still counts as a caveat
TOLERANCE = 1.25
#: the relative difference of convergence times within which two laws count as equally fast
SAME_SPEED = 0.05
#: the convergence measure of 'faster' (``compare.comparison_metrics``): per joint, the time
#: from which |x1_i| <= 2 rho_T for good; the funnel does not force it (rho reaches 2 rho_T
#: only just before T_s), unlike a band the funnel's own width passes through early
REACH = "time_within_2rhoT"


def stand_ins() -> tuple[str, ...]:
    """The controllers that stand in for a comparison law of the letter
    (``Controller.stand_in_for``)."""
    from .. import controllers

    return tuple(name for name, c in controllers.registry().items() if c.stand_in_for)


def _montecarlo_text(mc: dict) -> str:
    return f"kept in {mc.get('kept', 0)} of {mc.get('simulated', 0)} Monte Carlo draws"


# --------------------------------------------------------------------------- claims
def funnel_kept(ev: Evidence) -> Verdict:
    values = {}
    for k, m in ev.controllers.items():
        text = status_text(m)
        if kept(m):
            text += f" (margin {g(m.get('min_funnel_margin'))} rad)"
        if k in ev.montecarlo:
            text += "; " + _montecarlo_text(ev.montecarlo[k])
        if k in ev.sampled:
            text += f"; sampled: {status_text(ev.sampled[k], short=True)}"
        values[k] = text
    if ev.long_run is not None:
        values[f"{ev.reference}, {ev.long_horizon:g} s"] = status_text(ev.long_run)
    if ev.long_run_fine is not None:
        values[f"{ev.reference}, {ev.long_horizon:g} s at dt/2"] = status_text(ev.long_run_fine)
    for rate, m in ev.ladder.items():
        values[f"{ev.reference}, sampled at {rate:g} Hz"] = status_text(m)
    m = ev.ref
    if not kept(m):
        return Verdict(FAILS, values, f"{ev.reference} leaves the funnel "
                       f"({status_text(m)}).")
    long_left = ev.long_run is not None and not kept(ev.long_run)
    if long_left and (ev.long_run_fine is None or not kept(ev.long_run_fine)):
        return Verdict(FAILS, values, f"{ev.reference} keeps the funnel over the scenario's "
                       f"horizon but not over {ev.long_horizon:g} s: "
                       f"{status_text(ev.long_run)}"
                       + (" (and at half the step)." if ev.long_run_fine else "."))
    caveats, unchecked = [], []
    if long_left:
        gain = ev.long_run.get("final_adaptive_gain")
        caveats.append(f"over {ev.long_horizon:g} s it {status_text(ev.long_run)} at the "
                       f"scenario's step but keeps it at half the step: its adaptive gain "
                       + (f"(eta = {g(max(gain))} there) " if gain else "")
                       + "outgrows what the integration step resolves, the same loss as "
                       "under sampled control")
    margin = m.get("min_funnel_margin") or 0.0
    if margin < 0.1 * ev.rho_T:
        caveats.append(f"the smallest margin {g(margin)} rad is under 10% of rho_T = "
                       f"{g(ev.rho_T)} rad")
    mc = ev.montecarlo.get(ev.reference)
    if mc is None:
        unchecked.append("Monte Carlo")
    elif mc.get("kept", 0) < mc.get("simulated", 0) or not mc.get("simulated"):
        lost = mc.get("simulated", 0) - mc.get("kept", 0)
        caveats.append(f"{lost} of {mc.get('simulated', 0)} Monte Carlo draws leave the "
                       f"funnel (failure rate {g(100.0 * lost / max(mc.get('simulated', 1), 1))}"
                       f"%)")
    failing = [rate for rate, r in ev.ladder.items() if not kept(r)]
    if not ev.ladder:
        unchecked.append("sampled-data control")
    elif failing:
        rate = max(failing)
        caveats.append(f"sampled with zero-order hold it leaves the funnel at rates up to "
                       f"{rate:g} Hz ({status_text(ev.ladder[rate])})")
    if ev.long_run is None:
        unchecked.append(f"the {ev.long_horizon:g} s horizon")
    if unchecked:
        caveats.append("not checked: " + ", ".join(unchecked))
    if caveats:
        return Verdict(CAVEAT, values, f"{ev.reference} keeps the funnel in the scenario's "
                       "run, but " + "; ".join(caveats) + ".")
    return Verdict(HOLDS, values, f"{ev.reference} stays inside +-rho on every joint for the "
                   f"whole run (smallest margin {g(margin)} rad), over {ev.long_horizon:g} s, "
                   f"in every Monte Carlo draw and at every sampling rate tried.")


#: a peak torque that grows by at least this factor at each halving of dt grows without bound
UNBOUNDED = 1.5


def step_refinement(label: str, refined: list) -> tuple[str, str]:
    """(the step-refinement column of an a-priori setting that was left, the verdict's
    sentence on it): the run at dt, dt/2, dt/4 (``robustness.refined``). An exit that stays
    (within two of the coarse steps) while the peak torque grows by ``UNBOUNDED`` at each
    halving: the continuous law needs unbounded torque there (the law's limit, not the
    integrator's); an exit that moves with the step: the integrator's."""
    if len(refined) < 2:
        return "", ""
    exits, peaks = [r["exit"] for r in refined], [r["peak"] for r in refined]
    if None in exits or None in peaks:        # a run stopped before it recorded a torque
        return (f"step refinement: exit {' / '.join(g(e) for e in exits)} s, peak |tau| "
                f"{' / '.join(g(p) for p in peaks)} N m", "")
    steps = ", ".join(f"dt/{round(refined[0]['dt'] / r['dt'])}" if i else "dt"
                      for i, r in enumerate(refined))
    column = (f"step refinement ({steps}): exit {' / '.join(g(e) for e in exits)} s, peak "
              f"|tau| {' / '.join(g(p) for p in peaks)} N m")
    stays = max(exits) - min(exits) <= 2 * refined[0]["dt"]
    grows = all(b >= UNBOUNDED * a for a, b in zip(peaks, peaks[1:], strict=False))
    if stays and grows:
        return column, (f"at {label} the run leaves the funnel at {g(exits[0])} s whatever "
                        f"dt ({steps}) while its peak torque grows as dt shrinks "
                        f"({' -> '.join(g(p) for p in peaks)} N m): the continuous law needs "
                        f"unbounded torque there")
    if not stays:
        return column, (f"at {label} the exit moves with the step ({' -> '.join(map(g, exits))}"
                        f" s): the integrator's limit, not only the law's")
    return column, (f"at {label} the exit ({g(exits[0])} s) and the peak torque stay put as "
                    f"dt shrinks: the law's own result")


def prescribed_accuracy(ev: Evidence) -> Verdict:
    """Every specification (rho_T, T_s) tried is met: the run keeps the funnel to the
    horizon and ends within its own rho_T after its own T_s. A setting that was left says
    how its exit and peak torque move with the step (``step_refinement``)."""
    values, failed, unchecked, notes = {}, [], [], []
    for item in ev.apriori:
        m = item["metrics"]
        label = f"rho_T={item['rho_T']:g}, T_s={item['T_s']:g}"
        err = worst(m.get("max_abs_error_after_Ts"))
        column, note = step_refinement(label, item.get("refined") or [])
        values[label] = status_text(m) + (f"; max|x1| after T_s {g(err)} rad"
                                          if math.isfinite(err) else "") + (
            f"; {column}" if column else "")
        notes += [note] if note else []
        if m.get("horizon_reached") and not math.isfinite(err):
            unchecked.append(label)
        elif not (kept(m) and err < item["rho_T"]):
            failed.append(label)
    if not ev.apriori:
        return Verdict(CAVEAT, values, "no specification was varied (no a-priori runs).")
    if failed:
        return Verdict(FAILS, values, f"{ev.reference} misses the specification it was "
                       f"given at: {'; '.join(failed)}."
                       + (f" Step refinement: {'; '.join(notes)}." if notes else ""))
    if unchecked:
        return Verdict(CAVEAT, values, "met wherever checked; not checked (T_s beyond the "
                       f"horizon): {'; '.join(unchecked)}.")
    settings = len(ev.apriori)
    return Verdict(HOLDS, values, f"{ev.reference} meets each of the {settings} "
                   "specifications it was given: inside the funnel to the horizon and within "
                   "rho_T after T_s.")


def faster_convergence(ev: Evidence) -> Verdict:
    def reach(m) -> float:
        return worst(m.get(REACH))

    def text(m) -> str:
        return f"{g(reach(m))} s" if math.isfinite(reach(m)) else "never within 2 rho_T"

    values = {k: (text(m) if ran(m) else f"not compared ({status_text(m)})")
              for k, m in ev.controllers.items()}
    rule = f"the time from which max_i |x1_i| <= 2 rho_T = {g(2 * ev.rho_T)} rad for good"
    rivals = {k: reach(m) for k, m in ev.rivals().items()}
    if not rivals:
        return Verdict(NOT_CHECKED, values, "no comparison law reached the horizon."
                       + ev.dropped())
    mine = reach(ev.ref)
    if not ran(ev.ref) or not math.isfinite(mine):
        return Verdict(FAILS, values, f"{ev.reference} never stays within 2 rho_T ({rule}).")
    nxt = min(rivals.values())
    best = min(rivals, key=rivals.get)
    lead = (nxt - mine) / mine if mine > 0 else math.inf
    how = (f"{rule}: {ev.reference} {g(mine)} s, the fastest comparison law {best} "
           f"{g(nxt)} s")
    if lead > SAME_SPEED:
        return Verdict(HOLDS, values, f"faster by more than {SAME_SPEED:.0%}: {how}."
                       + ev.dropped())
    if lead < -SAME_SPEED:
        faster = [k for k, t in rivals.items() if (t - mine) / mine < -SAME_SPEED]
        return Verdict(FAILS, values, f"slower by more than {SAME_SPEED:.0%} than "
                       f"{', '.join(faster)}: {how}." + ev.dropped())
    return Verdict(CAVEAT, values, f"as fast as the fastest comparison law within "
                   f"{SAME_SPEED:.0%} either way: {how}." + ev.dropped())


def _energy(m, key: str) -> float:
    e = m.get(key)
    return math.inf if e is None or None in e else float(sum(e))


def _peak_text(m) -> str:
    peaks, times = m.get("max_abs_torque") or [], m.get("peak_torque_time") or []
    if not peaks or None in peaks:
        return "peak -"
    j = max(range(len(peaks)), key=lambda i: peaks[i])
    at = f" at t = {g(times[j], 4)} s" if j < len(times) and times[j] is not None else ""
    return f"peak {g(peaks[j])} N m (joint {j + 1}){at}"


def _median(values) -> float:
    vals = sorted(values)
    mid = len(vals) // 2
    return vals[mid] if len(vals) % 2 else 0.5 * (vals[mid - 1] + vals[mid])


def _family_median(runs: dict, value) -> float:
    """The median over law families of each family's median of ``value``."""
    by_family: dict = {}
    for m in runs.values():
        by_family.setdefault(family(m), []).append(value(m))
    return _median([_median(v) for v in by_family.values()])


def control_effort(ev: Evidence) -> Verdict:
    windows = (("control_energy_transient", "[0, T_s)"), ("control_energy_steady",
                                                          "[T_s, end]"))
    values = {k: ", ".join(f"E{w} = {g(_energy(m, key))}" for key, w in windows)
              + f" N^2 m^2 s; {_peak_text(m)}" for k, m in ev.controllers.items()}
    rivals = ev.keepers()
    if not rivals:
        return Verdict(NOT_CHECKED, values, "no comparison law kept the funnel: no effort to "
                       "compare with.")
    within, ratios = [], []
    for key, w in windows:
        median = _family_median(rivals, lambda m, key=key: _energy(m, key))
        ratio = _energy(ev.ref, key) / median if median > 0 else math.inf
        ratios.append(f"{g(ratio)}x the median on {w}")
        within.append(ratio <= TOLERANCE)
    gone = [f"{k} ({status_text(m)})" for k, m in ev.others().items() if k not in rivals]
    how = (f"{ev.reference} uses {' and '.join(ratios)} of the comparison laws that kept "
           f"the funnel (one value per law family; energy int |tau_n|^2 dt, summed over "
           f"joints); {_peak_text(ev.ref)}"
           + (f". Not compared (did not keep the funnel): {', '.join(gone)}" if gone else ""))
    if all(within):
        return Verdict(HOLDS, values, how + ".")
    if any(within):
        return Verdict(CAVEAT, values, f"more than {TOLERANCE:g}x the median in one window: "
                       + how + ".")
    return Verdict(FAILS, values, f"more than {TOLERANCE:g}x the median in both windows: "
                   + how + ".")


def _own(m) -> dict:
    """The letter's own metrics of a run of its law (z = [w1 x1; w2 xi]: "law")."""
    return m.get("law") or {}


def _l2_text(m) -> str:
    m = _own(m)
    ratio, gamma = m.get("l2_gain_ratio"), m.get("gamma")
    if ratio is None or gamma is None:
        return "no ratio (run did not complete)"
    above = m.get("l2_ratio_above_gamma_until")
    exceeds = m.get("l2_ratio_exceeds_bound_at")
    return (f"final {g(ratio)} vs gamma {g(gamma)}; above gamma until {g(above, 3)} s; "
            f"Lemma-1 bound {g(m.get('l2_lemma1_bound'))}"
            + (f", exceeded at {g(exceeds, 3)} s" if exceeds is not None else
               ", never exceeded"))


def _own_runs(ev: Evidence) -> dict:
    """The letter's law: the scenario's run and every gamma-study run."""
    runs = {ev.reference: ev.ref}
    runs.update({f"{ev.reference}, gamma={gm:g}": m for gm, m in sorted(ev.gamma.items())})
    return runs


def _ends_above(m) -> bool:
    m = _own(m)
    r, gamma = m.get("l2_gain_ratio"), m.get("gamma")
    return r is None or gamma is None or r >= gamma


def l2_raw(ev: Evidence) -> Verdict:
    runs = _own_runs(ev)
    values = {k: _l2_text(m) for k, m in runs.items()}
    long_runs = {f"{ev.reference}, gamma={gm:g}, {ev.l2_horizon:g} s": m
                 for gm, m in sorted(ev.gamma_long.items())}
    values.update({k: _l2_text(m) for k, m in long_runs.items()})
    ends_above = [k for k, m in runs.items() if _ends_above(m)]
    long_above = [k for k, m in long_runs.items() if _ends_above(m)]
    def above_until(items):
        return [f"{k} until {g(_own(m)['l2_ratio_above_gamma_until'], 3)} s"
                for k, m in items.items()
                if not _ends_above(m) and _own(m).get("l2_ratio_above_gamma_until") is not None]

    early = above_until({**runs, **long_runs})
    if long_above:
        return Verdict(FAILS, values, f"the raw ratio is still above gamma at "
                       f"{ev.l2_horizon:g} s for: " + ", ".join(long_above) + ".")
    if ends_above and not long_runs:
        return Verdict(FAILS, values, "the raw ratio is still above gamma at the horizon for: "
                       + ", ".join(ends_above) + " (not checked over a longer horizon).")
    if ends_above:
        return Verdict(CAVEAT, values, "the verdict depends on the horizon: the raw ratio is "
                       "above gamma at the scenario's horizon for " + ", ".join(ends_above)
                       + f", but below it at {ev.l2_horizon:g} s in every run (above gamma "
                       + "; ".join(above_until(long_runs)) + "): the bound holds in the limit "
                       "of a long run, not over every horizon.")
    if early:
        return Verdict(CAVEAT, values, "the raw ratio ends below gamma in every run of the "
                       "letter's law, but is above gamma early: " + "; ".join(early) + ".")
    return Verdict(HOLDS, values, "the raw ratio stays below gamma at all times in every run "
                   "of the letter's law" + (f", over {ev.l2_horizon:g} s too."
                                            if long_runs else "."))


def _monotone(pairs, increasing=True) -> bool:
    vals = [v for _, v in sorted(pairs)]
    if any(not math.isfinite(v) for v in vals):
        return False
    return all((b > a) if increasing else (b < a) for a, b in zip(vals, vals[1:], strict=False))


def gamma_smaller_z(ev: Evidence) -> Verdict:
    if len(ev.gamma) < 2:
        return Verdict(CAVEAT, {}, "no gamma study in this report.")
    z = {gm: float(_own(m).get("z_rms") or math.inf) for gm, m in ev.gamma.items()}
    zl = {gm: float(_own(m).get("z_rms_after_Ts") or math.inf) for gm, m in ev.gamma.items()}
    e = {gm: worst(m.get("max_abs_error_after_Ts")) for gm, m in ev.gamma.items()}
    values = {f"gamma={gm:g}": f"RMS |z| {g(z[gm])}, after T_s {g(zl[gm])}, max|x1| after "
              f"T_s {g(e[gm])} rad" for gm in sorted(ev.gamma)}
    a, b = _monotone(z.items()), _monotone(zl.items())
    if a and b:
        return Verdict(HOLDS, values, "RMS |z| (whole run and after T_s) grows with gamma.")
    if a or b:
        which = "the whole run" if a else "after T_s"
        return Verdict(CAVEAT, values, f"RMS |z| grows with gamma only over {which}.")
    return Verdict(FAILS, values, "RMS |z| is not monotone in gamma.")


def gamma_more_effort(ev: Evidence) -> Verdict:
    if len(ev.gamma) < 2:
        return Verdict(CAVEAT, {}, "no gamma study in this report.")
    peak = {gm: worst(m.get("max_abs_torque")) for gm, m in ev.gamma.items()}
    energy = {gm: _energy(m, "control_energy") for gm, m in ev.gamma.items()}
    tv = {gm: worst(m.get("torque_tv_rate")) for gm, m in ev.gamma.items()}
    values = {f"gamma={gm:g}": f"peak {g(peak[gm])} N m, E = {g(energy[gm])}, TV rate "
              f"{g(tv[gm])} N m/s" for gm in sorted(ev.gamma)}
    lo, hi = min(ev.gamma), max(ev.gamma)
    how = (f"peak x{g(ratio(peak[lo], peak[hi]))}, energy "
           f"x{g(ratio(energy[lo], energy[hi]))} from gamma={hi:g} to gamma={lo:g}")
    a = _monotone(peak.items(), increasing=False)
    b = _monotone(energy.items(), increasing=False)
    if a and b:
        return Verdict(HOLDS, values, f"effort grows as gamma shrinks: {how}.")
    if a or b:
        return Verdict(CAVEAT, values, f"only the {'peak' if a else 'energy'} grows "
                       f"monotonically as gamma shrinks: {how}.")
    if peak[lo] == max(peak.values()) and energy[lo] == max(energy.values()):
        return Verdict(CAVEAT, values, f"not monotone in gamma, but the smallest gamma costs "
                       f"the most: {how}.")
    return Verdict(FAILS, values, f"effort is not monotone in gamma: {how}.")


def fault_sensitivity(m, without) -> float:
    """max|x1| in the fault window with the faults over the same window's without them
    (worst joints); inf where either is missing."""
    a, b = worst(m.get("max_abs_error_fault_window")), worst(without)
    return a / b if math.isfinite(a) and math.isfinite(b) and b > 0 else math.inf


def robust_to_faults(ev: Evidence) -> Verdict:
    onsets = ev.ref.get("fault_onsets") or []
    sens = {k: fault_sensitivity(m, ev.faultless[k]) for k, m in ev.controllers.items()
            if k in ev.faultless and ran(m)}
    values = {k: (f"max|x1| {g(worst(m.get('max_abs_error_fault_window')))} rad with the "
                  f"faults, {g(worst(ev.faultless.get(k)))} rad without, in the 1 s after the "
                  f"last fault onset: sensitivity {g(sens.get(k, math.inf))}"
                  if k in sens else f"not compared ({status_text(m)})")
              for k, m in ev.controllers.items()}
    if not onsets:
        return Verdict(NOT_CHECKED, values, "the scenario has no faults.")
    when = ", ".join(f"{t:g} s" for t in onsets)
    if not kept(ev.ref):
        return Verdict(FAILS, values, f"{ev.reference} leaves the funnel (faults at {when}): "
                       f"{status_text(ev.ref)}.")
    mine = sens.get(ev.reference, math.inf)
    # against the laws that kept the funnel: a law whose error is its tracking failure is
    # barely moved by the faults, which says nothing of its robustness
    rivals = {k: v for k, v in sens.items() if k in ev.keepers() and math.isfinite(v)}
    gone = [k for k in ev.others() if k not in rivals]
    apart = f" Not compared: {', '.join(gone)} (left the funnel or no run without faults)." \
        if gone else ""
    if not math.isfinite(mine) or not rivals:
        return Verdict(NOT_CHECKED, values, f"{ev.reference} keeps the funnel through the "
                       f"faults at {when}; no fault sensitivity to compare (the runs without "
                       "faults are missing, or no comparison law kept the funnel)." + apart)
    best = min(rivals, key=rivals.get)
    how = (f"fault sensitivity (the fault window's max|x1| with the faults over the same "
           f"without them) {g(mine)} against {g(rivals[best])} for the least sensitive "
           f"comparison law, {best}")
    if mine <= rivals[best]:
        return Verdict(HOLDS, values, f"{ev.reference} keeps the funnel through the faults "
                       f"at {when} and is the least sensitive to them: {how}." + apart)
    if mine <= TOLERANCE * rivals[best]:
        return Verdict(CAVEAT, values, f"{ev.reference} keeps the funnel through the faults "
                       f"at {when}, within {TOLERANCE:g}x of the least sensitive law: {how}."
                       + apart)
    return Verdict(FAILS, values, f"{ev.reference} keeps the funnel through the faults at "
                   f"{when}, but the faults move its error more than {TOLERANCE:g}x as much "
                   f"as they move a comparison law's that kept the funnel: {how}." + apart)


def tracking_accuracy(ev: Evidence) -> Verdict:
    values = {k: (f"{g(worst(m.get('max_abs_error_after_Ts')))} rad (RMS "
                  f"{g(worst(m.get('rms_error_after_Ts')))})" if ran(m) else
                  f"not compared ({status_text(m)})") for k, m in ev.controllers.items()}
    mine = worst(ev.ref.get("max_abs_error_after_Ts"))
    better = [k for k, m in ev.rivals().items()
              if worst(m.get("max_abs_error_after_Ts")) <= mine]
    standing_in = [k for k in stand_ins() if k in ev.rivals()]
    stand_in_better = [k for k in better if k in standing_in]
    if not standing_in:
        return Verdict(NOT_CHECKED, values, "no stand-in for FTHC or ATNTSM reached the "
                       "horizon: the claim is about them." + ev.dropped())
    if not better:
        return Verdict(HOLDS, values, f"{ev.reference} has the smallest max|x1| after T_s."
                       + ev.dropped())
    if not stand_in_better:
        return Verdict(CAVEAT, values, f"better than the stand-ins for FTHC and ATNTSM "
                       f"({', '.join(standing_in)}), but not than {', '.join(better)}."
                       + ev.dropped())
    return Verdict(FAILS, values, f"{', '.join(better)} track as well or better after T_s."
                   + ev.dropped())


# ------------------------------------------------------------------ implementation checks
def lemma1_bound(ev: Evidence) -> Verdict:
    if ev.reference not in ev.controllers:
        return Verdict(CAVEAT, {}, f"{ev.reference} was not run.")
    runs = _own_runs(ev)
    values = {k: _l2_text(m) for k, m in runs.items()}
    broken = [k for k, m in runs.items()
              if _own(m).get("l2_ratio_exceeds_bound_at") is not None
              or _own(m).get("l2_gain_ratio") is None]
    if broken:
        return Verdict(FAILS, values, "the raw ratio exceeds the Lemma-1 bound in: "
                       + ", ".join(broken) + ".")
    return Verdict(HOLDS, values, "in every run of the letter's law the running ratio stays "
                   "below (gamma^2 + (2 V(0) + 2 beta t) / int |w|^2)^(1/2), the integrated "
                   "Lemma 1.")


#: the relative residual below which the dissipation identity counts as satisfied
IDENTITY_TOLERANCE = 1e-3


def chen_dissipation(ev: Evidence) -> Verdict:
    runs = {k: m for k, m in ev.controllers.items()
            if m.get("controller") == "hinf-chen1994" and "dissipation_residual" in _own(m)}
    values = {k: (f"residual {g(_own(m)['dissipation_residual'])}; source's L2 ratio "
                  f"{g(_own(m).get('l2_gain_ratio'))} vs bound {g(_own(m).get('l2_bound'))}; "
                  f"C0 skew-consistent: {'yes' if _own(m).get('skew_consistent') else 'no'}")
              for k, m in runs.items()}
    if not runs:
        return Verdict(CAVEAT, values, "hinf-chen1994 was not run.")
    broken = [k for k, m in runs.items() if _own(m).get("skew_consistent")
              and not abs(_own(m)["dissipation_residual"]) < IDENTITY_TOLERANCE]
    skewless = [k for k, m in runs.items() if not _own(m).get("skew_consistent")]
    if broken:
        return Verdict(FAILS, values, "the dissipation identity of Chen et al.'s Theorem 1 "
                       f"misses by more than {g(IDENTITY_TOLERANCE)} on a plant whose C0 "
                       "is skew-consistent: " + ", ".join(broken) + ".")
    if skewless:
        return Verdict(CAVEAT, values, "the plant's C0 is not skew-consistent (H0' - 2 C0 "
                       "not skew-symmetric, the source's condition (38)), so the identity "
                       "and the source's L2 bound do not apply: the residual is the skew "
                       "term 1/2 s^T (H0' - 2 C0) s.")
    return Verdict(HOLDS, values, "the identity int |z*|^2 + 2V(T) - 2V(0) = gamma^2 "
                   "int |d|^2 - int |s/gamma - gamma d|^2 holds along the run to the "
                   "quadrature's accuracy, and with it the source's L2 bound.")
