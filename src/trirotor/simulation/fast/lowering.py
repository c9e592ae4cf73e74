"""A controller's law traced into sympy and generated as a kernel; its numbers as a vector.

One generic route for every law (:mod:`trirotor.control.base`): the controller's array leaves are
replaced by symbols (:func:`~trirotor.model.algebra.symbolic_twin`), its ``law`` is called with
the sympy namespace and :class:`SymbolicSignals` (the reference's jet as symbols filled at run
time by the generated reference kernels, and the decoupling terms of an output derived
symbolically from the generated Newton-Euler model), and the resulting program becomes the
kernel ``law_k(t, x, cp, p, jet, M, w, y)``. The run-time vector cp is the encoded reference,
then every leaf of the controller in pytree order, then the kernel parameters of the law's
model, so every number of the law reaches the kernel by construction.

A kernel module holds the built-in laws (relaxed hover, output zeroing of the position,
stabilized output zeroing); a controller of another structure (for example output zeroing of
a :class:`~trirotor.control.outputs.SymbolicOutput`) gets a module of its own, generated once,
which holds that law alone (numba compiles only it).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import inspect
import marshal
import sys
from dataclasses import dataclass
from types import FunctionType
from typing import Any

import equinox as eqx
import jax
import numpy as np
import sympy as sp

from trirotor.control.base import Controller, Feedback, Law
from trirotor.control.output_zeroing import OutputZeroing
from trirotor.control.outputs import PositionOutput
from trirotor.control.references import Reference, SetPoint
from trirotor.control.relaxed_hover import RelaxedHover, StabilizedOutputZeroing
from trirotor.model.airframe import preset
from trirotor.model.algebra import leaf_values, sym, symbol_array, symbolic_twin
from trirotor.model.dynamics import QuaternionModel, RotorcraftModel
from trirotor.model.newton_euler import Program, SymbolicModel, output_terms
from trirotor.simulation.fast.references import JET_ORDER, REFERENCE_SIZE, encode_reference

__all__ = [
    "JET",
    "LawSpec",
    "LoweredLaw",
    "T",
    "builtin_keys",
    "builtin_laws",
    "kept_leaf",
    "law_code",
    "law_key",
    "lower_law",
    "trace_law",
]

T = sp.Symbol("t", real=True)
JET = symbol_array("rho", (JET_ORDER + 1, 3))
"""The reference's r(t) and its first three derivatives, rows, as the laws' kernels read them."""


def kept_leaf(node: Any) -> bool:
    """Leaves that are not numbers of the law: references (encoded apart), models (their
    kernel parameters follow) and plain functions."""
    if isinstance(node, (Reference, RotorcraftModel)):
        return True
    return callable(node) and not isinstance(node, eqx.Module)


def law_key(controller: Controller) -> str:
    """The structure of a law: its pytree definition (static fields included) and leaf shapes.
    Two controllers with the same key share one generated kernel."""
    leaves, treedef = jax.tree.flatten(controller, is_leaf=kept_leaf)
    shapes = [None if kept_leaf(leaf) else np.shape(leaf) for leaf in leaves]
    return f"{type(controller).__name__}:{treedef}:{shapes}"


def law_code(controller: Controller) -> str:
    """A digest of the code that defines ``controller``'s law: the source of the module of every
    class and function in its pytree (helpers beside a law count). A generated module of a law
    structure is keyed on it as well as on :func:`law_key`, so that a law edited since its kernel
    was cached gets a kernel of the new code, not the cached one."""
    found: set[Any] = set()

    def visit(node: Any) -> None:
        if isinstance(node, eqx.Module) and not isinstance(node, RotorcraftModel):
            found.update(c for c in type(node).__mro__ if _defines_law(c))
            for f in dataclasses.fields(node):
                visit(getattr(node, f.name))
        elif isinstance(node, list | tuple):
            for v in node:
                visit(v)
        elif isinstance(node, dict):
            for v in node.values():
                visit(v)
        elif isinstance(node, FunctionType):
            found.add(node)

    visit(controller)
    texts = sorted({_code(obj) for obj in found})
    return hashlib.sha256("\n".join(texts).encode()).hexdigest()[:20]


def _defines_law(cls: type) -> bool:
    """A module class of the law's own (not equinox's base classes)."""
    return issubclass(cls, eqx.Module) and cls.__module__.split(".")[0] != "equinox"


@functools.cache
def _code(obj: Any) -> str:
    """The source of ``obj``'s module (of ``obj`` alone where the module has none, as in a
    notebook), or the bytecode of its functions where no source is found; and the values its
    functions close over (a class made by a factory function)."""
    functions = [obj] if isinstance(obj, FunctionType) else list(vars(obj).values())
    functions = [f for f in functions if isinstance(f, FunctionType)]
    cells = [c.cell_contents for f in functions for c in f.__closure__ or ()]
    closed = "".join(
        np.asarray(v).tobytes().hex() if hasattr(v, "shape") else repr(v) for v in cells
    )
    for target in (sys.modules.get(obj.__module__), obj):
        try:
            return inspect.getsource(target) + closed
        except (OSError, TypeError):
            continue
    return "".join(marshal.dumps(f.__code__).hex() for f in functions) + closed


class SymbolicSignals:
    """The signals of a law being traced (see :class:`~trirotor.control.base.Signals`)."""

    def __init__(self, model: SymbolicModel, prefix: str):
        self.model = model
        self.jet = JET
        self.assignments: list[tuple[sp.Symbol, sp.Expr]] = []
        self.models: list[Any] = []
        self._prefix = prefix

    def reference(self, order: int) -> list[np.ndarray]:
        return [self.jet[k] for k in range(order + 1)]

    def decoupling(self, output: Any, model: Any, degrees: tuple[int, ...]) -> tuple:
        self.models.append(model)
        x = np.array(self.model.state, dtype=object)
        R = np.array(self.model.rotation, dtype=object).reshape(3, 3)  # with R_dot = R [w]x
        h = np.asarray(output.h(sym, T, x, self.jet[0], R), dtype=object).ravel()
        rates = {self.jet[k, i]: self.jet[k + 1, i] for k in range(JET_ORDER) for i in range(3)}
        prefix = f"{self._prefix}d{len(self.models)}_"
        program = output_terms(self.model, list(h), degrees, T, rates, prefix)
        seen = {s for s, _ in self.assignments}
        self.assignments += [(s, e) for s, e in program.assignments if s not in seen]
        r, p, n = sum(degrees), len(degrees), self.model.n_rotors
        out = np.array(program.outputs, dtype=object)
        return out[:r], out[r + p :].reshape(p, n), out[r : r + p]


@dataclass(frozen=True)
class LawSpec:
    """A traced law: its program (outputs M row major if decoupled, then w, then y) and layout.

    Attributes:
        key: :func:`law_key` of the law.
        program: the law as a sympy program in t, the state, cp, p and the reference jet.
        leaves: symbols of the controller's leaves (cp[REFERENCE_SIZE:][:len(leaves)]).
        decoupled: whether u = M^-1 w (else u = w).
        watches: whether the alpha_singular event watches rcond(M).
        n_outputs: entries of y.
        has_model: whether cp ends with the kernel parameters of the law's model.
    """

    key: str
    name: str
    program: Program
    leaves: tuple[sp.Symbol, ...]
    decoupled: bool
    watches: bool
    n_outputs: int
    has_model: bool


def trace_law(controller: Controller, model: SymbolicModel, prefix: str) -> LawSpec:
    """Trace ``controller``'s law into a :class:`LawSpec` (see module doc)."""
    if isinstance(controller, Feedback) or not isinstance(controller, Controller):
        raise ValueError(
            f"controller: {type(controller).__name__} has no law the numba backend can trace; "
            "write it as a trirotor.control.Controller (a law(xp, t, x, signals) method)"
        )
    twin = symbolic_twin(controller, "c", kept_leaf)
    signals = SymbolicSignals(model, prefix)
    x = np.array(model.state, dtype=object)
    law: Law = twin.tree.law(sym, T, x, signals)
    n = model.n_rotors
    w = list(np.asarray(law.w, dtype=object).ravel())
    if len(w) != n:
        raise ValueError(f"controller: its law gives {len(w)} torques, the plant has {n} rotors")
    M = [] if law.M is None else list(np.asarray(law.M, dtype=object).ravel())
    if law.M is not None and (len(M) != n * n or n != 3):
        raise ValueError(
            f"controller: the numba backend solves 3 x 3 decoupling matrices, got "
            f"{np.shape(law.M)} for {n} rotors"
        )
    if len(signals.models) > 1:
        raise ValueError("controller: the numba backend takes one model inside a law")
    y = list(np.asarray(law.y, dtype=object).ravel())
    if len(y) > 3:
        raise ValueError(f"controller: the numba backend records up to 3 outputs, got {len(y)}")
    outputs = tuple(sp.sympify(e) for e in M + w + y)
    return LawSpec(
        key=law_key(controller),
        name=type(controller).__name__,
        program=Program(tuple(signals.assignments), outputs),
        leaves=twin.symbols,
        decoupled=law.M is not None,
        watches=bool(controller.watches_decoupling),
        n_outputs=len(y),
        has_model=bool(signals.models),
    )


