"""``manipctl run``, ``manipctl scenarios`` and ``manipctl controllers``.

Layer: ``manipctl.cli`` (a command module); imports ``simulation``, ``output``, ``scenario``
and ``controllers`` below. Used by ``cli/__init__.py`` only.
"""

from __future__ import annotations

import sys

import click

from .. import controllers
from ..errors import ConfigError, ManipctlError
from ..output import default_directory, prepare_output, write_run
from ..scenario import load, shipped
from ..simulation import convergence_check, inputs_for, simulate
from .options import (
    controller_names,
    controller_option,
    input_paths,
    law_option,
    load_laws,
    out_option,
    output_options,
    output_settings,
    overwrite_option,
    print_format,
    print_format_option,
    scenario_argument,
    set_option,
)
from .progress import compile_status, progress
from .tables import Column, fmt, say, show

#: Runs estimated to take longer than this get a progress bar (steps x joints).
PROGRESS_WORK = 500_000

#: the rows of run's metrics table: (label, key of metrics.json)
ROWS = (
    ("status", "status"),
    ("max |x1| after T_s (rad)", "max_abs_error_after_Ts"),
    ("RMS x1 after T_s (rad)", "rms_error_after_Ts"),
    ("min funnel margin (rad)", "min_funnel_margin"),
    ("first violation (s)", "first_violation_time"),
    ("settling time (s)", "settling_time"),
    ("overshoot (rad)", "overshoot"),
    ("peak |tau_n| (N m)", "max_abs_torque"),
    ("RMS tau_n (N m)", "rms_torque"),
    ("torque TV rate (N m/s)", "torque_tv_rate"),
    ("final adaptive gain (law's units)", "final_adaptive_gain"),
    ("L2 ratio of z = (x1, x2) (SI units)", "l2_gain_ratio"),
    ("sim wall time (s)", "sim_wall_time_s"),
)
#: rows from a law's own metrics ("law" in metrics.json), shown when a run has them
LAW_ROWS = (
    ("law's L2 ratio (SI units; gamma)", "l2_gain_ratio"),
    ("law's Lemma-1 bound (SI units)", "l2_lemma1_bound"),
)


def _law_cell(key):
    def cell(record):
        own = record.get("law") or {}
        value = own.get(key)
        if key == "l2_gain_ratio" and value is not None and "gamma" in own:
            return f"{value:.4g} ({own['gamma']:g})"
        return value
    return cell


def metrics_summary(results) -> tuple[list[dict], list[Column]]:
    """The records (one per run: its controller and its metrics, as in metrics.json) and
    the columns of run's metrics table."""
    records = [{"controller": r.controller, **r.metrics} for r in results]
    columns = [Column("controller", "controller", key=True),
               *(Column(label, key) for label, key in ROWS)]
    columns += [Column(label, _law_cell(key)) for label, key in LAW_ROWS
                if any(key in (r.get("law") or {}) for r in records)]
    return records, columns


def run_with_progress(scenario, controller=None, inputs=None):
    """Simulate (``inputs``: prepared already), with a bar on a terminal for a long run; in
    a log, a line when done (and every 5 % of a long run); a first compilation shown by
    ``compile_status``."""
    name = controller or scenario.control.controller
    steps = max(1, round(scenario.sim.horizon / scenario.sim.dt))
    long = steps * len(scenario.initial.q) >= PROGRESS_WORK
    with progress(steps, f"{name} on {scenario.name}", unit="steps",
                  lines=20 if long else None, bar=long) as shown:
        shown.update(0)
        result = simulate(scenario, controller, progress=(
            (lambda f: shown.update(round(f * steps))) if long else None),
            on_compile=compile_status, inputs=inputs)
        shown.update(result.steps_done, result.steps)
    return result


def pick_controller(names, laws) -> str | None:
    """The one controller of ``run``: -c NAME, else the law of --law (when the files define
    one), else None (the scenario's ``control.controller``)."""
    if len(names) > 1:
        raise ConfigError(f"--controller: run takes one controller (got {', '.join(names)}); "
                          "compare runs several")
    if names:
        return names[0]
    if len(laws) > 1:
        raise ConfigError(f"--law: the files define {len(laws)} laws "
                          f"({', '.join(c.name for c in laws)}): pick one with -c NAME or "
                          "FILE.py:NAME")
    return laws[0].name if laws else None


