"""Replaying one run of a study alone: same spec, same seed, same numbers.

Layer: ``manipctl.studies``, above ``study``, ``spec`` and ``store``. Used by the ``replay``
command.
"""

from __future__ import annotations

import json

from ..errors import ConfigError
from .spec import simulate_run
from .store import Store, path_of
from .study import load_spec


def replay(study_dir, run: int) -> dict:
    """Simulate run ``run`` of the study in ``study_dir`` again and compare its row with the
    stored one. ``scenario`` and ``result`` are None where the run could not be built or
    raised (``row["error"]`` says why)."""
    if not path_of(study_dir).is_file():
        raise ConfigError(f"{study_dir}: no study here (results.sqlite missing)")
    spec = load_spec(study_dir)
    spec.locate(run)
    row, scenario, result = simulate_run(spec, run)
    with Store(study_dir) as store:
        stored = store.row(run)
    differences = []
    if stored is not None:
        for key in ("status", "seed", "params", "metrics", "time_to_failure", "funnel_kept"):
            a, b = _canon(key, row[key]), _canon(key, stored[key])
            if a != b:
                differences.append(key)
    return {"row": row, "stored": stored, "identical": stored is not None and not differences,
            "differences": differences, "scenario": scenario, "result": result}


def _canon(key, value):
    if key == "funnel_kept" and value is not None:
        return bool(value)
    if isinstance(value, dict | list):
        return json.dumps(value, sort_keys=True)
    return value
