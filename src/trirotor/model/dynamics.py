"""Nonlinear state equations of a rigid body carrying spinning rotors, for any rotor layout.

Newton-Euler form of the paper's Lagrangian model (Eq. 10-14), input-affine in the motor torques
tau (paper Eq. 15 and 22): ``x_dot = f(x) + g(x) tau``. With A = [a_1 ... a_n] the rotor axes,
s = Omega + A^T omega the rotors' absolute spin rates and H = J_r omega + A J_p s the angular
momentum of body and rotors about the centre of mass (body frame):

    m xi_ddot         = R A F(Omega) - m g e_z          (F_i = k_i sgn(Omega_i) Omega_i^2)
    J_p s_dot         = tau - d                         (d = D_p s, Eq. 13, or D_p Omega, Eq. 1)
    H_dot + omega x H = sum_i r_i x a_i F_i - D_r omega - A d_ext - c_paper A tau

where d_ext = d for aerodynamic (absolute-rate) drag and 0 for friction between rotor and body
(relative rate), and c_paper = 1 only in the paper's reaction convention. Eliminating s_dot gives
J_r omega_dot explicitly; the motor torque reaches the body as -A tau through the inertial
coupling alone. The paper's Eq. 2 adds a further -tau to the body moment; see docs/theory.md for
why that counts the reaction twice, and ``reaction="paper"`` to reproduce it.

Two state forms (n rotors):

- :class:`EulerModel`, 12 + n states ``[xi, xi_dot, eta, eta_dot, Omega]`` (paper Eq. 5, 15),
  eta = (phi, theta, psi) ZYX; singular at cos(theta) = 0.
- :class:`QuaternionModel`, 13 + n states ``[xi, xi_dot, e, omega_r, Omega]`` (Eq. 19, 22), with
  the norm-restoring term of Eq. 20.
"""

from __future__ import annotations

import abc
from typing import Any, Self

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from trirotor.errors import InputError
from trirotor.model.airframe import Airframe
from trirotor.model.conventions import Conventions, Reaction, RotorDrag
from trirotor.model.rotation import (
    body_rate_matrix,
    euler_from_quaternion,
    euler_rate_matrix,
    quaternion_from_euler,
    quaternion_rate_matrix,
    rotation_matrix_from_euler,
    rotation_matrix_from_quaternion,
)

__all__ = [
    "Conventions",
    "EulerModel",
    "QuaternionModel",
    "Reaction",
    "RotorDrag",
    "RotorcraftModel",
    "check_euler_state",
    "euler_state_from_quaternion_state",
    "quaternion_state_from_euler_state",
    "traced_affine",
]


class _BodyRates(eqx.Module):
    """Accelerations split into drift and input parts (body-frame rates)."""

    xi_ddot: Float[Array, 3]
    omega_dot: Float[Array, 3]
    Omega_dot: Float[Array, " n"]
    B_omega: Float[Array, "3 n"]
    B_Omega: Float[Array, "n n"]


