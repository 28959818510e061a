"""The engine: generated from the lists, named by what its code depends on, never another
kind's code for an unknown kind, its cache tidied without recompiling what is in use."""

from __future__ import annotations

import dataclasses
import os
import re
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from manipctl import controllers, engine
from manipctl.controllers.base import Controller, Gains
from manipctl.errors import ConfigError, ManipctlError
from manipctl.kernels import loop
from manipctl.plants import kinds
from manipctl.plants.model import PlantModel

ROOT = Path(__file__).resolve().parents[1]


def test_the_builtin_engine_imports_law_i_as_kind_i():
    """The generated source, read back: kind i's branch calls the law of BUILTIN[i], and
    every plant kind of the list has its own branch; no `else` stands for a kind."""
    source = Path(engine.builtin().module.__file__).read_text()
    assert len(re.findall(r" as _law\d+$", source, re.M)) == len(controllers.BUILTIN)
    for i, c in enumerate(controllers.BUILTIN):
        module, name = re.search(rf"from (\S+) import (\w+) as _law{i}\b", source).groups()
        assert (module, name) == (c.law.py_func.__module__, c.law.py_func.__name__)
        assert f"if kind == {i}:" in source or f"elif kind == {i}:" in source
    law = source[source.index("def law("):source.index("def law_routine(")]
    assert "else:" not in law
    dynamics = source[source.index("def _dynamics("):source.index("def dynamics(")]
    assert [f"kind == {i}" in dynamics for i in range(len(kinds.KINDS))] == \
        [True] * len(kinds.KINDS)
    assert "else:" not in dynamics


def test_an_unknown_plant_kind_is_an_error_not_another_kind():
    """The list numbers every model that plants.build makes; a header made by hand is
    checked where its kind is looked up."""
    from manipctl.plants import dynamics

    model = PlantModel(name="x", header=np.array([7, 2]), params=np.zeros(7),
                       workspace_shape=(1, 1), joint_names=("a", "b"))
    with pytest.raises(ConfigError, match="plant kind 7: not one of the 3 kinds"):
        kinds.kind_of(model)
    with pytest.raises(ConfigError, match="plant kind 7: not one of the 3 kinds"):
        dynamics.mass_matrix(model, np.zeros(2))


def test_a_user_law_leaves_the_builtin_engine_alone(tmp_path):
    """In fresh processes: the built-in engine's module is the same with and without a
    law file loaded (its name is its digest), and it loads without compiling."""
    import manipctl

    manipctl.simulate(manipctl.load_scenario("paper", ["sim.horizon=0.001"]))  # compiled
    script = textwrap.dedent(f"""
        import sys
        import manipctl
        from manipctl import engine
        if sys.argv[1] == "law":
            (law,) = manipctl.load_laws({str(ROOT / "examples/laws/ctc_user.py")!r})
            engine.for_controller(law)
        eng = engine.builtin()
        print(eng.module.__name__, eng.needs_compiling())
    """)
    names = []
    for arg in ("plain", "law"):
        out = subprocess.run([sys.executable, "-c", script, arg], capture_output=True,
                             text=True, check=True, env=os.environ)
        names.append(out.stdout.split())
    assert names[0] == names[1] and names[0][1] == "False"


