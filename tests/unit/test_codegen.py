"""The generated kernel source (sympy only, nothing compiled): what it reads into locals, and
that both variants evaluate the program."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from trirotor.model.algebra import sym, symbol_array
from trirotor.model.newton_euler import Program
from trirotor.simulation.fast.codegen import LANES, generate_kernel


def _kernel():
    x = sp.symbols("x_0:3")
    g = sp.symbols("g_0:2")
    # x_0 and g_0 are used once, x_1 twice, x_2 in one expression twice, g_1 by no output.
    program = Program(
        assignments=(),
        outputs=(x[0] * x[1] + g[0], sp.sin(x[1]) * x[2] + x[2] ** 3),
    )
    kernel = generate_kernel("k", [("x", x), ("g", g)], program, [("out", ["0", "1"])], "test")
    return kernel


def _run(source: str, *arrays: np.ndarray) -> None:
    namespace = {"njit": lambda *a, **k: lambda f: f, "math": math, "LANES": LANES}
    exec(source.split("\n", 1)[1], namespace)  # without the decorator line
    namespace[source.split("def ", 1)[1].split("(", 1)[0]](*arrays)


def test_an_element_used_once_is_read_where_it_is_used():
    """numba's lowering grows faster than the number of named locals, so only an element used
    more than once gets one (a recovery table's law reads thousands of gains once each)."""
    kernel = _kernel()
    lines = [line.strip() for line in kernel.source.splitlines()]
    assert "x_1 = x[1]" in lines and "x_2 = x[2]" in lines
    assert not any(line.startswith(("x_0 =", "g_0 =", "g_1 =")) for line in lines)
    assert "x[0]" in kernel.source and "g[0]" in kernel.source and "g[1]" not in kernel.source
    assert f"x[{1 * LANES} + l]" in kernel.lanes and f"g[{0 * LANES} + l]" in kernel.lanes


def test_both_variants_evaluate_the_program():
    kernel = _kernel()
    rng = np.random.default_rng(3)
    xv, gv = rng.normal(size=3), rng.normal(size=2)
    expected = [xv[0] * xv[1] + gv[0], math.sin(xv[1]) * xv[2] + xv[2] ** 3]
    out = np.empty(2)
    _run(kernel.source, xv, gv, out)
    np.testing.assert_allclose(out, expected, rtol=1e-15)
    X, G = rng.normal(size=(3, LANES)), rng.normal(size=(2, LANES))
    out = np.empty(2 * LANES)
    _run(kernel.lanes, X.ravel(), G.ravel(), out)
    lanes = np.array([X[0] * X[1] + G[0], np.sin(X[1]) * X[2] + X[2] ** 3])
    np.testing.assert_allclose(out.reshape(2, LANES), lanes, rtol=1e-15)


def test_a_table_read_at_a_computed_index_reads_that_row_alone():
    """``sym.take`` of a leaf at an index computed from the state prints as one read per entry
    of the row (``Entry``), in both variants, and evaluates to ``np.take(..., mode="clip")`` of
    the table: an index beyond it reads its first or last row."""
    x = sp.symbols("x_0:2", real=True)
    nodes = symbol_array("n", (3,))
    table = symbol_array("c", (3, 2))
    i = sum((sym.where(x[0] >= node, 2, 0) for node in nodes), -1)  # -1, 1, 3, 5
    row = sym.take(table, i, axis=0, mode="clip")
    program = Program(assignments=(), outputs=tuple(row * x[1]))
    inputs = [("x", x), ("cp", [*nodes, *table.ravel()])]
    kernel = generate_kernel("k", inputs, program, [("out", ["0", "1"])], "test")
    assert kernel.source.count("cp[") == 3 + 2  # the nodes, then one read per row entry
    assert kernel.lanes.count("* LANES + l]") == 2
    rng = np.random.default_rng(5)
    nv, cv = np.sort(rng.normal(size=3)), rng.normal(size=(3, 2))
    xs = np.concatenate([nv, rng.normal(size=LANES - 3) * 2])  # on each node and between
    index = [2 * np.sum(s >= nv) - 1 for s in xs]
    assert {-1, 5} <= set(index)  # beyond the table on both sides
    expected = [np.take(cv, k, axis=0, mode="clip") * 1.5 for k in index]
    for s, e in zip(xs, expected, strict=True):
        out = np.empty(2)
        _run(kernel.source, np.array([s, 1.5]), np.concatenate([nv, cv.ravel()]), out)
        np.testing.assert_array_equal(out, e)
    out = np.empty(2 * LANES)
    X = np.stack([xs, np.full(LANES, 1.5)])
    CP = np.repeat(np.concatenate([nv, cv.ravel()])[:, None], LANES, axis=1)
    _run(kernel.lanes, X.ravel(), CP.ravel(), out)
    np.testing.assert_array_equal(out.reshape(2, LANES).T, np.array(expected))


def test_a_traced_law_reads_tables_from_its_leaves_alone_and_clipped():
    x = sp.Symbol("x_0", real=True)
    index = sym.where(x >= 0.0, 1, 0)
    computed = symbol_array("c", (3,)) * 2.0
    with pytest.raises(ValueError, match="only from a leaf of the controller"):
        sym.take(computed, index, mode="clip")
    with pytest.raises(ValueError, match="take: axis must be None or 0"):
        sym.take(symbol_array("c", (3, 2)), index, axis=1, mode="clip")
    with pytest.raises(ValueError, match='with mode="clip", got mode=None'):
        sym.take(symbol_array("c", (3,)), index)
