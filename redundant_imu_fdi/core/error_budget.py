"""
Covariance of the fused rate including the sensor errors that parity cannot remove.

The LS rate (15) carries, besides noise, the part of misalignment, scale-factor error
and bias that lies in range(H): H^+ ((I + E_SF)(H_n + H_m) - H_n) w + H^+ b. The
two-stage filter estimates V H*_m and V b only (the parity part); the rest is not
observable from redundancy (a rotation of the whole cluster looks like body motion), so
the published covariance adds it as a budget rather than pretending it is removed.
"""
from __future__ import annotations

import numpy as np

from .monitor_state import MonitorState


def sensor_error_variance(
    axes: np.ndarray, rate: np.ndarray, misalignment: float, scale_factor: float, bias: float
) -> np.ndarray:
    """
    Variance of each sensor's error at body rate ``rate`` (rad/s), over the population.

    Misalignment: each axis tilted by an angle of std ``misalignment`` (rad) towards a
    random direction perpendicular to it, giving variance misalignment^2 |w_perp|^2 / 2;
    scale factor: scale_factor^2 (h^T w)^2; bias: bias^2 (rad/s).
    """
    along = axes @ rate
    perp2 = np.maximum(rate @ rate - along * along, 0.0)
    return 0.5 * misalignment**2 * perp2 + scale_factor**2 * along * along + bias**2


def fused_covariance(pinv: np.ndarray, variance: np.ndarray) -> np.ndarray:
    """Pinv diag(variance) pinv^T for independent sensor errors (3 x 3)."""
    return (pinv * variance) @ pinv.T


class ErrorBudget:
    """
    :func:`sensor_error_variance` for fixed axes and stds, as a callable of the rate.

    The per-epoch form (the Monitor's fused covariance): the squared stds are taken once,
    the arithmetic is the function's, term by term, so both give the same bits.
    """

    def __init__(
        self, axes: np.ndarray, misalignment: float, scale_factor: float, bias: float
    ) -> None:
        self.axes = np.ascontiguousarray(axes, dtype=float)
        self._mis = 0.5 * misalignment**2
        self._sf = scale_factor**2
        self._bias = bias**2

    def __call__(self, rate: np.ndarray) -> np.ndarray:
        along = self.axes @ rate
        perp2 = np.maximum(rate @ rate - along * along, 0.0)
        return self._mis * perp2 + self._sf * along * along + self._bias

    def export_constants(self, st: MonitorState) -> None:
        """Write the squared stds into ``st`` (core/monitor_state.py)."""
        st.put('budget.misalignment2', self._mis)
        st.put('budget.scale_factor2', self._sf)
        st.put('budget.bias2', self._bias)
