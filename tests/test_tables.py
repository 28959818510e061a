"""Printed summaries (cli.tables.show): tables never cut a name or a number, at any width;
--format markdown, csv and json print the records alone on stdout."""

import contextlib
import csv
import io
import json
import math
from collections import Counter

import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st
from rich.console import Console
from rich.table import Table

from manipctl.cli import main
from manipctl.cli.tables import Column, show

#: a sweep summary as the issue printed it: long key names, two controllers whose names
#: share their first characters, numbers of many digits
RECORDS = [{"controllers.ftnhc-ppc.gamma": g, "ppf.rho_T": rho, "controller": c, "runs": 1,
            "error": e, "torque": tau}
           for g, rho, c, e, tau in [
               ("0.2", "0.001", "ftnhc-ppc", 0.00022743927330381997, 265.57239321219737),
               ("0.2", "0.001", "ftnhc-ppc-guarded", 0.0008210933074175308, 77.171997),
               ("0.4", "0.01", "ftnhc-ppc", 0.0026807770483194826, 73.526115),
               ("0.4", "0.01", "ftnhc-ppc-guarded", float("nan"), None)]]
COLUMNS = [Column("controllers.ftnhc-ppc.gamma", "controllers.ftnhc-ppc.gamma", key=True),
           Column("ppf.rho_T", "ppf.rho_T", key=True),
           Column("controller", "controller", key=True),
           Column("runs", "runs"), Column("max|x1| after T_s p50 / p95", "error"),
           Column("peak |tau| p50 / p95 (N m)", "torque")]


def printed(capsys, *args, **kwargs) -> str:
    show(*args, **kwargs)
    out = capsys.readouterr()
    assert out.err == ("sweep\n" if kwargs.get("print_as") == "markdown" else "")
    return out.out


def cut_words(text: str, records, columns, headers=True) -> list[str]:
    """The cells (and ``headers``) whose words do not all appear whole in ``text``."""
    found = set(text.split())
    return [w for c in columns if headers for w in c.header.split() if w not in found] + [
        w for r in records for c in columns for w in c.render(r).split()
        if w not in found and w + "," not in found]


def widest(text: str) -> int:
    return max(len(line) for line in text.splitlines())


def test_the_check_finds_what_a_plain_rich_table_cuts():
    """The check of these tests, on the table as it was printed before (rich's own
    column widths, 80 columns): the key's name and the longer controller's are cut."""
    table = Table(title="sweep")
    for c in COLUMNS:
        table.add_column(c.header)
    for r in RECORDS:
        table.add_row(*(c.render(r) for c in COLUMNS))
    out = Console(width=80, file=io.StringIO())
    with out.capture() as captured:
        out.print(table)
    cut = cut_words(captured.get(), RECORDS, COLUMNS)
    assert "controllers.ftnhc-ppc.gamma" in cut and "ftnhc-ppc-guarded" in cut


@pytest.mark.parametrize("width", [40, 60, 80, 100, 120, 200])
def test_no_name_or_number_is_cut_at_any_width(capsys, width):
    text = printed(capsys, RECORDS, COLUMNS, title="sweep", width=width)
    assert cut_words(text, RECORDS, COLUMNS) == []
    assert widest(text) <= width and "…" not in text


def test_a_table_that_fits_is_a_table_else_the_long_layout(capsys):
    wide = printed(capsys, RECORDS, COLUMNS, title="sweep", width=200)
    assert wide.count("┃") > 0 and len(wide.splitlines()) == 4 + 4 + 1     # one line a row
    narrow = printed(capsys, RECORDS, COLUMNS, title="sweep", width=80)
    assert "┃" not in narrow
    blocks = narrow.split("\n\n")
    assert len(blocks) == 4
    heading = " ".join(line for line in blocks[1].splitlines() if not line.startswith(" "))
    assert heading == ("controllers.ftnhc-ppc.gamma = 0.2, ppf.rho_T = 0.001, controller = "
                       "ftnhc-ppc-guarded")
    def fields(block):
        return {ln.rsplit("  ", 1)[0].strip(): ln.split()[-1]
                for ln in block.splitlines() if ln.startswith("  ")}

    assert fields(blocks[1])["peak |tau| p50 / p95 (N m)"] == "77.17"
    assert fields(blocks[3])["max|x1| after T_s p50 / p95"] == "nan"     # as fmt shows it
    assert fields(blocks[3])["peak |tau| p50 / p95 (N m)"] == "-"


