"""Options and printing shared by the commands."""

from __future__ import annotations

import click
from rich.console import Console
from rich.table import Table

console = Console(stderr=False, highlight=False)

scenario_argument = click.argument("scenario", default="paper", required=False)
set_option = click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
                          help="Override a scenario key, e.g. --set ppf.rho0=1.2 (repeatable).")


def out_option(help: str = "Output directory (default runs/<scenario>-<timestamp>/)."):
    """The ``--out`` folder option (``help``: what the command writes there)."""
    return click.option("--out", "out", type=click.Path(file_okay=False), default=None,
                        help=help)


def fmt(value, digits=4) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, list | tuple):
        return ", ".join(fmt(v, digits) for v in value)
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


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
    ("final eta", "final_eta"),
    ("L2 ratio (gamma)", "l2_gain_ratio"),
    ("Lemma-1 bound", "l2_lemma1_bound"),
    ("sim wall time (s)", "sim_wall_time_s"),
)


def metrics_table(results, title: str = "") -> Table:
    """Metrics as rows, one column per run."""
    table = Table(title=title or None, show_lines=False)
    table.add_column("metric")
    for r in results:
        table.add_column(r.controller, justify="right")
    for label, key in ROWS:
        cells = []
        for r in results:
            value = r.metrics.get(key)
            if key == "l2_gain_ratio" and value is not None:
                cells.append(f"{value:.4g} ({r.metrics['gamma']:g})")
            else:
                cells.append(fmt(value))
        table.add_row(label, *cells)
    return table


def progress_bar(description: str):
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    return Progress(TextColumn(description), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                    TimeRemainingColumn(), console=Console(stderr=True), transient=True)
