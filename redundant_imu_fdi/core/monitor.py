"""Monitor: one sample-set in, everything downstream needs out (Fig. 2, issue 3 item 6).

Modes: CALIBRATING -> MONITORING -> (isolations, reconfiguration) -> DETECTION_ONLY
(4 sensors) -> NO_FDI (3 sensors: fused rate only).

Decisions where the paper is silent (each is where the code makes it):

- Calibration lasts ``calibration_time`` s of stamp time (forward steps of at most
  ``sensor_timeout`` count; gaps and backward jumps do not). The two-stage KF learns
  X = V H*_m and b from complete epochs; no test runs, the LLRs are 0.
- Modified parity (21): p_s = p - X_fix w_hat - b_fix with X_fix *and* b_fix frozen at
  the end of calibration. The paper freezes b (assumption b: constant bias); X is frozen
  too, because a filter that keeps learning absorbs a bias fault into X whenever w has a
  constant component (30 deg/s in Table 2). "none" uses the raw parity (Fig. 5);
  "compensated" is eq. (20) with the KF still running (innovation before the update),
  which absorbs a fault: for comparisons only.
- The detector sees the modified parity divided by its whole standard deviation (noise
  plus the KF's uncertainty of X_fix w + b_fix, see ``_test_scale``), rescaled to
  sigma_p: after a calibration in motion nothing changes (scale ~1); after one at rest
  the unlearned misalignment lowers sensitivity (``sensitivity``) instead of isolating
  healthy gyros at the first manoeuvre.
- Missing or invalid samples: an epoch in which an active sensor has no valid rate
  skips the KF and the detector (its statistics are held, ``processed`` False, parity
  outputs NaN); the fused rate falls back to the active sensors present (LS, if >= 3
  of rank 3, else NaN). Nothing non-finite enters the KF or an LLR. With
  ``invalid=None`` every non-finite rate counts as an invalid sample; the assembler
  passes its mask to tell "invalid" (came, bad value) from "missing" (did not come).
- Timeouts: an active sensor without a valid sample for more than ``sensor_timeout`` s
  of stamp time is isolated ("timeout"), in every mode. The clocks start at the first
  epoch and restart on :meth:`notify_time_jump`, on a backward stamp, on :meth:`reset`
  and after an epoch gap longer than ``sensor_timeout`` (no epoch at all means the
  whole input stopped: not one sensor's fault; the node's STALE covers it).
  ``max_consecutive_invalid`` invalid samples in a row -> "invalid_data". An isolated
  sensor that comes back stays isolated until :meth:`reset` (no flip-flop, PX4 #8186).
- On an alarm with an isolating geometry the sensor of the largest statistic is
  isolated; the event's onset is the stamp of the first epoch after that sensor's CUSUM
  was last 0 (Page's change-time estimate). Reconfiguration: new geometry, KF
  transferred (core.kalman ``transfer``), a new detector (threshold designed for the
  new geometry), statistics restarted.
- DETECTION_ONLY (4 sensors): the first alarm emits one "detected_not_isolable" event
  (sensor_index -1) and latches :attr:`fault_detected`; the statistics are cleared and
  keep running (they are still published), but a persisting fault emits no further
  events until :meth:`reset` or a reconfiguration: one event per fault, not a stream
  (the faulty sensor is unknown, so there is nothing else to act on).
- ``isolate=False`` (studies such as Fig. 8): alarms are not acted on, the statistics
  run on; timeouts and invalid data still isolate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Sequence

import numpy as np

from .error_budget import ErrorBudget, fused_covariance, sensor_error_variance
from .geometry import Capability, Geometry, GeometryError
from .kalman import KalmanConfig, TwoStageKalmanFilter
from .methods import DetectorParams, make_detector

COMPENSATIONS = ("modified", "none", "compensated")
_RING = 1 << 16  # epochs of stamps kept for onset estimates


class Mode(str, Enum):
    CALIBRATING = "calibrating"
    MONITORING = "monitoring"
    DETECTION_ONLY = "detection_only"
    NO_FDI = "no_fdi"


@dataclass(frozen=True)
class IsolationEvent:
    stamp: float
    sensor_index: int  # -1 if not isolable
    sensor_name: str
    reason: str  # "sprt" | "timeout" | "invalid_data" | "detected_not_isolable" | "persisted" | "clock"
    llr: float
    threshold: float
    onset_stamp: float
    active_sensors: tuple[str, ...]
    capability: Capability


@dataclass(frozen=True, eq=False)
class EpochResult:
    stamp: float
    mode: Mode
    processed: bool  # the epoch went through the KF / detector (all active sensors valid)
    fused_rate: np.ndarray  # (3,) rad/s, NaN if < 3 usable sensors
    fused_covariance: np.ndarray  # (3, 3)
    parity: np.ndarray  # (m,) original sensor order, 0 if inactive, NaN if not computed
    modified_parity: np.ndarray
    controlled_parity: np.ndarray
    llr: np.ndarray  # (m,) detector statistic, 0 if inactive
    threshold: float
    active: np.ndarray  # (m,) bool
    present: np.ndarray  # (m,) bool: a valid sample this epoch
    events: tuple[IsolationEvent, ...] = ()


@dataclass(frozen=True, eq=False)
class MonitorConfig:
    """What the Monitor needs; ``FdiConfig.monitor_config()`` builds it from the node's
    parameters. ``isolate=False`` runs the statistics without acting on alarms."""

    names: tuple[str, ...]
    noise_std: np.ndarray
    sample_rate: float
    calibration_time: float = 10.0
    compensation: str = "modified"
    detector: DetectorParams = field(default_factory=DetectorParams)
    kalman: KalmanConfig = field(default_factory=KalmanConfig)
    sensor_timeout: float = 0.5
    max_consecutive_invalid: int = 25
    isolate: bool = True
    #: (misalignment rad, scale factor, bias rad/s) std of the sensor errors left in the
    #: fused rate (core/error_budget.py); (0, 0, 0) = noise only.
    error_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: scale the modified parity by its calibrated uncertainty (Monitor._test_scale)
    calibration_covariance: bool = True

    def __post_init__(self) -> None:
        m = len(self.names)
        noise = np.broadcast_to(np.asarray(self.noise_std, float), (m,)).copy()
        if not np.all(np.isfinite(noise) & (noise > 0)):
            raise ValueError(f"noise_std: must be finite and > 0, got {self.noise_std}")
        noise.flags.writeable = False
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "noise_std", noise)
        if self.compensation not in COMPENSATIONS:
            raise ValueError(f"compensation: {self.compensation!r} is not one of {', '.join(COMPENSATIONS)}")
        for name in ("sample_rate", "sensor_timeout"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be finite and > 0, got {v}")
        if not (math.isfinite(self.calibration_time) and self.calibration_time >= 0):
            raise ValueError(f"calibration_time: must be finite and >= 0, got {self.calibration_time}")
        if len(self.error_std) != 3 or not all(math.isfinite(v) and v >= 0 for v in self.error_std):
            raise ValueError(f"error_std: expected 3 finite values >= 0, got {self.error_std}")
        object.__setattr__(self, "error_std", tuple(float(v) for v in self.error_std))
        if self.max_consecutive_invalid < 1:
            raise ValueError(f"max_consecutive_invalid: must be >= 1, got {self.max_consecutive_invalid}")

    @classmethod
    def for_geometry(cls, geometry: Geometry, noise_std, sample_rate: float, **kw) -> "MonitorConfig":
        """Names gyro_1..m (tests, studies)."""
        return cls(names=tuple(f"gyro_{i + 1}" for i in range(geometry.m)), noise_std=noise_std,
                   sample_rate=sample_rate, **kw)


_DETECTORS: dict[tuple, object] = {}


def _detector(params: DetectorParams, geometry: Geometry, noise: np.ndarray):
    """make_detector, cached: the threshold design is costly and detectors are stateless."""
    key = (params, geometry.axes.tobytes(), noise.tobytes())
    d = _DETECTORS.get(key)
    if d is None:
        if len(_DETECTORS) > 256:
            _DETECTORS.clear()
        d = _DETECTORS[key] = make_detector(params, geometry, noise)
    return d


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


class Monitor:
    """FDI over one geometry; feed :meth:`update` one sample-set at a time."""

    def __init__(self, geometry: Geometry, config: MonitorConfig) -> None:
        if len(config.names) != geometry.m:
            raise ValueError(f"names: {len(config.names)} names for {geometry.m} sensors")
        self.geometry0 = geometry
        self.config = config
        self.m = geometry.m
        self.names = config.names
        self._noise = np.asarray(config.noise_std, float)
        self._noise2 = self._noise**2
        self._budget = any(v > 0 for v in config.error_std)
        self._dt = 1.0 / config.sample_rate
        self.samples = np.zeros(self.m, dtype=np.int64)
        self.invalid = np.zeros(self.m, dtype=np.int64)
        self.missing = np.zeros(self.m, dtype=np.int64)
        self.epochs = 0
        self._zeros = _readonly(np.zeros(self.m))
        self._nan3 = _readonly(np.full(3, np.nan))
        self._nan33 = _readonly(np.full((3, 3), np.nan))
        self._nan_m = _readonly(np.full(self.m, np.nan))
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Re-admit every sensor and calibrate again (counters are kept)."""
        self._active = np.ones(self.m, dtype=bool)
        self._consec = np.zeros(self.m, dtype=np.int64)
        self._consec_nonzero = False
        self._last_valid = np.zeros(self.m)
        self._restart_clocks = True
        self._prev_stamp: float | None = None
        self._calib_elapsed = 0.0
        self._k = 0
        self._ring = np.zeros(_RING)
        self._fallback: dict[bytes, tuple | None] = {}
        self._mode = Mode.CALIBRATING
        self._kf: TwoStageKalmanFilter | None = None
        self._configure(np.arange(self.m), new_kf=True)

    def notify_time_jump(self) -> None:
        """Backward jump of stamp time: timeout clocks restart, no isolation."""
        self._restart_clocks = True
        self._prev_stamp = None

    @property
    def mode(self) -> Mode:
        return self._mode

    @property
    def active(self) -> np.ndarray:
        return self._active.copy()

    @property
    def capability(self) -> Capability:
        """What the active set can do (isolation, detection only, none)."""
        return self._capability

    @property
    def fault_detected(self) -> bool:
        """A fault was detected with a non-isolating set (latched until reset)."""
        return self._fault_detected

    @property
    def threshold(self) -> float:
        return self._threshold

    @property
    def geometry(self) -> Geometry | None:
        """Geometry of the active sensors (None below 3)."""
        return self._geom

    @property
    def kalman(self) -> TwoStageKalmanFilter | None:
        return self._kf

    def _configure(self, idx: np.ndarray, new_kf: bool = False) -> None:
        """Precompute everything the per-epoch path needs for the active set ``idx``."""
        self._fault_detected = False
        old_idx = getattr(self, "_idx", None)
        self._idx = idx = np.asarray(idx, dtype=np.intp)
        self._fallback.clear()
        try:
            self._geom = self.geometry0.subset(idx.tolist()) if idx.size >= 3 else None
        except GeometryError:
            self._geom = None
        g = self._geom
        noise = self._noise[idx]
        self._full = idx.size == self.m
        self._noise2_act = self._noise2[idx]
        self._budget_terms = ErrorBudget(self.geometry0.axes[idx], *self.config.error_std)
        if g is None:
            self._pinv, self._cov = None, self._nan33
        else:
            self._pinv = g.pinv
            self._cov = _readonly(g.fused_covariance(noise))
        self._capability = Capability.NONE if g is None else g.capability
        if g is not None and g.can_detect:
            self._V = g.projector
            if new_kf or self._kf is None:
                self._kf = TwoStageKalmanFilter(g, noise, self._dt, self.config.kalman)
            else:
                keep = [int(np.flatnonzero(old_idx == i)[0]) for i in idx]
                self._kf = self._kf.transfer(keep, g)
            self._det = _detector(self.config.detector, g, noise)
            self._state = self._det.init_state()
            self._threshold = float(self._det.threshold)
            self._k0 = self._k
        else:
            self._V = None
            self._kf = None
            self._det = None
            self._state = None
            self._threshold = math.nan
        self._freeze()
        if self._mode is not Mode.CALIBRATING or self._capability is Capability.NONE:
            self._mode = self._mode_for_capability()  # nothing to calibrate below 4

    def _freeze(self) -> None:
        """X_fix, b_fix of (21) from the KF as it is (end of calibration, or transferred),
        and the covariance of their parity error (see :meth:`_test_scale`)."""
        kf = self._kf
        if kf is None:
            return
        self._X = kf.X.copy()
        self._b = kf.b.copy()
        # e = V [(X - X_fix) w + (b - b_fix)] per sensor i has variance v^T W_i v with
        # v = [w; 1] and W_i = sum_jl V_ij V_il cov([X_j; b_j], [X_l; b_l]) (4 x 4).
        m = kf.m
        order = np.array([[3 * j, 3 * j + 1, 3 * j + 2, 3 * m + j] for j in range(m)]).ravel()
        q = kf.P[np.ix_(order, order)].reshape(m, 4, m, 4)
        v = self._V
        self._W = np.einsum("ij,il,jalb->iab", v, v, q)
        self._sp2 = self._geom.parity_std(self._noise[self._idx]) ** 2
        self._v4 = np.ones(4)
        self._scale = None

    def _test_scale(self, fused: np.ndarray) -> np.ndarray:
        """sigma_p / sqrt(sigma_p^2 + var e): the modified parity enters the test in units
        of its whole standard deviation, noise plus what calibration left unknown.

        Decision (the paper is silent): the frozen X_fix, b_fix are estimates; where the
        calibration did not excite a rate direction (a vehicle at rest) the misalignment
        there is unknown and X_fix w would be a false fault at the first manoeuvre. The
        two-stage KF's covariance says how unknown: the test is scaled so that an
        uncalibrated direction lowers sensitivity instead of raising false alarms. After a
        calibration with motion var e << sigma_p^2 and the scale is ~1.
        """
        v4 = self._v4
        v4[:3] = fused
        var = np.einsum("a,iab,b->i", v4, self._W, v4)
        self._scale = scale = np.sqrt(self._sp2 / (self._sp2 + var))
        return scale

    @property
    def sensitivity(self) -> float:
        """Smallest scale of the last epoch's test (1 = the calibration costs nothing; a
        calibration at rest gives << 1 once the vehicle turns: ~/reset while moving)."""
        scale = getattr(self, "_scale", None)
        if scale is None or self._mode not in (Mode.MONITORING, Mode.DETECTION_ONLY):
            return 1.0
        return float(scale.min())

    def _mode_for_capability(self) -> Mode:
        c = self._capability
        if c is Capability.ISOLATION:
            return Mode.MONITORING
        return Mode.DETECTION_ONLY if c is Capability.DETECTION_ONLY else Mode.NO_FDI

    # ------------------------------------------------------------- isolation
    def isolate(self, index: int, reason: str, stamp: float, onset: float | None = None) -> IsolationEvent | None:
        """Isolate sensor ``index`` (original order) from outside, e.g. "persisted" at
        start or "clock" (core.pipeline); None if it is already isolated. ``onset``
        defaults to ``stamp``."""
        index = int(index)
        if not 0 <= index < self.m:
            raise ValueError(f"index: {index} is not a sensor (0..{self.m - 1})")
        if not self._active[index]:
            return None
        llr = self._llr_of(index)
        return self._isolate(index, reason, float(stamp), llr, float(stamp if onset is None else onset))

    def _llr_of(self, index: int) -> float:
        if self._state is None:
            return math.nan
        local = np.flatnonzero(self._idx == index)
        return float(self._det.statistic(self._state)[local[0]]) if local.size else math.nan

    def _isolate(self, index: int, reason: str, stamp: float, llr: float, onset: float) -> IsolationEvent:
        threshold = self._threshold
        self._active[index] = False
        self._configure(np.flatnonzero(self._active))
        return IsolationEvent(
            stamp=stamp, sensor_index=index, sensor_name=self.names[index], reason=reason,
            llr=llr, threshold=threshold, onset_stamp=onset,
            active_sensors=tuple(self.names[i] for i in self._idx), capability=self._capability,
        )

    def _onset_stamp(self, k_onset: int, stamp: float) -> float:
        """Stamp of detector epoch ``k_onset`` (first epoch after the last zero)."""
        k_onset = max(int(k_onset), self._k0)
        if self._k - k_onset < _RING:
            return float(self._ring[k_onset % _RING])
        return stamp - (self._k - k_onset) * self._dt

    # ----------------------------------------------------------------- epoch
    def update(self, stamp: float, rates: np.ndarray, invalid: np.ndarray | None = None) -> EpochResult:
        """One sample-set: ``rates`` (m,) rad/s, NaN where missing or invalid;
        ``invalid`` (m,) marks samples that came with a bad value (see module doc)."""
        cfg = self.config
        stamp = float(stamp)
        rates = np.asarray(rates, dtype=float)
        valid = np.isfinite(rates)
        all_valid = bool(valid.all())
        self.epochs += 1
        if all_valid:  # the common epoch: no counter but samples moves, no clock can expire
            self.samples += 1
            if self._consec_nonzero:
                self._consec[:] = 0
                self._consec_nonzero = False
        else:
            if invalid is None:
                inv = ~valid
            else:
                inv = np.asarray(invalid, dtype=bool) & ~valid
                self.missing += ~valid & ~inv
            self.samples += valid
            self.invalid += inv
            self._consec[inv] += 1
            self._consec[valid] = 0
            self._consec_nonzero = True

        prev = self._prev_stamp
        dt = 0.0 if prev is None else stamp - prev
        if self._restart_clocks or dt < 0 or dt > cfg.sensor_timeout:
            self._last_valid[:] = stamp
            self._restart_clocks = False
            dt = 0.0
        self._prev_stamp = stamp

        events: list[IsolationEvent] = []
        active = self._active
        if all_valid:
            self._last_valid.fill(stamp)
        else:
            self._last_valid[valid] = stamp
            timed_out = active & (stamp - self._last_valid > cfg.sensor_timeout)
            bad = active & (self._consec >= cfg.max_consecutive_invalid)
            if timed_out.any() or bad.any():
                for i in np.flatnonzero(timed_out | bad):
                    reason = "timeout" if timed_out[i] else "invalid_data"
                    events.append(self._isolate(int(i), reason, stamp, self._llr_of(int(i)), stamp))
                active = self._active

        idx = self._idx
        if self._full:
            m_act, complete = rates, all_valid
        else:
            m_act = rates[idx]
            complete = all_valid or bool(valid[idx].all())
        mode = self._mode

        # fused rate (15) over the active sensors present
        if complete and self._pinv is not None:
            fused = self._pinv @ m_act
            cov = self._cov
            if self._budget:
                cov = self._budget_cov_active(fused)
        else:
            fused, cov = self._fused_fallback(rates, valid & active)

        m = self.m
        if mode is Mode.NO_FDI or self._V is None:
            z = self._zeros
            return EpochResult(stamp, mode, complete, fused, cov, z, z, z, z, self._threshold,
                               active.copy(), valid, tuple(events))
        if not complete:
            llr = np.zeros(m)
            if mode is not Mode.CALIBRATING:
                llr[idx] = self._det.statistic(self._state)
            n = self._nan_m
            return EpochResult(stamp, mode, False, fused, cov, n, n, n, llr, self._threshold,
                               active.copy(), valid, tuple(events))

        p = self._V @ m_act
        kf = self._kf
        if mode is Mode.CALIBRATING:
            kf.step(p, fused)
            ps = p - kf.X @ fused - kf.b
            self._calib_elapsed += dt
            if self._calib_elapsed >= cfg.calibration_time:
                self._freeze()
                self._mode = self._mode_for_capability()
                self._state = self._det.init_state()
                self._k0 = self._k
            parity, mod = self._scatter(p, ps)
            return EpochResult(stamp, mode, True, fused, cov, parity, mod, mod, self._zeros,
                               self._threshold, active.copy(), valid, tuple(events))

        comp = cfg.compensation
        if comp == "modified":
            ps = p - self._X @ fused - self._b
            ps_test = ps * self._test_scale(fused) if cfg.calibration_covariance else ps
        elif comp == "none":
            ps = ps_test = p
        else:  # "compensated" (20): innovation of the still-running filter
            ps = ps_test = p - kf.X @ fused - kf.b
            kf.step(p, fused)
        k = self._k
        self._ring[k % _RING] = stamp
        self._k = k + 1
        det, state = self._det, self._state
        pc = det.step(state, ps_test, k)
        stat = det.statistic(state)
        parity, mod, ctrl, llr = self._scatter(p, ps, pc, stat if not self._full else stat.copy())
        threshold = self._threshold
        if cfg.isolate:
            alarm, which = det.alarm(state)
            if alarm:
                j = int(which)
                if j >= 0:
                    i = int(idx[j])
                    onset = self._onset_stamp(int(det.onset(state)[j]) + 1, stamp)
                    events.append(self._isolate(i, "sprt", stamp, float(stat[j]), onset))
                else:
                    if not self._fault_detected:
                        jm = int(np.argmax(stat))
                        onset = self._onset_stamp(int(det.onset(state)[jm]) + 1, stamp)
                        events.append(IsolationEvent(
                            stamp=stamp, sensor_index=-1, sensor_name="", reason="detected_not_isolable",
                            llr=float(stat[jm]), threshold=threshold, onset_stamp=onset,
                            active_sensors=tuple(self.names[i] for i in idx), capability=self._capability,
                        ))
                        self._fault_detected = True
                    det.clear(state, np.True_)
        return EpochResult(stamp, mode, True, fused, cov, parity, mod, ctrl, llr, threshold,
                           self._active.copy(), valid, tuple(events))

    def _scatter(self, *local: np.ndarray) -> list[np.ndarray]:
        """Active-set vectors -> (m,) arrays in sensor order, 0 for inactive sensors; no
        two results share memory (the caller passes no array the detector keeps)."""
        if self._full:
            out: list[np.ndarray] = []
            for a in local:
                out.append(a.copy() if any(a is b for b in out) else a)
            return out
        buf = np.zeros((len(local), self.m))
        buf[:, self._idx] = local
        return list(buf)

    def _fused_fallback(self, rates: np.ndarray, use: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """LS over the sensors ``use`` (cached per subset); NaN if < 3 or rank < 3."""
        key = use.tobytes()
        entry = self._fallback.get(key, False)
        if entry is False:
            entry = None
            sub = np.flatnonzero(use)
            if sub.size >= 3:
                try:
                    g = self.geometry0.subset(sub.tolist())
                    entry = (sub, g.pinv, _readonly(g.fused_covariance(self._noise[sub])))
                except GeometryError:
                    entry = None
            self._fallback[key] = entry
        if entry is None:
            return self._nan3, self._nan33
        sub, pinv, cov = entry
        fused = pinv @ rates[sub]
        return fused, (self._budget_cov(sub, pinv, fused) if self._budget else cov)

    def _budget_cov(self, sub: np.ndarray, pinv: np.ndarray, fused: np.ndarray) -> np.ndarray:
        """Fused covariance with noise plus the error budget at the current rate."""
        var = self._noise2[sub] + sensor_error_variance(self.geometry0.axes[sub], fused, *self.config.error_std)
        return fused_covariance(pinv, var)

    def _budget_cov_active(self, fused: np.ndarray) -> np.ndarray:
        """:meth:`_budget_cov` of the active set, from the terms precomputed by _configure."""
        return fused_covariance(self._pinv, self._noise2_act + self._budget_terms(fused))
