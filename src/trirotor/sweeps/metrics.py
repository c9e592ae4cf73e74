"""The outcomes a sweep keeps per run, computed from its trajectory.

- ``status``: the run's status code (index into :data:`trirotor.simulation.runs.STATUSES`;
  the stored variable says which is which) and ``t_end``, the time it stopped;
- ``final_position_error`` (m): |xi - r| at the end;
- ``initial_tilt_deg``, ``final_tilt_deg``, ``max_tilt_deg``: the tilt from the hover attitude
  (:func:`~trirotor.control.relaxed_hover.tilt_from_hover`) at the start, at the end and its
  largest value;
- ``rotor_speed_margin``: the smallest rotor speed over the run divided by the largest initial
  one, the quantity the ``alpha_singular`` event compares with ``rotor_margin``;
- ``settling_time`` (s): from when on the position error stays within ``settle_position`` and
  the tilt within ``settle_tilt_deg``; NaN if it never does or the run stopped;
- ``outcome``: 0 upright hover (completed within ``upright_deg``), 1 another attitude
  (completed), 2 stopped by an event (``status`` says which).
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from trirotor.analysis.equilibria import Equilibrium, vertical_in_body
from trirotor.model.rotation import euler_from_quaternion
from trirotor.simulation.runs import STATUSES
from trirotor.sweeps.spec import Metrics
from trirotor.trajectory import Trajectory

__all__ = ["OUTCOMES", "run_metrics"]

OUTCOMES = ("upright", "other_attitude", "stopped")


@jax.jit
def _tilt(X: jax.Array, hover_attitudes: jax.Array) -> jax.Array:
    """:func:`~trirotor.control.relaxed_hover.tilt_from_hover` of each row, with its hover
    attitude (phi*, theta*) as an array, so one compile serves every hover."""

    def one(x: jax.Array, a: jax.Array) -> jax.Array:
        eta = euler_from_quaternion(x[6:10])
        b, b_star = vertical_in_body(eta[0], eta[1]), vertical_in_body(a[0], a[1])
        return jnp.arccos(jnp.clip(b @ b_star, -1.0, 1.0))

    return jax.vmap(one)(X, hover_attitudes)


def _tilts_deg(runs: Sequence[Trajectory], hovers: Sequence[Equilibrium]) -> list[np.ndarray]:
    """Each run's tilt (deg) from its hover attitude at every saved state: one call, padded
    to a power of two rows (few compiles)."""
    X = np.concatenate([r.x for r in runs])
    A = np.concatenate(
        [np.tile(h.attitude, (len(r.x), 1)) for r, h in zip(runs, hovers, strict=True)]
    )
    rows = 1 << (len(X) - 1).bit_length()
    X = np.concatenate([X, np.tile(X[:1], (rows - len(X), 1))])
    A = np.concatenate([A, np.tile(A[:1], (rows - len(A), 1))])
    tilt = np.degrees(np.asarray(_tilt(jnp.asarray(X), jnp.asarray(A))))
    return np.split(tilt[: sum(len(r.x) for r in runs)], np.cumsum([len(r.x) for r in runs])[:-1])


def _settling(t: np.ndarray, ok: np.ndarray) -> float:
    bad = np.flatnonzero(~ok)
    if not bad.size:
        return float(t[0])
    return float(t[bad[-1] + 1]) if bad[-1] + 1 < len(t) else np.nan


def run_metrics(
    runs: Sequence[Trajectory],
    hovers: Sequence[Equilibrium],
    metrics: Metrics,
    sample_times: np.ndarray | None,
) -> dict[str, np.ndarray]:
    """One array (len(runs),) per kept metric (``status`` adds ``t_end``); with
    ``sample_times``, ``trajectory`` (len(runs), samples, states): the saved states at those
    times, NaN after a run stopped."""
    n = len(runs)
    tilts = _tilts_deg(runs, hovers)
    completed = np.array([r.status == "completed" for r in runs])
    final_tilt = np.array([t[-1] for t in tilts])
    values: dict[str, np.ndarray] = {
        "status": np.array([STATUSES.index(r.status) for r in runs], dtype=np.int8),
        "t_end": np.array([r.t_end for r in runs]),
        "initial_tilt_deg": np.array([t[0] for t in tilts]),
        "final_tilt_deg": final_tilt,
        "max_tilt_deg": np.array([t.max() for t in tilts]),
        "outcome": np.where(completed, np.where(final_tilt < metrics.upright_deg, 0, 1), 2).astype(
            np.int8
        ),
    }
    errors = [
        np.linalg.norm(r.position - r.reference, axis=1) if r.reference.shape[1] else None
        for r in runs
    ]
    values["final_position_error"] = np.array([np.nan if e is None else e[-1] for e in errors])
    values["rotor_speed_margin"] = np.array(
        [np.abs(r.rotor_speeds).min() / np.abs(r.rotor_speeds[0]).max() for r in runs]
    )
    values["settling_time"] = np.array(
        [
            _settling(r.t, (e <= metrics.settle_position) & (t <= metrics.settle_tilt_deg))
            if done and e is not None
            else np.nan
            for r, e, t, done in zip(runs, errors, tilts, completed, strict=True)
        ]
    )
    kept = {k: values[k] for k in metrics.keep}
    if "status" in metrics.keep:
        kept["t_end"] = values["t_end"]
    if sample_times is not None:
        out = np.full((n, len(sample_times), runs[0].x.shape[1]), np.nan)
        for i, r in enumerate(runs):
            at = np.searchsorted(r.t, sample_times)
            hit = (at < len(r.t)) & (r.t[np.minimum(at, len(r.t) - 1)] == sample_times)
            out[i, hit] = r.x[at[hit]]
        kept["trajectory"] = out
    return kept
