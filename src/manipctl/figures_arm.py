"""Pictures of a URDF arm: stick renderings (no meshes) from Pinocchio forward kinematics.

``pose_figure`` draws the arm at chosen times (the tracked pose solid, the reference pose
dashed) with the end-effector paths; ``animate`` writes a GIF (or MP4 when ffmpeg is
installed) of the tracked trajectory. Both take plain arrays (t, q, q_d),
so they serve a ``SimulationResult`` and a run directory's timeseries.npz alike.

Layer: results (beside ``result`` and ``output``); imports ``plants.urdf``, ``io``, ``style``,
``extras`` and ``errors``. Used by the ``arm`` command.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import style
from .errors import ConfigError
from .extras import require
from .io import staged_file


class StickArm:
    """Joint origins and the tool point of a URDF ``PlantModel`` at a configuration."""

    def __init__(self, plant):
        from .plants import urdf

        pin = require("arms", "pinocchio")

        if "urdf" not in plant.metadata:
            raise ConfigError("plant.model: the arm picture needs a URDF arm")
        self._pin = pin
        self.model = urdf.pinocchio_model(plant)
        self.data = self.model.createData()
        n = self.model.njoints - 1
        tools = [i for i, f in enumerate(self.model.frames) if f.parentJoint == n]
        self.tool = tools[-1] if tools else None

    def points(self, q) -> np.ndarray:
        """(k, 3): the base, every joint origin, and the last frame of the last link."""
        pin = self._pin
        pin.forwardKinematics(self.model, self.data, np.asarray(q, float))
        pts = [np.zeros(3)] + [np.array(self.data.oMi[i].translation)
                               for i in range(1, self.model.njoints)]
        if self.tool is not None:
            pin.updateFramePlacements(self.model, self.data)
            pts.append(np.array(self.data.oMf[self.tool].translation))
        return np.array(pts)


def _limits(ax, clouds):
    allp = np.concatenate(clouds)
    centre = 0.5 * (allp.max(0) + allp.min(0))
    half = 0.55 * float(np.max(allp.max(0) - allp.min(0))) + 1e-3
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(max(0.0, centre[2] - half) if allp[:, 2].min() >= 0 else centre[2] - half,
                centre[2] + half)
    from matplotlib.ticker import MaxNLocator

    for axis, name in ((ax.xaxis, "x"), (ax.yaxis, "y"), (ax.zaxis, "z")):
        axis.set_major_locator(MaxNLocator(4))          # no overlapping tick labels
        axis.set_label_text(f"{name} (m)")


def _indices(t, times):
    t = np.asarray(t)
    out = []
    for s in times:
        if not t[0] - 1e-9 <= s <= t[-1] + 1e-9:
            raise ConfigError(f"--times: {s:g} s lies outside the run [{t[0]:g}, {t[-1]:g}] s")
        out.append(int(np.argmin(np.abs(t - s))))
    return out


def pose_figure(plant, t, q, q_ref=None, times=None, title: str = ""):
    """Matplotlib figure: the arm at ``times`` (default: 5 instants over the run)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    arm = StickArm(plant)
    t = np.asarray(t)
    times = list(np.linspace(t[0], t[-1], 5)) if times is None else list(times)
    idx = _indices(t, times)
    stride = max(1, t.size // 400)
    tool = np.array([arm.points(qk)[-1] for qk in q[::stride]])
    with style.style():
        fig = plt.figure(figsize=(7.5, 5.6))
        # the legend in a column of its own on the right, clear of the arm
        ax = fig.add_axes((0.0, 0.0, 0.72, 0.92), projection="3d")
        colors = plt.cm.viridis(np.linspace(0, 0.9, len(idx)))
        clouds = [tool]
        for k, c in zip(idx, colors, strict=True):
            p = arm.points(q[k])
            clouds.append(p)
            ax.plot(p[:, 0], p[:, 1], p[:, 2], "-o", color=c, lw=2.5, ms=3.5,
                    label=f"tracked, t = {t[k]:.3g} s")
            if q_ref is not None:
                r = arm.points(q_ref[k])
                ax.plot(r[:, 0], r[:, 1], r[:, 2], "--", color=c, lw=1.0, alpha=0.8)
        ax.plot(tool[:, 0], tool[:, 1], tool[:, 2], color="0.4", lw=0.8, label="tool path")
        if q_ref is not None:
            ref_tool = np.array([arm.points(qk)[-1] for qk in q_ref[::stride]])
            ax.plot(ref_tool[:, 0], ref_tool[:, 1], ref_tool[:, 2], ":", color="tab:red",
                    lw=0.8, label="reference tool path")
            ax.plot([], [], "--", color="0.3", lw=1.0, label="reference pose (dashed)")
        _limits(ax, clouds)
        fig.legend(loc="center right")
        fig.suptitle(title or f"{plant.metadata.get('robot', plant.name)}: pose "
                              "(solid: tracked, dashed: reference)")
    return fig


def check_video(path: str | Path) -> Path:
    """The animation's file name, checked before a frame is drawn: .gif, or .mp4 where
    ffmpeg is installed (matplotlib's writers)."""
    from matplotlib import animation

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ConfigError(f"--video {path}: expected a .gif or .mp4 file name")
    if suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise ConfigError(f"--video {path}: an MP4 needs ffmpeg, which is not installed; "
                          "use a .gif name")
    return path


def animate(plant, t, q, path: str | Path, q_ref=None, fps: int = 20,
            speed: float = 1.0, title: str = "", progress=None) -> Path:
    """Write an animation of the tracked arm: a GIF (matplotlib's Pillow writer), or an MP4
    when ``path`` ends in .mp4 and ffmpeg is installed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation

    path = check_video(path)
    mp4 = path.suffix.lower() == ".mp4"
    writer = animation.FFMpegWriter(fps=fps) if mp4 else animation.PillowWriter(fps=fps)
    arm = StickArm(plant)
    t = np.asarray(t)
    frames_t = np.arange(t[0], t[-1] + 1e-12, speed / fps)
    idx = _indices(t, frames_t)
    cloud = np.concatenate([arm.points(q[k]) for k in idx])
    with style.style():
        fig = plt.figure(figsize=(5, 5), dpi=100)
        ax = fig.add_subplot(projection="3d")
    tool = []
    # a temporary name in the same folder (same suffix: the writer picks the format by it),
    # renamed onto ``path`` once complete
    try:
        with (staged_file(path, suffix=".tmp" + path.suffix.lower()) as tmp,
              writer.saving(fig, str(tmp), dpi=100), style.style()):
            for done, k in enumerate(idx, 1):
                ax.cla()
                p = arm.points(q[k])
                tool.append(p[-1])
                if q_ref is not None:
                    r = arm.points(q_ref[k])
                    ax.plot(r[:, 0], r[:, 1], r[:, 2], "--", color="tab:red", lw=1.0,
                            label="reference")
                ax.plot(p[:, 0], p[:, 1], p[:, 2], "-o", color="tab:blue", lw=3, ms=4,
                        label="tracked")
                tp = np.array(tool)
                ax.plot(tp[:, 0], tp[:, 1], tp[:, 2], color="0.5", lw=0.8)
                _limits(ax, [cloud])
                ax.set_title(f"{title or plant.metadata.get('robot', plant.name)}  "
                             f"t = {t[k]:5.2f} s")
                ax.legend(loc="upper left")
                writer.grab_frame()
                if progress is not None:
                    progress(done, len(idx))
    finally:
        plt.close(fig)
    return path
