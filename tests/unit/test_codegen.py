"""The generated kernel source (sympy only, nothing compiled): what it reads into locals, and
that both variants evaluate the program."""

from __future__ import annotations

import math

import numpy as np
import sympy as sp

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
