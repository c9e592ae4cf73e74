"""A law edited in its file after its kernel was cached runs as edited on the fast path: the
generated module is keyed on the law's code (``law_code``), not only on its structure."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from tests.helpers import user_module
from trirotor import QuaternionModel, preset
from trirotor.control.references import SetPoint
from trirotor.simulation.fast import compile_model

LAW = """
import numpy as np
from trirotor.control.base import Controller, Law
from trirotor.control.references import Reference


class Push(Controller):
    reference: Reference | None
    gain: np.ndarray

    def law(self, xp, t, x, signals):
        return Law(M=None, w={torques}, y=x[0:3])
"""


@pytest.mark.slow  # two kernel modules generated, the control entry of each compiled (~10 s)
def test_an_edited_law_runs_as_edited_on_the_kernels(tmp_path, kernel_cache):
    model = QuaternionModel(preset("paper"))
    path = tmp_path / "user_laws.py"
    x = np.zeros(16)
    x[6], x[13:] = 1.0, [300.0, 310.0, 320.0]
    paths = []
    for torques, expected in (
        ("self.gain * x[13:]", x[13:]),
        ("-2.0 * self.gain * x[13:]", -2 * x[13:]),
    ):
        with user_module(path, LAW.format(torques=torques)) as m:  # the user edits the file
            push = m.Push(reference=SetPoint([0.0, 0.0, 0.0]), gain=np.ones(3))
            kernels = compile_model(model, controller=push)
            np.testing.assert_array_equal(kernels.lower(push)(0.0, x), expected)
            control = list(kernels.module.control.overloads)  # a JAX state: the same signature
            np.testing.assert_array_equal(kernels.lower(push)(0.0, jnp.asarray(x)), expected)
            assert list(kernels.module.control.overloads) == control
            np.testing.assert_array_equal(np.asarray(push(0.0, x)), expected)  # as in JAX
        paths.append(kernels.path)
    assert paths[0] != paths[1] and paths[0].parent == paths[1].parent == kernel_cache
