"""``manipctl arm RUNDIR``: stick pictures (pose figure, animation) of a URDF arm's run.

Layer: ``manipctl.cli`` (a command module, over ``options``, ``tables`` and ``progress``);
imports ``figures_arm``, ``output``, ``plants`` and ``scenario`` below. Used by
``cli/__init__.py`` only.
"""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from ..errors import ConfigError
from .progress import progress
from .tables import say


def load_series(run: Path, n: int, controller: str | None):
    """(t, q, q_ref) of the run in folder ``run`` (``output.load_run``), cut to the samples
    where all are finite (a diverged run ends in NaN); one-line errors for a time series
    that is not one of this arm's."""
    from ..output import load_run

    data = load_run(run, controller)
    path = run / "timeseries.npz"
    try:
        t, q, q_ref = data.stored["t"], data.joints("q", n), data.joints("q_ref", n)
    except KeyError as err:
        raise ConfigError(f"{path}: {err.args[0]} (not a run of this arm?)") from None
    if not (t.ndim == 1 and q.shape == q_ref.shape == (t.size, n)):
        raise ConfigError(f"{path}: the series have inconsistent lengths")
    finite = np.isfinite(t) & np.isfinite(q).all(axis=1) & np.isfinite(q_ref).all(axis=1)
    if not finite.any():
        raise ConfigError(f"{path}: no sample with finite t, q and q_ref to draw")
    return t[finite], q[finite], q_ref[finite]


@click.command("arm")
@click.argument("rundir", type=click.Path(file_okay=False))
@click.option("--times", default=None, metavar="T1,T2,...",
              help="Instants (s) to draw (default: 5 over the run).")
@click.option("--animate", is_flag=True, help="Also write arm.gif (or --video PATH).")
@click.option("--video", type=click.Path(), default=None,
              help="Animation file (.gif, or .mp4 with imageio's ffmpeg plugin).")
@click.option("--fps", type=int, default=20, show_default=True)
@click.option("--speed", type=float, default=1.0, show_default=True,
              help="Simulated seconds per second of animation.")
@click.option("--controller", default=None,
              help="Which run of a folder of several (compare --timeseries).")
def arm_command(rundir, times, animate, video, fps, speed, controller):
    """Draw the arm of the run in RUNDIR (written by `manipctl run` on a URDF scenario):
    figures/arm_pose.png, and an animation on request."""
    from .. import figures_arm, io
    from ..output import prepare_output_file
    from ..scenario import load

    run = Path(rundir)
    inputs = (run / "scenario.toml", run / "timeseries.npz")
    if not all(p.is_file() for p in inputs):
        raise ConfigError(f"{run}: not a run directory (needs scenario.toml and "
                          "timeseries.npz)")
    pose = prepare_output_file(run / "figures" / "arm_pose.png", f"{run}/figures/arm_pose.png")
    movie = None
    if animate or video:
        movie = (figures_arm.check_video(video) if video else run / "arm.gif")
        movie = prepare_output_file(movie, f"--video {video}" if video else str(movie),
                                    inputs=inputs)
    sc = load(run / "scenario.toml")
    if sc.plant.model != "urdf":
        raise ConfigError(f"{run}: the arm picture needs a URDF arm (plant.model = "
                          f"'{sc.plant.model}')")
    if fps < 1 or speed <= 0:
        raise ConfigError("--fps must be >= 1 and --speed > 0")
    _, nominal = sc.models()
    try:
        chosen = None if times is None else [float(x) for x in times.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(f"--times: expected numbers separated by commas (got {times!r})"
                          ) from None
    t, q, q_ref = load_series(run, nominal.dof, controller)
    fig = figures_arm.pose_figure(nominal, t, q, q_ref, chosen,
                                  title=f"{sc.name}: arm pose (solid: tracked, dashed: "
                                        "reference)")
    say(f"wrote {io.write_png(pose, fig, dpi=110)}")
    if movie is not None:
        with progress(None, movie.name, unit="frames") as shown:
            shown.note(f"drawing t = {t[0]:g} to {t[-1]:.4g} s at {fps} frames per second")
            figures_arm.animate(nominal, t, q, movie, q_ref, fps=fps, speed=speed,
                                title=sc.name, progress=shown.update)
        say(f"wrote {movie}")


COMMANDS = (arm_command,)
