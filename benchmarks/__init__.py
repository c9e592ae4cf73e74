"""The simulation benchmark (issue #7): `trirotor bench`, its baselines and measurements.

It lives in the repository, outside the installed package (the wheel ships only
``src/trirotor``); import it from a checkout's root (``pytest`` and ``trirotor bench`` do).

- :mod:`benchmarks.numpy_model`: the vehicle written directly in numpy, integrated by a plain
  Python RK4 loop or by :func:`scipy.integrate.solve_ivp`;
- :mod:`benchmarks.numpy_baseline`: the two benchmark control laws in numpy and their closed
  loops with that vehicle;
- :mod:`benchmarks.mujoco_baseline`: the same vehicle as a MuJoCo model (MJCF generated from an
  :class:`~trirotor.model.airframe.Airframe`), open loop. Needs the optional ``mujoco`` package
  (``pip install -e .[bench]``); it is imported only when this module is;
- :mod:`benchmarks.measure`: timing and accuracy of the closed-loop baselines against a
  tight-tolerance reference trajectory of :func:`trirotor.simulation.simulate`, as plain dicts;
  :mod:`benchmarks.open_loop` the same for the open-loop case (MuJoCo);
- :mod:`benchmarks.suite`: the fast path against all of them, in one run;
- :mod:`benchmarks.run`: the entry point (``python benchmarks/run.py``, ``trirotor bench``): runs
  the suite, writes bench.md and bench.json; :mod:`benchmarks.baselines`: the baselines alone.

Nothing here is imported by ``import benchmarks``; import the submodules.
"""

__all__ = [
    "baselines",
    "measure",
    "mujoco_baseline",
    "numpy_baseline",
    "numpy_model",
    "open_loop",
    "run",
    "suite",
]
