"""``manipctl crosscheck SCENARIO``: the URDF arm in MuJoCo against the compiled plant.

Layer: ``manipctl.cli`` (a command module); imports ``verification.crosscheck`` and
``scenario`` below. Used by ``cli/__init__.py`` only.
"""

from __future__ import annotations

from pathlib import Path

import click

from ..scenario import load
from .options import print_format, print_format_option, set_option
from .tables import Column, say, show


def check_records(report) -> list[dict]:
    """One record per check of a crosscheck report: what, the largest difference, and the
    tolerance it must stay within (None: shown, not judged)."""
    from ..verification.crosscheck import ACCELERATION_TOLERANCE, TRAJECTORY_TOLERANCE

    rows = [(f"one-step q'' ({role} arm, {report.states_checked} states, relative)", err,
             ACCELERATION_TOLERANCE) for role, err in report.acceleration_error.items()]
    rows += [(f"closed-loop q over {report.horizon:g} s (rad)",
              report.max_position_difference, TRAJECTORY_TOLERANCE),
             ("closed-loop q' (rad/s)", report.max_velocity_difference, None),
             ("commanded tau_n (N m)", report.max_torque_difference, None)]
    return [{"check": what, "max_difference": err, "tolerance": tol,
             "within_tolerance": None if tol is None else err <= tol}
            for what, err, tol in rows]


COLUMNS = [Column("check", "check", key=True),
           Column("max difference", lambda r: f"{r['max_difference']:.3g}"),
           Column("tolerance", lambda r: "" if r["tolerance"] is None else
                  f"{r['tolerance']:g}")]


@click.command("crosscheck")
@click.argument("scenario", default="panda", required=False)
@set_option
@click.option("--horizon", type=float, default=None,
              help="Seconds to simulate (default: the scenario's whole horizon).")
@click.option("--states", type=int, default=50, show_default=True,
              help="Random states (inside the joint limits) for the one-step check.")
@click.option("--json", "json_path", type=click.Path(dir_okay=False), default=None,
              help="Also write the report as JSON.")
@print_format_option
def crosscheck_command(scenario, overrides, horizon, states, json_path, print_as):
    """Run SCENARIO (a URDF arm; default: panda) with MuJoCo integrating the arm and compare
    it with the compiled Pinocchio-consistent plant: one-step accelerations and the closed
    loop, both integrated by RK4 on the same grid."""
    from .. import io
    from ..verification.crosscheck import crosscheck

    print_as = print_format(print_as)
    sc = load(scenario, overrides)
    report = crosscheck(sc, horizon=horizon, states=states)
    show(check_records(report), COLUMNS, print_as=print_as,
         title=f"{sc.name}: MuJoCo vs compiled chain plant ({report.steps} RK4 steps of "
               f"{report.dt:g} s)")
    say(f"compiled loop {report.wall_compiled:.3g} s, MuJoCo loop (Python RK4) "
        f"{report.wall_mujoco_loop:.3g} s; compiled run status: {report.status}")
    say("agree" if report.passed else "DISAGREE",
        style="bold green" if report.passed else "bold red")
    if json_path:
        io.write_json(Path(json_path), report.as_dict())


COMMANDS = (crosscheck_command,)
