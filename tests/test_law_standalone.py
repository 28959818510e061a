"""A law file that imports a file beside it breaks the stand-alone rule (manipctl imports a
copy of the law file, not its folder): one line naming the file it imports and the rule,
exit status 2, where Python said only ``No module named 'helpers'``."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from manipctl.cli import main
from manipctl.controllers import load_laws
from manipctl.errors import ConfigError

LAW = (Path(__file__).parents[1] / "examples" / "laws" / "ctc_user.py").read_text()


def law_importing(tmp_path: Path, module: str, make_sibling: bool) -> Path:
    if make_sibling:
        (tmp_path / f"{module}.py").write_text("GAIN = 2.0\n")
    path = tmp_path / "my_law.py"
    path.write_text(f"import {module}  # noqa: F401\n" + LAW)
    return path


def test_a_law_importing_a_file_beside_it_names_the_rule(tmp_path):
    path = law_importing(tmp_path, "helpers_for_my_law", make_sibling=True)
    with pytest.raises(ConfigError) as info:
        load_laws(str(path))
    message = str(info.value)
    assert "\n" not in message
    assert "imports 'helpers_for_my_law', a file beside it" in message
    assert "must stand alone" in message and "docs/own-controller.md" in message
    res = CliRunner().invoke(main, ["controllers", "--law", str(path)])
    assert res.exit_code == 2 and "a law file must stand alone" in res.output
    assert len(res.output.strip().splitlines()) == 1


def test_a_missing_module_that_is_no_sibling_keeps_its_own_message(tmp_path):
    path = law_importing(tmp_path, "no_such_module_anywhere", make_sibling=False)
    with pytest.raises(ConfigError) as info:
        load_laws(str(path))
    assert "does not import" in str(info.value) and "stand alone" not in str(info.value)
    assert "no_such_module_anywhere" in str(info.value)
