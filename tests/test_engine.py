"""The engine: generated from the lists, named by what its code depends on, never another
kind's code for an unknown kind, its cache tidied without recompiling what is in use."""

from __future__ import annotations

import dataclasses
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from manipctl import controllers, engine
from manipctl.controllers.base import Controller, Gains
from manipctl.controllers.space import Range, Space
from manipctl.errors import ConfigError
from manipctl.kernels import loop
from manipctl.plants import kinds
from manipctl.plants.model import PlantModel

ROOT = Path(__file__).resolve().parents[1]


def test_a_loop_is_one_plant_kind_and_no_law_and_an_entry_is_one_law():
    """The generated sources, read back: the loop of kind i imports that kind's functions
    and no law (it calls a law through its address); a law's entry imports that law and
    nothing of a plant."""
    for i, kind in enumerate(kinds.KINDS):
        source = Path(engine.kind_loop(i).__file__).read_text()
        imported = {m for m in re.findall(r"^from (\S+) import \w+ as _", source, re.M)
                    if not m.startswith("manipctl.kernels")}      # the loop's own kernels
        assert imported == {kind.mass_matrix.py_func.__module__}
        assert "_law" not in source and "_abi.call(address" in source
    for c in controllers.BUILTIN:
        source = Path(engine.law_part(c).module.__file__).read_text()
        assert re.findall(r"^from (\S+) import (\w+) as _law$", source, re.M) == [
            (c.law.py_func.__module__, c.law.py_func.__name__)]
        assert "plants" not in source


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


def test_a_user_law_compiles_its_entry_and_leaves_the_loop_alone(tmp_path):
    """In fresh processes: the loop of the two-link kind is the same module with and
    without a law file loaded (its name is its digest) and loads without compiling; the
    law's own entry is the one part left to compile, and compiled once it is cached."""
    import manipctl

    manipctl.simulate(manipctl.load_scenario("paper", ["sim.horizon=0.001"]))  # compiled
    law_file = tmp_path / "fresh_law.py"
    law_file.write_text((ROOT / "examples/laws/ctc_user.py").read_text()
                        + f"\n# {time.time_ns()}: a file no other test compiled\n")
    script = textwrap.dedent(f"""
        import sys
        import manipctl
        from manipctl import engine
        models = manipctl.load_scenario("paper").models()
        fresh = []
        if sys.argv[1] == "law":
            (law,) = manipctl.load_laws({str(law_file)!r})
            eng = engine.for_controller(law, models[0])
            fresh = [p.family for p in eng.parts if p.needs_compiling()]
            manipctl.simulate(manipctl.load_scenario("paper", ["sim.horizon=0.001"]), law)
        loop = engine.for_controller(manipctl.controllers.get("ctc"), models[0]).parts[1]
        print(loop.module.__name__, loop.needs_compiling(), ",".join(fresh) or "-")
    """)
    names = []
    for arg in ("plain", "law", "law"):
        out = subprocess.run([sys.executable, "-c", script, arg], capture_output=True,
                             text=True, check=True, env=os.environ)
        names.append(out.stdout.split())
    assert names[0][:2] == names[1][:2] == names[2][:2] and names[0][1] == "False"
    assert names[1][2].startswith("law-") and "loop" not in names[1][2]
    assert names[2][2] == "-", "the law's entry compiled once is loaded from the cache"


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
    ({"space": Space(ranges={"kq": Range(1.0, 2.0)})}, "search space: 'kq' is not a gain"),
    ({"space": {"k": [1, 2]}}, "space must be a manipctl.lawkit.Space"),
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


def test_an_unwritable_cache_is_one_warning_and_compiles_in_memory(tmp_path, monkeypatch,
                                                                  capfd):
    """A cache folder that cannot be written (here a file in its place) is one warning
    line; the law file's copy and the engine modules go to a temporary folder of the
    process, and a law's entry compiles there and runs."""
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    monkeypatch.setenv("MANIPCTL_CACHE_DIR", str(blocked))
    from manipctl.controllers import plugins

    module = plugins.module_from_source(b"X = 1  # a module no other test imports\n",
                                        "my_law.py")
    assert module.X == 1 and not str(module.__file__).startswith(str(blocked))
    entry = engine.load_module("manipctl", "law-in-memory",
                               engine.generate.law_entry(controllers.get("ctc").law, "t"))
    assert not str(entry.__file__).startswith(str(blocked))
    from manipctl.kernels import law_abi

    assert law_abi.address(entry.entry) > 0
    warnings = [ln for ln in capfd.readouterr().err.splitlines() if "warning" in ln]
    assert len(warnings) == 2, warnings           # one per folder: the laws' and the cache
    assert all("cannot write the cache" in w and "compiling in memory" in w for w in warnings)
    assert not blocked.is_dir()


