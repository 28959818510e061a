"""Each law's trade-off front from its tuning trials: tracking after T_s against peak torque,
the front's hypervolume against one stated reference point, and the best-so-far curve.

FRONT: the trials of a law feasible on the front's terms (its conditions, the funnel kept,
no chattering, peak within ``tuning.FRONT_CAP`` times the cap; both phases' trials) that no
other such trial beats in both max_i max_{t>=T_s} |x1_i| and max_i max_t |tau_i|.

HYPERVOLUME (``REFERENCE_POINT``): the area a front dominates in the plane
(u, v) = (log10(e / rho_T), peak / cap), with e the error after T_s, rho_T the funnel's final
width and cap the largest joint's cap (the letter's printed law's peak), up to the reference
point (0, FRONT_CAP): e = rho_T (the funnel's width) and three times the cap. Errors below
rho_T / 10^4 count as rho_T / 10^4 (u >= -4), so the largest value is 4 x FRONT_CAP = 12.

BEST SO FAR: after each evaluation, the smallest error after T_s among the trials so far
that are feasible within the cap and not refused by the step check (``tuning.choose``): the
tuned point's criterion before its step check, which is run only on the candidates tried
at the end (an unchecked trial may not converge at the step). What is shipped is marked
apart (``shipped``: the evaluation that found the tuned trial and its error; None when
the law keeps its gains): flat at the end means the budget was enough for that criterion.

Layer: ``manipctl.paper``, above ``tuning`` (its trials) and ``plots``'s siblings; imports
``style``, ``io`` and ``figures`` for the figure. Used by the ``tune`` command (its JSON) and
the report.
"""

from __future__ import annotations

import math

from .tuning import FRONT_CAP, REFERENCE, feasible_for_front

#: the hypervolume's reference point in (log10(e / rho_T), peak / cap)
REFERENCE_POINT = (0.0, FRONT_CAP)
#: the smallest u counted (e = rho_T / 10^4)
FLOOR = -4.0


def _point(t: dict, rho_T: float, cap: float) -> tuple[float, float] | None:
    err, peak = t.get("error"), t.get("peak") or []
    if err is None or not peak or None in peak:
        return None
    return max(FLOOR, math.log10(max(err, 1e-300) / rho_T)), max(peak) / cap


def front(trials: list[dict], cap) -> list[dict]:
    """The non-dominated trials feasible on the front's terms (``tuning.feasible_for_front``)
    in (error after T_s, worst-joint peak), by peak."""
    pts = [(t["error"], max(t["peak"]), t) for t in trials
           if t.get("error") is not None and feasible_for_front(t, cap)]
    out = [t for e, p, t in pts
           if not any((e2 <= e and p2 <= p) and (e2 < e or p2 < p) for e2, p2, _ in pts)]
    return sorted(out, key=lambda t: (max(t["peak"]), t["error"]))


def hypervolume(points, reference=REFERENCE_POINT) -> float:
    """The area dominated by ``points`` (minimized, 2-D) up to ``reference``."""
    rx, ry = reference
    inside = sorted((x, y) for x, y in points if x < rx and y < ry)
    area, best_y = 0.0, ry
    for i, (x, y) in enumerate(inside):
        best_y = min(best_y, y)
        nxt = inside[i + 1][0] if i + 1 < len(inside) else rx
        area += (nxt - x) * (ry - best_y)
    return area


def best_so_far(trials: list[dict]) -> list[float | None]:
    """After each trial, the smallest error after T_s of the feasible trials within the
    cap so far (None until the first)."""
    out, best = [], None
    for t in trials:
        if t.get("feasible") and t.get("within_cap") and t.get("error") is not None:
            best = t["error"] if best is None else min(best, t["error"])
        out.append(best)
    return out


def shipped(law: dict) -> dict | None:
    """The tuned trial as the best-so-far figure marks it: the evaluation (1-based) that
    found it and its error; None when the law keeps its gains."""
    numbers = [t["number"] for t in law["trials"]]
    best = law.get("best")
    if best is None or best not in numbers:
        return None
    trial = law["trials"][numbers.index(best)]
    return {"evaluation": numbers.index(best) + 1, "error": trial["error"]}


