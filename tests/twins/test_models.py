"""Twin models of one vehicle agree: Euler and quaternion state forms (vector fields and
trajectories), the sympy Lagrangian (Eq. 10-14) and the numeric Newton-Euler model, the yaw-free
reduced model and the full model, and the autodiff Lie derivatives and sympy's.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import sympy as sp

from tests.conftest import integrate, smooth_torques
from tests.helpers import CONVENTIONS, random_state, random_torques, spinning_start
from trirotor import (
    PRESETS,
    EulerModel,
    QuaternionModel,
    euler_state_from_quaternion_state,
    preset,
    quaternion_state_from_euler_state,
)
from trirotor.model.lie import input_lie_derivative, lie_derivatives, relative_degree
from trirotor.model.reduced import YawReducedModel
from trirotor.model.rotation import rotation_matrix_from_euler, rotation_matrix_from_quaternion
from trirotor.model.symbolic import derive_euler_model


@pytest.mark.matrix
@pytest.mark.parametrize("name", sorted(PRESETS))
@pytest.mark.parametrize(("reaction", "rotor_drag"), CONVENTIONS)
def test_euler_and_quaternion_vector_fields_agree(name, reaction, rotor_drag, rng):
    """d/dt of the Euler state mapped into quaternion form equals the quaternion vector field."""
    af = preset(name)
    em = EulerModel(af, reaction=reaction, rotor_drag=rotor_drag)
    qm = QuaternionModel(af, reaction=reaction, rotor_drag=rotor_drag)
    for _ in range(5):
        xe = jnp.asarray(random_state(rng, af, "euler"))
        u = jnp.asarray(random_torques(rng, af))
        xq, xq_dot = jax.jvp(quaternion_state_from_euler_state, (xe,), (em.F(xe, u),))
        np.testing.assert_allclose(
            np.asarray(qm.F(xq, u)), np.asarray(xq_dot), rtol=1e-11, atol=1e-9
        )
        np.testing.assert_allclose(
            np.asarray(euler_state_from_quaternion_state(xq)),
            np.asarray(xe),
            rtol=1e-12,
            atol=1e-12,
        )


@pytest.mark.matrix
@pytest.mark.parametrize(("reaction", "rotor_drag"), CONVENTIONS)
def test_symbolic_lagrangian_equals_numeric_trirotor(reaction, rotor_drag, rng):
    """Lagrange (sympy, Eq. 10-14) vs Newton-Euler (JAX) at 25 random states and inputs."""
    af = preset("paper")
    lagrange = derive_euler_model(reaction=reaction, rotor_drag=rotor_drag)
    assert len(lagrange.state) == 15
    twin = lagrange.numeric(lagrange.parameter_values(af))
    model = EulerModel(af, reaction=reaction, rotor_drag=rotor_drag)
    F = eqx.filter_jit(model.F)
    worst = 0.0
    for _ in range(25):
        x = random_state(rng, af, "euler")
        u = random_torques(rng, af)
        expected = twin(x, u)
        actual = np.asarray(F(jnp.asarray(x), jnp.asarray(u)))
        worst = max(worst, np.linalg.norm(actual - expected) / np.linalg.norm(expected))
    assert worst < 1e-10


@pytest.mark.slow  # sympy derives three more Lagrangian models (~15 s)
def test_symbolic_twin_with_general_inertia_and_other_layouts(rng):
    """Full (non-diagonal) J_r and D_r on the trirotor, and the quadrotor/hexarotor layouts."""
    base = preset("paper")
    J = np.array([[5e-4, 2e-5, -1e-5], [2e-5, 6e-4, 3e-5], [-1e-5, 3e-5, 4.5e-4]])
    D = np.array([[5e-3, 1e-4, 0.0], [1e-4, 4e-3, -2e-4], [0.0, -2e-4, 6e-3]])
    skewed = dataclasses.replace(base, inertia=jnp.asarray(J), body_drag=jnp.asarray(D))
    cases = [(skewed, None), (preset("quadrotor"), "layout"), (preset("hexarotor"), "layout")]
    for af, use_layout in cases:
        lagrange = derive_euler_model(af if use_layout else None)
        twin = lagrange.numeric(lagrange.parameter_values(af))
        F = eqx.filter_jit(EulerModel(af).F)
        for _ in range(20):
            x = random_state(rng, af, "euler")
            u = random_torques(rng, af)
            expected = twin(x, u)
            actual = np.asarray(F(jnp.asarray(x), jnp.asarray(u)))
            assert np.linalg.norm(actual - expected) / np.linalg.norm(expected) < 1e-10


@pytest.mark.matrix
@pytest.mark.parametrize(("reaction", "rotor_drag"), CONVENTIONS)
def test_closed_forms_balance_the_lagrangian_equations(reaction, rotor_drag):
    """The spinning hover of the closed forms (derived from the Newton-Euler program) zeroes
    every Lagrange equation (Eq. 10-14) of the symmetric trirotor, symbolically."""
    from trirotor.analysis import closed_forms as cf

    form = cf.trirotor_closed_form(reaction, rotor_drag)
    lagrange = derive_euler_model(reaction=reaction, rotor_drag=rotor_drag)
    names = {s.name: s for s in (*lagrange.parameters, *lagrange.layout_symbols)}
    sub = {names["m"]: cf.m, names["g"]: cf.g, names["l"]: cf.l}
    for axes in ("xx", "yy", "zz"):
        sub |= {names[f"J_r_{axes}"]: cf.j, names[f"D_r_{axes}"]: cf.d_r}
    for axes in ("xy", "xz", "yz"):
        sub |= {names[f"J_r_{axes}"]: 0, names[f"D_r_{axes}"]: 0}
    for i in (1, 2, 3):
        sub |= {names[f"k_{i}"]: cf.k, names[f"J_p{i}"]: cf.J_p, names[f"D_p{i}"]: cf.D_p}
    q, v = lagrange.coordinates, lagrange.velocities
    state = dict(zip(q[:6], (0, 0, 0, *cf.UPRIGHT, 0), strict=True))
    state |= dict.fromkeys(v[:5], 0) | {v[5]: form.yaw_rate}
    state |= dict.fromkeys(v[6:], form.rotor_speed) | dict.fromkeys(lagrange.inputs, form.torque)
    residuals = [sp.simplify(e.subs(sub).subs(state)) for e in lagrange.forcing]
    assert residuals == [0] * len(residuals)  # q_ddot = 0 (M is invertible)
    wrong = lagrange.forcing.subs(sub).subs(state | {v[5]: 1.1 * form.yaw_rate})
    assert any(sp.simplify(e) != 0 for e in wrong)  # a yaw rate 10 % off does not


def test_euler_and_quaternion_trajectories_agree():
    """2 s under random torques, away from cos(theta) = 0: the two state forms give one motion."""
    af = preset("paper")
    em, qm = EulerModel(af), QuaternionModel(af)
    hover_torque = float(af.rotor_drags[0]) * 1942.0
    u = smooth_torques(4, 3, mean=hover_torque, amplitude=0.5 * hover_torque)
    xe0, xq0 = spinning_start(af)
    _, xe = integrate(lambda t, x: em.F(x, u(t)), xe0, 2.0)
    _, xq = integrate(lambda t, x: qm.F(x, u(t)), xq0, 2.0)
    assert np.abs(np.cos(xe[:, 7])).min() > 0.3
    Re = np.asarray(jax.vmap(rotation_matrix_from_euler)(xe[:, 6:9]))
    Rq = np.asarray(jax.vmap(rotation_matrix_from_quaternion)(xq[:, 6:10]))
    omega_e = np.asarray(jax.vmap(lambda x: em._unpack(x)[3])(xe))

    def rel(a, b):
        return np.abs(a - b).max() / max(1.0, np.abs(b).max())

    assert rel(xe[:, :6], xq[:, :6]) < 1e-8
    assert rel(Re, Rq) < 1e-8
    assert rel(omega_e, xq[:, 10:13]) < 1e-8
    assert rel(xe[:, 12:], xq[:, 13:]) < 1e-8
    assert np.abs(xq[:, 10:13]).max() > 5.0  # the body really turned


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

    # each compiled once (eagerly, the nested jvps dispatch primitive by primitive)
    derivatives = lie_derivatives(h, f, 3)
    hs = [jax.jit(hk) for hk in derivatives]
    Lgs = [jax.jit(input_lie_derivative(hk, g)) for hk in derivatives]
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
            got = float(Lgs[k](tv, jnp.asarray(xv))[0, 0])
            np.testing.assert_allclose(got, float(Lg[k].subs(point)), rtol=1e-12, atol=1e-12)
    assert relative_degree(h, f, g, 0.7, jnp.array([0.4, 0.1])) == (2,)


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
