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


def _frame(
    fig: Figure, traj: Trajectory, airframe: Airframe, i: int, blade: np.ndarray, view: float
) -> None:
    fig.clear()
    ax = fig.add_subplot(projection="3d")
    p, R = traj.position[i], _rotation(traj.quaternion[i])
    arm = float(np.max(np.linalg.norm(np.asarray(airframe.positions), axis=1))) or 0.1
    ax.plot(*traj.position[: i + 1].T, color="tab:blue", lw=0.8, alpha=0.7, label="trail")
    if traj.reference.shape[1]:
        ax.plot(*traj.reference[: i + 1].T, color="tab:orange", lw=0.6, ls="--", alpha=0.7)
        ax.scatter(*traj.reference[i], color="tab:orange", marker="x", s=40, label="target")
    for k, c in enumerate(("crimson", "green", "navy")):
        tip = p + R[:, k] * arm
        ax.plot(*np.column_stack([p, tip]), color=c, lw=1.5)
    phis = np.linspace(0.0, 2 * np.pi, 25)
    for j, rotor in enumerate(airframe.rotors):
        centre = p + R @ np.asarray(rotor.position)
        axis = R @ np.asarray(rotor.axis)
        u, v = _disc_basis(axis)
        radius = 0.35 * arm
        ring = centre[:, None] + radius * (np.outer(u, np.cos(phis)) + np.outer(v, np.sin(phis)))
        ax.plot(*ring, color="gray", lw=1.0)
        d = radius * (u * np.cos(blade[j]) + v * np.sin(blade[j]))
        ax.plot(*np.column_stack([centre - d, centre + d]), color="black", lw=2.0)
    half = max(view, 3 * arm)
    ax.set_xlim(p[0] - half, p[0] + half)
    ax.set_ylim(p[1] - half, p[1] + half)
    ax.set_zlim(p[2] - half, p[2] + half)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(f"t = {traj.t[i]:6.2f} s   {traj.settings.get('scenario', '')}")
    ax.legend(loc="upper left", fontsize=8)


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

    def frames():
        for i in index:
            _frame(fig, traj, airframe, int(i), angle[i], view)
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
