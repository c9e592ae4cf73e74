"""Lie derivatives by autodiff against sympy and finite differences; the yaw-free model."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import sympy as sp

from trirotor import EulerModel, preset
from trirotor.model.lie import decoupling, input_lie_derivative, lie_derivatives, relative_degree
from trirotor.model.reduced import YawReducedModel


def test_lie_derivatives_match_sympy_with_explicit_time():
    """A forced pendulum with a time-varying output: every derivative exactly as sympy says."""
    x1, x2, t = sp.symbols("x1 x2 t")
    f_s = sp.Matrix([x2, -sp.sin(x1) - 0.3 * x2])
    g_s = sp.Matrix([0, 1 + x1**2])
    h_s = x1**2 - sp.sin(2 * t) * x1
    L = [h_s]
    for _ in range(3):
        L.append(sp.diff(L[-1], t) + (sp.Matrix([L[-1]]).jacobian([x1, x2]) * f_s)[0])
    Lg = [(sp.Matrix([Lk]).jacobian([x1, x2]) * g_s)[0] for Lk in L]

    def f(x):
        return jnp.array([x[1], -jnp.sin(x[0]) - 0.3 * x[1]])

    def g(x):
        return jnp.array([[0.0], [1 + x[0] ** 2]])

    def h(tt, x):
        return jnp.array([x[0] ** 2 - jnp.sin(2 * tt) * x[0]])

    hs = lie_derivatives(h, f, 3)
    rng = np.random.default_rng(1)
    for _ in range(10):
        xv, tv = rng.normal(size=2), rng.uniform(0, 3)
        point = {x1: xv[0], x2: xv[1], t: tv}
        for k in range(4):
            np.testing.assert_allclose(
                float(hs[k](tv, jnp.asarray(xv))[0]),
                float(L[k].subs(point)),
                rtol=1e-12,
                atol=1e-12,
            )
            got = float(input_lie_derivative(hs[k], g)(tv, jnp.asarray(xv))[0, 0])
            np.testing.assert_allclose(got, float(Lg[k].subs(point)), rtol=1e-12, atol=1e-12)
    assert relative_degree(h, f, g, 0.7, jnp.array([0.4, 0.1])) == (2,)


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


def test_yaw_reduced_model_is_the_full_model_seen_from_the_yawed_frame():
    """d/dt reduce(x(t)) = F_reduced(reduce(x)) at random states, any psi and reference."""
    af = preset("paper")
    full = EulerModel(af)
    reduced = YawReducedModel(full)
    assert reduced.n_states == 14
    rng = np.random.default_rng(3)
    xi_ref = jnp.array([1.0, -2.0, 0.5])
    for _ in range(10):
        x = jnp.asarray(
            np.concatenate(
                [
                    rng.normal(size=6),
                    rng.uniform(-1, 1, 3) * [1, 1, 3],
                    rng.normal(size=3),
                    rng.uniform(1500, 2300, 3),
                ]
            )
        )
        u = jnp.asarray(rng.normal(size=3) * 1e-3)
        r, r_dot = jax.jvp(lambda z: reduced.reduce(z, xi_ref), (x,), (full.F(x, u),))
        np.testing.assert_allclose(
            np.asarray(reduced.F(r, u)), np.asarray(r_dot), rtol=1e-12, atol=1e-9
        )
        lifted = reduced.full_state(r, x[8], xi_ref)
        np.testing.assert_allclose(np.asarray(lifted), np.asarray(x), rtol=1e-13, atol=1e-13)
