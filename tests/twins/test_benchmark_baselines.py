"""The benchmark baselines: numpy vehicle and laws, the RK4 loop, the MuJoCo model.

Each baseline is checked against the project's own model: the numpy right-hand side and laws
against QuaternionModel and the JAX controllers (to rounding), the RK4 loop against the reference
simulator's fixed-step RK4, and MuJoCo against a tight dopri8 reference, with the error bound of
its per-step force hold. No timings are asserted.
"""

from __future__ import annotations

import itertools

import equinox as eqx
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from benchmarks import measure
from benchmarks.mujoco_baseline import MujocoVehicle
from benchmarks.numpy_baseline import (
    NumpyOutputZeroing,
    NumpyRelaxedHover,
    closed_loop,
    numpy_law,
    reference_jet,
)
from benchmarks.numpy_model import NumpyVehicle, integrate_solve_ivp, rk4, rotation_matrix
from benchmarks.open_loop import (
    ConstantTorque,
    measure_mujoco,
    open_loop_case,
    open_loop_reference,
)
from benchmarks.sympy_cse import sympy_rhs
from tests.helpers import CONVENTIONS, random_states
from trirotor import PRESETS, QuaternionModel, preset
from trirotor.control.references import Circle, SetPoint, Spiral, Switched
from trirotor.simulation import simulate

# --------------------------------------------------------------------------- numpy vehicle


CASES = [(name, "physical", "absolute") for name in sorted(PRESETS)] + [
    ("paper", reaction, rotor_drag)
    for reaction, rotor_drag in CONVENTIONS
    if (reaction, rotor_drag) != ("physical", "absolute")
]


@eqx.filter_jit
def batched_F(model, xs, us):
    return jax.vmap(model.F)(xs, us)


@pytest.mark.matrix
@pytest.mark.parametrize(("name", "reaction", "rotor_drag"), CASES)
def test_numpy_rhs_equals_quaternion_model(name, reaction, rotor_drag, rng):
    af = preset(name)
    model = QuaternionModel(af, reaction=reaction, rotor_drag=rotor_drag)
    vehicle = NumpyVehicle.from_model(model)
    xs = random_states(rng, af, 8)
    us = rng.normal(size=(8, af.n_rotors)) * 5e3 * float(af.rotor_drags.max())
    expected = np.asarray(batched_F(model, jnp.asarray(xs), jnp.asarray(us)))
    got = np.array([vehicle.F(x, u) for x, u in zip(xs, us, strict=True)])
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15)
    f, g = vehicle.affine(xs[0])
    f_ref = np.asarray(batched_F(model, jnp.asarray(xs[:1]), jnp.zeros((1, af.n_rotors))))[0]
    np.testing.assert_allclose(f, f_ref, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(g[:10], 0.0)
    scale = np.abs(expected[0]).max()
    np.testing.assert_allclose(f + g @ us[0], expected[0], rtol=1e-12, atol=1e-14 * scale)


@pytest.mark.matrix
@pytest.mark.parametrize("folded", [False, True], ids=["parametric", "folded"])
@pytest.mark.parametrize(("name", "reaction", "rotor_drag"), CASES)
def test_sympy_cse_rhs_equals_quaternion_model(name, reaction, rotor_drag, folded, rng):
    """The open-loop baseline of the benchmark (benchmarks.sympy_cse), as the source numba
    compiles, run as Python: parameters read from a vector or this airframe's numbers folded."""
    af = preset(name)
    model = QuaternionModel(af, reaction=reaction, rotor_drag=rotor_drag)
    rhs, p = sympy_rhs(af, folded=folded, compiled=False, reaction=reaction, rotor_drag=rotor_drag)
    xs = random_states(rng, af, 8)
    us = rng.normal(size=(8, af.n_rotors)) * 5e3 * float(af.rotor_drags.max())
    expected = np.asarray(batched_F(model, jnp.asarray(xs), jnp.asarray(us)))
    got = np.empty_like(expected)
    for i in range(len(xs)):
        rhs(xs[i], us[i], p, got[i])
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15)


