"""Figures of a sweep's store (:func:`trirotor.sweeps.open_sweep`): basin maps over initial
attitudes, parameter maps with the analytic zero-dynamics boundary, Monte Carlo histograms, and
:func:`sweep_figure`, which picks one of them from the store's dimensions. They read the
dataset and never integrate; the boundary is an analysis (:func:`stability_boundary`)."""

from __future__ import annotations

import tomllib
from collections.abc import Collection, Mapping

import numpy as np
import xarray as xr
from matplotlib.axes import Axes
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from trirotor.analysis.closed_forms import symmetric_parameters
from trirotor.analysis.zero_dynamics import ZeroDynamicsMap, zero_dynamics_map
from trirotor.errors import InputError
from trirotor.model.airframe import AirframeError, resolve_airframe
from trirotor.model.dynamics import EulerModel

__all__ = [
    "MAP_FIELDS",
    "basin_map_figure",
    "draw_outcomes",
    "figure_kind",
    "monte_carlo_figure",
    "parameter_map_figure",
    "sampled_dims",
    "stability_boundary",
    "sweep_figure",
]

MAP_FIELDS = {
    "airframe.body_drag[*]": "d_r",
    "airframe.inertia[*]": "j",
    "airframe.rotors[*].drag": "D_p",
    "airframe.rotors[*].spin_inertia": "J_p",
    "airframe.rotors[*].thrust_coefficient": "k",
    "airframe.mass": "m",
}
"""Sweep fields that are parameters of the zero-dynamics map
(:data:`~trirotor.analysis.zero_dynamics.MAP_PARAMETERS`) of a symmetric trirotor."""

_OUTCOME_COLOURS = {"upright": "tab:green", "other_attitude": "tab:orange"}
_STOP_COLOURS = ("tab:red", "tab:purple", "tab:brown", "tab:gray", "tab:pink", "tab:olive")
_HISTOGRAMS = ("final_position_error", "settling_time", "max_tilt_deg")


def _two_dims(ds: xr.Dataset, x: str | None, y: str | None, what: str) -> tuple[str, str]:
    if "outcome" not in ds or "status" not in ds:
        raise InputError(f"{what}: the sweep kept no outcome and status (metrics.keep)")
    dims = list(ds["outcome"].dims)
    if len(dims) != 2:
        raise InputError(
            f"{what}: needs two dimensions, the outcome has {dims}; select one value of the "
            "others first, e.g. ds.isel(name=0)"
        )
    x = x or dims[0]
    return x, y or (dims[1] if x != dims[1] else dims[0])


def _title(ds: xr.Dataset, text: str) -> str:
    """``text``, after the sweep's name when the dataset is a store's."""
    name = tomllib.loads(ds.attrs["spec"]).get("name") if "spec" in ds.attrs else None
    return f"{name}: {text}" if name else text


def _label(ds: xr.Dataset, name: str) -> str:
    field = ds[name].attrs.get("field")
    return f"{name} ({field})" if field else name


def draw_outcomes(ax: Axes, ds: xr.Dataset, x: str, y: str) -> list[Patch]:
    """Colour each (x, y) cell by outcome (upright hover, another attitude, stopped with the
    event that stopped it); the legend handles of the outcomes present, with their counts."""
    outcome = ds["outcome"].transpose(y, x).values.astype(int)
    status = ds["status"].transpose(y, x).values.astype(int)
    outcomes = ds["outcome"].attrs["flag_meanings"].split()
    statuses = ds["status"].attrs["flag_meanings"].split()
    labels = [*outcomes[:2], *(f"stopped: {s}" for s in statuses[1:])]
    colours = [*(_OUTCOME_COLOURS[o] for o in outcomes[:2]), *_STOP_COLOURS[: len(statuses) - 1]]
    code = np.where(outcome < 2, outcome, 1 + status)  # stopped: 2 + (status - 1)
    norm = BoundaryNorm(np.arange(len(colours) + 1) - 0.5, len(colours))
    ax.pcolormesh(
        ds[x].values, ds[y].values, code, shading="nearest", cmap=ListedColormap(colours), norm=norm
    )
    ax.set_xlabel(_label(ds, x))
    ax.set_ylabel(_label(ds, y))
    return [
        Patch(color=colours[c], label=f"{labels[c]} ({int((code == c).sum())})")
        for c in sorted(set(code.ravel().tolist()))
    ]


def _outcome_figure(ds: xr.Dataset, x: str, y: str, size: tuple[float, float]) -> Figure:
    fig = Figure(figsize=size, layout="constrained")
    ax = fig.add_subplot()
    handles = draw_outcomes(ax, ds, x, y)
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2, fontsize=8)
    ax.set_title(_title(ds, f"outcome of {ds['outcome'].size} runs"))
    return fig


