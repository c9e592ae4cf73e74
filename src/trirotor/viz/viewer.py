"""The interactive 3D viewer: one self-contained HTML page of one or more runs (three.js scene,
uPlot time series, the libraries inlined from ``web/vendor``), opened from disk with no server
and no network. It reads Trajectory objects; it never integrates."""

from __future__ import annotations

import html
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from trirotor.errors import InputError
from trirotor.files import write_text_atomic
from trirotor.model.airframe import Airframe, resolve_airframe
from trirotor.trajectory import Trajectory
from trirotor.viz.animation import blade_angles

__all__ = ["MAX_SAMPLES", "Viewer", "decimate", "scripts", "style", "thrust_axis", "view"]

MAX_SAMPLES = 2500
"""Samples kept per run (plus the two around each jump): a 100 s run keeps one every 40 ms."""

WEB = Path(__file__).with_name("web")


def decimate(
    t: np.ndarray, jump_times: Sequence[float], max_samples: int = MAX_SAMPLES
) -> np.ndarray:
    """Indices of ``t`` to keep: about ``max_samples`` evenly strided, the first and the last,
    and for each jump time the first sample at or after it and the one before it, so that the
    scrubber lands on the jump (exactly, when a sample falls on it)."""
    n = len(t)
    stride = max(1, int(np.ceil(n / max_samples)))
    keep = [np.arange(0, n, stride), [n - 1]]
    for tj in jump_times:
        if t[0] < tj <= t[-1]:
            i = int(np.searchsorted(t, tj, side="left"))
            keep.append([i - 1, i])
    return np.unique(np.concatenate(keep).astype(int))


def _numbers(a: np.ndarray, digits: int = 6) -> list[float]:
    """``a`` flattened, each value rounded to ``digits`` significant digits (compact JSON)."""
    return [float(f"{v:.{digits}g}") for v in np.asarray(a, dtype=float).ravel()]


def thrust_axis(airframe: Airframe) -> np.ndarray:
    """The body direction of the total thrust at equal rotor speeds, sum h_i k_i a_i (normalised;
    body z if the thrusts cancel): vertical at any hover, so its tilt is the hover-relative tilt."""
    axes = np.asarray(airframe.axes)
    n = (np.asarray(airframe.handedness) * np.asarray(airframe.thrust_coefficients)) @ axes
    norm = np.linalg.norm(n)
    return n / norm if norm > 1e-12 * np.abs(axes).sum() else np.array([0.0, 0.0, 1.0])


