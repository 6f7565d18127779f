"""
The lag term: each sensor's apparent delay on the body's angular acceleration.

Unsynchronised IMUs (own clocks, resampled, different filter delays) see the rate late or
early; sensor j, tau_j s late, measures h_j . w(t - tau_j) ~ h_j . w - tau_j h_j . w_dot, so
the modified parity carries a term that follows the angular acceleration:

    p_s ~ -V (g o tau) + noise,   g = H w_dot   (g_j = h_j . w_dot, o element by element)

with w_dot the fused rate's change over the epoch, (w_k - w_{k-1}) / dt. tau (m,) is the
least-squares fit over the epochs, exponentially weighted over ``learn_time``:

    S = sum lam^k (g g^T) o V,   r = sum lam^k g o p_s,   tau = -S^+ r

(the normal equations of min |p_s + V (g o tau)|^2; p_s lies in the parity space, V p_s = p_s).
A lag common to all sensors moves no parity (V H = 0): S is singular there and the
pseudo-inverse takes the least-norm tau. Its uncertainty: cov tau = sigma^2 S^+, sigma^2 the
weighted mean residual energy per parity dimension; each sensor's share of it, g_j^2 (S^+)_jj
sigma^2, enters the test's variance as an independent sensor error (as unsynchronised stamps
do), and the compensated parity p_s + V (g o tau) is what the test and the motion-aware
variance see: the variance model charges only what the lag does not explain.

Learned in calibration (no fault, the paper's assumption (a)) and in tracking where the
decision lets the bias learn (a statistic not rising). A bias fault is not correlated with
w_dot (zero mean over a manoeuvre), so the fit does not absorb it.
"""
from __future__ import annotations

import math

import numpy as np

from .monitor_state import MonitorState

#: epochs between two solutions of the normal equations (the fit changes slowly)
SOLVE_EVERY = 32
#: relative cut of S's eigenvalues: below it a direction carries no information (a common lag)
RCOND = 1e-8
#: s: the lag's prior bound; an estimate beyond it is clipped (a 40 ms filter delay at 120 Hz
#: is five samples; more is not a lag but a fault or an unmodelled effect)
MAX_LAG = 0.05


class LagTerm:
    """tau of the module docstring for the active set; off until it has been learned from."""

    def __init__(self, dt: float, learn_time: float = 600.0) -> None:
        self.dt = float(dt)
        self.learn_time = float(learn_time)
        self._lam = math.exp(-self.dt / self.learn_time)
        self.tau = np.zeros(0)
        self.tau_var = np.zeros(0)
        self._S = np.zeros((0, 0))
        self._r = np.zeros(0)
        self._e = 0.0  # weighted residual energy
        self._w = 0.0  # weighted parity dimensions
        self._n = 0
        self._prev: np.ndarray | None = None
        self.g = np.zeros(0)

    def configure(self, geometry, keep: list[int] | None = None) -> None:
        """
        For a new active set; ``keep`` (positions in the old set) carries tau over.

        The sums restart with the kept lags as a prior of their own information (the diagonal
        of the old S): the new V changes every product.
        """
        m = geometry.m
        self.V = geometry.projector
        self.H = geometry.axes
        self._dof = float(m - 3)
        old_tau, old_S, old_var = self.tau, self._S, self.tau_var
        self.tau = np.zeros(m)
        self.tau_var = np.zeros(m)
        self._S = np.zeros((m, m))
        self._r = np.zeros(m)
        if keep is not None and old_tau.size >= len(keep) and len(keep) == m:
            d = np.diag(old_S)[keep]
            self.tau = old_tau[keep].copy()
            self.tau_var = old_var[keep].copy()
            self._S = np.diag(d)
            self._r = -d * self.tau
        else:
            self._e = self._w = 0.0
            self._n = 0
        self._prev = None
        self.g = np.zeros(m)

    def forget_rate(self) -> None:
        """Forget the last rate: the next epoch does not follow it (one was skipped)."""
        self._prev = None

    def regressor(self, rate: np.ndarray, dt: float) -> np.ndarray:
        """Return g = H w_dot for this epoch (zeros on the first epoch after a gap)."""
        prev, self._prev = self._prev, rate
        if prev is None or dt <= 0:
            self.g = np.zeros(self.tau.size)
        else:
            self.g = self.H @ ((rate - prev) / dt)
        return self.g

    def correction(self) -> np.ndarray:
        """V (g o tau): add to the modified parity to remove the lag."""
        return self.V @ (self.g * self.tau)

    def variance(self) -> np.ndarray:
        """(m,) each sensor's variance of the lag's estimate this epoch, g_j^2 var tau_j."""
        return self.g**2 * self.tau_var

    def learn(self, ps: np.ndarray, compensated: np.ndarray) -> None:
        """
        Accumulate one epoch: ``ps`` the modified parity before the lag, ``compensated`` after.

        The residual energy of ``compensated`` gives sigma^2.
        """
        g = self.g
        lam = self._lam
        self._S *= lam
        self._S += np.outer(g, g) * self.V
        self._r *= lam
        self._r += g * ps
        self._e = lam * self._e + float(compensated @ compensated)
        self._w = lam * self._w + self._dof
        self._n += 1
        if self._n % SOLVE_EVERY == 0:
            self.solve()

    def solve(self) -> None:
        """Solve tau = -S^+ r and its variance sigma^2 diag S^+ (module docstring)."""
        s = 0.5 * (self._S + self._S.T)
        if not np.any(s):
            return
        inv = np.linalg.pinv(s, rcond=RCOND, hermitian=True)
        sigma2 = self._e / self._w if self._w > 0 else 0.0
        self.tau = np.clip(-inv @ self._r, -MAX_LAG, MAX_LAG)
        self.tau_var = sigma2 * np.maximum(np.diag(inv), 0.0)

    def state(self) -> dict[str, list[float]]:
        return {'tau': self.tau.tolist(), 'tau_var': self.tau_var.tolist(),
                'S': self._S.ravel().tolist(), 'r': self._r.tolist(),
                'e': [self._e, self._w]}

    def load(self, state: dict) -> None:
        m = self.tau.size
        self.tau = np.asarray(state['tau'], float).reshape(m)
        self.tau_var = np.asarray(state['tau_var'], float).reshape(m)
        self._S = np.asarray(state['S'], float).reshape(m, m)
        self._r = np.asarray(state['r'], float).reshape(m)
        self._e, self._w = (float(v) for v in state['e'])


