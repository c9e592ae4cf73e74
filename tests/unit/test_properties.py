"""Property-based checks (hypothesis): exact TOML round trips and rotation consistency."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from trirotor import Airframe, Rotor, airframe_from_toml, airframe_to_toml
from trirotor.model.rotation import (
    quaternion_from_euler,
    rotation_matrix_from_euler,
    rotation_matrix_from_quaternion,
)

positive = st.floats(min_value=1e-9, max_value=1e3, allow_nan=False, allow_infinity=False)
nonnegative = st.floats(min_value=0.0, max_value=1e3, allow_nan=False, allow_infinity=False)
coordinate = st.floats(min_value=-10.0, max_value=10.0, allow_nan=False, allow_infinity=False)
axis = st.lists(coordinate, min_size=3, max_size=3).filter(lambda a: np.linalg.norm(a) > 1e-3)


@st.composite
def airframes(draw):
    # second moments a, b, c of a mass distribution give a rigid-body inertia (b+c, a+c, a+b);
    # the rotors' spin inertia is kept below min(a, b, c) / 10 so the locked vehicle stays rigid
    a, b, c = draw(st.lists(st.floats(1e-5, 1.0), min_size=3, max_size=3))
    moments = [b + c, a + c, a + b]
    smallest = min(a, b, c)
    rotors = [
        Rotor(
            position=draw(st.lists(coordinate, min_size=3, max_size=3)),
            axis=draw(axis),
            thrust_coefficient=draw(nonnegative),
            spin_inertia=draw(st.floats(1e-12, smallest / 10)),
            drag=draw(nonnegative),
            handedness=draw(st.sampled_from([1, -1])),
        )
        for _ in range(draw(st.integers(1, 6)))
    ]
    return Airframe(
        mass=draw(positive),
        inertia=np.diag(moments),
        body_drag=np.diag(draw(st.lists(nonnegative, min_size=3, max_size=3))),
        rotors=rotors,
        gravity=draw(nonnegative),
        name=draw(st.text(min_size=1, max_size=20)),
    )


@settings(max_examples=40, deadline=None)
@given(airframes())
def test_any_valid_airframe_round_trips_exactly(af):
    text = airframe_to_toml(af)
    back = airframe_from_toml(text)
    assert back.to_dict() == af.to_dict()
    assert airframe_to_toml(back) == text


angle = st.floats(min_value=-3.0, max_value=3.0, allow_nan=False)


@settings(max_examples=50, deadline=None)
@given(angle, st.floats(min_value=-1.5, max_value=1.5), angle)
def test_quaternion_and_euler_rotations_agree(phi, theta, psi):
    eta = jnp.array([phi, theta, psi])
    R = np.asarray(rotation_matrix_from_euler(eta))
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(
        np.asarray(rotation_matrix_from_quaternion(quaternion_from_euler(eta))), R, atol=1e-14
    )
