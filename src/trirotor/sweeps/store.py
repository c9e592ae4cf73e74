"""The sweep's Zarr store: created whole before any run, one Zarr chunk per task, a completion
marker per chunk written after its data, and a check that a store belongs to a spec.

The store is made in a hidden sibling folder and renamed into place, so a store either exists
with all its metadata or not at all. Each chunk's data is written only when its task is complete
(zarr's local store writes each chunk file atomically), then its marker in ``progress/done``
(a Zarr group xarray does not open); a resumed sweep recomputes every chunk without a marker and
overwrites whatever part of it was written.
"""

from __future__ import annotations

import functools
import importlib.metadata
import json
import os
import shutil
import tempfile
import tomllib
from pathlib import Path
from typing import Any

import dask.array as da
import numpy as np
import tomli_w
import xarray as xr
import zarr

from trirotor.provenance import source_digest
from trirotor.simulation.runs import STATUSES
from trirotor.sweeps.fields import SweepError
from trirotor.sweeps.metrics import OUTCOMES
from trirotor.sweeps.plan import Plan
from trirotor.sweeps.spec import Random
from trirotor.trajectory import state_names

__all__ = ["NUMERIC_PACKAGES", "SweepStore", "open_sweep", "sample_times"]

NUMERIC_PACKAGES = ("trirotor", "numpy", "scipy", "jax", "jaxlib", "numba", "sympy")
"""The packages whose versions decide the numbers: a store resumes only with the same ones."""
_RECORDED = (*NUMERIC_PACKAGES, "dask", "distributed", "zarr", "xarray")
_SOURCE = "trirotor source"
"""The key of :func:`source_digest` among a store's recorded versions."""
_FORMAT = "trirotor-sweep-1"
_UNITS = {
    "t_end": "s", "final_position_error": "m", "initial_tilt_deg": "deg", "final_tilt_deg": "deg",
    "max_tilt_deg": "deg", "rotor_speed_margin": "1", "settling_time": "s",
}  # fmt: skip


@functools.cache
def _installed() -> tuple[tuple[str, str], ...]:
    packages = tuple((p, importlib.metadata.version(p)) for p in _RECORDED)
    return (*packages, (_SOURCE, source_digest()))


def versions() -> dict[str, str]:
    """The installed versions of the packages a store records and the package's
    :func:`source_digest` (read once per process: 35 ms of package metadata)."""
    return dict(_installed())


