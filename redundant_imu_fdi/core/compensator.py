"""
The compensator: two-stage KF (12)-(19), modified parity (21) and its variance.

Calibration: the KF learns X = V H*_m and b from complete epochs (noise from data first
when it is not configured, core/noise.py). After it:

- ``tracking_time`` = 0: X_fix, b_fix frozen (the paper's assumption (b), its figures).
- ``tracking_time`` = tau_t > 0: X stays as calibrated and b follows slow drift (thermal
  drift, bias random walk) by an exponentially weighted mean of the modified parity,
  b <- b + V ((dt/tau_t) scale^2 o p_s): each epoch weighs by its information (scale^2,
  so an epoch of violent motion or of unlearned misalignment teaches nothing), and the
  update is skipped where the decision says a statistic is rising (``learn=False``): a
  step or a ramp faster than tau_t is not absorbed. The KF itself is not run on: with
  priors wide enough for MEMS and tactical noise its covariance spans 1e8 and lost
  definiteness once motion began (a trial gave false isolations 5 s into the first
  manoeuvre after a calibration at rest); its calibrated covariance still scales the test.
- Unlearned directions (``learning``, with tracking and the calibration covariance on, gyros):
  a calibration at rest cannot see X (X w = 0), so its covariance leaves X at its prior and
  the first manoeuvre scales the test down to nothing (a 10 sigma bias was never seen). When
  calibration ends with a direction of X it did not see, lambda_max(W_i[:3, :3]) >
  UNSEEN_FRACTION x_std^2 V_ii for some i (V_ii x_std^2 I is the prior's W_i), the two-stage
  KF keeps stepping after calibration on p - db (the calibration goes on in the directions it
  did not see; b's drift stays the tracking's); X, b and W follow it, so the sensitivity
  comes back as motion makes X observable. Its steps are robust when the calibration's are
  (``KalmanConfig.robust``): a robust calibration that ends in the first motion weighs those
  epochs down and leaves X's covariance wide where they would have shrunk it, and a Gaussian
  step after it then took a jerk's unmodelled residual (the samples' skew on w_dot, chi2 9-15
  times its gate on a real array) for X at the full gain of that wide covariance. It stops for
  good once X at LEARN_RATE is worth at most LEARN_FRACTION of every component's noise
  variance, lambda_max(W_i[:3, :3]) LEARN_RATE^2 <= LEARN_FRACTION sigma_p,i^2. A calibration
  in motion never starts it (its X is known to a fraction 1e-5 or less of the prior).
- Which epochs step it (``visible``): only those whose rate shows the X still unlearned,

      (w - w_c)^T C^-1 (w - w_c) > REST_SIGMA^2  and  v^T W_i v > LEARN_FRACTION sigma_p,i^2
      for some i  (v = [w; 1]),

  w_c the mean rate calibration saw, C the fused rate's noise covariance. The first says the
  vehicle moves (6 sigma of the fused noise in 3 dof: a false "moving" once in 1.3e7 epochs
  at rest; at rest the rate is noise, and X w_noise is not information on X, the noise is in
  the regressor); the second that X w is visible against sigma_p: an epoch it refuses costs
  the test at most 1 % of its sensitivity (scale >= 1 / sqrt(1 + LEARN_FRACTION)) and would
  teach the KF at most a fraction LEARN_FRACTION of what it does not know. Why: a node that
  boots at rest and stays there never stops learning; stepping the KF on every epoch kept it
  in the core for good (the 1 kHz bench at rest dropped 17 % of its sets). With this rule an
  epoch at rest is the compiled kernel's common epoch (the kernel hands an epoch it finds
  visible to the core, ``fast/monitor_kernel``), and once motion brought the core in it keeps
  the epochs until QUIET_TIME of them in a row were not visible (``busy``): a hand-over costs
  about 0.1-0.2 ms, so motion that comes and goes hands over at most once per QUIET_TIME. The
  KF's step costs the core's epoch only while the vehicle moves and X is not yet learned.
- Never on a fault (``learn_delay``, ``learn_gate``): the KF steps on a visible epoch only
  learn_delay epochs after it (n = evidence_time * sample_rate, the least number of samples
  that carries a statistic from 0 to B; QUIET_TIME without a bounded SPRT), and only if in
  between no statistic held more evidence than one sample can add (max_i S_i < B / n;
  LEARN_GATE B without a bound) and the guard did not latch; else the epochs waiting are
  dropped, and so are they at a reconfiguration. Why: while X is unlearned its prior is wide
  and the KF explains any new residual as X w, a fault's too (a bias on a gyro whose rate
  moves, or a fault on a set just reconfigured); it went into X before the test, whose step is
  capped at B / n, had gathered evidence of it (on a 50 Hz set: a 30 sigma bias never
  isolated, a 10 sigma one on a set just reconfigured decided 0.18 s late). A fault the test
  decides in T samples puts some statistic over B / n after about T / n of them, so with the
  delay of n samples no fault decided within n^2 samples (12.5 s at 50 Hz) is learned; one the
  test at its current sensitivity cannot see is indistinguishable from X. Cost: the
  sensitivity comes back n samples later (0.5 s of the tens of seconds motion takes to teach
  X; the boot-at-rest run of the tests: over 0.9 at 76.7 s instead of 76.2 s), and the healthy
  epochs that waited while some statistic stood over B / n are not learned.
- On the rise (``learn_rise``, opt-in): an epoch k_0 is stepped on after its wait unless some
  statistic rose over it by learn_gate B or more, max_i (S_i(k_0 + n) - S_i(k_0)) >=
  learn_gate B, whatever level it stands at (the guard's latch still drops every one). Why:
  an X error the learning took (a jerk's residual) holds a statistic over B / n in the turns
  that would correct it, and the level gate then shuts those epochs out for good. The same
  guarantee for the epochs of a fault: a fault the test decides in T samples raises its
  statistic by about n B / T over the n samples after any of its epochs, whatever level it
  started from, so none decided within n^2 samples is learned (the epochs before its onset
  are healthy data). A healthy spike (one capped step, then a fall of at most a quarter of
  one a sample) drops only the epochs whose wait ends within about four samples of it, not
  every one waiting. No ``held`` shortcut (hold_gate 0): an epoch is queued at any level, so
  the compiled kernel hands every visible one to the core.
- The model error in R (``model_error``, opt-in): the learning KF's R gains the variance of
  what its innovations show beyond H P H^T + R, averaged over its last steps (covariance
  matching, core/kalman.py ModelErrorMatch). Why: R is the white noise alone, and a first hand
  motion after a calibration at rest (lags on w_dot, skew, vibration in the parity) left X
  7-12 times surer of itself than its error on a real array; the next turn then put that
  error times the rate into the test.

The test scale (the calibration's uncertainty, and the motion-aware model error):

    scale_i = sigma_p,i / sqrt(sigma_p,i^2 + v^T W_i v + V_ii s^2(t)),  v = [w; 1]

W_i = sum_jl V_ij V_il cov([X_j; b_j], [X_l; b_l]) from the KF's covariance, refreshed
s^2(t) from core/variance.py.
"""
from __future__ import annotations

