"""Safety diagnostics of a run: rotor-speed margin, thrust-cone margin, zero-dynamics stability."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from trirotor.analysis.equilibria import Equilibrium
from trirotor.analysis.zero_dynamics import zero_dynamics
from trirotor.model.airframe import Airframe
from trirotor.model.dynamics import EulerModel
from trirotor.trajectory import Trajectory

__all__ = ["SafetyReport", "safety_report"]


@dataclass(frozen=True)
class SafetyReport:
    """Margins over a trajectory and the warnings they raise.

    ``rotor_margin`` is min_i |Omega_i(t)| / hover speed: alpha of the position output is singular
    at 0. ``thrust_margin`` is min_i F_i(t) / sum_i |F_i(t)|: below 0 some rotor pushes backwards,
    i.e. the demanded thrust direction has left the cone that the rotors deliver with positive
    thrust. ``zero_dynamics_eigenvalues`` are those of the position output at the hover.
    """

    time: np.ndarray
    rotor_margin: np.ndarray
    thrust_margin: np.ndarray
    zero_dynamics_eigenvalues: np.ndarray | None
    warnings: list[str] = field(default_factory=list)

    @property
    def min_rotor_margin(self) -> float:
        return float(self.rotor_margin.min())

    @property
    def min_thrust_margin(self) -> float:
        return float(self.thrust_margin.min())


def safety_report(
    trajectory: Trajectory,
    airframe: Airframe,
    hover: Equilibrium,
    *,
    rotor_warning: float = 0.5,
) -> SafetyReport:
    """Margins of ``trajectory`` (flown by ``airframe`` about the spinning ``hover``)."""
    Omega = trajectory.rotor_speeds
    hover_speed = float(np.max(np.abs(hover.rotor_speeds)))
    rotor = np.abs(Omega).min(axis=1) / hover_speed
    k = np.asarray(airframe.thrust_coefficients)
    h = np.asarray(airframe.handedness)
    F = h * k * Omega * np.abs(Omega)
    thrust = F.min(axis=1) / np.maximum(np.abs(F).sum(axis=1), 1e-300)
    eigenvalues = None
    warnings = []
    if airframe.n_rotors == 3:
        zd = zero_dynamics(EulerModel.from_conventions(airframe, hover.conventions), hover)
        eigenvalues = zd.eigenvalues
        if not zd.stable:
            warnings.append(
                "zero dynamics of the position output are unstable at the hover (max Re "
                f"{zd.max_real_part:+.3g}): output zeroing alone will not hold the attitude"
            )
    i = int(np.argmin(rotor))
    if rotor[i] < rotor_warning:
        warnings.append(
            f"rotor speed margin {rotor[i]:.3f} of hover at t = {trajectory.t[i]:.3f} s "
            f"(below {rotor_warning}): alpha nears singularity"
        )
    j = int(np.argmin(thrust))
    if thrust[j] < 0:
        warnings.append(
            f"at t = {trajectory.t[j]:.3f} s a rotor pushes backwards: the demanded thrust "
            "direction left the cone the rotors can deliver"
        )
    return SafetyReport(trajectory.t, rotor, thrust, eigenvalues, warnings)
