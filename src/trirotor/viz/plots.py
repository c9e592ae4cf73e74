"""Figures in the paper's spirit (Fig. 3-6), of the analyses and of sweeps (the latter from
:mod:`trirotor.viz.sweep_figures`). They read results; they never integrate anything. Each
function returns a matplotlib ``Figure`` (no global pyplot state)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure

from trirotor.analysis.controllability import ControllabilityReport
from trirotor.analysis.stabilizability import EquilibriumSet
from trirotor.analysis.zero_dynamics import MAP_PARAMETERS, ZeroDynamicsMap
from trirotor.trajectory import Trajectory
from trirotor.viz.sweep_figures import (
    basin_map_figure,
    monte_carlo_figure,
    parameter_map_figure,
    stability_boundary,
    sweep_figure,
)

__all__ = [
    "basin_map_figure",
    "failure_time_histories",
    "failure_trajectory_3d",
    "fig3_trajectory_3d",
    "fig4_time_histories",
    "fig5_circle_time_histories",
    "fig6_circle_3d",
    "monte_carlo_figure",
    "parameter_map_figure",
    "singular_values_figure",
    "stability_boundary",
    "sweep_figure",
    "zero_dynamics_map_figure",
]

UPRIGHT_DEG = (45.0, float(np.degrees(-np.arctan(1 / np.sqrt(2.0)))))


def _titled(title: str, traj: Trajectory) -> str:
    """The title, with the scenario and airframe that produced the run when they are known."""
    where = ", ".join(str(traj.settings[k]) for k in ("scenario", "airframe") if k in traj.settings)
    return f"{title}\n[{where}]" if where else title


def _early_end(fig: Figure, traj: Trajectory) -> None:
    """Say on the figure why a run ended early."""
    if traj.status != "completed":
        fig.text(
            0.5,
            0.005,
            f"run stopped: {traj.message}",
            ha="center",
            va="bottom",
            color="crimson",
            fontsize=9,
        )


def _trajectory_3d(traj: Trajectory, title: str) -> Figure:
    fig = Figure(figsize=(7.5, 6.5), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    p = traj.position
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color="tab:blue", lw=1.2, label="vehicle")
    if traj.reference.shape[1]:
        r = traj.reference
        jumps = np.nonzero(np.linalg.norm(np.diff(r, axis=0), axis=1) > 1.0)[0]
        broken = np.insert(r, jumps + 1, np.nan, axis=0)  # no line across a target switch
        ax.plot(
            broken[:, 0],
            broken[:, 1],
            broken[:, 2],
            color="tab:orange",
            lw=1.0,
            ls="--",
            label="target",
        )
        for j in jumps:
            ax.scatter(*r[j + 1], color="tab:orange", marker="*", s=80)
            ax.text(
                *r[j], f"target switch at t = {traj.t[j + 1]:.0f} s", fontsize=8, color="tab:orange"
            )
    ax.scatter(*p[0], color="green", s=30, label="start")
    ax.scatter(
        *p[-1], color="crimson" if traj.status != "completed" else "black", s=30, label="end"
    )
    points = np.vstack([p, traj.reference]) if traj.reference.shape[1] else p
    lo, hi = points.min(axis=0), points.max(axis=0)
    half = np.maximum((hi - lo) / 2, 0.1 * float(np.max(hi - lo)) + 1e-9)  # no axis blown up
    centre = (hi + lo) / 2
    ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
    ax.set_ylim(centre[1] - half[1], centre[1] + half[1])
    ax.set_zlim(centre[2] - half[2], centre[2] + half[2])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(_titled(title, traj))
    ax.legend(loc="upper left", fontsize=8)
    _early_end(fig, traj)
    return fig


def _time_histories(traj: Trajectory, title: str, *, failure: bool = False) -> Figure:
    """Position, attitude, rotor speeds, torques; ``failure``: the tilt of body z from the
    vertical instead of the trirotor's upright angles, a spin-rate panel, and the run's jump
    times (t_f, the supervisor's switch) marked."""
    fig = Figure(figsize=(9, 12 if failure else 10), layout="constrained")
    axes = fig.subplots(5 if failure else 4, 1, sharex=True)
    t = traj.t
    colors = ("tab:blue", "tab:orange", "tab:green")
    for i, (name, c) in enumerate(zip("xyz", colors, strict=True)):
        axes[0].plot(t, traj.position[:, i], color=c, label=name)
        if traj.reference.shape[1]:
            axes[0].plot(t, traj.reference[:, i], color=c, ls="--", lw=0.8, label=f"{name} target")
    axes[0].set_ylabel("position (m)")
    axes[0].legend(ncol=6, fontsize=8, loc="upper left")
    eta = np.degrees(traj.euler)
    for i, (name, c) in enumerate(zip(("phi", "theta"), colors, strict=False)):
        axes[1].plot(t, eta[:, i], color=c, label=name)
        if not failure:
            axes[1].axhline(UPRIGHT_DEG[i], color=c, ls=":", lw=0.8, label=f"{name} upright")
    if failure:
        q = traj.quaternion  # body z . e_z = 1 - 2 (q_x^2 + q_y^2)
        tilt = np.degrees(np.arccos(np.clip(1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2), -1.0, 1.0)))
        axes[1].plot(t, tilt, color="black", label="tilt of body z")
        axes[4].plot(t, traj.body_rates[:, 2], color="tab:purple", label="omega_z")
        axes[4].set_ylabel("spin rate (rad/s)")
        axes[4].legend(fontsize=8, loc="upper left")
    axes[1].set_ylabel("attitude (deg)")
    axes[1].legend(ncol=4, fontsize=8, loc="upper left")
    for i in range(traj.n_rotors):
        axes[2].plot(t, traj.rotor_speeds[:, i], label=f"Omega_{i + 1}")
        axes[3].plot(t, traj.u[:, i], label=f"tau_{i + 1}")
    axes[2].set_ylabel("rotor speed (rad/s)")
    axes[3].set_ylabel("motor torque (N m)")
    axes[2].legend(ncol=6, fontsize=8, loc="upper left")
    axes[3].legend(ncol=6, fontsize=8, loc="upper left")
    axes[-1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        if traj.status != "completed":
            ax.axvline(traj.t_end, color="crimson", lw=1.0)
        for jump in traj.settings.get("jump_times", []) if failure else ():
            ax.axvline(jump, color="gray", ls=":", lw=0.8)
    fig.suptitle(_titled(title, traj))
    _early_end(fig, traj)
    return fig


def fig3_trajectory_3d(traj: Trajectory) -> Figure:
    """Paper Fig. 3: the 3D path of the spiral manoeuvre with the target switch."""
    return _trajectory_3d(
        traj, "Position control via output zeroing: spiral moving target (Fig. 3)"
    )


def fig4_time_histories(traj: Trajectory) -> Figure:
    """Paper Fig. 4: position vs target, Euler angles vs upright, rotor speeds, motor torques."""
    return _time_histories(traj, "Manoeuvre control: time histories (Fig. 4)")


def fig5_circle_time_histories(traj: Trajectory) -> Figure:
    """Paper Fig. 5: time histories of the circle motion."""
    return _time_histories(traj, "Circle motion control: time histories (Fig. 5)")


def fig6_circle_3d(traj: Trajectory) -> Figure:
    """Paper Fig. 6: the circle motion in 3D."""
    return _trajectory_3d(traj, "Uniform circle motion (Fig. 6)")


def failure_trajectory_3d(traj: Trajectory) -> Figure:
    """The 3D path of a rotor-failure recovery."""
    return _trajectory_3d(traj, "Rotor-failure recovery: path")


def failure_time_histories(traj: Trajectory) -> Figure:
    """A rotor-failure recovery: position, attitude and tilt, rotor speeds, torques, spin rate;
    the fault time and the supervisor's switch (the run's jump times) dotted."""
    return _time_histories(traj, "Rotor-failure recovery: time histories", failure=True)


def zero_dynamics_map_figure(
    zmap: ZeroDynamicsMap, presets: Mapping[str, tuple[float, float]] | None = None
) -> Figure:
    """Largest real part of the zero-dynamics eigenvalues over two parameters, presets marked."""
    fig = Figure(figsize=(7, 5.5), layout="constrained")
    ax = fig.add_subplot()
    Z = zmap.max_real_part
    bound = float(np.max(np.abs(Z))) or 1.0
    mesh = ax.pcolormesh(
        zmap.x_values, zmap.y_values, Z, cmap="RdBu_r", vmin=-bound, vmax=bound, shading="auto"
    )
    if np.nanmin(Z) < 0 < np.nanmax(Z):
        ax.contour(zmap.x_values, zmap.y_values, Z, levels=[0.0], colors="black", linewidths=1.5)
    fig.colorbar(mesh, ax=ax, label="max Re(zero-dynamics eigenvalue) (1/s)")
    for name, (x, y) in (presets or {}).items():
        ax.scatter([x], [y], color="black", marker="o")
        ax.annotate(name, (x, y), textcoords="offset points", xytext=(6, 6))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(MAP_PARAMETERS[zmap.x_name])
    ax.set_ylabel(MAP_PARAMETERS[zmap.y_name])
    ax.set_title("Zero dynamics of the position output at the spinning hover (black: Re = 0)")
    return fig


def singular_values_figure(
    equilibrium_set: EquilibriumSet | None, controllability: ControllabilityReport | None
) -> Figure:
    """Singular values behind the rank decisions (equilibrium set; Kalman matrix)."""
    fig = Figure(figsize=(10, 4.5), layout="constrained")
    left, right = fig.subplots(1, 2)
    if equilibrium_set is not None:
        s = equilibrium_set.singular_values
        left.semilogy(np.arange(1, len(s) + 1), s, "o-")
        left.axhline(equilibrium_set.tolerance, color="crimson", ls="--", label="rank tolerance")
        left.set_title(
            f"dF/d(x, u): rank {equilibrium_set.rank}, dim E = {equilibrium_set.dimension}"
        )
        left.legend()
    else:
        left.text(0.5, 0.5, "no equilibrium: no equilibrium set", ha="center", va="center")
    left.set_xlabel("index")
    left.set_ylabel("singular value (scaled)")
    if controllability is not None:
        s = controllability.kalman_singular_values
        right.semilogy(np.arange(1, len(s) + 1), s, "o-")
        right.axhline(
            controllability.kalman_tolerance, color="crimson", ls="--", label="rank tolerance"
        )
        right.set_title(
            f"Kalman matrix: rank {controllability.kalman_rank} of {controllability.n_states}"
        )
        right.legend()
    right.set_xlabel("index")
    right.set_ylabel("singular value (scaled)")
    return fig