def test_cells_wrap_at_spaces_in_as_few_lines_as_fit(capsys):
    records = [{"name": "ftnhc-ppc", "error": [0.0016469, 0.0010237, 0.0024339, 0.0040919,
                                               0.0027791, 0.0036608, 0.0028812]}]
    columns = [Column("controller", "name", key=True),
               Column("max |x1| after T_s (rad)", "error")]
    text = printed(capsys, records, columns, transpose=True, width=60)
    assert "┃" in text and cut_words(text, records, columns) == []
    assert widest(text) <= 60
    # 60 columns: label and list share the room so that each takes two lines
    assert sum("0.00" in line for line in text.splitlines()) == 2
    assert sum("T_s" in line for line in text.splitlines()) == 1


@settings(max_examples=80, deadline=None)
@given(st.lists(st.lists(st.text(st.characters(min_codepoint=33, max_codepoint=126),
                                 min_size=1, max_size=30), min_size=3, max_size=3),
                min_size=1, max_size=6),
       st.integers(20, 160))
def test_random_cells_are_never_lost(rows, width):
    """Any text (brackets included: no markup), any width: no line wider than the width,
    every character shown; no word cut where the long layout has room for it."""
    records = [dict(zip("abc", r, strict=True)) for r in rows]
    columns = [Column("a name", "a", key=True), Column("b header words", "b"),
               Column("c", "c", align="left")]
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        show(records, columns, width=width)
    text = buf.getvalue()
    assert widest(text) <= width and "…" not in text
    shown = Counter("".join(text.split()))
    assert not Counter("".join(cell for r in rows for cell in r)) - shown
    if max(len(cell) for r in rows for cell in r) <= width - 20:
        # (the long layout heads a block with the key's value alone)
        assert cut_words(text, records, columns, headers="┃" in text) == []


def test_markdown_is_a_pipe_table_with_every_cell(capsys):
    text = printed(capsys, RECORDS, COLUMNS, print_as="markdown", title="sweep")
    lines = text.splitlines()
    assert lines[0].startswith("| controllers.ftnhc-ppc.gamma |") and r"max\|x1\|" in lines[0]
    assert lines[1] == "|---|---|---|---:|---:|---:|"
    assert len(lines) == 2 + len(RECORDS)
    assert "| 0.2 | 0.001 | ftnhc-ppc-guarded | 1 | 0.0008211 | 77.17 |" in lines


def test_csv_and_json_are_the_records_at_full_precision(capsys):
    rows = list(csv.DictReader(io.StringIO(printed(capsys, RECORDS, COLUMNS,
                                                   print_as="csv"))))
    assert [float(r["error"]) for r in rows[:3]] == [r["error"] for r in RECORDS[:3]]
    assert rows[3]["torque"] == "" and math.isnan(float(rows[3]["error"]))
    data = json.loads(printed(capsys, RECORDS, COLUMNS, print_as="json"))
    assert data[:3] == RECORDS[:3] and data[3]["error"] is None     # NaN: null


def test_csv_flattens_nested_values(capsys):
    records = [{"controller": "a", "max": [1.5, 2.5], "law": {"gamma": 0.8}}]
    text = printed(capsys, records, [Column("c", "controller", key=True)], print_as="csv")
    assert text.splitlines() == ["controller,max_1,max_2,law.gamma", "a,1.5,2.5,0.8"]


# ---------------------------------------------------------------------- commands
def invoke(*args, **env):
    return CliRunner(env=env).invoke(main, [str(a) for a in args])


def test_run_prints_json_alone_on_stdout(tmp_path):
    res = invoke("run", "--set", "sim.horizon=0.5", "--no-figures", "--out", tmp_path / "r",
                 "--format", "json")
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    stored = json.loads((tmp_path / "r" / "metrics.json").read_text())["controllers"]
    assert data == [{"controller": "ftnhc-ppc", **stored["ftnhc-ppc"]}]
    assert f"wrote {tmp_path / 'r'}" in res.stderr


