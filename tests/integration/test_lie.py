"""Lie derivatives by autodiff against finite differences (against sympy, and the yaw-free model
against the full one: tests/twins/test_models.py)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from trirotor import EulerModel, preset
from trirotor.model.lie import decoupling, relative_degree


@pytest.mark.slow
def test_position_decoupling_matches_finite_differences():
    """alpha = d(xi_ddot)/dx g and beta = d(xi_ddot)/dx f, checked by central differences."""
    af = preset("paper")
    model = EulerModel(af)
    rng = np.random.default_rng(2)
    x = jnp.asarray(
        np.concatenate(
            [rng.normal(size=6), [0.7, -0.5, 0.3], rng.normal(size=3), [1900.0, 2000.0, 1800.0]]
        )
    )

    def h(t, z):
        return z[0:3]

    degrees = relative_degree(h, model.f, model.g, 0.0, x)
    assert degrees == (3, 3, 3)
    dec = decoupling(h, model.f, model.g, degrees)
    acc = lambda z: model.f(z)[3:6]  # noqa: E731  (L_f^2 h: the drift acceleration)
    f0, g0 = model.affine(x)

    def directional(v, eps):
        return (acc(x + eps * v) - acc(x - eps * v)) / (2 * eps)

    scale = float(jnp.linalg.norm(x))
    beta_fd = directional(f0 / jnp.linalg.norm(f0), 1e-6 * scale) * jnp.linalg.norm(f0)
    np.testing.assert_allclose(np.asarray(dec.beta(0.0, x)), np.asarray(beta_fd), rtol=1e-6)
    alpha_fd = jnp.stack(
        [
            directional(g0[:, j] / jnp.linalg.norm(g0[:, j]), 1e-6 * scale)
            * jnp.linalg.norm(g0[:, j])
            for j in range(3)
        ],
        axis=1,
    )
    np.testing.assert_allclose(np.asarray(dec.alpha(0.0, x)), np.asarray(alpha_fd), rtol=1e-6)
    # chains: sigma = [x, x_dot, x_ddot, y, ...]
    sigma = np.asarray(dec.chains(0.0, x))
    np.testing.assert_allclose(sigma[[0, 3, 6]], np.asarray(x[0:3]))
    np.testing.assert_allclose(sigma[[1, 4, 7]], np.asarray(x[3:6]))
    np.testing.assert_allclose(sigma[[2, 5, 8]], np.asarray(f0[3:6]), rtol=1e-12)


@pytest.mark.slow  # two relative-degree searches through the quaternion model (~10 s)
def test_a_position_output_has_the_input_rows_of_its_structural_form():
    """output_zeroing takes the relative degree on ``PositionOutput.structural()`` (the
    reference fixed), so that every reference class shares one compile: the input rows
    L_g L_f^k h and their round-off scales are those of the moving reference's, at a time where
    the spiral's derivatives are all nonzero."""
    from trirotor import QuaternionModel
    from trirotor.control.outputs import PositionOutput
    from trirotor.control.references import Spiral
    from trirotor.model.airframe import unnamed
    from trirotor.model.lie import _input_rows

    model = QuaternionModel(preset("paper"))
    rng = np.random.default_rng(5)
    e = rng.normal(size=4)
    x = jnp.asarray(
        np.concatenate(
            [
                rng.normal(size=6),
                e / np.linalg.norm(e),
                rng.normal(size=3),
                [1900.0, 2000.0, 1800.0],
            ]
        )
    )
    moving = PositionOutput(Spiral([0.0, 0.0, 1.0], radius=0.7, frequency=0.3))
    for k in range(3):
        rows = [
            np.asarray(a)
            for h in (moving, moving.structural())
            for a in _input_rows(*unnamed((h, model.f, model.g)), 1.3, x, k)
        ]
        np.testing.assert_allclose(rows[0], rows[2], rtol=1e-13, atol=0)
        np.testing.assert_allclose(rows[1], rows[3], rtol=1e-13, atol=0)
    assert relative_degree(moving, model.f, model.g, 1.3, x) == (3, 3, 3)
