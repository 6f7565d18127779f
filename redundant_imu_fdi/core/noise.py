"""
White noise of each sensor, learned from data during calibration.

Parity components carry the noise of every sensor: diag(V R V) = (V o V) sigma^2 (o the
element-wise product), R = diag(sigma^2). Each component's variance is measured robustly (1.4826
MAD: outliers and saturation do not move a median), then the linear system is solved for sigma^2 >=
0 (NNLS). Motion does not inflate the estimate: the compensated parity removes X w + b, and only
the quieter half of the second half of calibration, ranked by the change of the LS rate (angular
acceleration), enters. Ranking by the rate estimate does not bias the parity's noise: with equal
noise H^+ and V project onto orthogonal subspaces, so the two are independent.
"""
from __future__ import annotations

import numpy as np
# at import, not at first use: the first use is the end of a calibration, on the data path
# (the import costs ~0.2 s there)
from scipy.optimize import nnls

#: 1.4826 MAD = sigma for a Gaussian
MAD_TO_STD = 1.482602218505602
#: relative standard error of a MAD-based sigma from n samples ~ 1.166 / sqrt(n)
MAD_SE = 1.166
#: components within 25 % of the common level are sensors of one kind (what is left in a
#: compensated parity after motion differs between components by that much: a soak at
#: 10 deg/s gave +-20 %, and a per-sensor solve then put one gyro 30 % low)
EQUAL_TOL = 0.25


def robust_std(x: np.ndarray, axis: int = 0) -> np.ndarray:
    """1.4826 * median |x - median x| along ``axis``."""
    med = np.median(x, axis=axis, keepdims=True)
    return MAD_TO_STD * np.median(np.abs(x - med), axis=axis)


def solve_sensor_noise(parity_std: np.ndarray, projector: np.ndarray, floor: np.ndarray,
                       n: int) -> np.ndarray:
    """
    Sigma (m,) from the parity components' robust std s_i over n epochs.

    Equal noise gives s_i^2 = sigma^2 V_ii. That model stands unless some component departs from
    the common level sigma_c^2 = sum(s^2 V_ii) / sum(V_ii^2) by more than EQUAL_TOL or 3 standard
    errors (MAD_SE / sqrt(n)), whichever is larger: on a skewed set every component mixes all
    sensors and a per-sensor solve amplifies sampling error (the dodecahedron: +-30 % per sensor
    from 250 epochs, some driven to 0). Otherwise (V o V) sigma^2 = s^2 by NNLS, no sensor below
    half the common level. Either way sigma is then scaled up until every component's implied std
    covers its measured one (the test never runs below what the data show), and floored at
    ``floor`` (LSB / sqrt 12 where the quantization is known).
    """
    s = np.asarray(parity_std, float)
    s2 = s**2
    v = np.diag(projector)
    common = float(np.sum(s2 * v) / np.sum(v * v))
    dev = s / np.sqrt(max(common, 1e-300) * v) - 1.0
    if np.all(np.abs(dev) <= max(EQUAL_TOL, 3.0 * MAD_SE / np.sqrt(max(n, 1)))):
        sig = np.full(s.size, np.sqrt(common))
    else:
        sig2, _ = nnls(projector**2, s2)
        sig = np.sqrt(np.maximum(sig2, 0.25 * common))
    implied = np.sqrt(np.einsum('ij,j,ji->i', projector, sig**2, projector))
    with np.errstate(divide='ignore', invalid='ignore'):
        k = np.nanmax(np.where(implied > 0, s / implied, np.nan), initial=1.0)
    sig = sig * max(1.0, float(k))
    # no filter or test is defined at 0 (noise-free data): at least 1e-15 rad/s
    return np.maximum(sig, np.maximum(floor, 1e-15))