def test_the_fingerprint_follows_helpers_and_frozen_globals(tmp_path, monkeypatch):
    """An edit of a helper module the law calls, or of a value numba freezes into its
    code (a gains layout), makes another engine: never stale machine code."""
    (tmp_path / "helper_mod.py").write_text("from manipctl.lawkit import kernel\n\n@kernel\n"
                                            "def scale():\n    return 1.0\n")
    (tmp_path / "law_mod.py").write_text(textwrap.dedent("""
        from manipctl.lawkit import kernel
        from helper_mod import scale
        K = (1, 2)

        @kernel
        def law(g, inp, s, out, work):
            for i in range(inp.q.size):
                out.tau[i] = scale() * K[0]
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    import importlib

    law_mod = importlib.import_module("law_mod")
    first = engine.fingerprint(law_mod.law)
    assert engine.fingerprint(law_mod.law) == first
    (tmp_path / "helper_mod.py").write_text((tmp_path / "helper_mod.py").read_text()
                                            .replace("1.0", "3.0"))
    assert engine.fingerprint(law_mod.law) != first
    second = engine.fingerprint(law_mod.law)
    monkeypatch.setattr(law_mod, "K", (2, 1))
    assert engine.fingerprint(law_mod.law) != second
    for name in ("law_mod", "helper_mod"):
        sys.modules.pop(name)


def test_pruning_removes_modules_unused_for_a_month_and_keeps_the_rest(tmp_path,
                                                                       monkeypatch):
    monkeypatch.setenv("MANIPCTL_CACHE_DIR", str(tmp_path))
    old = tmp_path / "manipctl_engine_law_x_0123456789abcdef.py"
    fresh = tmp_path / "manipctl_engine_law_y_fedcba9876543210.py"
    for path in (old, fresh):
        path.write_text("# engine\n")
        path.with_suffix(".used").touch()
    (tmp_path / "__pycache__").mkdir()
    compiled = tmp_path / "__pycache__" / f"{old.stem}.run-1.py311.nbi"
    compiled.touch()
    month = time.time() - engine.STALE_AFTER_S - 3600
    os.utime(old.with_suffix(".used"), (month, month))

    class Loaded:
        run = None

    engine.prune(tmp_path, Loaded)
    assert not old.exists() and not compiled.exists() and fresh.exists()
    fresh.with_suffix(".used").unlink()
    os.utime(fresh, (month, month))
    engine.prune(tmp_path, Loaded)                  # at most once a day
    assert fresh.exists()


def test_bind_needs_every_op_and_no_other():
    ops = dict.fromkeys(loop.OPS, print)
    assert callable(loop.bind(None, **ops).advance)
    with pytest.raises(TypeError, match="missing \\['gravity'\\]"):
        loop.bind(None, **{k: v for k, v in ops.items() if k != "gravity"})
    with pytest.raises(TypeError, match="unknown \\['typo'\\]"):
        loop.bind(None, **ops, typo=print)


@dataclasses.dataclass(frozen=True)
class _G(Gains):
    k: float = 1.0


def _law(g, inp, s, out, work):
    pass


@pytest.mark.parametrize("change, needle", [
    ({"name": "my.law"}, "letters, digits, '-' and '_' only"),
    ({"name": ""}, "letters, digits"),
    ({"gains": dict}, "gains must be a frozen dataclass"),
    ({"law": 3}, "law must be a function"),
    ({"needs": ("inertia",)}, "needs 'inertia': expected coriolis, gravity"),
    ({"state": ("a",), "adaptive_gain": "b"}, "adaptive_gain 'b' is not one of its state"),
    ({"tuning": {"kq": [1, 2]}}, "tuning grid key 'kq' is not a gain"),
    ({"state": ("a", "b"), "initial_state": (1.0,)}, "initial_state has 1 values"),
])
def test_a_controller_record_checks_itself(change, needle):
    fields = {"name": "ok", "law": _law, "gains": _G, "title": "t", **change}
    with pytest.raises(ConfigError, match=re.escape(needle)):
        Controller(**fields)


def test_a_nested_law_is_refused_when_its_engine_is_built():
    def nested(g, inp, s, out, work):
        pass

    with pytest.raises(Exception, match="must be a module-level function"):
        engine.import_line("_law0", nested)


def test_an_unwritable_cache_is_one_line(tmp_path, monkeypatch):
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    monkeypatch.setenv("MANIPCTL_CACHE_DIR", str(blocked))
    from manipctl.controllers import plugins

    with pytest.raises(ConfigError, match="cannot copy it into the cache"):
        plugins.module_from_source(b"X = 1  # a module no other test imports\n", "my_law.py")
    with pytest.raises(ManipctlError, match="cannot write the compiled-code cache"):
        engine.load_module("manipctl_engine", "law-never",
                           engine.generate.single([controllers.BUILTIN[-1].law], kinds.KINDS,
                                                  "t"))


def test_two_threads_first_calling_one_engine_announce_its_compilation_once(monkeypatch):
    """The comparison runs its own runs in a thread beside its studies: both reach the
    engine's first call before it is compiled, and it is announced (and timed) once."""
    import contextlib
    import threading
    import time

    announced, recorded = [], []

    @contextlib.contextmanager
    def hook(eng):
        announced.append(eng)
        yield

    class Fake:
        family, controllers, compiled = "builtin", (), False

        def needs_compiling(self):
            return not self.compiled

        def record_compile_time(self, seconds):
            recorded.append(seconds)

    eng = Fake()

    def call():
        time.sleep(0.2)                      # long enough for the other thread to arrive
        eng.compiled = True

    threads = [threading.Thread(target=engine.first_call, args=(eng, call),
                                kwargs={"on_compile": hook}) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(announced) == 1 and len(recorded) == 1
