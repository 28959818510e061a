"""``manipctl run``, ``manipctl scenarios`` and ``manipctl controllers``."""

from __future__ import annotations

from pathlib import Path

import click

from .. import controllers
from ..output import default_directory, write_run
from ..scenario import load, shipped
from ..simulation import convergence_check, simulate
from .common import (
    console,
    fmt,
    metrics_table,
    out_option,
    progress_bar,
    scenario_argument,
    set_option,
)

#: Runs estimated to take longer than this get a progress bar (steps x joints).
PROGRESS_WORK = 500_000


def run_with_progress(scenario, controller=None):
    work = scenario.sim.horizon / scenario.sim.dt * len(scenario.initial.q)
    if work < PROGRESS_WORK:
        return simulate(scenario, controller)
    with progress_bar(f"simulating {controller or scenario.control.controller}") as bar:
        task = bar.add_task("sim", total=1.0)
        return simulate(scenario, controller,
                        progress=lambda f: bar.update(task, completed=f))


@click.command("run")
@scenario_argument
@out_option()
@set_option
@click.option("--csv", is_flag=True, help="Also write the time series as CSV.")
@click.option("--check-convergence", is_flag=True,
              help="Rerun at dt/2 and report how much the results move.")
@click.option("--no-figures", is_flag=True, help="Skip the PNG figures.")
def run_command(scenario, out, overrides, csv, check_convergence, no_figures):
    """Simulate SCENARIO (a shipped name or a TOML file; default: paper)."""
    sc = load(scenario, overrides)
    result = run_with_progress(sc)
    extra = {}
    if check_convergence:
        report = convergence_check(sc, base=result)
        extra["convergence"] = report.as_dict()
    directory = Path(out) if out else default_directory(sc.name)
    write_run(directory, sc, [result], csv=csv, figures=not no_figures, extra=extra)
    console.print(metrics_table([result], title=f"{sc.name} ({sc.plant.model} plant)"))
    if result.event:
        ev = result.event
        what = "left the funnel" if result.status == "left_funnel" else "diverged"
        joint = f" on joint {ev['joint']}" if ev["joint"] else ""
        console.print(f"[bold red]{result.controller} {what}{joint} at t = {ev['time']:.6g} s"
                      f" (x1 = {fmt(ev['x1'])}, rho = {fmt(ev['rho'])})[/]")
    if check_convergence:
        console.print(f"convergence: halving dt = {report.dt:g} changes max|x1| after T_s by "
                      f"{report.relative_change:.3%}; max |q(dt) - q(dt/2)| = "
                      f"{report.max_state_difference:.3g} rad")
    console.print(f"wrote {directory}")


@click.command("scenarios")
def scenarios_command():
    """List the scenarios shipped with manipctl."""
    for name in shipped():
        sc = load(name)
        console.print(f"{name:12s} {sc.description}")


@click.command("controllers")
def controllers_command():
    """List the registered controllers with their sources and gains."""
    from dataclasses import fields

    for c in controllers.REGISTRY.values():
        console.print(f"[bold]{c.name}[/]  {c.title}")
        console.print(f"    source: {c.source}")
        if c.stand_in_note:
            console.print(f"    {c.stand_in_note}")
        console.print(f"    implements: {c.equations}")
        gains = c.gains()
        console.print("    gains: " + ", ".join(f"{f.name}={getattr(gains, f.name)!r}"
                                                 for f in fields(gains)))


COMMANDS = (run_command, scenarios_command, controllers_command)
