"""Paper Sec. 3: equilibria, closed forms, Theorems 1-2, controllability (Eq. 30), zero dynamics."""

from __future__ import annotations

import json

import control
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import sympy as sp
from typer.testing import CliRunner

from tests.conftest import integrate
from tests.helpers import CONVENTIONS
from tests.unit.test_plots import texts
from trirotor import EulerModel, QuaternionModel, preset
from trirotor.analysis import find_equilibrium, find_relative_equilibrium
from trirotor.analysis.closed_forms import compare_with_paper, trirotor_closed_form
from trirotor.analysis.controllability import (
    controllability,
    euler_linearization,
    kalman_matrix,
    scaled,
    yaw_free_linearization,
)
from trirotor.analysis.stabilizability import (
    equilibrium_set,
    random_equilibrium_airframe,
    stabilizability,
)
from trirotor.analysis.zero_dynamics import (
    alpha_singular_rotors,
    position_decoupling,
    zero_dynamics,
    zero_dynamics_map,
)
from trirotor.cli import app
from trirotor.control import lqr
from trirotor.model.conventions import Conventions
from trirotor.model.rotation import rotation_matrix_from_quaternion
from trirotor.viz import plots


@pytest.fixture(scope="module")
def relative_equilibria():
    return {
        (name, r, d): find_relative_equilibrium(
            QuaternionModel(preset(name), reaction=r, rotor_drag=d)
        )
        for name in ("paper", "balanced")
        for r, d in CONVENTIONS
    }