def builtin_laws(n_rotors: int) -> tuple[Controller, ...]:
    """Controllers of the built-in structures for ``n_rotors`` rotors (numbers are zeros)."""
    n, nr = n_rotors, 11 + n_rotors
    zero = SetPoint(np.zeros(3))
    laws: list[Controller] = [
        RelaxedHover(
            reference=zero,
            K=np.zeros((n, nr)),
            r_star=np.zeros(nr),
            u_star=np.zeros(n),
            max_error=np.zeros(()),
        )
    ]
    if n == 3:
        model = QuaternionModel(preset("paper"))  # its structure only: a model leaf
        inner = OutputZeroing(
            model=model, output=PositionOutput(zero), K=np.zeros((3, 9)), degrees=(3, 3, 3)
        )
        laws.append(inner)
        laws.append(
            StabilizedOutputZeroing(
                inner=inner, K=np.zeros((3, nr)), r_star=np.zeros(nr), max_error=np.zeros(())
            )
        )
    return tuple(laws)


@functools.cache
def builtin_keys(n_rotors: int) -> tuple[str, ...]:
    """:func:`law_key` of each built-in law, in law-code order (1, 2, ...)."""
    return tuple(law_key(c) for c in builtin_laws(n_rotors))


@dataclass(frozen=True)
class LoweredLaw:
    """A controller's run-time numbers: cp = [reference, leaves, model kernel parameters]."""

    params: np.ndarray
    model: RotorcraftModel | None


def lower_law(controller: Controller) -> LoweredLaw:
    """cp of ``controller`` except the model's kernel parameters, and the law's model."""
    reference = controller.reference
    head = np.zeros(REFERENCE_SIZE) if reference is None else encode_reference(reference)
    models = [
        leaf for leaf in jax.tree.leaves(controller, is_leaf=kept_leaf)
        if isinstance(leaf, RotorcraftModel)
    ]  # fmt: skip
    model = models[0] if models else None
    return LoweredLaw(np.concatenate([head, leaf_values(controller, kept_leaf)]), model)
