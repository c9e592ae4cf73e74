"""What flight remains after rotor failures (analysis/failure.py), checked against hand physics:
force and yaw balances, symmetry, Mueller and D'Andrea's spin axis, Du et al.'s hexarotor."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
from typer.testing import CliRunner

from tests.helpers import SUPERVISOR_KERNELS
from trirotor import EulerModel, QuaternionModel, preset
from trirotor.analysis.failure import FailureError, analyze_failure
from trirotor.cli import app
from trirotor.model.rotation import quaternion_from_euler, rotation_matrix_from_quaternion
from trirotor.simulation import simulate

ROOT = Path(__file__).resolve().parents[2]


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


@pytest.fixture(scope="module")
def hex_one():
    """Hexarotor, rotor 1 stopped (the analysis also stops rotor 4, at zero thrust at rest)."""
    return analyze_failure(EulerModel(preset("hexarotor")), [1])


@pytest.mark.slow
def test_hexarotor_one_rotor_lost(hex_one):
    """Alternating handedness (PNPNPN): with rotor 1 stopped a non-spinning hover remains only at
    zero margin, rotor 4 (opposite) at zero thrust, as Du et al. 2015 find for this layout; a
    spinning family (dimension 2) keeps a margin, whose best member is the max-min LP by hand:
    F_2 = F_6 = 2t - F_1, F_3 = F_4 = F_5 = t with 7t = m g + F_1. Stopping rotor 4 as well
    leaves a non-spinning hover with margin, each remaining rotor carrying m g / 4 (rotors 1 and
    4 stopped at rest push nothing), and that is what the recovery flies: no spin."""
    af = preset("hexarotor")
    a = hex_one
    rest, spin = a.equilibrium, a.relaxed_hover
    assert rest.exists and rest.zero_margin and rest.thrusts[3] < 1e-6 * rest.weight
    assert "non-spinning hover exists only at zero margin (rotor(s) [4]" in a.summary
    assert spin.exists and a.flown is spin and spin.family_dimension == 2 and a.stabilizable
    mg = float(af.mass * af.gravity)
    t = (mg + spin.thrusts[0]) / 7
    np.testing.assert_allclose(spin.thrust_margin, t / mg, rtol=1e-6)
    assert spin_is_along_gravity(spin) < 1e-12
    r = a.restored
    assert r is not None and r.failed == (1, 4) and r.flown is r.equilibrium and r.stabilizable
    np.testing.assert_allclose(r.equilibrium.thrusts[[1, 2, 4, 5]], mg / 4, rtol=1e-6)
    np.testing.assert_allclose(r.equilibrium.thrusts[[0, 3]], 0.0, atol=1e-12 * mg)
    assert a.recovery is r and "the recovery stops rotor(s) [4], without spin" in a.summary
    assert a.to_dict()["recovery"] == {"stopped": [1, 4], "yaw_rate": 0.0}


@pytest.fixture(scope="module")
def quad():
    return QuaternionModel(preset("quadrotor"))


@pytest.fixture(scope="module")
def hover_lqr(quad):
    """The intact quadrotor's hover LQR (the nominal law)."""
    from trirotor.control.relaxed_hover import relaxed_hover

    return relaxed_hover(quad)


@pytest.fixture(scope="module")
def recovery_one(quad, quad_one):
    """The scheduled recovery for rotor 1 stopped (rotor 3 stopped on purpose)."""
    from trirotor.control.recovery import recovery_hover

    return recovery_hover(quad, [1], analysis=quad_one)