class RotorcraftModel(eqx.Module):
    """Shared physics of both state forms; use :class:`EulerModel` or :class:`QuaternionModel`.

    Attributes:
        airframe: the vehicle.
        reaction: ``"physical"`` (default; total angular momentum is conserved when thrust,
            gravity and drag vanish) or ``"paper"`` (paper Eq. 2: an extra -tau on the body).
        rotor_drag: ``"absolute"`` (default; D_p acts on the rotor's absolute spin rate, paper
            Eq. 13) or ``"relative"`` (on the speed relative to the body, paper Eq. 1).

    Both are validated by :class:`~trirotor.model.conventions.Conventions`, which
    :attr:`conventions` returns; :meth:`from_conventions` builds a model from one.
    """

    airframe: Airframe
    reaction: Reaction = eqx.field(static=True, default="physical")
    rotor_drag: RotorDrag = eqx.field(static=True, default="absolute")

    def __check_init__(self) -> None:
        Conventions(self.reaction, self.rotor_drag)  # raises, naming the field

    @classmethod
    def from_conventions(cls, airframe: Airframe, conventions: Conventions) -> Self:
        """This model form of ``airframe`` in ``conventions``."""
        return cls(airframe, reaction=conventions.reaction, rotor_drag=conventions.rotor_drag)

    @property
    def conventions(self) -> Conventions:
        """The reaction and rotor-drag conventions, as one frozen value."""
        return Conventions(self.reaction, self.rotor_drag)

    def euler(self) -> EulerModel:
        """The Euler-angle form of this model (same airframe and conventions)."""
        if isinstance(self, EulerModel):
            return self
        return EulerModel.from_conventions(self.airframe, self.conventions)

    def quaternion(self) -> QuaternionModel:
        """The quaternion form of this model (same airframe and conventions)."""
        if isinstance(self, QuaternionModel):
            return self
        return QuaternionModel.from_conventions(self.airframe, self.conventions)

    # ------------------------------------------------------------------ layout
    @property
    def n_inputs(self) -> int:
        """Number of motor-torque inputs (one per rotor)."""
        return self.airframe.n_rotors

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    @abc.abstractmethod
    def state_names(self) -> tuple[str, ...]:
        """Names of the state components, in order."""

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(f"tau_{i + 1}" for i in range(self.n_inputs))

    @abc.abstractmethod
    def _unpack(self, x: Array) -> tuple[Array, Array, Array, Array, Array]:
        """(xi, xi_dot, R, omega_r, Omega) of a state."""

    def _check(self, x: Array, u: Array | None = None) -> None:
        if jnp.shape(x) != (self.n_states,):
            raise ValueError(
                f"x: expected a state of shape ({self.n_states},) {self.state_names}, "
                f"got shape {jnp.shape(x)}"
            )
        if u is not None and jnp.shape(u) != (self.n_inputs,):
            raise ValueError(
                f"u: expected {self.n_inputs} motor torques {self.input_names}, "
                f"got shape {jnp.shape(u)}"
            )

    # ------------------------------------------------------------------ the physics
    def thrusts(self, Omega: Float[Array, " n"]) -> Float[Array, " n"]:
        """Rotor thrusts handedness * k * sgn(Omega) Omega^2 (N), paper Eq. 4."""
        af = self.airframe
        return af.handedness * af.thrust_coefficients * Omega * jnp.abs(Omega)

    def spin_rates(self, omega: Float[Array, 3], Omega: Float[Array, " n"]) -> Array:
        """Absolute rotor spin rates s = Omega + A^T omega_r (rad/s)."""
        return Omega + self.airframe.axes @ omega

    def _body_rates(self, R: Array, omega: Array, Omega: Array) -> _BodyRates:
        af = self.airframe
        A = af.axes.T  # 3 x n
        Jp = af.spin_inertias
        s = self.spin_rates(omega, Omega)
        F = self.thrusts(Omega)
        H = af.inertia @ omega + A @ (Jp * s)
        moment = jnp.cross(af.positions, af.axes).T @ F - af.body_drag @ omega - jnp.cross(omega, H)
        if self.rotor_drag == "absolute":
            rotor_drag = af.rotor_drags * s  # external: its reaction leaves the vehicle
        else:
            rotor_drag = af.rotor_drags * Omega  # internal: returned to the body
            moment = moment + A @ rotor_drag
        reaction = 2.0 if self.reaction == "paper" else 1.0
        B_omega = -reaction * jnp.linalg.solve(af.inertia, A)
        omega_dot = jnp.linalg.solve(af.inertia, moment)
        return _BodyRates(
            xi_ddot=R @ (A @ F) / af.mass - jnp.array([0.0, 0.0, af.gravity]),
            omega_dot=omega_dot,
            Omega_dot=-rotor_drag / Jp - A.T @ omega_dot,
            B_omega=B_omega,
            B_Omega=jnp.diag(1.0 / Jp) - A.T @ B_omega,
        )

    def f(self, x: Array) -> Array:
        """Drift vector field f(x) (paper Eq. 15 / 22)."""
        self._check(x)
        return traced_affine(self, x)[0]

    def g(self, x: Array) -> Array:
        """Input matrix g(x), shape (n_states, n_inputs) (paper Eq. 15 / 22)."""
        self._check(x)
        return traced_affine(self, x)[1]

    @abc.abstractmethod
    def affine(self, x: Array) -> tuple[Array, Array]:
        """(f(x), g(x)) computed together."""

    def F(self, x: Array, u: Array) -> Array:
        """x_dot = f(x) + g(x) u for motor torques u (N m)."""
        self._check(x, u)
        f, g = traced_affine(self, x)
        return f + g @ u

    def vector_field(self, t: Array, x: Array, u: Array) -> Array:
        """x_dot at time t, in python-control's argument order (t, x, u)."""
        del t  # the vehicle is time invariant
        return self.F(x, u)

    # ------------------------------------------------------------------ invariants
    def kinetic_energy(self, x: Array) -> Array:
        """Kinetic energy of body and rotors (J), paper Eq. 10."""
        _, xi_dot, _, omega, Omega = self._unpack(x)
        af = self.airframe
        s = self.spin_rates(omega, Omega)
        return 0.5 * (
            af.mass * xi_dot @ xi_dot
            + omega @ af.inertia @ omega
            + jnp.sum(af.spin_inertias * s**2)
        )

    def potential_energy(self, x: Array) -> Array:
        """m g z (J), paper Eq. 11."""
        xi = self._unpack(x)[0]
        return self.airframe.mass * self.airframe.gravity * xi[2]

    def angular_momentum(self, x: Array) -> Float[Array, 3]:
        """Total angular momentum of body and rotors about the inertial origin, inertial axes."""
        xi, xi_dot, R, omega, Omega = self._unpack(x)
        af = self.airframe
        H_body = af.inertia @ omega + af.axes.T @ (af.spin_inertias * self.spin_rates(omega, Omega))
        return af.mass * jnp.cross(xi, xi_dot) + R @ H_body


