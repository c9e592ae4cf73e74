"""The degraded quadrotor's spinning hover (rotors 1 and 3 stopped, analysis/failure.py) is a
relative equilibrium of the MuJoCo model of the same vehicle, to the tolerance of the MuJoCo
hover test in test_benchmark_baselines.py; its spin is about gravity (Mueller and D'Andrea)."""

from __future__ import annotations

import numpy as np

from benchmarks import measure
from benchmarks.mujoco_baseline import MujocoVehicle
from benchmarks.numpy_model import rotation_matrix
from trirotor import EulerModel, preset
from trirotor.analysis.failure import analyze_failure


def test_degraded_quadrotor_hover_is_a_mujoco_relative_equilibrium():
    af = preset("quadrotor")
    a = analyze_failure(EulerModel(af), [1, 3])
    hover = a.flown
    assert hover is a.relaxed_hover
    eq = hover.equilibrium
    x0, rate = eq.quaternion_state, eq.yaw_rate
    torques = np.where([False, True, False, True], eq.torques, 0.0)  # stopped motors: exactly 0
    dt, n = 1e-3, 1000
    run = MujocoVehicle(af, dt).run(x0, torques, n, save_every=100)
    t = np.arange(0, n + 1, 100) * dt
    # expected: position and rates held, body turned by Rz(psi_dot* t) about the vertical
    half = 0.5 * rate * t
    turn = np.stack([np.cos(half), 0 * t, 0 * t, np.sin(half)], axis=1)
    e0 = x0[6:10]
    e = np.array([_multiply(q, e0) for q in turn])
    x_ref = np.tile(x0, (len(t), 1))
    x_ref[:, 6:10] = e
    assert measure.state_errors(run.x, x_ref)["error"] < 1e-9
    # MuJoCo's own angular velocity, in the world, is vertical: the spin is about gravity
    w = rotation_matrix(run.x[-1, 6:10]) @ run.x[-1, 10:13]
    assert abs(rate) > 100.0 and np.linalg.norm(w[:2]) < 1e-12 * abs(w[2])


def _multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p q (scalar first)."""
    w1, v1, w2, v2 = p[0], p[1:], q[0], q[1:]
    return np.concatenate([[w1 * w2 - v1 @ v2], w1 * v2 + w2 * v1 + np.cross(v1, v2)])
