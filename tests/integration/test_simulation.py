"""Output zeroing in closed loop: linear error dynamics, events, batches, NetCDF, scenarios.

The flights (events, targets, tracking) run on the compiled kernels (``backend="numba"``),
which tests/twins/test_fast.py holds to the diffrax reference simulator run for run: one
machine-code module serves them all, where each diffrax loop is an XLA compilation of its own
(about 12 s). The reference simulator's own batches, ensembles and statuses run on it."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from typer.testing import CliRunner

from trirotor import QuaternionModel, preset
from trirotor.analysis import find_relative_equilibrium
from trirotor.cli import app
from trirotor.control import Circle, PositionOutput, SetPoint, Spiral, Switched, output_zeroing
from trirotor.model.rotation import quaternion_from_euler
from trirotor.scenarios import ScenarioError, list_scenarios, load_scenario
from trirotor.simulation import simulate
from trirotor.trajectory import Trajectory

UPRIGHT = np.array([np.pi / 4, -np.arctan(1 / np.sqrt(2)), 0.0])


@pytest.fixture(scope="module")
def stable():
    af = preset("stable")
    model = QuaternionModel(af)
    eq = find_relative_equilibrium(model)
    return af, model, np.asarray(eq.quaternion_state)


@pytest.fixture(scope="module")
def paper():
    af = preset("paper")
    model = QuaternionModel(af)
    eq = find_relative_equilibrium(model)
    return af, model, np.asarray(eq.quaternion_state)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["setpoint", "spiral"])
def test_output_error_follows_the_designed_linear_dynamics(kind, stable):
    """sigma(t) = expm((A - B K) t) sigma(0) while alpha is regular."""
    _, model, hover = stable
    ref = (
        SetPoint([0.0, 0.0, 0.0]) if kind == "setpoint" else Spiral([0.0, 0.0, 0.0], frequency=0.3)
    )
    x0 = hover.copy()
    x0[0:3] = [0.3, -0.2, 0.1]
    ctrl = output_zeroing(model, PositionOutput(ref), jnp.asarray(x0))
    traj = simulate(
        model, ctrl, x0, (0.0, 5.0), saveat=26, solver="dopri5", rtol=1e-11, atol=1e-12,
        backend="numba",
    )  # fmt: skip
    assert traj.status == "completed"
    # One compiled call: an eager vmap would dispatch (and compile) each primitive of the nested
    # jvps one at a time, about 10 s against 1.5 s.
    sigma = np.asarray(jax.jit(jax.vmap(ctrl.sigma))(jnp.asarray(traj.t), jnp.asarray(traj.x)))
    Acl = ctrl.closed_loop_matrix
    predicted = np.stack([scipy.linalg.expm(Acl * t) @ sigma[0] for t in traj.t])
    assert np.abs(sigma[0]).max() > 0.1
    np.testing.assert_allclose(sigma, predicted, rtol=0, atol=1e-6)


def test_unstable_zero_dynamics_end_in_an_alpha_singular_event(paper):
    """The default preset: output zeroing alone loses a rotor within seconds (analysis: the zero
    dynamics have eigenvalues +1.8 +- 34.8j)."""
    _, model, hover = paper
    x0 = hover.copy()
    x0[0] = 0.2
    ctrl = output_zeroing(model, PositionOutput(SetPoint([0.0, 0.0, 0.0])), jnp.asarray(x0))
    traj = simulate(model, ctrl, x0, (0.0, 20.0), backend="numba")
    assert traj.status == "alpha_singular"
    assert 1.0 < traj.t_end < 10.0
    rotor = int(np.argmin(np.abs(traj.rotor_speeds[-1])))
    assert (
        f"rotor {rotor + 1} speed fell" in traj.message
        and f"t = {traj.t_end:.4f} s" in traj.message
    )
    assert np.abs(traj.rotor_speeds[-1, rotor]) < 0.01 * 1942.17 + 1e-9
    assert np.all(np.isfinite(traj.x)) and np.all(np.isfinite(traj.u))


class _NaNAfter:
    """A controller that returns NaN torques after t = 0.05 s."""

    def __init__(self, u):
        self.u = jnp.asarray(u)

    def __call__(self, t, x):
        return jnp.where(t > 0.05, jnp.nan, 1.0) * self.u


@pytest.mark.slow
def test_non_finite_divergence_and_step_limit_events(paper):
    af, model, hover = paper
    u = np.full(3, float(af.rotor_drags[0]) * 1942.17)
    nan = simulate(model, _NaNAfter(u), hover, (0.0, 1.0), solver="rk4", dt=1e-3)
    assert nan.status == "non_finite" and "non-finite" in nan.message
    assert nan.t_end <= 0.06 and np.all(np.isfinite(nan.x))
    spin_up = simulate(model, lambda t, x: jnp.full(3, 0.05), hover, (0.0, 5.0))
    assert spin_up.status == "divergence" and spin_up.t_end < 5.0
    short = simulate(model, lambda t, x: jnp.asarray(u), hover, (0.0, 5.0), max_steps=5)
    assert short.status == "max_steps" and short.t_end < 5.0
    with pytest.raises(ValueError, match="dt: the fixed-step 'rk4' solver needs"):
        simulate(model, None, hover, (0.0, 1.0), solver="rk4")
    with pytest.raises(ValueError, match=r"x0: expected shape \(16,\)"):
        simulate(model, None, hover[:15], (0.0, 1.0))
    with pytest.raises(ValueError, match="t_span: need t1 > t0"):
        simulate(model, None, hover, (1.0, 1.0))


@pytest.mark.slow
def test_batch_equals_single_runs(stable):
    _, model, hover = stable
    starts = []
    for d in ((0, 0, 0), (10, -5, 0), (-8, 12, 30)):
        x = hover.copy()
        x[6:10] = np.asarray(quaternion_from_euler(jnp.asarray(UPRIGHT + np.radians(d))))
        starts.append(x)
    ctrl = output_zeroing(model, PositionOutput(SetPoint([0.5, 0.0, 0.0])), jnp.asarray(hover))
    batch = simulate(model, ctrl, np.stack(starts), (0.0, 3.0), saveat=31)
    for x0, b in zip(starts, batch, strict=True):
        single = simulate(model, ctrl, x0, (0.0, 3.0), saveat=31)
        np.testing.assert_allclose(b.x, single.x, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(b.u, single.u, rtol=1e-10, atol=1e-12)


@pytest.mark.slow
def test_other_steps_tolerances_and_limits_reuse_the_compiled_solve(paper):
    """dt, rtol, atol and the event limits are numbers of the compiled solve, not its structure,
    and a single run saves into 256 slots or more: runs with other values or up to 256 save
    times compile nothing, and each value is the one in force (RK4's error falls as dt^4, the
    adaptive one with rtol, a lower body-rate limit fires its event, 21 save times are every
    other one of 41)."""
    _, model, x0 = paper
    span = (0.0, 0.2)

    def final(**options):
        return simulate(model, None, x0, span, saveat=[span[1]], **options)

    reference = final(solver="dopri8", rtol=1e-12, atol=1e-14)
    final(solver="rk4", dt=0.05)  # one compile for each structure: fixed and adaptive steps
    final(rtol=1e-3)
    compiles = []

    def listen(event: str, seconds: float, **kwargs) -> None:
        if event == "/jax/core/compile/backend_compile_duration":
            compiles.append(seconds)

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        rk4 = [final(solver="rk4", dt=dt) for dt in (1e-2, 5e-3)]
        tsit5 = [final(rtol=rtol, atol=1e-3 * rtol) for rtol in (1e-4, 1e-8)]
        stopped = final(rtol=1e-4, max_body_rate=1e-3)
        saved = [simulate(model, None, x0, span, saveat=n, solver="rk4", dt=1e-2) for n in (21, 41)]
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
    assert compiles == []

    def error(run) -> float:
        return float(np.abs(run.x[-1] - reference.x[-1]).max())

    assert 8.0 < error(rk4[0]) / error(rk4[1]) < 32.0  # 2^4 = 16
    assert error(tsit5[1]) < 1e-2 * error(tsit5[0])
    assert stopped.status == "divergence" and stopped.t[-1] == 0.0
    assert [len(run.t) for run in saved] == [21, 41] and saved[0].t[-1] == span[1]
    np.testing.assert_allclose(saved[0].t, saved[1].t[::2], rtol=1e-15)
    np.testing.assert_allclose(saved[0].x, saved[1].x[::2], rtol=1e-13, atol=1e-13)


@pytest.mark.slow
def test_netcdf_round_trip_is_exact_and_atomic(stable, tmp_path, monkeypatch):
    _, model, hover = stable
    ctrl = output_zeroing(model, PositionOutput(Circle([0.0, 0.0, 0.0])), jnp.asarray(hover))
    traj = simulate(
        model, ctrl, hover, (0.0, 1.0), saveat=11, settings={"note": "test"}, backend="numba"
    )
    path = traj.save(tmp_path / "run.nc")
    back = Trajectory.load(path)
    for name in ("t", "x", "u", "output", "reference"):
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name))
    assert (back.status, back.message, back.settings) == (traj.status, traj.message, traj.settings)
    ds = traj.to_xarray()
    assert ds["u"].attrs["units"] == "N m" and ds["time"].attrs["units"] == "s"
    assert list(ds["state"].values[:3]) == ["x", "y", "z"]

    def crash(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr("xarray.Dataset.to_netcdf", crash)
    with pytest.raises(OSError, match="disk full"):
        traj.save(tmp_path / "second.nc")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.nc"]


@pytest.mark.slow
def test_h1_from_several_attitudes_on_the_stable_preset(stable):
    _, model, hover = stable
    target = np.array([1.0, 0.0, 0.0])
    ctrl = output_zeroing(model, PositionOutput(SetPoint(target)), jnp.asarray(hover))
    tilts = ((0, 0, 0), (10, 0, 0), (0, 15, 0), (20, -10, 30), (-25, 5, 0), (5, 25, -40))
    starts = []
    for d in tilts:
        x = hover.copy()
        x[6:10] = np.asarray(quaternion_from_euler(jnp.asarray(UPRIGHT + np.radians(d))))
        starts.append(x)
    runs = simulate(model, ctrl, np.stack(starts), (0.0, 30.0), saveat=61, backend="numba")
    for r in runs:
        assert r.status == "completed"
        assert np.abs(r.position[-1] - target).max() < 1e-6
        # where the attitude goes: back to the upright spinning hover from each of these starts
        np.testing.assert_allclose(r.euler[-1][:2], UPRIGHT[:2], atol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("shaping", ["step", "minimum_jerk"])
def test_h2_spiral_with_the_50_s_switch(shaping, stable):
    _, model, hover = stable
    ref = Switched(Spiral([0, 0, 0]), Spiral([20, 25, 30]), 50.0, shaping=shaping, duration=10.0)
    ctrl = output_zeroing(model, PositionOutput(ref), jnp.asarray(hover))
    r = simulate(model, ctrl, hover, (0.0, 100.0), saveat=101, backend="numba")
    assert r.status == "completed"
    assert np.abs(r.position[-1] - [20, 25, 30]).max() < 0.01
    # the attitude (zero dynamics) ends upright on this airframe
    np.testing.assert_allclose(r.euler[-1][:2], UPRIGHT[:2], atol=np.radians(0.2))


@pytest.mark.slow
@pytest.mark.parametrize("frequency", [0.05, 0.2, 0.5])
def test_h3_circle_tracking(frequency, stable):
    _, model, hover = stable
    x0 = hover.copy()
    x0[0] = 0.5
    ctrl = output_zeroing(model, PositionOutput(Circle([0, 0, 0], 0.5, frequency)), jnp.asarray(x0))
    r = simulate(model, ctrl, x0, (0.0, 30.0), saveat=3001, backend="numba")
    assert r.status == "completed"
    late = r.t > 15.0
    assert np.linalg.norm(r.output[late], axis=1).max() < 1e-3  # steady tracking error < 1 mm
    tilt = np.degrees(r.euler[late][:, 1])
    assert tilt.max() - tilt.min() > 0.1  # the attitude keeps moving
    psi = r.euler[late][:, 2]
    spin_period = 2 * np.pi / abs((psi[-1] - psi[0]) / (r.t[late][-1] - r.t[late][0]))
    orbit_period = 1.0 / frequency
    assert abs(spin_period - orbit_period) > 0.1 * orbit_period  # unequal periods (paper Fig. 5)


@pytest.mark.slow
def test_fast_circles_lose_a_rotor(stable):
    _, model, hover = stable
    x0 = hover.copy()
    x0[0] = 0.5
    ctrl = output_zeroing(model, PositionOutput(Circle([0, 0, 0], 0.5, 1.0)), jnp.asarray(x0))
    r = simulate(model, ctrl, x0, (0.0, 10.0), backend="numba")
    assert r.status == "alpha_singular" and r.t_end < 1.0


@pytest.mark.slow
def test_every_shipped_scenario_runs(tmp_path, kernel_cache):
    names = list_scenarios()
    assert {"h1-setpoint", "h2-spiral", "h3-circle", "h1-paper-airframe"} <= set(names)
    # the rotor failures fly on JAX in test_failure.py: numba would compile each recovery
    # table's law for minutes (docs/failure.md)
    failures = {n for n in names if "fault" in load_scenario(n).data}
    assert failures == {
        "quadrotor-rotor-failure", "quadrotor-two-opposing-failed", "hexarotor-rotor-failure",
        "trirotor-rotor-failure",
    }  # fmt: skip
    for name in sorted(set(names) - failures):
        # the numba path: the run's kernels serve every scenario (a JAX run compiles each one)
        sc = load_scenario(name).with_overrides({"duration": 2.0, "saveat": 21})
        traj = sc.run(backend="numba")
        assert traj.t[0] == 0.0 and traj.t_end > 0.0
        assert traj.settings["scenario"] == name
    runner = CliRunner()
    result = runner.invoke(
        app, ["simulate", "h1-setpoint", "--out", str(tmp_path), "--set", "duration=1"]
    )
    assert result.exit_code == 0, result.output
    assert (tmp_path / "h1-setpoint.nc").exists() and "completed" in result.stdout
    bad = runner.invoke(app, ["simulate", "h1-setpoint", "--set", "reference.kind=ellipse"])
    assert bad.exit_code == 2 and "reference.kind" in bad.stderr
    with pytest.raises(ScenarioError, match=r"initial\.colour: unknown key"):
        load_scenario("h1-setpoint").with_overrides({"initial.colour": 1})


@pytest.mark.slow
def test_parameter_ensemble_equals_single_runs(stable):
    """Batched over parameters (body drag) in one compiled call."""
    import equinox as eqx

    from trirotor.simulation import simulate_ensemble

    af, _, _ = stable
    models, controllers, starts = [], [], []
    for d_r in (1.2e-2, 1.5e-2, 2.0e-2):
        variant = eqx.tree_at(lambda a: a.body_drag, af, d_r * jnp.eye(3))
        model = QuaternionModel(variant)
        x0 = np.asarray(find_relative_equilibrium(model).quaternion_state).copy()
        x0[0] = 0.3
        models.append(model)
        controllers.append(
            output_zeroing(model, PositionOutput(SetPoint([0.0, 0.0, 0.0])), jnp.asarray(x0))
        )
        starts.append(x0)
    runs = simulate_ensemble(models, controllers, np.stack(starts), (0.0, 3.0), saveat=31)
    for model, ctrl, x0, run in zip(models, controllers, starts, runs, strict=True):
        single = simulate(model, ctrl, x0, (0.0, 3.0), saveat=31)
        np.testing.assert_allclose(run.x, single.x, rtol=1e-10, atol=1e-10)
    assert not np.allclose(runs[0].x, runs[2].x)  # the parameters really differed
