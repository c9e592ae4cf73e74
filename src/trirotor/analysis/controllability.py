"""Linearization and controllability (paper Sec. 3.2, Eq. 30).

The Kalman matrix [B, AB, ..., A^(n-1) B] of a 14-state system in SI units spans some 19 orders
of magnitude (A^13 grows like |A|^13), so its rank is computed after two scalings that leave
controllability unchanged: states divided by characteristic magnitudes (x / s), and time rescaled
so that |A| = 1 (A / |A|, B / |B|). The rank is reported with its singular values and
tolerance and cross-checked by the PBH test, rank [A - lambda I, B] = n for every eigenvalue
lambda of A, which needs no matrix powers.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np

from trirotor.analysis.equilibria import Equilibrium, euler_model_at
from trirotor.analysis.scales import euler_scales
from trirotor.model.dynamics import EulerModel, QuaternionModel
from trirotor.model.reduced import YawReducedModel
from trirotor.traces import stored_jit

if TYPE_CHECKING:
    import control

__all__ = [
    "ControllabilityReport",
    "Linearization",
    "controllability",
    "euler_linearization",
    "jacobians",
    "kalman_matrix",
    "linearize",
    "scaled",
    "yaw_free_linearization",
]


@dataclass(frozen=True)
class Linearization:
    """x_dot ~ A dx + B du about (x0, u0), with names for python-control."""

    A: np.ndarray
    B: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    state_scale: np.ndarray
    """Characteristic magnitude of each state (used to scale rank decisions)."""

    def state_space(self) -> control.StateSpace:
        """The linearization as a python-control StateSpace (outputs: the full state)."""
        import control  # python-control and its matplotlib/scipy.signal imports: only here

        n = self.A.shape[0]
        return control.ss(
            self.A,
            self.B,
            np.eye(n),
            np.zeros((n, self.B.shape[1])),
            states=list(self.state_names),
            inputs=list(self.input_names),
            outputs=list(self.state_names),
        )


@stored_jit
def jacobians(F: Callable[[jax.Array, jax.Array], jax.Array], x: jax.Array, u: jax.Array):
    """(dF/dx, dF/du) at (x, u) by forward-mode autodiff. A model's method F is a pytree, so
    one compile serves every model of a structure (a failure table linearizes tens), and its
    traced program is kept in the trace store (:func:`~trirotor.traces.stored_jit`)."""
    return jax.jacfwd(F, argnums=(0, 1))(x, u)


def linearize(
    F: Callable[[jax.Array, jax.Array], jax.Array],
    x0: Sequence[float],
    u0: Sequence[float],
    *,
    state_names: Sequence[str],
    input_names: Sequence[str],
    state_scale: Sequence[float] | None = None,
) -> Linearization:
    """Jacobians of x_dot = F(x, u) at (x0, u0) by forward-mode autodiff."""
    x0, u0 = jnp.asarray(x0, dtype=float), jnp.asarray(u0, dtype=float)
    A, B = jacobians(F, x0, u0)
    scale = np.ones(len(x0)) if state_scale is None else np.asarray(state_scale, dtype=float)
    return Linearization(
        A=np.asarray(A),
        B=np.asarray(B),
        x0=np.asarray(x0),
        u0=np.asarray(u0),
        state_names=tuple(state_names),
        input_names=tuple(input_names),
        state_scale=scale,
    )


def euler_linearization(model: EulerModel | QuaternionModel, eq: Equilibrium) -> Linearization:
    """Linearization of the full Euler form of ``model`` (12 + n states) at a true equilibrium."""
    model = euler_model_at(model, eq)
    return linearize(
        model.F,
        eq.euler_state,
        eq.torques,
        state_names=model.state_names,
        input_names=model.input_names,
        state_scale=euler_scales(model.airframe, eq)[0],
    )


def yaw_free_linearization(model: EulerModel | QuaternionModel, eq: Equilibrium) -> Linearization:
    """Linearization of the yaw-free form of ``model`` (:class:`YawReducedModel`, 11 + n states)
    at a (relative) equilibrium: the paper's 14-state q_c of Eq. 30 for the trirotor."""
    euler = euler_model_at(model, eq)
    reduced = YawReducedModel(euler)
    scale = np.delete(euler_scales(euler.airframe, eq)[0], 8)  # psi is gone
    return linearize(
        reduced.F,
        eq.reduced_state,
        eq.torques,
        state_names=reduced.state_names,
        input_names=reduced.input_names,
        state_scale=scale,
    )


@dataclass(frozen=True)
class ControllabilityReport:
    """Kalman rank (with singular values) and PBH test of one linearization."""

    n_states: int
    kalman_rank: int
    kalman_singular_values: np.ndarray
    kalman_tolerance: float
    eigenvalues: np.ndarray
    pbh_margins: np.ndarray
    """sigma_min [A - lambda I, B] / |[A, B]| for each eigenvalue (scaled states)."""
    pbh_tolerance: float
    uncontrollable_modes: np.ndarray
    """Eigenvalues that fail the PBH test."""

    @property
    def pbh_rank(self) -> int:
        """n minus the number of eigenvalues that fail the PBH test."""
        return self.n_states - len(self.uncontrollable_modes)

    @property
    def controllable(self) -> bool:
        return self.kalman_rank == self.n_states and len(self.uncontrollable_modes) == 0


def scaled(lin: Linearization) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) in the states x / state_scale and the time t |A|, with |B| = 1."""
    S = lin.state_scale
    A = lin.A * S[None, :] / S[:, None]
    B = lin.B / S[:, None]
    return A / np.linalg.norm(A, 2), B / np.linalg.norm(B, 2)


def kalman_matrix(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """[B, A B, ..., A^(n-1) B], built column block by block as python-control's ``ctrb``."""
    n, m = B.shape
    C = np.zeros((n, n * m))
    C[:, :m] = B
    for i in range(1, n):
        C[:, i * m : (i + 1) * m] = A @ C[:, (i - 1) * m : i * m]
    return C


def controllability(
    lin: Linearization, *, kalman_rtol: float = 1e-10, pbh_rtol: float = 1e-9
) -> ControllabilityReport:
    """Controllability of a linearization, decided in scaled variables (see module doc)."""
    A, B = scaled(lin)
    n = A.shape[0]
    s = np.linalg.svd(kalman_matrix(A, B), compute_uv=False)
    k_tol = kalman_rtol * float(s[0])
    eigenvalues = np.linalg.eigvals(A)
    norm = np.linalg.norm(np.hstack([A, B]), 2)
    margins = np.array(
        [
            np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)[-1] / norm
            for lam in eigenvalues
        ]
    )
    return ControllabilityReport(
        n_states=n,
        kalman_rank=int(np.sum(s > k_tol)),
        kalman_singular_values=s,
        kalman_tolerance=k_tol,
        eigenvalues=eigenvalues,
        pbh_margins=margins,
        pbh_tolerance=pbh_rtol,
        uncontrollable_modes=eigenvalues[margins <= pbh_rtol],
    )