def provisional_noise(parity: np.ndarray, projector: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """
    Return a first estimate from the first epochs of calibration, before the filter runs.

    First differences remove the bias (var of a difference = 2 var).
    """
    d = np.diff(parity, axis=0)
    return solve_sensor_noise(robust_std(d) / np.sqrt(2.0), projector, floor, d.shape[0])


def calibrated_noise(parity: np.ndarray, rates: np.ndarray, projector: np.ndarray,
                     floor: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """
    Estimate the noise at the end of calibration from compensated parities (n, m).

    Also takes the LS rates (n, 3) of the same epochs; returns (sigma, the measured parity
    stds, epochs used).
    """
    parity, rates = second_half(parity, rates)
    parity = quieter_half(parity, rates)
    s = robust_std(parity)
    return solve_sensor_noise(s, projector, floor, parity.shape[0]), s, int(parity.shape[0])


def second_half(*rows: np.ndarray) -> tuple[np.ndarray, ...]:
    """Return the second half of each of ``rows`` (n, .): the filter has converged there."""
    return tuple(np.asarray(r, dtype=float)[r.shape[0] // 2:] for r in rows)


def quieter_half(parity: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """
    Return the rows of ``parity`` (n, m) whose LS rate (``rates`` (n, 3)) changed least.

    The quieter half by the rate's change (angular acceleration; all rows below 8): motion
    does not inflate the estimate.
    """
    if parity.shape[0] >= 8:
        motion = np.r_[np.inf, np.linalg.norm(np.diff(rates, axis=0), axis=1)]
        parity = quieter_rows(parity, motion)
    return parity


def quieter_rows(rows: np.ndarray, motion: np.ndarray) -> np.ndarray:
    """Return the rows of ``rows`` (n, .) whose ``motion`` (n,) is at most its median."""
    return rows[motion <= np.median(motion)]


def subset_noise(rows: tuple[np.ndarray, np.ndarray, np.ndarray], keep: np.ndarray,
                 projector: np.ndarray, pinv: np.ndarray,
                 floor: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """
    Estimate the noise of a subset of the sensors from a calibration's rows of the whole set.

    ``rows``: the :func:`second_half` of the compensated parity p_s, the parity p (n, m) and the
    LS rate w (n, 3); ``keep`` the subset's positions, ``projector`` and ``pinv`` its V' and
    H'^+. The subset's parity is V' S p exactly (V' S H = 0, S the row selection) and its LS
    rate w + H'^+ S p (S m = S H w + S p), so the estimate is the one a calibration of the
    subset alone would make (:func:`calibrated_noise` on its rows); returns the same. Why: the
    per-sensor solve on the whole set splits what two sensors share (a common mount's
    vibration) as if it were nobody's noise; once one of them is gone the other's parity
    carries it in full.
    """
    ps, p, w = rows
    keep = np.asarray(keep, dtype=np.intp)
    sub = quieter_half(ps[:, keep] @ projector.T, w + p[:, keep] @ pinv.T)
    s = robust_std(sub)
    return solve_sensor_noise(s, projector, floor, sub.shape[0]), s, int(sub.shape[0])


def noise_in_use(configured: np.ndarray, estimate: np.ndarray, parity_std: np.ndarray,
                 projector: np.ndarray, n_used: int) -> np.ndarray:
    """
    Return the test never runs below what the data show.

    The data judge the configured noise where they measure it well, per parity component (relative
    standard error MAD_SE / sqrt(n); a per-sensor estimate is far noisier on a skewed set, since
    the solve separates sensors that every component mixes): the configured values stand if no
    component's measured std exceeds the one they imply by more than 3 standard errors; otherwise
    each sensor gets the larger of configured and estimated. 0 = not configured: the estimate.
    """
    if np.any(configured <= 0):
        return np.where(configured > 0, np.maximum(configured, estimate), estimate)
    implied = np.sqrt(np.einsum('ij,j,ji->i', projector, configured**2, projector))
    if np.all(parity_std <= implied * (1.0 + 3.0 * MAD_SE / np.sqrt(max(n_used, 1)))):
        return configured.copy()
    return np.maximum(configured, estimate)


#: fewest epochs a noise estimate is made from (calibrated_noise keeps about a quarter of the
#: calibration's: its quieter half of the second half; RunningNoise its deviations): fewer:
#: nothing measured, no estimate
MIN_NOISE_EPOCHS = 64
#: s: the running mean a sample's deviation is taken about (RunningNoise): short, so that a
#: bias step touches few of the window's samples; its own noise adds 1 / L of the variance
RUNNING_MEAN_TIME = 0.125
#: standard errors above the measured std the test's noise is raised to (RunningNoise: an
#: upper confidence bound for the samples counted, so few samples never lower the noise)
UPPER_Z = 3.0


class RunningNoise:
    """
    The noise measured again in monitoring after a stored calibration; the test never runs below.

    A stored noise is a flight's vibration, which changes from flight to flight. Each epoch's
    compensated parity p_s (ma,) enters as its deviation from the mean of the L epochs before
    it, d = p_s - mean(p_s[-L:]), var d = (1 + 1/L) var p_s for white noise; only the quieter
    half of the epochs by the LS rate's change enters (:func:`quieter_rows`, as in calibration:
    the motion variance covers the rest). The noise in use is max(stored, sigma_u), sigma_u the
    per-sensor solve (:func:`solve_sensor_noise`) of the deviations' robust std raised to
    s (1 + UPPER_Z MAD_SE / sqrt(n)), n the epochs counted: it never starts below the stored
    noise nor below what few epochs show, and falls towards the estimate as they add up. At the
    window's end (``epochs``) the noise is final: max(stored, sigma_u) without the bound, what a
    calibration finds from as many epochs (its quieter half of the second half: a quarter of
    them; here half). A bias cannot raise it: a constant is the parity's mean, which the running
    mean removes; a step touches L of the window's epochs (their median moves by about L / n of
    its scale).
    """

    def __init__(self, stored: np.ndarray, projector: np.ndarray, floor: np.ndarray,
                 sample_rate: float, epochs: int) -> None:
        self.stored = np.asarray(stored, float).copy()
        self._v = projector
        self._floor = floor
        self.window = int(epochs)
        self._L = max(4, int(round(RUNNING_MEAN_TIME * sample_rate)))
        ma = self.stored.size
        self._ring = np.zeros((self._L, ma))
        self._sum = np.zeros(ma)
        self._dev = np.empty((self.window, ma))
        self._motion = np.empty(self.window)
        self._prev_w: np.ndarray | None = None
        self.k = 0  # epochs seen
        self.n = 0  # deviations kept
        self.noise = self.stored.copy()

    @property
    def done(self) -> bool:
        """Whether the window is over (the noise is final)."""
        return self.k >= self.window

    def add(self, ps: np.ndarray, w: np.ndarray) -> bool:
        """Take one epoch's p_s (ma,) and LS rate (3,); return whether :attr:`noise` changed."""
        L = self._L
        slot = self.k % L
        if self.k >= L and self._prev_w is not None:
            self._dev[self.n] = ps - self._sum / L
            self._motion[self.n] = float(np.linalg.norm(w - self._prev_w))
            self.n += 1
        self._sum += ps - self._ring[slot]
        self._ring[slot] = ps
        self._prev_w = np.asarray(w, float).copy()
        self.k += 1
        if self.n < MIN_NOISE_EPOCHS or (self.n % L and not self.done):
            return False
        return self._estimate(0.0 if self.done else UPPER_Z)

    def _estimate(self, z: float) -> bool:
        """Set :attr:`noise` from the deviations so far, their std raised by z standard errors."""
        n = self.n
        dev = self._dev[:n]
        motion = self._motion[:n]
        quiet = quieter_rows(dev, motion)
        s = robust_std(quiet) / np.sqrt(1.0 + 1.0 / self._L)
        s = s * (1.0 + z * MAD_SE / np.sqrt(quiet.shape[0]))
        sig = solve_sensor_noise(s, self._v, self._floor, quiet.shape[0])
        new = np.maximum(self.stored, sig)
        changed = not np.array_equal(new, self.noise)
        self.noise = new
        return changed
