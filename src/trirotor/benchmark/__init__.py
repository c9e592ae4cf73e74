"""Baselines for the simulation benchmark (issue #7).

- :mod:`trirotor.benchmark.numpy_baseline`: the vehicle and the two benchmark control laws
  written directly in numpy, integrated by a plain Python RK4 loop or by
  :func:`scipy.integrate.solve_ivp`.
- :mod:`trirotor.benchmark.mujoco_baseline`: the same vehicle as a MuJoCo model (MJCF generated
  from an :class:`~trirotor.model.airframe.Airframe`), open loop. Needs the optional ``mujoco``
  package (``pip install trirotor[bench]``); it is imported only when this module is.
- :mod:`trirotor.benchmark.measure`: timing and accuracy measurements of each baseline against a
  tight-tolerance reference trajectory of :func:`trirotor.simulation.simulate`, as plain dicts.

Nothing here is imported by ``import trirotor.benchmark``; import the submodules.
"""

__all__ = ["measure", "mujoco_baseline", "numpy_baseline"]