def summary(law: dict, rho_T: float) -> dict:
    """A law's front, hypervolume and best-so-far curve from its tuning document."""
    cap = max(law["cap"]) if law.get("cap") else math.nan
    fr = front(law["trials"], law["cap"])
    pts = [p for p in (_point(t, rho_T, cap) for t in fr) if p is not None]
    return {"front": [{"number": t["number"], "error": t["error"], "peak": max(t["peak"]),
                       "values": t["values"]} for t in fr],
            "hypervolume": hypervolume(pts) if law["trials"] else None,
            "best_so_far": best_so_far(law["trials"]),
            "shipped": shipped(law),
            "evaluations": len(law["trials"]),
            "feasible": sum(bool(t.get("feasible")) for t in law["trials"]),
            "infeasible": {k: sum(t["violations"].get(k, 0) > 0 for t in law["trials"])
                           for k in ("conditions", "funnel", "chattering", "cap", "step")}}


def document(scenario, tuned, objective, budget: int, seed: int, seconds: float,
             lanes: int | None = None) -> dict:
    """The tuning results file: the settings (``lanes``: the batch engine's width, None
    for one run at a time), every law's trials, gains and front."""
    rho_T = float(min(scenario.funnel_table(len(scenario.initial.q))[:, 2]))
    laws = {t.controller: t.document() for t in tuned}
    for law in laws.values():
        law.update(summary(law, rho_T) if law["trials"] else {})
        law["best_trial"] = next((t for t in law["trials"] if t["number"] == law["best"]),
                                 None)
    return {"scenario": scenario.name, "model": scenario.plant.model, "budget": budget,
            "seed": seed, "objective": objective.text, "reference": REFERENCE,
            "rho_T": rho_T, "front_cap": FRONT_CAP,
            "hypervolume_reference": {"point": list(REFERENCE_POINT),
                                      "axes": "(log10(e / rho_T), peak / cap)",
                                      "floor": FLOOR},
            "wall_time_s": seconds, "lanes": lanes, "laws": laws}


def compact(doc: dict) -> dict:
    """``doc`` without the trials (each law's front, hypervolume, best-so-far curve, counts
    and tuned trial kept): what the report's section and figure read, small enough to
    ship (``manipctl tune --fronts``)."""
    return {**doc, "laws": {name: {k: v for k, v in law.items() if k != "trials"}
                            for name, law in doc["laws"].items()}}


def _tuned(law: dict) -> bool:
    """Whether the law was searched (a law without a space keeps its gains)."""
    return bool(law.get("evaluations") or law.get("trials"))


