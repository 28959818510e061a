"""docs/reference/api.md documents each object once, under one name: the site's API page
built (mkdocs, as `make docs`), each heading's object resolved, no class, function or
module reached twice (``Controller`` and ``Gains`` were documented three times: under
lawkit, controllers.base and controllers)."""

from __future__ import annotations

import importlib
import inspect
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


def resolve(target: str):
    parts = target.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for name in parts[cut:]:
            obj = getattr(obj, name)
        return obj
    raise ImportError(target)


def headings(html: str) -> list[str]:
    """The object paths of the API page's headings (mkdocstrings' ids)."""
    return re.findall(r'<h\d id="(manipctl[\w.]*)" class="doc doc-heading"', html)


def duplicates(names) -> list[tuple[str, str]]:
    """(first name, second name) of each class, function or module headed twice."""
    seen, twice = {}, []
    for name in names:
        obj = resolve(name)
        if not (inspect.isclass(obj) or inspect.isfunction(obj) or inspect.ismodule(obj)):
            continue
        if id(obj) in seen:
            twice.append((seen[id(obj)], name))
        else:
            seen[id(obj)] = name
    return twice


def build(tmp_path: Path, api: str | None = None) -> str:
    """The API page's HTML, the site built from a copy of docs/ (``api``: its api.md)."""
    config = tmp_path / "mkdocs.yml"
    docs = tmp_path / "docs"
    subprocess.run(["cp", "-r", str(ROOT / "docs"), str(docs)], check=True)
    subprocess.run(["cp", "-r", str(ROOT / "examples"), str(tmp_path / "examples")],
                   check=True)
    if api is not None:
        (docs / "reference" / "api.md").write_text(api)
    text = (ROOT / "mkdocs.yml").read_text().replace("paths: [src]",
                                                     f"paths: [{ROOT / 'src'}]")
    config.write_text(text)
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    subprocess.run([sys.executable, "-m", "mkdocs", "build", "--quiet", "-f", str(config),
                    "-d", str(tmp_path / "site")], check=True, env=env, cwd=tmp_path)
    return (tmp_path / "site" / "reference" / "api" / "index.html").read_text()


@pytest.mark.parametrize("old", [False, True])
def test_the_api_page_documents_each_object_once(tmp_path, old):
    """The page as it is, and, to show the check fails, with the two entries it had."""
    api = (ROOT / "docs" / "reference" / "api.md").read_text()
    if old:
        api = re.sub(r"::: manipctl\.controllers\n    options:\n      filters: .*\n",
                     "::: manipctl.controllers.base.Controller\n\n"
                     "::: manipctl.controllers.base.Gains\n\n::: manipctl.controllers\n", api)
        assert "controllers.base.Gains" in api
    names = headings(build(tmp_path, api))
    assert "manipctl.lawkit.Controller" in names and "manipctl.simulate" in names
    found = duplicates(names)
    if old:
        assert ("manipctl.lawkit.Controller", "manipctl.controllers.base.Controller") in found
    else:
        assert found == []
