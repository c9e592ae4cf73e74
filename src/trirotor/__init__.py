"""trirotor: nonlinear modeling, analysis and control of underactuated multirotor UAVs.

The flagship vehicle is the three-rotor, three-input UAV of Kataoka, Sekiguchi and Sampei,
*Nonlinear Control and System Analysis of Trirotor UAV Model*; every model here works for any
rotor layout. Float64 is enabled for JAX on import: rank decisions and Lie derivatives need it.

``import trirotor as tr`` gives the curated public API (``__all__``): airframes and models
(imported with the package), and the analyses, controllers, simulator, results, scenarios and
figures, imported on first use (PEP 562) so that ``import trirotor`` stays as cheap as the
airframe and model modules, which every CLI command pays for.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

import jax

jax.config.update("jax_enable_x64", True)

from trirotor.model.airframe import (  # noqa: E402
    PRESETS,
    Airframe,
    AirframeError,
    Rotor,
    airframe_from_toml,
    airframe_to_toml,
    load_airframe,
    preset,
    resolve_airframe,
    save_airframe,
)
from trirotor.model.conventions import Conventions  # noqa: E402
from trirotor.model.dynamics import (  # noqa: E402
    EulerModel,
    QuaternionModel,
    euler_state_from_quaternion_state,
    quaternion_state_from_euler_state,
)
from trirotor.model.faults import LossOfEffectiveness, PropellerLost  # noqa: E402

if TYPE_CHECKING:  # what the lazy names below resolve to, for type checkers and IDEs
    from trirotor.analysis.controllability import controllability
    from trirotor.analysis.equilibria import find_equilibrium, find_relative_equilibrium
    from trirotor.analysis.report import analyze
    from trirotor.analysis.stabilizability import stabilizability
    from trirotor.analysis.zero_dynamics import zero_dynamics
    from trirotor.control import (
        Circle,
        OutputZeroing,
        PositionOutput,
        SetPoint,
        Spiral,
        Switched,
        lqr,
        output_zeroing,
    )
    from trirotor.control.outputs import SymbolicOutput, state_symbols
    from trirotor.control.relaxed_hover import (
        RelaxedHover,
        StabilizedOutputZeroing,
        relaxed_hover,
        stabilized_output_zeroing,
    )
    from trirotor.scenarios import list_scenarios, load_scenario
    from trirotor.simulation import simulate, simulate_ensemble
    from trirotor.sweeps import sweep
    from trirotor.trajectory import Trajectory
    from trirotor.viz import plots
    from trirotor.viz.viewer import view

# name -> the module it comes from; a name that is the module itself maps to None (plots).
_LAZY: dict[str, tuple[str, str | None]] = {
    # analyses
    "find_equilibrium": ("trirotor.analysis.equilibria", "find_equilibrium"),
    "find_relative_equilibrium": ("trirotor.analysis.equilibria", "find_relative_equilibrium"),
    "analyze": ("trirotor.analysis.report", "analyze"),
    "stabilizability": ("trirotor.analysis.stabilizability", "stabilizability"),
    "controllability": ("trirotor.analysis.controllability", "controllability"),
    "zero_dynamics": ("trirotor.analysis.zero_dynamics", "zero_dynamics"),
    # controllers, their design functions and references
    "PositionOutput": ("trirotor.control", "PositionOutput"),
    "SymbolicOutput": ("trirotor.control.outputs", "SymbolicOutput"),
    "state_symbols": ("trirotor.control.outputs", "state_symbols"),
    "OutputZeroing": ("trirotor.control", "OutputZeroing"),
    "output_zeroing": ("trirotor.control", "output_zeroing"),
    "lqr": ("trirotor.control", "lqr"),
    "SetPoint": ("trirotor.control", "SetPoint"),
    "Spiral": ("trirotor.control", "Spiral"),
    "Circle": ("trirotor.control", "Circle"),
    "Switched": ("trirotor.control", "Switched"),
    "RelaxedHover": ("trirotor.control.relaxed_hover", "RelaxedHover"),
    "relaxed_hover": ("trirotor.control.relaxed_hover", "relaxed_hover"),
    "StabilizedOutputZeroing": ("trirotor.control.relaxed_hover", "StabilizedOutputZeroing"),
    "stabilized_output_zeroing": ("trirotor.control.relaxed_hover", "stabilized_output_zeroing"),
    # simulation and its results
    "simulate": ("trirotor.simulation", "simulate"),
    "simulate_ensemble": ("trirotor.simulation", "simulate_ensemble"),
    "Trajectory": ("trirotor.trajectory", "Trajectory"),
    # the paper's experiments and figures
    "load_scenario": ("trirotor.scenarios", "load_scenario"),
    "list_scenarios": ("trirotor.scenarios", "list_scenarios"),
    "sweep": ("trirotor.sweeps", "sweep"),
    "plots": ("trirotor.viz.plots", None),
    "view": ("trirotor.viz.viewer", "view"),
}


def __getattr__(name: str) -> Any:
    try:
        module_name, attribute = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'trirotor' has no attribute {name!r}") from None
    module = importlib.import_module(module_name)
    value = module if attribute is None else getattr(module, attribute)
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


__all__ = [
    "PRESETS",
    "Airframe",
    "AirframeError",
    "Circle",
    "Conventions",
    "EulerModel",
    "LossOfEffectiveness",
    "OutputZeroing",
    "PositionOutput",
    "PropellerLost",
    "QuaternionModel",
    "RelaxedHover",
    "Rotor",
    "SetPoint",
    "Spiral",
    "StabilizedOutputZeroing",
    "Switched",
    "SymbolicOutput",
    "Trajectory",
    "airframe_from_toml",
    "airframe_to_toml",
    "analyze",
    "controllability",
    "euler_state_from_quaternion_state",
    "find_equilibrium",
    "find_relative_equilibrium",
    "list_scenarios",
    "load_airframe",
    "load_scenario",
    "lqr",
    "output_zeroing",
    "plots",
    "preset",
    "quaternion_state_from_euler_state",
    "relaxed_hover",
    "resolve_airframe",
    "save_airframe",
    "simulate",
    "simulate_ensemble",
    "stabilizability",
    "stabilized_output_zeroing",
    "state_symbols",
    "sweep",
    "view",
    "zero_dynamics",
]
