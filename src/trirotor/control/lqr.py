"""LQ design on a linearization (python-control), with Bryson-rule default weights."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trirotor.analysis.controllability import Linearization, controllability

__all__ = ["LQRDesign", "lqr"]


@dataclass(frozen=True)
class LQRDesign:
    """u = u0 - K (x - x0) and its closed-loop spectrum."""

    K: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    closed_loop_eigenvalues: np.ndarray

    @property
    def stable(self) -> bool:
        return bool(np.all(self.closed_loop_eigenvalues.real < 0))


def lqr(
    lin: Linearization,
    *,
    Q: np.ndarray | None = None,
    R: np.ndarray | None = None,
    input_scale: np.ndarray | float | None = None,
) -> LQRDesign:
    """LQR on a linearization.

    Default weights follow Bryson's rule: Q = diag(1 / state_scale^2) (the characteristic
    magnitudes carried by the linearization) and R = diag(1 / input_scale^2), with the input
    scale defaulting to the magnitude of the operating-point torques.

    Raises:
        ValueError: if the linearization is not stabilizable (the uncontrollable modes with
            non-negative real part are listed).
    """
    report = controllability(lin)
    bad = report.uncontrollable_modes[report.uncontrollable_modes.real >= 0]
    if len(bad):
        raise ValueError(f"uncontrollable modes {np.round(bad, 6).tolist()}: not stabilizable")
    m = lin.B.shape[1]
    if input_scale is None:
        input_scale = max(float(np.max(np.abs(lin.u0))), 1e-12)
    Q = np.diag(1.0 / lin.state_scale**2) if Q is None else np.asarray(Q, dtype=float)
    R = np.eye(m) / np.asarray(input_scale, dtype=float) ** 2 if R is None else np.asarray(R)
    import control  # here only: python-control imports scipy.signal and pyplot (about 1 s)

    K, _, eigenvalues = control.lqr(lin.A, lin.B, Q, R)
    return LQRDesign(K=np.asarray(K), Q=Q, R=R, closed_loop_eigenvalues=np.asarray(eigenvalues))
