"""The yaw-free model: the Euler model with psi removed by its symmetry (paper Sec. 3.2).

The Lagrangian does not depend on psi (paper Eq. 12), but the inertial position does rotate with
it. Expressing the position error and velocity in the yawed frame, e = Rz(psi)^T (xi - xi_ref) and
v = Rz(psi)^T xi_dot, removes psi altogether:

    e_dot = v - psi_dot e_z x e,      v_dot = Ry(theta) Rx(phi) A F / m - g e_z - psi_dot e_z x v,

so the spinning hover of Eq. 29 (psi_dot = psi_dot* constant) is a true equilibrium of this
11 + n state model (14 for the trirotor) and its linearization is time invariant. Dropping psi
while keeping inertial positions (evaluating at psi = 0) would linearize a periodic motion as if
it were at rest.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from trirotor.model.dynamics import EulerModel, traced_affine

__all__ = ["YawReducedModel"]

_EZ = np.array([0.0, 0.0, 1.0])
"""e_z (numpy: importing the module starts no JAX backend, so a program can still configure it)."""


def _yaw(psi: Array) -> Array:
    c, s = jnp.cos(psi), jnp.sin(psi)
    return jnp.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class YawReducedModel(eqx.Module):
    """11 + n states ``[e, v, phi, theta, phi_dot, theta_dot, psi_dot, Omega]``, input-affine.

    Attributes:
        model: the Euler model it reduces.
    """

    model: EulerModel

    @property
    def n_inputs(self) -> int:
        return self.model.n_inputs

    @property
    def state_names(self) -> tuple[str, ...]:
        return (
            *("e_x", "e_y", "e_z", "v_x", "v_y", "v_z", "phi", "theta"),
            *("phi_dot", "theta_dot", "psi_dot"),
            *self.model.state_names[12:],
        )

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    def input_names(self) -> tuple[str, ...]:
        return self.model.input_names

    def full_state(self, x: Array, psi: float | Array = 0.0, xi_ref: Array | None = None) -> Array:
        """The Euler state with yaw psi whose reduced state is x (position about xi_ref)."""
        xi_ref = jnp.zeros(3) if xi_ref is None else jnp.asarray(xi_ref)
        Rz = _yaw(jnp.asarray(psi, dtype=float))
        return jnp.concatenate(
            [xi_ref + Rz @ x[0:3], Rz @ x[3:6], x[6:8], jnp.atleast_1d(psi), x[8:11], x[11:]]
        )

    def reduce(self, x_full: Array, xi_ref: Array | None = None) -> Array:
        """The reduced state of an Euler state (position about xi_ref)."""
        xi_ref = jnp.zeros(3) if xi_ref is None else jnp.asarray(xi_ref)
        Rt = _yaw(x_full[8]).T
        return jnp.concatenate(
            [Rt @ (x_full[0:3] - xi_ref), Rt @ x_full[3:6], x_full[6:8], x_full[9:12], x_full[12:]]
        )

    def affine(self, x: Float[Array, " m"]) -> tuple[Array, Array]:
        """(f, g) of the reduced model."""
        if jnp.shape(x) != (self.n_states,):
            raise ValueError(
                f"x: expected a reduced state of shape ({self.n_states},), got {jnp.shape(x)}"
            )
        f_full, g_full = traced_affine(self.model, self.full_state(x))
        psi_dot = x[10]
        e, v = x[0:3], x[3:6]
        f = jnp.concatenate(
            [
                v - psi_dot * jnp.cross(_EZ, e),
                f_full[3:6] - psi_dot * jnp.cross(_EZ, v),
                f_full[6:8],
                f_full[9:12],
                f_full[12:],
            ]
        )
        g = jnp.concatenate([g_full[0:6], g_full[6:8], g_full[9:12], g_full[12:]])
        return f, g

    def f(self, x: Array) -> Array:
        return traced_affine(self, x)[0]

    def g(self, x: Array) -> Array:
        return traced_affine(self, x)[1]

    def F(self, x: Array, u: Array) -> Array:
        f, g = traced_affine(self, x)
        return f + g @ u
