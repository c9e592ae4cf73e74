"""Sweep figures from real Zarr stores, the sweeps run in this process (``workers=0``): the
analytic zero-dynamics boundary separates the simulated outcomes of h1 over body drag x rotor
drag, and ``trirotor sweep --plot`` draws Monte Carlo histograms of a +-20 % inertia sweep.

Slow: the kernels of two controllers (compiled, or loaded from the run's kernel cache), a
vmapped zero-dynamics map (about 30 s of XLA compile) and 29 designs and runs."""

from __future__ import annotations

import matplotlib.image
import numpy as np
import pytest
from matplotlib.contour import ContourSet
from typer.testing import CliRunner

import trirotor as tr
from trirotor.cli import app
from trirotor.sweeps import open_sweep, spec_from_toml
from trirotor.viz.plots import monte_carlo_figure, parameter_map_figure, stability_boundary

pytestmark = pytest.mark.slow

# h1 (output zeroing, set-point) on the paper preset's airframe with 7 body drags and 3 rotor
# drags: below d_r ~ 9.5e-3 the zero dynamics are unstable (docs/control.md) and the attitude
# runs away (a rotor stops: alpha singular) or settles elsewhere; above, the vehicle hovers
# upright within 10 s.
DRAG_SPEC = """
name = "drag-map"
scenario = "h1-setpoint"
runs_per_chunk = 6

[overrides]
airframe = "paper"
duration = 10.0
saveat = 101

[[axes]]
field = "airframe.body_drag[*]"
start = 4e-3
stop = 1.6e-2
num = 7

[[axes]]
field = "airframe.rotors[*].drag"
start = 0.6e-6
stop = 3.6e-6
num = 3
"""

MONTE_CARLO_SPEC = """
name = "inertia-mc"
scenario = "relaxed-hover"
runs_per_chunk = 8

[overrides]
duration = 4.0
saveat = 201

[[axes]]
name = "inertia_error"
fields = ["airframe.inertia[0][0]", "airframe.inertia[1][1]", "airframe.inertia[2][2]"]
samples = 8
seed = 2
relative = 0.2
"""


def test_the_analytic_boundary_separates_the_simulated_parameter_map(tmp_path):
    ds = tr.sweep(spec_from_toml(DRAG_SPEC), tmp_path / "drag.zarr", workers=0)
    boundary = stability_boundary(ds)
    assert (boundary.x_name, boundary.y_name) == ("d_r", "D_p")
    ax = parameter_map_figure(ds, boundary=boundary).axes[0]
    (contour,) = [c for c in ax.collections if isinstance(c, ContourSet) and not c.filled]
    line = np.concatenate([p.vertices for p in contour.get_paths()])
    d_r, D_p = ds.body_drag.values, ds.drag.values
    assert line[:, 1].min() <= D_p.min() and line[:, 1].max() >= D_p.max()
    upright = ds.outcome.values == 0
    assert 0 < upright.sum() < upright.size
    step = d_r[1] - d_r[0]
    order = np.argsort(line[:, 1])
    for j, drag in enumerate(D_p):
        crossing = np.interp(drag, line[order, 1], line[order, 0])
        # the simulated outcome changes where the analysis says, to one cell
        assert upright[d_r > crossing + step, j].all(), (drag, crossing)
        assert not upright[d_r < crossing - step, j].any(), (drag, crossing)


def test_sweep_plot_draws_monte_carlo_histograms_of_random_inertia(tmp_path):
    spec, out = tmp_path / "mc.toml", tmp_path / "mc.zarr"
    spec.write_text(MONTE_CARLO_SPEC)
    result = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(out), "--workers", "0",
                                      "--plot"])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert f"written {out.with_suffix('.png')}" in result.output
    image = matplotlib.image.imread(out.with_suffix(".png"))
    assert image.shape[:2] == (round(4.4 * 120), round(3 * 4.2 * 120))  # three panels
    ds = open_sweep(out)
    J = np.stack([ds[f"airframe.inertia[{i}][{i}]"].values for i in range(3)])
    assert np.all(np.abs(J / 5e-4 - 1) <= 0.2) and len(np.unique(J)) == J.size
    fig = monte_carlo_figure(ds)
    outcome = ds.outcome.values
    for ax, name in zip(fig.axes, ("final_position_error", "settling_time", "max_tilt_deg"),
                        strict=True):  # fmt: skip
        finite = np.isfinite(ds[name].values)
        counts = [int(sum(p.get_height() for p in c.patches)) for c in ax.containers]
        expected = [int((finite & (outcome == k)).sum()) for k in range(3)]
        assert counts == [n for n in expected if n], name
