"""Gains for the comparison laws: each law's own design rule, and a grid around it searched
under one stated objective with the same budget of evaluations for every law.

OBJECTIVE (the same for every law): among the candidates whose run on the scenario (i)
reaches the horizon without diverging, (ii) is not flagged as chattering and (iii) commands
on every joint a peak |tau_n| not above that of the letter's law ``ftnhc-ppc`` on the same
scenario, the smallest max_i max_{t >= T_s} |x1_i| (ties: the smallest RMS).

BUDGET: every law is evaluated ``BUDGET`` times: its design-rule point
(``Controller.design_rule``, computed from the scenario) and ``BUDGET - 1`` points of its grid
(``Controller.tuning``; a seeded subsample when the grid is larger, every point when it is
not). A grid point takes the design rule's value for every field the grid does not list (the
scenario's, for a law without a rule); points that break the law's own rules (its gains
dataclass, or its scenario conditions, ``compare.check_conditions``) are not candidates.

The result is the best feasible candidate, with the origin "tuned: k of n feasible"; when no
candidate is feasible, the law keeps its design-rule gains and the origin says so ("design
rule (0 of n feasible)"); a law with a rule and no grid gets the rule ("design rule"); a law
with neither keeps the scenario's gains and its own origin. The candidates run as one study
per law (``manipctl.studies``) on the local cores.

Layer: ``manipctl.paper``, above ``compare``; imports the core's ``simulation``, ``scenario``,
``controllers``, ``studies`` and ``metrics``. Used by the ``tune`` command and the report
(``BUDGET``, ``OBJECTIVE``).
"""

from __future__ import annotations

import itertools
import math
import re
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import controllers
from ..config import as_table
from ..errors import ConfigError
from ..metrics import worst_joint
from ..scenario import Scenario
from ..simulation import compile_all, simulate
from .compare import check_conditions, with_gains

REFERENCE = "ftnhc-ppc"
BUDGET = 36
OBJECTIVE = ("the smallest max_i max_{t>=T_s} |x1_i| (ties: RMS) among the gains whose run "
             "reaches the horizon without diverging or chattering and whose peak |tau_n| on "
             "every joint does not exceed that of ftnhc-ppc on the same scenario")


@dataclass(frozen=True)
class Candidate:
    values: dict
    status: str
    chattering: bool
    final_time: float
    error: float | None          # max_i max_{t>=T_s} |x1_i|
    rms: float | None
    peak: list
    feasible: bool
    rule: bool = False           # the design-rule point


@dataclass(frozen=True)
class Tuned:
    controller: str
    gains: object
    origin: str
    feasible: bool
    candidates: list = field(default_factory=list)
    reference_peak: list = field(default_factory=list)
    rule: dict | None = None

    @property
    def n_feasible(self) -> int:
        return sum(c.feasible for c in self.candidates)


def judge(values: dict, metrics: dict, reference_peak, rule: bool = False) -> Candidate:
    """A candidate from its run's metrics, against the objective's constraints."""
    peak = metrics.get("max_abs_torque") or [None] * len(reference_peak)
    reached = bool(metrics.get("horizon_reached")) and metrics.get("status") != "diverged"
    within = all(p is not None and p <= r * (1 + 1e-9)
                 for p, r in zip(peak, reference_peak, strict=True))
    chattering = bool(metrics.get("chattering"))
    return Candidate(values=values, status=metrics.get("status", "error"),
                     chattering=chattering, final_time=metrics.get("final_time") or 0.0,
                     error=worst_joint(metrics.get("max_abs_error_after_Ts"), missing="none"),
                     rms=worst_joint(metrics.get("rms_error_after_Ts"), missing="none"),
                     peak=peak, feasible=bool(reached and not chattering and within),
                     rule=rule)


def _key(c: Candidate):
    inf = math.inf
    return (c.error if c.error is not None else inf, c.rms if c.rms is not None else inf)


def select(candidates: list[Candidate]) -> Candidate | None:
    """The best feasible candidate (the objective), or None."""
    feasible = [c for c in candidates if c.feasible]
    return min(feasible, key=_key) if feasible else None


def _admissible(scenario: Scenario, name: str, values: dict) -> bool:
    try:
        check_conditions(with_gains(scenario, name, **values), [name])
    except ConfigError:
        return False
    return True


