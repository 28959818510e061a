"""Assemble the comparison report (Markdown + self-contained HTML) from studies.

``build(studies, figure_paths)`` returns the blocks; ``write(directory, ...)`` renders
report.md and report.html. One study per plant model; with several, the report says where
the verdicts (and the headline numbers) differ. Its tables are in ``report_tables``, the
claims it checks in ``claims``.

Layer: the top of ``manipctl.paper`` (above ``report_tables``, ``claims``, ``tuning``,
``robustness``, ``bandwidth``, ``ranking``, ``document``); imports the core's ``figures``,
``controllers`` and ``io``. Used by the ``compare`` command.
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

from .. import figures
from ..io import write_text
from . import claims as C
from . import interactive
from .document import Bullets, Heading, Image, Interactive, Para, Table, to_html, to_markdown
from .ranking import OBJECTIVES, layer_of, status_text
from .report_tables import (
    cell,
    departures_table,
    detail_table,
    gains_table,
    gamma_table,
    main_table,
)
from .verdicts import g, worst


def evidence(study) -> C.Evidence:
    from .robustness import LONG_HORIZON

    sc = study.scenario
    gammas = {float(e.scenario.gains(e.controller).gamma): e.document() for e in study.gammas}
    rho_t = float(min(sc.funnel_table(len(sc.initial.q))[:, 2]))
    rob = study.robustness
    return C.Evidence(
        model=study.model, controllers={e.label: e.document() for e in study.entries},
        gamma=gammas, rho_T=rho_t, settling_band=sc.metrics.settling_band,
        long_run=rob.long_run if rob else None, long_horizon=LONG_HORIZON,
        long_run_fine=rob.long_run_fine if rob else None,
        montecarlo=rob.montecarlo if rob else {}, ladder=rob.ladder if rob else {},
        apriori=rob.apriori if rob else [], sampled=rob.sampled if rob else {},
        gamma_long={float(e.scenario.gains(e.controller).gamma): e.document()
                    for e in study.gamma_long},
        l2_horizon=max((e.scenario.sim.horizon for e in study.gamma_long), default=0.0),
        faultless=study.faultless)


def claim_section(verdicts, level: int = 4) -> list:
    return _verdict_blocks(verdicts, "Claim", level, lambda c: (
        f"*The letter ({c.where}):* \"{c.statement}\""), "Verdict: ")


def consistency_section(checks) -> list:
    return _verdict_blocks(checks, "Check", 4, lambda c: (
        f"*Statement ({c.where}):* {c.statement}"), "")


def _verdict_blocks(items, kind: str, level: int, stated, verdict_prefix: str) -> list:
    """Per (claim or check, verdict): its heading, what it states with its metric and rule,
    the measured values, and the verdict with its detail."""
    blocks = []
    for item, v in items:
        blocks.append(Heading(f"{kind} '{item.key}': {v.verdict}", level))
        blocks.append(Para(f"{stated(item)}. *Metric:* {item.metric}. *Rule:* {item.rule}."))
        if v.values:
            blocks.append(Table(("run", "measured"), tuple(v.values.items())))
        blocks.append(Para(f"**{verdict_prefix}{v.verdict}.** {v.detail}"))
    return blocks


def _notes(study) -> list[str]:
    notes = []
    for e in study.entries:
        m = e.document()
        if e.outcome == "left_funnel" and not m.get("horizon_reached"):
            notes.append(f"`{e.label}` is undefined outside the funnel: it "
                         f"{status_text(m)}.")
        elif e.outcome == "diverged":
            why = ""
            if e.controller == "ppc-br2014":
                from ..controllers.ppc_br2014 import inner_loop_margin

                ratio, at = inner_loop_margin(e.scenario, e.scenario.gains(e.controller))
                why = (f" Its gains give the inner loop {g(ratio)}x the funnel's "
                       f"contraction rate at t = {g(at, 3)} s (design rule R3 asks for "
                       f"4x): the velocity funnel is lost where rho1 contracts fastest, at "
                       f"an instant that does not move with the step (docs/laws/"
                       f"ppc-br2014.md).")
            notes.append(f"`{e.label}` {status_text(m)} (state not finite; peak commanded "
                         f"torque {cell(m, 'max_abs_torque', 'list')} N m).{why} Drawn up "
                         f"to where it stopped (marked x).")
        elif e.outcome == "error":
            notes.append(f"`{e.label}` raised: {m.get('message')}")
        if m.get("chattering"):
            notes.append(f"`{e.label}` chatters: torque TV rate "
                         f"{cell(m, 'torque_tv_rate', 'worst')} N m/s exceeds "
                         f"{study.scenario.metrics.chatter_tv_rate:g} N m/s.")
    for e in study.variants:
        m = e.document()
        conv = study.convergence.get(e.label, {})
        moved = (f"; halving dt moves its max|x1| after T_s by "
                 f"{g(100 * conv['relative_change'])}%" if "relative_change" in conv else "")
        notes.append(f"Variant `{e.label}` (the source's discontinuous sgn): "
                     f"{status_text(m)}, max|x1| after T_s "
                     f"{cell(m, 'max_abs_error_after_Ts', 'worst')} rad, torque TV rate "
                     f"{cell(m, 'torque_tv_rate', 'worst')} N m/s (chattering threshold "
                     f"{study.scenario.metrics.chatter_tv_rate:g}){moved}. Under RK4 at this "
                     f"step sgn switches every step; the compared ntsm-feng2002 therefore uses "
                     f"the boundary layer sat(s/phi).")
    return notes


def _caveats(study) -> list[str]:
    docs = {e.label: e.document() for e in study.entries}
    out = ["The comparison laws' gains are those `manipctl tune` shipped (each law searched "
           "over its own declared space by Optuna, the same budget of evaluations for every "
           "law, the letter's law included; see 'Where the gains come from'); the letter's "
           "law runs here with the letter's printed gains, its tuned gains are in the tuning "
           "results. A tuned letter's law could do better: see the gamma study."]
    if study.gammas:
        best = min(study.gammas, key=lambda e: worst(e.metrics.get("max_abs_error_after_Ts")))
        out.append(f"In the gamma study the letter's law reaches max|x1| after T_s = "
                   f"{cell(best.document(), 'max_abs_error_after_Ts', 'worst')} rad at "
                   f"{best.label} (peak |tau| {cell(best.document(), 'max_abs_torque', 'list')} "
                   f"N m).")
    ref = docs.get("ftnhc-ppc", {})
    if ref.get("final_adaptive_gain"):
        out.append(f"eta, the integral of 1/(rho - |x1|), ends at "
                   f"{', '.join(g(x) for x in ref['final_adaptive_gain'])} after "
                   f"{study.scenario.sim.horizon:g} s (it grows about 1/rho_T per second once "
                   f"rho = rho_T): the loop's bandwidth keeps rising for as long as the run "
                   f"lasts (omega_max {cell(ref, 'omega_max')} rad/s at "
                   f"t = {cell(ref, 'omega_time')} s).")
    out.append("'ftnhc' and 'atntsm' stand in for the letter's FTHC [28] and ATNTSM [34], "
               "which are not printed; a verdict against them is a verdict against these "
               "stand-ins, not against the original laws. 'hinf-chen1994' is an asymptotic "
               "nonlinear H-infinity law: a baseline of the related family, not a finite-time "
               "stand-in. 'atntsm' is 'ntsm-feng2002' with arctan for sgn: one law family, "
               "counted once in medians and Pareto layers.")
    out.append("A law that does not need the funnel keeps running after leaving it (status "
               "'left_funnel' with the time and joint of its first exit); its errors after "
               "T_s are still compared. A law undefined outside it (ppc-br2014) stops there. "
               "Settling times are given only for runs that reached the horizon.")
    out.append(f"Chattering: torque total variation per second above "
               f"{study.scenario.metrics.chatter_tv_rate:g} N m/s ([metrics] chatter_tv_rate).")
    return out


def _pareto_text(study) -> str:
    from .bandwidth import SPACING, STEP_OF_RHO_T

    sc = study.scenario
    names = "; ".join(label for label, _ in OBJECTIVES)
    return (f"No single order: the table is the Pareto front over four objectives, all "
            f"minimized and reduced to the worst joint ({names}), computed over the runs that "
            f"reached the horizon without diverging. Layer 1 is the front (no other law is at "
            f"least as good in every objective and better in one), layer 2 the front of the "
            f"rest, and so on; within a layer the order is alphabetical. The bandwidth "
            f"omega_max is the largest spectral radius of the Jacobian of the nominal arm "
            f"under the law, A(t) = d(q', H0^-1 (tau_n - C0 q' - G0))/d(q, q') at the "
            f"recorded state (law state and time held), by central differences of the law "
            f"itself over +-{STEP_OF_RHO_T:g} rho_T, every {SPACING:g} s: the fastest local "
            f"mode of its closed loop (computed torque: the largest root of lambda^2 + kd "
            f"lambda + kp), which a controller sampled with period T_c follows only while "
            f"omega T_c is small. 'Meets the letter's spec' (kept the funnel to the horizon, "
            f"max|x1| after T_s = {sc.settle_time():g} s below rho_T) is a column, not the "
            f"sort key. The sampled column runs every law with zero-order hold; the Monte "
            f"Carlo column counts the draws of the scenario's [montecarlo] in which the law "
            f"kept the funnel (status ok), the same seeded draws for every law. The L2 ratio "
            f"uses one performance vector for every law, z = [w1 x1; w2 x2] with ([metrics] "
            f"performance_weights) = {list(sc.metrics.performance_weights)}, against the "
            f"lumped disturbance w of eq. (2); the letter's own z = [w1 x1; w2 xi] is in the "
            f"gamma study and the 'l2' claim.{_engine_text(study)}")


def _engine_text(study) -> str:
    """How the Monte Carlo column's draws ran (the batch choice's line), where they ran."""
    line = study.robustness.montecarlo_engine if study.robustness else None
    return f" The Monte Carlo draws ran {line}." if line else ""


def model_section(study, paths: dict, prefix: str) -> tuple[list, list]:
    ev = evidence(study)
    verdicts = C.evaluate(ev)
    checks = [(c, c.check(ev)) for c in C.CONSISTENCY]
    sc = study.scenario
    sec = study.seconds
    timing = ", ".join(f"{k.replace('_', ' ')} {v:.1f} s" for k, v in sec.items())
    blocks = [Heading(f"Plant model `{study.model}`", 2),
              Para(f"Wall time: {timing} (this machine, compiled code cached; the "
                   f"comparison's own runs run alongside the robustness studies)."),
              Heading("The comparison: Pareto front", 3), Para(_pareto_text(study)),
              main_table(study)]
    if "pareto" in paths.get("comparison", {}):
        blocks.append(Image(f"{prefix}{paths['comparison']['pareto']}",
                            "tracking after T_s against peak torque and against the local "
                            "bandwidth; filled markers: the Pareto front"))
    blocks += [Para("More per-law metrics (worst joint; energies summed over joints, "
                    "N^2 m^2 s):"),
               detail_table(study)]
    if study.convergence:
        rows = []
        for label, rep in study.convergence.items():
            if "error" in rep:
                rows.append((label, "-", "-", rep["error"]))
                continue
            rows.append((label, g(rep["relative_change"]), g(rep["max_position_difference"]),
                         " / ".join(rep["status"])))
        blocks += [Heading("Integrator convergence (dt against dt/2)", 3),
                   Para(f"dt = {sc.sim.dt:g} s against dt/2 on nested grids: relative change of "
                        "max|x1| after T_s, and max |q(dt) - q(dt/2)| over the record."),
                   Table(("run", "relative change", "max position difference (rad)",
                          "status (dt / dt/2)"), tuple(rows))]
    notes = _notes(study)
    if notes:
        blocks += [Heading("Failures and variants", 3), Bullets(tuple(notes))]
    blocks += [Heading("Claims", 3)]
    blocks += (claim_section(verdicts) if verdicts else
               [Para(f"No claim is checked: the letter's law `{ev.reference}` was not among "
                     f"the controllers run.")])
    blocks += [Heading("Implementation consistency", 3),
               Para("Identities that a correct implementation satisfies whatever the plant: "
                    "evidence about the code, not about the letter's claims.")]
    blocks += consistency_section(checks)
    if study.gammas:
        blocks += [Heading("Gamma study (Figs. 9-10)", 3),
                   Para("ftnhc-ppc with gamma in {" + ", ".join(e.label.split("=")[1] for e in
                                                              study.gammas)
                        + "}, all else unchanged. The gain condition k0 > 1/2 + w2^2/2 does "
                          "not involve gamma, so every run is admissible; gamma enters the "
                          "law through c = 1/(2 gamma^2) + w2^2/2 + 1/2."),
                   gamma_table(study)]
        for key, caption in (("z_norm", "|z| over time, log scale, per gamma (Fig. 9)"),
                             ("attenuation", "running energy ratio per gamma (Fig. 10)"),
                             ("ratio", "final raw ratio and Lemma-1 bound against gamma"),
                             ("effort", "peak torque and control energy against gamma")):
            if key in paths.get("gamma", {}):
                blocks.append(Image(f"{prefix}{paths['gamma'][key]}", caption))
    blocks += interactive.section(study)
    if paths.get("letter"):
        blocks += [Heading("Figures 1-10, all controllers overlaid", 3)]
        blocks += [Image(f"{prefix}{p}", figures.caption(Path(p).stem)) for p in paths["letter"]]
    return blocks, verdicts


def differences(studies, verdicts_by_model) -> list:
    if len(studies) < 2:
        return []
    models = [s.model for s in studies]
    rows, differ = [], []
    keys = [c.key for c, _ in verdicts_by_model[models[0]]]
    if not keys:
        return []
    for i, key in enumerate(keys):
        vs = [verdicts_by_model[m][i][1].verdict for m in models]
        rows.append((key, *vs, "yes" if len(set(vs)) > 1 else "no"))
        if len(set(vs)) > 1:
            differ.append(f"'{key}': " + "; ".join(f"{m}: {v} ({verdicts_by_model[m][i][1].detail})"
                                                   for m, v in zip(models, vs, strict=True)))
    head = [Heading("Where the plant models differ", 2),
            Table(("claim", *models, "differs"), tuple(rows))]
    if differ:
        head.append(Bullets(tuple(differ)))
    else:
        head.append(Para("Every verdict is the same on both plant models."))
    labels = [e.label for e in studies[0].entries]
    num_rows = []
    for label in labels:
        cells = []
        for s in studies:
            m = next((e.document() for e in s.entries if e.label == label), {})
            cells.append(f"{status_text(m, short=True) if m else '-'}; "
                         f"{cell(m, 'max_abs_error_after_Ts', 'worst')} rad; "
                         f"layer {layer_of(s.entries).get(label) or '-'}")
        num_rows.append((label, *cells))
    head += [Para("Status; max|x1| after T_s; Pareto layer, per model:"),
             Table(("controller", *models), tuple(num_rows))]
    return head


def build(studies, figure_paths: dict, prefixes: dict) -> list:
    from .tuning import BUDGET, FRONT

    first = studies[0]
    sc = first.scenario
    models = ", ".join(f"`{s.model}`" for s in studies)
    stamp = f"{_dt.datetime.now(_dt.UTC):%Y-%m-%d %H:%M}"
    blocks = [Heading("The letter's Section IV comparison, checked claim by claim", 1),
              Para(f"Generated by `manipctl compare` on {stamp} "
                   f"UTC. Scenario `{sc.name}` ({sc.description}); plant models: "
                   f"{models}. Every controller runs on the identical scenario: plant, "
                   f"parametric uncertainty (Table I), disturbance d(t), faults from 0.8 s and "
                   f"1 s, initial state, RK4 with dt = {sc.sim.dt:g} s aligned to the "
                   f"discontinuities, horizon {sc.sim.horizon:g} s. The funnel is the "
                   f"letter's FTPPF (10) for every controller (ppc-br2014 uses it as its "
                   f"rho1)."),
              Heading("Controllers and gains", 2),
              Para("The letter's comparison laws 'FTHC [28]' and 'ATNTSM [34]' are not printed "
                   "and their papers were not available: the laws below are published "
                   "laws or our stand-ins, labelled as such. None of them is the original "
                   "FTHC or ATNTSM. Each law's source, the reading used where its text was "
                   "not at hand, and every departure from it are in docs/laws/ (one page per "
                   "law) and in the law's docstring (`manipctl controllers`)."),
              gains_table(first),
              Para("Every departure from the sources, as each law states it:"),
              departures_table(first),
              Para(f"**Where the gains come from.** 'source': published for this arm "
                   f"(the letter's law and its ablation); 'design rule': computed from the "
                   f"scenario by the law's own rules (docs/laws/); 'tuned: SAMPLER seed s, k "
                   f"of n feasible': the best of n = {BUDGET} trials of an Optuna search over "
                   f"the law's own declared space (the same budget for every law), of which k "
                   f"met the constraints. **Tuning objective** (the same for every law): "
                   f"{', '.join(FRONT)} (each law's front; the tuned point is the least error "
                   f"after T_s within the cap). The shipped values in `scenarios/paper.toml` "
                   f"are the output of `manipctl tune paper --write "
                   f"src/manipctl/scenarios/paper.toml` on the printed plant; the same gains "
                   f"are used on the lagrange plant; `make run` does not re-tune.")]
    blocks += [Heading("How to read the comparison (fairness caveats)", 2),
               Bullets(tuple(_caveats(first)))]
    verdicts_by_model = {}
    sections = []
    for s in studies:
        part, verdicts = model_section(s, figure_paths[s.model], prefixes[s.model])
        verdicts_by_model[s.model] = verdicts
        sections += part
    summary_rows = []
    for i, (claim, _) in enumerate(verdicts_by_model[first.model]):
        summary_rows.append((claim.key, claim.statement, claim.metric,
                             *(verdicts_by_model[s.model][i][1].verdict for s in studies)))
    blocks += [Heading("Summary of verdicts", 2),
               Table(("claim", "the letter says", "metric",
                      *(f"verdict ({s.model})" for s in studies)), tuple(summary_rows))]
    blocks += differences(studies, verdicts_by_model)
    blocks += sections
    return blocks


def write(directory, studies, figure_paths, prefixes, tuning: dict | None = None,
          figures: bool = True) -> tuple[Path, Path]:
    """report.md and report.html; ``tuning`` (a ``manipctl tune --out`` document) adds the
    tuning section and its fronts figure."""
    from . import fronts

    directory = Path(directory)
    blocks = build(studies, figure_paths, prefixes)
    if tuning is not None:
        image = fronts.write_figure(directory, tuning) if figures else None
        blocks += fronts.section(tuning, image)
    md = write_text(directory / "report.md", to_markdown(blocks))
    zoomable = any(isinstance(b, Interactive) for b in blocks)
    html = write_text(directory / "report.html",
                      to_html(blocks, directory, title="manipctl comparison report",
                              scripts=[interactive.plotly_js()] if zoomable else ()))
    return md, html
