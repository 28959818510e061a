"""Atomic outputs: a failed write leaves nothing behind; JSON never contains NaN."""

import json

import pytest

from manipctl import io


def test_staged_directory_appears_only_on_success(tmp_path):
    final = tmp_path / "run"
    with pytest.raises(RuntimeError), io.staged_directory(final) as stage:
        io.write_text(stage / "a.txt", "x")
        raise RuntimeError("boom")
    assert not final.exists() and list(tmp_path.iterdir()) == []
    with io.staged_directory(final) as stage:
        io.write_text(stage / "a.txt", "x")
    assert (final / "a.txt").read_text() == "x"
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_json_has_no_nan(tmp_path):
    path = io.write_json(tmp_path / "m.json", {"a": float("nan"), "b": [1.0, float("inf")]})
    assert json.loads(path.read_text()) == {"a": None, "b": [1.0, None]}