def test_rotation_matrix_is_that_of_the_normalised_quaternion(rng):
    from trirotor.model.rotation import rotation_matrix_from_quaternion

    for e in rng.normal(size=(5, 4)):
        np.testing.assert_allclose(
            rotation_matrix(e), rotation_matrix_from_quaternion(jnp.asarray(e)), atol=1e-15
        )


# --------------------------------------------------------------------------- references


@eqx.filter_jit
def jax_jets(reference, ts):
    """r and its first three derivatives by nested forward-mode autodiff, (T, 4, 3)."""
    d1 = jax.jacfwd(reference)
    d2 = jax.jacfwd(d1)
    d3 = jax.jacfwd(d2)
    return jax.vmap(lambda t: jnp.stack([reference(t), d1(t), d2(t), d3(t)]))(ts)


REFERENCES = {
    "setpoint": SetPoint([1.0, -2.0, 3.0]),
    "spiral": Spiral([0.5, 0.2, -1.0], radius=0.7, frequency=0.3, rho=0.4, delta=8.0),
    "circle": Circle([0.0, 1.0, 2.0], radius=0.4, frequency=0.25),
    "step": Switched(Spiral([0.0, 0.0, 0.0]), Spiral([20.0, 25.0, 30.0]), 50.0),
    "minimum_jerk": Switched(
        SetPoint([0.0, 0.0, 0.0]),
        Circle([20.0, 25.0, 30.0]),
        50.0,
        shaping="minimum_jerk",
        duration=10.0,
    ),
}