def figure(doc: dict):
    """All laws' fronts on one plane, and each law's best-so-far curve."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .. import figures, style

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(figures.WIDTH * 1.6, 3.8),
                                 layout="constrained")
    for index, (name, law) in enumerate(doc["laws"].items()):
        if not _tuned(law):
            continue
        colour = style.colour(name)
        dashes, marker = style.pattern(name)    # the law's dashes and marker: grey-scale safe
        fr = law.get("front") or []
        if fr:
            ax.step([p["peak"] for p in fr], [p["error"] for p in fr], where="post",
                    color=colour, linestyle=dashes, marker=marker or "o", ms=3.5, lw=1.0,
                    label=f"{name} (HV {law['hypervolume']:.2f})")
        curve = law.get("best_so_far") or []
        xs = [i + 1 for i, v in enumerate(curve) if v is not None]
        if xs:
            bx.step(xs, [v for v in curve if v is not None], where="post", color=colour,
                    linestyle=dashes, lw=1.2, marker=marker, ms=3.5,
                    markevery=style.marker_spacing(index),
                    label=name if law.get("shipped") else f"{name} (kept)")
        if law.get("shipped"):
            bx.plot([law["shipped"]["evaluation"]], [law["shipped"]["error"]], "*",
                    color=colour, ms=8, mec="black", mew=0.5)
    caps = [max(law["cap"]) for law in doc["laws"].values() if law.get("cap")]
    if caps:
        ax.axvline(caps[0], color=style.REFERENCE, ls="--", lw=0.8)
        ax.annotate(" cap (largest joint's)", (caps[0], 1), xycoords=("data", "axes fraction"),
                    ha="left", va="top", fontsize=8)
    none = [n for n, law in doc["laws"].items() if _tuned(law) and not law.get("front")]
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"peak $|\tau_i|$, worst joint (N m)")
    ax.set_ylabel(r"max $|x_{1,i}|$ after $T_s$, worst joint (rad)")
    ax.set_title("each law's front (feasible trials)", fontsize=9)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="best")
    bx.set_yscale("log")
    bx.set_xlabel("evaluations")
    bx.set_ylabel(r"best max $|x_{1,i}|$ after $T_s$ within the cap (rad)")
    bx.set_title("best so far, before the step check (* shipped)", fontsize=9)
    if bx.get_legend_handles_labels()[0]:
        bx.legend(fontsize=7, loc="best")
    fig.suptitle(f"Tuning on {doc['scenario']} ({doc['model']} plant): {doc['budget']} "
                 f"evaluations per law, seed {doc['seed']}; HV reference point "
                 f"(e = rho_T, {doc['front_cap']:g} x cap)"
                 + ("\nno feasible trial (no front): " + ", ".join(none) if none else ""),
                 fontsize=9)
    return fig


def read(path) -> dict:
    """A tuning results file (``manipctl tune --out``), checked: one line if it is not one."""
    import json
    from pathlib import Path

    from ..errors import ConfigError

    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, ValueError) as err:
        raise ConfigError(f"--tuning {path}: cannot read a tuning results file "
                          f"({type(err).__name__}: {err})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("laws"), dict) or any(
            not isinstance(v, dict) or "hypervolume" not in v and _tuned(v)
            for v in doc["laws"].values()):
        raise ConfigError(f"--tuning {path}: not a tuning results file (manipctl tune --out)")
    return doc


def write_figure(directory, doc: dict, formats=("png",), dpi: float = 150) -> str:
    """figures/tuning_fronts.<fmt> under ``directory``; the path of the first, relative."""
    from pathlib import Path

    from ..io import write_figure as write

    fig = figure(doc)
    path = Path(directory) / "figures" / "tuning_fronts"
    path.parent.mkdir(parents=True, exist_ok=True)
    write(path, fig, formats=formats, dpi=dpi)
    return f"figures/tuning_fronts.{formats[0]}"


def section(doc: dict, image: str | None) -> list:
    """The report's section on the tuning: settings, per law its counts, hypervolume and
    tuned point, the fronts figure."""
    from .document import Heading, Image, Para, Table

    rows = []
    for name, law in doc["laws"].items():
        if not _tuned(law):
            rows.append((name, "-", "-", "-", "-", law.get("origin", "")))
            continue
        bad = law.get("infeasible") or {}
        best = law.get("best_trial") or next(
            (t for t in law.get("trials", ()) if t["number"] == law.get("best")), None)
        rows.append((name, f"{law['feasible']} of {law['evaluations']}",
                     ", ".join(f"{k} {v}" for k, v in bad.items() if v) or "none",
                     f"{law['hypervolume']:.3g}",
                     (f"{best['error']:.3g} rad, {max(best['peak']):.3g} N m"
                      if best else "none converged at the step" if "converged at the step"
                      in law.get("origin", "") else "none within the cap"),
                     law.get("origin", "")))
    ref = doc["hypervolume_reference"]
    blocks = [Heading("Tuning: each law's trade-off front", 2),
              Para(f"`manipctl tune {doc['scenario']}` on the {doc['model']} plant: "
                   f"{doc['budget']} evaluations per law (the same for every law, the "
                   f"letter's law included), seed {doc['seed']}, objective: "
                   f"{doc['objective']}; {doc['wall_time_s']:.0f} s. Constraints: the law's "
                   f"own conditions, the funnel kept for the whole run, no chattering, peak "
                   f"|tau| at most {doc['front_cap']:g}x the cap on the front and at most the "
                   f"cap (the letter's law's peak with its printed gains) for the tuned point. "
                   f"Infeasible trials are kept and counted (a trial can break several "
                   f"constraints). Hypervolume in the plane {ref['axes']} against the "
                   f"reference point {tuple(ref['point'])} (errors below rho_T/10^4 count as "
                   f"rho_T/10^4; at most {-ref['floor'] * ref['point'][1]:g})."),
              Table(("law", "feasible", "infeasible by", "hypervolume",
                     "tuned point: max|x1| after T_s, peak", "origin"), tuple(rows))]
    if image:
        blocks.append(Image(image, "Each law's front (feasible trials: error after T_s "
                            "against peak torque) and its best-so-far curve: the least error "
                            "of the feasible trials within the cap so far, before the step "
                            "check (run on the final candidates only; those it refused are "
                            "left out); the star is the shipped tuned trial, at the "
                            "evaluation that found it (none: the law keeps its gains). Flat "
                            "at the end means the budget sufficed for that criterion."))
    return blocks
