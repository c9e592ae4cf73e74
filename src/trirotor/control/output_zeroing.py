"""MIMO output zeroing (input-output linearization) for any output h(t, x) (paper Sec. 4.1).

With vector relative degree r, y_i^(r_i) = beta_i + sum_j alpha_ij u_j (alpha = L_g L_f^(r-1) h,
beta = L_f^r h, all by autodiff with the output's explicit time dependence, so a moving target's
derivatives up to order r enter exactly). The feedback

    u = alpha(t, x)^-1 (v - beta(t, x)),    v = -K sigma,

makes the chains sigma = [h_i, L_f h_i, ..., L_f^(r_i-1) h_i] (paper Eq. 31-32) obey the linear
system sigma_dot = (A - B K) sigma of Eq. 37-41. This is the paper's Eq. 34 with the standard sign
(the paper writes u = alpha^-1 (beta - v) and indexes alpha transposed, Eq. 36). K comes from an
LQ design on the chains (python-control) or from pole placement. The law is only defined where
alpha is regular: ``singularity_margin`` measures it, and the simulators stop a run (event
``alpha_singular``) before alpha is ever inverted near singularity.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from trirotor.control.base import Controller, Law, Signals
from trirotor.control.outputs import PositionOutput, SymbolicOutput
from trirotor.control.references import Reference
from trirotor.errors import InputError, check_number
from trirotor.model.dynamics import RotorcraftModel
from trirotor.model.lie import decoupling_terms, relative_degree

__all__ = ["OutputZeroing", "chain_matrices", "check_gains", "output_zeroing"]


def chain_matrices(degrees: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """Block-diagonal integrator chains (A, B) of paper Eq. 38-41."""
    r = sum(degrees)
    A, B = np.zeros((r, r)), np.zeros((r, len(degrees)))
    start = 0
    for i, ri in enumerate(degrees):
        A[start : start + ri - 1, start + 1 : start + ri] = np.eye(ri - 1)
        B[start + ri - 1, i] = 1.0
        start += ri
    return A, B


class OutputZeroing(Controller):
    """u(t, x) = alpha^-1 (-K sigma - beta) for the output ``output`` of ``model``."""

    model: RotorcraftModel
    output: eqx.Module
    K: Float[Array, "m r"]
    degrees: tuple[int, ...] = eqx.field(static=True)
    watches_decoupling = True

    @property
    def reference(self) -> Reference | None:
        """The output's target, if it has one (``PositionOutput``)."""
        return getattr(self.output, "reference", None)

    def law(self, xp: Any, t: Any, x: Any, signals: Signals) -> Law:
        sigma, alpha, beta = signals.decoupling(self.output, self.model, self.degrees)
        starts = np.cumsum((0, *self.degrees[:-1]))
        return Law(M=alpha, w=-self.K @ sigma - beta, y=sigma[starts])

    def _terms(self, t: Array, x: Array) -> tuple[Array, Array, Array]:
        return decoupling_terms(self.output, self.model.f, self.model.g, self.degrees, t, x)

    def sigma(self, t: Array, x: Array) -> Array:
        """The chain states sigma(t, x) (Eq. 32)."""
        return self._terms(t, x)[0]

    def alpha_beta(self, t: Array, x: Array) -> tuple[Array, Array]:
        """alpha (p x m) and beta (p,) of y^(r) = beta + alpha u (Eq. 35-36)."""
        return self._terms(t, x)[1:]

    @property
    def closed_loop_matrix(self) -> np.ndarray:
        """A - B K of the chains: sigma(t) = expm((A - B K) t) sigma(0) while alpha is regular."""
        A, B = chain_matrices(self.degrees)
        return A - B @ np.asarray(self.K)


def check_gains(
    weights: Sequence[float] | None, poles: Sequence[float] | None, input_weight: float = 1.0
) -> None:
    """The gains' values (their number needs the relative degree, checked at design):
    weights finite and >= 0, not all 0; poles finite and < 0; input_weight > 0."""
    check_number(input_weight, "input_weight", low=0.0, low_open=True)
    if weights is not None and poles is not None:
        raise InputError("weights, poles: give one of them (LQ weights or poles), not both")
    for name, values in (("weights", weights), ("poles", poles)):
        if values is None:
            continue
        if isinstance(values, str) or not isinstance(values, Sequence | np.ndarray):
            raise InputError(f"{name}: expected a list of numbers, got {values!r}")
        if len(values) == 0:
            raise InputError(f"{name}: expected at least one number, got []")
        for i, v in enumerate(values):
            if name == "weights":
                check_number(v, f"weights[{i}]", low=0.0, high=1e12)
            else:
                check_number(v, f"poles[{i}] (1/s)", low=-1e6, high=0.0, high_open=True)
    if weights is not None and not any(float(w) > 0 for w in weights):
        raise InputError(f"weights: at least one weight must be > 0, got {list(weights)}")


def output_zeroing(
    model: RotorcraftModel,
    output: eqx.Module,
    x0: Array,
    *,
    t0: float = 0.0,
    weights: Sequence[float] | None = None,
    input_weight: float = 1.0,
    poles: Sequence[float] | None = None,
) -> OutputZeroing:
    """Design the output-zeroing controller; the relative degree is taken at (t0, x0), on the
    output's structural form (its reference fixed: the same degree, one compile for all).

    Args:
        weights: LQ state weights per chain level, e.g. (q_h, q_h', q_h'') for r = 3; the same
            for every output. Default all ones.
        input_weight: LQ weight on v.
        poles: instead of LQ, the real poles of every chain (one per level, all negative).
    """
    check_gains(weights, poles, input_weight)
    if not isinstance(output, PositionOutput | SymbolicOutput):
        raise InputError(
            f"output: expected a PositionOutput or a SymbolicOutput, got {type(output).__name__}"
        )
    degrees = relative_degree(output.structural(), model.f, model.g, t0, jnp.asarray(x0))
    if len(degrees) != model.n_inputs:
        raise InputError(
            f"output: {len(degrees)} outputs for {model.n_inputs} inputs; output zeroing needs "
            "as many outputs as inputs"
        )
    A, B = chain_matrices(degrees)
    if poles is not None:
        poles = np.asarray(poles, dtype=float)
        K = np.zeros((len(degrees), sum(degrees)))
        start = 0
        for i, r in enumerate(degrees):
            if len(poles) != r:
                raise InputError(
                    f"poles: need {r} poles per chain (the relative degree), got {len(poles)}"
                )
            K[i, start : start + r] = np.poly(poles)[1:][::-1]
            start += r
    else:
        top = max(degrees)
        w = np.ones(top) if weights is None else np.asarray(weights, dtype=float)
        if w.shape != (top,):
            raise InputError(
                f"weights: need {top} weights (one per chain level, the relative degree), "
                f"got {len(w)}"
            )
        Q = np.diag(np.concatenate([w[:r] for r in degrees]))
        import control  # here only, as in trirotor.control.lqr

        K, _, _ = control.lqr(A, B, Q, input_weight * np.eye(len(degrees)))
    return OutputZeroing(model=model, output=output, K=jnp.asarray(K), degrees=degrees)
