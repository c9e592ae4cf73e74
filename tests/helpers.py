"""Random states and inputs shared by the test modules (one definition each).

Each helper draws from the generator it is given, in a fixed order, so a test that seeds its
generator gets the same numbers on every run; the draw order and the formulas are part of the
helpers' contract (tests compare against bounds found with these numbers).
"""

from __future__ import annotations

import contextlib
import importlib.util
import itertools
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import jax.numpy as jnp
import numpy as np

from trirotor import QuaternionModel, quaternion_state_from_euler_state
from trirotor.analysis.equilibria import find_relative_equilibrium
from trirotor.model.conventions import REACTIONS, ROTOR_DRAGS

ATTITUDES = ("quaternion", "unnormalised", "euler")
CONVENTIONS = list(itertools.product(REACTIONS, ROTOR_DRAGS))
"""Every (reaction, rotor_drag) pair, for parametrized tests."""
UPRIGHT = (np.pi / 4, np.arctan(-1.0 / np.sqrt(2.0)), 0.0)  # body diagonal vertical (Eq. 29)


def hover_speed(airframe) -> float:
    """The rotor speed at which the rotors' thrusts together carry the weight."""
    return float(
        np.sqrt(float(airframe.mass * airframe.gravity) / float(airframe.thrust_coefficients.sum()))
    )


def _rotor_speeds(rng: np.random.Generator, airframe, low: float) -> np.ndarray:
    """Speeds of either sign, between low and 1.5 times the hover speed."""
    n = airframe.n_rotors
    return hover_speed(airframe) * rng.uniform(low, 1.5, size=n) * rng.choice([-1.0, 1.0], size=n)


def random_state(rng: np.random.Generator, airframe, attitude: str = "quaternion") -> np.ndarray:
    """A random state: unit-normal position and velocity, body rates of size about 5, rotor
    speeds of either sign around hover; the attitude is

    - "quaternion": a 16-state quaternion state with |e| off 1 by up to 2 % (drawn first), rotor
      speeds within 0.5 to 1.5 times hover;
    - "unnormalised": a quaternion state with an unit-normal e (|e| != 1: the norm-restoring term
      is exercised), rotor speeds within 0.3 to 1.5 times hover;
    - "euler": a 15-state Euler state (yaw, pitch, roll) away from cos(theta) = 0 (|theta| <= 1.2),
      rotor speeds within 0.5 to 1.5 times hover.
    """
    if attitude == "quaternion":
        e = rng.normal(size=4)
        e *= rng.uniform(0.98, 1.02) / np.linalg.norm(e)
        return np.concatenate(
            [
                rng.normal(size=3),
                rng.normal(size=3),
                e,
                5.0 * rng.normal(size=3),
                _rotor_speeds(rng, airframe, 0.5),
            ]
        )
    if attitude == "unnormalised":
        return np.concatenate(
            [
                rng.normal(size=6),
                rng.normal(size=4),
                rng.normal(size=3) * 5.0,
                _rotor_speeds(rng, airframe, 0.3),
            ]
        )
    if attitude == "euler":
        return np.concatenate(
            [
                rng.normal(size=3),
                rng.normal(size=3),
                [rng.uniform(-np.pi, np.pi), rng.uniform(-1.2, 1.2), rng.uniform(-np.pi, np.pi)],
                rng.normal(size=3) * 5.0,
                _rotor_speeds(rng, airframe, 0.5),
            ]
        )
    raise ValueError(f"attitude: {attitude!r} is not one of {ATTITUDES}")


def random_states(
    rng: np.random.Generator, airframe, count: int, attitude: str = "quaternion"
) -> np.ndarray:
    """count random states, one after the other from rng (an array, one state a row)."""
    return np.array([random_state(rng, airframe, attitude) for _ in range(count)])


def random_torques(rng: np.random.Generator, airframe) -> np.ndarray:
    """Rotor torques of the size of 5000 times the largest rotor drag coefficient."""
    return rng.normal(size=airframe.n_rotors) * 5.0 * float(airframe.rotor_drags.max()) * 1000


def near_hover_state(rng: np.random.Generator, airframe, **conventions) -> np.ndarray:
    """A state near the airframe's spinning hover, moved, tilted and spun up a little."""
    eq = find_relative_equilibrium(QuaternionModel(airframe, **conventions))
    x = np.array(eq.quaternion_state)
    x[0:6] += rng.normal(size=6) * 0.2
    e = x[6:10] + rng.normal(size=4) * 0.05
    x[6:10] = e / np.linalg.norm(e)
    x[10:13] += rng.normal(size=3)
    return x


def spinning_start(af):
    """Upright, tumbling slowly, rotors at hover speed: a 16-state quaternion state."""
    hover = np.sqrt(0.98 / (np.sqrt(3.0) * 1.5e-7))
    xe = jnp.concatenate(
        [
            jnp.array([0.1, -0.2, 0.3, 0.5, -0.4, 0.2]),
            jnp.asarray(UPRIGHT),
            jnp.array([0.3, -0.2, 0.5]),
            jnp.full(af.n_rotors, hover),
        ]
    )
    return xe, quaternion_state_from_euler_state(xe)


@contextlib.contextmanager
def user_module(path: Path, source: str) -> Iterator[ModuleType]:
    """``source`` written to ``path`` and imported as a new module of the file's name, as a user's
    file is by another process; in ``sys.modules`` while the block runs."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(source)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        del sys.modules[path.stem]


SUPERVISOR_KERNELS = "quadrotor-supervisor-kernels"
"""The xdist group of the tests that fly the quadrotor's supervised law on numba (one kernel
module, compiled by the first of them): in one worker, so that the other does not wait idle on
the module's lock (~40 s) but goes on with other tests."""