def candidates(scenario: Scenario, name: str, budget: int = BUDGET) -> tuple[dict | None,
                                                                              list[dict]]:
    """(the design-rule point or None, the grid points evaluated with it): at most
    ``budget`` points in all (module docstring)."""
    ctrl = controllers.get(name)
    rule = ctrl.design_rule(scenario) if ctrl.design_rule else None
    if rule is not None and not _admissible(scenario, name, rule):
        raise ConfigError(f"controllers.{name}: its design rule gives gains that break its "
                          f"own conditions on this scenario ({rule})")
    base = rule or scenario.gains(name).values()
    grid = dict(ctrl.tuning)
    points = [{**base, **dict(zip(grid, combo, strict=True))}
              for combo in itertools.product(*grid.values())] if grid else []
    points = [p for p in points if p != rule and _admissible(scenario, name, p)]
    room = budget - (rule is not None)
    if len(points) > room:
        picks = np.sort(np.random.default_rng(0).choice(len(points), room, replace=False))
        points = [points[i] for i in picks]
    return rule, points


def _override(name: str, key: str, value) -> str:
    return f"controllers.{name}.{key}={_toml_value(value)}"


def evaluate(scenario: Scenario, name: str, points: list[dict], reference_peak,
             rule_index: int | None = None, jobs: int | None = None,
             progress: Callable[[int, int], None] | None = None,
             on_compile=None) -> list[Candidate]:
    """Run every point (one study on the local cores) and judge it."""
    from ..studies import builders, study
    from ..studies.spec import StudySpec
    from ..studies.store import Store

    if not points:
        return []
    spec = StudySpec(kind="sweep", scenario=scenario.to_table(), controllers=(name,),
                     points=tuple(tuple(_override(name, k, v) for k, v in as_table(p).items())
                                  for p in points),
                     record_every=scenario.sim.record_every,
                     laws=builders.law_sources([name]))
    spec.validate()
    with tempfile.TemporaryDirectory(prefix="manipctl-tune-") as tmp:
        out = Path(tmp) / "study"
        study.run(spec, out, jobs=jobs, progress=progress, figures=False,
                  on_compile=on_compile)
        with Store(out) as store:
            rows = {r["point"]: r for r in store.rows()}
    return [judge(p, rows[i]["metrics"] or {"status": rows[i]["status"]}, reference_peak,
                  rule=i == rule_index) for i, p in enumerate(points)]


def tune(scenario: Scenario, names=None, budget: int = BUDGET, jobs: int | None = None,
         progress: Callable[[str, int, int], None] | None = None,
         on_compile=None) -> list[Tuned]:
    """The gains of every controller in ``names`` (default: every registered one but the
    letter's law) by its design rule and the objective (module docstring); ``on_compile``
    around a first compilation (``engine.first_call``)."""
    names = list(names or [n for n in controllers.names() if n != REFERENCE])
    # the arm's loop and every law's entry, side by side on the cores, announced once
    compile_all(scenario, [REFERENCE, *names], on_compile)
    reference = simulate(scenario, REFERENCE, on_compile=on_compile).metrics["max_abs_torque"]
    out = []
    for name in names:
        ctrl = controllers.get(name)
        rule, grid = candidates(scenario, name, budget)
        if rule is None and not grid:
            out.append(Tuned(name, scenario.gains(name), ctrl.gains_origin, True, [],
                             reference))
            continue
        points = ([rule] if rule is not None else []) + grid
        cands = evaluate(scenario, name, points, reference,
                         rule_index=0 if rule is not None else None, jobs=jobs,
                         progress=(lambda d, t, n=name: progress(n, d, t)) if progress
                         else None, on_compile=on_compile) if grid else []
        best = select(cands)
        if best is not None:
            origin = f"tuned: {sum(c.feasible for c in cands)} of {len(cands)} feasible"
            values = best.values
        else:
            origin = ("design rule" if not cands else
                      f"design rule (0 of {len(cands)} feasible)")
            values = rule if rule is not None else scenario.gains(name).values()
        gains = ctrl.make_gains(values)
        out.append(Tuned(name, gains, origin, best is not None or not cands, cands,
                         reference, rule))
    return out


# ---------------------------------------------------------------------- TOML
def toml_section(name: str, gains, note: str = "") -> str:
    """A ``[controllers.<name>]`` section of a scenario file."""
    head = f"[controllers.{name}]" + (f"    # {note}" if note else "")
    lines = [head]
    for key, value in as_table(gains).items():
        lines.append(f"{key} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return str(value)


def update_sections(text: str, sections: dict[str, str]) -> str:
    """Replace (or append) the ``[controllers.<name>]`` sections of a scenario file's text,
    leaving everything else, comments included, untouched."""
    for name, body in sections.items():
        pattern = re.compile(rf"^\[controllers\.{re.escape(name)}\][^\n]*\n(?:(?!\[)[^\n]+\n)*\n?",
                             re.MULTILINE)
        if pattern.search(text):
            text = pattern.sub(lambda _m, b=body: b + "\n", text, count=1)
        else:
            marker = re.search(r"^(?:#[^\n]*\n)*\[sim\]", text, re.MULTILINE)
            at = marker.start() if marker else len(text)
            text = text[:at] + body + "\n" + text[at:]
    return text
