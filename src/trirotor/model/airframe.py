"""Airframe description: the rigid body and its rotors, validation, presets, TOML files.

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
import math
import os
import tomllib
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import tomli_w
from jaxtyping import Array, Float

from trirotor.files import write_text_atomic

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


class AirframeError(ValueError):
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
            left-handed propeller.
    """

    position: Float[Array, 3]
    axis: Float[Array, 3]
    thrust_coefficient: Float[Array, ""]
    spin_inertia: Float[Array, ""]
    drag: Float[Array, ""]
    handedness: int = eqx.field(static=True)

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
        self.handedness = int(handedness)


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
        return jnp.asarray([float(r.handedness) for r in self.rotors])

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
                    "handedness": r.handedness,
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
    return airframe_from_toml(text, source=str(path))


def save_airframe(airframe: Airframe, path: str | os.PathLike[str]) -> Path:
    """Write an airframe TOML file atomically (temporary file, then rename)."""
    return write_text_atomic(path, airframe_to_toml(airframe))


# --------------------------------------------------------------------------- presets


def _paper_trirotor() -> Airframe:
    """The skew-axis trirotor of the paper (Fig. 1-2, Eq. 2, 4, Table 3).

    Layout from Eq. 2 and the text under Fig. 2: rotor 1 pushes along body y from the arm at
    l e_x (moment about +z), rotor 2 along z from l e_y (moment about +x), rotor 3 along x from
    l e_z (moment about +y); the three axes are mutually skew. From Table 3: m = 0.10 kg,
    l = 0.15 m, g = 9.8 m/s^2. The paper gives nothing else; the other numbers are chosen for a
    0.1 kg vehicle with 3.5-inch (R = 45 mm) propellers:

    - k = 1.5e-7 N s^2: C_T rho pi R^4 with C_T = 0.01, rho = 1.2 kg/m^3 (paper Eq. 3); upright
      hover then needs Omega* = sqrt(m g / (sqrt(3) k)) = 1942 rad/s (18,500 rpm).
    - J_p = 2.0e-6 kg m^2: a 3 g propeller of 90 mm span (m L^2 / 12 = 2e-6) and motor bell.
    - D_p = 1.8e-6 N m s: the hover drag torque P/Omega* = 3.5e-3 N m (momentum theory,
      figure of merit 0.5, 6.9 W per rotor) divided by Omega*.
    - J_r = 5.0e-4 I kg m^2: three 10 g motor-rotor units at 0.15 m on the body axes give
      2 m_r l^2 = 4.5e-4 about each axis, plus the 70 g hub and arms.
    - D_r = 5.0e-3 I N m s: rotational damping of the airframe, chiefly the in-plane (H-force)
      drag of the rotors at 0.15 m arms. Its value sets the spin of the relative equilibrium
      (paper Eq. 29): with these numbers the upright hover turns at about 28 rad/s.
    """
    l = 0.15
    rotor = {"thrust_coefficient": 1.5e-7, "spin_inertia": 2.0e-6, "drag": 1.8e-6}
    return Airframe(
        mass=0.10,
        inertia=5.0e-4 * np.eye(3),
        body_drag=5.0e-3 * np.eye(3),
        rotors=[
            Rotor(position=[l, 0.0, 0.0], axis=[0.0, 1.0, 0.0], **rotor),
            Rotor(position=[0.0, l, 0.0], axis=[0.0, 0.0, 1.0], **rotor),
            Rotor(position=[0.0, 0.0, l], axis=[1.0, 0.0, 0.0], **rotor),
        ],
        gravity=9.8,
        name="paper",
    )


def _planar_multirotor(
    *,
    name: str,
    n: int,
    arm: float,
    first_angle_deg: float,
    mass: float,
    inertia: Sequence[float],
    body_drag: float,
    k: float,
    spin_inertia: float,
    drag: float,
) -> Airframe:
    """n rotors on a horizontal ring, axes +z, handedness alternating (counter-rotating pairs)."""
    rotors = []
    for i in range(n):
        angle = math.radians(first_angle_deg + 360.0 * i / n)
        rotors.append(
            Rotor(
                position=[arm * math.cos(angle), arm * math.sin(angle), 0.0],
                axis=[0.0, 0.0, 1.0],
                thrust_coefficient=k,
                spin_inertia=spin_inertia,
                drag=drag,
                handedness=1 if i % 2 == 0 else -1,
            )
        )
    return Airframe(
        mass=mass,
        inertia=np.diag(inertia),
        body_drag=body_drag * np.eye(3),
        rotors=rotors,
        gravity=9.81,
        name=name,
    )


