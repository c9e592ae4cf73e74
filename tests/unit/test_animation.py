"""The movie decodes, with the expected frame count and size; the CLI makes one from a file."""

from __future__ import annotations

import imageio_ffmpeg
import numpy as np
from PIL import Image
from typer.testing import CliRunner

from tests.unit.test_plots import synthetic
from trirotor import preset
from trirotor.cli import app
from trirotor.viz.animation import animate


def test_mp4_and_gif_decode(tmp_path):
    traj = synthetic(n=21)  # 10 s
    path = animate(traj, preset("paper"), tmp_path / "movie.mp4", fps=5, speed=5.0, size=(320, 240))
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    frames = [np.frombuffer(f, dtype=np.uint8) for f in reader]
    assert meta["size"] == (320, 240)
    assert len(frames) == 11  # 10 s at 5 s per second and 5 frames per second, plus the first
    assert frames[0].std() > 1.0  # not a blank frame
    gif = animate(traj, preset("paper"), tmp_path / "movie.gif", fps=5, speed=10.0, size=(160, 120))
    with Image.open(gif) as image:
        assert image.size == (160, 120) and image.n_frames == 6
    assert sorted(p.name for p in tmp_path.iterdir()) == ["movie.gif", "movie.mp4"]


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