def test_run_table_at_80_columns_keeps_every_number(tmp_path):
    res = invoke("run", "--set", "sim.horizon=0.5", "--no-figures", "--out", tmp_path / "r",
                 COLUMNS="80")
    assert res.exit_code == 0, res.output
    assert "…" not in res.stdout and widest(res.stdout) <= 80
    m = json.loads((tmp_path / "r" / "metrics.json").read_text())["controllers"]["ftnhc-ppc"]
    for value in m["max_abs_torque"]:
        assert f"{value:.4g}" in res.stdout
    assert "wrote" not in res.stdout


@pytest.mark.parametrize("value, match", [
    ("jpg", "--format: 'jpg': expected a comma list of figure formats (png, pdf, svg) and "
            "at most one of table, markdown, csv, json"),
    ("json,csv", "--format: json, csv: give at most one of table, markdown, csv, json"),
    ("", "--format: nothing given"),
])
def test_run_format_errors_are_one_line(tmp_path, value, match):
    res = invoke("run", "--format", value, "--out", tmp_path / "r")
    assert res.exit_code == 2 and res.output.count("\n") == 1
    assert res.output.startswith(f"error: {match}") and not (tmp_path / "r").exists()


@pytest.mark.parametrize("command", [["scenarios"], ["controllers"],
                                     ["replay", "nowhere", "0"]])
def test_an_unknown_print_format_is_one_line(command):
    res = invoke(*command, "--format", "yaml")
    assert res.exit_code == 2
    assert res.output.strip() == ("error: --format: 'yaml': expected one of table, "
                                  "markdown, csv, json")


def test_study_summary_as_csv_and_at_80_columns(tmp_path):
    args = ["study", "sweep", "paper", "--grid", "controllers.ftnhc-ppc.gamma=0.2,0.4",
            "-c", "ftnhc-ppc,ftnhc-ppc-guarded", "--set", "sim.horizon=0.3", "--jobs", "1",
            "--no-figures"]
    res = invoke(*args, "--out", tmp_path / "s", "--format", "csv")
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(io.StringIO(res.stdout)))
    assert [r["controller"] for r in rows] == ["ftnhc-ppc", "ftnhc-ppc-guarded"] * 2
    stored = json.loads((tmp_path / "s" / "summary.json").read_text())["summary"]
    assert [float(r["max_abs_torque_p50"]) for r in rows] == [
        s["max_abs_torque_p50"] for s in stored]
    res = invoke(*args, "--out", tmp_path / "s", "--resume", COLUMNS="80")
    assert res.exit_code == 0, res.output
    assert "ftnhc-ppc-guarded" in res.stdout and "…" not in res.stdout
    assert widest(res.stdout) <= 80


def test_controllers_and_scenarios_lists(tmp_path):
    res = invoke("controllers", COLUMNS="80")
    assert "ftnhc-ppc-guarded\n" in res.stdout and "…" not in res.stdout
    assert widest(res.stdout) <= 80
    data = json.loads(invoke("controllers", "--format", "json").stdout)
    letter = next(c for c in data if c["name"] == "ftnhc-ppc")
    assert letter["gains"]["gamma"] == 0.8 and letter["state"] == ["eta"]
    rows = list(csv.DictReader(io.StringIO(invoke("scenarios", "--format", "csv").stdout)))
    assert {"paper", "panda", "ur5"} <= {r["name"] for r in rows}


