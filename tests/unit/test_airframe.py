"""Airframe: presets, validation messages, TOML round trip, pytree behaviour."""

from __future__ import annotations

import dataclasses
import re
import tomllib
from importlib import resources

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import tomli_w

from trirotor import (
    PRESETS,
    Airframe,
    AirframeError,
    QuaternionModel,
    Rotor,
    airframe_from_toml,
    airframe_to_toml,
    load_airframe,
    preset,
    resolve_airframe,
    save_airframe,
)


def rotor(**overrides):
    kw = dict(
        position=[0.1, 0.0, 0.0],
        axis=[0.0, 0.0, 1.0],
        thrust_coefficient=1e-7,
        spin_inertia=1e-6,
        drag=1e-6,
    )
    kw.update(overrides)
    return Rotor(**kw)


def airframe(**overrides):
    kw = dict(mass=0.1, inertia=np.eye(3) * 1e-3, body_drag=np.eye(3) * 1e-3, rotors=[rotor()])
    kw.update(overrides)
    return Airframe(**kw)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_toml_round_trip_is_exact(name, tmp_path):
    a = preset(name)
    text = airframe_to_toml(a)
    b = airframe_from_toml(text)
    assert b.to_dict() == a.to_dict()
    assert airframe_to_toml(b) == text
    path = save_airframe(a, tmp_path / f"{name}.toml")
    assert load_airframe(path).to_dict() == a.to_dict()
    assert resolve_airframe(str(path)).to_dict() == a.to_dict()


_PRESET_FILES = sorted(
    (
        f
        for f in resources.files("trirotor.model").joinpath("airframes").iterdir()
        if f.name.endswith(".toml")
    ),
    key=lambda f: f.name,
)


def test_presets_are_the_shipped_files():
    assert sorted(f.name.removesuffix(".toml") for f in _PRESET_FILES) == sorted(PRESETS)


def _commented(lines, i):
    """Whether the nearest non-blank line above line i is a comment."""
    above = [line for line in lines[:i] if line.strip()]
    return bool(above) and above[-1].lstrip().startswith("#")


@pytest.mark.parametrize("file", _PRESET_FILES, ids=lambda f: f.name)
def test_shipped_preset_file_loads_round_trips_and_is_sourced(file):
    """Each preset file validates, is exactly the schema airframe_to_toml writes (comments and
    layout aside), round-trips bit for bit, and sources every number in a comment."""
    name = file.name.removesuffix(".toml")
    text = file.read_text(encoding="utf-8")
    a = airframe_from_toml(text, source=file.name)  # the constructors validate
    assert a.name == name
    with resources.as_file(file) as path:
        assert load_airframe(path).to_dict() == a.to_dict()
    assert preset(name).to_dict() == a.to_dict()
    # No normalisation on load (unit axes, integer handedness, key order): the file's data is
    # what airframe_to_toml writes.
    assert tomli_w.dumps(tomllib.loads(text)) == airframe_to_toml(a)
    b = airframe_from_toml(airframe_to_toml(a))
    assert b.name == a.name
    assert jax.tree.structure(b) == jax.tree.structure(a)
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        assert np.asarray(x).tobytes() == np.asarray(y).tobytes()
    # Provenance: a comment header, a comment above every top-level number and every rotor table.
    lines = text.splitlines()
    assert lines[0].startswith("#"), f"{file.name}: no comment header"
    numeric = {"mass", "gravity", "inertia", "body_drag"}
    keys = [i for i, line in enumerate(lines) if re.match(r"(\w+)\s*=", line)]
    tables = [i for i, line in enumerate(lines) if line.strip() == "[[rotors]]"]
    top = [i for i in keys if not tables or i < tables[0]]
    assert {lines[i].split("=")[0].strip() for i in top} >= numeric
    assert len(tables) == a.n_rotors
    for i in [i for i in top if lines[i].split("=")[0].strip() in numeric] + tables:
        assert _commented(lines, i), f"{file.name}:{i + 1}: no comment above {lines[i]!r}"


