"""Relative degree and zero dynamics over body drag d_r from 1e-6 to 1e-1 (spin rates from 1 to
5e4 rad/s), against an independent criterion: the invariant zeros of the yaw-free linearization
(finite generalized eigenvalues of the Rosenbrock pencil, by QZ), which for a square output of
vector relative degree with invertible alpha are the zero-dynamics eigenvalues. The library
projects onto T Z* instead (:func:`trirotor.analysis.zero_dynamics.linear_zero_dynamics`)."""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import numpy as np
import pytest
import scipy.linalg

from trirotor import Airframe, EulerModel, preset
from trirotor.analysis.equilibria import find_relative_equilibrium
from trirotor.analysis.zero_dynamics import zero_dynamics
from trirotor.model.airframe import unnamed
from trirotor.model.reduced import YawReducedModel

DRAGS = [1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6]


@functools.cache
def _analysis(d_r: float):
    """(zero dynamics, invariant zeros) of the stable preset with body drag d_r I, shared by
    the module's two tests."""
    data = preset("stable").to_dict()
    data["body_drag"] = (d_r * np.eye(3)).tolist()
    model = EulerModel(Airframe.from_dict(data))
    eq = find_relative_equilibrium(model)
    return zero_dynamics(model, eq), invariant_zeros(model, eq)


@eqx.filter_jit
def _linearization(reduced: YawReducedModel, x: jax.Array, u: jax.Array):
    """(A, B) of the yaw-free model at (x, u), compiled once for every d_r."""
    return jax.jacfwd(lambda z: reduced.F(z, u))(x), jax.jacfwd(lambda v: reduced.F(x, v))(u)


def invariant_zeros(model: EulerModel, eq) -> np.ndarray:
    """Finite zeros of the position output of the yaw-free linearization at ``eq``."""
    reduced = unnamed(YawReducedModel(model))
    A, B = (np.asarray(a) for a in _linearization(reduced, eq.reduced_state, eq.torques))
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
    zd, zeros = _analysis(d_r)
    assert zd.relative_degree == (3, 3, 3) and zd.dimension == 6
    assert len(zeros) == 5  # the 6 of Euler less psi's structural 0


@pytest.mark.parametrize("d_r", DRAGS)
def test_zero_dynamics_stability_agrees_with_the_invariant_zeros(d_r):
    """Below d_r = 1e-4 the projection in unscaled states gave max Re -0.014 (stable) where the
    zeros are at +0.0156 (d_r = 1.26e-5), and +61 at 1e-6."""
    zd, zeros = _analysis(d_r)
    # measured: 1.4e-8 relative at d_r = 1e-6, below 1e-9 for d_r >= 1e-5 (the least-squares
    # route of linear_zero_dynamics; the nonlinear projection it replaced was 0.4 % off at 1e-6)
    assert zd.max_real_part == pytest.approx(float(zeros.real.max()), rel=1e-6)
    assert zd.stable == bool(zeros.real.max() < 0)