@pytest.mark.matrix
@pytest.mark.parametrize("name", ["paper", "balanced"])
@pytest.mark.parametrize(("reaction", "rotor_drag"), CONVENTIONS)
def test_closed_forms_equal_root_finder(name, reaction, rotor_drag, relative_equilibria):
    eq = relative_equilibria[(name, reaction, rotor_drag)]
    assert eq.exists and eq.residual < 1e-12
    closed = trirotor_closed_form(reaction, rotor_drag).evaluate(preset(name))
    np.testing.assert_allclose(eq.rotor_speeds, closed["rotor_speed"], rtol=1e-9)
    np.testing.assert_allclose(eq.torques, closed["torque"], rtol=1e-9)
    np.testing.assert_allclose(eq.yaw_rate, closed["yaw_rate"], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(eq.attitude, [np.pi / 4, -np.arctan(1 / np.sqrt(2))], atol=1e-9)


def test_relative_equilibrium_is_a_steady_spin_of_the_full_model(relative_equilibria):
    """Integrated from the spinning hover with constant torques, nothing moves but psi."""
    eq = relative_equilibria[("paper", "physical", "absolute")]
    model = QuaternionModel(preset("paper"))
    u = jnp.asarray(eq.torques)
    ts, xs = integrate(lambda t, x: model.F(x, u), jnp.asarray(eq.quaternion_state), 1.0, n_save=5)
    np.testing.assert_allclose(xs[:, 0:6], 0.0, atol=1e-9)
    np.testing.assert_allclose(xs[:, 10:], np.broadcast_to(xs[0, 10:], xs[:, 10:].shape), rtol=1e-9)
    # the attitude is R(t) = Rz(psi_dot* t) R(0): a spin about the inertial vertical
    R = np.asarray(jax.vmap(rotation_matrix_from_quaternion)(jnp.asarray(xs[:, 6:10])))
    for t, Rt in zip(ts, R, strict=True):
        c, s = np.cos(eq.yaw_rate * t), np.sin(eq.yaw_rate * t)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        np.testing.assert_allclose(Rt, Rz @ R[0], atol=1e-9)


def test_paper_comparison():
    """Eq. 29's Omega* holds in every convention; Eq. 26 is exactly the paper convention's
    non-spinning condition; Eq. 29's psi_dot* matches none of the four models."""
    for reaction, rotor_drag in CONVENTIONS:
        result = {c.equation: c for c in compare_with_paper(reaction, rotor_drag)}
        assert result["Eq. 29 Omega*"].agrees
        assert not result["Eq. 29 psi_dot*"].agrees
        assert result["Eq. 26 k"].agrees == ((reaction, rotor_drag) == ("paper", "absolute"))
    physical = {c.equation: c for c in compare_with_paper("physical", "absolute")}
    assert physical["Eq. 26 k"].ratio == sp.Rational(1, 4)  # the physical k is a quarter of Eq. 26
    assert trirotor_closed_form("physical", "relative").hover_condition is None


def test_analyses_take_a_model_in_either_state_form(relative_equilibria):
    af = preset("paper")
    new = relative_equilibria[("paper", "paper", "relative")]
    assert new.conventions == Conventions("paper", "relative")
    euler = find_relative_equilibrium(EulerModel(af, reaction="paper", rotor_drag="relative"))
    np.testing.assert_array_equal(euler.quaternion_state, new.quaternion_state)
    with pytest.raises(TypeError, match="model: expected an EulerModel or QuaternionModel"):
        find_relative_equilibrium(af)
    with pytest.raises(TypeError, match="model: expected an EulerModel or QuaternionModel"):
        find_equilibrium(af)
    with pytest.raises(ValueError, match="eq: found in"):
        yaw_free_linearization(EulerModel(af), new)


def test_trirotor_theorem_1(relative_equilibria):
    paper = stabilizability(EulerModel(preset("paper")))
    assert not paper.equilibrium.exists and paper.verdict == "not LAS: no equilibrium exists"
    assert paper.equilibrium.residual > 0.1
    balanced = stabilizability(EulerModel(preset("balanced")))
    E = balanced.equilibrium_set
    assert balanced.equilibrium.exists
    assert (
        E.dimension == 4 and set(E.directions) == {"x", "y", "z", "psi"} and E.spanned_by_directions
    )
    assert E.singular_values[E.rank - 1] > 1e3 * E.tolerance  # a clear gap
    assert not balanced.necessary_condition_holds
    assert balanced.verdict == "not LAS by any continuous time-invariant state feedback"


@pytest.mark.matrix(seed=0)
@pytest.mark.parametrize("seed", range(4))
def test_theorem_2_random_three_input_layouts(seed):
    af = random_equilibrium_airframe(seed)
    verdict = stabilizability(EulerModel(af))
    assert verdict.equilibrium.exists
    assert verdict.equilibrium_set.dimension >= 4
    assert {"x", "y", "z", "psi"} <= set(verdict.equilibrium_set.directions)
    assert not verdict.necessary_condition_holds


def test_quadrotor_condition_holds_and_lqr_stabilizes():
    model = EulerModel(preset("quadrotor"))
    verdict = stabilizability(model)
    assert verdict.necessary_condition_holds and verdict.equilibrium_set.dimension == 4
    lin = euler_linearization(model, verdict.equilibrium)
    design = lqr(lin)
    assert design.stable and np.max(design.closed_loop_eigenvalues.real) < -0.1


@pytest.mark.parametrize(("reaction", "rotor_drag"), CONVENTIONS)
def test_eq_30_yaw_free_rank_14(reaction, rotor_drag, relative_equilibria):
    model = EulerModel(preset("paper"), reaction=reaction, rotor_drag=rotor_drag)
    lin = yaw_free_linearization(model, relative_equilibria[("paper", reaction, rotor_drag)])
    report = controllability(lin)
    assert report.n_states == 14
    assert report.kalman_rank == 14 and report.pbh_rank == 14 and report.controllable
    A, B = scaled(lin)
    assert np.linalg.matrix_rank(control.ctrb(A, B)) == 14  # python-control's Kalman matrix
    np.testing.assert_array_equal(kalman_matrix(A, B), control.ctrb(A, B))
    sys = lin.state_space()
    assert (
        sys.nstates == 14 and sys.state_labels[10] == "psi_dot" and sys.input_labels[0] == "tau_1"
    )


@pytest.mark.slow
def test_relative_degree_alpha_singular_set_and_zero_dynamics(relative_equilibria):
    af = preset("paper")
    eq = relative_equilibria[("paper", "physical", "absolute")]
    model = EulerModel(af)
    x = jnp.asarray(eq.euler_state)
    dec = position_decoupling(model, x)
    assert dec.degrees == (3, 3, 3)
    alpha = jax.jit(lambda z: dec.alpha(0.0, z))
    s = np.linalg.svd(np.asarray(alpha(x)), compute_uv=False)
    assert s[-1] > 1e-6 * s[0] and alpha_singular_rotors(af, eq.euler_state) == []
    for i in range(
        3
    ):  # a rotor speed of zero: rank loss; near it, smallest singular value ~ |Omega_i|
        for speed, singular in ((0.0, True), (1e-3, False)):
            xs = x.at[12 + i].set(speed)
            sv = np.linalg.svd(np.asarray(alpha(xs)), compute_uv=False)
            assert (sv[-1] <= 1e-14 * sv[0]) == singular
            assert alpha_singular_rotors(af, np.asarray(xs)) == ([i + 1] if singular else [])
        near = np.linalg.svd(np.asarray(alpha(x.at[12 + i].set(1.0))), compute_uv=False)
        far = np.linalg.svd(np.asarray(alpha(x.at[12 + i].set(2.0))), compute_uv=False)
        np.testing.assert_allclose(far[-1] / near[-1], 2.0, rtol=1e-3)  # linear in |Omega_i|
    zd = zero_dynamics(model, eq)
    assert zd.dimension == 6 and len(zd.eigenvalues) == 6
    assert zd.invariance_defect < 1e-10
    assert zd.eigenvalues[-1] == 0.0


@pytest.mark.slow  # the Lie derivatives' compiles, about 50 s
def test_linear_output_structure_equals_the_lie_derivatives(relative_equilibria):
    """Relative degree, alpha and the tangent space of Z* = {sigma = 0} from matrix powers of
    the yaw-free linearization (C A^k, C A^(r-1) B) against the Lie derivatives of the same
    output traced through the nonlinear model: a mixed output (e_z, v_x, phi, Omega_1) of
    degrees (3, 2, 2, 1) and the position output.

    The rows themselves may differ: in the yaw-free frame L_g L_f e_x = e_y d psi_dot/dx g
    vanishes only where e = 0 (psi_ddot sees the torques), so d(L_f^2 e_x)/dx has a column along
    e_y that C A^2 lacks. For the position output the row of e_y cancels it, and both span the
    same space; e_x alone has no relative degree near x0 (2 where e_y != 0), so the mixed output
    takes e_z, whose degree 3 holds everywhere."""
    from trirotor.analysis.zero_dynamics import linear_decoupling, linear_relative_degree
    from trirotor.model.airframe import unnamed
    from trirotor.model.lie import decoupling, relative_degree
    from trirotor.model.reduced import YawReducedModel

    eq = relative_equilibria[("paper", "physical", "absolute")]
    model = EulerModel(preset("paper"))
    reduced = unnamed(YawReducedModel(model))
    x = jnp.asarray(eq.reduced_state)
    lin = yaw_free_linearization(model, eq)
    for rows, expected in (([2, 3, 6, 11], (3, 2, 2, 1)), ([0, 1, 2], (3, 3, 3))):
        C = np.eye(lin.A.shape[0])[rows]
        h = lambda t, z, rows=rows: z[jnp.array(rows)]  # noqa: E731
        degrees = linear_relative_degree(lin.A, lin.B, C)
        assert degrees == relative_degree(h, reduced.f, reduced.g, 0.0, x) == expected
        dsigma, _, alpha = linear_decoupling(lin.A, lin.B, C, degrees)
        dec = decoupling(h, reduced.f, reduced.g, degrees)
        np.testing.assert_allclose(alpha, dec.alpha(0.0, x), rtol=1e-10, atol=0)
        chains = np.asarray(jax.jacfwd(lambda z, dec=dec: dec.chains(0.0, z))(x))
        np.testing.assert_allclose(
            _null_projector(dsigma, x), _null_projector(chains, x), atol=1e-9
        )


def _null_projector(rows: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Orthogonal projector onto the kernel of ``rows`` in the states scaled by max(|x|, 1)."""
    scaled = rows * np.maximum(np.abs(x), 1.0)[None, :]
    scaled = scaled / np.linalg.norm(scaled, axis=1, keepdims=True)
    _, _, Vt = np.linalg.svd(scaled)
    N = Vt[len(rows) :].T
    return N @ N.T


@pytest.mark.slow
def test_closed_loop_jacobian_equals_differences_of_the_output_zeroing_loop(relative_equilibria):
    """The zero dynamics of the yaw-free linearization (Isidori's linear route) against central
    differences of the nonlinear output-zeroing loop z -> F(z, -alpha(z)^-1 beta(z)), alpha and
    beta from the Lie derivatives of the position output: its Jacobian A_cl maps T Z* as
    A_cl N = N A_zd. Off T Z* the linear and nonlinear loops differ, as L_g L_f e vanishes only
    where e = 0 in the yaw-free frame (test_linear_output_structure_equals_the_lie_derivatives)."""
    from trirotor.analysis.controllability import yaw_free_linearization
    from trirotor.analysis.zero_dynamics import linear_zero_dynamics
    from trirotor.model.airframe import unnamed
    from trirotor.model.lie import decoupling
    from trirotor.model.reduced import YawReducedModel

    eq = relative_equilibria[("paper", "physical", "absolute")]
    model = EulerModel(preset("paper"))
    reduced = unnamed(YawReducedModel(model))
    x = np.asarray(eq.reduced_state)
    lin = yaw_free_linearization(model, eq)
    linear = linear_zero_dynamics(lin.A, lin.B, np.eye(3, len(x)), x, (3, 3, 3))
    dec = decoupling(lambda t, z: z[0:3], reduced.f, reduced.g, (3, 3, 3))
    loop = jax.jit(lambda z: reduced.F(z, jnp.linalg.solve(dec.alpha(0.0, z), -dec.beta(0.0, z))))
    columns = []
    for i in range(len(x)):
        h = 1e-6 * max(abs(x[i]), 1.0)
        e = np.zeros_like(x)
        e[i] = h
        columns.append((np.asarray(loop(x + e)) - np.asarray(loop(x - e))) / (2 * h))
    differences = np.stack(columns, axis=1) @ linear.N
    scale = np.abs(differences).max()
    np.testing.assert_allclose(linear.N @ linear.A_zd, differences, rtol=0, atol=1e-6 * scale)


@pytest.mark.slow
def test_zero_dynamics_map_agrees_with_pointwise_analysis(relative_equilibria):
    af = preset("paper")
    d_r, j = float(af.body_drag[0, 0]), float(af.inertia[0, 0])
    model = EulerModel(af)
    grid = zero_dynamics_map(model, ("d_r", np.array([d_r, 3 * d_r])), ("j", np.array([j, j / 4])))
    pointwise = zero_dynamics(model, relative_equilibria[("paper", "physical", "absolute")])
    np.testing.assert_allclose(grid.max_real_part[0, 0], pointwise.max_real_part, rtol=1e-8)
    np.testing.assert_allclose(
        grid.yaw_rate[0, 0],
        relative_equilibria[("paper", "physical", "absolute")].yaw_rate,
        rtol=1e-10,
    )
    assert grid.max_real_part.shape == (2, 2)
    # more body drag and less inertia stabilise this vehicle's zero dynamics
    assert grid.max_real_part[0, 0] > 0 > grid.max_real_part[1, 1]


@pytest.mark.slow
def test_analyze_cli_json_and_text():
    runner = CliRunner()
    result = runner.invoke(app, ["analyze", "paper", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["equilibrium"]["exists"] is False
    assert data["relative_equilibrium"]["exists"] is True
    assert data["relative_equilibrium"]["yaw_rate"] == pytest.approx(
        data["closed_form"]["yaw_rate"], rel=1e-9
    )
    assert (
        data["controllability"]["kalman_rank"] == 14 and data["controllability"]["pbh_rank"] == 14
    )
    assert data["output"]["relative_degree"] == [3, 3, 3]
    assert (
        data["zero_dynamics"]["dimension"] == 6 and len(data["zero_dynamics"]["eigenvalues"]) == 6
    )
    assert data["stabilizability"]["verdict"] == "not LAS: no equilibrium exists"
    assert {p["equation"] for p in data["paper_comparison"]} == {
        "Eq. 29 Omega*",
        "Eq. 29 psi_dot*",
        "Eq. 26 k",
    }
    text = runner.invoke(app, ["analyze", "balanced"])
    assert text.exit_code == 0
    assert "x, y, z, psi" in text.stdout and "zero dynamics" in text.stdout


@pytest.mark.slow
def test_analysis_figures():
    """The analysis figures (moved from tests/unit/test_plots.py: the map takes about 30 s)."""
    af = preset("balanced")
    eq = find_equilibrium(EulerModel(af))
    E = equilibrium_set(EulerModel(af), eq)
    paper = EulerModel(preset("paper"))
    rel = find_relative_equilibrium(paper)
    report = controllability(yaw_free_linearization(paper, rel))
    fig = plots.singular_values_figure(E, report)
    assert "dim E = 4" in texts(fig) and "rank 14 of 14" in texts(fig)
    zmap = zero_dynamics_map(
        paper, ("d_r", np.geomspace(2e-3, 3e-2, 4)), ("j", np.geomspace(1e-4, 1e-3, 3))
    )
    fig = plots.zero_dynamics_map_figure(zmap, {"paper": (5e-3, 5e-4), "stable": (1.5e-2, 5e-4)})
    assert "body drag" in texts(fig) and "body inertia" in texts(fig)
