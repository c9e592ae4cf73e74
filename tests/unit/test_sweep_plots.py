"""The sweep figures read a sweep's dataset (made by hand here: nothing is simulated or
compiled): basin and parameter maps, Monte Carlo histograms, and the figure --plot picks."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from matplotlib.contour import ContourSet

from trirotor.analysis.zero_dynamics import ZeroDynamicsMap
from trirotor.errors import InputError
from trirotor.simulation.runs import STATUSES
from trirotor.viz.plots import (
    basin_map_figure,
    monte_carlo_figure,
    parameter_map_figure,
    stability_boundary,
    sweep_figure,
)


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


def _monte_carlo(samples: int = 12) -> xr.Dataset:
    """A random axis as the store writes one: the sample number, the drawn fields beside."""
    rng = np.random.default_rng(4)
    outcome = np.array([0, 0, 0, 1, 2, 0, 0, 1, 0, 0, 2, 0][:samples], dtype=np.int8)
    settling = np.where(outcome == 0, rng.uniform(1.0, 3.0, samples), np.nan)
    dims = ("inertia_error",)
    inertia = 5e-4 * (1 + rng.uniform(-0.2, 0.2, samples))
    return xr.Dataset(
        {
            "outcome": (dims, outcome, {"flag_meanings": "upright other_attitude stopped"}),
            "status": (
                dims,
                np.where(outcome == 2, 3, 0).astype(np.int8),
                {"flag_meanings": " ".join(STATUSES)},
            ),
            "final_position_error": (dims, rng.uniform(0, 0.1, samples), {"units": "m"}),
            "settling_time": (dims, settling, {"units": "s"}),
            "max_tilt_deg": (dims, rng.uniform(10, 40, samples), {"units": "deg"}),
        },
        coords={
            "inertia_error": ("inertia_error", np.arange(samples)),
            "airframe.inertia[0][0]": (dims, inertia, {"field": "airframe.inertia[0][0]"}),
        },
    )


def _bar_counts(ax) -> list[int]:
    """Runs per stacked histogram layer (one layer per outcome present)."""
    return [int(sum(p.get_height() for p in c.patches)) for c in ax.containers]


def test_the_monte_carlo_histograms_count_every_run_by_outcome():
    ds = _monte_carlo()
    fig = monte_carlo_figure(ds)
    assert len(fig.axes) == 3
    errors, settling, tilt = fig.axes
    assert _bar_counts(errors) == [8, 2, 2] == _bar_counts(tilt)
    assert [t.get_text() for t in errors.get_legend().get_texts()] == [
        "upright (8)", "other_attitude (2)", "stopped (2)"
    ]  # fmt: skip
    assert _bar_counts(settling) == [8]  # only the upright runs settle
    assert settling.get_title() == "settling_time: 4 of 12 runs without a value"
    assert errors.get_xlabel() == "final_position_error (m)"
    assert "random airframe.inertia[0][0]" in fig._suptitle.get_text()
    with pytest.raises(InputError, match="kept none of"):
        monte_carlo_figure(ds[["outcome", "status"]])


def _parameter_map() -> xr.Dataset:
    """Body drag x rotor drag: stopped (alpha singular) below body drag 9.5e-3, upright above."""
    d_r = np.linspace(4e-3, 1.6e-2, 5)
    low = np.tile(d_r[:, None] < 9.5e-3, (1, 3))
    dims = ("body_drag", "drag")
    return xr.Dataset(
        {
            "outcome": (dims, np.where(low, 2, 0).astype(np.int8),
                        {"flag_meanings": "upright other_attitude stopped"}),
            "status": (dims, low.astype(np.int8), {"flag_meanings": " ".join(STATUSES)}),
        },
        coords={
            "body_drag": ("body_drag", d_r, {"field": "airframe.body_drag[*]"}),
            "drag": ("drag", np.array([1e-6, 2e-6, 3e-6]), {"field": "airframe.rotors[*].drag"}),
        },
    )  # fmt: skip


def _boundary(x_name="d_r", y_name="D_p") -> ZeroDynamicsMap:
    x, y = np.linspace(3e-3, 1.7e-2, 8), np.linspace(0.5e-6, 3.5e-6, 4)
    Z = np.tile(9.5e-3 - x, (len(y), 1))  # stable (< 0) above d_r = 9.5e-3
    return ZeroDynamicsMap(x_name, x, y_name, y, Z, np.zeros_like(Z), "physical", "absolute")


def test_the_parameter_map_draws_the_boundary_it_is_given():
    ds = _parameter_map()
    ds.attrs["spec"] = 'name = "drag-map"\nscenario = "h1-setpoint"\n'  # as a store's
    fig = parameter_map_figure(ds, boundary=_boundary())
    ax = fig.axes[0]
    assert ax.get_title() == "drag-map: outcome of 15 runs"
    (contour,) = [c for c in ax.collections if isinstance(c, ContourSet) and not c.filled]
    xs = np.concatenate([p.vertices[:, 0] for p in contour.get_paths()])
    assert xs.size and np.allclose(xs, 9.5e-3)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[-1].startswith("zero dynamics max Re = 0")
    assert "stopped: alpha_singular (6)" in labels
    with pytest.raises(InputError, match=r"boundary is over \(d_r, j\)"):
        parameter_map_figure(_parameter_map(), boundary=_boundary(y_name="j"))


def test_sweep_figure_picks_the_figure_from_the_dimensions():
    assert len(sweep_figure(_monte_carlo()).axes) == 3  # a random axis: histograms
    basin = sweep_figure(
        _dataset().assign_coords(
            pitch_deg=("pitch_deg", np.linspace(-30, 30, 4), {"field": "state.pitch_deg"})
        )
    )
    assert basin.axes[0].get_ylabel() == "pitch_deg (state.pitch_deg)"
    ds = _parameter_map().assign_coords(drag=("drag", [1.0, 2.0, 3.0], {"field": "reference.x"}))
    assert stability_boundary(ds) is None  # not a zero-dynamics parameter: no boundary
    assert sweep_figure(ds).axes[0].get_xlabel() == "body_drag (airframe.body_drag[*])"
    with pytest.raises(InputError, match=r"--plot: draws a store .*\['drag', 'roll_deg'"):
        sweep_figure(_dataset().expand_dims(drag=[1e-6, 2e-6]))
