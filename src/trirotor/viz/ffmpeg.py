"""Pipe RGB frames into ffmpeg (the binary of the imageio-ffmpeg wheel) as an H.264 MP4.

imageio-ffmpeg starts ffmpeg with ``preexec_fn=os.setpgrp``, which makes CPython fork through
``os.fork``'s at-fork hooks, where JAX warns that the fork "will likely lead to a deadlock" (a
multithreaded process forked). Here ffmpeg is started with ``process_group=0`` instead (the same
protection from the terminal's Ctrl-C, set up by the C child code), so no at-fork hook runs and
CPython can use vfork/posix_spawn.
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Iterable
from pathlib import Path

import numpy as np

__all__ = ["write_mp4"]


def write_mp4(
    path: str | os.PathLike[str], frames: Iterable[np.ndarray], size: tuple[int, int], fps: int
) -> Path:
    """Encode ``frames`` (uint8 arrays of shape (height, width, 3)) into ``path`` (MP4)."""
    import imageio_ffmpeg

    width, height = size
    command = [
        imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-v", "error",
        "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}", "-r", str(fps),
        "-i", "-", "-an", "-c:v", "libx264", "-pix_fmt", "yuv420p", "-f", "mp4", str(path),
    ]  # fmt: skip
    with subprocess.Popen(
        command, stdin=subprocess.PIPE, stderr=subprocess.PIPE, bufsize=0, process_group=0
    ) as process:
        try:
            for frame in frames:
                if frame.shape != (height, width, 3):
                    raise ValueError(f"frame of shape {frame.shape}, expected {(height, width, 3)}")
                process.stdin.write(np.ascontiguousarray(frame, dtype=np.uint8).tobytes())
            process.stdin.close()
        except BrokenPipeError:  # ffmpeg stopped: its exit status and message say why
            pass
        except BaseException:
            process.kill()
            raise
        error = process.stderr.read().decode(errors="replace")
        if process.wait() != 0:
            raise RuntimeError(f"ffmpeg failed (exit {process.returncode}): {error.strip()}")
    return Path(path)
