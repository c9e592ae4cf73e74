"""Sympy programs -> Python source of a numba kernel, with common subexpressions shared.

A kernel reads the scalars it uses more than once from its input arrays into locals (the others
where they are used), evaluates the program's intermediates and the ``sympy.cse`` replacements in
dependency order and writes the outputs into preallocated arrays; it allocates nothing, so numba
compiles it to straight-line machine code. The floating point operation count is
``sympy.count_ops`` summed over everything evaluated, after CSE.

Subexpressions of the parameters alone (``J_r^-1 A``, ``A^T J_r^-1 A`` and the like) are the
same at every evaluation; :class:`Invariants` takes them out of the kernels into derived entries
of the parameter vector, computed once per airframe by :func:`generate_invariants`' function.

Each kernel also comes as a lanes variant ``name_lanes`` (the same program, printed once more):
every array argument holds :data:`LANES` runs, structure of arrays, element ``index`` of run l
at ``flat[ravel(index) * LANES + l]``, and the body runs in a loop over l, which LLVM vectorizes
(its trip count and every offset are constants).
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from trirotor.model.algebra import Entry
from trirotor.model.newton_euler import Program

__all__ = ["LANES", "GeneratedKernel", "Invariants", "generate_invariants", "generate_kernel"]

_NAME = re.compile(r"\b[A-Za-z_]\w*\b")
DECORATOR = '@njit(cache=True, error_model="numpy", _nrt=False)'
LANES = 16
"""Runs per lanes kernel call: AVX-512 takes 8 doubles, and LLVM vectorizes a loop of 16 (at 8
it leaves the loop scalar: measured 30 ns against 9 ns per rhs evaluation at 16)."""


class _Printer(PythonCodePrinter):
    """Floats as literals, small integer and half-integer powers as products (and a square
    root), steps of clipped quantities, and table reads (:class:`Entry`) as array reads:
    ``entries`` maps each element symbol of a 1-D input to (array, index), ``lanes`` prints
    the reads of a lanes kernel (module doc)."""

    def __init__(
        self, entries: dict[sp.Symbol, tuple[str, int]] | None = None, lanes: bool = False
    ):
        super().__init__({"standard": "python3", "fully_qualified_modules": True})
        self._entries = entries or {}
        self._lanes = lanes

    def _print_Entry(self, expr: Entry) -> str:
        base, index, rows, stride = expr.args
        if base not in self._entries:
            raise ValueError(f"Entry: {base} is not an element of a 1-D input of the kernel")
        array, position = self._entries[base]
        row = f"min(max(int({self._print(index)}), 0), {int(rows) - 1})"
        flat = f"{position} + {row} * {int(stride)}"
        return f"{array}[({flat}) * LANES + l]" if self._lanes else f"{array}[{flat}]"

    def _print_Rational(self, expr: sp.Rational) -> str:
        return repr(float(expr))

    def _print_Integer(self, expr: sp.Integer) -> str:
        return repr(float(expr))

    def _print_Float(self, expr: sp.Float) -> str:
        return repr(float(expr))

    def _print_Heaviside(self, expr: sp.Heaviside) -> str:
        """H(x), with H(0) = 1/2 unless given: the derivative of a clip, as JAX takes it."""
        x = self._print(expr.args[0])
        h0 = self._print(expr.args[1] if len(expr.args) > 1 else sp.Rational(1, 2))
        return f"(1.0 if {x} > 0.0 else ({h0} if {x} == 0.0 else 0.0))"

    def _print_DiracDelta(self, expr: sp.DiracDelta) -> str:
        """0: the derivative of a clip's slope vanishes off its ends, as under JAX autodiff."""
        return "0.0"

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        base, exp = expr.args
        b = self.parenthesize(base, 1000)
        if exp.is_Integer and 2 <= int(exp) <= 4:
            return "(" + "*".join([b] * int(exp)) + ")"
        if exp.is_Integer and -4 <= int(exp) <= -1:
            return "(1.0/(" + "*".join([b] * -int(exp)) + "))"
        if exp == sp.Rational(1, 2):
            return f"math.sqrt({self._print(base)})"
        if exp == -sp.Rational(1, 2):
            return f"(1.0/math.sqrt({self._print(base)}))"
        if exp.is_Rational and exp.q == 2 and abs(exp.p) <= 7:  # b^(k/2) = b^(k//2) sqrt(b)
            root = f"math.sqrt({self._print(base)})"
            factors = "*".join([b] * (abs(int(exp.p)) // 2) + [root])
            return f"({factors})" if exp > 0 else f"(1.0/({factors}))"
        return f"math.pow({self._print(base)}, {self._print(sp.Float(exp))})"


@dataclass(frozen=True)
class GeneratedKernel:
    """One generated function: its name, Python source, the source of its lanes variant
    ``name_lanes`` (module doc) and operation count after CSE."""

    name: str
    source: str
    lanes: str
    flops: int


class Invariants:
    """The parameter-only subexpressions of the kernels, as derived parameters.

    ``array`` is the kernels' parameter argument: element i is ``parameters[i]``, element
    ``len(parameters) + j`` the j-th derived value. A subexpression is taken out when it involves
    at least two parameters; a number times one parameter stays in place (it would cost a load
    for a multiplication).
    """

    def __init__(self, array: str, parameters: Sequence[sp.Symbol]):
        self.array = array
        self.parameters = tuple(parameters)
        self._parameters = frozenset(parameters)
        self._symbols: dict[sp.Expr, sp.Symbol] = {}
        # by subexpression: a traced law's tree shares its subtrees, walked once each
        self._invariants: dict[sp.Expr, bool] = {}
        self._hoisted: dict[sp.Expr, sp.Expr] = {}

    @property
    def derived(self) -> list[tuple[sp.Symbol, sp.Expr]]:
        """(symbol, expression over the parameters) of each derived entry, in array order."""
        return [(s, e) for e, s in self._symbols.items()]

    @property
    def symbols(self) -> tuple[sp.Symbol, ...]:
        """The symbols of the array's elements: the parameters, then the derived entries."""
        return self.parameters + tuple(self._symbols.values())

    def _invariant(self, expr: sp.Expr) -> bool:
        """True if ``expr`` depends on the parameters alone (bottom up, remembered)."""
        known = self._invariants.get(expr)
        if known is None:
            if expr.is_Atom:
                known = expr.free_symbols <= self._parameters
            else:
                known = all(self._invariant(a) for a in expr.args)
            self._invariants[expr] = known
        return known

    def _name(self, expr: sp.Expr) -> sp.Expr:
        if expr in self._symbols:
            return self._symbols[expr]
        if len(expr.free_symbols) < 2:
            return expr
        self._symbols[expr] = sp.Symbol(f"q_{len(self._symbols)}", real=True)
        return self._symbols[expr]

    def hoist(self, expr: sp.Expr) -> sp.Expr:
        """``expr`` with its largest parameter-only subexpressions replaced by derived ones."""
        done = self._hoisted.get(expr)
        if done is None:
            done = self._hoisted[expr] = self._hoist(expr)
        return done

    def _hoist(self, expr: sp.Expr) -> sp.Expr:
        if expr.is_Atom:
            return expr
        if self._invariant(expr):
            return self._name(expr)
        if isinstance(expr, (sp.Add, sp.Mul)):
            fixed = [a for a in expr.args if self._invariant(a)]
            rest = [self.hoist(a) for a in expr.args if not self._invariant(a)]
            head = self._name(expr.func(*fixed)) if fixed else expr.func.identity
            return expr.func(head, *rest)
        args = [self.hoist(a) for a in expr.args]
        if isinstance(expr, sp.Max | sp.Min):  # re-evaluating compares every pair of arguments
            return expr.func(*args, evaluate=False)
        return expr.func(*args)


def _ordered(nodes: list[tuple[sp.Symbol, sp.Expr]]) -> list[tuple[sp.Symbol, sp.Expr]]:
    """Topological order (stable) of ``symbol = expression`` nodes."""
    defined = {s for s, _ in nodes}
    done: set[sp.Symbol] = set()
    out: list[tuple[sp.Symbol, sp.Expr]] = []
    pending = list(nodes)
    while pending:
        rest = []
        for s, e in pending:
            if (e.free_symbols & defined) <= done:
                out.append((s, e))
                done.add(s)
            else:
                rest.append((s, e))
        if len(rest) == len(pending):
            raise ValueError(f"circular assignments: {[s for s, _ in rest]}")
        pending = rest
    return out


def generate_kernel(
    name: str,
    inputs: Sequence[tuple[str, Sequence[sp.Symbol]]],
    program: Program,
    outputs: Sequence[tuple[str, Sequence[str]]],
    doc: str,
    invariants: Invariants | None = None,
) -> GeneratedKernel:
    """Source of ``def name(*inputs, *outputs)`` for numba.

    Args:
        inputs: (array argument, its element symbols) pairs; element i of the array is symbol i
            (a 2-D grid of symbols reads a 2-D array, a single symbol a scalar argument).
        program: the intermediates and the outputs to write.
        outputs: (array argument, index texts) pairs, consuming ``program.outputs`` in order,
            e.g. ``("out", ["0", "1", ...])`` or ``("alpha", ["0, 0", "0, 1", ...])``.
        doc: the function's docstring.
        invariants: if given, the parameter-only subexpressions are read from its array's
            derived entries (the input of that name then holds ``invariants.symbols``).
    """
    n_out = sum(len(indices) for _, indices in outputs)
    if n_out != len(program.outputs):
        raise ValueError(f"outputs: {n_out} indices for {len(program.outputs)} expressions")
    # Drop intermediates no output needs, then share subexpressions across all of them.
    needed = set().union(*(sp.sympify(o).free_symbols for o in program.outputs))
    kept = []
    for s, e in reversed(program.assignments):
        if s in needed:
            kept.append((s, e))
            needed |= e.free_symbols
    kept.reverse()
    exprs = [e for _, e in kept] + [sp.sympify(o) for o in program.outputs]
    if invariants is not None:
        exprs = [invariants.hoist(e) for e in exprs]
        inputs = [(a, invariants.symbols if a == invariants.array else s) for a, s in inputs]
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("w"), optimizations=None)
    body = _ordered(list(replacements) + [(s, r) for (s, _), r in zip(kept, reduced, strict=False)])
    finals = reduced[len(kept) :]
    flops = sum(int(sp.count_ops(e)) for _, e in body) + sum(int(sp.count_ops(e)) for e in finals)
    entries = {
        e: (array, i)
        for array, symbols in inputs
        if np.ndim(symbols) == 1
        for i, e in enumerate(symbols)
    }
    writes = []  # (array, element index, its output array's shape, expression)
    k = 0
    for array, indices in outputs:
        parsed = [tuple(int(i) for i in index.split(",")) for index in indices]
        shape = tuple(max(c) + 1 for c in zip(*parsed, strict=True)) if parsed else ()
        for index in parsed:
            writes.append((array, index, shape, finals[k]))
            k += 1

    def printed(lanes: bool) -> tuple[list[str], list[str]]:
        """The assignments and the written expressions, as text."""
        printer = _Printer(entries, lanes)
        return (
            [f"{s.name} = {printer.doprint(e)}" for s, e in body],
            [printer.doprint(e) for *_, e in writes],
        )

    texts = {lanes: printed(lanes) for lanes in (False, True)}
    # An element read once is read where it is used: numba's lowering grows faster than the
    # number of named locals. One not read at all (the first of a table read by Entry) is left.
    uses = Counter(_NAME.findall("\n".join(texts[False][0] + texts[False][1])))
    reads = []  # (local name, array, element index, grid shape; () for a scalar argument)
    for array, symbols in inputs:
        grid = np.asarray(symbols, dtype=object)
        for index in np.ndindex(grid.shape):
            if uses[grid[index].name] and grid[index].name != array:
                reads.append((grid[index].name, array, index, grid.shape))
    once = {local for local, *_ in reads if uses[local] == 1}

    def element(index: tuple[int, ...], shape: tuple[int, ...], lanes: bool) -> str:
        if lanes:
            return f"[{int(np.ravel_multi_index(index, shape)) * LANES} + l]"
        return f"[{', '.join(map(str, index))}]"

    def function(fname: str, lanes: bool, text: str) -> str:
        pad = " " * (8 if lanes else 4)
        lines = [DECORATOR, f"def {fname}({args}):", f'    """{text}"""']
        if lanes:
            lines.append("    for l in range(LANES):")
        inline = {}
        for local, array, index, shape in reads:
            source = array if not shape else array + element(index, shape, lanes)
            if local in once:
                inline[local] = source
            else:
                lines.append(f"{pad}{local} = {source}")

        def read(text: str) -> str:
            return _NAME.sub(lambda m: inline.get(m[0], m[0]), text) if inline else text

        assigned, written = texts[lanes]
        lines += [pad + read(a) for a in assigned]
        lines += [
            f"{pad}{a}{element(i, sh, lanes)} = {read(e)}"
            for (a, i, sh, _), e in zip(writes, written, strict=True)
        ]
        return "\n".join(lines) + "\n"

    args = ", ".join([a for a, _ in inputs] + [a for a, _ in outputs])
    lanes_doc = f"{doc} Lanes: the arrays hold LANES runs (codegen module doc)."
    return GeneratedKernel(
        name=name,
        source=function(name, False, doc),
        lanes=function(f"{name}_lanes", True, lanes_doc),
        flops=flops,
    )


def generate_invariants(name: str, invariants: Invariants, doc: str) -> str:
    """Source of a plain Python ``def name(p)``: the parameter array with the derived entries.

    It runs once per airframe, outside the kernels, so it is not compiled.
    """
    derived = invariants.derived
    replacements, reduced = sp.cse(
        [e for _, e in derived], symbols=sp.numbered_symbols("w"), optimizations=None
    )
    printer = _Printer()
    n = len(invariants.parameters)
    lines = [f"def {name}(p):", f'    """{doc}"""', f"    q = np.empty({n + len(derived)})"]
    lines.append(f"    q[:{n}] = p")
    used = set().union(
        *(e.free_symbols for _, e in replacements), *(e.free_symbols for e in reduced)
    )
    lines += [f"    {s.name} = p[{i}]" for i, s in enumerate(invariants.parameters) if s in used]
    lines += [f"    {s.name} = {printer.doprint(e)}" for s, e in replacements]
    lines += [f"    q[{n + j}] = {printer.doprint(e)}" for j, e in enumerate(reduced)]
    lines.append("    return q")
    return "\n".join(lines) + "\n"
