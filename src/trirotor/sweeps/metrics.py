"""The outcomes a sweep keeps per run, computed from a chunk's raw kernel outputs at once
(arrays over the chunk's runs and their saved samples, no per-run objects).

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

Each run's samples are those its Trajectory would hold
(:func:`~trirotor.simulation.runs.kept_samples`).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from trirotor.control.relaxed_hover import tilt_from_attitude
from trirotor.simulation.runs import STATUSES, kept_samples
from trirotor.sweeps.spec import Metrics

__all__ = ["OUTCOMES", "RawRuns", "run_metrics"]

OUTCOMES = ("upright", "other_attitude", "stopped")


@dataclass(frozen=True)
class RawRuns:
    """A chunk's runs as the kernels left them: ``t`` (N, S) and ``x`` (N, S, states) with
    ``count[i]`` samples in row i (the slots after them repeat the last), ``r`` (N, S, 3) the
    reference where ``has_reference[i]``, ``status`` (N,) the final status codes."""

    t: np.ndarray
    x: np.ndarray
    r: np.ndarray
    count: np.ndarray
    status: np.ndarray
    has_reference: np.ndarray


_tilt = jax.jit(jax.vmap(tilt_from_attitude))
"""The tilt (rad) of each row of X from its hover attitude (one per row)."""


def _tilts_deg(x: np.ndarray, attitudes: np.ndarray) -> np.ndarray:
    """The tilt (deg) of every sample x (N, S, states) from its run's hover attitude
    (N, 2): one call, padded to a power of two rows (few compiles)."""
    N, S = x.shape[:2]
    X = x.reshape(N * S, -1)
    A = np.repeat(attitudes, S, axis=0)
    rows = 1 << (len(X) - 1).bit_length()
    X = np.concatenate([X, np.tile(X[:1], (rows - len(X), 1))])
    A = np.concatenate([A, np.tile(A[:1], (rows - len(A), 1))])
    tilt = np.degrees(np.asarray(_tilt(jnp.asarray(X), jnp.asarray(A))))
    return tilt[: N * S].reshape(N, S)


def _first(mask: np.ndarray) -> np.ndarray:
    """The index of each row's first True (0 where none)."""
    return np.argmax(mask, axis=1)


def _settling(t: np.ndarray, ok: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """Per row: the time of the first kept sample after the last kept one not ``ok`` (the
    first kept sample's if all are ok; NaN if the last one is not)."""
    rows = np.arange(len(t))
    bad = kept & ~ok
    index = np.arange(t.shape[1])
    last_bad = t.shape[1] - 1 - _first(bad[:, ::-1])
    after = kept & (index > last_bad[:, None])
    settled = np.where(after.any(axis=1), t[rows, _first(after)], np.nan)
    return np.where(bad.any(axis=1), settled, t[rows, _first(kept)])


def run_metrics(
    raw: RawRuns,
    hover_attitudes: np.ndarray,
    metrics: Metrics,
    sample_times: np.ndarray | None,
) -> dict[str, np.ndarray]:
    """One array (N,) per kept metric (``status`` adds ``t_end``); with ``sample_times``,
    ``trajectory`` (N, samples, states): the saved states at those times, NaN after a run
    stopped. ``hover_attitudes`` (N, 2): each run's hover (phi*, theta*)."""
    n = len(raw.t)
    rows = np.arange(n)
    kept = kept_samples(raw.t, raw.count)
    first, last = _first(kept), raw.count - 1
    tilts = _tilts_deg(raw.x, hover_attitudes)
    completed = raw.status == STATUSES.index("completed")
    final_tilt = tilts[rows, last]
    values: dict[str, np.ndarray] = {
        "status": raw.status.astype(np.int8),
        "t_end": raw.t[rows, last],
        "initial_tilt_deg": tilts[rows, first],
        "final_tilt_deg": final_tilt,
        "max_tilt_deg": np.where(kept, tilts, -np.inf).max(axis=1),
        "outcome": np.where(completed, np.where(final_tilt < metrics.upright_deg, 0, 1), 2).astype(
            np.int8
        ),
    }
    errors = np.linalg.norm(raw.x[:, :, 0:3] - raw.r, axis=-1)
    values["final_position_error"] = np.where(raw.has_reference, errors[rows, last], np.nan)
    speeds = np.abs(raw.x[:, :, 13:])
    lowest = np.where(kept[:, :, None], speeds, np.inf).min(axis=(1, 2))
    values["rotor_speed_margin"] = lowest / speeds[rows, first].max(axis=1)
    ok = (errors <= metrics.settle_position) & (tilts <= metrics.settle_tilt_deg)
    values["settling_time"] = np.where(
        completed & raw.has_reference, _settling(raw.t, ok, kept), np.nan
    )
    out = {k: values[k] for k in metrics.keep}
    if "status" in metrics.keep:
        out["t_end"] = values["t_end"]
    if sample_times is not None:
        trajectory = np.full((n, len(sample_times), raw.x.shape[2]), np.nan)
        for i in range(n):
            t, x = raw.t[i, kept[i]], raw.x[i, kept[i]]
            at = np.searchsorted(t, sample_times)
            hit = (at < len(t)) & (t[np.minimum(at, len(t) - 1)] == sample_times)
            trajectory[i, hit] = x[at[hit]]
        out["trajectory"] = trajectory
    return out