@click.command("run")
@scenario_argument
@controller_option
@law_option
@out_option()
@set_option
@click.option("--record-every", type=int, default=None, metavar="N",
              help="Record every N-th step (sets sim.record_every): for long runs, N times "
                   "smaller time series; metrics and figures use the recorded steps.")
@click.option("--csv", is_flag=True, help="Also write the time series as CSV.")
@click.option("--check-convergence", is_flag=True,
              help="Rerun at dt/2 and report how much the results move.")
@click.option("--no-figures", is_flag=True, help="Skip the figures.")
@output_options
@overwrite_option
def run_command(scenario, names, laws, out, overrides, record_every, csv, check_convergence,
                no_figures, formats, dpi, overwrite):
    """Simulate SCENARIO (a shipped name or a TOML file; default: paper) with its
    controller, or the one named by -c, or the law of --law FILE.py."""
    formats, dpi, print_as = output_settings(formats, dpi)
    loaded = load_laws(laws)
    names = controller_names(names)
    if record_every is not None:
        overrides = (*overrides, f"sim.record_every={record_every}")
    name = pick_controller(names, loaded)
    if name is not None:                    # the written scenario.toml replays this run
        overrides = (*overrides, f'control.controller="{name}"')
    sc = load(scenario, overrides)          # once: its plants and tables are made here
    if check_convergence and sc.plant.engine != "manipctl":
        raise ConfigError(f"--check-convergence: halves manipctl's own step; the "
                          f"{sc.plant.engine} engine steps at its model's own timestep")
    inputs = inputs_for(sc)             # once; a run too big for this machine: before the bar
    directory = prepare_output(out, default_directory(sc.name), overwrite=overwrite,
                               inputs=input_paths(scenario, sc, loaded))
    result = run_with_progress(sc, inputs=inputs)
    extra = {}
    if check_convergence:
        report = convergence_check(sc, base=result, on_compile=compile_status)
        extra["convergence"] = report.as_dict()
    write_run(directory, sc, [result], csv=csv, figures=not no_figures, extra=extra,
              overwrite=overwrite, formats=formats, dpi=dpi)
    records, columns = metrics_summary([result])
    if check_convergence:
        records[0]["convergence"] = extra["convergence"]
    show(records, columns, print_as=print_as, transpose=True,
         title=f"{sc.name} ({sc.plant.model} plant, {result.loop} loop)")
    if result.event:
        ev = result.event
        what = "left the funnel" if result.status == "left_funnel" else "diverged"
        joint = f" on joint {ev['joint']}" if ev["joint"] else ""
        say(f"{result.controller} {what}{joint} at t = {ev['time']:.6g} s "
            f"(x1 = {fmt(ev['x1'])}, rho = {fmt(ev['rho'])})", style="bold red")
    if check_convergence:
        say(report.describe())
    say(f"wrote {directory}")


@click.command("scenarios")
@print_format_option
def scenarios_command(print_as):
    """List the scenarios shipped with manipctl."""
    print_as = print_format(print_as)
    records = [{"name": name, "description": load(name).description} for name in shipped()]
    show(records, [Column("scenario", "name", key=True),
                   Column("description", "description", align="left")],
         print_as=print_as)


def _controller_record(c) -> dict:
    return {"name": c.name, "title": c.title, "source": c.source,
            "stand_in": c.stand_in_note or None, "implements": c.equations or None,
            "gains_origin": c.gains_origin, "gains": c.gains().values(),
            "state": list(c.state), "records": list(c.signals),
            "stops_at_funnel_boundary": c.uses_funnel, "compiled": c.compiled}


def _gains_cell(record):
    return ", ".join(f"{k}={v!r}" for k, v in record["gains"].items()) + (
        f" ({record['gains_origin']})")


def _listed(key):
    """The cell of a list or text of a controller: "" where it has none (no line in the
    long layout)."""
    def cell(record):
        value = record[key]
        return ", ".join(value) if isinstance(value, list) else value or ""
    return cell


CONTROLLER_COLUMNS = [
    Column("controller", "name", key=True), Column("title", "title"),
    Column("source", _listed("source")), Column("stand-in", _listed("stand_in")),
    Column("implements", _listed("implements")), Column("gains", _gains_cell),
    Column("state", _listed("state")), Column("records", _listed("records")),
    Column("stops at the funnel boundary", lambda r: "yes" if r["stops_at_funnel_boundary"]
           else ""),
    Column("loop", lambda r: "" if r["compiled"] else "pure Python (interpreted)"),
]