@pytest.mark.parametrize("kind", sorted(REFERENCES))
def test_reference_jets_equal_autodiff(kind):
    ref = REFERENCES[kind]
    jet = reference_jet(ref)
    ts = np.array([0.0, 3.7, 10.0, 49.9, 50.5, 55.3, 59.99, 61.0, 97.2])
    expected = np.asarray(jax_jets(ref, jnp.asarray(ts)))
    for t, e in zip(ts, expected, strict=True):
        np.testing.assert_allclose(jet(t), e, rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------- control laws


@pytest.fixture(scope="module")
def h2_spiral():
    return measure.scenario("h2-spiral")


@pytest.fixture(scope="module")
def relaxed_hover_move():
    return measure.scenario("relaxed-hover-move")


def law_inputs(rng, x0, count, position_scale):
    """Random (t, x) about the scenario's start: t over [0, 100] s, both sides of the switch."""
    ts = rng.uniform(0.0, 100.0, size=count)
    xs = np.tile(x0, (count, 1))
    xs[:, 0:3] += position_scale * rng.normal(size=(count, 3))
    xs[:, 0:3] += np.where(ts[:, None] >= 50.0, [20.0, 25.0, 30.0], 0.0)
    xs[:, 3:6] += rng.normal(size=(count, 3))
    e = xs[:, 6:10] + 0.3 * rng.normal(size=(count, 4))
    xs[:, 6:10] = e * rng.uniform(0.99, 1.01, size=(count, 1)) / np.linalg.norm(e, axis=1)[:, None]
    xs[:, 10:13] += 3.0 * rng.normal(size=(count, 3))
    xs[:, 13:] *= rng.uniform(0.8, 1.2, size=(count, 3))
    return ts, xs


def test_output_zeroing_law_equals_the_jax_controller(h2_spiral, rng):
    _, controller, x0 = h2_spiral
    law = numpy_law(controller)
    assert isinstance(law, NumpyOutputZeroing)
    ts, xs = law_inputs(rng, x0, 24, position_scale=1.0)

    @eqx.filter_jit
    def jax_terms(c, t, x):
        alpha, beta = jax.vmap(c.alpha_beta)(t, x)
        return jax.vmap(c.sigma)(t, x), alpha, beta, jax.vmap(c)(t, x)

    sigma, alpha, beta, u = (
        np.asarray(a) for a in jax_terms(controller, jnp.asarray(ts), jnp.asarray(xs))
    )
    for i, (t, x) in enumerate(zip(ts, xs, strict=True)):
        s_np, a_np, b_np = law.terms(t, x)
        np.testing.assert_allclose(s_np, sigma[i], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(a_np, alpha[i], rtol=1e-9, atol=1e-9 * np.abs(alpha[i]).max())
        np.testing.assert_allclose(b_np, beta[i], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(law(t, x), u[i], rtol=1e-9, atol=1e-15)


def test_relaxed_hover_law_equals_the_jax_controller(relaxed_hover_move, rng):
    _, controller, x0 = relaxed_hover_move
    law = numpy_law(controller)
    assert isinstance(law, NumpyRelaxedHover)
    # Position errors from centimetres to 10 m: the 3 m carrot is both idle and active.
    ts, xs = law_inputs(rng, x0, 24, position_scale=4.0)
    u = np.asarray(
        eqx.filter_jit(lambda c, t, x: jax.vmap(c)(t, x))(
            controller, jnp.asarray(ts), jnp.asarray(xs)
        )
    )
    errors = np.linalg.norm(xs[:, 0:3] - np.array([law.jet(t)[0] for t in ts]), axis=1)
    assert errors.min() < controller.max_error < errors.max()
    for i, (t, x) in enumerate(zip(ts, xs, strict=True)):
        np.testing.assert_allclose(law(t, x), u[i], rtol=1e-9, atol=1e-15)


def test_numpy_law_rejects_other_controllers():
    with pytest.raises(TypeError, match="no numpy port"):
        numpy_law(ConstantTorque(jnp.zeros(3)))


# --------------------------------------------------------------------------- integrators


def test_numpy_rk4_closed_loop_equals_the_reference_simulators_rk4(relaxed_hover_move):
    """1 s of the relaxed-hover loop from a perturbed hover, same step: equal to rounding. (The
    output-zeroing loop is left out only for the cost of compiling it into diffrax; its law is
    checked above at random states, and the loop integrates the same way.)"""
    plant, controller, x0 = relaxed_hover_move
    x0 = np.array(x0)
    x0[0:3] += [0.4, -0.3, 0.2]  # a visible transient in 1 s
    x0[10:13] += [0.5, -0.5, 0.2]
    dt, t1 = 2e-3, 1.0
    loop = closed_loop(plant, controller)
    ts, xs = rk4(loop, x0, (0.0, t1), dt, save_every=50)
    ref = simulate(plant, controller, x0, (0.0, t1), saveat=ts, solver="rk4", dt=dt)
    assert ref.status == "completed"
    np.testing.assert_allclose(ts, ref.t[: len(ts)], rtol=0, atol=1e-14)
    moved = np.abs(xs[-1] - xs[0])
    assert moved[0:3].max() > 1e-2  # the run is not trivial
    scale = np.maximum(np.abs(ref.x[: len(ts)]).max(axis=0), 1.0)
    np.testing.assert_allclose(xs / scale, ref.x[: len(ts)] / scale, rtol=0, atol=1e-10)


def test_rk4_is_fourth_order_and_solve_ivp_meets_its_tolerance():
    """On x' = -x + sin(t) (exact solution known): RK4 error / 16 per halving; solve_ivp is
    restarted at breakpoints and returns exactly the t_eval times."""

    def rhs(t, x):
        return -x + np.sin(t)

    def exact(t):
        return 0.5 * (np.sin(t) - np.cos(t)) + 1.5 * np.exp(-t)

    x0 = np.array([1.0])
    errors = []
    for dt in (0.1, 0.05):
        ts, xs = rk4(rhs, x0, (0.0, 2.0), dt)
        errors.append(np.abs(xs[:, 0] - exact(ts)).max())
    assert 12.0 < errors[0] / errors[1] < 20.0
    t_eval = np.linspace(0.0, 2.0, 9)
    sol = integrate_solve_ivp(
        rhs, x0, (0.0, 2.0), t_eval=t_eval, rtol=1e-10, atol=1e-12, breakpoints=(0.7, 1.5)
    )
    assert sol.success
    np.testing.assert_array_equal(sol.t, t_eval)
    np.testing.assert_allclose(sol.x[:, 0], exact(t_eval), atol=1e-9)


# --------------------------------------------------------------------------- MuJoCo


def test_mujoco_model_mass_inertia_and_conventions(rng):
    """Total mass and centre of mass exact; free-joint qvel = (world velocity, body rates); the
    added generalized forces equal MuJoCo's own mapping (mj_applyFT) of the physical forces."""
    af = preset("paper")
    vehicle = MujocoVehicle(af, 1e-3)
    m, d = vehicle.model, vehicle.data
    assert m.body_subtreemass[1] == pytest.approx(float(af.mass), rel=1e-14)
    x = random_states(rng, af, 1)[0]
    vehicle.set_state(x)
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.subtree_com[1], x[0:3], atol=1e-15)
    R = rotation_matrix(x[6:10])
    np.testing.assert_allclose(d.xmat[1].reshape(3, 3), R, atol=1e-15)
    velocity = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, 1, velocity, 0)
    np.testing.assert_allclose(velocity[0:3], R @ x[10:13], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(velocity[3:6], x[3:6], rtol=1e-14, atol=1e-14)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, 1, velocity, 1)
    np.testing.assert_allclose(velocity[0:3], x[10:13], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(
        vehicle.state()[[*range(6), *range(10, 16)]], x[[*range(6), *range(10, 16)]]
    )
    # The same forces through mj_applyFT: thrust at each rotor, drag torques, body drag.
    omega, Omega = x[10:13], x[13:]
    axes = np.asarray(af.axes)
    thrust = np.asarray(af.handedness * af.thrust_coefficients) * Omega * np.abs(Omega)
    drag = np.asarray(af.rotor_drags) * (Omega + axes @ omega)
    expected = np.zeros(m.nv)
    zero = np.zeros(3)
    for i in range(af.n_rotors):
        body = 2 + i
        point = d.xpos[1] + R @ np.asarray(af.positions[i])
        mujoco.mj_applyFT(m, d, R @ axes[i] * thrust[i], zero, point, body, expected)
        mujoco.mj_applyFT(m, d, zero, -drag[i] * (R @ axes[i]), point, body, expected)
    body_drag = -np.asarray(af.body_drag) @ omega
    mujoco.mj_applyFT(m, d, zero, R @ body_drag, d.xpos[1], 1, expected)
    got = vehicle.generalized_forces(d.qpos, d.qvel, np.zeros(3))
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(("name", "reaction", "rotor_drag"), CASES)
def test_mujoco_accelerations_equal_the_trirotor_model(name, reaction, rotor_drag, rng):
    """mj_forward's qacc (free joint: world linear, body angular; hinges: Omega_dot) equals the
    numpy right-hand side at random states and torques: the two models are the same."""
    af = preset(name)
    numpy_vehicle = NumpyVehicle(af, reaction=reaction, rotor_drag=rotor_drag)
    vehicle = MujocoVehicle(af, 1e-3, reaction=reaction, rotor_drag=rotor_drag)
    m, d = vehicle.model, vehicle.data
    for x in random_states(rng, af, 4):
        x[6:10] /= np.linalg.norm(x[6:10])  # MuJoCo keeps unit quaternions
        u = rng.normal(size=af.n_rotors) * 5e3 * float(af.rotor_drags.max())
        vehicle.set_state(x)
        d.ctrl[:] = u
        vehicle.generalized_forces(d.qpos, d.qvel, d.ctrl, d.qfrc_applied)
        mujoco.mj_forward(m, d)
        x_dot = numpy_vehicle.F(x, u)
        expected = np.concatenate([x_dot[3:6], x_dot[10:13], x_dot[13:]])
        scale = np.abs(expected).max()
        np.testing.assert_allclose(d.qacc, expected, rtol=1e-10, atol=1e-13 * scale)


def test_mujoco_conserves_angular_momentum(rng):
    """Thrust, drag and gravity off: total angular momentum (MuJoCo's own, and the trirotor's
    of the converted states) is constant to the RK4 truncation error."""
    af = preset("paper")
    vehicle = MujocoVehicle(af, 1e-3, thrust=False, drag=False, gravity=False)
    model = QuaternionModel(af)
    x0 = random_states(rng, af, 1)[0]
    x0[6:10] /= np.linalg.norm(x0[6:10])
    torques = rng.normal(size=(1000, 3)) * 1e-3  # internal: they must not change the total
    run = vehicle.run(x0, torques, 1000, save_every=100)
    momentum = eqx.filter_jit(lambda mdl, xs: jax.vmap(mdl.angular_momentum)(xs))
    L_trirotor = np.asarray(momentum(model, jnp.asarray(run.x)))
    m, d = vehicle.model, vehicle.data
    mujoco.mj_forward(m, d)
    mujoco.mj_subtreeVel(m, d)
    L_mujoco = d.subtree_angmom[1] + float(af.mass) * np.cross(
        d.subtree_com[1], d.subtree_linvel[1]
    )
    size = np.linalg.norm(L_trirotor[0])
    assert np.abs(L_trirotor - L_trirotor[0]).max() < 1e-9 * size
    np.testing.assert_allclose(L_mujoco, L_trirotor[-1], rtol=0, atol=1e-9 * size)
    np.testing.assert_allclose(run.x[-1, 3:6], x0[3:6], atol=1e-12)  # no force at all


@pytest.fixture(scope="module")
def open_loop():
    """(airframe, {perturbed: (x0, torques, reference states)}) over 1 s, 11 save points."""
    af = preset("paper")
    cases = {}
    for perturbed in (False, True):
        _, x0, torques = open_loop_case("paper", perturbed=perturbed)
        _, x_ref = open_loop_reference("paper", perturbed, 1.0, 11)
        cases[perturbed] = (x0, torques, x_ref)
    return af, cases


def mujoco_error(af, case, dt, forces="step"):
    x0, torques, x_ref = case
    vehicle = MujocoVehicle(af, dt, forces=forces)
    n = round(1.0 / dt)
    run = vehicle.run(x0, torques, n, save_every=n // 10)
    return measure.state_errors(run.x, x_ref)["error"]


def test_mujoco_holds_the_relative_equilibrium(open_loop):
    """At the spinning hover the held forces (world thrust m g e_z, body moments) are exactly
    constant, so the force hold costs nothing: agreement to the reference's own accuracy."""
    af, cases = open_loop
    for dt in (2e-3, 1e-3):
        assert mujoco_error(af, cases[False], dt) < 1e-9


def test_mujoco_error_is_that_of_the_force_hold(open_loop):
    """From a perturbed hover the per-step force hold makes MuJoCo first order: the error halves
    with dt (and is below 10 dt per second of flight here). Evaluating the forces in every RK4
    stage instead recovers fourth order, so the hold is the only difference between the models."""
    af, cases = open_loop
    step = [mujoco_error(af, cases[True], dt) for dt in (2e-3, 1e-3, 5e-4)]
    for coarse, fine in itertools.pairwise(step):
        assert 1.8 < coarse / fine < 2.2
    for e, dt in zip(step, (2e-3, 1e-3, 5e-4), strict=True):
        assert 1e-3 * dt < e < 10.0 * dt
    stage = [mujoco_error(af, cases[True], dt, forces="stage") for dt in (4e-3, 2e-3)]
    assert stage[0] / stage[1] > 10.0
    assert stage[1] < 1e-7


def test_mujoco_torque_schedule_is_zero_order_hold():
    af = preset("paper")
    _, x0, torques = open_loop_case("paper", perturbed=False)
    vehicle = MujocoVehicle(af, 1e-3)
    schedule = np.tile(torques, (20, 1))
    a = vehicle.run(x0, schedule, 20).x
    b = vehicle.run(x0, torques, 20).x
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="torques"):
        vehicle.run(x0, schedule[:5], 20)


# --------------------------------------------------------------------------- measurements


def test_measurements_return_figures(open_loop):
    """The measurement functions run and report what they claim (no timing asserted)."""
    result = measure_mujoco("paper", duration=1.0, dt=1e-3, n_save=11, repeat=1)
    assert result["time_per_step"] > 0 and result["bare_mj_step_time"] > 0
    assert 1.8 < result["error_ratio"] < 2.2
    assert result["numpy_rk4"]["errors"]["error"] < 1e-6
    rk = measure.measure_numpy_rk4("relaxed-hover-move", duration=1.0, dt=2e-3, n_save=11)
    assert rk["steps"] == 500 and rk["errors"]["error"] < 1e-6
    ivp = measure.measure_solve_ivp(
        "relaxed-hover-move", duration=1.0, n_save=11, rtols=(1e-3, 1e-8), target_error=1e-6
    )
    assert [t["rtol"] for t in ivp["tries"]] == [1e-3, 1e-8][: len(ivp["tries"])]
    assert ivp["chosen"] is not None and ivp["chosen"]["errors"]["error"] <= 1e-6