from collections import deque

import numpy as np

from .geometry import Geometry
from .kalman import LagKalmanFilter, TwoStageKalmanFilter
from .monitor_state import MonitorState
from .sequential import bound_steps, EVIDENCE_FLOOR_RATIO

#: rad/s: the rate at which the calibration's remaining X uncertainty is judged (1 rad/s,
#: an ordinary manoeuvre of a vehicle; the flights reach 6 rad/s)
LEARN_RATE = 1.0
#: the KF keeps learning while X at LEARN_RATE is worth more than this fraction of a
#: component's noise variance (a sensitivity loss of 1 % at LEARN_RATE)
LEARN_FRACTION = 0.02
#: a direction of X keeping more than this fraction of its prior variance was not seen in
#: calibration (at rest: 1; after seconds of motion: 1e-5 or less)
UNSEEN_FRACTION = 0.01
#: epochs between two checks whether the learning may stop (an eigenvalue per component)
LEARN_CHECK = 16
#: the rate differs from calibration's by more than this many sigma of the fused noise
#: (Mahalanobis, 3 dof: P(chi2_3 > 36) = 7.4e-8 per epoch at rest)
REST_SIGMA = 6.0
#: s: epochs in a row not ``visible`` before the compiled Monitor takes the epochs back
QUIET_TIME = 0.5
#: fraction of B over which a statistic stops the tracking of b (a fault is rising), and the
#: learning of X without a bounded SPRT (core/monitor.py uses it as its LEARN_GATE). With a
#: bounded SPRT it lies at least an eighth of a floor step off the clipped statistic's values
#: (it is n - 1/8 floor steps B / (4 n_c) when 4 n is whole, core/sequential.py bound_steps:
#: rounding cannot pick the epoch the tracking stops at); the learning KF has its own gate.
LEARN_GATE = 0.25