def test_a_writable_cache_gives_no_warning(tmp_path, capfd):
    from manipctl.cache import writable_dir

    assert writable_dir(tmp_path / "new" / "cache") == tmp_path / "new" / "cache"
    assert "warning" not in capfd.readouterr().err


def test_a_damaged_cache_entry_is_discarded_and_rebuilt_never_loaded(tmp_path):
    """A law's entry compiled and cached, its machine code then damaged on disk: the next
    process says so in one line, compiles it again and gets the same run; the one after
    loads the rebuilt entry silently."""
    law_file = tmp_path / "damaged_law.py"
    law_file.write_text((ROOT / "examples/laws/ctc_user.py").read_text()
                        + f"\n# {time.time_ns()}: a file no other test compiled\n")
    script = textwrap.dedent(f"""
        import sys
        import manipctl
        from manipctl import engine
        (law,) = manipctl.load_laws({str(law_file)!r})
        r = manipctl.simulate(manipctl.load_scenario("paper", ["sim.horizon=0.01"]), law)
        fn = engine.law_part(law).function
        print(repr(float(r.q[-1, 0])), fn._cache._cache_path, fn._cache._cache_file._index_name)
    """)

    def run():
        out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                             check=True, env=os.environ)
        return out.stdout.split(), out.stderr

    (first, folder, index), _ = run()
    data = [p for p in Path(folder).glob(index.replace(".nbi", "") + "*.nbc")]
    assert data, "the entry's compiled code is on disk"
    for path in data:
        path.write_bytes(b"not what numba wrote")
    (second, *_), err = run()
    assert second == first
    warned = [ln for ln in err.splitlines() if "discarded a damaged cache entry" in ln]
    assert len(warned) == 1 and "of the law 'ctc-user'" in warned[0], err
    assert "closed loop" not in err, "the loop, intact, is not recompiled"
    (third, *_), err = run()
    assert third == first and "damaged" not in err and "compiling" not in err


def test_parts_compiled_side_by_side_are_announced_once_and_loaded_after(tmp_path, paper,
                                                                        monkeypatch):
    """``compile_all``: the parts a comparison needs (here two new laws' entries; the
    loop is cached) compile in worker processes, announced once; this process then loads
    them from the cache without compiling, and each part's time is recorded."""
    import contextlib

    from manipctl.simulation import compile_all

    # the laws this test loads leave the registry as it was
    monkeypatch.setattr(controllers.catalog, "_REGISTRY", dict(controllers.catalog._REGISTRY))
    text = (ROOT / "examples/laws/ctc_user.py").read_text()
    laws = []
    for i in range(2):
        path = tmp_path / f"side_by_side_{i}.py"
        path.write_text(text.replace('"ctc-user"', f'"ctc-side-{i}"')
                        + f"\n# {time.time_ns()}\n")
        laws += controllers.load_laws(str(path))
    jobs = []

    @contextlib.contextmanager
    def hook(job):
        jobs.append(job)
        yield

    parts = [engine.law_part(c) for c in laws]
    assert all(p.needs_compiling() for p in parts)
    compile_all(paper, [*laws, "ctc"], on_compile=hook, workers=2)
    assert len(jobs) == 1 and {p.family for p in jobs[0].parts} >= {p.family for p in parts}
    assert jobs[0].workers == 2 and "on 2 cores" in jobs[0].title
    assert not any(p.needs_compiling() for p in parts)
    assert all(not p.function.signatures for p in parts), "compiled by the workers"
    times = engine.compile_times()
    assert all(times[p.family] > 0 for p in parts)
    compile_all(paper, laws, on_compile=hook)
    assert len(jobs) == 1, "nothing left to compile: no announcement"


