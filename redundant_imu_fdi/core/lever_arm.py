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

import math

import numpy as np

from . import chi_square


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


#: the lever-arm regressor's rms over the block test's evidence span may reach this many times
#: calibration's before the accelerometers' block test stops trusting calibration's block noise
#: (:class:`LeverEnvelope`)
LEVER_MARGIN = 2.0
#: blocks the rms is taken over: those the block test's CUSUM needs to reach B_b
#: (core/block_test.py BLOCK_EVIDENCE)
LEVER_SPAN = 4
#: one-sided confidence of the upper bound on calibration's rms (core/block_test.py's)
LEVER_CONFIDENCE = 0.95
#: [w_dot]x in A's row-major slots: (slot, component of w_dot, sign)
_CROSS = ((1, 2, -1.0), (2, 1, 1.0), (3, 2, 1.0), (5, 0, -1.0), (6, 1, -1.0), (7, 0, 1.0))


class LeverEnvelope:
    """
    Whether the body's rotation stays within what a calibration saw, for unknown lever arms.

    An accelerometer at an unknown arm r reads, beyond the origin's specific force, A r with
    A = [w_dot]x + [w]x[w]x = [w_dot]x + w w^T - |w|^2 I (3 x 3). Over a block of n epochs
    its mean is Abar r, so the block means' lever-arm term moves off calibration's by
    (Abar - A_c) r, |.| <= ||Abar - A_c||_F |r| whatever r is (A_c the calibration's mean of
    A; a constant part of A r went into calibration's bias). Calibration measured the block
    noise s_cal over blocks whose deviation L_b = ||Abar_b - A_c||_F had an rms L_cal; their
    lever-arm part, L_b |r| at most, was inside s_cal, so |r| L_cal <= s_cal. Blocks drawn
    like calibration's (a hover that goes on as it was calibrated) are covered by its block
    noise whatever r is: the test's design assumes that noise, not a bound on each block. What
    is not covered is more rotation: the rms of L over the LEVER_SPAN blocks the CUSUM needs
    to reach B_b above LEVER_MARGIN L_cal (L_cal raised to its upper confidence bound over the
    calibration's blocks, chi-square as the block noise) may, in the worst case (the whole
    block spread the arm's), spread the scores LEVER_MARGIN times wider: at 2, E|z| = 1.6
    against the design's alpha / 2 = 2.6 (design_fault_ratio 6, V_jj 3/4), so up to it the
    CUSUM still drifts down; beyond it the calibration's block noise no longer covers the
    blocks (:meth:`exceeded`). L is taken for every window of n consecutive epochs (n the
    block's epochs, rounded down to even; a Monitor block is then one of them to an epoch,
    whatever its phase). The block's mean w_dot is its rate's change over the block, taken as
    the difference of the mean rates of its two halves over half its length: the end points'
    difference (what the block mean of w_dot is) carries two samples' noise and every burst
    at an edge (one gyro's 3-sample burst of 25 deg/s moved it by 0.2 rad/s^2 at 120 Hz and
    started a re-measure in a calm hover), the halves' means n / 2 samples each.
    """

    def __init__(self, n_block: int, period: float, max_dt: float) -> None:
        self.n_block = max(2, int(n_block) // 2 * 2)  # two equal halves
        self._period = float(period)
        self._max_dt = float(max_dt)
        self._calib = np.empty((1024, 12))  # the calibration's rows (grown by doubling)
        self._ncal = 0
        self.mean: np.ndarray | None = None  # A_c (9,)
        self.limit = math.nan  # LEVER_MARGIN L_cal
        self.reset()

    def reset(self) -> None:
        """Forget the epochs' window (start, time jump, a gap)."""
        self._prev = math.nan
        self._ring = np.zeros((self.n_block, 12))
        self._restart()

    def _restart(self) -> None:
        """Empty the window and its running sums (the older half's, the newer half's)."""
        self._count = 0
        self._halves = np.zeros((2, 12))
        self._span = np.zeros(LEVER_SPAN * self.n_block)  # L^2 of the last windows
        self._spans = 0
        self._span_sum = 0.0

    def forget(self) -> None:
        """Drop the calibration's epochs and envelope (a new calibration)."""
        self._ncal = 0
        self.mean = None
        self.limit = math.nan
        self.reset()

    def _row(self, stamp: float, w: np.ndarray) -> list[float] | None:
        """[w (3), w w^T - |w|^2 I (9, row-major)] of the epoch, or None (no rate; a gap)."""
        prev, self._prev = self._prev, stamp
        x, y, z = (float(v) for v in w)
        if not math.isfinite(x + y + z):
            self.reset()
            return None
        if not (0.0 < stamp - prev <= self._max_dt):
            self._restart()  # no window across a gap (NaN at the start)
        xy, xz, yz = x * y, x * z, y * z
        return [x, y, z, -y * y - z * z, xy, xz, xy, -x * x - z * z, yz, xz, yz, -x * x - y * y]

    def _deviation(self, rows: np.ndarray) -> np.ndarray:
        """Abar - A_c (k, 9) of windows given as their rows' sums over each half (k, 2, 12)."""
        h = self.n_block // 2
        wd = (rows[:, 1, :3] - rows[:, 0, :3]) / (h * h * self._period)
        a = (rows[:, 0, 3:] + rows[:, 1, 3:]) / self.n_block
        for slot, comp, sign in _CROSS:
            a[:, slot] += sign * wd[:, comp]
        return a if self.mean is None else a - self.mean

    def _window_deviation2(self, halves: np.ndarray) -> float:
        """||Abar - A_c||_F^2 of one window from its halves' sums (2, 12): _deviation's, scalar."""
        h = self.n_block // 2
        c = 1.0 / (h * h * self._period)
        wd = ((halves[1, :3] - halves[0, :3]) * c).tolist()
        a = ((halves[0, 3:] + halves[1, 3:]) / self.n_block - self.mean).tolist()
        for slot, comp, sign in _CROSS:
            a[slot] += sign * wd[comp]
        return math.fsum(v * v for v in a)

    def calibration_epoch(self, stamp: float, w: np.ndarray) -> None:
        """Keep a calibration epoch's row (a gap ends the calibration's run: rows after it)."""
        row = self._row(stamp, w)
        if row is None or self._count == 0:
            self._ncal = 0
        if row is not None:
            if self._ncal == self._calib.shape[0]:
                self._calib = np.concatenate([self._calib, np.empty_like(self._calib)])
            self._calib[self._ncal] = row
            self._ncal += 1
            self._count += 1

    def close_calibration(self) -> bool:
        """A_c and the limit from the calibration's epochs; False if it held under 2 blocks."""
        rows = self._calib[:self._ncal]
        self._calib, self._ncal = np.empty((1024, 12)), 0  # the rows' memory goes with them
        self.reset()
        n, h = self.n_block, self.n_block // 2
        self.mean, self.limit = None, math.nan
        if rows.shape[0] < 2 * n:
            return False
        c = np.zeros((rows.shape[0] + 1, 12))
        np.cumsum(rows, axis=0, out=c[1:])
        halves = np.stack([c[h:-h] - c[:-n], c[n:] - c[h:-h]], axis=1)  # every window
        dev = self._deviation(halves)
        self.mean = dev.mean(axis=0)
        dev -= self.mean
        blocks = rows.shape[0] // n
        upper = blocks / chi_square.ppf(1.0 - LEVER_CONFIDENCE, blocks)
        self.limit = LEVER_MARGIN * math.sqrt(upper * float(np.mean(np.sum(dev**2, axis=1))))
        return True

    def exceeded(self, stamp: float, w: np.ndarray) -> bool:
        """Whether L's rms over the last LEVER_SPAN blocks' windows is beyond the limit."""
        row = self._row(stamp, w)
        if row is None or self.mean is None:
            return False
        n, h, k, ring, halves = self.n_block, self.n_block // 2, self._count, self._ring, \
            self._halves
        if k >= n:  # the oldest leaves the window
            halves[0] -= ring[k % n]
        if k >= h:  # the newer half's oldest becomes the older half's newest
            mid = ring[(k - h) % n]
            halves[1] -= mid
            halves[0] += mid
        ring[k % n] = row
        halves[1] += row
        self._count = k + 1
        if k + 1 < n:
            return False
        l2 = self._window_deviation2(halves)
        span, j = self._span, self._spans % self._span.size
        self._span_sum += l2 - span[j]
        span[j] = l2
        self._spans += 1
        return math.sqrt(max(self._span_sum, 0.0) / min(self._spans, span.size)) > self.limit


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


__all__ = ['LeverArm', 'LeverEnvelope', 'specific_force']
