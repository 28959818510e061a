"""The import rule: layers from the command line down to the kernels, no cycle, no private name
across modules (pyproject.toml's [tool.importlinter] and the package docstrings say which).

(i)   every import-linter contract of pyproject.toml holds on the tree (one test a contract);
(ii)  a contract does fail: a temporary package with an import against it is BROKEN, and
      KEPT once that import is gone;
(iii) the file-level import graph read with ``ast`` (imports inside functions too): no import
      cycle, no ``_private`` name of another module imported or used, nothing inside the
      package importing the facade ``manipctl``, no submodule importing its own package's
      ``__init__``; each shown to be found in a temporary tree.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
LINT_IMPORTS = Path(sys.executable).parent / "lint-imports"



# ---------------------------------------------------------------------- import-linter
def lint(cwd: Path, pythonpath: Path, *args: str) -> subprocess.CompletedProcess:
    """lint-imports of this interpreter's environment, run in ``cwd`` (its pyproject.toml)
    with ``pythonpath`` first on the path (the tree it lints)."""
    env = {**os.environ,
           "PYTHONPATH": os.pathsep.join(p for p in (str(pythonpath),
                                                     os.environ.get("PYTHONPATH")) if p)}
    return subprocess.run([str(LINT_IMPORTS), "--no-cache", "--no-logo", *args], cwd=cwd,
                          env=env, capture_output=True, text=True, timeout=300)


def contract_ids() -> list[str]:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return [c["id"] for c in config["tool"]["importlinter"]["contracts"]]


@pytest.mark.parametrize("contract", contract_ids())
def test_contract_is_kept_on_the_tree(contract):
    run = lint(ROOT, SRC, "--contract", contract)
    assert run.returncode == 0 and "1 kept, 0 broken" in run.stdout, run.stdout + run.stderr


def test_every_module_of_manipctl_is_in_a_layer():
    """The layers contract is exhaustive: a new module must be placed in it."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    layers = next(c for c in config["tool"]["importlinter"]["contracts"] if c["id"] == "layers")
    assert layers["containers"] == ["manipctl"] and layers["exhaustive"] is True
    assert layers["layers"][0] == "__main__" and layers["layers"][1] == "cli"
    assert layers["layers"][-1] == "kernels"


def write_tree(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


LAYERED_CONFIG = """
[tool.importlinter]
root_package = "layered"

[[tool.importlinter.contracts]]
id = "layers"
name = "top over left | right over base"
type = "layers"
containers = ["layered"]
exhaustive = true
layers = ["top", "left | right", "base"]
"""

LAYERED = {
    "pyproject.toml": LAYERED_CONFIG,
    "layered/__init__.py": '"""A package of three layers."""\n',
    "layered/top.py": "from . import left, right\n",
    "layered/left.py": "from . import base\n",
    "layered/right.py": "from .base import VALUE\n",
    "layered/base.py": "VALUE = 1\n",
}

#: (the file, its text with the bad import, the chain import-linter reports)
BAD_IMPORTS = {
    "upward, inside a function": (
        "layered/base.py",
        "VALUE = 1\n\n\ndef later():\n    from . import top\n\n    return top\n",
        "layered.base -> layered.top"),
    "between independent siblings": (
        "layered/left.py", "from . import base, right\n", "layered.left -> layered.right"),
}


@pytest.mark.parametrize("case", BAD_IMPORTS)
def test_a_layers_contract_fails_on_a_bad_import_and_holds_without_it(tmp_path, case):
    write_tree(tmp_path, LAYERED)
    assert lint(tmp_path, tmp_path).returncode == 0           # the package as it should be
    name, bad, chain = BAD_IMPORTS[case]
    (tmp_path / name).write_text(bad)
    run = lint(tmp_path, tmp_path)
    assert run.returncode != 0, run.stdout + run.stderr
    assert "top over left | right over base BROKEN" in run.stdout
    assert chain in run.stdout
    (tmp_path / name).write_text(LAYERED[name])               # the bad import gone
    run = lint(tmp_path, tmp_path)
    assert run.returncode == 0 and "top over left | right over base KEPT" in run.stdout, \
        run.stdout + run.stderr


# ---------------------------------------------------------------------- the ast graph
def modules_of(src: Path, package: str) -> dict[str, Path]:
    """Dotted name -> file of every module of ``package`` under ``src`` (a package is its
    ``__init__.py``)."""
    out = {}
    for path in sorted((src / package).rglob("*.py")):
        parts = path.relative_to(src).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


class Graph:
    """The file-level import graph of a package: ``edges`` (module -> the modules it
    imports, at the top or in functions), and the breaches of the rule found while reading
    it: ``private`` (a ``_name`` of another module imported, or used as ``module._name``),
    ``facade`` (the package's ``__init__`` imported from inside), ``own_package`` (a
    submodule importing its own package's ``__init__``)."""

    def __init__(self, src: Path, package: str):
        self.package = package
        self.modules = modules_of(src, package)
        self.edges: dict[str, set[str]] = {m: set() for m in self.modules}
        self.private: list[str] = []
        self.facade: list[str] = []
        self.own_package: list[str] = []
        for name, path in self.modules.items():
            self._read(name, ast.parse(path.read_text(), str(path)))
        self.private = sorted(set(self.private))

    def _base(self, module: str, node: ast.ImportFrom) -> str:
        if not node.level:
            return node.module or ""
        parts = module.split(".")
        if self.modules[module].name != "__init__.py":
            parts = parts[:-1]                       # a module's package
        parts = parts[: len(parts) - (node.level - 1)]
        return ".".join(parts + ([node.module] if node.module else []))

    def _inside(self, name: str) -> bool:
        return name == self.package or name.startswith(self.package + ".")

    def _target(self, dotted: str) -> str | None:
        """The module of the package that ``dotted`` (a module or a name in one) is."""
        while dotted and dotted not in self.modules:
            dotted = dotted.rpartition(".")[0]
        return dotted or None

    def _edge(self, module: str, target: str) -> None:
        if target == module:
            return
        self.edges[module].add(target)
        if target == self.package:
            self.facade.append(f"{module} imports {target}")
        elif module.startswith(target + ".") and self.modules[target].name == "__init__.py":
            self.own_package.append(f"{module} imports its package {target}")

    def _read(self, module: str, tree: ast.Module) -> None:
        aliases: set[str] = set()        # local names bound to a module of the package
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                base = self._base(module, node)
                if not self._inside(base):
                    continue
                for a in node.names:
                    full = f"{base}.{a.name}"
                    target = full if full in self.modules else self._target(base)
                    if target is None:
                        continue
                    self._edge(module, target)
                    if full in self.modules:
                        aliases.add(a.asname or a.name)
                    if _private(a.name) and target != module:
                        self.private.append(f"{module} imports {base}.{a.name}")
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if self._inside(a.name) and (target := self._target(a.name)):
                        self._edge(module, target)
                        if a.asname:
                            aliases.add(a.asname)
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and _private(node.attr)
                    and isinstance(node.value, ast.Name) and node.value.id in aliases):
                self.private.append(f"{module} uses {node.value.id}.{node.attr}")

    def cycles(self) -> list[list[str]]:
        """The strongly connected components of more than one module (Tarjan, iterative)."""
        index: dict[str, int] = {}
        low: dict[str, int] = {}
        stack: list[str] = []
        on: set[str] = set()
        out = []
        for root in sorted(self.edges):
            if root in index:
                continue
            work = [(root, iter(sorted(self.edges[root])))]
            index[root] = low[root] = len(index)
            stack.append(root)
            on.add(root)
            while work:
                v, children = work[-1]
                w = next(children, None)
                if w is not None:
                    if w not in index:
                        index[w] = low[w] = len(index)
                        stack.append(w)
                        on.add(w)
                        work.append((w, iter(sorted(self.edges[w]))))
                    elif w in on:
                        low[v] = min(low[v], index[w])
                    continue
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    component = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        component.append(w)
                        if w == v:
                            break
                    if len(component) > 1:
                        out.append(sorted(component))
        return sorted(out)


