"""Shared test fixtures. Importing trirotor enables float64 in JAX.

The random states and inputs the modules share are in tests/helpers.py.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trirotor  # noqa: F401  (enables float64)
from trirotor.jax_cache import JAX_CACHE_ENV, enable_jax_cache

jax.config.update("jax_enable_x64", True)

_RUN_FOLDER = "TRIROTOR_TEST_RUN_FOLDER"


def _run_folder() -> Path:
    """A folder of this test run, shared by the controller and its xdist workers."""
    return Path(os.environ[_RUN_FOLDER])


def pytest_configure(config: pytest.Config) -> None:
    """The run's folder (made by the controller, inherited by the workers it starts), and in it
    JAX's persistent compilation cache and the numba kernel cache of every test, in and out of
    process: a kernel or computation one worker compiled, the other loads. Empty at the start of
    each run, so nothing is carried from an earlier run. One kernel folder for the whole run, so
    that no process holds two copies of one kernel module (same name, two folders): a worker
    that did once failed inside numba's boxing ("'descr' is NULL"), not reproduced since."""
    if not hasattr(config, "workerinput"):
        os.environ[_RUN_FOLDER] = tempfile.mkdtemp(prefix="trirotor-tests-")
        (_run_folder() / "kernels").mkdir()
    os.environ[JAX_CACHE_ENV] = str(_run_folder() / "jax")  # the CLI's, in and out of process
    os.environ["TRIROTOR_CACHE_DIR"] = str(_run_folder() / "kernels")
    enable_jax_cache()


LOOP_CASE = {"name": "paper", "reaction": "physical", "rotor_drag": "absolute"}
"""The case of an agreement matrix that the developer's loop keeps (``matrix`` marker)."""


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """A test marked ``matrix`` runs every case in the full suite, and in the developer's loop
    (``-m "not slow"``) only its loop case: ``LOOP_CASE`` updated by the marker's keywords,
    compared on the parameters the test has."""
    for item in items:
        marker = item.get_closest_marker("matrix")
        if marker is None or not hasattr(item, "callspec"):
            continue
        loop = LOOP_CASE | marker.kwargs
        params = item.callspec.params
        if any(params[k] != v for k, v in loop.items() if k in params):
            item.add_marker(pytest.mark.slow)


def pytest_unconfigure(config: pytest.Config) -> None:
    if not hasattr(config, "workerinput"):
        shutil.rmtree(os.environ.pop(_RUN_FOLDER), ignore_errors=True)


def smooth_torques(
    seed: int, n: int, mean: np.ndarray | float, amplitude: float
) -> Callable[[jax.Array], jax.Array]:
    """A smooth, reproducible random torque history u(t) = mean + sum of three sines per motor."""
    rng = np.random.default_rng(seed)
    amp = jnp.asarray(amplitude * rng.uniform(0.3, 1.0, size=(3, n)))
    freq = jnp.asarray(rng.uniform(0.5, 4.0, size=(3, n)))
    phase = jnp.asarray(rng.uniform(0.0, 2 * np.pi, size=(3, n)))
    mean = jnp.broadcast_to(jnp.asarray(mean, dtype=float), (n,))

    def u(t: jax.Array) -> jax.Array:
        return mean + jnp.sum(amp * jnp.sin(2 * jnp.pi * freq * t + phase), axis=0)

    return u


def integrate(
    rhs: Callable[[jax.Array, jax.Array], jax.Array],
    y0: jax.Array,
    t1: float,
    *,
    n_save: int = 41,
    rtol: float = 1e-12,
    atol: float = 1e-12,
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate y' = rhs(t, y) on [0, t1] with an 8th-order adaptive solver; (ts, ys)."""
    ts = jnp.linspace(0.0, t1, n_save)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(lambda t, y, args: rhs(t, y)),
        diffrax.Dopri8(),
        t0=0.0,
        t1=t1,
        dt0=1e-4,
        y0=y0,
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        max_steps=200_000,
    )
    return np.asarray(sol.ts), np.asarray(sol.ys)


def without_thrust(airframe, *, drag: bool = True):
    """The airframe with every thrust coefficient zero (and, with drag=False, no rotor drag):
    degenerate on purpose, so without the warning a degenerate airframe gives."""
    import dataclasses
    import warnings

    from trirotor import Rotor
    from trirotor.model.degeneracy import DegenerateAirframeWarning

    rotors = [
        Rotor(
            position=r.position,
            axis=r.axis,
            thrust_coefficient=0.0,
            spin_inertia=r.spin_inertia,
            drag=r.drag if drag else 0.0,
            handedness=r.handedness,
        )
        for r in airframe.rotors
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DegenerateAirframeWarning)
        return dataclasses.replace(airframe, rotors=tuple(rotors))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261212)


@pytest.fixture(scope="session")
def kernel_cache() -> Path:
    """This test run's numba kernel cache (``$TRIROTOR_CACHE_DIR`` of every test, set in
    pytest_configure), shared by its xdist workers: empty at the start of the run, so every
    kernel is generated and compiled from nothing once per run."""
    return Path(os.environ["TRIROTOR_CACHE_DIR"])