#: the longest run of ``controllers --check`` (s): a law that misbehaves later is not seen
CHECK_HORIZON = 1.0


@click.command("controllers")
@law_option
@click.option("--check", is_flag=True,
              help="Check each law of --law FILE: it loads, reads only what it declares "
                   "(needs), its search space, and a bounds-checked run of at most "
                   f"{CHECK_HORIZON:g} s on --scenario with a finite command; one line a "
                   "check, exit status 2 if one fails.")
@click.option("--scenario", "check_scenario", default="paper", show_default=True,
              metavar="NAME|FILE.toml", help="The scenario of --check's run.")
@print_format_option
def controllers_command(laws, check, check_scenario, print_as):
    """List the controllers (with --law FILE: the laws the file defines), their sources
    and gains; with --check, check the laws of --law FILE instead."""
    print_as = print_format(print_as)
    if check:
        if not laws:
            raise ConfigError("--check: give the law file to check (--law FILE.py)")
        if not all(check_laws(spec, check_scenario) for spec in laws):
            sys.exit(2)
        return
    shown = load_laws(laws) if laws else list(controllers.registry().values())
    show([_controller_record(c) for c in shown], CONTROLLER_COLUMNS, print_as=print_as,
         long=True)


def check_laws(spec: str, scenario_name: str) -> bool:
    """Check the laws of ``--law spec``, one line a check on stdout ("FILE: load: ok",
    "LAW: run: FAILED: ..."); whether every check passed."""
    try:
        laws = controllers.load_laws(spec)
    except ManipctlError as err:
        return _report(spec, "load", str(err))
    _report(spec, "load", None, f"defines {', '.join(c.name for c in laws)}")
    return all([all(_check_law(law, scenario_name)) for law in laws])


def _check_law(law, scenario_name: str) -> list[bool]:
    from ..controllers import plugins

    missing = plugins.undeclared_needs(law)
    needs = _report(law.name, "needs", missing and (
        f"reads {', '.join(f for _, f in missing)} without declaring it"),
        f"declares {', '.join(law.needs) or 'nothing'}, reads nothing else")
    if law.space is None:
        space = _report(law.name, "search space", None, "none declared (manipctl tune "
                        "needs one; see docs/own-controller.md)")
    else:
        try:
            law.space.check(law.name, law.gains)
            space = _report(law.name, "search space", None,
                            f"{len(law.space.ranges)} gains searched, "
                            f"{len(law.space.fixed)} fixed")
        except ManipctlError as err:
            space = _report(law.name, "search space", str(err))
    return [needs, space, *_check_run(law, scenario_name)]


def _check_run(law, scenario_name: str) -> list[bool]:
    """The law's run on the scenario, at most ``CHECK_HORIZON`` s: its first run in this
    process, so bounds-checked where it is compiled (``simulation.bounds``); then whether
    its command stayed finite."""
    import numpy as np

    try:
        scenario = load(scenario_name)
        horizon = min(scenario.sim.horizon, CHECK_HORIZON)
        scenario = scenario.with_overrides([f"sim.horizon={horizon!r}"])
        result = simulate(scenario, law.name)
    except ManipctlError as err:
        return [_report(law.name, "run", str(err))]
    how = "bounds-checked" if law.compiled else "Python: numpy checks each index"
    ran = _report(law.name, "run", None, f"{horizon:g} s of '{scenario.name}' ({how}): "
                  f"status {result.status}")
    bad = ~np.isfinite(result.tau).all(axis=1)
    if bad.any():
        why = f"the command is NaN or inf from t = {result.t[np.argmax(bad)]:.6g} s"
    elif result.status == "diverged":
        why = f"the run diverged at t = {result.final_time:.6g} s"
    else:
        why = None
    return [ran, _report(law.name, "finite", why, "the command is finite throughout")]


def _report(name: str, check: str, failure: str | None, ok: str = "") -> bool:
    """Print one check's line; whether it passed (``failure`` None)."""
    if failure:
        click.echo(f"{name}: {check}: FAILED: {failure}")
        return False
    click.echo(f"{name}: {check}: ok" + (f" ({ok})" if ok else ""))
    return True


COMMANDS = (run_command, scenarios_command, controllers_command)
