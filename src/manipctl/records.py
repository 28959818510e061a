"""Records (dicts of plain values, nested) as flat rows, and a list of them as CSV or JSON.

``flatten`` names each leaf of a nested record by its path: ``a.b`` for a key of a table,
``a_1``, ``a_2`` for the items of a list (per-joint values). ``to_csv`` and ``to_json`` are
the complete, full-precision texts of a list of records (NaN and infinities as null in JSON).

Layer: foundation, above ``io`` (``clean_json``); imports nothing else of manipctl. Used by
the study store (``studies.store.load_study``: a study as a DataFrame) and by the summaries
the command line prints (``cli.tables.show``, ``--format csv`` and ``json``).
"""

from __future__ import annotations

import csv
import io as _io
import json

from .io import clean_json


def flatten(prefix: str, value, out: dict) -> None:
    """Add the leaves of ``value`` to ``out``, each under its path below ``prefix`` ("" at
    the top): ``prefix.key`` for a dict's items, ``prefix_1``, ``prefix_2`` for a list's."""
    if isinstance(value, dict):
        for k, v in value.items():
            flatten(f"{prefix}.{k}" if prefix else k, v, out)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            flatten(f"{prefix}_{i + 1}", v, out)
    else:
        out[prefix] = value


def flat(record: dict) -> dict:
    """``record`` as one flat row (``flatten`` from the top)."""
    row: dict = {}
    flatten("", record, row)
    return row


def to_csv(records: list[dict]) -> str:
    """The records as CSV: one flat row each, the columns in the order they first appear
    (a row without a column leaves its cell empty)."""
    rows = [flat(r) for r in records]
    names = list(dict.fromkeys(k for row in rows for k in row))
    buf = _io.StringIO()
    writer = csv.DictWriter(buf, names, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def _plain(value):
    """JSON for numpy scalars (json.dumps's default)."""
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def to_json(records) -> str:
    """The records as indented JSON, NaN and infinities as null (valid JSON)."""
    return json.dumps(clean_json(records), indent=2, allow_nan=False, default=_plain)
