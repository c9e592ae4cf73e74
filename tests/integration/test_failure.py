"""What flight remains after rotor failures (analysis/failure.py), checked against hand physics:
force and yaw balances, symmetry, Mueller and D'Andrea's spin axis, Du et al.'s hexarotor."""

from __future__ import annotations

import json

import jax.numpy as jnp
import numpy as np
import pytest
from typer.testing import CliRunner

from trirotor import EulerModel, QuaternionModel, preset
from trirotor.analysis.failure import FailureError, analyze_failure
from trirotor.cli import app
from trirotor.model.rotation import quaternion_from_euler, rotation_matrix_from_quaternion
from trirotor.simulation import simulate


@pytest.fixture(scope="module")
def quad_one():
    """Quadrotor, rotor 1 stopped (the analysis also stops rotor 3 where it must)."""
    return analyze_failure(EulerModel(preset("quadrotor")), [1])


def spin_is_along_gravity(hover) -> float:
    """|omega x R^T e_z| / |omega| from the state itself."""
    x = hover.equilibrium.quaternion_state
    R = np.asarray(rotation_matrix_from_quaternion(x[6:10]))
    omega = x[10:13]
    return float(np.linalg.norm(np.cross(omega, R.T @ [0.0, 0.0, 1.0])) / np.linalg.norm(omega))


def test_quadrotor_one_rotor_lost_needs_the_opposite_rotor_reversed(quad_one):
    """Thrust along body z only: a fixed-position hover has body z vertical, and the moment
    balance about the 2-4 diagonal forces F_3 = F_1, the failed rotor's windmilling thrust
    (negative): no hover with rotors not reversing, none at rest (yaw cannot balance)."""
    a = quad_one
    assert not a.equilibrium.solves and not a.relaxed_hover.exists
    h = a.relaxed_hover
    assert h.solves and h.thrusts[2] < 0
    np.testing.assert_allclose(h.thrusts[2], h.thrusts[0], rtol=1e-9)
    np.testing.assert_allclose(h.thrusts[1], h.thrusts[3], rtol=1e-9)
    assert a.verdict.verdict.startswith("not LAS")
    assert "rotor(s) [3] reversed" in a.summary and "restores margin" in a.summary


def test_stopping_the_opposite_rotor_restores_margin_spinning(quad_one):
    """Mueller and D'Andrea's two-propeller solution: rotors 1 and 3 off, spin on 2 and 4."""
    r = quad_one.restored
    assert r is not None and r.failed == (1, 3)
    h = r.flown
    assert h is r.relaxed_hover and h.thrust_margin > 0.5 and r.stabilizable
    af = preset("quadrotor")
    x = h.equilibrium.quaternion_state
    Omega, rate = x[13:], h.equilibrium.yaw_rate
    # vertical force balance (all axes along body z, body z vertical)
    np.testing.assert_allclose(h.thrusts.sum(), float(af.mass * af.gravity), rtol=1e-9)
    # yaw balance with absolute rotor drag: d_r r + D_p sum (Omega_i + r) = 0
    D_p, d_r = float(af.rotors[0].drag), float(af.body_drag[2, 2])
    np.testing.assert_allclose(rate, -D_p * Omega.sum() / (d_r + 4 * D_p), rtol=1e-9)
    # the stopped rotors rest in inertial space (zero torque, absolute drag) and push down
    np.testing.assert_allclose(Omega[[0, 2]], -rate, rtol=1e-9)
    assert np.all(
        np.abs(h.equilibrium.torques[[0, 2]]) < 1e-12 * np.abs(h.equilibrium.torques).max()
    )
    assert spin_is_along_gravity(h) < 1e-12


def test_cli_failed_json(quad_one):
    result = CliRunner().invoke(app, ["analyze", "quadrotor", "--failed", "1,3", "--json"])
    assert result.exit_code == 0, result.output
    (data,) = json.loads(result.output)
    assert data["failed"] == [1, 3] and data["working"] == [2, 4] and data["stabilizable"]
    hover = data["relaxed_hover"]
    assert hover["exists"] and hover["thrust_margin"] > 0.5
    np.testing.assert_allclose(
        hover["yaw_rate"], quad_one.restored.relaxed_hover.equilibrium.yaw_rate
    )
    np.testing.assert_allclose(hover["spin_axis_body"], [0, 0, 1], atol=1e-12)


@pytest.mark.slow
def test_hexarotor_one_rotor_lost():
    """Alternating handedness (PNPNPN): with rotor 1 stopped a non-spinning hover remains only at
    zero margin, rotor 4 (opposite) at zero thrust, as Du et al. 2015 find for this layout; a
    spinning family (dimension 2) keeps a margin, whose best member is the max-min LP by hand:
    F_2 = F_6 = 2t - F_1, F_3 = F_4 = F_5 = t with 7t = m g + F_1."""
    af = preset("hexarotor")
    a = analyze_failure(EulerModel(af), [1])
    rest, spin = a.equilibrium, a.relaxed_hover
    assert rest.exists and rest.zero_margin and rest.thrusts[3] < 1e-6 * rest.weight
    assert "non-spinning hover exists only at zero margin (rotor(s) [4]" in a.summary
    assert spin.exists and a.flown is spin and spin.family_dimension == 2 and a.stabilizable
    mg = float(af.mass * af.gravity)
    t = (mg + spin.thrusts[0]) / 7
    np.testing.assert_allclose(spin.thrust_margin, t / mg, rtol=1e-6)
    assert spin_is_along_gravity(spin) < 1e-12