def test_paper_preset_matches_table_3_and_eq_2():
    a = preset("paper")
    assert a.n_rotors == 3
    assert float(a.mass) == 0.10 and float(a.gravity) == 9.8
    np.testing.assert_array_equal(np.linalg.norm(a.positions, axis=1), [0.15] * 3)
    # Eq. 2: rotor 2 gives a moment about x, rotor 3 about y, rotor 1 about z.
    moments = np.cross(np.asarray(a.positions), np.asarray(a.axes))
    np.testing.assert_allclose(moments, 0.15 * np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]]))
    # mutually skew rotor axes: no two lines intersect and no two are parallel
    P, A = np.asarray(a.positions), np.asarray(a.axes)
    for i in range(3):
        for j in range(i + 1, 3):
            n = np.cross(A[i], A[j])
            assert np.linalg.norm(n) > 0.5 and abs((P[j] - P[i]) @ n) > 0.1


def test_quadrotor_and_hexarotor_layouts():
    for name, n in (("quadrotor", 4), ("hexarotor", 6)):
        a = preset(name)
        assert a.n_rotors == n
        assert sorted(r.handedness for r in a.rotors) == [-1] * (n // 2) + [1] * (n // 2)
        np.testing.assert_allclose(np.asarray(a.positions).sum(axis=0), 0.0, atol=1e-15)


@pytest.mark.parametrize(
    ("make", "field", "valid"),
    [
        (lambda: airframe(mass=0.0), "mass", "> 0"),
        (lambda: airframe(mass=-1.0), "mass", "> 0"),
        (lambda: airframe(mass=float("nan")), "mass", "finite"),
        (lambda: airframe(gravity=float("inf")), "gravity", "finite"),
        (lambda: airframe(gravity=-9.8), "gravity", ">= 0"),
        (lambda: airframe(inertia=[[1, 0.1, 0], [0, 1, 0], [0, 0, 1]]), "inertia", "symmetric"),
        (lambda: airframe(inertia=np.diag([1.0, 1.0, -1.0])), "inertia", "positive definite"),
        (lambda: airframe(inertia=np.diag([1.0, 1.0, 3.0])), "inertia", "triangle inequality"),
        (lambda: airframe(inertia=np.eye(2)), "inertia", "shape (3, 3)"),
        (lambda: airframe(body_drag=np.diag([1.0, -1.0, 1.0])), "body_drag", "semidefinite"),
        (lambda: airframe(body_drag=[[0, 1, 0], [0, 0, 0], [0, 0, 0]]), "body_drag", "symmetric"),
        (lambda: airframe(rotors=[]), "rotors", "at least one rotor"),
        (lambda: rotor(axis=[0.0, 0.0, 0.0]), "rotor.axis", "non-zero"),
        (lambda: rotor(axis=[0.0, float("nan"), 1.0]), "rotor.axis", "finite"),
        (lambda: rotor(position=[0.0, float("inf"), 1.0]), "rotor.position", "finite"),
        (lambda: rotor(thrust_coefficient=-1e-7), "rotor.thrust_coefficient", ">= 0"),
        (lambda: rotor(spin_inertia=0.0), "rotor.spin_inertia", "> 0"),
        (lambda: rotor(drag=float("nan")), "rotor.drag", "finite"),
        (lambda: rotor(handedness=0), "rotor.handedness", "+1 or -1"),
    ],
)
def test_validation_names_field_and_range(make, field, valid):
    with pytest.raises(AirframeError) as info:
        make()
    message = str(info.value)
    assert message.startswith(field + ":"), message
    assert valid in message


def test_axis_is_normalised():
    r = rotor(axis=[1.0, 1.0, 1.0])
    np.testing.assert_allclose(np.asarray(r.axis), np.ones(3) / np.sqrt(3.0), rtol=1e-15)


def _toml_with(edit):
    data = preset("paper").to_dict()
    edit(data)
    import tomli_w

    return tomli_w.dumps(data)


@pytest.mark.parametrize(
    ("edit", "fragment"),
    [
        (lambda d: d.update(colour="red"), "unknown key(s) ['colour']"),
        (lambda d: d.pop("mass"), "missing key(s) ['mass']"),
        (lambda d: d["rotors"][1].update(pitch=3), "rotors[1]: unknown key(s) ['pitch']"),
        (lambda d: d["rotors"][2].pop("drag"), "rotors[2]: missing key(s) ['drag']"),
        (lambda d: d["rotors"][0].update(axis=[0, 0, 0]), "rotors[0].axis: must be a non-zero"),
        (lambda d: d.update(rotors=[]), "rotors: an airframe needs at least one rotor"),
        (lambda d: d.update(mass="heavy"), "mass: expected numbers"),
    ],
)
def test_toml_errors_name_the_key(edit, fragment):
    with pytest.raises(AirframeError) as info:
        airframe_from_toml(_toml_with(edit), source="file.toml")
    assert fragment in str(info.value)


def test_unparsable_toml_and_missing_file(tmp_path):
    with pytest.raises(AirframeError, match=r"bad\.toml: not valid TOML"):
        airframe_from_toml("mass = = 1", source="bad.toml")
    with pytest.raises(AirframeError, match="cannot read airframe file"):
        load_airframe(tmp_path / "absent.toml")
    with pytest.raises(AirframeError, match="valid presets are"):
        preset("octocopter")
    with pytest.raises(AirframeError, match="neither a preset"):
        resolve_airframe("octocopter")


def test_save_is_atomic_and_leaves_nothing_on_failure(tmp_path, monkeypatch):
    path = tmp_path / "a.toml"
    save_airframe(preset("paper"), path)
    before = path.read_text()

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr("os.replace", boom)
    with pytest.raises(OSError, match="disk full"):
        save_airframe(preset("quadrotor"), path)
    assert path.read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.toml"]


def test_airframe_is_a_frozen_pytree_that_vmaps():
    a = preset("paper")
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.mass = 1.0
    heavier = eqx.tree_at(lambda af: af.mass, a, jnp.asarray(0.2))
    assert float(heavier.mass) == 0.2 and float(a.mass) == 0.1
    masses = jnp.array([0.05, 0.1, 0.2])
    batch = eqx.tree_at(lambda af: af.mass, a, masses)
    x = jnp.zeros(16).at[6].set(1.0).at[13:].set(1500.0)

    def z_acc(af):
        return QuaternionModel(af).f(x)[5]

    acc = jax.vmap(z_acc, in_axes=(_mass_axes(a),))(batch)
    thrust = float(a.thrust_coefficients[1]) * 1500.0**2  # rotor 2 pushes along body z
    np.testing.assert_allclose(np.asarray(acc), thrust / np.asarray(masses) - 9.8, rtol=1e-12)


def _mass_axes(a):
    """vmap axes: batch the mass only."""
    axes = jax.tree_util.tree_map(lambda _: None, a)
    return eqx.tree_at(lambda af: af.mass, axes, 0, is_leaf=lambda x: x is None)


def test_unnamed_airframes_share_one_structure():
    """Names are labels: stripped, two airframes of one layout have equal pytree structure (one
    JAX compile), while every number is kept."""
    from trirotor.model.airframe import unnamed

    paper, stable = preset("paper"), preset("stable")
    assert jax.tree.structure(paper) != jax.tree.structure(stable)
    a, b = unnamed((paper, stable))
    assert a.name == b.name == ""
    assert jax.tree.structure(a) == jax.tree.structure(b)
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(paper), strict=True):
        assert np.array_equal(x, y)
    assert paper.name == "paper"  # the input is not changed
