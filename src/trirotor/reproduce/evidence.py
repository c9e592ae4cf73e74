"""The numbers behind the claims table: each function computes one piece of evidence.

Every function returns a typed record of :mod:`trirotor.reproduce.evidence_types` (numbers, and
where a figure needs them the analysis objects); the verdicts are decided from these numbers in
:mod:`trirotor.reproduce.claims`.
"""

from __future__ import annotations

import os
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from trirotor.analysis.closed_forms import paper_equations, symmetric_parameters
from trirotor.analysis.equilibria import Equilibrium
from trirotor.analysis.stabilizability import random_equilibrium_airframe, stabilizability
from trirotor.analysis.zero_dynamics import position_decoupling
from trirotor.control.relaxed_hover import tilt_from_attitude
from trirotor.model.airframe import Airframe
from trirotor.model.conventions import REACTIONS
from trirotor.model.dynamics import EulerModel, QuaternionModel
from trirotor.model.lie import relative_degree
from trirotor.model.rotation import quaternion_from_euler
from trirotor.reproduce.evidence_types import (
    Basin,
    BasinMap,
    ClosedForms,
    Eq25Check,
    ModelStructure,
    MomentumRatio,
    ReactionTorque,
    SpinAndOrbit,
    Theorem2Layout,
)
from trirotor.scenarios import Scenario, Setup, load_scenario
from trirotor.simulation import simulate
from trirotor.sweeps import Grid, Metrics, SweepSpec, sweep
from trirotor.trajectory import Trajectory

__all__ = [
    "Basin",
    "BasinMap",
    "attitude_spread",
    "basin",
    "basin_map",
    "eq25_horizontal_acceleration",
    "model_structure",
    "paper_closed_forms",
    "reaction_torque",
    "spin_and_orbit",
    "theorem2_random_layouts",
    "tilt_deg",
]


def model_structure(airframe: Airframe, hover: Equilibrium) -> ModelStructure:
    """State counts of both forms and the relative degrees torque -> position and -> attitude
    (paper Sec. 2.1.3), taken at the spinning hover."""
    euler = EulerModel(airframe)
    x = jnp.asarray(hover.euler_state)
    position = position_decoupling(euler, x).degrees
    attitude = relative_degree(lambda t, z: z[6:9], euler.f, euler.g, 0.0, x)
    return ModelStructure(
        euler_states=euler.n_states,
        quaternion_states=QuaternionModel(airframe).n_states,
        inputs=euler.n_inputs,
        relative_degree_position=tuple(position),
        relative_degree_attitude=tuple(attitude),
    )


def _free_vehicle(airframe: Airframe) -> Airframe:
    """No thrust, no gravity, no drag: the total angular momentum of body and rotors is then
    conserved by physics whatever the motor torques (they are internal)."""
    zero = [jnp.zeros(())] * airframe.n_rotors
    af = eqx.tree_at(lambda a: [r.thrust_coefficient for r in a.rotors], airframe, zero)
    af = eqx.tree_at(lambda a: [r.drag for r in a.rotors], af, zero)
    af = eqx.tree_at(lambda a: a.body_drag, af, jnp.zeros((3, 3)))
    return eqx.tree_at(lambda a: a.gravity, af, jnp.zeros(()))


@eqx.filter_jit
def _momentum_rate_ratio(model: QuaternionModel, x: jax.Array, u: jax.Array) -> jax.Array:
    """|dH/dt| / |A tau| along the vector field."""
    dH = jax.jvp(model.angular_momentum, (x,), (model.F(x, u),))[1]
    return jnp.linalg.norm(dH) / jnp.linalg.norm(model.airframe.axes.T @ u)


def reaction_torque(airframe: Airframe, *, n_points: int = 20, seed: int = 0) -> ReactionTorque:
    """|dH/dt| / |A tau| for a free vehicle under random motor torques, per convention.

    Physics says 0 (the motor torque acts between rotor and body). The paper's Eq. 2 adds -tau to
    the body moment on top of the coupling in the kinetic energy (Eq. 10): it then predicts
    dH/dt = -R A tau, a ratio of 1.
    """
    af = _free_vehicle(airframe)
    rng = np.random.default_rng(seed)
    out: dict[str, MomentumRatio] = {}
    for reaction in REACTIONS:
        model = QuaternionModel(af, reaction=reaction)
        ratios = []
        for _ in range(n_points):
            x = rng.normal(size=model.n_states)
            x[6:10] /= np.linalg.norm(x[6:10])
            x[13:] *= 500.0
            u = rng.normal(size=model.n_inputs) * 1e-3
            ratios.append(float(_momentum_rate_ratio(model, jnp.asarray(x), jnp.asarray(u))))
        out[reaction] = MomentumRatio(max_ratio=max(ratios), min_ratio=min(ratios))
    return ReactionTorque(points=n_points, physical=out["physical"], paper=out["paper"])


