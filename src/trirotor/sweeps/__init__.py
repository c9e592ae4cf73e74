"""Parameter and initial-state sweeps on dask.distributed, stored in Zarr, resumable.

A :class:`SweepSpec` (TOML or Python, :mod:`~trirotor.sweeps.spec`) names a base scenario, the
axes it varies and the metrics kept per run; :func:`sweep` runs it chunk by chunk as Dask tasks
on the numba fast path and writes each finished chunk to a Zarr store that opens as an
``xarray.Dataset`` with the sweep axes as dimensions (:func:`open_sweep`).
"""

from trirotor.sweeps.fields import SweepError
from trirotor.sweeps.run import sweep
from trirotor.sweeps.spec import (
    METRICS,
    Grid,
    Metrics,
    Random,
    SweepSpec,
    Values,
    load_spec,
    spec_from_toml,
)
from trirotor.sweeps.store import open_sweep

__all__ = [
    "METRICS",
    "Grid",
    "Metrics",
    "Random",
    "SweepError",
    "SweepSpec",
    "Values",
    "load_spec",
    "open_sweep",
    "spec_from_toml",
    "sweep",
]