def test_an_estimate_is_measured_for_its_shape_or_says_it_is_a_first_guess(tmp_path,
                                                                           monkeypatch):
    monkeypatch.setenv("MANIPCTL_CACHE_DIR", str(tmp_path))
    assert engine.compile_estimate("law-mine") == (1.5, False)     # nothing measured here
    engine.record_compile_time("law-other", 0.8)
    assert engine.compile_estimate("law-mine") == (0.8, False)     # another law: a guess
    engine.record_compile_time("law-mine", 0.6)
    assert engine.compile_estimate("law-mine") == (0.6, True)
    assert engine.compile_estimate("loop-twolink") == (25.0, False)
    from types import SimpleNamespace

    def job(*estimates, workers=1):
        return engine.Compilation(tuple(
            SimpleNamespace(title=f"the law 'l{i}'", family=f"law-l{i}",
                            compile_estimate=lambda e=e: e) for i, e in enumerate(estimates)),
            workers=workers)

    assert job((2.0, False)).estimate_text() == "about 2 s: a first guess"
    assert job((0.4, True)).estimate_text() == "under a second, as measured here"
    assert job((2.0, True)).estimate_text() == "about 2 s, as measured here"
    assert job((2.0, True), (1.0, False)).estimate_text().endswith("a first guess")
    assert job((20.0, True), (4.0, True), (4.0, True), workers=2).seconds == 20.0
    assert job((6.0, True), (6.0, True), (6.0, True), workers=2).seconds == 9.0