def _quadrotor() -> Airframe:
    """A Crazyflie 2.x-class quadrotor in X layout.

    m = 0.03 kg, arm 0.046 m, k = 2.3e-8 N s^2 and the quadratic drag-torque coefficient
    k_m = 7.8e-11 N m s^2: the Crazyflie parameter set of the RotorPy simulator. Its inertia
    diag(1.43e-5, 1.43e-5, 2.89e-5) violates the rigid-body triangle inequality, so J is the
    identified diag(1.395e-5, 1.436e-5, 2.173e-5) kg m^2 of Foerster's Crazyflie 2.0 system
    identification (ETH Zurich, 2015). D_p = k_m Omega_h = 1.4e-7 N m s is the drag torque
    linearised at hover (Omega_h = 1789 rad/s). J_p = 5e-8 kg m^2: a 0.25 g, 46 mm propeller
    plus motor rotor. D_r = 1e-6 I N m s: small rotational damping (chosen; not measured).
    """
    return _planar_multirotor(
        name="quadrotor",
        n=4,
        arm=0.046,
        first_angle_deg=45.0,
        mass=0.03,
        inertia=(1.395e-5, 1.436e-5, 2.173e-5),
        body_drag=1.0e-6,
        k=2.3e-8,
        spin_inertia=5.0e-8,
        drag=1.4e-7,
    )


def _hexarotor() -> Airframe:
    """A 1.5 kg hexarotor with 10-inch propellers on 0.275 m arms (hexa-X layout).

    k = 1.0e-5 N s^2 (hover at 495 rad/s, 4,700 rpm, for 2.45 N per rotor), D_p = 8.0e-5 N m s
    (drag torque 1.6 % of thrust times 1 m at hover, linearised), J_p = 1.0e-4 kg m^2 (a 15 g,
    254 mm propeller and motor bell), J = diag(0.030, 0.030, 0.055) kg m^2 (six 90 g motor units
    at 0.275 m plus the central body), D_r = 1e-3 I N m s (chosen; small). Typical published
    values for this class; chosen, not measured.
    """
    return _planar_multirotor(
        name="hexarotor",
        n=6,
        arm=0.275,
        first_angle_deg=30.0,
        mass=1.5,
        inertia=(0.030, 0.030, 0.055),
        body_drag=1.0e-3,
        k=1.0e-5,
        spin_inertia=1.0e-4,
        drag=8.0e-5,
    )


def _balanced_trirotor() -> Airframe:
    """The paper's trirotor with the rotor drag that makes a non-spinning hover possible.

    Identical to ``paper`` except D_p = l sqrt(k m g / sqrt(3)) = l k Omega* = 4.37e-5 N m s, the
    condition (physical convention, derived in ``trirotor.analysis.closed_forms``; the paper's
    Eq. 26 is the same condition in its own convention) under which each rotor's drag torque
    cancels its arm moment at hover. That is 24 times the aerodynamic estimate of ``paper``: a
    torque-to-thrust ratio of l = 0.15 m where propellers give 0.01-0.02 m, so it would take
    deliberately draggy rotors (e.g. high-solidity blades or drag vanes). With it the true
    equilibrium exists, the case Theorem 1's proof considers.
    """
    base = _paper_trirotor()
    k, m, g = 1.5e-7, 0.10, 9.8
    drag = 0.15 * math.sqrt(k * m * g / math.sqrt(3.0))
    rotors = [
        Rotor(
            position=r.position,
            axis=r.axis,
            thrust_coefficient=r.thrust_coefficient,
            spin_inertia=r.spin_inertia,
            drag=drag,
        )
        for r in base.rotors
    ]
    return Airframe(
        mass=m,
        inertia=base.inertia,
        body_drag=base.body_drag,
        rotors=rotors,
        gravity=g,
        name="balanced",
    )


def _stable_trirotor() -> Airframe:
    """The paper's trirotor with three times the body rotational drag: D_r = 1.5e-2 I N m s.

    With the default D_r = 5e-3 I the zero dynamics of the position output at the upright
    spinning hover are unstable (+1.8 +- 34.8j); the vectorized map of
    ``trirotor.analysis.zero_dynamics.zero_dynamics_map`` over (D_r, J_r) shows them stable for
    D_r above about 9.5e-3 I at this J_r. 1.5e-2 I keeps a margin (max real part about -2.5) and
    slows the hover spin to 9.4 rad/s. Every other number is the ``paper`` preset's. Building it
    would take about three times the rotational damping of a bare 0.1 kg frame at 0.15 m arms,
    e.g. drag plates or ducts at the arm tips.
    """
    base = _paper_trirotor()
    return Airframe(
        mass=base.mass,
        inertia=base.inertia,
        body_drag=1.5e-2 * np.eye(3),
        rotors=base.rotors,
        gravity=base.gravity,
        name="stable",
    )


PRESETS: dict[str, Callable[[], Airframe]] = {
    "paper": _paper_trirotor,
    "balanced": _balanced_trirotor,
    "stable": _stable_trirotor,
    "quadrotor": _quadrotor,
    "hexarotor": _hexarotor,
}


def preset(name: str) -> Airframe:
    """A named preset airframe (see ``PRESETS``; each builder's docstring sources its numbers)."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise AirframeError(
            f"preset: unknown airframe {name!r}; valid presets are {sorted(PRESETS)}"
        ) from None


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
