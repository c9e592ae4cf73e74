"""A search's equations as numpy functions of its unknowns, for scipy's solvers: one compiled
evaluation (residual, Jacobian, state, ...) per problem structure, called from Python. Used by
the equilibrium searches (:mod:`trirotor.analysis.equilibria`) and the rotor-failure hover search
(:mod:`trirotor.analysis.hover_search`)."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import numpy as np

from trirotor.traces import stored_program

__all__ = ["REMEMBERED", "SearchEquations", "search_equations"]

Array = jax.Array

REMEMBERED = 256
"""Evaluations a search keeps (:class:`SearchEquations`): more than a screen's."""


def _evaluate(problem: eqx.Module, z: Array) -> tuple[Array, ...]:
    return problem.evaluate(z)


def search_equations(problem: eqx.Module, spinning: bool) -> SearchEquations:
    """The :class:`SearchEquations` of a problem with an ``evaluate(z)`` method (an equinox module
    whose leaves are arrays): the equilibrium searches' and the hover search's. The evaluation
    is one program per problem structure (:func:`~trirotor.traces.stored_program`, kept in the
    trace store), called through ``jax.jit``'s C++ dispatch: a search calls it thousands of
    times, where ``eqx.filter_jit``'s Python partition of the problem costs about 0.7 ms a call
    (1.05 against 0.36 ms measured for the paper's trirotor)."""
    program: Callable[..., tuple[Array, ...]] | None = None
    leaves: list[Array] = []

    def evaluate(z: np.ndarray) -> tuple[Array, ...]:
        nonlocal program, leaves
        if program is None:  # the problem's leaves, then z
            program, (*leaves, _) = stored_program(_evaluate, problem, z)
        return program(*leaves, z)

    return SearchEquations(evaluate, spinning)


class SearchEquations:
    """A search's equations as numpy functions of its unknowns z, from ``evaluate_full``, a
    function of the full unknowns (spin slot z[2] included) giving (residual, Jacobian, ...).
    At rest the search has no spin unknown: 0 is inserted at z[2] and the Jacobian's column 2
    dropped. The last :data:`REMEMBERED` evaluations are kept: the solvers ask for the residual
    and the Jacobian at one point in two calls, and a search from a seed repeats its screen's
    points (the same solver from the same start, bit for bit) before going beyond them. What is
    kept is owned by numpy: kept as views of JAX's output buffers, read back after later
    computations, the failure tables differed from run to run under JAX's asynchronous CPU
    dispatch (docs/design.md). Residual and Jacobian are handed out as copies (a solver may
    write into them).
    """

    def __init__(self, evaluate_full: Callable[[np.ndarray], tuple[Any, ...]], spinning: bool):
        self.evaluate_full, self.spinning = evaluate_full, spinning
        self._kept: OrderedDict[bytes, tuple[np.ndarray, ...]] = OrderedDict()

    def full(self, z: np.ndarray) -> np.ndarray:
        """The full unknowns (spin 0 inserted at rest)."""
        return np.asarray(z, dtype=float) if self.spinning else np.insert(z, 2, 0.0)

    def evaluate(self, z: np.ndarray) -> tuple[np.ndarray, ...]:
        """(residual, Jacobian in the search's unknowns, ...) at z."""
        key = np.asarray(z, dtype=float).tobytes()
        kept = self._kept.get(key)
        if kept is None:
            r, J, *rest = (np.array(v) for v in self.evaluate_full(self.full(z)))  # owned
            J = J if self.spinning else np.delete(J, 2, axis=1)
            kept = self._kept[key] = (r, J, *rest)
            if len(self._kept) > REMEMBERED:
                self._kept.popitem(last=False)
        else:
            self._kept.move_to_end(key)
        return kept

    def residual(self, z: np.ndarray) -> np.ndarray:
        return self.evaluate(z)[0].copy()

    def jacobian(self, z: np.ndarray) -> np.ndarray:
        return self.evaluate(z)[1].copy()