def sample_times(plan: Plan) -> np.ndarray | None:
    """The saved times a decimated trajectory keeps, or None without one."""
    k = plan.spec.metrics.trajectory_samples
    if not k:
        return None
    data = plan.scenario.data
    ts = np.linspace(0.0, float(data["duration"]), int(data.get("saveat", 1001)))
    return ts[:: (len(ts) - 1) // (k - 1)]


def _flat(value: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(value, dict):
        out: dict[str, Any] = {}
        for k, v in value.items():
            out |= _flat(v, f"{prefix}.{k}" if prefix else str(k))
        return out
    if isinstance(value, list) and any(isinstance(v, dict) for v in value):
        out = {}
        for i, v in enumerate(value):
            out |= _flat(v, f"{prefix}[{i}]")
        return out
    return {prefix: value}


def _difference(stored: str, given: str) -> str | None:
    """The first keys where two TOML texts differ, or None if they hold the same values."""
    a, b = _flat(tomllib.loads(stored)), _flat(tomllib.loads(given))
    keys = sorted(k for k in a.keys() | b.keys() if a.get(k, "<absent>") != b.get(k, "<absent>"))
    if not keys:
        return None
    shown = "; ".join(
        f"{k}: {a.get(k, '<absent>')!r} in the store, {b.get(k, '<absent>')!r} now"
        for k in keys[:3]
    )
    return shown + (f" (and {len(keys) - 3} more)" if len(keys) > 3 else "")


def _attrs(plan: Plan) -> dict[str, Any]:
    seeds = {a.name: a.seed for a in plan.spec.axes if isinstance(a, Random)}
    return {
        "trirotor_sweep": _FORMAT,
        "spec": plan.spec.to_toml(),
        "scenario": tomli_w.dumps(plan.scenario.data),
        "versions": json.dumps(versions(), sort_keys=True),
        "seeds": json.dumps(seeds, sort_keys=True),
        "runs": plan.runs,
        "chunk_shape": list(plan.chunk_shape),
    }


def _template(plan: Plan, n_states: int) -> xr.Dataset:
    dims = tuple(d.name for d in plan.dims)
    coords: dict[str, Any] = {}
    for d in plan.dims:
        if d.sampled:
            coords[d.name] = (d.name, np.arange(d.size))
            for k, f in enumerate(d.fields):
                coords[f.path] = (d.name, d.values[:, k], {"field": f.path})
        else:
            coords[d.name] = (d.name, d.values[:, 0], {"field": d.fields[0].path})
    shape, chunks = plan.shape, plan.chunk_shape
    variables: dict[str, Any] = {}
    # Placeholders, never computed (to_zarr writes their metadata alone); named, as dask would
    # otherwise hash each one (about 20 ms of a 0.1 s creation).
    metrics = plan.spec.metrics
    for name in (*metrics.keep, *(("t_end",) if "status" in metrics.keep else ())):
        if name in ("status", "outcome"):
            meanings = STATUSES if name == "status" else OUTCOMES
            attrs = {"flag_values": list(range(len(meanings))), "flag_meanings": " ".join(meanings)}
            zeros = da.zeros(shape, chunks=chunks, dtype=np.int8, name=f"{name}-{plan.token}")
            variables[name] = (dims, zeros, attrs)
        else:
            full = da.full(shape, np.nan, chunks=chunks, name=f"{name}-{plan.token}")
            variables[name] = (dims, full, {"units": _UNITS[name]})
    times = sample_times(plan)
    if times is not None:
        coords["time"] = ("time", times, {"units": "s"})
        coords["state"] = ("state", np.array(state_names(n_states - 13), dtype=object))
        full = da.full(
            (*shape, len(times), n_states),
            np.nan,
            chunks=(*chunks, len(times), n_states),
            name=f"trajectory-{plan.token}",
        )
        variables["trajectory"] = ((*dims, "time", "state"), full, {"long_name": "saved state"})
    return xr.Dataset(variables, coords=coords, attrs=_attrs(plan))


class SweepStore:
    """An open sweep store: which chunks are done, and writing a finished chunk."""

    def __init__(self, path: Path, plan: Plan):
        self.path = path
        self.plan = plan
        self.group = zarr.open_group(str(path), mode="r+", use_consolidated=False)
        self._arrays: dict[str, Any] = {}  # opened once: each open reads its metadata

    @staticmethod
    def check_new(path: str | os.PathLike[str]) -> Path:
        """``path`` if a new store can be made there: it does not exist, its folder does."""
        path = Path(path)
        if path.exists():
            raise SweepError(f"{path}: exists; resume it (--resume) or choose another --out")
        if not path.parent.is_dir():
            raise SweepError(f"{path}: folder {path.parent} does not exist")
        return path

    @classmethod
    def create(cls, path: str | os.PathLike[str], plan: Plan, n_states: int) -> SweepStore:
        """A new, empty store for ``plan`` at ``path`` (which must not exist)."""
        path = cls.check_new(path)
        tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"))
        try:
            store = tmp / "store.zarr"
            _template(plan, n_states).to_zarr(
                str(store), mode="w-", compute=False, zarr_format=3, consolidated=False
            )
            group = zarr.open_group(str(store), mode="r+")
            group.create_array(
                "progress/done", shape=plan.grid, chunks=(1,) * len(plan.grid), dtype="uint8",
                fill_value=0, dimension_names=[f"{d.name}_chunk" for d in plan.dims],
            )  # fmt: skip
            os.rename(store, path)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        return cls(path, plan)

    @classmethod
    def resume(cls, path: str | os.PathLike[str], plan: Plan) -> SweepStore:
        """The store at ``path``, checked to be ``plan``'s (spec, scenario, the numeric
        packages' versions and trirotor's :func:`source_digest`); nothing is written.

        Raises:
            SweepError: naming the first difference.
        """
        path = Path(path)
        if not path.exists():
            raise SweepError(f"{path}: no store to resume; run without --resume to start one")
        try:
            attrs = dict(zarr.open_group(str(path), mode="r").attrs)
        except (FileNotFoundError, ValueError) as exc:
            raise SweepError(f"{path}: not a Zarr store ({exc})") from None
        if attrs.get("trirotor_sweep") != _FORMAT:
            raise SweepError(f"{path}: not a trirotor sweep store")
        mine = _attrs(plan)
        for key, what in (("spec", "the spec"), ("scenario", "the base scenario")):
            diff = _difference(attrs[key], mine[key])
            if diff:
                raise SweepError(f"{path}: {what} differs from the store's: {diff}")
        stored, now = json.loads(attrs["versions"]), versions()
        for p in NUMERIC_PACKAGES:
            if stored.get(p) != now[p]:
                raise SweepError(
                    f"{path}: written with {p} {stored.get(p)}, this is {p} {now[p]}; the runs "
                    "would not be bit-identical, start a new store"
                )
        if stored.get(_SOURCE) != now[_SOURCE]:
            raise SweepError(
                f"{path}: written by other trirotor code (source digest "
                f"{stored.get(_SOURCE, 'not recorded')}, this is {now[_SOURCE]}); the runs would "
                "not be bit-identical, start a new store"
            )
        return cls(path, plan)

    def done(self) -> np.ndarray:
        """Per chunk (the chunk grid's shape): whether its data is complete."""
        return np.asarray(self.group["progress/done"][...], dtype=bool)

    def write(self, chunk: tuple[int, ...], values: dict[str, np.ndarray]) -> None:
        """Write a finished chunk's arrays, then its completion marker."""
        region = self.plan.region(chunk)
        for name, array in values.items():
            self._array(name)[region] = array
        self._array("progress/done")[chunk] = 1

    def _array(self, name: str) -> Any:
        if name not in self._arrays:
            self._arrays[name] = self.group[name]
        return self._arrays[name]


def open_sweep(path: str | os.PathLike[str]) -> xr.Dataset:
    """A sweep store as an :class:`xarray.Dataset` (the sweep axes are its dimensions)."""
    return xr.open_zarr(str(path), consolidated=False)