@eqx.filter_jit
def traced_affine(model: Any, x: Array) -> tuple[Array, Array]:
    """``model.affine(x)`` traced once per model structure (any model with ``affine``): the Lie
    derivatives and the simulators call f and g many times inside one trace, and each call
    reuses the first trace; outside a trace it is one compiled call, not op-by-op dispatch."""
    return model.affine(x)


class QuaternionModel(RotorcraftModel):
    """13 + n states ``[xi, xi_dot, e, omega_r, Omega]`` (paper Eq. 19-22), e scalar first."""

    @property
    def state_names(self) -> tuple[str, ...]:
        return (
            *("x", "y", "z", "x_dot", "y_dot", "z_dot", "e0", "e1", "e2", "e3"),
            *("omega_x", "omega_y", "omega_z"),
            *(f"Omega_{i + 1}" for i in range(self.n_inputs)),
        )

    def _unpack(self, x: Array) -> tuple[Array, Array, Array, Array, Array]:
        e = x[6:10]
        return x[0:3], x[3:6], rotation_matrix_from_quaternion(e), x[10:13], x[13:]

    def affine(self, x: Array) -> tuple[Array, Array]:
        self._check(x)
        _, xi_dot, R, omega, Omega = self._unpack(x)
        e = x[6:10]
        b = self._body_rates(R, omega, Omega)
        # Eq. 20: e_dot = 1/2 [e, E(e)] [-2 (e^T e - 1); omega_r]
        e_dot = 0.5 * quaternion_rate_matrix(e) @ omega - (e @ e - 1.0) * e
        f = jnp.concatenate([xi_dot, b.xi_ddot, e_dot, b.omega_dot, b.Omega_dot])
        g = jnp.concatenate([jnp.zeros((10, self.n_inputs)), b.B_omega, b.B_Omega])
        return f, g


