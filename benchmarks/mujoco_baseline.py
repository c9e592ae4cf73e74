"""The trirotor as a MuJoCo model: MJCF generated from an Airframe, run open loop.

Model (:func:`mjcf`):

- a free body ``frame`` whose frame origin is the vehicle's centre of mass; the free joint's
  qpos is then (xi, e) and its qvel is (xi_dot in world axes, omega_r in *body* axes: MuJoCo's
  convention for the rotational velocity of a free joint, checked in the tests against
  ``mj_objectVelocity``);
- one body ``rotor{i}`` per rotor at r_i, on a hinge about a_i (positive rotation right-handed
  about a_i), so the hinge velocity is the rotor speed Omega_i relative to the body;
- one ``motor`` actuator per hinge, gear 1: ctrl = tau_i acts on the rotor and, through the hinge,
  -tau_i a_i on the frame (the physical reaction);
- gravity, integrator RK4, timestep dt, no geoms (no contacts).

Mass and inertia are exact, not approximate. MuJoCo needs each rotor body to have a mass and an
inertia tensor obeying the triangle inequality, so rotor i gets a tiny mass m_r (default 1e-6 of
the vehicle's) and the inertia of a thin disc about its own centre, axial J_p, transverse J_p / 2.
The trirotor's J_r is the inertia of everything except the rotors' spin inertia, so the frame
gets what is left:

    m_frame = m - n m_r,     centre c = -sum_i m_r r_i / m_frame   (whole vehicle's at 0)
    J_frame(about c) = J_r - sum_i [J_p/2 (I - a_i a_i^T) + m_r (|r_i|^2 I - r_i r_i^T)]
                       - m_frame (|c|^2 I - c c^T)

so that the locked-rotor inertia of the MuJoCo model is J_r + sum_i J_p a_i a_i^T, as in the
trirotor's kinetic energy, and the frame origin stays at the centre of mass.

Thrust, rotor drag and body drag are not MuJoCo elements; they are generalized forces written into
``data.qfrc_applied`` (:meth:`MujocoVehicle.generalized_forces`): thrust F_i = h_i k_i Omega_i
|Omega_i| along R a_i at r_i, i.e. the force R A F (world axes) on the free joint's translation
and the moment sum r_i x a_i F_i (body axes) on its rotation; the rotor drag torque -d_i a_i on
rotor i (d = D_p (Omega + A^T omega) for aerodynamic drag, whose reaction leaves the vehicle:
-d on the hinge and -A d on the frame; or d = D_p Omega for friction, -d on the hinge only);
body drag -D_r omega on the frame.

Accuracy: with ``forces="step"`` (the default, and the usual way to add forces to MuJoCo) they are
computed from the state at the start of each step and held for the whole RK4 step (a zero-order
hold), so the model is integrated to first order only: the global error grows like O(dt), not
O(dt^4). At the relative equilibrium the held quantities (world force m g e_z, body moments) are
exactly constant, so the hold costs nothing there; away from it the error is proportional to dt
and to how fast the forces change. ``forces="stage"`` instead evaluates them inside every RK4
stage through MuJoCo's ``mjcb_passive`` callback (a process-wide hook, installed only during
:meth:`MujocoVehicle.run`), which removes the hold: what remains is MuJoCo's own integration
error. It exists to show where the error comes from; it is slower.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import mujoco
import numpy as np

from benchmarks.numpy_model import rotation_matrix
from trirotor.model.airframe import Airframe

__all__ = ["MujocoRun", "MujocoVehicle", "frame_inertia", "mjcf", "run_open_loop"]

Forces = Literal["step", "stage"]


def _num(values: Sequence[float] | np.ndarray | float) -> str:
    return " ".join(repr(float(v)) for v in np.atleast_1d(values))


def frame_inertia(airframe: Airframe, rotor_mass: float) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, centre of mass, inertia about it) of the frame body (see module doc)."""
    af = airframe
    positions = np.asarray(af.positions, dtype=float)
    axes = np.asarray(af.axes, dtype=float)
    J_p = np.asarray(af.spin_inertias, dtype=float)
    m_frame = float(af.mass) - af.n_rotors * rotor_mass
    if not m_frame > 0:
        raise ValueError(f"rotor_mass: {rotor_mass!r} leaves no mass for the frame")
    c = -rotor_mass * positions.sum(axis=0) / m_frame
    eye = np.eye(3)
    J = np.array(af.inertia, dtype=float)
    for r, a, jp in zip(positions, axes, J_p, strict=True):
        J -= 0.5 * jp * (eye - np.outer(a, a)) + rotor_mass * (r @ r * eye - np.outer(r, r))
    J -= m_frame * (c @ c * eye - np.outer(c, c))
    return m_frame, c, J


