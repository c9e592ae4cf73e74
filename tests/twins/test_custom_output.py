"""Output zeroing of a user's output on both backends, and every number of a law in its kernel.

examples/custom_output.py flies altitude + roll + pitch (relative degree (3, 2, 2)) in JAX and on
the numba fast path; the two runs must agree to 1e-9. The lowering test perturbs each array leaf
of each law in turn and checks that the generated kernel's u follows the JAX law's: a leaf the
kernel ignored would leave its u unchanged while the JAX u moves.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from trirotor.simulation.fast import compile_model

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "custom_output.py"

# One worker runs the module (xdist_group): its first test compiles the example law's kernel
# module, and a test in the other worker would wait on the module's lock meanwhile.
pytestmark = pytest.mark.xdist_group("custom-output-kernels")


@pytest.fixture(scope="module")
def example():
    spec = importlib.util.spec_from_file_location("custom_output", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_custom_output_flies_on_both_backends(example, capsys):
    result = example.main(duration=2.0)
    assert result["degrees"] == (3, 2, 2)
    assert result["status"] == ("completed", "completed")
    assert result["largest_state_difference"] < 1e-9
    assert "largest state difference between the backends" in capsys.readouterr().out


def _perturbed(controller, index, rng, is_leaf):
    leaves, treedef = jax.tree.flatten(controller, is_leaf=is_leaf)
    leaf = np.array(leaves[index], dtype=float)
    leaves[index] = jnp.asarray(leaf + rng.normal(size=leaf.shape) * (0.1 + 0.1 * np.abs(leaf)))
    return jax.tree.unflatten(treedef, leaves)


@pytest.mark.slow  # compiles a kernel module for the example's law (~25 s)
def test_every_number_of_a_law_reaches_its_kernel(example, rng):
    """Each number of the law (every array leaf but the reference and the model, which are
    lowered apart) perturbed in turn: the kernel's u equals the JAX law's."""
    from trirotor.simulation.fast.lowering import kept_leaf

    model, controller, x0 = example.design()
    kernels = compile_model(model, controller=controller)
    leaves = jax.tree.leaves(controller, is_leaf=kept_leaf)
    numbers = [i for i, leaf in enumerate(leaves) if not kept_leaf(leaf)]
    assert numbers, "the law has numbers to lower"
    law = eqx.filter_jit(lambda c, t, x: c(t, x))
    scale = np.r_[np.full(6, 0.1), np.full(4, 0.01), np.full(3, 0.1), np.full(3, 10.0)]
    x = x0 + rng.normal(size=x0.shape) * scale
    for index in numbers:
        changed = _perturbed(controller, index, rng, kept_leaf)
        u_jax = np.asarray(law(changed, jnp.asarray(0.7), jnp.asarray(x)))
        u_fast = kernels.lower(changed)(0.7, x)
        assert not np.allclose(u_jax, np.asarray(law(controller, 0.7, jnp.asarray(x))))
        np.testing.assert_allclose(u_fast, u_jax, rtol=1e-9, atol=1e-9 * np.abs(u_jax).max())
