"""Controllers (paper Sec. 4 and beyond): the protocol, references, outputs and the laws."""

from trirotor.control.base import Controller, Feedback, Law, Signals
from trirotor.control.lqr import LQRDesign, lqr
from trirotor.control.output_zeroing import OutputZeroing, output_zeroing
from trirotor.control.outputs import PositionOutput, SymbolicOutput, state_symbols
from trirotor.control.references import Circle, Reference, SetPoint, Spiral, Switched

__all__ = [
    "Circle",
    "Controller",
    "Feedback",
    "LQRDesign",
    "Law",
    "OutputZeroing",
    "PositionOutput",
    "Reference",
    "SetPoint",
    "Signals",
    "Spiral",
    "Switched",
    "SymbolicOutput",
    "lqr",
    "output_zeroing",
    "state_symbols",
]
