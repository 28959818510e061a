"""The outcome of a comparison run in words, and the Pareto ranking of the runs.

Reads only metrics documents (``Entry.document()``: the keys of ``run``, the comparison's own
metrics, the outcome), so the ranking and the claims are testable without simulating.
Layer: the bottom of ``manipctl.paper``; imports only ``manipctl.metrics`` (foundation).
Used by ``compare`` (metrics.json's Pareto layers), ``plots`` (the Pareto figure), the
claims, the report and the ``compare`` command.
"""

from __future__ import annotations

import numpy as np

from ..metrics import worst_joint

#: Outcomes: the run's status, or "error" when it raised.
OUTCOMES = ("ok", "left_funnel", "diverged", "error")
#: The Pareto front's objectives, all minimized: (label, metrics key of the entry document)
OBJECTIVES = (
    ("max|x1| after T_s (rad)", "max_abs_error_after_Ts"),
    ("peak |tau_n| (N m)", "max_abs_torque"),
    ("torque TV rate (N m/s)", "torque_tv_rate"),
    ("bandwidth omega_max (rad/s)", "omega_max"),
)


def status_text(m: dict, short: bool = False) -> str:
    """The one status of a run in words: kept the funnel, left it (time, joint; stopped
    there for a law undefined outside it), diverged (time, joint), or raised."""
    status = m.get("outcome", m.get("status"))
    if status == "error":
        return "error" if short else f"error: {m.get('message') or m.get('error') or ''}"
    if status == "ok":
        return "ok" if short else "kept the funnel"
    ev = m.get("event") or {}
    at = f"{ev.get('time'):.4g} s" if ev.get("time") is not None else "?"
    joint = f" (joint {ev['joint']})" if ev.get("joint") else ""
    if status == "diverged":
        return f"diverged {at}" if short else f"diverged at t = {at}{joint}"
    stopped = not m.get("horizon_reached")
    if short:
        return f"{'stopped' if stopped else 'left'} {at}"
    return f"left the funnel at t = {at}{joint}" + ("; stopped there" if stopped else "")


def objectives(doc: dict) -> tuple[float, ...] | None:
    """The Pareto objectives of an entry document (worst joint), or None when the run is
    not ranked: it left the funnel (the specification's constraint), did not reach the
    horizon, diverged, raised, or lacks a value."""
    if doc.get("outcome", doc.get("status")) != "ok" or not doc.get("horizon_reached"):
        return None
    values = tuple(worst_joint(doc.get(key), missing="none") for _, key in OBJECTIVES)
    if any(v is None or not np.isfinite(v) for v in values):
        return None
    return values


def dominates(a, b) -> bool:
    """a is no worse than b in every objective and better in one."""
    return all(x <= y for x, y in zip(a, b, strict=True)) and any(
        x < y for x, y in zip(a, b, strict=True))


def _family(doc: dict, label: str) -> str:
    return doc.get("family") or doc.get("controller") or label


def pareto(docs: dict) -> tuple[list[list[str]], list[str]]:
    """(the Pareto layers of the ranked documents, label -> document: layer 1 is the front,
    layer 2 the front of the rest, and so on; labels alphabetical within a layer; the labels
    not ranked, by outcome then label). Only runs that kept the funnel are ranked, and one
    run per law family (the first of the documents; the others are not ranked,
    ``why_not_ranked``)."""
    points, seen = {}, set()
    for k, d in docs.items():
        p = objectives(d)
        if p is not None and _family(d, k) in seen:
            p = None
        elif p is not None:
            seen.add(_family(d, k))
        points[k] = p
    left = {k: v for k, v in points.items() if v is not None}
    layers = []
    while left:
        front = sorted(k for k, v in left.items()
                       if not any(dominates(w, v) for j, w in left.items() if j != k))
        layers.append(front)
        for k in front:
            del left[k]
    rest = [k for k, v in points.items() if v is None]
    return layers, sorted(rest, key=lambda k: (_outcome_rank(docs[k]), k))


def why_not_ranked(label: str, docs: dict) -> str:
    """Why ``label`` is not in the Pareto layers: its status (with the exit time), or the
    family member ranked in its place."""
    doc = docs[label]
    if objectives(doc) is None:
        return status_text(doc)
    first = next(k for k, d in docs.items() if _family(d, k) == _family(doc, label)
                 and objectives(d) is not None)
    return f"kept the funnel; counted with {first}, the same law family"


def _outcome_rank(doc: dict) -> int:
    outcome = doc.get("outcome", doc.get("status"))
    return OUTCOMES.index(outcome) if outcome in OUTCOMES else len(OUTCOMES)


def ranked(entries: list) -> list:
    """The entries (``compare.Entry``: anything with a ``label`` and a ``document()``) layer
    by layer of the Pareto front (alphabetical within a layer), then those not ranked."""
    by_label = {e.label: e for e in entries}
    layers, rest = pareto({e.label: e.document() for e in entries})
    return [by_label[k] for layer in layers for k in layer] + [by_label[k] for k in rest]


def layer_of(entries: list) -> dict[str, int | None]:
    """label -> Pareto layer (1 = the front; None: not ranked) of the entries (as
    ``ranked``'s)."""
    layers, rest = pareto({e.label: e.document() for e in entries})
    out: dict[str, int | None] = {k: i for i, layer in enumerate(layers, 1) for k in layer}
    out.update({k: None for k in rest})
    return out
