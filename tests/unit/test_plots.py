"""Figures read results and never integrate; each is a real, labelled image."""

from __future__ import annotations

import matplotlib.image
import numpy as np
import pytest

from trirotor.trajectory import Trajectory
from trirotor.viz import plots


def synthetic(status="completed", n=50):
    """A hand-made trajectory: plotting must not need a simulation."""
    t = np.linspace(0.0, 10.0, n)
    x = np.zeros((n, 16))
    x[:, 0], x[:, 1], x[:, 2] = np.cos(t), np.sin(t), 0.1 * t
    x[:, 6] = 1.0
    x[:, 13:] = 1942.0
    ref = np.column_stack([np.cos(t), np.sin(t), np.where(t < 5, 0.0, 3.0)])
    return Trajectory(
        t=t,
        x=x,
        u=np.full((n, 3), 3.5e-3),
        output=x[:, 0:3] - ref,
        reference=ref,
        status=status,
        message="rotor 2 speed fell to 3 rad/s at t = 10.0000 s"
        if status != "completed"
        else "completed",
    )


def texts(fig):
    found = [t.get_text() for t in fig.texts]
    for ax in fig.axes:
        found += [ax.get_xlabel(), ax.get_ylabel(), ax.get_title()]
        if hasattr(ax, "get_zlabel"):
            found.append(ax.get_zlabel())
    return " ".join(found)


@pytest.mark.parametrize(
    "make",
    [
        plots.fig3_trajectory_3d,
        plots.fig4_time_histories,
        plots.fig5_circle_time_histories,
        plots.fig6_circle_3d,
        plots.failure_trajectory_3d,
        plots.failure_time_histories,
    ],
)
def test_paper_figures_are_real_labelled_images(make, tmp_path):
    fig = make(synthetic())
    assert "(m)" in texts(fig)
    path = tmp_path / "fig.png"
    fig.savefig(path, dpi=80)
    image = matplotlib.image.imread(path)
    w, h = fig.get_size_inches() * 80
    assert image.shape[:2] == (round(h), round(w)) and image.std() > 0.01
    fig.savefig(tmp_path / "fig.svg")
    assert (tmp_path / "fig.svg").read_text().startswith("<?xml")


def test_failure_figure_adds_tilt_and_spin_and_marks_the_switch():
    """The failure figure has the spin-rate panel, the tilt curve (a 90 deg turn about x here)
    and the run's jump times dotted; the paper's figure has none of them."""
    run = synthetic()
    run.x[:, 6:10] = [np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0]
    run.settings["jump_times"] = [1.0, 1.05]
    fig = plots.failure_time_histories(run)
    assert "spin rate (rad/s)" in texts(fig) and len(fig.axes) == 5
    tilt = next(li for li in fig.axes[1].lines if li.get_label() == "tilt of body z")
    np.testing.assert_allclose(tilt.get_ydata(), 90.0, atol=1e-9)
    assert sum(list(li.get_xdata()) == [1.05, 1.05] for li in fig.axes[4].lines) == 1
    assert len(plots.fig4_time_histories(run).axes) == 4


def test_figures_of_an_early_end_say_why():
    fig = plots.fig4_time_histories(synthetic(status="alpha_singular"))
    assert "run stopped: rotor 2 speed fell" in texts(fig)
    assert "attitude (deg)" in texts(fig) and "motor torque (N m)" in texts(fig)
