"""
The low-frequency test: a CUSUM per sensor on the parity's block means.

Beside the per-sample SPRT (core/sequential.py), for a bias small against a vibration that is
mostly high-frequency. Every n_b = block_time x sample_rate monitoring epochs the block mean
pbar of the test's parity (the scaled parity the per-sample test steps on) is taken. Its
spread is measured in calibration, not assumed (the parity's autocorrelation makes it differ
from sigma_p / sqrt(n_b) either way): each component's rms of block means over the
calibration, raised to its upper confidence bound over the few blocks a calibration holds
(chi-square, n blocks, known mean 0: s_i sqrt(n / chi2_ppf(1 - BLOCK_CONFIDENCE, n))), then
solved for a block noise s_j per sensor as the noise estimate is (core/noise.py), so that
Sigma = V diag(s^2) V is the block means' covariance. The calibration's rows are taken
cross-fitted (:func:`cross_fitted`): each quarter compensated by an X fitted to the other
three, the spread that leaves beyond those fits' own X error (which the model term below
charges) kept where it exceeds the in-sample one. In-sample the fit takes up the part of
an unmodelled error that the calibration's rate correlates with, and that part is an error
of X in later motion, one constant over a block (three unsynchronised IMUs at 380 deg/s,
clocks -3 to +6 ms, ``lag_model``: X off by 0.016 on imu_3's z row, 25 of its KF stds, after
a 10 s calibration in turns; against the in-sample block noise, 1.42 deg/s, the block means
reached 3.5 of it on imu_3 and isolated it; cross-fitted 1.68 deg/s, the largest block
statistic 0.30 B_b). A bias b on sensor j puts v_j b on pbar
(v_j the projector's column j); the score of sensor j is the GLR direction

    z_j = v_j^T Sigma^+ pbar / sqrt(v_j^T Sigma^+ v_j)      (unit variance under no fault)

so a fault is largest on its own sensor (Cauchy-Schwarz) whatever the noise per sensor. The
CUSUM is the per-sample one's form with the design fault design_fault_ratio x s_j
(alpha_j = design_fault_ratio s_j sqrt(v_j^T Sigma^+ v_j), at least MIN_BLOCK_ALPHA; equal
noise: ratio sqrt(V_jj), the per-sample test's alpha), controlled as (22)-(24) (only the
largest |z| may rise):

    S_j <- max(0, S_j + clip(alpha_j (|z_j| - alpha_j / 2), -h / 4, +h)),  h = B_b / (n_e - 1/8)

B_b = max_j of core/threshold.py's B for alpha_j and the block test's share of the
false-alarm budget (per sensor ma x mtbf x block rate blocks, the union bound of the
per-sample design). The increment is bounded as the per-sample test's (``evidence_time``): no
run of fewer than n_e = BLOCK_EVIDENCE blocks carries S from 0 to B_b (a burst of a few
samples moves one or two block means), one quiet block takes back at most a quarter of one
block's largest step h. h is B_b / (n_e - 1/8), not B_b / n_e: once clipped S takes the values
(4 k - j) h / 4, and with h = B_b / n_e B_b was one of them (16 quarter steps), so whether a
sum of capped and floored blocks that landed on it alarmed was decided by the last bit of the
sum (3 capped, 4 floored, 2 capped blocks fell short of B_b for 19 % of B_b values: the
decision a block, 0.5 s, later, or none). With n_e - 1/8 B_b lies half a quarter step from every
such value: n_e capped blocks reach it (1.03 B_b), n_e - 1 do not (0.77 B_b).
The test has the detector interface the Monitor's decision takes (statistic, alarm, onset,
clear), so an alarm goes the per-sample test's isolation path. Its onset is in the Monitor's
epochs.

After an isolation the set left's block noise is measured again (:meth:`BlockMeanTest.subset`)
from the calibration's block means projected onto it, V' S pbar (S the rows kept: V' S H = 0,
so that is the block mean the set left's parity would have had), with the same upper bound
and per-sensor solve; after a calibration at rest, also from the re-measure window's block
means (the same projection; those were scaled per component of the whole set's parity, so the
projection is the set left's to that scaling), never below the calibration's; and never below
the whole set's split s_idx, so s' = max(s_idx, s_set). Sigma is then V' diag(s'^2) V'. Why
not s_idx alone: the per-sensor solve of the whole set cannot tell an error two sensors share
(a common mount) from noise nobody has, and gives both less than either shows once the other
is gone (two co-aligned IMUs of four sharing one error: s_idx sqrt(2) below what the pair's
other IMU shows among three); the block means of the set left then spread wider than its
Sigma. Why not s_set alone: from the 9 components of three IMUs and the 20 blocks of a 10 s
calibration the solve mostly takes the equal-noise model (its tolerance 3 x 1.166 / sqrt(20)
= 78 %), which puts a quiet sensor at what the loudest component needs (development flights:
s_set / s_idx per sensor 0.27-4.2). Both are measurements of the same blocks; the larger
covers every component of the set left (diag(s'^2) >= diag(s_set^2), so V' diag(s'^2) V'
>= the set's own, which covers its measured spread), and the test is never more sensitive
on a sensor than before the isolation. Both still show only the calibration's motion: an
error two sensors share that later motion excites is split between them while both are in
the set and is the other's fault signature once one is gone, so the set left's test then
waits for a re-measure window of its own block means (:meth:`remeasure`, below; the
per-sample test alone meanwhile), s' <- max(s', s_window).

What calibration did not teach does not average out: an error of the compensation's X_i, b_i
(the KF's covariance W_i, core/compensator.py) is one constant over a block, so a block mean
carries [dX_i, db_i] . u_i (u_i the block's mean of s_k,i [w_k; 1]) in full, against the block
noise D_i = Sigma_ii that is sqrt(n_b) or more below the per-sample sigma_p it is weighed
against in the per-sample test. The block mean is scaled as that test scales its parity,
pbar_i <- pbar_i sqrt(D_i / (D_i + u_i^T W_i u_i)): a rate calibration did not see (a yaw the
calibration window lacked) lowers the block test's sensitivity on the components it reaches
until the learning KF has seen it (W shrinks), instead of reading X's error as a bias.

A calibration at rest measures the block noise of rest: in flight the block means also carry
the unsynchronised IMUs' lag on the angular acceleration (offset x the block's change of rate
over its length) and the X error the learning KF has not yet removed, both one constant or a
slow function of the motion over a block, which no block noise of rest covers (a boot at rest,
then take-off: block means 10-17 of its sigmas, a healthy IMU isolated in every run). When the
calibration left a direction of X unseen (the compensator learns it after calibration), the
test holds no evidence from the calibration's end, and its block noise is measured again in
motion (:meth:`BlockMeanTest.remeasure`): a window of as many blocks as the calibration had
(at least MIN_BLOCKS), from the epoch the learning KF first steps on motion, of the block
means the test would have stepped on (scaled as above), their spread about the window's own
mean raised to its upper confidence bound as in calibration (chi-square, n - 1 degrees of
freedom), and at least sqrt(n_e) x the spread of the means of n_e = BLOCK_EVIDENCE
consecutive blocks (overlapping batch means, :func:`sum_spread_upper`): in motion the block
means are correlated (the lag term follows the rate's change, lag-1 correlation 0.3-0.7 on
the synthetic flight), and the CUSUM sums the n_e blocks it needs to reach B_b, whose spread
one block's does not show. Solved per sensor, never below the calibration's (s_j <- max(s_j,
s_j,motion)). A bias cannot hide in it: one present over the whole window is the window's
mean, not its spread, and the test weighs it against the spread after; one that starts at a
fraction f of the window adds f (1 - f) b^2 <= b^2 / 4 to one block's variance (and to the
n_e-block means', which the sqrt(n_e) then carries to at most about b), only during that one
window, while the per-sample test runs. Its cost: the low-frequency test runs from the
window's end (the calibration's length of blocks after the learning KF's first step: 28-30 s
with a 30 s calibration), the per-sample test alone before it; a vehicle that never moves
never has it. Only a calibration at rest (its median epoch's rate within REST_SIGMA of the
fused noise: core/monitor.py) that left X unseen waits: one in motion measured its block
noise in motion already and is unchanged.

The window's trial (``block_window_trial``, opt-in): the test need not hold while the window
fills. Each block of the window is weighed against the spread of the window's blocks before
it, as :meth:`BlockMeanTest.remeasure` would measure it from them (centred, chi-square with
their n - 1 degrees of freedom, never below the calibration's; at least TRIAL_BLOCKS of them:
2 degrees of freedom bound the spread at 4.4 x its estimate): its scores are that noise's,
its alpha_j and B_b those of the window's start (a CUSUM of unit-variance scores keeps its
run length for any noise they are scored on, and no root of B_b is found again: a root costs
about a second). Its false-alarm argument is the calibration's: each block is weighed against
an upper bound measured on other blocks, of the same motion. No block a statistic sums is in
the spread it is weighed against: while a run is under way (S_j > 0) the spread is frozen at
the blocks before the first block of the earliest run (the cut moves only forward), so a bias
that starts a run does not raise the spread it is weighed against. TRIAL_GAP blocks before the cut
stay out too: a bias that starts inside a block puts only a part of itself into that block,
which may start no run. A bias present from the window's start is the window's mean, not its
spread, and the blocks carry it in full (as after the window). The window then ends at the
first block of its length or after with no run under way, and is measured from all its
blocks as before: a run goes on to its decision on the spread it started on. What it cannot
do: weigh a bias that starts within the window's first TRIAL_BLOCKS + TRIAL_GAP blocks on a
spread without it, nor, from a few blocks, on a tight one (a 5 m/s^2 bias 1.9 s into the
first turns after a ground boot: 3 blocks, a bound 4.4 x their spread, z about 3 against the
capped step's 3.6: docs/results.md "The accelerometers in flight"). With the trial the
window's epochs run in the core Monitor (without it, compiled: fast/monitor.py).

The accelerometers' Monitor (whose X the compensator does not learn after calibration), after
the gyros' calibration at rest, runs on the calibration's block noise while the body's
rotation stays as calibration's, and its window starts at the first window of a block's
length whose rotation is beyond it (core/pipeline.py, core/lever_arm.py LeverEnvelope): the
lever arms left unconfigured put w_dot x r + w x (w x r) into its block means once the body
turns (1.3 cm arms at 2 rad/s rms: a healthy IMU isolated 10-55 s into the turns with rest's
block noise), which a calm hover like its calibration does not, and a calibration can have a
specific force that varies without rotation. Not its own rule: in flight its noise estimate
is the vibration's, against which every flight's specific force counts as at rest.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from . import chi_square
from . import threshold as th
from .monitor_state import MonitorState
from .noise import solve_sensor_noise
from .sequential import isolation_alarm

#: one-sided confidence of the upper bound on sigma_b from the calibration's blocks
BLOCK_CONFIDENCE = 0.95
#: the least number of blocks that carries a statistic from 0 to B_b
BLOCK_EVIDENCE = 4.0
#: a quiet block takes back at most 1 / BLOCK_FLOOR_RATIO of one block's largest step
BLOCK_FLOOR_RATIO = 4.0
#: B_b over one block's largest step: BLOCK_EVIDENCE less half a floor step, so that B_b lies
#: half a floor step from every value the clipped statistic takes (module docstring)
BLOCK_STEPS = BLOCK_EVIDENCE - 0.5 / BLOCK_FLOOR_RATIO
#: the least alpha_j: a sensor far quieter than the others of its axis has a design fault of
#: ratio x s_j that its score barely carries; the CUSUM needs alpha > 1.596 to drift down with
#: no fault (core/threshold.py MIN_ALPHA), and the ARL chain resolves it well from 2
MIN_BLOCK_ALPHA = 2.0
#: the fewest calibration blocks from which sigma_b is estimated (else the test stays off)
MIN_BLOCKS = 4
#: consecutive parts of the calibration's rows, each compensated by a fit on the others
#: (:func:`cross_fitted`)
CROSS_FOLDS = 4
#: blocks per batch of the re-measure window's batch means (the blocks the CUSUM sums to B_b)
WINDOW_BATCH = int(BLOCK_EVIDENCE)
#: the fewest window blocks the window's trial weighs the next against: 2 degrees of freedom,
#: whose 95 % bound is 4.4 x their spread (1 degree: 16 x, a bias of a few block stds unseen)
TRIAL_BLOCKS = 3
#: the window's blocks just before a run (or the block stepped) its trial leaves out of the
#: spread: a bias that starts inside a block puts only a part of itself into that one, which
#: may start no run and would then raise the spread the next blocks are weighed against
TRIAL_GAP = 1


@dataclass
class BlockState:
    """Statistics (ma,), the epoch each was last 0 (ma,), and the running block sum (ma,)."""

    llr: np.ndarray
    last_reset: np.ndarray
    total: np.ndarray
    regressor: np.ndarray | None = None  # (ma, 4) running sum of s_k,i [w_k; 1]
    count: int = 0
    k: int = -1


def block_means(rows: np.ndarray, n_block: int) -> np.ndarray:
    """Mean of each whole block of ``n_block`` rows of (N, m): (N // n_block, m)."""
    rows = np.asarray(rows, float)
    nb = rows.shape[0] // n_block
    return rows[: nb * n_block].reshape(nb, n_block, rows.shape[1]).mean(axis=1)


def cross_fitted(ps: np.ndarray, w: np.ndarray, ridge: float, n_block: int,
                 folds: int = CROSS_FOLDS) -> np.ndarray:
    """
    Return the rows (N, ma) with each component's block spread raised to a cross-fit's.

    ``ps`` = p - X w - b with X, b fitted on all N rows, ``w`` (N, 3) the rates. Cut into
    ``folds`` consecutive parts of whole blocks, each part is compensated by a dX fitted
    (ridge: the KF's prior on X, ``ridge`` (rad/s)^2) to the other parts' rows. In-sample the
    fit takes up of every error the rate correlates with over the window the part it can (an
    unmodelled lag: over a window of turns w_dot is not orthogonal to w), and the block
    means of its residual show less than later block means carry, where that part is an
    error of X. A cross-fitted block mean also carries the other parts' X error,
    s_i^2 wbar^T G^-1 wbar (G = the other parts' w^T w + ridge, wbar the block's mean rate,
    s_i^2 the component's mean square), which the test's model term charges already (u^T W
    u): that expected part is taken off the cross-fitted mean square. Per component the rows
    returned are the in-sample ones where that leaves less than their own block mean
    square, else the cross-fitted ones scaled to it. b is not refitted: the tracking follows
    it in monitoring. It shows part of what later motion meets, not all (module docstring).
    """
    ps = np.asarray(ps, float)
    n = ps.shape[0]
    nb = n // n_block
    if nb < 2 * folds:
        return ps
    a = np.asarray(w, float)
    reg = ridge * np.eye(3)
    edges = np.linspace(0, nb, folds + 1).astype(int) * n_block
    gram = a.T @ a + reg
    cross = a.T @ ps
    out = np.empty_like(ps)
    expected = np.zeros(ps.shape[1])
    s2 = np.mean(ps**2, axis=0)
    for lo, hi in zip(edges[:-1], edges[1:]):
        part = a[lo:hi]
        other = gram - part.T @ part
        coef = np.linalg.solve(other, cross - part.T @ ps[lo:hi])  # (4, ma)
        out[lo:hi] = ps[lo:hi] - part @ coef
        ubar = block_means(part, n_block)
        expected += s2 * float(np.einsum('bi,bi->', ubar, np.linalg.solve(other, ubar.T).T))
    used = edges[-1]
    out[used:] = ps[used:]
    own = np.mean(block_means(ps, n_block) ** 2, axis=0)
    fitted = np.mean(block_means(out, n_block) ** 2, axis=0)
    target = fitted - expected / nb
    raise_it = target > own
    scale = np.sqrt(np.where(raise_it, target, 1.0) / np.maximum(fitted, 1e-300))
    return np.where(raise_it, out * scale, ps)


def sigma_upper(means: np.ndarray, confidence: float = BLOCK_CONFIDENCE,
                centred: bool = False) -> np.ndarray:
    """
    Upper confidence bound on the block means' spread, per column.

    About 0 (the mean known 0: n degrees of freedom), or ``centred`` about the column's own
    mean (n - 1): sqrt(sum (x - xbar)^2 / chi2_ppf(1 - confidence, n - 1)).
    """
    n = means.shape[0]
    if centred:
        dev = means - means.mean(axis=0)
        return np.sqrt(np.sum(dev**2, axis=0) / chi_square.ppf(1.0 - confidence, n - 1))
    s2 = np.mean(means**2, axis=0)
    return np.sqrt(n * s2 / chi_square.ppf(1.0 - confidence, n))


def sum_spread_upper(means: np.ndarray, b: int,
                     confidence: float = BLOCK_CONFIDENCE) -> np.ndarray:
    """
    Upper confidence bound on the spread of means of ``b`` consecutive rows, per column.

    Overlapping batch means (every run of b rows, about their overall mean): the spread that
    correlated rows give their sum, which one row's spread does not show. Their estimate has
    about 2/3 the variance of the non-overlapping batches' (n / b - 1 degrees of freedom), so
    the chi-square bound takes 1.5 (n / b - 1).
    """
    n = means.shape[0]
    c = np.cumsum(np.vstack([np.zeros((1, means.shape[1])), means]), axis=0)
    runs = (c[b:] - c[:-b]) / b
    dof = 1.5 * (n / b - 1.0)
    s2 = np.mean((runs - means.mean(axis=0)) ** 2, axis=0)
    return np.sqrt(dof * s2 / chi_square.ppf(1.0 - confidence, dof))


class BlockMeanTest:
    """The low-frequency test of one Monitor (module docstring)."""

    name = 'block'

    def __init__(self, block_time: float, sample_rate: float, design_fault_ratio: float,
                 mtbf_s: float) -> None:
        n = int(round(block_time * sample_rate))
        if n < 2:
            raise ValueError(f'block_time: {block_time} s is under two samples at '
                             f'{sample_rate} Hz')
        self.n_block = n
        self.ratio = float(design_fault_ratio)
        self._mtbf = float(mtbf_s)
        self._block_rate = sample_rate / n
        self.block_noise: np.ndarray | None = None  # (m,) s_j per sensor, NaN if unmeasured
        #: blocks the last calibration measured the noise from (the re-measure window's length)
        self.calibration_blocks = 0
        self.threshold = math.nan
        self.isolating = False
        self.alpha: np.ndarray | None = None  # (ma,) of the active set; None: the test is off
        #: (the set, its block means (n, ma)) of the calibration and of the re-measure window:
        #: the block noise of every set an isolation reaches is measured from them (subset)
        self._cal_means: tuple[np.ndarray, np.ndarray] | None = None
        self._win_means: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def ready(self) -> bool:
        """Whether the test runs on the active set (a calibration measured its sensors)."""
        return self.alpha is not None

    def calibrate(self, residual: np.ndarray, idx: np.ndarray, projector: np.ndarray,
                  m: int) -> None:
        """Block noise per sensor (m,) from the calibration's compensated parity rows (N, ma)."""
        means = block_means(residual, self.n_block)
        self.block_noise = None
        self._cal_means = self._win_means = None
        self.calibration_blocks = int(means.shape[0])
        if means.shape[0] < MIN_BLOCKS:
            return
        self._cal_means = (np.asarray(idx, np.intp).copy(), means)
        s = sigma_upper(means)
        noise = np.full(m, np.nan)  # a sensor the calibration did not see: unmeasured
        noise[idx] = solve_sensor_noise(s, projector, np.zeros(len(idx)), means.shape[0])
        self.block_noise = noise

    @property
    def window_blocks(self) -> int:
        """Blocks of the re-measure window in motion: the calibration's, at least MIN_BLOCKS."""
        return max(self.calibration_blocks, MIN_BLOCKS)

    def remeasure(self, means: np.ndarray, idx: np.ndarray, projector: np.ndarray) -> None:
        """
        Raise the block noise of ``idx`` to the spread of block means seen in motion.

        ``means`` (n, ma): the scaled block means of the window (module docstring), their
        spread about their own mean (centred :func:`sigma_upper`) solved per sensor; s_j never
        falls below the calibration's.
        """
        means = np.asarray(means, float)
        self._win_means = (np.asarray(idx, np.intp).copy(), means)
        moving = self._moving_noise(means, projector)
        self.block_noise[idx] = np.maximum(self.block_noise[idx], moving)

    @staticmethod
    def _moving_noise(means: np.ndarray, projector: np.ndarray) -> np.ndarray:
        """Per-sensor block noise of a window's block means (n, ma): centred, batch means."""
        n = means.shape[0]
        s = sigma_upper(means, centred=True)
        b = WINDOW_BATCH
        if n >= b * MIN_BLOCKS:
            s = np.maximum(s, math.sqrt(b) * sum_spread_upper(means, b))
        return solve_sensor_noise(s, projector, np.zeros(projector.shape[0]), n)

    @staticmethod
    def _project(stored: tuple[np.ndarray, np.ndarray] | None, idx: np.ndarray,
                 projector: np.ndarray) -> np.ndarray | None:
        """V' S pbar (n, ma') of stored block means onto the set ``idx`` (None: not held)."""
        if stored is None:
            return None
        own, means = stored
        pos = np.searchsorted(own, idx)
        if np.any(pos >= own.size) or not np.array_equal(own[pos], idx):
            return None
        return means[:, pos] @ projector.T

    def subset(self, idx: np.ndarray, projector: np.ndarray) -> np.ndarray | None:
        """
        Block noise (ma',) of the set ``idx`` (projector V') from the stored block means.

        As :meth:`calibrate` (and :meth:`remeasure` if a window was measured) would have
        found for that set alone (module docstring), never below the whole set's s_idx. None:
        no calibration blocks of a set holding ``idx``, or a sensor no parity component sees
        (V'_ii = 0).
        """
        idx = np.asarray(idx, np.intp)
        cal = self._project(self._cal_means, idx, projector)
        if cal is None or np.any(np.diag(projector) < 1e-9):
            return None
        zero = np.zeros(idx.size)
        noise = solve_sensor_noise(sigma_upper(cal), projector, zero, cal.shape[0])
        win = self._project(self._win_means, idx, projector)
        if win is not None:
            noise = np.maximum(noise, self._moving_noise(win, projector))
        if self.block_noise is not None and np.all(np.isfinite(self.block_noise[idx])):
            noise = np.maximum(noise, self.block_noise[idx])
        return noise

    def adopt(self, idx: np.ndarray, noise: np.ndarray) -> None:
        """Take ``noise`` (:meth:`subset`) as the block noise of the set ``idx``."""
        self.block_noise[np.asarray(idx, np.intp)] = noise

    def forget(self) -> None:
        """No calibration blocks (a stored calibration, a recalibration): the test is off."""
        self.block_noise = None
        self._cal_means = self._win_means = None
        self.alpha = None

    def configure(self, idx: np.ndarray, projector: np.ndarray, isolating: bool) -> None:
        """Scores, alpha_j and B_b for the active set ``idx`` (projector V')."""
        self.alpha = None
        noise = self.block_noise
        if noise is None or noise.size <= int(max(idx)) or not np.all(np.isfinite(noise[idx])):
            return
        s2 = noise[idx] ** 2
        scored = self._scores_of(s2, projector)
        if scored is None:
            return
        self._scores, info = scored
        self._diag = np.einsum('ij,j,ij->i', projector, s2, projector)  # Sigma_ii
        alpha = np.maximum(self.ratio * np.sqrt(s2 * info), MIN_BLOCK_ALPHA)
        target = len(idx) * self._mtbf * self._block_rate
        self.threshold = max(th.known_root(float(a), float(target))
                             for a in np.unique(np.round(alpha, 3)))
        self.alpha = alpha
        self._half = 0.5 * alpha
        self.isolating = bool(isolating)
        self._hi = self.threshold / BLOCK_STEPS
        self._lo = -self._hi / BLOCK_FLOOR_RATIO

    @staticmethod
    def _scores_of(s2: np.ndarray, projector: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Score rows v_j^T Sigma^+ / sqrt(v_j^T Sigma^+ v_j) and v^T Sigma^+ v of s2 (None: 0)."""
        sigma_plus = np.linalg.pinv((projector * s2) @ projector.T)
        info = np.einsum('ij,jk,ki->i', projector.T, sigma_plus, projector)  # v^T S+ v
        if not np.all(info > 0):
            return None
        return (projector.T @ sigma_plus) / np.sqrt(info)[:, None], info

    def trial(self, means: np.ndarray, idx: np.ndarray, projector: np.ndarray) -> bool:
        """
        Weigh the re-measure window's next blocks against the spread of its blocks ``means``.

        The window's trial (module docstring): the scores of s_j = max(s_j, s_j,motion(means)),
        the block noise :meth:`remeasure` would set from these blocks (centred, chi-square with
        n - 1 degrees of freedom), never below the calibration's. alpha_j, B_b (the design
        in units of each score's own sigma) and D_i (the model scale's, so the window's own
        block means) stay those :meth:`configure` set: no new root of B_b. False (nothing
        changed): fewer than TRIAL_BLOCKS blocks, the test off, or unscorable.
        """
        means = np.asarray(means, float)
        if means.shape[0] < TRIAL_BLOCKS or not self.ready:
            return False
        noise = np.maximum(self.block_noise[idx], self._moving_noise(means, projector))
        scored = self._scores_of(noise**2, projector)
        if scored is None:
            return False
        self._scores = scored[0]
        return True

    @property
    def score_matrix(self) -> np.ndarray | None:
        """Rows v_j^T Sigma^+ / sqrt(v_j^T Sigma^+ v_j) (ma, ma) of the active set (None: off)."""
        return self._scores.copy() if self.ready else None

    @property
    def block_variance(self) -> np.ndarray | None:
        """D_i = Sigma_ii (ma,): each component's block-mean variance from calibration."""
        return self._diag.copy() if self.ready else None

    def init_state(self) -> BlockState:
        ma = self.alpha.size
        return BlockState(llr=np.zeros(ma), last_reset=np.full(ma, -1, dtype=np.int64),
                          total=np.zeros(ma), regressor=np.zeros((ma, 4)))

    def scores(self, pbar: np.ndarray) -> np.ndarray:
        """Return the scores z (ma,) of a block mean pbar (ma,)."""
        return self._scores @ pbar

    def model_scale(self, u: np.ndarray, model: np.ndarray) -> np.ndarray:
        """
        r_i = sqrt(D_i / (D_i + u_i^T W_i u_i)): the block mean's share of the unlearned model.

        D_i = Sigma_ii; u_i (ma, 4) = mean over the block of s_k,i [w_k; 1] (s_k the per-sample
        test scale the parity carries, w_k the rate); W_i (ma, 4, 4) the covariance of [X_i,
        b_i] left after calibration (core/compensator.py). An error of X_i and b_i is one
        constant over the block: it puts [dX_i, db_i] . u_i into the block mean, which
        averaging does not reduce (the per-sample test weighs it against sigma_p, the block
        test must against its own, far smaller, D_i: a yaw rate calibration never saw).
        """
        q = np.maximum(np.einsum('ia,iab,ib->i', u, model, u), 0.0)
        return np.sqrt(self._diag / (self._diag + q))

    def block_mean(self, state: BlockState, parity: np.ndarray, k: int,
                   rate: np.ndarray | None = None, scale: np.ndarray | None = None,
                   model: np.ndarray | None = None) -> np.ndarray | None:
        """
        Add epoch ``k``'s test parity; at a block's end return its scaled mean and empty the sums.

        ``rate`` (3,), ``scale`` (ma,) of the epoch and ``model`` (W, (ma, 4, 4)): the block
        mean is scaled by :meth:`model_scale` (none given: unscaled). None within a block.
        """
        state.total += parity
        if rate is not None and state.regressor is not None:
            s = 1.0 if scale is None else scale[:, None]
            state.regressor[:, :3] += s * rate
            state.regressor[:, 3:] += s if scale is not None else 1.0
        state.count += 1
        state.k = k
        if state.count < self.n_block:
            return None
        r = 1.0
        if model is not None and rate is not None:
            r = self.model_scale(state.regressor / self.n_block, model)
        pbar = r * state.total / self.n_block
        state.total[:] = 0.0
        if state.regressor is not None:
            state.regressor[:] = 0.0
        state.count = 0
        return pbar

    def step(self, state: BlockState, parity: np.ndarray, k: int,
             rate: np.ndarray | None = None, scale: np.ndarray | None = None,
             model: np.ndarray | None = None) -> bool:
        """Add epoch ``k``'s test parity (:meth:`block_mean`); at a block's end update S: True."""
        pbar = self.block_mean(state, parity, k, rate, scale, model)
        if pbar is None:
            return False
        self.step_mean(state, pbar)
        return True

    def step_mean(self, state: BlockState, pbar: np.ndarray, k: int | None = None) -> None:
        """Update S on the block mean ``pbar`` (ma,) that ended at epoch ``k`` (None: state.k)."""
        if k is not None:
            state.k = k
        k = state.k
        z = np.abs(self.scores(pbar))
        inc = self.alpha * (z - self._half)
        if self.isolating:  # (22)-(24): only the most likely faulty sensor's may rise
            j = int(np.argmax(z))
            rise = inc[j]
            np.minimum(inc, 0.0, out=inc)
            inc[j] = rise
        np.clip(inc, self._lo, self._hi, out=inc)
        llr = state.llr
        llr += inc
        np.maximum(llr, 0.0, out=llr)
        state.last_reset[llr == 0.0] = k

    def statistic(self, state: BlockState) -> np.ndarray:
        return state.llr

    def alarm(self, state: BlockState) -> tuple[np.ndarray, np.ndarray]:
        return isolation_alarm(state.llr, self.threshold, self.isolating)

    def onset(self, state: BlockState) -> np.ndarray:
        return state.last_reset

    def clear(self, state: BlockState, mask) -> None:
        """Restart the statistics (after a detection-only alarm)."""
        if np.any(mask):
            state.llr[:] = 0.0
            state.last_reset[:] = state.k

    @staticmethod
    def ended(state: BlockState, k: int) -> bool:
        """Return whether epoch ``k`` ended a block (its step ran and emptied the sums)."""
        return state.count == 0 and state.k == k

    # ------------------------------------------- the compiled Monitor's state (monitor_state)
    def export_constants(self, st: MonitorState, on: bool, model: bool,
                         window: bool = False) -> None:
        """
        Write the test's constants into ``st``: ``on`` it runs on the active set (configured).

        ``model``: the block mean is scaled by :meth:`model_scale` (the compensator's W).
        ``window``: the re-measure window gathers the active set's block means (configured,
        the test off meanwhile): they are scaled as the test's, by the same constants.
        """
        st.put('block.n', self.n_block)
        st.put('block.on', on)
        st.put('block.model', (on or window) and model)
        if not (on or window):
            return
        st.put('block.isolating', self.isolating)
        st.put('block.threshold', self.threshold)
        st.put('block.hi', self._hi)
        st.put('block.lo', self._lo)
        st.put('block.scores', self._scores)
        st.put('block.diag', self._diag)
        st.put('block.alpha', self.alpha)
        st.put('block.half', self._half)

    @staticmethod
    def export_state(st: MonitorState, state: BlockState) -> None:
        """Copy the block's count and epoch; its sums and statistics become views of ``st``."""
        st.put('block.count', state.count)
        st.put('block.k', state.k)
        state.llr = st.share('block.llr', state.llr)
        state.last_reset = st.share('block.last_reset', state.last_reset)
        state.total = st.share('block.total', state.total)
        state.regressor = st.share('block.regressor', state.regressor)

    @staticmethod
    def import_state(st: MonitorState, state: BlockState) -> None:
        state.count = int(st.get('block.count'))
        state.k = int(st.get('block.k'))
        state.llr = st.take('block.llr', state.llr)
        state.last_reset = st.take('block.last_reset', state.last_reset)
        state.total = st.take('block.total', state.total)
        state.regressor = st.take('block.regressor', state.regressor)