@pytest.fixture(scope="module")
def tree() -> Graph:
    return Graph(SRC, "manipctl")


def test_the_graph_reads_the_whole_package(tree):
    assert {"manipctl", "manipctl.cli", "manipctl.kernels.loop", "manipctl.paper.compare"} \
        <= set(tree.modules)
    assert "manipctl.paper.ranking" in tree.edges["manipctl.paper.plots"]
    assert "manipctl.cli" in tree.edges["manipctl.__main__"]


def test_no_import_cycle_between_files(tree):
    assert tree.cycles() == []


def test_no_private_name_across_modules(tree):
    assert tree.private == []


def test_nothing_inside_imports_the_facade(tree):
    assert tree.facade == []


def test_no_submodule_imports_its_own_package(tree):
    assert tree.own_package == []


BROKEN_TREE = {
    "pkg/__init__.py": "from .a import thing\n",
    "pkg/a.py": "from . import b\n\nthing = b.value\n",
    "pkg/b.py": "value = 1\n\n\ndef later():\n    from .a import thing\n\n    return thing\n",
    "pkg/c.py": "from .b import _hidden\n",
    "pkg/d.py": "from . import b as _b\n\nx = _b._hidden\n",
    "pkg/sub/__init__.py": "from .e import E\n",
    "pkg/sub/e.py": "from .. import thing\nfrom ..sub import E as E2\n\nE = thing\n",
}


def test_the_graph_finds_a_cycle_and_private_names(tmp_path):
    write_tree(tmp_path, BROKEN_TREE)
    graph = Graph(tmp_path, "pkg")
    assert graph.cycles() == [["pkg.a", "pkg.b"], ["pkg.sub", "pkg.sub.e"]]
    assert graph.private == ["pkg.c imports pkg.b._hidden", "pkg.d uses _b._hidden"]
    assert graph.facade == ["pkg.sub.e imports pkg"]
    assert graph.own_package == ["pkg.sub.e imports its package pkg.sub"]
    # the same tree without them
    write_tree(tmp_path, {"pkg/b.py": "value = 1\n", "pkg/c.py": "from .b import value\n",
                          "pkg/d.py": "from . import b\n\nx = b.value\n",
                          "pkg/sub/e.py": "from ..a import thing\n\nE = thing\n"})
    graph = Graph(tmp_path, "pkg")
    assert (graph.cycles(), graph.private, graph.facade, graph.own_package) == ([], [], [], [])
