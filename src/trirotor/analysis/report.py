"""`analyze`: every Section-3 analysis of one airframe in one result object."""

from __future__ import annotations

import dataclasses
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from trirotor.analysis.controllability import (
    ControllabilityReport,
    controllability,
    yaw_free_linearization,
)
from trirotor.analysis.equilibria import (
    Equilibrium,
    find_equilibrium,
    find_relative_equilibrium,
)
from trirotor.analysis.stabilizability import StabilizabilityVerdict, stabilizability
from trirotor.analysis.zero_dynamics import (
    ZeroDynamics,
    linear_decoupling,
    linear_relative_degree,
    position_rows,
    zero_dynamics,
)
from trirotor.model.airframe import Airframe
from trirotor.model.conventions import Conventions, Reaction, RotorDrag
from trirotor.model.dynamics import EulerModel, QuaternionModel

if TYPE_CHECKING:
    from trirotor.analysis import closed_forms

__all__ = ["AnalysisReport", "analyze"]


@dataclass(frozen=True)
class AnalysisReport:
    """Equilibria, Theorem 1/2 verdict, controllability, output structure, zero dynamics."""

    airframe: Airframe
    reaction: Reaction
    rotor_drag: RotorDrag
    equilibrium: Equilibrium
    relative_equilibrium: Equilibrium
    verdict: StabilizabilityVerdict
    controllability: ControllabilityReport | None
    relative_degree: tuple[int, ...] | None
    alpha_rank: int | None
    alpha_singular_set: str
    zero_dynamics: ZeroDynamics | None
    closed_form: dict[str, float] | None
    paper_comparison: list[closed_forms.PaperComparison] | None

    @property
    def conventions(self) -> Conventions:
        return Conventions(self.reaction, self.rotor_drag)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready numbers (complex numbers as [re, im])."""

        def eq(e: Equilibrium) -> dict[str, Any]:
            return {
                "kind": e.kind,
                "exists": e.exists,
                "residual": e.residual,
                "tolerance": e.tolerance,
                "message": e.message,
                "phi": float(e.attitude[0]),
                "theta": float(e.attitude[1]),
                "yaw_rate": e.yaw_rate,
                "rotor_speeds": e.rotor_speeds.tolist(),
                "torques": e.torques.tolist(),
            }

        def cplx(z: np.ndarray) -> list[list[float]]:
            return [[float(v.real), float(v.imag)] for v in np.asarray(z, dtype=complex)]

        v = self.verdict
        E = v.equilibrium_set
        c = self.controllability
        z = self.zero_dynamics
        return {
            "airframe": self.airframe.name,
            "reaction": self.reaction,
            "rotor_drag": self.rotor_drag,
            "equilibrium": eq(self.equilibrium),
            "relative_equilibrium": eq(self.relative_equilibrium),
            "stabilizability": {
                "verdict": v.verdict,
                "reason": v.reason,
                "necessary_condition_holds": v.necessary_condition_holds,
                "n_inputs": v.n_inputs,
                "equilibrium_set": None
                if E is None
                else {
                    "dimension": E.dimension,
                    "rank": E.rank,
                    "directions": list(E.directions),
                    "singular_values": E.singular_values.tolist(),
                    "tolerance": E.tolerance,
                },
            },
            "controllability": None
            if c is None
            else {
                "model": "yaw-free, at the relative equilibrium",
                "n_states": c.n_states,
                "kalman_rank": c.kalman_rank,
                "kalman_singular_values": c.kalman_singular_values.tolist(),
                "kalman_tolerance": c.kalman_tolerance,
                "pbh_rank": c.pbh_rank,
                "pbh_min_margin": float(c.pbh_margins.min()),
                "uncontrollable_modes": cplx(c.uncontrollable_modes),
            },
            "output": {
                "relative_degree": None
                if self.relative_degree is None
                else list(self.relative_degree),
                "alpha_rank": self.alpha_rank,
                "alpha_singular_set": self.alpha_singular_set,
            },
            "zero_dynamics": None
            if z is None
            else {
                "dimension": z.dimension,
                "eigenvalues": cplx(z.eigenvalues),
                "max_real_part": z.max_real_part,
                "stable": z.stable,
            },
            "closed_form": self.closed_form,
            "paper_comparison": None
            if self.paper_comparison is None
            else [
                {
                    "equation": p.equation,
                    "agrees": p.agrees,
                    "paper": str(p.paper),
                    "derived": None if p.derived is None else str(p.derived),
                    "ratio": None if p.ratio is None else str(p.ratio),
                }
                for p in self.paper_comparison
            ],
        }


def analyze(model: EulerModel | QuaternionModel) -> AnalysisReport:
    """Run every analysis of paper Sec. 3 on a model (its airframe, in its conventions).

    The sympy closed forms run in a second thread beside the JAX analyses, whose XLA
    compilations release the interpreter: on two cores the derivation costs little wall time.
    """
    airframe, reaction, rotor_drag = model.airframe, model.reaction, model.rotor_drag
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="trirotor-closed-forms") as pool:
        closed = pool.submit(_closed_forms, airframe, reaction, rotor_drag)
        report = _numeric_analyses(model.euler())
        form, comparison = closed.result()
    return dataclasses.replace(report, closed_form=form, paper_comparison=comparison)


def _closed_forms(
    airframe: Airframe, reaction: Reaction, rotor_drag: RotorDrag
) -> tuple[dict[str, float] | None, list[closed_forms.PaperComparison] | None]:
    """The closed forms' numbers and the comparison with the paper, or None for an airframe
    that is not a symmetric trirotor (or has no finite closed form)."""
    from trirotor.analysis import closed_forms  # sympy's import, too, beside the JAX work

    try:
        closed_forms.symmetric_parameters(airframe)  # before deriving anything
        form = closed_forms.trirotor_closed_form(reaction, rotor_drag).evaluate(airframe)
    except ValueError:
        return None, None
    return form, closed_forms.compare_with_paper(reaction, rotor_drag)


def _numeric_analyses(model: EulerModel) -> AnalysisReport:
    """Everything but the closed forms (left None)."""
    airframe, reaction, rotor_drag = model.airframe, model.reaction, model.rotor_drag
    eq = find_equilibrium(model)
    rel = find_relative_equilibrium(model)
    verdict = stabilizability(model, equilibrium=eq)
    lin = yaw_free_linearization(model, rel) if rel.exists else None
    ctrb = None if lin is None else controllability(lin)
    degrees = alpha_rank = zd = None
    singular_set = "not computed (no relative equilibrium)"
    if lin is not None:  # the output structure on the yaw-free model, where the zero dynamics live
        C = position_rows(lin.A.shape[0])
        degrees = linear_relative_degree(lin.A, lin.B, C)
        if degrees == (3, 3, 3) and airframe.n_rotors == 3:
            singular_set = (
                "alpha = R A diag(2 k_i |Omega_i|) J_Omega / m with J_Omega invertible: "
                "singular exactly where some rotor speed Omega_i = 0"
            )
            zd = zero_dynamics(model, rel, degrees=degrees, linearization=lin)
            alpha = zd.alpha
        else:
            singular_set = (
                f"relative degree {degrees} with {airframe.n_rotors} inputs: the position output "
                "is not a square decoupled output here; zero dynamics not computed"
            )
            alpha = linear_decoupling(lin.A, lin.B, C, degrees)[2]
        alpha_rank = int(np.linalg.matrix_rank(alpha))
    return AnalysisReport(
        airframe=airframe,
        reaction=reaction,
        rotor_drag=rotor_drag,
        equilibrium=eq,
        relative_equilibrium=rel,
        verdict=verdict,
        controllability=ctrb,
        relative_degree=degrees,
        alpha_rank=alpha_rank,
        alpha_singular_set=singular_set,
        zero_dynamics=zd,
        closed_form=None,
        paper_comparison=None,
    )
