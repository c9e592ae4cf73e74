"""Simulation results: the Trajectory object, its xarray form and NetCDF files."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp
import numpy as np

from trirotor.errors import InputError
from trirotor.files import temporary_file
from trirotor.model.rotation import euler_from_quaternion

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["Trajectory", "TrajectoryFileError", "state_names"]

_euler_angles = jax.jit(jax.vmap(euler_from_quaternion))
"""Euler angles of each quaternion: one compiled call per length (an eager ``vmap`` compiles
each of its primitives for every new length: 0.6-0.8 s for a trajectory's first call)."""


class TrajectoryFileError(InputError):
    """A file is not a trirotor trajectory; the message names the file and what is wrong."""


STATE_UNITS = {
    "x": "m", "y": "m", "z": "m", "x_dot": "m/s", "y_dot": "m/s", "z_dot": "m/s",
    "e0": "1", "e1": "1", "e2": "1", "e3": "1",
    "omega_x": "rad/s", "omega_y": "rad/s", "omega_z": "rad/s",
}  # fmt: skip


def state_names(n_rotors: int) -> tuple[str, ...]:
    """Names of the quaternion state with n rotors (as :class:`trirotor.QuaternionModel`)."""
    return (*STATE_UNITS, *(f"Omega_{i + 1}" for i in range(n_rotors)))


@dataclass(frozen=True)
class Trajectory:
    """One simulated run (quaternion state; Euler angles derived for plots).

    Attributes:
        t: saved times (s), shape (T,); a run stopped by an event ends at the event time.
        x: states (T, 13 + n): [xi, xi_dot, e, omega_r, Omega].
        u: motor torques (T, n) (N m), the control law evaluated at the saved states.
        output: the controller's output h(t, x) (T, p), or shape (T, 0) without one.
        reference: the target position r(t) (T, 3) (m), or shape (T, 0).
        status: ``"completed"`` or the event that stopped the run (``"alpha_singular"``,
            ``"non_finite"``, ``"divergence"``, ``"max_steps"``).
        message: one line for people, e.g. which rotor speed reached zero and when.
        settings: the run's settings (solver, tolerances, scenario, ...), JSON-serialisable.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    output: np.ndarray
    reference: np.ndarray
    status: str
    message: str
    settings: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = np.asarray(self.t)
        if t.ndim != 1 or len(t) == 0:
            raise ValueError(f"Trajectory.t: expected shape (T,) with T >= 1, got {t.shape}")
        if self.x.ndim != 2 or self.x.shape[1] < 14:
            raise ValueError(
                f"Trajectory.x: expected shape (T, 13 + n) with n >= 1 rotors, got {self.x.shape}"
            )
        expected = {"x": None, "u": self.x.shape[1] - 13, "output": None, "reference": None}
        for name, width in expected.items():
            a = getattr(self, name)
            if a.ndim != 2 or a.shape[0] != len(t) or (width is not None and a.shape[1] != width):
                want = f"({len(t)}, {width if width is not None else 'k'})"
                raise ValueError(f"Trajectory.{name}: expected shape {want}, got {a.shape}")
        if self.reference.shape[1] not in (0, 3):
            raise ValueError(
                f"Trajectory.reference: expected 0 or 3 columns, got {self.reference.shape}"
            )
        for name in ("t", "x", "u", "output", "reference"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"Trajectory.{name}: contains non-finite values")
        if np.any(np.diff(t) <= 0):
            raise ValueError("Trajectory.t: times must be strictly increasing (unique samples)")

    @property
    def n_rotors(self) -> int:
        return self.x.shape[1] - 13

    @property
    def t_end(self) -> float:
        return float(self.t[-1])

    @property
    def position(self) -> np.ndarray:
        return self.x[:, 0:3]

    @property
    def velocity(self) -> np.ndarray:
        return self.x[:, 3:6]

    @property
    def quaternion(self) -> np.ndarray:
        return self.x[:, 6:10]

    @property
    def body_rates(self) -> np.ndarray:
        return self.x[:, 10:13]

    @property
    def rotor_speeds(self) -> np.ndarray:
        return self.x[:, 13:]

    @property
    def euler(self) -> np.ndarray:
        """ZYX Euler angles (phi, theta, psi) (rad), psi unwrapped."""
        eta = np.array(_euler_angles(jnp.asarray(self.quaternion)))
        eta[:, 2] = np.unwrap(eta[:, 2])
        return eta

    # ------------------------------------------------------------------ xarray / NetCDF
    def to_xarray(self) -> xr.Dataset:
        """Dataset with dimensions time, state, rotor, output, axis and units in attributes."""
        import xarray as xr  # here and in load only: 0.4 s of import for whoever writes no file

        names = state_names(self.n_rotors)
        units = [STATE_UNITS.get(n, "rad/s") for n in names]
        ds = xr.Dataset(
            {
                "x": (("time", "state"), self.x, {"long_name": "state"}),
                "u": (("time", "rotor"), self.u, {"long_name": "motor torque", "units": "N m"}),
                "output": (("time", "output"), self.output, {"long_name": "output h(t, x)"}),
                "reference": (
                    ("time", "reference_axis"),
                    self.reference,
                    {"long_name": "target position", "units": "m"},
                ),
                "euler": (
                    ("time", "angle"),
                    self.euler,
                    {"long_name": "ZYX Euler angles", "units": "rad"},
                ),
            },
            coords={
                "time": ("time", self.t, {"units": "s"}),
                "state": ("state", list(names)),
                "state_units": ("state", units),
                "rotor": ("rotor", np.arange(1, self.n_rotors + 1)),
                "angle": ("angle", ["phi", "theta", "psi"]),
            },
            attrs={
                "status": self.status,
                "message": self.message,
                "settings": json.dumps(self.settings, sort_keys=True),
            },
        )
        return ds

    @classmethod
    def from_xarray(cls, ds: xr.Dataset, *, source: str = "dataset") -> Trajectory:
        """The Trajectory of a dataset written by :meth:`to_xarray`; a dataset of another shape
        raises :class:`TrajectoryFileError` naming ``source`` and what is wrong."""
        _check_dataset(ds, source)
        try:
            return cls(
                t=np.asarray(ds["time"].values, dtype=float),
                x=np.asarray(ds["x"].values, dtype=float),
                u=np.asarray(ds["u"].values, dtype=float),
                output=np.asarray(ds["output"].values, dtype=float),
                reference=np.asarray(ds["reference"].values, dtype=float),
                status=str(ds.attrs["status"]),
                message=str(ds.attrs["message"]),
                settings=json.loads(ds.attrs["settings"]),
            )
        except (TypeError, ValueError) as exc:
            raise TrajectoryFileError(f"{source}: not a trirotor trajectory: {exc}") from None

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write NetCDF (h5netcdf) to a temporary file beside ``path``, then rename it."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with temporary_file(path) as tmp:
            self.to_xarray().to_netcdf(tmp, engine="h5netcdf")
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Trajectory:
        """Read a file written by :meth:`save`; anything else raises :class:`TrajectoryFileError`
        naming the file and what is wrong (not NetCDF, a missing variable, a wrong shape)."""
        path = Path(path)
        if not path.is_file():
            what = "is a folder" if path.is_dir() else "does not exist"
            raise TrajectoryFileError(f"trajectory: {path} {what}; expected a NetCDF file")
        import xarray as xr

        try:
            ds = xr.open_dataset(path, engine="h5netcdf")
        except (OSError, ValueError, TypeError) as exc:
            raise TrajectoryFileError(
                f"trajectory: {path} is not a NetCDF (HDF5) file ({type(exc).__name__})"
            ) from None
        with ds:
            return cls.from_xarray(ds.load(), source=str(path))


_VARIABLES = {"x": ("time", "state"), "u": ("time", "rotor"), "output": ("time", "output"),
              "reference": ("time", "reference_axis")}  # fmt: skip
_ATTRIBUTES = ("status", "message", "settings")


def _check_dataset(ds: xr.Dataset, source: str) -> None:
    """The structure of a trajectory dataset: variables, their dimensions and sizes."""
    where = f"{source}: not a trirotor trajectory"
    missing = [v for v in (*_VARIABLES, "time") if v not in ds.variables]
    if missing:
        raise TrajectoryFileError(f"{where}: missing variable(s) {missing}")
    for name, dims in _VARIABLES.items():
        if ds[name].dims != dims:
            raise TrajectoryFileError(
                f"{where}: variable {name!r} has dimensions {ds[name].dims}, expected {dims}"
            )
    n_states = ds.sizes["state"]
    if n_states < 14:
        raise TrajectoryFileError(f"{where}: {n_states} states, expected 13 + n with n >= 1")
    if ds.sizes["rotor"] != n_states - 13:
        raise TrajectoryFileError(
            f"{where}: {ds.sizes['rotor']} rotors for {n_states} states (n_rotors = "
            f"{n_states - 13}); expected 13 + n states with n rotors"
        )
    absent = [a for a in _ATTRIBUTES if a not in ds.attrs]
    if absent:
        raise TrajectoryFileError(f"{where}: missing attribute(s) {absent}")
    try:
        settings = json.loads(ds.attrs["settings"])
    except (TypeError, ValueError):
        settings = None
    if not isinstance(settings, dict):
        raise TrajectoryFileError(f"{where}: attribute 'settings' is not a JSON object")