def mjcf(
    airframe: Airframe,
    dt: float,
    *,
    rotor_mass: float | None = None,
    gravity: bool = True,
) -> str:
    """MJCF text of the vehicle (see module doc); ``gravity=False`` switches gravity off."""
    af = airframe
    if rotor_mass is None:
        rotor_mass = 1e-6 * float(af.mass)
    m_frame, c, J = frame_inertia(af, rotor_mass)
    g = float(af.gravity) if gravity else 0.0
    full = [J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]]
    rotors, motors = [], []
    for i, rotor in enumerate(af.rotors, start=1):
        a = np.asarray(rotor.axis, dtype=float)
        jp = float(rotor.spin_inertia)
        I_r = 0.5 * jp * (np.eye(3) - np.outer(a, a)) + jp * np.outer(a, a)
        rotor_full = [I_r[0, 0], I_r[1, 1], I_r[2, 2], I_r[0, 1], I_r[0, 2], I_r[1, 2]]
        rotors.append(
            f'      <body name="rotor{i}" pos="{_num(rotor.position)}">\n'
            f'        <joint name="spin{i}" type="hinge" axis="{_num(a)}"/>\n'
            f'        <inertial pos="0 0 0" mass="{rotor_mass!r}" '
            f'fullinertia="{_num(rotor_full)}"/>\n'
            f"      </body>"
        )
        motors.append(f'    <motor name="tau{i}" joint="spin{i}" gear="1"/>')
    body = "\n".join(rotors)
    actuators = "\n".join(motors)
    return f"""<mujoco model="{af.name}">
  <option timestep="{float(dt)!r}" integrator="RK4" gravity="0 0 {-g!r}">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="frame">
      <freejoint name="root"/>
      <inertial pos="{_num(c)}" mass="{m_frame!r}" fullinertia="{_num(full)}"/>
{body}
    </body>
  </worldbody>
  <actuator>
{actuators}
  </actuator>
</mujoco>
"""


@dataclass(frozen=True)
class MujocoRun:
    """Output of :meth:`MujocoVehicle.run`: states in trirotor's layout and the loop's cost."""

    t: np.ndarray
    x: np.ndarray
    n_steps: int
    wall_time: float

    @property
    def time_per_step(self) -> float:
        return self.wall_time / self.n_steps