def eq25_horizontal_acceleration(
    airframe: Airframe, *, n_points: int = 20, seed: int = 0
) -> Eq25Check:
    """Paper Eq. 25 against the model: x_ddot, y_ddot at random attitudes, yaws and rotor speeds.

    Eq. 25 writes them as a psi-rotation of thrust terms in phi, theta and the rotor speeds of
    the paper's layout (rotor 3 along body x, 1 along y, 2 along z). Also measured: how much the
    remaining equilibrium constraints change with psi (Eq. 24: they must not depend on it).
    """
    model = EulerModel(airframe)
    k, m = float(airframe.rotors[0].thrust_coefficient), float(airframe.mass)
    rng = np.random.default_rng(seed)
    F = eqx.filter_jit(model.F)
    max_rel, max_psi = 0.0, 0.0
    for _ in range(n_points):
        phi, theta, psi = rng.uniform(-1.2, 1.2, 3)
        Omega = rng.uniform(500.0, 3000.0, 3)
        x = np.zeros(15)
        x[6:9], x[12:] = (phi, theta, psi), Omega
        u = np.zeros(3)
        acc = np.asarray(F(jnp.asarray(x), jnp.asarray(u)))
        S, C = np.sin, np.cos
        w1, w2, w3 = Omega**2
        inner = (k / m) * np.array(
            [
                S(phi) * w2 - C(phi) * w1,
                C(phi) * w2 * S(theta) + S(phi) * w1 * S(theta) + w3 * C(theta),
            ]
        )
        paper = np.array([[S(psi), C(psi)], [-C(psi), S(psi)]]) @ inner
        max_rel = max(max_rel, float(np.linalg.norm(acc[3:5] - paper) / np.linalg.norm(paper)))
        x[8] = psi + 1.0
        shifted = np.asarray(F(jnp.asarray(x), jnp.asarray(u)))
        rest = np.r_[acc[5], acc[9:]]
        moved = np.r_[shifted[5], shifted[9:]]
        max_psi = max(max_psi, float(np.linalg.norm(rest - moved) / np.linalg.norm(rest)))
        max_psi = max(
            max_psi,
            abs(np.linalg.norm(acc[3:5]) - np.linalg.norm(shifted[3:5])) / np.linalg.norm(paper),
        )
    return Eq25Check(points=n_points, max_rel_error=max_rel, max_psi_dependence=max_psi)


def paper_closed_forms(airframe: Airframe, hover: Equilibrium | None = None) -> ClosedForms:
    """The paper's Eq. 26 and Eq. 29 evaluated on a symmetric trirotor, next to the relative
    equilibrium found numerically (when ``hover`` is given)."""
    values = symmetric_parameters(airframe)
    exprs = paper_equations()
    return ClosedForms(
        paper_omega=float(exprs["Eq. 29 Omega*"].subs(values)),
        paper_yaw_rate=float(exprs["Eq. 29 psi_dot*"].subs(values)),
        paper_k=float(exprs["Eq. 26 k"].subs(values)),
        k=float(airframe.rotors[0].thrust_coefficient),
        numeric_omega=None if hover is None else float(np.abs(hover.rotor_speeds).mean()),
        numeric_yaw_rate=None if hover is None else float(hover.yaw_rate),
    )


def theorem2_random_layouts(n_layouts: int, *, seed: int = 0) -> tuple[Theorem2Layout, ...]:
    """Theorem 2 on random 3-input rigid bodies that have a true equilibrium: dim E each."""
    rows = []
    for i in range(n_layouts):
        af = random_equilibrium_airframe(seed + i)
        v = stabilizability(EulerModel(af))
        E = v.equilibrium_set
        rows.append(
            Theorem2Layout(
                seed=seed + i,
                equilibrium=v.equilibrium.exists,
                dimension=None if E is None else E.dimension,
                directions=() if E is None else tuple(E.directions),
                inputs=v.n_inputs,
                necessary_condition_holds=v.necessary_condition_holds,
            )
        )
    return tuple(rows)


