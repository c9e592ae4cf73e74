"""Relative degree and zero dynamics over body drag d_r from 1e-6 to 1e-1 (spin rates from 1 to
5e4 rad/s), against an independent criterion: the invariant zeros of the yaw-free linearization
(finite generalized eigenvalues of the Rosenbrock pencil), which for a square output of vector
relative degree with invertible alpha are the zero-dynamics eigenvalues."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

from trirotor import Airframe, EulerModel, preset
from trirotor.analysis.equilibria import find_relative_equilibrium
from trirotor.analysis.zero_dynamics import zero_dynamics
from trirotor.model.reduced import YawReducedModel

DRAGS = [1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6]


def _hover(d_r: float):
    data = preset("stable").to_dict()
    data["body_drag"] = (d_r * np.eye(3)).tolist()
    model = EulerModel(Airframe.from_dict(data))
    return model, find_relative_equilibrium(model)


def invariant_zeros(model: EulerModel, eq) -> np.ndarray:
    """Finite zeros of the position output of the yaw-free linearization at ``eq``."""
    reduced = YawReducedModel(model)
    x, u = jnp.asarray(eq.reduced_state), jnp.asarray(eq.torques)
    A = np.asarray(jax.jacfwd(lambda z: reduced.F(z, u))(x))
    B = np.asarray(jax.jacfwd(lambda v: reduced.F(x, v))(u))
    n, m = B.shape
    C = np.eye(3, n)  # e = the first three states
    M = np.block([[A, B], [C, np.zeros((3, m))]])
    E = np.block([[np.eye(n), np.zeros((n, m))], [np.zeros((3, n + m))]])
    w = scipy.linalg.eigvals(M, E)
    return w[np.isfinite(w) & (np.abs(w) < 1e8)]


@pytest.mark.parametrize("d_r", DRAGS)
def test_relative_degree_is_scale_invariant(d_r):
    """Was (6, 6, 3) or (5, 5, 3) below d_r = 1e-4: the row test compared an input row to the
    whole gradient, whose spin terms grow like psi_dot^2."""
    model, eq = _hover(d_r)
    zd = zero_dynamics(model, eq)
    assert zd.relative_degree == (3, 3, 3) and zd.dimension == 6
    assert len(invariant_zeros(model, eq)) == 5  # the 6 of Euler less psi's structural 0


@pytest.mark.parametrize("d_r", DRAGS)
def test_zero_dynamics_stability_agrees_with_the_invariant_zeros(d_r):
    """Below d_r = 1e-4 the projection in unscaled states gave max Re -0.014 (stable) where the
    zeros are at +0.0156 (d_r = 1.26e-5), and +61 at 1e-6."""
    model, eq = _hover(d_r)
    zd = zero_dynamics(model, eq)
    zeros = invariant_zeros(model, eq)
    # measured: 4 digits or more for d_r >= 1e-5, 0.4 % at 1e-6 (both near their round-off)
    assert zd.max_real_part == pytest.approx(float(zeros.real.max()), rel=1e-2, abs=1e-6)
    assert zd.stable == bool(zeros.real.max() < 0)
