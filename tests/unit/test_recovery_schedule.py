"""The recovery's gain schedule (``ScheduledRecovery.schedule``, numpy namespace): bilinear
interpolation of its tables between the frozen hovers, against an independent one
(``np.interp`` of each node's hat function), and the table read the kernels are traced from."""

from __future__ import annotations

import numpy as np
import pytest

from trirotor.control.recovery import ScheduledRecovery
from trirotor.control.references import SetPoint


def _recovery(rng: np.random.Generator, N: int, M: int) -> ScheduledRecovery:
    n, r = 4, 15
    return ScheduledRecovery(
        reference=SetPoint([0.0, 0.0, 0.0]),
        rates=np.cumsum(rng.uniform(0.5, 3.0, N)),
        speeds=np.cumsum(rng.uniform(10.0, 300.0, M)) - 10.0,
        K=rng.normal(size=(N, M, n, r)),
        r_star=rng.normal(size=(N, M, r)),
        u_star=rng.normal(size=(N, M, n)),
        limit=np.ones(r),
        axes=np.zeros((n, 3)),
        stopped=np.zeros(n),
        brake=np.zeros((n, n)),
    )


def _hat(s: float, nodes: np.ndarray) -> np.ndarray:
    """Weight of each node: np.interp of its indicator (constant beyond the ends)."""
    return np.array([np.interp(s, nodes, e) for e in np.eye(len(nodes))])


@pytest.mark.parametrize(("N", "M"), [(8, 4), (1, 4), (5, 1), (2, 2)])
def test_the_schedule_interpolates_its_tables_bilinearly(N, M):
    rng = np.random.default_rng(N * 10 + M)
    c = _recovery(rng, N, M)
    rates = [*c.rates, *rng.uniform(c.rates[0] - 1.0, c.rates[-1] + 1.0, 12)]
    speeds = [*c.speeds, *rng.uniform(c.speeds[0] - 50.0, c.speeds[-1] + 50.0, 6)]
    for rate in rates:
        for sigma in speeds:
            w = _hat(rate, c.rates)[:, None, None] * _hat(sigma, c.speeds)[None, :, None]
            K, r_star, u_star = c.schedule(np, rate, sigma)
            expected = [
                (w * t.reshape(N, M, -1)).sum(axis=(0, 1)) for t in (c.K, c.r_star, c.u_star)
            ]
            np.testing.assert_allclose(K.ravel(), expected[0], rtol=1e-13, atol=1e-13)
            np.testing.assert_allclose(r_star, expected[1], rtol=1e-13, atol=1e-13)
            np.testing.assert_allclose(u_star, expected[2], rtol=1e-13, atol=1e-13)
