"""The controller protocol: a law written once, run by JAX, traced by the fast path.

A controller is a frozen pytree (equinox's abstract/final pattern: :class:`Controller` is
abstract, every concrete law is final) whose mathematics is one method,

    law(xp, t, x, signals) -> Law(M, w, y),    u = M^-1 w   (u = w where M is None),

written against an array namespace ``xp`` (:mod:`trirotor.model.algebra`). ``signals`` supplies
what a law needs beyond its own numbers: the reference and its time derivatives, and the
decoupling terms (sigma, alpha, beta) of an output (paper Eq. 31-36). :class:`JaxSignals` derives
them by autodiff, so ``controller(t, x)`` runs the law in JAX; the fast path derives them
symbolically from the generated model and compiles the traced law
(:mod:`trirotor.simulation.fast.lowering`). Every array field is a number of the law: both
backends read all of them, so no field can be ignored by one of them.
"""

import abc
from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

import equinox as eqx
import jax
import jax.numpy as jnp
from equinox import AbstractVar
from jaxtyping import Array

from trirotor.control.references import Reference
from trirotor.model.lie import decoupling_terms

__all__ = [
    "Controller",
    "Feedback",
    "JaxSignals",
    "Law",
    "Signals",
    "as_controller",
    "reference_jet",
]


class Law(NamedTuple):
    """A law's value: u = M^-1 w (u = w when M is None); y is the output recorded on a run."""

    M: Any
    w: Any
    y: Any


class Signals(Protocol):
    """What a law reads besides its own numbers (see module doc)."""

    def reference(self, order: int) -> list[Any]:
        """[r(t), r'(t), ..., r^(order)(t)] of the controller's reference."""

    def decoupling(self, output: Any, model: Any, degrees: tuple[int, ...]) -> tuple[Any, ...]:
        """(sigma, alpha, beta) of ``output`` on ``model`` at (t, x) (paper Eq. 31-36)."""


def reference_jet(reference: Reference, t: Array, order: int) -> list[Array]:
    """[r(t), r'(t), ..., r^(order)(t)] by nested forward-mode autodiff."""
    functions = [reference]
    for _ in range(order):
        functions.append(lambda s, f=functions[-1]: jax.jvp(f, (s,), (jnp.ones_like(s),))[1])
    return [f(t) for f in functions]


class JaxSignals:
    """Signals of a law evaluated in JAX at (t, x): jets and decoupling terms by autodiff."""

    def __init__(self, reference: Reference | None, t: Array, x: Array):
        self._reference, self._t, self._x = reference, t, x

    def reference(self, order: int) -> list[Array]:
        if self._reference is None:
            raise ValueError("reference: this controller has none")
        return reference_jet(self._reference, self._t, order)

    def decoupling(self, output: Any, model: Any, degrees: tuple[int, ...]) -> tuple[Array, ...]:
        return decoupling_terms(output, model.f, model.g, degrees, self._t, self._x)


class Controller(eqx.Module):
    """A state feedback u(t, x) (abstract; see the module doc)."""

    watches_decoupling = False
    """Whether the simulators stop a run where M loses rank (event ``alpha_singular``)."""

    reference: AbstractVar[Reference | None]
    """The position target the law follows, if any (a field or a property)."""

    @abc.abstractmethod
    def law(self, xp: Any, t: Any, x: Any, signals: Signals) -> Law:
        """The law's mathematics in the array namespace ``xp``."""

    def _law(self, t: Array, x: Array) -> Law:
        return _evaluate(self, jnp.asarray(t, dtype=float), x)

    def __call__(self, t: Array, x: Array) -> Array:
        """The torques u(t, x)."""
        M, w, _ = self._law(t, x)
        return w if M is None else jnp.linalg.solve(M, w)

    def observe(self, t: Array, x: Array) -> Array:
        """The output y(t, x) a run records (for output zeroing, h; else the position error)."""
        return jnp.asarray(self._law(t, x).y)

    def singularity_margin(self, t: Array, x: Array) -> Array:
        """sigma_min(M) / sigma_max(M) where the run watches it, else +inf."""
        if not self.watches_decoupling:
            return jnp.asarray(jnp.inf)
        s = jnp.linalg.svd(self._law(t, x).M, compute_uv=False)
        return s[-1] / s[0]

    def jump_times(self) -> tuple[float, ...]:
        """Times (s) where the law jumps: its reference's (:mod:`trirotor.simulation.steps`)."""
        return () if self.reference is None else self.reference.jump_times()


@eqx.filter_jit
def _evaluate(controller: Controller, t: Array, x: Array) -> Law:
    """The law in JAX, traced once per structure and reused by every caller inside a trace
    (vector field, events, recorded torques and outputs) instead of traced again by each."""
    return controller.law(jnp, t, x, JaxSignals(controller.reference, t, x))


class Feedback(Controller):
    """A plain function u = function(t, x) as a controller: runs in JAX only (it has no law to
    trace), records no output."""

    function: Callable[[Array, Array], Array]
    reference: None = None

    def law(self, xp: Any, t: Any, x: Any, signals: Signals) -> Law:
        return Law(M=None, w=self.function(t, x), y=jnp.zeros(0))


def as_controller(controller: Any) -> Controller | None:
    """``controller`` as a :class:`Controller` (a plain callable becomes a :class:`Feedback`)."""
    if controller is None or isinstance(controller, Controller):
        return controller
    if callable(controller):
        return Feedback(controller)
    raise TypeError(
        f"controller: expected a Controller, a function (t, x) -> u or None, got "
        f"{type(controller).__name__}"
    )