def basin_map_figure(ds: xr.Dataset, x: str | None = None, y: str | None = None) -> Figure:
    """A sweep's outcome over two of its dimensions (a roll x pitch basin map): each cell
    upright hover, another attitude, or stopped, with the event that stopped it.

    Args:
        ds: a sweep store's dataset (:func:`trirotor.sweeps.open_sweep`) with ``outcome`` and
            ``status``; select one value of every other dimension first (``ds.isel(drag=0)``).
        x, y: the dimensions along the axes; default the dataset's two.

    Raises:
        InputError: if the dataset lacks the variables or has other than two dimensions left.
    """
    return _outcome_figure(ds, *_two_dims(ds, x, y, "basin map"), (6.5, 5.2))


def _fixed_airframe_fields(ds: xr.Dataset, x: str, y: str) -> list[str]:
    return [
        str(c.attrs["field"])
        for name, c in ds.coords.items()
        if name not in (x, y) and str(c.attrs.get("field", "")).startswith("airframe.")
    ]


def stability_boundary(
    ds: xr.Dataset, x: str | None = None, y: str | None = None, *, points: int = 32
) -> ZeroDynamicsMap | None:
    """The zero-dynamics analysis of the store's base scenario over its two parameter axes
    (:func:`~trirotor.analysis.zero_dynamics.zero_dynamics_map`, the map of ``trirotor
    analyze``'s zero dynamics) on a ``points`` x ``points`` grid over the swept ranges; its
    ``max_real_part = 0`` level is the stability boundary.

    None where no boundary applies: an axis that is not a map parameter (:data:`MAP_FIELDS`),
    another airframe number fixed by a selection, or an airframe other than the symmetric
    trirotor of the closed forms.
    """
    x, y = _two_dims(ds, x, y, "stability boundary")
    names = [MAP_FIELDS.get(str(ds[d].attrs.get("field"))) for d in (x, y)]
    if None in names or _fixed_airframe_fields(ds, x, y):
        return None
    scenario = tomllib.loads(ds.attrs["scenario"])
    try:
        airframe = resolve_airframe(scenario["airframe"])
        symmetric_parameters(airframe)
    except (AirframeError, ValueError):
        return None
    model = EulerModel(
        airframe,
        reaction=scenario.get("reaction", "physical"),
        rotor_drag=scenario.get("rotor_drag", "absolute"),
    )
    grids = []
    for d in (x, y):  # the figure's extent, kept positive
        v = np.asarray(ds[d].values, dtype=float)
        lo, hi = _extent(v)
        grids.append(np.linspace(max(lo, 0.5 * v.min()), hi, points))
    return zero_dynamics_map(model, (names[0], grids[0]), (names[1], grids[1]))


def parameter_map_figure(
    ds: xr.Dataset,
    x: str | None = None,
    y: str | None = None,
    boundary: ZeroDynamicsMap | None = None,
) -> Figure:
    """A sweep's outcome over two parameter axes (e.g. body drag x rotor drag), with the
    analytic stability boundary (``boundary``, from :func:`stability_boundary`) drawn on top:
    the level max Re(zero-dynamics eigenvalue) = 0, hatched on the unstable side.

    Raises:
        InputError: as :func:`basin_map_figure`, or a boundary over other parameters.
    """
    x, y = _two_dims(ds, x, y, "parameter map")
    fig = Figure(figsize=(7, 5.6), layout="constrained")
    ax = fig.add_subplot()
    handles: list[Patch | Line2D] = list(draw_outcomes(ax, ds, x, y))
    title = _title(ds, f"outcome of {ds['outcome'].size} runs")
    if boundary is not None:
        expected = [MAP_FIELDS.get(str(ds[d].attrs.get("field"))) for d in (x, y)]
        if [boundary.x_name, boundary.y_name] != expected:
            raise InputError(
                f"parameter map: the boundary is over ({boundary.x_name}, {boundary.y_name}), "
                f"the axes {x}, {y} are {expected}"
            )
        Z = boundary.max_real_part
        if np.nanmin(Z) < 0 < np.nanmax(Z):
            ax.contour(
                boundary.x_values,
                boundary.y_values,
                Z,
                levels=[0.0],
                colors="black",
                linewidths=2.0,
            )
            ax.contourf(
                boundary.x_values,
                boundary.y_values,
                Z,
                levels=[0.0, np.inf],
                colors="none",
                hatches=["//"],
            )
            handles.append(
                Line2D(
                    [],
                    [],
                    color="black",
                    lw=2.0,
                    label="zero dynamics max Re = 0 (analysis; // unstable)",
                )
            )
        else:
            side = "stable" if np.nanmax(Z) < 0 else "unstable"
            title += f"; zero dynamics {side} over the whole map (analysis)"
    ax.set_xlim(*_extent(ds[x].values))
    ax.set_ylim(*_extent(ds[y].values))
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2, fontsize=8)
    ax.set_title(title)
    return fig


def _extent(v: np.ndarray) -> tuple[float, float]:
    half = 0.5 * (v.max() - v.min()) / max(len(v) - 1, 1)
    return float(v.min() - half), float(v.max() + half)


