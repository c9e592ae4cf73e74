"""A fast CPU simulation path: sympy-generated numba kernels behind ``simulate(backend="numba")``.

- :func:`compile_model`: the kernel module of a rotor count and conventions, generated from the
  Newton-Euler equations (:mod:`trirotor.model.newton_euler`) with sympy, cached on disk
  (``~/.cache/trirotor/kernels`` or ``$TRIROTOR_CACHE_DIR``) and compiled once by numba for every
  airframe of that shape (the airframe is the run-time vector :func:`parameter_vector`, followed
  by the kernels' parameter-only subexpressions: ``CompiledModel.parameters``).
- :func:`lower`: a controller object as a kernel kind and a parameter vector.
- :func:`simulate_numba` (what ``simulate(..., backend="numba")`` calls): RK4, Dormand-Prince 5(4)
  or Tsit5, fixed or adaptive, with the reference simulator's events, batches in parallel.

See docs/fast.md for the design and measured figures.
"""

from trirotor.model.parameters import parameter_names, parameter_vector
from trirotor.simulation.fast.kernels import CompiledModel, cache_dir, compile_model
from trirotor.simulation.fast.lowering import LoweredController, lower
from trirotor.simulation.fast.simulate import simulate_numba, warm_up

__all__ = [
    "CompiledModel",
    "LoweredController",
    "cache_dir",
    "compile_model",
    "lower",
    "parameter_names",
    "parameter_vector",
    "simulate_numba",
    "warm_up",
]