class EulerModel(RotorcraftModel):
    """12 + n states ``[xi, xi_dot, eta, eta_dot, Omega]`` (paper Eq. 5, 15), ZYX Euler angles."""

    @property
    def state_names(self) -> tuple[str, ...]:
        return (
            *("x", "y", "z", "x_dot", "y_dot", "z_dot", "phi", "theta", "psi"),
            *("phi_dot", "theta_dot", "psi_dot"),
            *(f"Omega_{i + 1}" for i in range(self.n_inputs)),
        )

    def _check(self, x: Array, u: Array | None = None) -> None:
        super()._check(x, u)
        if not isinstance(x, jax.core.Tracer):  # a number: refuse the singularity here
            check_euler_state(x, "x")

    def _unpack(self, x: Array) -> tuple[Array, Array, Array, Array, Array]:
        eta, eta_dot = x[6:9], x[9:12]
        omega = body_rate_matrix(eta) @ eta_dot
        return x[0:3], x[3:6], rotation_matrix_from_euler(eta), omega, x[12:]

    def affine(self, x: Array) -> tuple[Array, Array]:
        self._check(x)
        _, xi_dot, R, omega, Omega = self._unpack(x)
        eta, eta_dot = x[6:9], x[9:12]
        b = self._body_rates(R, omega, Omega)
        # omega_r = T(eta) eta_dot  =>  eta_ddot = T^-1 (omega_dot - T_dot eta_dot)   (Eq. 8)
        T_dot = jax.jvp(body_rate_matrix, (eta,), (eta_dot,))[1]
        W = euler_rate_matrix(eta)
        eta_ddot = W @ (b.omega_dot - T_dot @ eta_dot)
        f = jnp.concatenate([xi_dot, b.xi_ddot, eta_dot, eta_ddot, b.Omega_dot])
        g = jnp.concatenate([jnp.zeros((9, self.n_inputs)), W @ b.B_omega, b.B_Omega])
        return f, g


EULER_THETA = 7
"""theta's index in the Euler state [xi, xi_dot, phi, theta, psi, ...]."""
EULER_COS_MIN = 1e-3
"""An Euler state needs |cos(theta)| >= this (theta 0.06 deg away from +-90 deg)."""


def check_euler_state(x: Any, field: str) -> None:
    """Refuse Euler states (one, or rows of several) at the ZYX singularity theta = +-90 deg,
    where the Euler rates are undefined (gimbal lock; Eq. 8 divides by cos(theta))."""
    theta = np.atleast_2d(np.asarray(x, dtype=float))[:, EULER_THETA]
    if np.any(np.abs(np.cos(theta)) < EULER_COS_MIN):
        raise InputError(
            f"{field}: theta = {field}[{EULER_THETA}] is within 0.06 deg of +-90 deg, the "
            "singularity of ZYX Euler angles (gimbal lock: the Euler rates are undefined there); "
            "give the state in quaternion form (QuaternionModel) instead"
        )


def quaternion_state_from_euler_state(x: Float[Array, " m"]) -> Float[Array, " m+1"]:
    """[xi, xi_dot, eta, eta_dot, Omega] -> [xi, xi_dot, e, omega_r, Omega]."""
    eta, eta_dot = x[6:9], x[9:12]
    return jnp.concatenate(
        [x[:6], quaternion_from_euler(eta), body_rate_matrix(eta) @ eta_dot, x[12:]]
    )


def euler_state_from_quaternion_state(x: Float[Array, " m"]) -> Float[Array, " m-1"]:
    """[xi, xi_dot, e, omega_r, Omega] -> [xi, xi_dot, eta, eta_dot, Omega], |theta| <= pi/2."""
    eta = euler_from_quaternion(x[6:10])
    return jnp.concatenate([x[:6], eta, euler_rate_matrix(eta) @ x[10:13], x[13:]])
