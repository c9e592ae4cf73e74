"""lower(controller): the project's controller objects as a kernel kind and a parameter vector.

Supported: ``None`` (zero torque), :class:`~trirotor.control.OutputZeroing` of a
:class:`~trirotor.control.PositionOutput` (paper Sec. 4.1, relative degree (3, 3, 3)),
:class:`~trirotor.control.relaxed_hover.RelaxedHover` and
:class:`~trirotor.control.relaxed_hover.StabilizedOutputZeroing`, with the references SetPoint,
Spiral, Circle and Switched (step or minimum jerk) of those. Anything else raises a ValueError
naming the type.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from trirotor.control.output_zeroing import OutputZeroing, PositionOutput
from trirotor.control.relaxed_hover import RelaxedHover, StabilizedOutputZeroing
from trirotor.model.dynamics import QuaternionModel
from trirotor.simulation.fast.controllers import (
    NONE,
    OUTPUT_ZEROING,
    RELAXED_HOVER,
    STABILIZED_OUTPUT_ZEROING,
    parameter_layout,
)
from trirotor.simulation.fast.kernels import CompiledModel, compile_model
from trirotor.simulation.fast.references import REFERENCE_SIZE, encode_reference

__all__ = ["LoweredController", "lower"]

_NAMES = {
    NONE: "none",
    OUTPUT_ZEROING: "output_zeroing",
    RELAXED_HOVER: "relaxed_hover",
    STABILIZED_OUTPUT_ZEROING: "stabilized_output_zeroing",
}


@dataclass(frozen=True)
class LoweredController:
    """A controller as the kernels take it.

    Attributes:
        kind: the kernel's law (``trirotor.simulation.fast.controllers`` codes).
        params: cp, float64 (layout: :func:`trirotor.simulation.fast.controllers.parameter_layout`).
        n_inputs: the torques it returns, or None (zero torque fits any plant).
        model: (n_rotors, reaction, rotor_drag) of the model inside the law (output zeroing),
            whose generated alpha/beta it needs; None if it has none.
        has_reference: whether the run records a reference r(t) and the output xi - r.
    """

    kind: int
    params: np.ndarray
    n_inputs: int | None
    model: tuple[int, str, str] | None
    has_reference: bool

    @property
    def name(self) -> str:
        return _NAMES[self.kind]

    @property
    def alpha_event(self) -> bool:
        """Whether the alpha_singular event also watches rcond(alpha) (output zeroing only)."""
        return self.kind == OUTPUT_ZEROING

    def kernels(self, n_rotors: int | None = None) -> CompiledModel:
        """The kernel module the law runs in (its own model's, else ``n_rotors`` rotors)."""
        if self.model is not None:
            return compile_model(self.model[0], self.model[1], self.model[2])
        n = self.n_inputs if n_rotors is None else n_rotors
        if n is None:
            raise ValueError("n_rotors: zero torque needs the rotor count of the plant")
        return compile_model(n)

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        """u(t, x) by the kernel (for checks; simulations call it inside the integrator)."""
        x = np.asarray(x, dtype=np.float64)
        n = x.shape[0] - 13
        module = self.kernels(n).module
        u = np.empty(n)
        module.control(self.kind, float(t), x, self.params, u, module.workspace(n))
        return u


def _quaternion_model(model: Any, where: str) -> QuaternionModel:
    if not isinstance(model, QuaternionModel):
        raise ValueError(
            f"{where}: the numba backend needs a QuaternionModel inside the law, got "
            f"{type(model).__name__}"
        )
    return model


def _output_zeroing_params(oz: OutputZeroing, where: str) -> tuple[QuaternionModel, np.ndarray]:
    if not isinstance(oz.output, PositionOutput):
        raise ValueError(
            f"{where}: OutputZeroing of a {type(oz.output).__name__} is not supported by the "
            "numba backend; supported: PositionOutput"
        )
    model = _quaternion_model(oz.model, where)
    if tuple(oz.degrees) != (3, 3, 3) or model.n_inputs != 3:
        raise ValueError(
            f"{where}: the numba backend's output zeroing needs relative degree (3, 3, 3) and 3 "
            f"rotors, got degrees {tuple(oz.degrees)} and {model.n_inputs} rotors"
        )
    kernels = compile_model(model.n_inputs, model.reaction, model.rotor_drag)
    return model, kernels.parameters(model.airframe)


def lower(controller: Any) -> LoweredController:
    """The kernel kind and parameter vector of ``controller`` (None = zero torque).

    Raises:
        ValueError: for a controller type, output or reference the kernels do not implement.
    """
    if controller is None:
        return LoweredController(NONE, np.zeros(REFERENCE_SIZE), None, None, False)
    if isinstance(controller, OutputZeroing):
        model, pc = _output_zeroing_params(controller, "controller")
        K = np.asarray(controller.K, dtype=np.float64)
        if K.shape != (3, 9):
            raise ValueError(f"controller.K: expected shape (3, 9), got {K.shape}")
        cp = np.concatenate([encode_reference(controller.output.reference), K.ravel(), pc])
        key = (3, model.reaction, model.rotor_drag)
        return _checked(LoweredController(OUTPUT_ZEROING, cp, 3, key, True), 3, len(pc))
    if isinstance(controller, RelaxedHover):
        K = np.asarray(controller.K, dtype=np.float64)
        n = K.shape[0]
        if K.shape != (n, 11 + n):
            raise ValueError(f"controller.K: expected shape ({n}, {11 + n}), got {K.shape}")
        cp = np.concatenate(
            [
                encode_reference(controller.reference),
                K.ravel(),
                np.asarray(controller.r_star, dtype=np.float64),
                np.asarray(controller.u_star, dtype=np.float64),
                [float(controller.max_error)],
            ]
        )
        return _checked(LoweredController(RELAXED_HOVER, cp, n, None, True), n, 0)
    if isinstance(controller, StabilizedOutputZeroing):
        model, pc = _output_zeroing_params(controller.inner, "controller.inner")
        K = np.asarray(controller.K, dtype=np.float64)
        if K.shape != (3, 14):
            raise ValueError(f"controller.K: expected shape (3, 14), got {K.shape}")
        cp = np.concatenate(
            [
                encode_reference(controller.reference),
                K.ravel(),
                np.asarray(controller.r_star, dtype=np.float64),
                [float(controller.max_error)],
                pc,
            ]
        )
        key = (3, model.reaction, model.rotor_drag)
        lowered = LoweredController(STABILIZED_OUTPUT_ZEROING, cp, 3, key, True)
        return _checked(lowered, 3, len(pc))
    raise ValueError(
        f"controller: {type(controller).__name__} is not supported by the numba backend; "
        "supported: None, OutputZeroing (PositionOutput), RelaxedHover, StabilizedOutputZeroing"
    )


def _checked(lowered: LoweredController, n: int, n_params: int) -> LoweredController:
    size = parameter_layout(lowered.kind, n, n_params)[7]
    if lowered.params.shape != (size,):
        raise ValueError(f"controller: {lowered.params.shape[0]} parameters, expected {size}")
    expected = lowered.kernels().n_parameters if n_params else 0
    if n_params != expected:
        raise ValueError(f"controller: model parameters {n_params}, expected {expected}")
    return lowered
