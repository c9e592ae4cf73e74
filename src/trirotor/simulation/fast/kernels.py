"""Generate, cache on disk and import the numba kernel module of a vehicle model.

A kernel module is the simulation template (:mod:`trirotor.simulation.fast.template`) followed by
the sympy-generated ``rhs``, ``position_terms`` and laws of one rotor count and pair of
conventions. It is written once to the kernel cache, ``~/.cache/trirotor/kernels`` or
``$TRIROTOR_CACHE_DIR``, under a name carrying a hash of everything that generates it (the
generator's sources, the template, the kernels it calls, the sympy and numba versions), and
imported from there; numba's ``cache=True`` then keeps the machine code beside it
(``__pycache__``), so a later process loads instead of compiling. An existing file is never
rewritten: numba's cache is keyed on its stamp.
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import sympy as sp
from filelock import FileLock

from trirotor.files import write_text_once
from trirotor.model import parameters
from trirotor.model.airframe import Airframe
from trirotor.model.conventions import Conventions
from trirotor.model.dynamics import Reaction, RotorcraftModel, RotorDrag
from trirotor.simulation.fast.kernel_cache import cache_dir, module_path, read_source
from trirotor.simulation.fast.references import REFERENCE_SIZE

__all__ = [
    "CompiledModel",
    "LoweredController",
    "compile_model",
    "kernel_array",
    "kernel_source",
]


def kernel_source(
    n_rotors: int, reaction: Reaction, rotor_drag: RotorDrag, laws: tuple[Any, ...] = ()
) -> tuple[str, dict]:
    """(source of the kernel module, floating point operation counts of its kernels).

    The module holds the model's ``rhs``, the reference kernels and one kernel per law: the
    built-in laws (:func:`~trirotor.simulation.fast.lowering.builtin_laws`), or ``laws`` in
    their place (a module of another law's structure serves that law alone, and numba compiles
    only it).
    """
    from trirotor.model.newton_euler import position_terms, symbolic_model
    from trirotor.simulation.fast.codegen import (  # sympy: only to generate
        LANES,
        Invariants,
        generate_invariants,
        generate_kernel,
    )
    from trirotor.simulation.fast.lowering import JET, T, builtin_laws, trace_law
    from trirotor.simulation.fast.references import REFERENCE_SIZE, reference_source

    m = symbolic_model(n_rotors, reaction, rotor_drag)
    n = n_rotors
    invariants = Invariants("p", m.parameters)
    rhs = generate_kernel(
        "rhs",
        [("x", m.state), ("u", m.inputs), ("p", m.parameters)],
        m.rhs,
        [("out", [str(i) for i in range(13 + n)])],
        f"out = F(x, u; p): quaternion-form state equations, {n} rotors, reaction={reaction!r}, "
        f"rotor_drag={rotor_drag!r} (paper Eq. 19-22).",
        invariants,
    )
    terms = generate_kernel(
        "position_terms",
        [("x", m.state), ("p", m.parameters)],
        position_terms(m),
        [
            ("acc", ["0", "1", "2"]),
            ("beta0", ["0", "1", "2"]),
            ("alpha", [f"{i}, {j}" for i in range(3) for j in range(n)]),
        ],
        "Position output: acc = xi_ddot(x), beta0 = L_f xi_ddot, alpha = L_g xi_ddot (paper "
        "Eq. 35-36); the laws' kernels derive these terms by output_terms, and tests check "
        "both against autodiff.",
        invariants,
    )
    flops = {"rhs": rhs.flops, "position_terms": terms.flops}
    specs = [trace_law(c, m, f"L{k + 1}_") for k, c in enumerate(laws or builtin_laws(n))]
    sources, calls = [], []
    for k, spec in enumerate(specs, start=1):
        unused = [sp.Symbol(f"unused_{i}") for i in range(REFERENCE_SIZE)]
        matrix = [f"{i}, {j}" for i in range(n) for j in range(n)] if spec.decoupled else []
        outputs = [("M", matrix), ("w", [str(i) for i in range(n)])]
        outputs.append(("y", [str(i) for i in range(spec.n_outputs)]))
        kernel = generate_kernel(
            f"law_{k}",
            [("t", T), ("x", m.state), ("cp", [*unused, *spec.leaves]), ("p", m.parameters),
             ("jet", JET)],
            spec.program,
            outputs,
            f"{spec.name}: w, M (if decoupled: u = M^-1 w) and the output y (law {k}).",
            invariants,
        )  # fmt: skip
        sources += [kernel.source, kernel.lanes]
        flops[f"law_{k}"] = kernel.flops
        offset = REFERENCE_SIZE + len(spec.leaves)
        calls.append((k, offset))

    def dispatcher(suffix: str, lanes: int) -> str:
        return (
            '@njit(cache=True, error_model="numpy", _nrt=False)\n'
            f"def law{suffix}(kind, t, x, cp, jet, M, w, y):\n"
            f'    """w, M and y of the law ``kind`` (1, 2, ...; LAW_NAMES){suffix}."""\n'
            + "\n".join(
                f"    {'if' if k == 1 else 'elif'} kind == {k}:\n"
                f"        law_{k}{suffix}(t, x, cp, cp[{offset * lanes}:], jet, M, w, y)"
                for k, offset in calls
            )
            + "\n"
        )

    derived = generate_invariants(
        "kernel_parameters",
        invariants,
        "The kernels' parameter vector: p (PARAMETER_NAMES), then the parameter-only "
        "subexpressions of the kernels (DERIVED).",
    )
    names = parameters.parameter_names(n)
    table = {
        "LAW_NAMES": ("none", *(s.name for s in specs)),
        "LAW_KEYS": ("", *(s.key for s in specs)),
        "LAW_DECOUPLED": (False, *(s.decoupled for s in specs)),
        "LAW_WATCHES": (False, *(s.watches for s in specs)),
        "LAW_OUTPUTS": (0, *(s.n_outputs for s in specs)),
        "LAW_HAS_MODEL": (False, *(s.has_model for s in specs)),
    }
    header = (
        "\n\n# ---------------------------------------------------------------- generated model\n"
        f"N_ROTORS = {n}\nREACTION = {reaction!r}\nROTOR_DRAG = {rotor_drag!r}\nLANES = {LANES}\n"
        f"PARAMETER_NAMES = {names!r}\nN_PARAMETERS = {len(invariants.symbols)}\n"
        f"DERIVED = {tuple(str(e) for _, e in invariants.derived)!r}\nFLOPS = {flops!r}\n"
        + "".join(f"{name} = {value!r}\n" for name, value in table.items())
        + "\n\n"
    )
    source = "\n\n".join(
        [read_source("template") + header + derived, rhs.source, rhs.lanes, terms.source,
         reference_source(), *sources, dispatcher("", 1), dispatcher("_lanes", LANES)]
    )  # fmt: skip
    return source, flops


def kernel_array(a: Any) -> np.ndarray:
    """``a`` as the kernels' one array type: a float64 ndarray, C-contiguous, aligned and
    writable. A read-only array (``np.asarray`` of a JAX array) is another numba signature, and
    would compile the kernel again."""
    return np.require(a, dtype=np.float64, requirements=["C", "W", "A", "E"])


@dataclass(frozen=True)
class CompiledModel:
    """The kernel module of one rotor count and pair of conventions.

    Attributes:
        n_rotors, reaction, rotor_drag: what it was generated for.
        path: the generated source in the kernel cache.
        module: the imported module (``rhs``, ``position_terms``, ``simulate_runs``, ...).
        generated: True if this process wrote the source (False: it was in the cache).
    """

    n_rotors: int
    reaction: Reaction
    rotor_drag: RotorDrag
    path: Path
    module: ModuleType
    generated: bool

    @property
    def rhs(self):
        """The numba kernel ``rhs(x, u, p, out)``: out = F(x, u; p)."""
        return self.module.rhs

    @property
    def flops(self) -> dict[str, int]:
        """Floating point operations of the generated kernels (sympy count_ops after CSE)."""
        return dict(self.module.FLOPS)

    @property
    def n_parameters(self) -> int:
        """Length of the kernels' parameter vector (:meth:`parameters`)."""
        return int(self.module.N_PARAMETERS)

    def parameters(self, airframe: Airframe) -> np.ndarray:
        """The kernels' parameter vector of ``airframe``: :func:`~trirotor.model.parameters.
        parameter_vector`, then the parameter-only subexpressions of the kernels (``DERIVED``)."""
        if airframe.n_rotors != self.n_rotors:
            raise ValueError(
                f"airframe: {airframe.n_rotors} rotors, the kernels are for {self.n_rotors}"
            )
        return self.module.kernel_parameters(parameters.parameter_vector(airframe))

    def F(self, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        """x_dot = F(x, u; p) (a convenience wrapper of :attr:`rhs`)."""
        out = np.empty(13 + self.n_rotors)
        self.rhs(kernel_array(x), kernel_array(u), kernel_array(p), out)
        return out

    def compiled(self, entry: str, *args: Any) -> Any:
        """The dispatcher ``module.entry``, compiled for ``args`` first under a lock of the
        module's entry (unless the cache is read-only): a process that needs a kernel another is
        compiling waits and loads it from the disk cache, and it may load one kernel while
        another compiles."""
        dispatcher = getattr(self.module, entry)
        signature = tuple(dispatcher.typeof_pyval(a) for a in args)
        if signature not in dispatcher.overloads:
            lock = self.path.with_suffix(f".{entry}.lock")
            with FileLock(lock) if os.access(lock.parent, os.W_OK) else contextlib.nullcontext():
                dispatcher.compile(signature)  # from the disk cache if another process wrote it
        return dispatcher

    def run(self, entry: str, *args: Any) -> Any:
        """``module.entry(*args)``, compiled first as by :meth:`compiled`."""
        return self.compiled(entry, *args)(*args)

    def lower(self, controller: Any) -> LoweredController:
        """The law code and run-time vector cp of ``controller`` in this module (None: zero
        torque).

        Raises:
            ValueError: if the module has no kernel of the controller's structure, or the law's
                model has other conventions than this module's.
        """
        from trirotor.simulation.fast.lowering import law_key, lower_law

        if controller is None:
            return LoweredController(0, np.zeros(REFERENCE_SIZE), 0, False, self)
        keys = self.module.LAW_KEYS
        key = law_key(controller)
        if key not in keys:
            raise ValueError(
                f"controller: no kernel of its structure ({type(controller).__name__}) in this "
                "module; every run of a batch must have the same controller structure"
            )
        kind = keys.index(key)
        lowered = lower_law(controller)
        params = lowered.params
        if self.module.LAW_HAS_MODEL[kind]:
            model = lowered.model
            own = (model.n_inputs, model.reaction, model.rotor_drag)
            if own != (self.n_rotors, self.reaction, self.rotor_drag):
                raise ValueError(
                    f"controller: its model (rotors, reaction, rotor_drag) = {own} differs from "
                    f"the plant's {(self.n_rotors, self.reaction, self.rotor_drag)}; the numba "
                    "backend runs both in one kernel module"
                )
            params = np.concatenate([params, self.parameters(model.airframe)])
        has_reference = controller.reference is not None
        return LoweredController(kind, params, self.module.LAW_OUTPUTS[kind], has_reference, self)


@dataclass(frozen=True)
class LoweredController:
    """A controller as the kernels take it: its law code in a module and its vector cp.

    Attributes:
        kind: the law's code in ``kernels`` (0: zero torque).
        params: cp, float64: the encoded reference, the controller's leaves, the kernel
            parameters of the law's model (:mod:`trirotor.simulation.fast.lowering`).
        n_outputs: entries of the output y the run records.
        has_reference: whether the run records a reference r(t).
        kernels: the module.
    """

    kind: int
    params: np.ndarray
    n_outputs: int
    has_reference: bool
    kernels: CompiledModel

    @property
    def name(self) -> str:
        return self.kernels.module.LAW_NAMES[self.kind]

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        """u(t, x) by the kernel (for checks; simulations call it inside the integrator)."""
        x = kernel_array(x)
        n = x.shape[0] - 13
        module = self.kernels.module
        u = np.empty(n)
        module.control(self.kind, float(t), x, self.params, u, module.workspace(n))
        return u


def _import(path: Path, name: str) -> ModuleType:
    """Import the kernel module at ``path`` as ``name``.

    numba's cache records the module's name and imports it when it loads the machine code, so
    the name depends on the key only (the cache folder may move). The same kernels from a second
    folder in one process are a second module object, which takes over the name."""
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot import the kernel module {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


_EXTRA_LAWS: dict[tuple[str, str], Any] = {}
"""Controllers by (law key, law code), whose structures have modules of their own."""


@functools.cache
def _compile(n_rotors: int, reaction: Reaction, rotor_drag: RotorDrag, folder: str,
             extra: tuple[str, ...], code: str) -> CompiledModel:  # fmt: skip
    path = module_path(n_rotors, reaction, rotor_drag, Path(folder), extra, code)
    name = path.stem
    generated = False
    if not path.exists():
        laws = tuple(_EXTRA_LAWS[k, code] for k in extra)
        source, _ = kernel_source(n_rotors, reaction, rotor_drag, laws)
        generated = write_text_once(path, source)  # False: another process wrote it first
    return CompiledModel(n_rotors, reaction, rotor_drag, path, _import(path, name), generated)


def compile_model(
    model: RotorcraftModel | int,
    reaction: Reaction = "physical",
    rotor_drag: RotorDrag = "absolute",
    *,
    controller: Any = None,
) -> CompiledModel:
    """The kernel module for ``model`` (or a rotor count and conventions), generated on first use.

    The module holds the built-in laws; ``controller``, if its structure is not one of them,
    selects a module that holds its law alone (once per structure and law code, ``law_code``).
    numba compiles each kernel on its first call (:meth:`CompiledModel.compiled`); :func:`warm_up`
    does it ahead."""
    from trirotor.simulation.fast.lowering import builtin_keys, law_code, law_key

    if isinstance(model, RotorcraftModel):
        n, reaction, rotor_drag = model.n_inputs, model.reaction, model.rotor_drag
    else:
        n = int(model)
    Conventions(reaction, rotor_drag)  # raises, naming the field and the valid values
    if n < 1:
        raise ValueError(f"n_rotors: must be >= 1, got {n}")
    extra: tuple[str, ...] = ()
    code = ""
    if controller is not None and (key := law_key(controller)) not in builtin_keys(n):
        extra, code = (key,), law_code(controller)  # traced on generation, which refuses
        _EXTRA_LAWS.setdefault((key, code), controller)  # what it cannot
    return _compile(n, reaction, rotor_drag, str(cache_dir().resolve()), extra, code)