def test_recovery_design_stops_rotor_3_and_is_stable(quad_one):
    from trirotor.control.recovery import recovery_hover

    rec = recovery_hover(QuaternionModel(preset("quadrotor")), [1], analysis=quad_one)
    assert rec.stopped == (1, 3) and rec.stable and rec.hover is quad_one.restored.relaxed_hover
    K, u_star = np.asarray(rec.controller.K), np.asarray(rec.controller.u_star)
    assert np.all(K[[0, 2]] == 0) and np.all(u_star[[0, 2]] == 0) and np.all(u_star[[1, 3]] != 0)


def test_fault_and_supervisor_laws(quad_one):
    """Nominal before t_f; rotor 1's torque zero (stopped) or held (stuck) from t_f; the
    recovery law from t_f + d; both times are jumps the steps land on."""
    from trirotor.control.recovery import Faulted, Supervisor, recovery_hover, stopped_motors
    from trirotor.control.relaxed_hover import relaxed_hover

    q = QuaternionModel(preset("quadrotor"))
    nominal = relaxed_hover(q).controller
    recovery = recovery_hover(q, [1], analysis=quad_one).controller
    sup = Supervisor(
        reference=nominal.reference, nominal=nominal, recovery=recovery, switch_time=0.55
    )
    stopped = Faulted(sup, stopped_motors(4, [1], 0.5))
    stuck = Faulted(sup, stopped_motors(4, [1], 0.5, held=[1e-4, 0, 0, 0]))
    x = jnp.asarray(relaxed_hover(q).equilibrium.quaternion_state).at[0].set(0.1)
    before, nom, rec = stopped(0.49, x), nominal(0.52, x), recovery(0.6, x)
    np.testing.assert_array_equal(before, nominal(0.49, x))
    np.testing.assert_array_equal(stopped(0.52, x), nom.at[0].set(0.0))
    np.testing.assert_array_equal(stuck(0.52, x), nom.at[0].set(1e-4))
    np.testing.assert_array_equal(stopped(0.6, x), rec.at[0].set(0.0))
    assert rec[0] == 0 and rec[2] == 0 and before[0] != 0
    assert {0.5, 0.55} <= set(stopped.jump_times())
    with pytest.raises(FailureError, match=r"valid rotors are 1\.\.4"):
        stopped_motors(4, [5], 0.5)


def test_recovery_law_holds_the_spinning_hover_near_it(quad_one):
    """From the two-rotor spinning hover displaced by 0.1 m and tilted by 0.05 rad, the recovery
    law on the full nonlinear model keeps the spin and holds position; rotors 2 and 4 never
    reverse. (From the nominal hover, the transition is not solved: docs/failure.md.)"""
    from trirotor.control.recovery import recovery_hover

    q = QuaternionModel(preset("quadrotor"))
    rec = recovery_hover(q, [1], analysis=quad_one)
    eq = rec.hover.equilibrium
    x0 = np.array(eq.quaternion_state)
    x0[6:10] = quaternion_from_euler(jnp.array([0.05, 0.0, 0.0]))
    x0[0] = 0.1
    run = simulate(q, rec.controller, x0, (0.0, 5.0), saveat=251, rotor_margin=1e-12)
    assert run.status == "completed", run.message
    x = np.asarray(run.x)
    assert np.linalg.norm(x[:, 0:3], axis=1).max() < 1.0
    h = np.asarray(q.airframe.handedness)
    assert (h[[1, 3]] * x[:, [14, 16]]).min() > 0.5 * np.abs(eq.rotor_speeds[1])
    omega_world = np.linalg.norm(x[-1, 10:13])
    np.testing.assert_allclose(omega_world, abs(eq.yaw_rate), rtol=1e-2)


@pytest.mark.slow
def test_trirotor_one_rotor_lost_keeps_no_hover():
    """The paper's trirotor with rotor 1 stopped has 2 inputs: no hover remains, at rest or
    spinning, and the verdict says no equilibrium exists."""
    a = analyze_failure(EulerModel(preset("paper")), [1])
    assert not a.equilibrium.solves and not a.relaxed_hover.solves
    assert a.equilibrium.equilibrium.residual > 0.1 and a.flown is None and a.restored is None
    assert a.summary == "no hover remains, at rest or spinning"
    assert a.verdict.verdict == "not LAS: no equilibrium exists" and a.verdict.n_inputs == 2
