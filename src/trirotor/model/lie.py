"""Lie derivatives, vector relative degree and the decoupling matrix (paper Eq. 31-36).

Outputs are JAX functions h(t, x) -> (p,) with explicit time dependence allowed; the drift f(x)
and input matrix g(x) come from a model. Every derivative is forward-mode autodiff (``jax.jvp``),
so L_f^k h is exact to rounding for any k.

    L_f h = dh/dx f + dh/dt        L_g h = dh/dx g        alpha_ij = L_g_j L_f^(r_i - 1) h_i
    beta_i = L_f^(r_i) h_i         y_i^(r_i) = beta_i + sum_j alpha_ij u_j

The paper writes Eq. 36 as a_ij = L_g_i L_f^2 h_j and Eq. 34 as u = alpha^-1 (beta - v); here
alpha has one row per output and one column per input, and the standard form above is used.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from trirotor.model.airframe import unnamed
from trirotor.traces import stored_jit

__all__ = [
    "Decoupling",
    "Output",
    "decoupling",
    "decoupling_terms",
    "input_lie_derivative",
    "lie_derivative",
    "lie_derivatives",
    "relative_degree",
]

Output = Callable[[Array, Array], Array]
"""An output function h(t, x) -> (p,)."""


def lie_derivative(h: Output, f: Callable[[Array], Array]) -> Output:
    """L_f h (t, x) = dh/dx (t, x) f(x) + dh/dt (t, x)."""

    def Lfh(t: Array, x: Array) -> Array:
        t = jnp.asarray(t, dtype=float)
        return jax.jvp(h, (t, x), (jnp.ones_like(t), f(x)))[1]

    return Lfh


def lie_derivatives(h: Output, f: Callable[[Array], Array], order: int) -> list[Output]:
    """[h, L_f h, ..., L_f^order h]."""
    out = [h]
    for _ in range(order):
        out.append(lie_derivative(out[-1], f))
    return out


def input_lie_derivative(h: Output, g: Callable[[Array], Array]) -> Callable[[Array, Array], Array]:
    """L_g h (t, x) = dh/dx g(x), shape (p, m)."""

    def Lgh(t: Array, x: Array) -> Array:
        return jax.jacfwd(h, argnums=1)(t, x) @ g(x)

    return Lgh


@stored_jit
def _input_rows(h: Output, f, g, t, x, k: int) -> tuple[Array, Array, Array]:
    """|L_g L_f^k h_i| and its round-off scale ||d(L_f^k h_i)/dx| |g||; compiled once per
    output/model structure."""
    hk = lie_derivatives(h, f, k)[-1]
    grad = jax.jacfwd(hk, argnums=1)(t, x)
    gx = g(x)
    return jnp.linalg.norm(grad @ gx, axis=1), jnp.linalg.norm(jnp.abs(grad) @ jnp.abs(gx), axis=1)


def relative_degree(
    h: Output,
    f: Callable[[Array], Array],
    g: Callable[[Array], Array],
    t: float,
    x: Array,
    *,
    max_order: int = 6,
    tol: float = 1e-10,
) -> tuple[int, ...]:
    """Relative degree of each output component at (t, x).

    r_i is the first k with L_g L_f^(k-1) h_i != 0. A row counts as zero when its norm is below
    ``tol`` times that of |d(L_f^(k-1) h_i)/dx| |g(x)| (elementwise absolute values), the scale of
    the round-off in the product: the decision is then invariant under any scaling of the states
    and of time, so a fast spin (|psi_dot| ~ 1e4 rad/s at small body drag) cannot hide an input
    behind large gradients in directions the input does not move (structural zeros are exact
    zeros under autodiff).

    Raises:
        ValueError: if some output does not see the input within ``max_order`` derivatives.
    """
    p = int(jnp.size(h(t, x)))
    degrees: list[int | None] = [None] * p
    for k in range(max_order):
        rows = _input_rows(*unnamed((h, f, g)), t, x, k)
        row_norms, scales = (np.asarray(a) for a in rows)
        for i in range(p):
            if degrees[i] is None and row_norms[i] > tol * scales[i]:
                degrees[i] = k + 1
        if all(d is not None for d in degrees):
            return tuple(int(d) for d in degrees)
    missing = [i for i, d in enumerate(degrees) if d is None]
    raise ValueError(f"outputs {missing}: no input appears within {max_order} derivatives")


@dataclass(frozen=True)
class Decoupling:
    """alpha(t, x) (p x m) and beta(t, x) (p,) of y^(r) = beta + alpha u, and the chain states."""

    degrees: tuple[int, ...]
    alpha: Callable[[Array, Array], Float[Array, "p m"]]
    beta: Callable[[Array, Array], Float[Array, " p"]]
    chains: Callable[[Array, Array], Float[Array, " r"]]
    """sigma(t, x) = [h_1, L_f h_1, ..., L_f^(r_1-1) h_1, h_2, ...] (paper Eq. 31-32)."""


def decoupling_terms(
    h: Output,
    f: Callable[[Array], Array],
    g: Callable[[Array], Array],
    degrees: Sequence[int],
    t: Array,
    x: Array,
) -> tuple[Array, Array, Array]:
    """(sigma, alpha, beta) at (t, x) for the given relative degrees (paper Eq. 31-36).

    sigma = [h_1, L_f h_1, ..., L_f^(r_1-1) h_1, h_2, ...] (Eq. 32), alpha_ij = L_g_j L_f^(r_i-1)
    h_i and beta_i = L_f^(r_i) h_i (Eq. 35-36), each by forward-mode autodiff.
    """
    degrees = tuple(int(r) for r in degrees)
    hs = lie_derivatives(h, f, max(degrees))
    t = jnp.asarray(t, dtype=float)
    values = [hs[k](t, x) for k in range(max(degrees))]
    gx = g(x)
    alphas, betas = {}, {}
    for r in set(degrees):
        L = hs[r - 1]
        betas[r] = jax.jvp(L, (t, x), (jnp.ones_like(t), f(x)))[1]
        alphas[r] = jax.vmap(lambda v, L=L: jax.jvp(lambda z: L(t, z), (x,), (v,))[1])(gx.T).T
    sigma = jnp.concatenate(
        [jnp.stack([values[k][i] for k in range(r)]) for i, r in enumerate(degrees)]
    )
    alpha = jnp.stack([alphas[r][i] for i, r in enumerate(degrees)])
    beta = jnp.stack([betas[r][i] for i, r in enumerate(degrees)])
    return sigma, alpha, beta


def decoupling(
    h: Output,
    f: Callable[[Array], Array],
    g: Callable[[Array], Array],
    degrees: Sequence[int],
) -> Decoupling:
    """Decoupling matrix and drift term for the given relative degrees (paper Eq. 35-36), as
    jitted functions of (t, x) of :func:`decoupling_terms`.

    A call outside a trace compiles the nested derivatives once (0.8 s for the trirotor's alpha)
    instead of dispatching their thousands of primitives one at a time (6.5 s); inside a trace
    they inline as usual.
    """
    degrees = tuple(int(r) for r in degrees)

    def term(k: int):
        return jax.jit(lambda t, x: decoupling_terms(h, f, g, degrees, t, x)[k])

    return Decoupling(degrees=degrees, alpha=term(1), beta=term(2), chains=term(0))
