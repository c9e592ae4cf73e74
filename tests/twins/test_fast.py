"""The numba backend (trirotor.simulation.fast) against the reference implementations:
generated kernels, laws, integrators, step placement and events.

Every comparison is against the reference: QuaternionModel.F, the JAX references and the diffrax
simulator, on the same method and steps. The backend's own checks (hoisting, flop counts,
rejected controllers, batches, the kernel cache) are in tests/integration/test_fast.py; both use
the session's fresh kernel cache (the kernel_cache fixture in tests/conftest.py), so the first use
compiles from nothing.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from tests.helpers import near_hover_state, random_state
from trirotor import QuaternionModel, preset
from trirotor.control.references import Circle, SetPoint, Spiral, Switched
from trirotor.scenarios import load_scenario
from trirotor.simulation import simulate


def _relative_error(a, b):
    """Largest error relative to the largest magnitude of its block (position, velocity,
    quaternion, body rates, rotor speeds; for torques all of them)."""
    blocks = [slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13), slice(13, None)]
    if a.shape[1] < 13:
        blocks = [slice(None)]
    return max(float(np.abs(a[:, k] - b[:, k]).max() / np.abs(b[:, k]).max()) for k in blocks)


# --------------------------------------------------------------------------- generated model

RHS_CASES = [
    ("paper", "physical", "absolute"),
    ("stable", "paper", "relative"),
    ("quadrotor", "physical", "relative"),
    ("hexarotor", "paper", "absolute"),
]


@pytest.mark.matrix
@pytest.mark.parametrize(("name", "reaction", "rotor_drag"), RHS_CASES)
def test_generated_rhs_equals_quaternion_model(name, reaction, rotor_drag, rng):
    from trirotor.simulation.fast import compile_model

    af = preset(name)
    model = QuaternionModel(af, reaction=reaction, rotor_drag=rotor_drag)
    kernels = compile_model(model)
    p = kernels.parameters(af)
    F = eqx.filter_jit(model.F)
    n = af.n_rotors
    for _ in range(20):
        x = random_state(rng, af, "unnormalised")  # |e| != 1: the norm-restoring term is exercised
        u = rng.normal(size=n) * 1e3 * float(af.rotor_drags.max())
        ref = np.asarray(F(jnp.asarray(x), jnp.asarray(u)))
        fast = kernels.F(x, u, p)
        blocks = [slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13), slice(13, 13 + n)]
        for block in blocks:
            err = np.linalg.norm(fast[block] - ref[block])
            assert err <= 1e-12 * np.linalg.norm(ref[block]) + 1e-300, (block, fast, ref)


@pytest.mark.matrix
@pytest.mark.parametrize(("name", "reaction", "rotor_drag"), RHS_CASES)
def test_position_terms_equal_autodiff_lie_derivatives(name, reaction, rotor_drag, rng):
    """acc, beta0 = L_f xi_ddot and alpha = L_g xi_ddot against jax.jvp / jacfwd of
    QuaternionModel.F: checks the R_dot = R [omega]x identity the generator uses (any |e|) and
    the parameter-only subexpressions it moves into the parameter vector."""
    from trirotor.simulation.fast import compile_model

    af = preset(name)
    model = QuaternionModel(af, reaction=reaction, rotor_drag=rotor_drag)
    kernels = compile_model(model)
    p = kernels.parameters(af)
    n = af.n_rotors
    zero = jnp.zeros(n)

    @jax.jit
    def terms(x):
        def acceleration(x):
            return model.F(x, zero)[3:6]

        beta0 = jax.jvp(acceleration, (x,), (model.F(x, zero),))[1]
        G = jax.jacfwd(model.F, argnums=1)(x, zero)
        return acceleration(x), beta0, jax.jacfwd(acceleration)(x) @ G

    acc, beta0, alpha = np.empty(3), np.empty(3), np.empty((3, n))
    for _ in range(10):
        x = random_state(rng, af, "unnormalised")
        kernels.module.position_terms(x, p, acc, beta0, alpha)
        for got, ref in zip((acc, beta0, alpha), terms(jnp.asarray(x)), strict=True):
            ref = np.asarray(ref)
            assert np.abs(got - ref).max() <= 1e-12 * np.abs(ref).max(), (got, ref)


REFERENCES = [
    SetPoint([1.0, 2.0, 3.0]),
    Circle([0.1, 0.2, 0.3], 0.5, 0.3),
    Spiral([0.0, 1.0, 0.0], 0.7, 0.2, 0.5, 10.0),
    Switched(Spiral([0.0, 0.0, 0.0]), SetPoint([20.0, 25.0, 30.0]), 50.0),
    Switched(
        Circle([0.0, 0.0, 0.0]), Spiral([2.0, 2.0, 3.0]), 5.0, shaping="minimum_jerk", duration=3.0
    ),
]


@pytest.mark.parametrize("ref", REFERENCES, ids=lambda r: type(r).__name__)
def test_reference_derivatives_equal_autodiff(ref):
    from trirotor.simulation.fast import compile_model
    from trirotor.simulation.fast.references import encode_reference

    reference_derivatives = compile_model(3).module.reference_derivatives

    d1 = lambda t: jax.jvp(ref, (t,), (jnp.ones_like(t),))[1]  # noqa: E731
    d2 = lambda t: jax.jvp(d1, (t,), (jnp.ones_like(t),))[1]  # noqa: E731
    d3 = lambda t: jax.jvp(d2, (t,), (jnp.ones_like(t),))[1]  # noqa: E731
    derivatives = jax.jit(lambda t: jnp.stack([ref(t), d1(t), d2(t), d3(t)]))
    out = np.zeros((12, 3))
    rp = encode_reference(ref)
    # 5.0 and 8.0 are the ends of the minimum-jerk blend, 50.0 the step: the branch after
    for t in (0.0, 1.3, 4.99, 5.0, 6.5, 8.0, 9.7, 49.9, 50.0, 51.0):
        reference_derivatives(t, rp, out)
        expected = np.asarray(derivatives(jnp.asarray(t)))
        np.testing.assert_allclose(out[:4], expected, rtol=1e-13, atol=1e-13)


def test_stabilized_output_zeroing_law_matches_reference(h2_spiral, rng):
    """The kernel's StabilizedOutputZeroing u(t, x) is the JAX law's (gains need no design here:
    the law is checked, not the loop)."""
    from trirotor.control.relaxed_hover import StabilizedOutputZeroing
    from trirotor.simulation.fast import compile_model

    _, inner, x0 = h2_spiral
    r_star = np.concatenate([np.zeros(6), rng.normal(size=8) * 0.1])
    law = StabilizedOutputZeroing(
        inner=inner, K=jnp.asarray(rng.normal(size=(3, 14))), r_star=jnp.asarray(r_star),
        max_error=jnp.asarray(0.5),
    )  # fmt: skip
    reference = eqx.filter_jit(lambda t, x: law(t, x))
    lowered = compile_model(inner.model, controller=law).lower(law)
    for t in (0.0, 3.7, 49.0, 50.0, 63.2):
        x = (
            x0
            + rng.normal(size=16)
            * np.r_[np.full(6, 0.5), np.full(4, 0.05), np.ones(3), np.full(3, 50)]
        )
        u_ref = np.asarray(reference(jnp.asarray(t), jnp.asarray(x)))
        np.testing.assert_allclose(
            lowered(t, x), u_ref, rtol=1e-12, atol=1e-12 * np.abs(u_ref).max()
        )


# --------------------------------------------------------------------------- against diffrax


def _compare(plant, controller, x0, t1, **options):
    """Both backends on the same run: same samples, status and message."""
    fast = simulate(plant, controller, x0, (0.0, t1), saveat=41, backend="numba", **options)
    ref = simulate(plant, controller, x0, (0.0, t1), saveat=41, **options)
    assert fast.status == ref.status
    assert fast.message == ref.message
    if options.get("dt") is not None:  # fixed steps: the same times, bit for bit
        np.testing.assert_array_equal(fast.t, ref.t)
    else:  # adaptive: an event ends the run at a step end, a sum of step sizes
        np.testing.assert_allclose(fast.t, ref.t, rtol=1e-12, atol=0)
    assert fast.settings == {**ref.settings, "backend": "numba"}
    return fast, ref


def test_rk4_open_loop_matches_reference(rng):
    plant = QuaternionModel(preset("paper"))
    x0 = near_hover_state(rng, plant.airframe)
    fast, ref = _compare(plant, None, x0, 1.0, solver="rk4", dt=1e-3)
    assert _relative_error(fast.x, ref.x) < 1e-10
    assert fast.u.shape == ref.u.shape and not fast.u.any()
    assert fast.output.shape == ref.output.shape == (len(ref.t), 0)


@pytest.fixture(scope="module")
def h2_spiral():
    """(plant, output zeroing, x0) of the paper's spiral on the stable-zero-dynamics airframe."""
    return load_scenario("h2-spiral").build()


