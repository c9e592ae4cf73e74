"""The basin map reads a sweep's dataset (made by hand here: nothing is simulated)."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from trirotor.simulation.runs import STATUSES
from trirotor.viz.plots import basin_map_figure


def _dataset(shape=(3, 4)) -> xr.Dataset:
    outcome = np.zeros(shape, dtype=np.int8)
    status = np.zeros(shape, dtype=np.int8)
    outcome[0, 1], outcome[2, 3], status[2, 3] = 1, 2, STATUSES.index("divergence")
    dims = ("roll_deg", "pitch_deg")
    meanings = {"flag_meanings": "upright other_attitude stopped"}
    return xr.Dataset(
        {
            "outcome": (dims, outcome, meanings),
            "status": (dims, status, {"flag_meanings": " ".join(STATUSES)}),
        },
        coords={
            "roll_deg": ("roll_deg", np.linspace(-30, 30, shape[0]), {"field": "state.roll_deg"}),
            "pitch_deg": ("pitch_deg", np.linspace(-30, 30, shape[1])),
        },
    )


def test_the_basin_map_shows_each_outcome_and_the_stop_reason():
    fig = basin_map_figure(_dataset())
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["upright (10)", "other_attitude (1)", "stopped: divergence (1)"]
    assert ax.get_xlabel() == "roll_deg (state.roll_deg)" and ax.get_ylabel() == "pitch_deg"
    mesh = ax.collections[0].get_array()
    assert mesh.shape == (4, 3)  # pitch along y, roll along x


def test_the_basin_map_needs_two_dimensions():
    ds = _dataset().expand_dims(drag=[1e-6, 2e-6])
    with pytest.raises(ValueError, match=r"needs two dimensions.*\['drag', 'roll_deg'"):
        basin_map_figure(ds)
    basin_map_figure(ds.isel(drag=0))
    with pytest.raises(ValueError, match="kept no outcome"):
        basin_map_figure(ds.drop_vars("outcome"))