class MujocoVehicle:
    """A MuJoCo model and data of an airframe, with the trirotor's thrust and drag added.

    Args:
        airframe: the vehicle.
        dt: the MuJoCo timestep (s).
        reaction: ``"physical"`` (the hinge motor alone) or ``"paper"`` (a further -A tau on the
            frame, paper Eq. 2).
        rotor_drag: ``"absolute"`` or ``"relative"`` (as :class:`trirotor.QuaternionModel`).
        forces: ``"step"`` (held over each step, first order) or ``"stage"`` (every RK4 stage).
        thrust, drag, gravity: switch thrust, rotor and body drag, gravity off (for invariants).
        rotor_mass: mass of each rotor body (kg), default 1e-6 of the vehicle's.
    """

    def __init__(
        self,
        airframe: Airframe,
        dt: float,
        *,
        reaction: str = "physical",
        rotor_drag: str = "absolute",
        forces: Forces = "step",
        thrust: bool = True,
        drag: bool = True,
        gravity: bool = True,
        rotor_mass: float | None = None,
    ):
        if reaction not in ("physical", "paper"):
            raise ValueError(f"reaction: must be 'physical' or 'paper', got {reaction!r}")
        if rotor_drag not in ("absolute", "relative"):
            raise ValueError(f"rotor_drag: must be 'absolute' or 'relative', got {rotor_drag!r}")
        if forces not in ("step", "stage"):
            raise ValueError(f"forces: must be 'step' or 'stage', got {forces!r}")
        if not dt > 0:
            raise ValueError(f"dt: must be > 0 s, got {dt!r}")
        af = airframe
        self.airframe = af
        self.dt = float(dt)
        self.forces = forces
        self.xml = mjcf(af, dt, rotor_mass=rotor_mass, gravity=gravity)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self.n = af.n_rotors
        self.axes = np.array(af.axes, dtype=float)  # n x 3
        self.A = np.ascontiguousarray(self.axes.T)
        positions = np.array(af.positions, dtype=float)
        on = 1.0 if thrust else 0.0
        self.thrust_gain = on * np.array(af.handedness * af.thrust_coefficients, dtype=float)
        self.arm_moments = np.ascontiguousarray(np.cross(positions, self.axes).T)
        off = 1.0 if drag else 0.0
        self.D_p = off * np.array(af.rotor_drags, dtype=float)
        self.D_r = off * np.array(af.body_drag, dtype=float)
        self.absolute_drag = rotor_drag == "absolute"
        self.extra_reaction = 1.0 if reaction == "paper" else 0.0
        self._qfrc = np.zeros(self.model.nv)

    # ------------------------------------------------------------------ state conversion
    def set_state(self, x: np.ndarray, t: float = 0.0) -> None:
        """Load a trirotor state [xi, xi_dot, e, omega_r, Omega] (hinge angles reset to 0)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (13 + self.n,):
            raise ValueError(f"x: expected shape ({13 + self.n},), got {x.shape}")
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[0:3] = x[0:3]
        d.qpos[3:7] = x[6:10] / np.linalg.norm(x[6:10])
        d.qvel[0:3] = x[3:6]
        d.qvel[3:6] = x[10:13]
        d.qvel[6:] = x[13:]
        d.time = float(t)

    def state(self) -> np.ndarray:
        """The current state in trirotor's 16-state layout."""
        d = self.data
        return np.concatenate([d.qpos[0:3], d.qvel[0:3], d.qpos[3:7], d.qvel[3:6], d.qvel[6:]])

    # ------------------------------------------------------------------ the added forces
    def generalized_forces(
        self, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray, out: np.ndarray | None = None
    ) -> np.ndarray:
        """Thrust, rotor drag and body drag (and the paper's extra reaction) as qfrc (nv,)."""
        qfrc = np.empty(self.model.nv) if out is None else out
        omega, Omega = qvel[3:6], qvel[6:]
        thrust = self.thrust_gain * Omega * np.abs(Omega)
        s = Omega + self.axes @ omega
        d = self.D_p * (s if self.absolute_drag else Omega)
        moment = self.arm_moments @ thrust - self.D_r @ omega
        if self.absolute_drag:
            moment -= self.A @ d
        if self.extra_reaction:
            moment -= self.A @ ctrl
        qfrc[0:3] = rotation_matrix(qpos[3:7]) @ (self.A @ thrust)
        qfrc[3:6] = moment
        qfrc[6:] = -d
        return qfrc

    def _passive(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        if d is self.data:
            d.qfrc_passive += self.generalized_forces(d.qpos, d.qvel, d.ctrl, self._qfrc)

    def step(self, u: np.ndarray) -> None:
        """One mj_step with motor torques u (held over the step)."""
        d = self.data
        d.ctrl[:] = u
        if self.forces == "step":
            self.generalized_forces(d.qpos, d.qvel, d.ctrl, d.qfrc_applied)
        mujoco.mj_step(self.model, d)

    def run(
        self,
        x0: np.ndarray,
        torques: np.ndarray,
        n_steps: int,
        *,
        save_every: int = 1,
        t0: float = 0.0,
    ) -> MujocoRun:
        """Run ``n_steps`` steps from x0 with constant torques (n,) or one row per step (N, n).

        Returns the states every ``save_every`` steps (and the last) in trirotor's layout.
        """
        torques = np.asarray(torques, dtype=float)
        if torques.shape == (self.n,):
            torques = np.broadcast_to(torques, (n_steps, self.n))
        if torques.shape != (n_steps, self.n):
            raise ValueError(
                f"torques: expected shape ({self.n},) or ({n_steps}, {self.n}), got {torques.shape}"
            )
        self.set_state(x0, t0)
        d = self.data
        d.qfrc_applied[:] = 0.0
        ts, xs = [d.time], [self.state()]
        previous = mujoco.get_mjcb_passive()
        if self.forces == "stage":
            mujoco.set_mjcb_passive(self._passive)
        try:
            start = time.perf_counter()
            for k in range(n_steps):
                self.step(torques[k])
                if (k + 1) % save_every == 0 or k + 1 == n_steps:
                    ts.append(d.time)
                    xs.append(self.state())
            wall = time.perf_counter() - start
        finally:
            if self.forces == "stage":
                mujoco.set_mjcb_passive(previous)
        return MujocoRun(t=np.array(ts), x=np.array(xs), n_steps=n_steps, wall_time=wall)

    def time_bare_steps(self, x0: np.ndarray, torques: np.ndarray, n_steps: int) -> float:
        """Seconds per mj_step with nothing computed in Python (qfrc_applied frozen at x0's)."""
        self.set_state(x0)
        d = self.data
        d.ctrl[:] = torques
        self.generalized_forces(d.qpos, d.qvel, d.ctrl, d.qfrc_applied)
        start = time.perf_counter()
        for _ in range(n_steps):
            mujoco.mj_step(self.model, d)
        return (time.perf_counter() - start) / n_steps


def run_open_loop(
    airframe: Airframe,
    x0: np.ndarray,
    torques: np.ndarray,
    n_steps: int,
    dt: float,
    *,
    save_every: int = 1,
    **options: Any,
) -> MujocoRun:
    """Build the MuJoCo vehicle (``options`` as :class:`MujocoVehicle`) and run it open loop:
    ``n_steps`` steps of dt from the trirotor state x0 under constant torques (n,) or a
    zero-order-hold schedule (n_steps, n); states in trirotor's layout."""
    vehicle = MujocoVehicle(airframe, dt, **options)
    return vehicle.run(x0, torques, n_steps, save_every=save_every)