@pytest.mark.slow
def test_rk4_output_zeroing_spiral_matches_reference(h2_spiral):
    plant, controller, x0 = h2_spiral
    fast, ref = _compare(plant, controller, x0, 2.0, solver="rk4", dt=1e-3)
    assert fast.status == "completed"
    assert _relative_error(fast.x, ref.x) < 1e-10
    assert _relative_error(fast.u, ref.u) < 1e-10
    np.testing.assert_allclose(fast.reference, ref.reference, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.output, ref.output, rtol=0, atol=1e-10)


@pytest.mark.slow
@pytest.mark.parametrize("switch", [0.5, 0.5003])  # on the grid, and inside a step
def test_rk4_relaxed_hover_move_matches_reference(switch):
    """The steps onto the switch (trirotor.simulation.steps) are the same in both backends."""
    scenario = load_scenario("relaxed-hover-move").with_overrides({"reference.switch.time": switch})
    plant, controller, x0 = scenario.build()  # the 3 m carrot is clipping after the switch
    fast, ref = _compare(plant, controller, x0, 1.0, solver="rk4", dt=1e-3)
    assert fast.status == "completed"
    assert np.linalg.norm(ref.output[-1]) > 3.0
    assert _relative_error(fast.x, ref.x) < 1e-10
    assert _relative_error(fast.u, ref.u) < 1e-10


