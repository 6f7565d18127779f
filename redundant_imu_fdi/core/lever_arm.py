"""
Lever-arm compensation of accelerometers to the body origin, and its variance.

An accelerometer at r_k (body frame) on a rigid body turning at w with angular
acceleration w_dot measures, along its axis a_k, the specific force of its own place:

    m_k = a_k^T (f_0 + w_dot x r_k + w x (w x r_k)) + errors

so the compensated reading f'_k = m_k - c_k, c_k = a_k^T (w_dot x r_k + w x (w x r_k)), is
a reading of f_0, the specific force at the origin, and the accelerometers' parity runs on
f' as the gyros' runs on their rates. In components (what :meth:`LeverArm.step` computes):

    c_k = w_dot . (r_k x a_k) + (a_k . w)(w . r_k) - (a_k . r_k) |w|^2

w is the gyros' fused rate of the epoch; w_dot its backward difference
(w_k - w_{k-1}) / dt. Why backward: on the MIMU4444 recordings (exp_1-exp_3, 1.3 cm lever
arms, turns by hand) the central difference left 5-15 % less residual between the IMUs
(0.55 against 0.59 m/s^2 rms at 0.5-2 rad/s, 2.7 against 3.0 at 10-20 rad/s), for a
decision one epoch later and a pending epoch in the pipeline; the variance below covers
either, with the same scale.

Variance of c_k ("their uncertainty in the variance"), with the Jacobians

    J_w,k = (a_k . w) r_k + (w . r_k) a_k - 2 (a_k . r_k) w      (d c_k / d w)
    J_a,k = r_k x a_k                                            (d c_k / d w_dot)

- noise of the fused rate, covariance C_n (white): w carries e_k, w_dot (e_k - e_{k-1}) / dt,
  so var = (J_w + J_a / dt) C_n (J_w + J_a / dt)^T + J_a C_n J_a^T / dt^2;
- the gyros' model error (their motion-aware variance s_g^2 per gyro, through the LS:
  C_m = s_g^2 (H^T H)^-1): J_w C_m J_w^T;
- the derivative's own error (a finite difference at 62.5 Hz of a hand's turn): per axis
  |w_dot_k - w_dot_{k-1}|^2 / 3, i.e. the error is as large as the change of w_dot over
  one epoch. Measured on exp_1: the w_dot error that best explains the 24 accelerometer
  channels (least squares over them, epoch by epoch) has an rms of 0.9-1.1 times that
  change at every rate band from 0.5 to 40 rad/s. Times |J_a,k|^2.

Errors of the positions themselves are not modelled (they are configured as exact).
"""
from __future__ import annotations

import numpy as np


class LeverArm:
    """c_k and var c_k per epoch for accelerometers of axes (n, 3) at positions (n, 3) m."""

    def __init__(self, axes: np.ndarray, positions: np.ndarray, sample_rate: float,
                 max_gap: float = 2.5) -> None:
        self.axes = np.asarray(axes, float)
        self.positions = np.asarray(positions, float)
        if self.axes.shape != self.positions.shape or self.axes.shape[1:] != (3,):
            raise ValueError(f'positions: shape {self.positions.shape} for axes {self.axes.shape}')
        self._rxa = np.cross(self.positions, self.axes)  # J_a rows
        self._ar = np.einsum('ij,ij->i', self.axes, self.positions)  # a_k . r_k
        #: s: a step longer than max_gap periods is a gap, w_dot is not formed across it
        self._max_dt = max_gap / float(sample_rate)
        self.reset()

    def reset(self) -> None:
        """Forget the previous epochs (start, reset, time jump, a gap in the gyros)."""
        self._prev: tuple[float, np.ndarray] | None = None
        self._prev_wd: np.ndarray | None = None
        self.w_dot: np.ndarray | None = None

    def step(self, stamp: float, w: np.ndarray, cov_noise: np.ndarray,
             cov_model: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray] | None:
        """
        Return (c (n,), var c (n,)) for the epoch at ``stamp`` with fused rate ``w`` (rad/s).

        ``w`` has noise covariance ``cov_noise`` and model-error covariance ``cov_model``
        (3 x 3); None when w_dot cannot be formed (first epoch, after a gap or a step back).
        """
        prev, self._prev = self._prev, (stamp, w)
        if prev is None:
            self._prev_wd = None
            return None
        dt = stamp - prev[0]
        if not (0.0 < dt <= self._max_dt):
            self._prev_wd = None
            return None
        wd = (w - prev[1]) / dt
        change = wd - (self._prev_wd if self._prev_wd is not None else 0.0)
        self._prev_wd = self.w_dot = wd
        rxa, axes, pos = self._rxa, self.axes, self.positions
        aw, wr = axes @ w, pos @ w
        c = rxa @ wd + aw * wr - self._ar * float(w @ w)
        jw = aw[:, None] * pos + wr[:, None] * axes - 2.0 * self._ar[:, None] * w
        ja = rxa / dt
        j1 = jw + ja
        var = np.einsum('ia,ab,ib->i', j1, cov_noise, j1) + np.einsum(
            'ia,ab,ib->i', ja, cov_noise, ja
        )
        if cov_model is not None:
            var += np.einsum('ia,ab,ib->i', jw, cov_model, jw)
        var += float(change @ change) / 3.0 * np.einsum('ij,ij->i', rxa, rxa)
        return c, np.maximum(var, 0.0)


def specific_force(
    f0: np.ndarray, w: np.ndarray, w_dot: np.ndarray, positions: np.ndarray
) -> np.ndarray:
    """
    (..., n, 3) specific force at each position.

    f_0 + w_dot x r + w x (w x r), for f0, w, w_dot (..., 3) and positions (n, 3) (the simulator's
    and the tests' truth).
    """
    f0, w, wd = (np.asarray(x, float)[..., None, :] for x in (f0, w, w_dot))
    r = np.asarray(positions, float)
    return f0 + np.cross(wd, r) + np.cross(w, np.cross(w, r))


__all__ = ['LeverArm', 'specific_force']