#: s: prior std of each sensor's lag in the learning KF (``learn_lag``; core/kalman.py
#: LagKalmanFilter). Physics, not a fit: the DOTs' apparent lags are 5-35 ms, their spread
#: about each axis's mean (what the parity sees) within +-19 ms on the shared flights; MAX_LAG
#: is 2.5 of it
LEARN_LAG_STD = 0.02
#: s: the span of the learning KF's lag regressor, w_dot = (w_k - w_{k-N}) / (t_k - t_{k-N}).
#: A one-epoch difference carries the fused rate's noise times sqrt(2) / dt: at 120 Hz and 0.75
#: deg/s of fused noise 2.2 rad/s^2, which times a 20 ms lag is 1.7x a 1.5 deg/s sensor's noise,
#: and the KF takes its regressor as exact (the lag then shrinks towards 0 on every quiet epoch).
#: Over 50 ms the noise is 0.37 rad/s^2 (0.3x); the slope is w_dot 25 ms back, which leaves
#: tau 25 ms w_ddot: 16 % of the lag term at 1 Hz of motion
SLOPE_TIME = 0.05


class RateSlope:
    """
    The fused rate's slope over SLOPE_TIME: the learning KF's lag regressor (rad/s^2).

    ``regressor`` is the slope where every rate of its window moved off calibration's
    (``moving``), else 0: at rest w_dot is 0, and the slope is the differenced noise of the
    very samples whose parity the KF steps on. A burst or a t(3) sample on one gyro at rest
    moves the fused rate past REST_SIGMA (the epoch counts as visible) and enters the parity
    (four co-aligned IMUs) p_j = (3/4) e and, at a window's end or start, the slope +-(e / 4) /
    SLOPE_TIME at once, so the lag state fits tau_j - mean = -+0.15 s whatever e's size (7.5
    of its prior std; -0.13 s measured after a boot at rest), and the take-off then taught X
    that lag. A burst is a few samples, a window SLOPE_TIME / dt + 1 of them.

    w_dot = (w_k - w_{k-N}) / (dt_{k-N+1} + ... + dt_k) over the last N = ``span`` epochs (fewer
    after a start), 0 until two. Held in fixed arrays, oldest first (``rates`` (N + 1, 3),
    ``dts`` (N + 1,), ``n`` rates held, ``run`` the epochs in a row that moved, at most N + 1):
    the compiled Monitor carries them (monitor_state ``slope.*``) and steps them as
    :meth:`update` does, the same sums in the same order.
    """

    def __init__(self, dt: float) -> None:
        self.span = max(1, int(round(SLOPE_TIME / dt))) if dt > 0 else 1
        self.rates = np.zeros((self.span + 1, 3))
        self.dts = np.zeros(self.span + 1)  # dts[i]: the time from rates[i] to rates[i + 1]
        self.n = 0
        self.run = 0
        self.value = np.zeros(3)
        self._zero = np.zeros(3)

    def forget(self) -> None:
        """Start again: the next epoch does not follow the last one (a gap, a new set)."""
        self.n = 0
        self.run = 0
        self.value = np.zeros(3)

    def update(self, rate: np.ndarray, dt: float, moving: bool = True) -> np.ndarray:
        """
        Add this epoch's rate (``dt`` s after the last); returns the slope (0 until two).

        ``moving``: the rate moved off calibration's (Compensator.rest_distance over 1).
        """
        if self.n and not dt > 0:
            self.forget()
        n = self.n
        if n == self.span + 1:  # full: the oldest goes
            self.rates[:-1] = self.rates[1:]
            self.dts[:-2] = self.dts[1:-1]
            n -= 1
        self.rates[n] = rate
        if n:
            self.dts[n - 1] = dt
        self.n = n = n + 1
        self.run = min(self.run + 1, self.span + 1) if moving else 0
        span = 0.0
        for k in range(n - 1):  # in order, as the kernel sums it
            span += float(self.dts[k])
        self.value = (self.rates[n - 1] - self.rates[0]) / span if span > 0 else np.zeros(3)
        return self.value

    @property
    def regressor(self) -> np.ndarray:
        """Return the slope if every rate of a full window moved, else 0 (class docstring)."""
        return self.value if self.run == self.span + 1 else self._zero

    # ------------------------------------------- the compiled Monitor's state (monitor_state)
    def export_constants(self, st: MonitorState) -> None:
        st.put('slope.on', True)

    def export_state(self, st: MonitorState) -> None:
        """Copy the rates, their intervals, the counts and the slope into ``st``."""
        st.put('slope.n', self.n)
        st.put('slope.run', self.run)
        st.put('slope.rates', self.rates)
        st.put('slope.dts', self.dts)
        st.put('slope.value', self.value)

    def import_state(self, st: MonitorState) -> None:
        self.n = int(st.get('slope.n'))
        self.run = int(st.get('slope.run'))
        self.rates = st.get('slope.rates').copy()
        self.dts = st.get('slope.dts').copy()
        self.value = st.get('slope.value').copy()