def attitude_spread(
    hover: Equilibrium, n: int, *, max_tilt_deg: float, seed: int = 0
) -> np.ndarray:
    """n quaternions: the hover attitude tilted by up to ``max_tilt_deg`` (uniform in angle,
    random direction) with a uniformly random yaw."""
    rng = np.random.default_rng(seed)
    out = np.empty((n, 4))
    for i in range(n):
        tilt = np.radians(rng.uniform(0.0, max_tilt_deg))
        direction = rng.uniform(0.0, 2 * np.pi)
        eta = np.array(
            [
                hover.attitude[0] + tilt * np.cos(direction),
                hover.attitude[1] + tilt * np.sin(direction),
                rng.uniform(-np.pi, np.pi),
            ]
        )
        out[i] = np.asarray(quaternion_from_euler(jnp.asarray(eta)))
    return out


_tilts = jax.jit(jax.vmap(tilt_from_attitude, in_axes=(0, None)))


def tilt_deg(states: np.ndarray, hover: Equilibrium) -> np.ndarray:
    """Tilt (deg) of each quaternion state's attitude from the hover attitude (yaw ignored)."""
    return np.degrees(np.asarray(_tilts(jnp.asarray(states), jnp.asarray(hover.attitude))))


def basin(
    scenario: Scenario,
    n: int,
    *,
    max_tilt_deg: float,
    upright_deg: float = 2.0,
    seed: int = 0,
    backend: str = "jax",
    setup: Setup | None = None,
) -> tuple[Basin, list[Trajectory]]:
    """Run ``scenario`` from n initial attitudes in one batched call; measure the final tilt.
    ``setup`` reuses the scenario's plant and controller made before."""
    setup = setup or scenario.setup()
    plant, controller, x0, hover = setup.model, setup.controller, setup.x0, setup.hover
    X = np.tile(x0, (n, 1))
    X[:, 6:10] = attitude_spread(hover, n, max_tilt_deg=max_tilt_deg, seed=seed)
    runs = simulate(
        plant,
        controller,
        X,
        (0.0, float(scenario.data["duration"])),
        saveat=int(scenario.data.get("saveat", 201)),
        settings={"scenario": scenario.name, "airframe": scenario.data["airframe"]},
        backend=backend,
        **dict(scenario.data.get("solver", {})),
    )
    initial = tilt_deg(X, hover)
    final = tilt_deg(np.stack([r.x[-1] for r in runs]), hover)
    final = np.where([r.status == "completed" for r in runs], final, np.nan)
    return Basin(scenario.name, initial, final, [r.status for r in runs], upright_deg), runs


def basin_map(
    scenario: str,
    out: str | os.PathLike[str],
    *,
    points: int,
    half_width_deg: float,
    overrides: dict[str, object],
    upright_deg: float = 2.0,
) -> BasinMap:
    """Run ``scenario`` from a ``points`` x ``points`` grid of roll and pitch offsets (up to
    +-``half_width_deg``) from the hover attitude, as a sweep in this process (one batch, the
    numba kernels, one design) whose store is ``out``; the scenario's own initial tilt is
    replaced by the grid's, its initial position kept."""
    spec = SweepSpec(
        scenario=scenario,
        axes=tuple(
            Grid(f"state.{angle}", -half_width_deg, half_width_deg, points)
            for angle in ("roll_deg", "pitch_deg")
        ),
        overrides={**overrides, "initial.tilt_deg": [0.0, 0.0, 0.0]},
        metrics=Metrics(
            keep=("status", "initial_tilt_deg", "final_tilt_deg", "outcome"),
            upright_deg=upright_deg,
        ),
        runs_per_chunk=points * points,
        name=Path(out).stem,
    )
    grid = sweep(spec, out, workers=0)
    return BasinMap(load_scenario(scenario).name, grid, upright_deg)


def spin_and_orbit(traj: Trajectory, frequency: float, *, settle: float = 0.5) -> SpinAndOrbit:
    """h3 (Sec. 4.3): tracking error and the body's spin period vs the target's orbit period,
    over the last ``1 - settle`` of the run."""
    keep = traj.t >= traj.t[0] + settle * (traj.t_end - traj.t[0])
    yaw = np.unwrap(traj.euler[keep, 2])
    spin_rate = (yaw[-1] - yaw[0]) / (traj.t[keep][-1] - traj.t[keep][0])
    error = np.linalg.norm(traj.position[keep] - traj.reference[keep], axis=1)
    return SpinAndOrbit(
        status=traj.status,
        max_tracking_error=float(error.max()),
        orbit_period=1.0 / frequency,
        spin_rate=float(spin_rate),
        spin_period=float(2 * np.pi / abs(spin_rate)),
        tilt_range_deg=float(np.ptp(np.degrees(traj.euler[keep, :2]), axis=0).max()),
    )