@pytest.mark.parametrize("jumps", [(), (0.2503, 0.5, 1.0, 2.05)])  # off, on the grid, at t1
@pytest.mark.parametrize(("t0", "t1", "dt"), [(0.0, 1.0, 1e-3), (0.3, 2.05, 0.07)])
def test_fixed_steps_are_the_grid_of_trirotor_steps(t0, t1, dt, jumps):
    """The kernels place fixed steps on the fly; they are fixed_step_grid's, bit for bit."""
    from trirotor.simulation import SimulationOptions
    from trirotor.simulation.fast import compile_model
    from trirotor.simulation.fast.simulate import _settings
    from trirotor.simulation.steps import fixed_step_grid

    module = compile_model(QuaternionModel(preset("paper"))).module
    _, settings = _settings(SimulationOptions(solver="rk4", dt=dt), t0, t1)
    inside = np.array([t for t in jumps if t0 < t <= t1])
    ends, t, done = [t0], t0, 1
    while t < t1:
        t, done = module._next_grid_end(t, settings, done, inside)
        ends.append(t)
    np.testing.assert_array_equal(ends, fixed_step_grid(t0, t1, dt, inside))


def test_adaptive_steps_clip_at_the_switch_as_diffrax():
    """tsit5 (FSAL) ends a step one ulp before the switch and resumes one ulp after it, with its
    first stage evaluated afresh, as diffrax's ClipStepSizeController(jump_ts=...)."""
    scenario = load_scenario("relaxed-hover-move").with_overrides({"reference.switch.time": 0.5})
    plant, controller, x0 = scenario.build()
    fast, ref = _compare(plant, controller, x0, 1.0, solver="tsit5")
    assert fast.status == "completed"
    assert _relative_error(fast.x, ref.x) < 1e-10


@pytest.mark.slow
def test_alpha_singular_event_on_paper_airframe():
    """Output zeroing alone loses rotor 1 near t = 3.06 s: the same step of the same method."""
    plant, controller, x0 = load_scenario("h1-paper-airframe").build()
    fast, ref = _compare(plant, controller, x0, 3.5)  # tsit5, adaptive, the defaults
    assert ref.status == "alpha_singular" and 3.0 < ref.t_end < 3.1
    assert abs(fast.t_end - ref.t_end) < 1e-6
    assert _relative_error(fast.x[:-1], ref.x[:-1]) < 1e-8


def test_adaptive_matches_tight_reference(rng):
    plant = QuaternionModel(preset("stable"))
    x0 = near_hover_state(rng, plant.airframe)
    ref = simulate(plant, None, x0, (0.0, 1.0), saveat=21, solver="dopri8", rtol=1e-12, atol=1e-12)
    for solver in ("tsit5", "dopri5"):
        fast = simulate(plant, None, x0, (0.0, 1.0), saveat=21, backend="numba", solver=solver,
                        rtol=1e-10, atol=1e-10)  # fmt: skip
        assert fast.status == ref.status == "completed"
        assert _relative_error(fast.x, ref.x) < 1e-8, solver
