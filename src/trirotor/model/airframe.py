"""Airframe description: the rigid body and its rotors, validation, TOML files, presets.

An :class:`Airframe` is a frozen JAX pytree, so ``jax.vmap`` over its parameters is free and
variants are made with ``dataclasses.replace`` or ``eqx.tree_at``, never by mutation. Units are SI.

Conventions (paper Sec. 2, Eq. 1-4, 10, 13):

- the body frame Sigma_r has its origin at the centre of mass of the whole vehicle, rotors
  included;
- ``inertia`` is J_r of paper Eq. 10: the inertia about the centre of mass of everything, rotors
  included, *except* each rotor's own inertia about its spin axis, which is ``Rotor.spin_inertia``
  (J_p) and enters the kinetic energy through the rotor's absolute spin rate;
- rotor speed Omega is relative to the body; a rotor's absolute spin rate is Omega + a . omega;
- thrust is ``handedness * k * sgn(Omega) * Omega**2`` along the rotor axis (paper Eq. 4, which is
  the right-handed case, handedness = +1).
"""

from __future__ import annotations

import dataclasses
import os
import tomllib
import warnings
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import tomli_w
from jaxtyping import Array, Float

from trirotor.errors import InputError
from trirotor.files import write_text_atomic
from trirotor.model.degeneracy import DegenerateAirframeWarning, degeneracy

__all__ = [
    "PRESETS",
    "Airframe",
    "AirframeError",
    "Rotor",
    "airframe_from_toml",
    "airframe_to_toml",
    "load_airframe",
    "preset",
    "resolve_airframe",
    "save_airframe",
    "unnamed",
]


class AirframeError(InputError):
    """An airframe parameter or file is invalid; the message names the field and valid range."""


# --------------------------------------------------------------------------- validation helpers


