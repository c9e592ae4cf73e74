"""The movie decodes, with the expected frame count and size; the CLI makes one from a file."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image
from typer.testing import CliRunner

from tests.unit.test_plots import synthetic
from trirotor import preset
from trirotor.cli import app
from trirotor.viz.animation import _Scene, animate, blade_angles


def decode_mp4(path: Path) -> np.ndarray:
    """The movie's frames (n, height, width, 3), decoded by the wheel's ffmpeg, started like the
    encoder (no preexec_fn, so no fork under JAX; imageio-ffmpeg's reader forks)."""
    run = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-i", str(path), "-f", "rawvideo", "-pix_fmt", "rgb24",
         "-"], capture_output=True, check=True,
    )  # fmt: skip
    width, height = map(int, re.search(rb"Video: .*?(\d{2,5})x(\d{2,5})", run.stderr).groups())
    return np.frombuffer(run.stdout, dtype=np.uint8).reshape(-1, height, width, 3)


def test_mp4_and_gif_decode(tmp_path):
    traj = synthetic(n=21)  # 10 s
    path = animate(traj, preset("paper"), tmp_path / "movie.mp4", fps=5, speed=5.0, size=(320, 240))
    frames = decode_mp4(path)
    assert frames.shape[1:] == (240, 320, 3)
    assert len(frames) == 11  # 10 s at 5 s per second and 5 frames per second, plus the first
    assert frames[0].std() > 1.0  # not a blank frame
    gif = animate(traj, preset("paper"), tmp_path / "movie.gif", fps=5, speed=10.0, size=(160, 120))
    with Image.open(gif) as image:
        assert image.size == (160, 120) and image.n_frames == 6
    assert sorted(p.name for p in tmp_path.iterdir()) == ["movie.gif", "movie.mp4"]


def test_a_moved_frame_is_the_frame_drawn_afresh():
    """The movie moves one scene's artists from frame to frame: each frame is the picture of a
    scene built at that sample, nothing left where an earlier frame put it."""
    traj = synthetic(n=21)
    x = traj.x.copy()
    x[:, 6], x[:, 9] = np.cos(0.3 * traj.t), np.sin(0.3 * traj.t)  # the body turns about z
    traj = dataclasses.replace(traj, x=x)
    angle = blade_angles(traj)

    def picture(samples: list[int]) -> np.ndarray:
        fig = Figure(figsize=(3.2, 2.4), dpi=100)
        canvas = FigureCanvasAgg(fig)
        scene = _Scene(fig, traj, preset("paper"), view=0.6)
        for i in samples:
            scene.show(i, angle[i])
            canvas.draw()
        return np.asarray(canvas.buffer_rgba()).copy()

    moved, fresh = picture([0, 5, 20, 13]), picture([13])
    assert np.array_equal(moved, fresh)
    assert not np.array_equal(moved, picture([5]))  # the frames differ


def test_cli_animate(tmp_path):
    traj = synthetic(n=11)
    nc = traj.save(tmp_path / "run.nc")
    runner = CliRunner()
    result = runner.invoke(
        app,
        [
            "animate",
            str(nc),
            "--out",
            str(tmp_path / "m.gif"),
            "--speed",
            "20",
            "--airframe",
            "paper",
        ],
    )
    assert result.exit_code == 0, result.output
    assert (tmp_path / "m.gif").exists()
    bad = runner.invoke(app, ["animate", str(tmp_path / "absent.nc")])
    assert bad.exit_code == 2 and "absent.nc does not exist" in bad.stderr


FORK_WARNING = "os.fork() was called"
"""JAX's at-fork hook warns with this (a forked multithreaded process may deadlock)."""


@pytest.mark.slow  # a real movie in a subprocess that imports JAX (~9 s)
def test_movie_export_does_not_fork_under_jax(tmp_path):
    """`trirotor animate` in a process where JAX's at-fork hook is installed: ffmpeg starts
    without the hook (no warning), while a control Popen with a preexec_fn afterwards does
    trigger it, so the test would see the warning if the encoder forked."""
    nc = synthetic(n=11).save(tmp_path / "run.nc")
    code = (
        "import os, subprocess, sys, jax\n"
        "jax.devices()\n"
        "from jax._src import xla_bridge\n"
        "assert xla_bridge._at_fork_handler_installed\n"
        "from trirotor.cli import app\n"
        "try:\n    app()\nexcept SystemExit as exit:\n    assert exit.code == 0, exit.code\n"
        "print('CONTROL', file=sys.stderr, flush=True)\n"
        "subprocess.run(['true'], preexec_fn=os.setpgrp, check=True)\n"
    )
    args = ["animate", str(nc), "--out", str(tmp_path / "m.mp4"), "--airframe", "paper"]
    args += ["--speed", "10"]  # 26 frames
    run = subprocess.run(
        [sys.executable, "-W", "always", "-c", code, *args], capture_output=True, text=True
    )
    assert run.returncode == 0, run.stderr
    assert "written" in run.stdout and (tmp_path / "m.mp4").stat().st_size > 0
    movie, control = run.stderr.split("CONTROL")
    assert FORK_WARNING not in movie, movie
    assert FORK_WARNING in control