def test_two_threads_first_calling_one_engine_announce_its_compilation_once(monkeypatch,
                                                                           one_part_engine):
    """The comparison runs its own runs in a thread beside its studies: both reach the
    engine's first call before it is compiled, and it is announced (and timed) once."""
    import contextlib
    import threading
    import time

    announced = []

    @contextlib.contextmanager
    def hook(eng):
        announced.append(eng)
        yield

    eng = one_part_engine()

    def call():
        time.sleep(0.2)                      # long enough for the other thread to arrive
        eng.compiled = True

    threads = [threading.Thread(target=engine.first_call, args=(eng, call),
                                kwargs={"on_compile": hook}) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(announced) == 1 and len(eng.recorded) == 1


def test_the_kernels_cached_code_is_dropped_when_a_source_changes_and_only_then(tmp_path,
                                                                              monkeypatch):
    """``purge_stale_cache``: numba keys a cached function on its own file only, so the
    cached code of a package whose kernels inline each other goes when any of its sources
    changes (content, not time), and stays when none did (a touched but unchanged file)."""
    from numba.core import config

    from manipctl.kernels import purge_stale_cache

    monkeypatch.setattr(config, "CACHE_DIR", "")
    root = tmp_path / "pkg"
    (root / "__pycache__").mkdir(parents=True)
    source = root / "blocks.py"
    source.write_text("X = 1\n")

    def cached():
        for name in ("blocks.f-1.py311.nbi", "blocks.f-1.py311.1.nbc"):
            (root / "__pycache__" / name).touch()

    purge_stale_cache(root)                      # the first look: stamps written
    cached()
    purge_stale_cache(root)
    assert len(list((root / "__pycache__").glob("*.nb?"))) == 2
    os.utime(source, ns=(time.time_ns(), time.time_ns() + 10**9))   # touched, same text
    purge_stale_cache(root)
    assert len(list((root / "__pycache__").glob("*.nb?"))) == 2
    source.write_text("X = 2\n")                 # edited
    purge_stale_cache(root)
    assert not list((root / "__pycache__").glob("*.nb?"))


def test_a_new_plant_kind_or_template_edit_renames_only_what_depends_on_it(monkeypatch):
    """What names each generated module: a loop digests the kernels and the engine package
    and its own kind's files (not another kind's: a new kind recompiles no other loop); a
    law's entry digests the law, what it reaches and the protocol, not the loop's template
    (an edit of the template recompiles the loops, never a law)."""
    from manipctl.engine import generate, modules, sources

    files = {p.name for p in sources.kernel_source_files()}
    assert "loop.py" in files and "law_abi.py" in files and "vectorize.py" in files
    assert "compiling.py" not in files and "parallel.py" not in files
    assert not any("plants" in str(p) for p in sources.kernel_source_files())
    twolink, chain = kinds.KINDS[0], kinds.KINDS[1]
    reached = {p.name for f in generate.plant_functions(twolink)
               for p in sources.reached(f)[0]}
    assert "twolink.py" in reached
    assert {p.name for f in generate.plant_functions(chain) for p in sources.reached(f)[0]
            }.isdisjoint({"twolink.py"} - {"chain.py"}) and "chain.py" not in reached

    def names():
        return (engine.kind_loop.__wrapped__(0).__name__,
                engine.engines.law_module(controllers.get("ctc")).__name__)

    before = names()
    monkeypatch.setattr(modules, "kernel_sources", lambda: b"an edited loop template")
    after = names()
    assert after[0] != before[0], "the loop is renamed (recompiled)"
    assert after[1] == before[1], "the law's entry is not"


@pytest.mark.parametrize("entry_loads, flushed", [(True, ["loop"]), (False, ["law"])])
def test_a_failed_load_discards_only_the_part_that_is_damaged(entry_loads, flushed, capfd):
    """A first call that fails to load (not a compile error): the law's entry, tried on
    its own, is discarded if it is what fails, else the rest (the loop); the call is then
    made again, which compiles what was discarded."""
    from types import SimpleNamespace

    gone = []

    def part(name, signature, compile_ok=True):
        def compile_():
            if not compile_ok:
                raise EOFError("truncated")
        cache = SimpleNamespace(flush=lambda: gone.append(name))
        return SimpleNamespace(family=name, title=f"the {name}", signature=signature,
                               function=SimpleNamespace(_cache=cache), compile=compile_,
                               needs_compiling=lambda: False)

    eng = SimpleNamespace(title="the engine", vectorized=False, controllers=(),
                          parts=(part("law", "sig", entry_loads), part("loop", None)),
                          needs_compiling=lambda: False)
    calls = []

    def call():
        calls.append(1)
        if len(calls) == 1:
            raise EOFError("Ran out of input")

    engine.first_call(eng, call)
    assert gone == flushed and len(calls) == 2
    (line,) = [ln for ln in capfd.readouterr().err.splitlines() if "warning" in ln]
    assert f"damaged cache entry of the {flushed[0]}" in line or "of the engine" in line


def test_an_interrupted_parallel_compilation_leaves_no_worker(tmp_path):
    """Ctrl-C while the workers compile: ``compile_parts`` returns at once (the interrupt
    raised), and no worker process is left."""
    import _thread
    import importlib.util
    import multiprocessing
    import threading
    from types import SimpleNamespace

    path = tmp_path / "slow_part.py"
    path.write_text("import time\n\nclass _Slow:\n    def compile(self, signature):\n"
                    "        time.sleep(60)\n\nrun = _Slow()\n")
    spec = importlib.util.spec_from_file_location("slow_part", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    parts = [(SimpleNamespace(family=f"loop-slow-{i}", title=f"slow part {i}", module=module,
                              name="run", signature=None, needs_compiling=lambda: True,
                              compile_estimate=lambda: (60.0, False)), ()) for i in range(2)]
    # Ctrl-C handled here whatever this process inherited (a shell starts a background
    # job with SIGINT ignored, and interrupt_main then does nothing)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    threading.Timer(3.0, _thread.interrupt_main).start()
    start = time.perf_counter()
    try:
        with pytest.raises(KeyboardInterrupt):
            engine.compile_parts(parts, workers=2)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert time.perf_counter() - start < 15, "the workers were not waited for"
    assert multiprocessing.active_children() == []


def test_two_widths_of_one_batch_family_are_both_compiled(tmp_path):
    """Two batch engines of one law and arm (one family, ``batch-...``) at two widths are two
    functions: ``compile_parts`` compiles each (it once kept one per family, so the second
    width compiled at its first call, inside the study)."""
    import importlib.util
    from types import SimpleNamespace

    parts = []
    for width in (8, 32):
        path = tmp_path / f"width_{width}.py"
        path.write_text("from pathlib import Path\n\nclass _Part:\n"
                        "    def compile(self, signature):\n"
                        f"        Path({str(tmp_path / f'compiled-{width}')!r}).touch()\n\n"
                        "run = _Part()\n")
        spec = importlib.util.spec_from_file_location(f"width_{width}", path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        parts.append((SimpleNamespace(family="batch-law-twolink-2-continuous",
                                      title=f"{width} lanes", module=module, name="run",
                                      signature=None, needs_compiling=lambda: True,
                                      compile_estimate=lambda: (1.0, True),
                                      record_compile_time=lambda seconds: None), ()))
    engine.compile_parts(parts, workers=2)
    assert (tmp_path / "compiled-8").exists() and (tmp_path / "compiled-32").exists()