def test_a_sweep_of_single_runs_is_one_table_with_units_and_no_percentiles(tmp_path):
    """12 grid points of one run each: one table at 80 columns (not 12 blocks of 8 lines),
    a unit in every header of a quantity, the runs' own values (no "p50 / p95")."""
    args = ["study", "sweep", "paper", "--grid", "ppf.rho_T=0.001,0.01,0.1", "--grid",
            "controllers.ftnhc-ppc.gamma=0.2,0.4,0.8,1.6", "-c", "ftnhc-ppc", "--set",
            "sim.horizon=0.3", "--jobs", "1", "--no-figures", "--out", tmp_path / "s"]
    res = invoke(*args, COLUMNS="80")
    assert res.exit_code == 0, res.output
    out = res.stdout
    assert widest(out) <= 80 and "…" not in out
    assert out.count("┏") == 1 and "p50" not in out and "p95" not in out
    for unit in ("rho_T", "(rad)", "(N m)", "kept (%)", "failure (s)"):
        assert unit in out, unit
    assert "gamma = controllers.ftnhc-ppc.gamma" in out           # the whole key, once
    rows = [ln for ln in out.splitlines() if ln.startswith("│")]
    assert len(rows) == 12


def test_study_columns_give_percentiles_where_rows_have_several_runs():
    from types import SimpleNamespace

    from manipctl.cli.study import summary_columns, summary_title

    spec = SimpleNamespace(grid=[("ppf.rho_T", [0.1])], controllers=["ftnhc-ppc"])
    row = {"runs": 20, "not_simulated": 0, "max_abs_error_after_Ts_p50": 1e-3,
           "max_abs_error_after_Ts_p95": 2e-3}
    (column,) = [c for c in summary_columns(spec, [row]) if "x1" in c.header]
    assert column.header == "max |x1| after T_s (rad)" and column.render(row) == "0.001 / 0.002"
    assert "p50 / p95" in summary_title(spec, "sweep", [row])
    row["runs"] = 1
    columns = summary_columns(spec, [row])
    (column,) = [c for c in columns if "x1" in c.header]
    assert column.render(row) == "0.001" and "controller" not in [c.header for c in columns]
    assert "p50" not in summary_title(spec, "sweep", [row])


def test_errors_wrap_at_spaces_on_a_terminal_and_stay_one_line_in_a_log(capsys):
    from manipctl.cli import tables

    text = ("error: --set controllers.ftnhc-ppc-guarded.eta_max=abc: expected a number "
            "for the ceiling of the adaptive gain (a float > 0), see docs/laws/ftnhc-ppc.md")
    lines = tables.wrapped(text, 80).splitlines()
    assert len(lines) == 2 and all(len(ln) <= 80 for ln in lines)
    assert " ".join(ln.strip() for ln in lines) == text          # no word cut, none lost
    assert lines[1].startswith("  ")
    tables.error(text)                                      # stderr is not a terminal here
    assert capsys.readouterr().err == text + "\n"


@pytest.mark.parametrize("width", range(36, 61, 2))
def test_a_headers_unit_in_parentheses_never_breaks(capsys, width):
    """rich wrapped "peak |tau| (N m)" into "(N" and "m)" on two lines: the unit is kept
    whole on its line, and no word of the header is lost."""
    records = [{"c": "ftnhc-ppc-guarded", "peak": 41880.0, "rms": 1556.0}]
    columns = [Column("controller", "c", key=True), Column("peak |tau| (N m)", "peak"),
               Column("RMS tau (N m)", "rms")]
    out = printed(capsys, records, columns, width=width)
    assert widest(out) <= width and "4.188e+04" in out
    assert out.count("(N m)") == 2 and not any(
        line.rstrip(" ┃").endswith("(N") for line in out.splitlines())


def test_messages_wrap_at_spaces_on_a_terminal_and_stay_one_line_in_a_log(monkeypatch,
                                                                          capsys):
    from manipctl.cli import tables

    text = ("manipctl: compiling the closed loop of the twolink arm and 11 laws on 2 cores "
            "(once, about 25 s: a first guess; later runs load it from the cache)")
    term = Console(file=io.StringIO(), force_terminal=True, width=40, highlight=False)
    monkeypatch.setattr(tables, "messages", term)
    tables.say(text)
    lines = term.file.getvalue().splitlines()
    assert len(lines) > 2 and all(len(ln) <= 40 for ln in lines)
    assert " ".join(ln.strip() for ln in lines) == text             # no word cut
    log = Console(file=io.StringIO(), force_terminal=False, width=40, highlight=False)
    monkeypatch.setattr(tables, "messages", log)
    tables.say(text)
    assert log.file.getvalue() == text + "\n"
