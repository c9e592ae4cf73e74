"""The state equations: input-affine structure, state layout, conventions, the symbolic model's
export; their twins (Euler vs quaternion, sympy vs numeric) are in tests/twins/test_models.py."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from tests.helpers import random_state
from trirotor import (
    EulerModel,
    QuaternionModel,
    preset,
    quaternion_state_from_euler_state,
)
from trirotor.model.conventions import Conventions
from trirotor.model.symbolic import derive_euler_model, has_trirotor_layout


def test_state_layout_and_shape_errors():
    af = preset("paper")
    qm, em = QuaternionModel(af), EulerModel(af)
    assert (qm.n_states, em.n_states) == (16, 15)
    assert qm.state_names[6:10] == ("e0", "e1", "e2", "e3")
    assert em.state_names[12:] == ("Omega_1", "Omega_2", "Omega_3")
    with pytest.raises(ValueError, match=r"x: expected a state of shape \(16,\)"):
        qm.F(jnp.zeros(15), jnp.zeros(3))
    with pytest.raises(ValueError, match="u: expected 3 motor torques"):
        em.F(jnp.zeros(15), jnp.zeros(4))
    with pytest.raises(ValueError, match="reaction: must be one of"):
        QuaternionModel(af, reaction="newton")
    with pytest.raises(ValueError, match="rotor_drag: must be one of"):
        QuaternionModel(af, rotor_drag="viscous")


def test_conventions_are_one_frozen_validated_value():
    c = Conventions("paper", "relative")
    assert c == Conventions(reaction="paper", rotor_drag="relative") and hash(c) == hash(
        Conventions("paper", "relative")
    )
    assert Conventions() == Conventions("physical", "absolute")
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.reaction = "physical"
    with pytest.raises(ValueError, match=r"reaction: must be one of \('physical', 'paper'\)"):
        Conventions(reaction="newton")
    with pytest.raises(ValueError, match=r"rotor_drag: must be one of \('absolute', 'relative'\)"):
        Conventions(rotor_drag="viscous")
    with pytest.raises(ValueError, match="reaction: must be one of"):
        derive_euler_model(reaction="newton")
    af = preset("paper")
    qm = QuaternionModel(af, reaction="paper", rotor_drag="relative")
    assert qm.conventions == c and qm.reaction == "paper" and qm.rotor_drag == "relative"
    em = qm.euler()
    assert isinstance(em, EulerModel) and em.conventions == c and em.airframe is af
    assert em.euler() is em and qm.quaternion() is qm and em.quaternion().conventions == c
    assert EulerModel.from_conventions(af, c).conventions == c


def test_symbolic_model_exports_latex_and_rejects_other_layouts():
    lagrange = derive_euler_model()
    tex = lagrange.latex()
    assert tex.startswith("\\begin{align*}") and tex.endswith("\\end{align*}")
    assert "J_{p1}" in tex and "\\dot{\\Omega}_{1}" in tex
    assert has_trirotor_layout(preset("paper")) and not has_trirotor_layout(preset("quadrotor"))
    with pytest.raises(ValueError, match="the model has 3 rotors, the airframe 4"):
        lagrange.parameter_values(preset("quadrotor"))
    three = preset("hexarotor")
    three = dataclasses.replace(three, rotors=three.rotors[:3])
    with pytest.raises(ValueError, match="not the paper's trirotor layout"):
        lagrange.parameter_values(three)


def test_reaction_conventions_differ_by_the_extra_torque(rng):
    """The paper's Eq. 2 adds exactly -A tau to J_r omega_dot (the input matrix doubles)."""
    af = preset("paper")
    x = quaternion_state_from_euler_state(jnp.asarray(random_state(rng, af, "euler")))
    g_phys = QuaternionModel(af).g(x)
    g_paper = QuaternionModel(af, reaction="paper").g(x)
    A = np.asarray(af.axes).T
    np.testing.assert_allclose(
        np.asarray(g_phys[10:13]), -np.linalg.solve(np.asarray(af.inertia), A), rtol=1e-13
    )
    np.testing.assert_allclose(
        np.asarray(g_paper[10:13]), 2 * np.asarray(g_phys[10:13]), rtol=1e-13
    )