def _finite_array(value: Any, field: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise AirframeError(f"{field}: expected numbers of shape {shape}, got {value!r}") from exc
    if arr.shape != shape:
        raise AirframeError(f"{field}: expected shape {shape}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise AirframeError(f"{field}: must be finite, got {arr.tolist()}")
    return arr


def _scalar(value: Any, field: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    x = float(_finite_array(value, field, ()))
    if positive and not x > 0.0:
        raise AirframeError(f"{field}: must be > 0, got {x!r}")
    if nonnegative and not x >= 0.0:
        raise AirframeError(f"{field}: must be >= 0, got {x!r}")
    return x


def _symmetric(value: Any, field: str) -> np.ndarray:
    M = _finite_array(value, field, (3, 3))
    if not np.allclose(M, M.T, rtol=0.0, atol=1e-12 * max(1.0, float(np.abs(M).max()))):
        raise AirframeError(f"{field}: must be a symmetric 3x3 matrix, got {M.tolist()}")
    return M


def _unit_axis(value: Any, field: str) -> np.ndarray:
    a = _finite_array(value, field, (3,))
    norm = float(np.linalg.norm(a))
    if norm == 0.0:
        raise AirframeError(
            f"{field}: must be a non-zero 3-vector (the spin axis), got {a.tolist()}"
        )
    # Normalise only when needed, so that a unit axis read back from a file keeps every bit.
    return a if abs(norm - 1.0) <= 1e-12 else a / norm


# --------------------------------------------------------------------------- the pytrees


class Rotor(eqx.Module):
    """One rotor: a motor-driven axisymmetric propeller whose axis is fixed in the body.

    Attributes:
        position: point of action of the thrust in the body frame, from the centre of mass (m).
        axis: unit spin axis a in the body frame; positive rotor speed is right-handed about it.
        thrust_coefficient: k in F = handedness * k * sgn(Omega) Omega^2 (N s^2), paper Eq. 3-4.
        spin_inertia: J_p, the rotor's inertia about its spin axis (kg m^2), paper Eq. 10.
        drag: D_p, linear drag torque coefficient (N m s). By default it acts on the rotor's
            absolute spin rate (aerodynamic drag, paper Eq. 13); the relative-rate reading of
            paper Eq. 1 (bearing friction, back-EMF) is a model option.
        handedness: +1 if positive rotor speed pushes along +axis (paper Eq. 4), -1 for a
            left-handed propeller; stored as the float +-1.0, a traced leaf like the others, so
            that airframes differing only in their propellers' hands share compiled code.
    """

    position: Float[Array, 3]
    axis: Float[Array, 3]
    thrust_coefficient: Float[Array, ""]
    spin_inertia: Float[Array, ""]
    drag: Float[Array, ""]
    handedness: Float[Array, ""]

    def __init__(
        self,
        position: Sequence[float],
        axis: Sequence[float],
        thrust_coefficient: float,
        spin_inertia: float,
        drag: float,
        handedness: int = 1,
        *,
        name: str = "rotor",
    ):
        if handedness not in (1, -1) or isinstance(handedness, bool):
            raise AirframeError(f"{name}.handedness: must be +1 or -1, got {handedness!r}")
        self.position = jnp.asarray(_finite_array(position, f"{name}.position", (3,)))
        self.axis = jnp.asarray(_unit_axis(axis, f"{name}.axis"))
        self.thrust_coefficient = jnp.asarray(
            _scalar(thrust_coefficient, f"{name}.thrust_coefficient", nonnegative=True)
        )
        self.spin_inertia = jnp.asarray(
            _scalar(spin_inertia, f"{name}.spin_inertia", positive=True)
        )
        self.drag = jnp.asarray(_scalar(drag, f"{name}.drag", nonnegative=True))
        self.handedness = jnp.asarray(float(handedness))


class Airframe(eqx.Module):
    """A rigid multirotor: the body (mass, inertia J_r, rotational drag D_r) and its rotors.

    Attributes:
        mass: total mass m, rotors included (kg).
        inertia: J_r, 3x3 symmetric positive definite, about the centre of mass in body axes,
            excluding the rotors' spin inertia (kg m^2), paper Eq. 10.
        body_drag: D_r, 3x3 symmetric positive semidefinite rotational drag (N m s), Eq. 13.
        rotors: the rotors; their order is the order of the inputs and rotor-speed states.
        gravity: g (m/s^2), along -z of the inertial frame (paper Eq. 11).
        name: a label.
    """

    mass: Float[Array, ""]
    inertia: Float[Array, "3 3"]
    body_drag: Float[Array, "3 3"]
    rotors: tuple[Rotor, ...]
    gravity: Float[Array, ""]
    name: str = eqx.field(static=True)

    def __init__(
        self,
        mass: float,
        inertia: Any,
        body_drag: Any,
        rotors: Sequence[Rotor],
        gravity: float = 9.81,
        name: str = "airframe",
    ):
        self.mass = jnp.asarray(_scalar(mass, "mass", positive=True))
        J = _symmetric(inertia, "inertia")
        principal = np.linalg.eigvalsh(J)
        if not principal[0] > 0.0:
            raise AirframeError(
                f"inertia: must be positive definite, got principal moments {principal.tolist()}"
            )
        self.inertia = jnp.asarray(J)
        D = _symmetric(body_drag, "body_drag")
        if not np.linalg.eigvalsh(D)[0] >= -1e-12 * max(1.0, float(np.abs(D).max())):
            raise AirframeError(
                "body_drag: must be positive semidefinite, got eigenvalues "
                f"{np.linalg.eigvalsh(D).tolist()}"
            )
        self.body_drag = jnp.asarray(D)
        rotors = tuple(rotors)
        if len(rotors) < 1:
            raise AirframeError("rotors: an airframe needs at least one rotor, got 0")
        for i, r in enumerate(rotors):
            if not isinstance(r, Rotor):
                raise AirframeError(f"rotors[{i}]: expected a Rotor, got {type(r).__name__}")
        # The whole vehicle is a rigid body when the rotors are locked: its inertia
        # J_r + sum J_p a a^T must satisfy the triangle inequality I1 + I2 >= I3.
        locked = J + sum(float(r.spin_inertia) * np.outer(r.axis, r.axis) for r in rotors)
        principal = np.linalg.eigvalsh(locked)
        if not principal[0] + principal[1] >= principal[2] * (1.0 - 1e-12):
            raise AirframeError(
                "inertia: the principal moments of J_r plus the rotors' spin inertia must satisfy "
                f"the triangle inequality I1 + I2 >= I3 of a rigid body, got {principal.tolist()}"
            )
        self.rotors = rotors
        self.gravity = jnp.asarray(_scalar(gravity, "gravity", nonnegative=True))
        self.name = str(name)
        problem = degeneracy(self)
        if problem is not None:
            warnings.warn(f"airframe {self.name!r}: {problem}", DegenerateAirframeWarning, 2)

    # Stacked views used by the dynamics (one array per rotor property, rotors along axis 0).
    @property
    def n_rotors(self) -> int:
        return len(self.rotors)

    @property
    def positions(self) -> Float[Array, "n 3"]:
        return jnp.stack([r.position for r in self.rotors])

    @property
    def axes(self) -> Float[Array, "n 3"]:
        return jnp.stack([r.axis for r in self.rotors])

    @property
    def thrust_coefficients(self) -> Float[Array, " n"]:
        return jnp.stack([r.thrust_coefficient for r in self.rotors])

    @property
    def spin_inertias(self) -> Float[Array, " n"]:
        return jnp.stack([r.spin_inertia for r in self.rotors])

    @property
    def rotor_drags(self) -> Float[Array, " n"]:
        return jnp.stack([r.drag for r in self.rotors])

    @property
    def handedness(self) -> Float[Array, " n"]:
        return jnp.stack([r.handedness for r in self.rotors])

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python description (the TOML schema): floats, lists and ints only."""

        def num(x: Array) -> Any:
            return np.asarray(x).tolist()

        return {
            "name": self.name,
            "mass": num(self.mass),
            "gravity": num(self.gravity),
            "inertia": num(self.inertia),
            "body_drag": num(self.body_drag),
            "rotors": [
                {
                    "position": num(r.position),
                    "axis": num(r.axis),
                    "handedness": int(r.handedness),
                    "thrust_coefficient": num(r.thrust_coefficient),
                    "spin_inertia": num(r.spin_inertia),
                    "drag": num(r.drag),
                }
                for r in self.rotors
            ],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "airframe") -> Airframe:
        """Inverse of :meth:`to_dict`; unknown or missing keys raise :class:`AirframeError`."""
        _check_keys(data, _AIRFRAME_KEYS, source)
        rotors_data = data["rotors"]
        if not isinstance(rotors_data, list):
            raise AirframeError(f"{source}: rotors: expected a list of tables ([[rotors]])")
        rotors = []
        for i, rd in enumerate(rotors_data):
            where = f"rotors[{i}]"
            if not isinstance(rd, Mapping):
                raise AirframeError(f"{source}: {where}: expected a table, got {rd!r}")
            _check_keys(rd, _ROTOR_KEYS, f"{source}: {where}")
            rotors.append(Rotor(**rd, name=where))
        return cls(
            mass=data["mass"],
            inertia=data["inertia"],
            body_drag=data["body_drag"],
            rotors=rotors,
            gravity=data["gravity"],
            name=data["name"],
        )


_AIRFRAME_KEYS = frozenset({"name", "mass", "gravity", "inertia", "body_drag", "rotors"})
_ROTOR_KEYS = frozenset(
    {"position", "axis", "handedness", "thrust_coefficient", "spin_inertia", "drag"}
)


def _check_keys(data: Mapping[str, Any], expected: frozenset[str], where: str) -> None:
    unknown = sorted(set(data) - expected)
    missing = sorted(expected - set(data))
    if unknown:
        raise AirframeError(f"{where}: unknown key(s) {unknown}; valid keys are {sorted(expected)}")
    if missing:
        raise AirframeError(f"{where}: missing key(s) {missing}")


def unnamed(tree: Any) -> Any:
    """``tree`` with every :class:`Airframe` in it renamed to "".

    The name is a label but also a static field, so JAX compiles a separate copy of the same
    computation for every differently named airframe of one structure; compiled entry points
    strip it first.
    """
    with warnings.catch_warnings():  # the airframe warned when it was made
        warnings.simplefilter("ignore", DegenerateAirframeWarning)
        return jax.tree_util.tree_map(
            lambda a: dataclasses.replace(a, name="") if isinstance(a, Airframe) else a,
            tree,
            is_leaf=lambda a: isinstance(a, Airframe),
        )


# --------------------------------------------------------------------------- TOML


def airframe_to_toml(airframe: Airframe) -> str:
    """TOML text of an airframe; floats are written with ``repr`` so a round trip is exact."""
    return tomli_w.dumps(airframe.to_dict())


def airframe_from_toml(text: str, *, source: str = "<string>") -> Airframe:
    """Parse TOML text (see :meth:`Airframe.to_dict` for the schema)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise AirframeError(f"{source}: not valid TOML: {exc}") from exc
    return Airframe.from_dict(data, source=source)


def load_airframe(path: str | os.PathLike[str]) -> Airframe:
    """Read an airframe TOML file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise AirframeError(f"{path}: cannot read airframe file: {exc.strerror}") from exc
    except UnicodeDecodeError:
        raise AirframeError(f"{path}: not an airframe TOML file (not UTF-8 text)") from None
    return airframe_from_toml(text, source=str(path))


def save_airframe(airframe: Airframe, path: str | os.PathLike[str]) -> Path:
    """Write an airframe TOML file atomically (temporary file, then rename)."""
    return write_text_atomic(path, airframe_to_toml(airframe))


# --------------------------------------------------------------------------- presets

# The presets are data: one TOML file per preset in the package folder ``airframes/``, each with
# comments that source its numbers. ``importlib.resources`` finds them in a wheel or zip as well.
_PRESET_FOLDER = resources.files("trirotor.model").joinpath("airframes")

PRESETS: tuple[str, ...] = tuple(
    sorted(
        f.name.removesuffix(".toml") for f in _PRESET_FOLDER.iterdir() if f.name.endswith(".toml")
    )
)
"""Names of the shipped preset airframes (``airframes/<name>.toml``), sorted."""


def preset(name: str) -> Airframe:
    """A named preset airframe (see ``PRESETS``; each file's comments source its numbers)."""
    if name not in PRESETS:
        raise AirframeError(
            f"preset: unknown airframe {name!r}; valid presets are {sorted(PRESETS)}"
        )
    text = _PRESET_FOLDER.joinpath(f"{name}.toml").read_text(encoding="utf-8")
    return airframe_from_toml(text, source=f"preset {name!r} (airframes/{name}.toml)")


def resolve_airframe(spec: str | os.PathLike[str] | Airframe) -> Airframe:
    """An airframe from a preset name, a TOML path, or an Airframe (returned as is)."""
    if isinstance(spec, Airframe):
        return spec
    if isinstance(spec, str) and spec in PRESETS:
        return preset(spec)
    path = Path(spec)
    if path.suffix == ".toml" or path.exists():
        return load_airframe(path)
    raise AirframeError(
        f"airframe: {str(spec)!r} is neither a preset ({sorted(PRESETS)}) nor a TOML file"
    )
