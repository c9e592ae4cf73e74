"""Controllers (paper Sec. 4 and beyond)."""

from trirotor.control.lqr import LQRDesign, lqr
from trirotor.control.output_zeroing import OutputZeroing, PositionOutput, output_zeroing
from trirotor.control.references import Circle, Reference, SetPoint, Spiral, Switched

__all__ = [
    "Circle",
    "LQRDesign",
    "OutputZeroing",
    "PositionOutput",
    "Reference",
    "SetPoint",
    "Spiral",
    "Switched",
    "lqr",
    "output_zeroing",
]
