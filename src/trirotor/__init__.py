"""trirotor: nonlinear modeling, analysis and control of underactuated multirotor UAVs.

The flagship vehicle is the three-rotor, three-input UAV of Kataoka, Sekiguchi and Sampei,
*Nonlinear Control and System Analysis of Trirotor UAV Model*; every model here works for any
rotor layout. Float64 is enabled for JAX on import: rank decisions and Lie derivatives need it.
"""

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

__all__ = [
    "PRESETS",
    "Airframe",
    "AirframeError",
    "Conventions",
    "EulerModel",
    "QuaternionModel",
    "Rotor",
    "airframe_from_toml",
    "airframe_to_toml",
    "euler_state_from_quaternion_state",
    "load_airframe",
    "preset",
    "quaternion_state_from_euler_state",
    "resolve_airframe",
    "save_airframe",
]