def sampled_dims(ds: xr.Dataset) -> list[str]:
    """The dimensions of random axes: a sample-number coordinate with the drawn fields beside."""
    return [
        d
        for d in ds.dims
        if d in ds.coords
        and "field" not in ds[d].attrs
        and any(d in c.dims and "field" in c.attrs for n, c in ds.coords.items() if n != d)
    ]


def monte_carlo_figure(ds: xr.Dataset, metrics: tuple[str, ...] = _HISTOGRAMS) -> Figure:
    """Histograms over every run of a sweep (e.g. +-20 % random inertia): one panel per metric
    of ``metrics`` the store kept, stacked by outcome; runs without a value (never settled,
    stopped) are counted in the panel's title.

    Raises:
        InputError: if the store kept none of ``metrics``.
    """
    kept = [m for m in metrics if m in ds]
    if not kept:
        raise InputError(f"monte carlo: the sweep kept none of {list(metrics)} (metrics.keep)")
    fig = Figure(figsize=(4.2 * len(kept), 4.4), layout="constrained")
    outcome = ds["outcome"].values.ravel() if "outcome" in ds else None
    names = ds["outcome"].attrs["flag_meanings"].split() if outcome is not None else ["runs"]
    colours = [*_OUTCOME_COLOURS.values(), _STOP_COLOURS[0]]
    for ax, name in zip(np.atleast_1d(fig.subplots(1, len(kept))), kept, strict=True):
        values = ds[name].values.ravel().astype(float)
        finite = np.isfinite(values)
        if outcome is None:
            groups = [values[finite]]
        else:
            groups = [values[finite & (outcome == k)] for k in range(len(names))]
        present = [i for i, g in enumerate(groups) if g.size]
        bins = np.histogram_bin_edges(values[finite], bins=20) if finite.any() else 20
        if present:
            ax.hist(
                [groups[i] for i in present],
                bins=bins,
                stacked=True,
                color=[colours[i] for i in present],
                label=[f"{names[i]} ({groups[i].size})" for i in present],
            )
            ax.legend(fontsize=8)
        unit = ds[name].attrs.get("units")
        ax.set_xlabel(f"{name} ({unit})" if unit else name)
        ax.set_ylabel("runs")
        ax.set_title(
            f"{name}: {int((~finite).sum())} of {values.size} runs without a value", fontsize=9
        )
    sampled = sampled_dims(ds)
    fields = [
        str(c.attrs["field"])
        for c in ds.coords.values()
        if "field" in c.attrs and set(c.dims) & set(sampled)
    ]
    fig.suptitle(
        _title(ds, f"{ds[kept[0]].size} runs" + (f", random {', '.join(fields)}" if fields else ""))
    )
    return fig


def figure_kind(dims: Mapping[str, tuple[bool, bool]], kept: Collection[str]) -> str:
    """The figure :func:`sweep_figure` draws for a store with these dimensions (name ->
    (drawn at random, an initial-state axis)) and variables: ``"monte_carlo"``, ``"basin"`` or
    ``"parameter"``; ``trirotor sweep --plot`` asks before the sweep runs.

    Raises:
        InputError: naming the dimensions, or the metrics the figure needs.
    """
    if any(sampled for sampled, _ in dims.values()):
        if not set(_HISTOGRAMS) & set(kept):
            raise InputError(
                f"--plot: Monte Carlo histograms need one of {list(_HISTOGRAMS)} in metrics.keep"
            )
        return "monte_carlo"
    if len(dims) != 2:
        raise InputError(
            f"--plot: draws a store with a random axis or two dimensions, this one has "
            f"{list(dims)}; in Python select one value of the others (ds.isel(...)) and use "
            "tr.plots"
        )
    if not {"outcome", "status"} <= set(kept):
        raise InputError(
            "--plot: a basin or parameter map needs outcome and status in metrics.keep"
        )
    return "basin" if all(state for _, state in dims.values()) else "parameter"


def sweep_figure(ds: xr.Dataset) -> Figure:
    """The figure for a store, picked from its dimensions (:func:`figure_kind`): Monte Carlo
    histograms when it has a random axis; with two dimensions, a basin map when both are
    initial-state axes, otherwise a parameter map with the analytic stability boundary where
    one applies (:func:`stability_boundary`).

    Raises:
        InputError: for any other store, naming its dimensions.
    """
    metric = next(v for v in ds.data_vars if v != "trajectory")
    sampled = sampled_dims(ds)
    dims = {
        d: (d in sampled, str(ds[d].attrs.get("field", "")).startswith("state."))
        for d in ds[metric].dims
    }
    kind = figure_kind(dims, list(ds.data_vars))
    if kind == "monte_carlo":
        return monte_carlo_figure(ds)
    if kind == "basin":
        return basin_map_figure(ds)
    return parameter_map_figure(ds, boundary=stability_boundary(ds))
