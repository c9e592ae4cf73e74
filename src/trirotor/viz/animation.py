"""The simulation movie (paper Fig. 6): the vehicle's body frame and rotor discs, its trail and
the moving target in 3D, with a time stamp. It reads a Trajectory; it never integrates."""

from __future__ import annotations

import os
from importlib.util import find_spec
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from trirotor.errors import InputError, check_number
from trirotor.files import check_output_file, temporary_file
from trirotor.model.airframe import Airframe
from trirotor.trajectory import Trajectory
from trirotor.viz.ffmpeg import write_mp4

__all__ = ["STROBE", "animate", "blade_angles"]

STROBE = 1.0 / 400.0
MAX_FRAMES = 100_000
"""The most frames a movie may have (an hour at 25 fps is 90 000)."""
"""Blades are drawn turning at this fraction of the rotor speed, so the spin stays visible at
video frame rates (1942 rad/s would alias)."""


def blade_angles(traj: Trajectory) -> np.ndarray:
    """Each rotor's blade angle (rad) at each saved time, (T, n): the rotor speed integrated by
    the trapezoidal rule, times STROBE."""
    Omega = traj.rotor_speeds
    return np.concatenate([np.zeros((1, traj.n_rotors)), np.cumsum(
        0.5 * (Omega[1:] + Omega[:-1]) * np.diff(traj.t)[:, None], axis=0
    )]) * STROBE  # fmt: skip


def _rotation(e: np.ndarray) -> np.ndarray:
    w, x, y, z = e / np.linalg.norm(e)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _disc_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


class _Scene:
    """The movie's 3D axes and artists, made once; :meth:`show` moves them to a saved sample
    (rebuilding the axes for every frame cost about as much as drawing it)."""

    def __init__(self, fig: Figure, traj: Trajectory, airframe: Airframe, view: float):
        self.traj, self.airframe = traj, airframe
        self.arm = float(np.max(np.linalg.norm(np.asarray(airframe.positions), axis=1))) or 0.1
        self.half = max(view, 3 * self.arm)
        ax = self.ax = fig.add_subplot(projection="3d")
        empty = ([], [], [])
        (self.trail,) = ax.plot(*empty, color="tab:blue", lw=0.8, alpha=0.7, label="trail")
        self.target = None
        if traj.reference.shape[1]:
            (self.target_trail,) = ax.plot(*empty, color="tab:orange", lw=0.6, ls="--", alpha=0.7)
            self.target = ax.scatter(
                *traj.reference[0], color="tab:orange", marker="x", s=40, label="target"
            )
        self.body = [ax.plot(*empty, color=c, lw=1.5)[0] for c in ("crimson", "green", "navy")]
        self.discs = [
            (ax.plot(*empty, color="gray", lw=1.0)[0], ax.plot(*empty, color="black", lw=2.0)[0])
            for _ in airframe.rotors
        ]
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        self.title = ax.set_title("")
        ax.legend(loc="upper left", fontsize=8)

    def show(self, i: int, blade: np.ndarray) -> None:
        """The vehicle, its trail and the target at sample ``i``, blades at angles ``blade``."""
        traj, ax, arm = self.traj, self.ax, self.arm
        p, R = traj.position[i], _rotation(traj.quaternion[i])
        self.trail.set_data_3d(*traj.position[: i + 1].T)
        if self.target is not None:
            self.target_trail.set_data_3d(*traj.reference[: i + 1].T)
            self.target._offsets3d = tuple(traj.reference[i][:, None])
        for k, line in enumerate(self.body):
            line.set_data_3d(*np.column_stack([p, p + R[:, k] * arm]))
        phis = np.linspace(0.0, 2 * np.pi, 25)
        radius = 0.35 * arm
        for (ring, blade_line), rotor, angle in zip(
            self.discs, self.airframe.rotors, blade, strict=True
        ):
            centre = p + R @ np.asarray(rotor.position)
            u, v = _disc_basis(R @ np.asarray(rotor.axis))
            ring.set_data_3d(
                *(
                    centre[:, None]
                    + radius * (np.outer(u, np.cos(phis)) + np.outer(v, np.sin(phis)))
                )
            )
            d = radius * (u * np.cos(angle) + v * np.sin(angle))
            blade_line.set_data_3d(*np.column_stack([centre - d, centre + d]))
        ax.set_xlim(p[0] - self.half, p[0] + self.half)
        ax.set_ylim(p[1] - self.half, p[1] + self.half)
        ax.set_zlim(p[2] - self.half, p[2] + self.half)
        self.title.set_text(f"t = {traj.t[i]:6.2f} s   {traj.settings.get('scenario', '')}")


def animate(
    traj: Trajectory,
    airframe: Airframe,
    path: str | os.PathLike[str],
    *,
    fps: int = 25,
    speed: float = 1.0,
    size: tuple[int, int] = (640, 480),
    view: float = 0.6,
) -> Path:
    """Write an MP4 (ffmpeg from the imageio-ffmpeg wheel), or a GIF (Pillow) when the path ends
    in .gif or no ffmpeg is available; ``speed`` is simulated seconds per real second.

    The file is written to a temporary name and renamed, so an interrupted run leaves no file.
    """
    if traj.n_rotors != airframe.n_rotors:
        raise InputError(
            f"airframe: {airframe.name!r} has {airframe.n_rotors} rotors, the trajectory "
            f"{traj.n_rotors}; give an airframe with {traj.n_rotors} rotors"
        )
    speed = check_number(speed, "speed", low=0.0, low_open=True)
    fps = check_number(fps, "fps", low=1, high=240, integer=True)
    path = check_output_file(path)
    if path.suffix.lower() not in (".mp4", ".gif"):
        raise InputError(f"out: {path}: the movie must end in .mp4 or .gif")
    span = traj.t_end - traj.t[0]
    if span / speed * fps > MAX_FRAMES:
        raise InputError(
            f"speed: {speed:g} makes {span / speed * fps:.3g} frames of a {span:g} s run; the "
            f"limit is {MAX_FRAMES} frames, so speed must be >= {span * fps / MAX_FRAMES:.3g}"
        )
    n_frames = max(2, int(np.ceil((traj.t_end - traj.t[0]) / speed * fps)) + 1)
    times = np.linspace(traj.t[0], traj.t_end, n_frames)
    index = np.searchsorted(traj.t, times).clip(0, len(traj.t) - 1)
    angle = blade_angles(traj)
    fig = Figure(figsize=(size[0] / 100, size[1] / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    scene = _Scene(fig, traj, airframe, view)

    def frames():
        for i in index:
            scene.show(int(i), angle[i])
            canvas.draw()
            yield np.asarray(canvas.buffer_rgba())[:, :, :3].copy()

    with temporary_file(path) as tmp:
        use_gif = path.suffix.lower() == ".gif" or find_spec("imageio_ffmpeg") is None
        if use_gif:
            from PIL import Image

            images = [Image.fromarray(f) for f in frames()]
            images[0].save(
                tmp,
                format="GIF",
                save_all=True,
                append_images=images[1:],
                duration=int(1000 / fps),
                loop=0,
            )
        else:
            write_mp4(tmp, frames(), size, fps)
    return path