@pytest.mark.slow  # the recovery design (recovery_one, ~15 s), and every test using it
def test_recovery_design_stops_rotor_3_and_is_stable(quad_one, recovery_one):
    """Every frozen LQR of the table is stable; stopped rotors get no gain and no torque; the
    top node (spin psi_dot*, stopped rotors at rest) is the analysis' hover, found by another
    solver (SLSQP there, Gauss-Newton here); rotor 3 is braked to rotor 1's speed."""
    rec = recovery_one
    assert rec.stopped == (1, 3) and rec.stable and rec.hover is quad_one.restored.relaxed_hover
    c = rec.controller
    K, u_star = np.asarray(c.K), np.asarray(c.u_star)
    assert np.all(K[:, :, [0, 2]] == 0) and np.all(u_star[..., [0, 2]] == 0)
    assert np.all(u_star[..., [1, 3]] != 0)
    eq = rec.hover.equilibrium
    assert float(c.rates[-1]) == eq.yaw_rate and float(c.speeds[0]) == 0.0
    np.testing.assert_allclose(np.asarray(c.r_star)[-1, 0], eq.reduced_state, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(u_star[-1, 0], eq.torques, rtol=1e-7, atol=1e-15)
    J_p = float(preset("quadrotor").rotors[2].spin_inertia)
    expected = np.zeros((4, 4))
    expected[2, 2], expected[2, 0] = J_p / 0.02, -J_p / 0.02
    np.testing.assert_allclose(np.asarray(c.brake), expected, rtol=1e-12)


@pytest.mark.slow  # the recovery design (recovery_one, ~15 s)
def test_frozen_hovers_balance_by_hand(recovery_one):
    """Each frozen hover (spin rho, stopped rotors at absolute speed sigma) by hand: level, the
    stopped rotors push k (sigma - rho)|sigma - rho| each, the working pair carries the rest
    equally; yaw momentum H_z = J_z rho + J_p sum s changes by the drags only, so with the
    working rotors' relative speed held (J_z + 2 J_p) rho_dot = -d_r rho - D_p (s_2 + s_4) and
    tau_w = J_p rho_dot + D_p s_w."""
    af = preset("quadrotor")
    c = recovery_one.controller
    r, u = np.asarray(c.r_star), np.asarray(c.u_star)
    rho, sigma = np.meshgrid(np.asarray(c.rates), np.asarray(c.speeds), indexing="ij")
    k, J_p, D_p = (
        float(getattr(af.rotors[0], f)) for f in ("thrust_coefficient", "spin_inertia", "drag")
    )
    d_r, J_z, mg = float(af.body_drag[2, 2]), float(af.inertia[2, 2]), float(af.mass * af.gravity)
    np.testing.assert_allclose(r[..., 0:10], 0.0, atol=1e-12)
    np.testing.assert_array_equal(r[..., 10], rho)
    Omega = r[..., 11:]
    pair = (2,)  # the two stopped and the two working rotors
    np.testing.assert_allclose(
        Omega[..., [0, 2]], np.tile((sigma - rho)[..., None], pair), rtol=1e-12
    )
    F_stopped = k * (sigma - rho) * np.abs(sigma - rho)
    F_working = -k * Omega[..., [1, 3]] * np.abs(Omega[..., [1, 3]])  # handedness -1
    np.testing.assert_allclose(
        F_working, np.tile(((mg - 2 * F_stopped) / 2)[..., None], pair), rtol=1e-9
    )
    s_w = Omega[..., [1, 3]] + rho[..., None]
    rho_dot = (-d_r * rho - D_p * s_w.sum(axis=-1)) / (J_z + 2 * J_p)
    np.testing.assert_allclose(u[..., [1, 3]], J_p * rho_dot[..., None] + D_p * s_w, rtol=1e-7)


@pytest.mark.slow  # the recovery design (recovery_one, ~15 s)
def test_scheduled_gains_stabilize_between_the_nodes(quad, recovery_one):
    """The interpolated gain K(p) stabilizes the frozen linearization at points the table does
    not hold: the geometric means of neighbouring spins, the midpoints of neighbouring speeds.
    (Past the table's ends, where the law clips p, it does not everywhere: docs/failure.md.)"""
    from trirotor.control.recovery import frozen_hovers

    rec, c = recovery_one, recovery_one.controller
    rates, speeds = np.asarray(c.rates), np.asarray(c.speeds)
    between_rates = np.sqrt(rates[:-1] * rates[1:])
    between_speeds = (speeds[:-1] + speeds[1:]) / 2
    f = frozen_hovers(quad, rec.stopped, rec.hover.equilibrium, between_rates, between_speeds)
    states, working = np.array(rec.feedback_states), np.array([1, 3])
    worst = -np.inf
    for i, rho in enumerate(between_rates):
        for j, sigma in enumerate(between_speeds):
            K = np.asarray(c.schedule(jnp, rho, sigma)[0])[np.ix_(working, states)]
            A = f.A[i, j][np.ix_(states, states)]
            B = f.B[i, j][np.ix_(states, working)]
            worst = max(worst, np.linalg.eigvals(A - B @ K).real.max())
    assert worst < 0


@pytest.mark.slow  # the recovery design (recovery_one, ~15 s)
def test_fault_and_supervisor_laws(hover_lqr, recovery_one):
    """Nominal before t_f; rotor 1's torque zero (stopped) or held (stuck) from t_f; the
    recovery law from t_f + d; both times are jumps the steps land on."""
    from trirotor.control.faults import Faulted, Supervisor, stopped_motors

    nominal = hover_lqr.controller
    recovery = recovery_one.controller
    sup = Supervisor(
        reference=nominal.reference, nominal=nominal, recovery=recovery, switch_time=0.55
    )
    stopped = Faulted(sup, stopped_motors(4, [1], 0.5))
    stuck = Faulted(sup, stopped_motors(4, [1], 0.5, held=[1e-4, 0, 0, 0]))
    x = jnp.asarray(hover_lqr.equilibrium.quaternion_state).at[0].set(0.1)
    before, nom, rec = stopped(0.49, x), nominal(0.52, x), recovery(0.6, x)
    np.testing.assert_array_equal(before, nominal(0.49, x))
    np.testing.assert_array_equal(stopped(0.52, x), nom.at[0].set(0.0))
    np.testing.assert_array_equal(stuck(0.52, x), nom.at[0].set(1e-4))
    np.testing.assert_array_equal(stopped(0.6, x), rec.at[0].set(0.0))
    assert rec[0] == 0 and rec[2] == 0 and before[0] != 0
    assert {0.5, 0.55} <= set(stopped.jump_times())
    with pytest.raises(FailureError, match=r"valid rotors are 1\.\.4"):
        stopped_motors(4, [5], 0.5)


@pytest.mark.slow  # the recovery design (recovery_one, ~15 s)
def test_recovery_law_holds_the_spinning_hover_near_it(quad, recovery_one):
    """From the two-rotor spinning hover displaced by 0.1 m and tilted by 0.05 rad, the recovery
    law on the full nonlinear model keeps the spin and holds position; rotors 2 and 4 never
    reverse."""
    q, rec = quad, recovery_one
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
def test_trirotor_one_rotor_lost_keeps_no_hover(tmp_path):
    """The paper's trirotor with rotor 1 stopped has 2 inputs: no hover remains, at rest or
    spinning, and the verdict says no equilibrium exists; the scenario trirotor-rotor-failure
    says so in one line, exit 2, and writes nothing."""
    a = analyze_failure(EulerModel(preset("paper")), [1])
    assert not a.equilibrium.solves and not a.relaxed_hover.solves
    assert a.equilibrium.equilibrium.residual > 0.1 and a.flown is None and a.restored is None
    assert a.summary == "no hover remains, at rest or spinning"
    assert a.verdict.verdict == "not LAS: no equilibrium exists" and a.verdict.n_inputs == 2
    args = ["simulate", "trirotor-rotor-failure", "--out", str(tmp_path)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2 and list(tmp_path.iterdir()) == []
    assert (
        result.stderr == f"error: fault.rotors: failed [1]: no hover to recover to: {a.summary}\n"
    )


@pytest.fixture(scope="module")
def example():
    """examples/rotor_failure_recovery.py as a module (its flights and acceptance metric)."""
    name = "rotor_failure_recovery"
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def flights(example, quad, quad_one, hover_lqr, recovery_one):
    """The example's module, the nominal hover LQR and the recoveries for rotor 1 and 1, 3."""
    from trirotor.control.recovery import recovery_hover

    pair = recovery_hover(quad, [1, 3], analysis=quad_one.restored)
    return example, hover_lqr, {(1,): recovery_one, (1, 3): pair}


@pytest.mark.slow  # the recovery design (recovery_one, ~15 s)
@pytest.mark.xdist_group(SUPERVISOR_KERNELS)
@pytest.mark.parametrize("failed", [(1,), (1, 3)])
def test_recovery_from_the_nominal_hover(quad, flights, failed):
    """Issue 15's acceptance run: hovering, rotors ``failed`` stop at t_f = 1 s and the supervisor
    switches 50 ms later; the position is held within 0.5 m from t_f + 5 s to t_f + 8 s, the
    working rotors never reverse, and the spin builds as the drags allow: the first-order law
    (J_z + 2 J_p) rho_dot = 2 D_p |Omega_w| - (d_r + 2 D_p) rho gives psi_dot* (1 - e^(-t/T))."""
    example, nominal, designs = flights
    rec = designs[failed]
    assert rec.analysis.failed == failed and rec.stopped == (1, 3)
    case = example.Case(t_f=1.0, delay=0.05, attitude=np.array([1.0, 0.0, 0.0, 0.0]))
    (outcome,), (run,) = example.fly(quad, nominal, rec, [case])
    assert outcome.recovered, outcome
    assert outcome.hold_error < 0.5 and outcome.least_thrust > 0
    af = preset("quadrotor")
    J_p, D_p = float(af.rotors[0].spin_inertia), float(af.rotors[0].drag)
    T = (float(af.inertia[2, 2]) + 2 * J_p) / (float(af.body_drag[2, 2]) + 2 * D_p)
    t, x, u = np.asarray(run.t), np.asarray(run.x), np.asarray(run.u)
    expected = rec.hover.equilibrium.yaw_rate * (1 - np.exp(-(t[-1] - case.t_f) / T))
    np.testing.assert_allclose(x[-1, 12], expected, rtol=0.1)
    late = t > case.t_f + case.delay + 0.5
    np.testing.assert_allclose(x[late, 15], x[late, 13], atol=1.0)  # rotor 3 at rotor 1's speed
    assert np.abs(u[late, 2]).max() < 1e-3 * np.abs(nominal.equilibrium.torques).max()


@pytest.mark.slow
def test_recovery_then_moves_to_a_new_position(quad, hover_lqr, recovery_one):
    """ "Then holds or moves to a position": rotor 1 stops at t_f = 1 s, the supervisor switches
    50 ms later, and once the recovery has settled (it holds from t_f + 5 s in the acceptance
    runs; at t_f + 6 s the spin is ~170 rad/s, the frozen loops' slowest mode faster than
    -0.23 1/s) the reference moves 2 m along x by a minimum-jerk blend over 4 s (peak
    0.94 m/s, inside the recovery's velocity limits); 8 s after the blend, about two time
    constants of that mode (the error peaks near 0.5 m some 3 s after the blend as it
    overshoots, then decays), the vehicle is within 0.5 m of the new target, having held the
    old one within 0.5 m before the move, and rotors 2 and 4 never reverse."""
    from trirotor.control.faults import Faulted, Supervisor, stopped_motors
    from trirotor.control.references import SetPoint, Switched

    t_f, delay, t_move, blend, t_end = 1.0, 0.05, 7.0, 4.0, 19.0
    target = np.array([2.0, 0.0, 0.0])
    reference = Switched(
        SetPoint([0.0, 0.0, 0.0]), SetPoint(target), t_move, shaping="minimum_jerk", duration=blend
    )
    law = Faulted(
        Supervisor(
            reference=reference,
            nominal=hover_lqr.controller,
            recovery=recovery_one.controller,
            switch_time=t_f + delay,
        ),
        stopped_motors(4, [1], t_f),
    )
    x0 = hover_lqr.equilibrium.quaternion_state
    run = simulate(quad, law, x0, (0.0, t_end), saveat=round(t_end * 20) + 1, rotor_margin=1e-12)
    assert run.status == "completed", run.message
    t, x = np.asarray(run.t), np.asarray(run.x)
    before = (t >= t_f + 5.0) & (t < t_move)
    assert np.linalg.norm(x[before, 0:3], axis=1).max() < 0.5
    error = np.linalg.norm(x[-1, 0:3] - target)
    print(f"final error {error:.3f} m")
    assert error < 0.5
    h = np.asarray(quad.airframe.handedness)
    assert (h[[1, 3]] * x[:, [14, 16]]).min() > 0


@pytest.mark.slow
@pytest.mark.xdist_group(SUPERVISOR_KERNELS)
@pytest.mark.parametrize("failed", [(1,), (1, 3)])
def test_recovery_monte_carlo(quad, flights, failed):
    """Issue 15's Monte Carlo, as the example runs it (seed 0): 100 runs, t_f in [1, 2] s, delay
    in [0, 100] ms, attitude up to 5 deg off, for rotor 1 and for the opposing pair 1, 3; at
    least 95 % recover."""
    example, nominal, designs = flights
    outcomes, _ = example.fly(quad, nominal, designs[failed], example.draw_cases(100, seed=0))
    recovered = sum(o.recovered for o in outcomes)
    worst = max(o.hold_error for o in outcomes)
    print(f"recovered {recovered}/100, worst hold error {worst:.3f} m")
    assert recovered >= 95, [o for o in outcomes if not o.recovered]


@pytest.mark.slow
def test_quadrotor_rotor_failure_scenario_through_the_cli(tmp_path, quad_one):
    """``trirotor simulate quadrotor-rotor-failure`` (3 s of its 9): rotor 1's motor gives no
    torque from t_f = 1 s, rotor 3 is braked to rotor 1's speed once the supervisor switches
    (t_f + 50 ms), the position stays within 0.5 m, rotors 2 and 4 keep pushing, and the spin
    builds as the drags allow (first-order law, as in the acceptance run); ``trirotor view``
    draws the run."""
    from trirotor.trajectory import Trajectory

    runner = CliRunner()
    args = ["simulate", "quadrotor-rotor-failure", "--out", str(tmp_path), "--set", "duration=3"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    path = tmp_path / "quadrotor-rotor-failure.nc"
    run = Trajectory.load(path)
    assert run.status == "completed", run.message
    assert run.settings["fault"] == {"kind": "stopped", "rotors": [1], "time": 1.0}
    t, x, u = np.asarray(run.t), np.asarray(run.x), np.asarray(run.u)
    assert np.all(u[t >= 1.0, 0] == 0) and np.all(u[t < 1.0, 0] != 0)
    late = t > 1.55
    np.testing.assert_allclose(x[late, 15], x[late, 13], atol=1.0)
    assert np.linalg.norm(x[:, 0:3], axis=1).max() < 0.5
    af = preset("quadrotor")
    assert (np.asarray(af.handedness)[[1, 3]] * x[:, [14, 16]]).min() > 0
    J_p, D_p = float(af.rotors[0].spin_inertia), float(af.rotors[0].drag)
    T = (float(af.inertia[2, 2]) + 2 * J_p) / (float(af.body_drag[2, 2]) + 2 * D_p)
    spin = quad_one.restored.relaxed_hover.equilibrium.yaw_rate
    np.testing.assert_allclose(x[-1, 12], spin * (1 - np.exp(-(t[-1] - 1.0) / T)), rtol=0.1)
    page = tmp_path / "view.html"
    result = runner.invoke(app, ["view", str(path), "--out", str(page)])
    assert result.exit_code == 0 and page.stat().st_size > 0, result.output


@pytest.mark.slow
def test_hexarotor_recovers_without_spin(example, hex_one):
    """The hexarotor hovering on its nominal LQR, rotor 1 stopped at t_f = 1 s, the supervisor
    switching 50 ms later to the recovery at rest on rotors 2, 3, 5, 6 (rotor 4 stopped on
    purpose, braked to rotor 1's lift-side speed h_4 s_4 = h_1 s_1): a one-node schedule whose
    slowest closed-loop mode is the yaw drag decay of the body and the working rotors turning
    together, (J_z + 4 J_p) psi_ddot = -(d_r + 4 D_p) psi_dot, which no torque of those four can
    move; position held within 0.5 m from t_f + 5 s, no spin, working thrusts non-negative."""
    from trirotor.control.recovery import recovery_hover
    from trirotor.control.relaxed_hover import relaxed_hover

    af = preset("hexarotor")
    q = QuaternionModel(af)
    rec = recovery_hover(q, [1], analysis=hex_one)
    assert rec.stopped == (1, 4) and rec.hover is hex_one.restored.equilibrium and rec.stable
    c = rec.controller
    assert np.asarray(c.rates).tolist() == [0.0] and np.all(np.asarray(c.u_star)[..., [0, 3]] == 0)
    J_p, D_p = float(af.rotors[0].spin_inertia), float(af.rotors[0].drag)
    slowest = -(float(af.body_drag[2, 2]) + 4 * D_p) / (float(af.inertia[2, 2]) + 4 * J_p)
    np.testing.assert_allclose(rec.closed_loop_eigenvalues.real.max(), slowest, rtol=1e-6)
    expected = np.zeros(6)
    expected[0], expected[3] = J_p / 0.02, J_p / 0.02  # h_4 h_1 = -1
    np.testing.assert_allclose(np.asarray(c.brake)[3], expected, rtol=1e-12)
    case = example.Case(t_f=1.0, delay=0.05, attitude=np.array([1.0, 0.0, 0.0, 0.0]))
    # on JAX: no other test compiles the hexarotor supervisor's kernel module
    (outcome,), (run,) = example.fly(q, relaxed_hover(q), rec, [case], backend="jax")
    assert outcome.recovered, outcome
    assert outcome.hold_error < 0.5 and outcome.least_thrust >= 0
    t, x, u = np.asarray(run.t), np.asarray(run.x), np.asarray(run.u)
    assert np.abs(x[:, 12]).max() < 0.1  # rad/s; the spinning alternative turns at 48 rad/s
    late = t > case.t_f + case.delay + 0.5
    np.testing.assert_allclose(-x[late, 16], x[late, 13], atol=1.0)  # rotor 4 mirrors rotor 1
    assert np.abs(u[late, 3]).max() < 1e-3 * np.abs(rec.hover.equilibrium.torques).max()
