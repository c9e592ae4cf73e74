"""The searches' equations (`analysis.search.SearchEquations`): each point evaluated once
while it is among the last REMEMBERED, the spin column dropped at rest, copies handed out."""

from __future__ import annotations

import numpy as np

from trirotor.analysis.search import REMEMBERED, SearchEquations


def _counted(calls: list[np.ndarray]):
    """A numpy stand-in for a compiled evaluation: (residual, Jacobian) of r(z) = z^2 - 1."""

    def evaluate_full(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        calls.append(z.copy())
        return z**2 - 1.0, np.diag(2.0 * z)

    return evaluate_full


def test_a_point_is_evaluated_once_while_remembered():
    calls: list[np.ndarray] = []
    eq = SearchEquations(_counted(calls), spinning=True)
    points = [np.array([0.1 * k, 1.0, 2.0]) for k in range(REMEMBERED)]
    for z in points:
        eq.residual(z)
        eq.jacobian(z)
    assert len(calls) == REMEMBERED  # residual and Jacobian at one point: one evaluation
    for z in reversed(points):  # a search revisiting its screen's points
        np.testing.assert_array_equal(eq.residual(z), z**2 - 1.0)
    assert len(calls) == REMEMBERED
    # points[-1] is now the least recently used: one more point evicts it, and only it
    eq.residual(np.array([-1.0, 1.0, 2.0]))
    eq.residual(points[0])
    assert len(calls) == REMEMBERED + 1
    eq.residual(points[-1])
    assert len(calls) == REMEMBERED + 2


def test_at_rest_the_spin_slot_is_zero_and_its_column_dropped():
    calls: list[np.ndarray] = []
    eq = SearchEquations(_counted(calls), spinning=False)
    z = np.array([0.5, 2.0, 3.0])
    J = eq.jacobian(z)
    np.testing.assert_array_equal(calls[0], [0.5, 2.0, 0.0, 3.0])
    np.testing.assert_array_equal(J, np.diag([1.0, 4.0, 0.0, 6.0])[:, [0, 1, 3]])


def test_residual_and_jacobian_are_copies():
    eq = SearchEquations(_counted([]), spinning=True)
    z = np.array([1.0, 2.0])
    eq.residual(z)[:] = np.nan
    eq.jacobian(z)[:] = np.nan
    np.testing.assert_array_equal(eq.residual(z), [0.0, 3.0])
    np.testing.assert_array_equal(eq.jacobian(z), np.diag([2.0, 4.0]))


def test_what_is_kept_is_a_copy_of_the_evaluation_s_buffers():
    """The kept arrays are owned, not views of the evaluation's outputs (JAX's output buffers):
    a buffer that changes after the call does not reach a later read of the kept point."""
    buffers: list[np.ndarray] = []

    def evaluate_full(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        buffers[:] = [z**2 - 1.0, np.diag(2.0 * z)]
        return tuple(buffers)

    eq = SearchEquations(evaluate_full, spinning=True)
    z = np.array([1.0, 2.0])
    eq.residual(z)
    for b in buffers:
        b[:] = np.nan  # the buffers reused by a later computation
    np.testing.assert_array_equal(eq.residual(z), [0.0, 3.0])
    np.testing.assert_array_equal(eq.jacobian(z), np.diag([2.0, 4.0]))
