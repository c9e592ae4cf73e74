"""Controllers that fly the default trirotor: relaxed-hover LQR and stabilized output zeroing.

The trirotor's flights run on the compiled kernels (``backend="numba"``, held to the diffrax
reference simulator by tests/twins/test_fast.py), which serve every one of these laws from one
module; the quadrotor's flies on the reference simulator."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from tests.conftest import without_thrust
from trirotor import QuaternionModel, preset
from trirotor.analysis import find_relative_equilibrium
from trirotor.analysis.zero_dynamics import zero_dynamics
from trirotor.control import SetPoint, Switched
from trirotor.control.diagnostics import safety_report
from trirotor.control.relaxed_hover import (
    relaxed_hover,
    stabilized_output_zeroing,
    tilt_from_hover,
)
from trirotor.model.rotation import quaternion_from_euler
from trirotor.scenarios import load_scenario
from trirotor.simulation import simulate

DESIGNS = {"relaxed_hover": relaxed_hover, "stabilized_output_zeroing": stabilized_output_zeroing}
# The stabilized design alone takes about 15 s (its runs over 25 s in all): slow.
DESIGN_NAMES = [
    pytest.param(name, marks=pytest.mark.slow) if name == "stabilized_output_zeroing" else name
    for name in sorted(DESIGNS)
]


def perturbed_starts(eq, n=10, seed=0):
    """Tilts growing to 20 degrees about random horizontal axes, random yaw, offsets up to 1 m;
    the last start does not spin."""
    rng = np.random.default_rng(seed)
    starts = []
    for i in range(n):
        x = np.array(eq.quaternion_state)
        tilt = np.radians(20.0) * (i + 1) / n
        axis = rng.normal(size=2)
        axis /= np.linalg.norm(axis)
        eta = np.array([*eq.attitude, rng.uniform(-np.pi, np.pi)])
        eta[:2] += tilt * axis
        x[6:10] = np.asarray(quaternion_from_euler(jnp.asarray(eta)))
        offset = rng.normal(size=3)
        x[0:3] = offset * (1.0 if i == n - 2 else rng.uniform(0.2, 1.0)) / np.linalg.norm(offset)
        if i == n - 1:
            x[10:13] = 0.0
        starts.append(x)
    return np.stack(starts)


@pytest.mark.slow
def test_output_zeroing_alone_is_unstable_on_the_default_preset():
    """The analysis reports unstable zero dynamics at the upright spinning hover; the simulation
    of output zeroing alone then ends in an alpha-singular event (see also test_simulation)."""
    af = preset("paper")
    model = QuaternionModel(af)
    eq = find_relative_equilibrium(model)
    zd = zero_dynamics(model, eq)
    assert not zd.stable and zd.max_real_part > 1.0
    traj = load_scenario("h1-paper-airframe").run(backend="numba")
    assert traj.status == "alpha_singular" and "rotor" in traj.message
    report = safety_report(traj, af, eq)
    assert any("zero dynamics" in w for w in report.warnings)
    assert any("rotor speed margin" in w for w in report.warnings)


@pytest.mark.parametrize("name", DESIGN_NAMES)
def test_flies_the_default_preset_from_perturbed_starts(name):
    af = preset("paper")
    model = QuaternionModel(af)
    design = DESIGNS[name](model)
    assert design.stable and np.max(design.closed_loop_eigenvalues.real) < 0
    assert design.spin_needed
    eq = design.equilibrium
    starts = perturbed_starts(eq)
    runs = simulate(model, design.controller, starts, (0.0, 20.0), saveat=201, backend="numba")
    hover_speed = np.abs(eq.rotor_speeds).min()
    for run in runs:
        assert run.status == "completed"
        assert np.linalg.norm(run.position[-1]) < 0.01
        tilt = float(tilt_from_hover(jnp.asarray(run.x[-1]), eq))
        assert np.degrees(tilt) < 0.1
        assert np.abs(run.rotor_speeds).min() >= 0.5 * hover_speed
        np.testing.assert_allclose(run.body_rates[-1], eq.quaternion_state[10:13], atol=1e-3)
        report = safety_report(run, af, eq)
        assert report.min_rotor_margin >= 0.5 and report.min_thrust_margin > 0


@pytest.mark.slow
@pytest.mark.parametrize("name", DESIGN_NAMES)
@pytest.mark.parametrize("shaping", ["step", "minimum_jerk"])
def test_the_papers_move(name, shaping):
    af = preset("paper")
    model = QuaternionModel(af)
    ref = Switched(
        SetPoint([0, 0, 0]), SetPoint([20, 25, 30]), 50.0, shaping=shaping, duration=20.0
    )
    design = DESIGNS[name](model, ref)
    eq = design.equilibrium
    x0 = eq.quaternion_state
    run = simulate(model, design.controller, x0, (0.0, 100.0), saveat=1001, backend="numba")
    assert run.status == "completed"
    assert np.linalg.norm(run.position[-1] - [20, 25, 30]) < 0.01
    tilt = np.degrees(np.asarray(jax.vmap(lambda x: tilt_from_hover(x, eq))(jnp.asarray(run.x))))
    speeds = np.abs(run.rotor_speeds)
    print(
        f"{name} {shaping}: max tilt {tilt.max():.2f} deg, rotor speeds", speeds.min(), speeds.max()
    )
    assert tilt.max() < 30.0 and speeds.min() > 0.5 * np.abs(eq.rotor_speeds).min()


@pytest.mark.slow
def test_quadrotor_gets_an_ordinary_hover_lqr():
    af = preset("quadrotor")
    model = QuaternionModel(af)
    design = relaxed_hover(model)
    assert not design.spin_needed  # a true equilibrium exists: no spinning solution needed
    assert design.stable
    eq = design.equilibrium
    runs = simulate(model, design.controller, perturbed_starts(eq), (0.0, 20.0), saveat=201)
    for run in runs:
        assert run.status == "completed"
        assert np.linalg.norm(run.position[-1]) < 0.01
        assert np.degrees(float(tilt_from_hover(jnp.asarray(run.x[-1]), eq))) < 0.1
        assert np.abs(run.rotor_speeds).min() >= 0.5 * np.abs(eq.rotor_speeds).min()
    # the paper's move with the raw step
    ref = Switched(SetPoint([0, 0, 0]), SetPoint([20, 25, 30]), 50.0)
    move = relaxed_hover(model, ref)
    run = simulate(model, move.controller, eq.quaternion_state, (0.0, 100.0), saveat=1001)
    assert run.status == "completed" and np.linalg.norm(run.position[-1] - [20, 25, 30]) < 0.01
    assert np.abs(run.rotor_speeds).min() >= 0.5 * np.abs(eq.rotor_speeds).min()
    with pytest.raises(ValueError, match="3 outputs for 4 inputs"):
        stabilized_output_zeroing(model)


def test_unstabilizable_hover_is_reported():
    """A free body (no thrust, no gravity) hovers anywhere, but its position cannot be steered."""
    free = dataclasses.replace(without_thrust(preset("paper")), gravity=jnp.asarray(0.0))
    with pytest.raises(
        ValueError, match="not stabilizable about the spinning hover: uncontrollable modes"
    ):
        relaxed_hover(QuaternionModel(free))