def _tilt_deg(e: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Angle (deg) from the vertical of the body ``axis`` at unit quaternions ``e`` (T, 4)."""
    w, x, y, z = (e / np.linalg.norm(e, axis=1, keepdims=True)).T
    third_row = np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], 1)
    return np.degrees(np.arccos(np.clip(third_row @ axis, -1.0, 1.0)))


def _run(traj: Trajectory, airframe: Airframe, name: str, max_samples: int) -> dict[str, Any]:
    """One run as the page's data: decimated samples and the airframe's geometry."""
    if traj.n_rotors != airframe.n_rotors:
        raise InputError(
            f"{name}: airframe {airframe.name!r} has {airframe.n_rotors} rotors, "
            f"the trajectory {traj.n_rotors}"
        )
    recorded = traj.settings.get("jump_times", [])
    jumps = [float(tj) for tj in recorded if traj.t[0] < tj <= traj.t_end]
    keep = decimate(traj.t, jumps, max_samples)
    Omega = traj.rotor_speeds
    spin = blade_angles(traj)
    handedness = np.asarray(airframe.handedness, dtype=float)
    thrust = handedness * np.asarray(airframe.thrust_coefficients) * Omega * np.abs(Omega)
    tilt = _tilt_deg(traj.quaternion, thrust_axis(airframe))
    has_ref = traj.reference.shape[1] == 3
    error = np.linalg.norm(traj.position - traj.reference, axis=1) if has_ref else None
    positions = np.asarray(airframe.positions)
    return {
        "name": name,
        "status": traj.status,
        "message": traj.message,
        "jumps": jumps,
        "airframe": {
            "name": airframe.name,
            "mass": float(airframe.mass),
            "gravity": float(airframe.gravity),
            "positions": _numbers(positions),
            "axes": _numbers(np.asarray(airframe.axes)),
            "arm": float(np.max(np.linalg.norm(positions, axis=1))) or 0.1,
        },
        "t": _numbers(traj.t[keep], 9),
        "position": _numbers(traj.position[keep]),
        "quaternion": _numbers(traj.quaternion[keep]),
        "spin": _numbers(spin[keep]),
        "thrust": _numbers(thrust[keep], 4),
        "rotor_speed": _numbers(Omega[keep], 5),
        "tilt": _numbers(tilt[keep], 4),
        "reference": _numbers(traj.reference[keep]) if has_ref else [],
        "error": _numbers(error[keep], 4) if error is not None else [],
    }


@cache
def _asset(name: str) -> str:
    return (WEB / name).read_text(encoding="utf-8")


def style() -> str:
    """The viewer's CSS (uPlot's and its own) as one ``<style>`` element; once per page."""
    return f"<style>{_asset('vendor/uPlot.min.css')}\n{_asset('viewer.css')}</style>"


def scripts() -> str:
    """The libraries and the viewer's code as ``<script>`` elements; once per page, after every
    viewer block (each block is mounted when the page has loaded)."""
    return "\n".join(
        f"<script>{_asset(name)}</script>" for name in ("vendor/vendor.min.js", "viewer.js")
    )


def _json_for_script(data: Any) -> str:
    """JSON safe inside a ``<script>`` element (no ``</`` can close it)."""
    return json.dumps(data, separators=(",", ":")).replace("</", "<\\/")


@dataclass(frozen=True)
class Viewer:
    """The viewer of a set of runs: ``save`` writes the HTML file, Jupyter shows it inline."""

    runs: tuple[dict[str, Any], ...]
    title: str

    def block(self, element_id: str) -> str:
        """The viewer's element and data, for a page that includes ``style()`` and ``scripts()``
        once (report.html holds several)."""
        data = _json_for_script({"title": self.title, "runs": list(self.runs)})
        return (
            f'<div class="trirotor-viewer" id="{html.escape(element_id)}"></div>'
            f'<script type="application/json" data-viewer="{html.escape(element_id)}">'
            f"{data}</script>"
        )

    def html(self) -> str:
        """The whole page: no external resource, no network."""
        title = html.escape(self.title)
        return (
            '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<title>{title}</title>{style()}</head>\n"
            f'<body class="trirotor-page"><h1>{title}</h1>\n{self.block("viewer")}\n'
            f"{scripts()}\n</body></html>\n"
        )

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the page atomically (a temporary file beside ``path``, then a rename)."""
        return write_text_atomic(path, self.html())

    def _repr_html_(self) -> str:
        return (
            f'<iframe srcdoc="{html.escape(self.html(), quote=True)}" '
            'style="width: 100%; height: 1250px; border: none;"></iframe>'
        )


def _unique(names: list[str]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for name in names:
        seen[name] = seen.get(name, 0) + 1
        out.append(name if seen[name] == 1 else f"{name} ({seen[name]})")
    return out


def view(
    trajectories: Trajectory | Sequence[Trajectory],
    *,
    airframes: Airframe | Sequence[Airframe] | None = None,
    names: Sequence[str] | None = None,
    title: str | None = None,
    max_samples: int = MAX_SAMPLES,
) -> Viewer:
    """The interactive viewer of one or more runs, overlaid in distinct colours.

    Args:
        trajectories: a Trajectory or several.
        airframes: one for all runs or one per run; default the airframe each run recorded
            (``settings["airframe"]``, a preset name or TOML file).
        names: the runs' labels; default the scenario each run recorded, else "run i".
        title: the page's title; default the names.
        max_samples: samples kept per run (besides those around jumps, such as a target switch).
    """
    runs = [trajectories] if isinstance(trajectories, Trajectory) else list(trajectories)
    if not runs:
        raise InputError("view: no trajectory given")
    if airframes is None:
        frames = [resolve_airframe(str(tr.settings.get("airframe", "paper"))) for tr in runs]
    elif isinstance(airframes, Airframe):
        frames = [airframes] * len(runs)
    else:
        frames = list(airframes)
    if names is None:
        names = [str(tr.settings.get("scenario", f"run {i + 1}")) for i, tr in enumerate(runs)]
    if not len(frames) == len(names) == len(runs):
        raise InputError(
            f"view: {len(runs)} trajectories, {len(frames)} airframes, {len(names)} names"
        )
    labels = _unique(list(names))
    data = tuple(
        _run(tr, af, label, max_samples) for tr, af, label in zip(runs, frames, labels, strict=True)
    )
    return Viewer(data, title or f"trirotor viewer: {', '.join(labels)}")
