"""Controllers (paper Sec. 4 and beyond)."""

from trirotor.control.lqr import LQRDesign, lqr

__all__ = ["LQRDesign", "lqr"]