class Compensator:
    """KF state and the modified parity of the active set."""

    def __init__(self, dt: float, tracking_time: float, calibration_covariance: bool,
                 learn_unseen: bool = True, evidence_steps: float = 0.0,
                 floor_steps: float = 0.0, learn_rise: bool = False,
                 model_error: bool = False) -> None:
        self.dt = float(dt)
        n = float(evidence_steps)
        if not (np.isfinite(n) and n >= 0):
            raise ValueError(f'evidence_steps: must be finite and >= 0, got {evidence_steps}')
        nd = float(floor_steps)
        if not (np.isfinite(nd) and nd >= 0):
            raise ValueError(f'floor_steps: must be finite and >= 0, got {floor_steps}')
        #: epochs a visible epoch waits before the KF steps on it (module docstring)
        self.learn_delay = (max(1, int(round(n))) if n > 0
                            else max(1, int(round(QUIET_TIME / self.dt))) if self.dt > 0 else 1)
        cap, floor = bound_steps(n, nd)
        #: evidence (max_i S_i / B) at or over which the waiting epochs are dropped: with a
        #: bounded SPRT, half a floor step under one capped step (B / n_c, bound_steps), so
        #: that a capped sample always closes it (S takes the values k B / n_c - j B / n_f
        #: once clipped: a gate on that lattice was decided by the last bit of a sum, and a
        #: 3 % change of B then flipped which epochs the KF learned from)
        self.learn_gate = ((1.0 - 0.5 / EVIDENCE_FLOOR_RATIO) / cap if n > 1.0 / LEARN_GATE
                           else LEARN_GATE)
        #: evidence (max_i S_i / B) at or over which the next epoch, visible or not, is surely
        #: not queued: learn_gate plus two of the SPRT's largest falls in one step (B / n_f,
        #: ParitySPRT.limit_increment's floor for n_d = ``floor_steps``; one would do, the
        #: second is the rounding's margin); 0 (none) without a floor or with ``learn_rise``
        #: (``held``, ``busy``)
        self.hold_gate = self.learn_gate + 2.0 / floor if nd > 0 and not learn_rise else 0.0
        #: drop a waiting epoch on a statistic's rise over its wait, not its level (docstring)
        self.learn_rise = bool(learn_rise)
        #: the learning KF's R gains the model error its innovations show (``learn_model_error``,
        #: core/kalman.py ModelErrorMatch)
        self.model_error = bool(model_error)
        #: the last epoch's evidence was at or over hold_gate: a fault hypothesis holds
        self.held = False
        #: the visible epochs waiting: (epoch, p - db, w, extra, w_dot or None, S_i / B when
        #: queued or None)
        self._pending: deque[tuple] = deque()
        self._epoch = 0
        #: whether ``learning`` may start at all (the Monitor: gyros only)
        self.learn_unseen = bool(learn_unseen)
        self.tracking_time = float(tracking_time)
        self.calibration_covariance = bool(calibration_covariance)
        self.kf: TwoStageKalmanFilter | None = None
        self.tracking = False
        #: the KF still learns after calibration (the directions calibration did not see)
        self.learning = False
        self._learn_epochs = 0
        #: the rate calibration saw (its mean; zeros for a stored calibration)
        self.rest_rate = np.zeros(3)
        #: C^-1 / REST_SIGMA^2, C the fused rate's noise covariance (None until :meth:`setup`)
        self.rest_inv: np.ndarray | None = None
        #: KF steps taken after calibration (a compiled state built before is stale)
        self.revision = 0
        #: epochs in a row not ``visible`` while learning (QUIET_TIME of them: ``busy`` ends)
        self.quiet = 0
        self._quiet_n = max(1, int(round(QUIET_TIME / self.dt))) if self.dt > 0 else 1
        self._visible = False
        #: the last epoch's rate moved off calibration's while learning (``visible``)
        self.moved = False
        self.db = np.zeros(0)  # bias change tracked since calibration (active set)

    def setup(self, geometry: Geometry, noise: np.ndarray, kf: TwoStageKalmanFilter | None,
              keep: list[int] | None = None, plan: tuple | None = None) -> None:
        """
        For a new active set.

        ``keep`` (positions in the old set) carries the tracked bias change over a reconfiguration:
        db' = V' S db, as the KF's transfer does. ``plan``: :meth:`plan` of the same arguments,
        built earlier (off the data path).
        """
        old_db = self.db
        self.db = np.zeros(geometry.m)
        if keep is not None and old_db.size >= len(keep):
            self.db = geometry.projector @ old_db[keep]
        self.geometry = geometry
        self.kf = kf
        self.V = geometry.projector
        if plan is None:
            plan = self.plan(geometry, noise, kf)
        self._sp2, self.rest_inv, self._vii, self._v2, w = plan
        self._v4 = np.ones(4)
        self.scale_last: np.ndarray | None = None
        if kf is not None:
            self._snapshot()
            self.W = w
        self._gain = self.dt / self.tracking_time if self.tracking_time > 0 else 0.0

    @staticmethod
    def plan(geometry: Geometry, noise: np.ndarray,
             kf: TwoStageKalmanFilter | None) -> tuple:
        """(sigma_p^2, C^-1 / REST_SIGMA^2, diag V, V^2, W or None) of a set (off the path)."""
        v = geometry.projector
        w = None if kf is None else Compensator._w_of(kf, v)
        sp2, rest_inv = Compensator._noise_terms(geometry, noise)
        return sp2, rest_inv, np.diag(v).copy(), v**2, w

    @staticmethod
    def _noise_terms(geometry: Geometry, noise: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """sigma_p^2 and C^-1 / REST_SIGMA^2 (C the fused rate's noise covariance)."""
        return (geometry.parity_std(noise) ** 2,
                np.linalg.pinv(geometry.fused_covariance(noise)) / REST_SIGMA**2)

    def _set_noise_terms(self, noise: np.ndarray) -> None:
        self._sp2, self.rest_inv = self._noise_terms(self.geometry, noise)

    def set_noise(self, noise: np.ndarray) -> None:
        self._set_noise_terms(noise)
        if self.kf is not None:
            self.kf.set_noise(noise)

    def start_tracking(self, after_setup: bool = False) -> None:
        """
        End of calibration: X, b from the KF; b tracked from now on if tracking_time > 0.

        ``after_setup``: called right after :meth:`setup`, the KF not stepped since: X, b and W
        are the KF's already (setup took them, W from the plan), not computed a second time in
        the epoch that reconfigures.
        """
        self.tracking = self.tracking_time > 0 and self.kf is not None
        if not after_setup:
            self._snapshot()
            self._refresh_W()
        self.learning = (self.learn_unseen and self.tracking and self.calibration_covariance
                         and self.unseen())
        if self.learning and self.model_error:
            self.kf.match_model_error()
        self._learn_epochs = 0
        self.quiet = self._quiet_n
        self._visible = False
        self.held = False
        self._pending.clear()

    @property
    def busy(self) -> bool:
        """
        Tell whether the core keeps the epochs: learning, and motion or a step still due.

        Not while a fault hypothesis holds (``held``, nothing waiting): the next epoch is then
        never queued (some statistic stays at or over learn_gate B after the SPRT's largest
        fall), and the compiled kernel runs it even if visible (fast/monitor_kernel: the same
        test, max_i S_i >= hold_gate B, on the state it has).
        Without this a fault at rest, whose bias moves the fused rate by more than REST_SIGMA
        (a 10 sigma bias on one of six gyros: 7 sigma of the fused noise), kept every epoch from
        its onset to its isolation in the core (~0.5 ms each at six gyros): at 1 kHz the node
        fell 0.24 s behind before it decided.
        """
        return self.learning and (bool(self._pending)
                                  or (self.quiet < self._quiet_n and not self.held))

    def rest_distance(self, w: np.ndarray) -> float:
        """(w - w_c)^T C^-1 (w - w_c) / REST_SIGMA^2: over 1, ``w`` moved off calibration's."""
        d = w - self.rest_rate
        return float(d @ self.rest_inv @ d)

    def visible(self, w: np.ndarray) -> bool:
        """
        Tell whether this epoch's rate shows the X still unlearned (module docstring).

        Counts ``quiet`` epochs; False when not learning. ``moved``: the rate's part alone
        (the learning KF's lag regressor, core/lag.py RateSlope).
        """
        if not self.learning:
            self.moved = False
            return False
        vis = self.moved = self.rest_distance(w) > 1.0
        if vis:
            v4 = self._v4
            v4[:3] = w
            q = np.einsum('a,iab,b->i', v4, self.W, v4)
            vis = bool(np.any(q > LEARN_FRACTION * self._sp2))
        self.quiet = 0 if vis else self.quiet + 1
        self._visible = vis
        return vis

    def _top(self) -> np.ndarray:
        """lambda_max(W_i[:3, :3]) per component: the worst direction of X left unknown."""
        return np.linalg.eigvalsh(self.W[:, :3, :3])[:, -1]

    def unseen(self) -> bool:
        """Return whether a direction of X keeps over UNSEEN_FRACTION of its prior variance."""
        prior = self.kf.config.x_std**2 * self._vii
        return bool(np.any(self._top() > UNSEEN_FRACTION * prior))

    def unlearned(self) -> bool:
        """Return whether X at LEARN_RATE is worth over LEARN_FRACTION of some sigma_p,i^2."""
        return bool(np.any(self._top() * LEARN_RATE**2 > LEARN_FRACTION * self._sp2))

    def _learn_unseen(self, quiet: bool, p: np.ndarray | None, w: np.ndarray | None,
                      extra: float, rate_dot: np.ndarray | None = None,
                      levels: np.ndarray | None = None) -> None:
        """
        Queue a visible epoch, step the KF on those that waited learn_delay quiet epochs.

        ``levels`` (S_i / B, with ``learn_rise``): ``quiet`` is then the guard's alone, and an
        epoch is dropped on a rise of learn_gate B over its wait, not a level (module docstring).
        """
        self._epoch += 1
        pending = self._pending
        if not quiet:  # evidence is building up: a fault hypothesis, not motion
            pending.clear()
            return
        if levels is not None:
            levels = np.array(levels, float)
        if self._visible and p is not None:
            pending.append((self._epoch, p - self.db, np.array(w, float), float(extra),
                            None if rate_dot is None else np.array(rate_dot, float), levels))
        stepped = False
        while pending and pending[0][0] <= self._epoch - self.learn_delay:
            _, y, w0, e0, a0, l0 = pending.popleft()
            if levels is not None and (l0.shape != levels.shape
                                       or np.max(levels - l0) >= self.learn_gate):
                continue  # some statistic rose by a capped step over the wait
            # robust as the calibration's steps when the KF's config asks it (calibrate)
            if a0 is None:
                self.kf.step(y, w0, e0, robust=True)
            else:  # the lag's regressor (LagKalmanFilter, ``add_lag``)
                self.kf.step(y, w0, e0, robust=True, rate_dot=a0)
            stepped = True
            self._learn_epochs += 1
            if self._learn_epochs % LEARN_CHECK == 0:
                self._snapshot()
                self._refresh_W()
                if not self.unlearned():
                    self.learning = False
                    pending.clear()
        if stepped:
            self._snapshot()
            self._refresh_W()
            self.revision += 1

    def add_lag(self, lag_std: float) -> TwoStageKalmanFilter:
        """
        Give the learning KF each sensor's clock lag as a state (core/kalman.py LagKalmanFilter).

        Once, at the learning's start (a filter that has it keeps it); X, b and W unchanged (the
        lag enters with its prior, uncorrelated). Returns the KF in force.
        """
        if self.kf is not None and not isinstance(self.kf, LagKalmanFilter):
            self.kf = LagKalmanFilter.from_filter(self.kf, lag_std)
        return self.kf

    def _snapshot(self) -> None:
        kf = self.kf
        self.X = kf.X.copy()
        self.b = kf.b + self.db

    def _refresh_W(self) -> None:
        """W_i of the module docstring from the KF's covariance."""
        self.W = self._w_of(self.kf, self.V)

    @staticmethod
    def _w_of(kf: TwoStageKalmanFilter, v: np.ndarray) -> np.ndarray:
        m = kf.m
        order = np.array([[3 * j, 3 * j + 1, 3 * j + 2, 3 * m + j] for j in range(m)]).ravel()
        q = kf.P[np.ix_(order, order)].reshape(m, 4, m, 4)
        return np.einsum('ij,il,jalb->iab', v, v, q)

    # ------------------------------------------------------------ per epoch
    def calibrate(self, p: np.ndarray, w: np.ndarray, s2: float) -> np.ndarray:
        """
        One calibration epoch: KF step; the parity compensated after it.

        The step is robust to outliers when the KF's config asks it (KalmanConfig.robust,
        opt-in; core/kalman.py): at rest a heavy-tailed sample's rate is its own noise, and the
        Gaussian update teaches X from it (t(3) noise with bursts: X 4-15x its own std at the
        end of a calibration at rest, and the take-off then isolated a healthy IMU).
        """
        kf = self.kf
        kf.step(p, w, s2, robust=True)
        return p - kf.X @ w - kf.b

    def modified(self, p: np.ndarray, w: np.ndarray) -> np.ndarray:
        """(21): p - X w - b with the estimates in force (frozen, or before the update)."""
        return p - self.X @ w - self.b

    def learn(self, ps: np.ndarray, learn: bool, p: np.ndarray | None = None,
              w: np.ndarray | None = None, extra: float = 0.0, evidence: float = 0.0,
              rate_dot: np.ndarray | None = None, levels: np.ndarray | None = None,
              latched: bool = False) -> None:
        """
        Tracking of b after the epoch's test (module docstring); nothing when frozen.

        While ``learning``, the KF's step on the parity ``p`` less the tracked change and the
        rate ``w`` (``extra`` as in :meth:`calibrate`) of an epoch :meth:`visible` found showing
        X, learn_delay epochs later if no statistic rose over learn_gate B meanwhile
        (``evidence`` = max_i S_i / B, module docstring); X, b and W from it. ``rate_dot``: the
        lag's regressor w_dot of the epoch, rad/s^2 (after :meth:`add_lag`). With
        ``learn_rise``: ``levels`` (S_i / B) and ``latched`` (the guard's) gate it instead.
        """
        if self.learning:
            self.held = self.hold_gate > 0 and evidence >= self.hold_gate
            if self.learn_rise and levels is not None:
                self._learn_unseen(not latched, p, w, extra, rate_dot, levels)
            else:
                self._learn_unseen(learn and evidence < self.learn_gate, p, w, extra, rate_dot)
        if self.tracking and learn and self.scale_last is not None:
            step = self.V @ (self._gain * self.scale_last**2 * ps)
            self.db += step
            self.b += step

    def scale(self, w: np.ndarray, s2: float, extra: np.ndarray | None = None) -> np.ndarray:
        """
        sigma_p / sqrt(sigma_p^2 + var e + V_ii s^2 [+ extra]) (module docstring).

        ``extra`` (m,): each sensor's variance beyond noise and model error, independent between
        sensors, carried into the parity as sum_j V_ij^2 extra_j: the (h_j . w_dot dt_j)^2 of
        unsynchronised stamps, and for accelerometers the variance of their lever-arm compensation
        (core/lever_arm.py).
        """
        var = self._sp2 + self._vii * s2
        if extra is not None:
            var = var + self._v2 @ extra
        if self.calibration_covariance:
            v4 = self._v4
            v4[:3] = w
            # a quadratic form of a covariance: >= 0 up to rounding
            var = var + np.maximum(np.einsum('a,iab,b->i', v4, self.W, v4), 0.0)
        self.scale_last = s = np.sqrt(self._sp2 / var)
        return s

    # ------------------------------------------- the compiled Monitor's state (monitor_state)
    def export_constants(self, st: MonitorState, modified: bool, covariance: bool) -> None:
        """
        Write the test's constants into ``st``.

        ``modified``: X of (21) (else zeros: the raw parity); ``covariance``: W (else zeros).
        """
        ma = st.dims.ma
        st.put('compensator.tracking', bool(self.tracking))
        st.put('compensator.learning', bool(self.learning and modified))
        st.put('compensator.learn_fraction', LEARN_FRACTION)
        st.put('compensator.hold_gate', self.hold_gate if self.learning and modified else 0.0)
        st.put('compensator.rest_rate', self.rest_rate)
        st.put('compensator.rest_inv', self.rest_inv)
        st.put('compensator.gain', self._gain)
        st.put('compensator.X', self.X if modified else np.zeros((ma, 3)))
        st.put('compensator.sp2', self._sp2)
        st.put('compensator.vii', self._vii)
        st.put('compensator.v2', self._v2)
        w = getattr(self, 'W', None) if covariance else None
        st.put('compensator.W', np.zeros((ma, 4, 4)) if w is None else w)

    def _has(self, name: str, ma: int) -> bool:
        a = getattr(self, name, None)
        return a is not None and a.size == ma

    def export_state(self, st: MonitorState) -> None:
        """Copy scale_last into ``st``; b and db (of the active set) become its views."""
        s = self.scale_last
        st.put('compensator.has_scale', s is not None)
        if s is not None:
            st.put('compensator.scale_last', s)
        ma = st.dims.ma
        if self._has('b', ma):
            self.b = st.share('compensator.b', self.b)
        if self._has('db', ma):
            self.db = st.share('compensator.db', self.db)

    def import_state(self, st: MonitorState) -> None:
        if st.get('compensator.has_scale'):
            self.scale_last = st.get('compensator.scale_last').copy()
        ma = st.dims.ma
        if self._has('b', ma):
            self.b = st.take('compensator.b', self.b)
        if self._has('db', ma):
            self.db = st.take('compensator.db', self.db)
