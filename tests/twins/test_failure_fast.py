"""The fault, supervisor and recovery laws run on the numba backend as on JAX (one definition,
traced): quadrotor hover, rotor 1 stopped at 0.5 s, switch at 0.55 s."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from tests.helpers import SUPERVISOR_KERNELS
from trirotor import QuaternionModel, preset
from trirotor.control.faults import Faulted, Supervisor, stopped_motors
from trirotor.control.recovery import recovery_hover
from trirotor.control.relaxed_hover import relaxed_hover
from trirotor.simulation import simulate


@pytest.mark.slow  # compiles a kernel module for the new law structure (~40 s here)
@pytest.mark.xdist_group(SUPERVISOR_KERNELS)
def test_faulted_supervisor_numba_equals_jax(kernel_cache):
    """The recovery's default 8 x 4 table, as the examples fly it. At rtol 1e-12: at the default
    1e-8 both backends are some 4e-6 (of each state's range) from the tight solution after the
    switch, and a step accepted on one and rejected on the other shows as a 1e-6 difference;
    at 1e-12 they agree to 2e-10."""
    q = QuaternionModel(preset("quadrotor"))
    nominal = relaxed_hover(q)
    recovery = recovery_hover(q, [1]).controller
    sup = Supervisor(
        reference=nominal.controller.reference,
        nominal=nominal.controller,
        recovery=recovery,
        switch_time=jnp.asarray(0.55),
    )
    law = Faulted(sup, stopped_motors(4, [1], 0.5))
    x0 = nominal.equilibrium.quaternion_state
    tight = {"rtol": 1e-12, "atol": 1e-14}
    runs = [
        simulate(q, law, x0, (0.0, 0.6), saveat=61, rotor_margin=1e-12, backend=b, **tight)
        for b in ("jax", "numba")
    ]
    assert [r.status for r in runs] == ["completed", "completed"]
    a, b = (np.asarray(r.x) for r in runs)
    assert np.abs(a[:, 13] - a[0, 13]).max() > 100.0  # rotor 1 did spin down
    scale = np.abs(a).max(axis=0) + 1e-3
    assert np.max(np.abs(a - b) / scale) < 1e-8
    u = np.asarray(runs[1].u)[-1]
    assert u[0] == 0.0  # rotor 1 failed
    # rotor 3, stopped on purpose, is braked to rotor 1's speed: tau_3 = -(J_p / 0.02 s) (s_3 - s_1)
    J_p = float(q.airframe.spin_inertias[2])
    np.testing.assert_allclose(u[2], -(J_p / 0.02) * (b[-1, 15] - b[-1, 13]), rtol=1e-9)
