"""
Monitor: one sample-set in, everything downstream needs out (Fig. 2).

Modes: CALIBRATING -> MONITORING -> (isolations, reconfiguration) -> DETECTION_ONLY
(4 sensors) -> NO_FDI (3 sensors: fused rate only).

Decisions where the paper is silent (each is where the code makes it):

The work is split in three: sensor health (core/health.py: timeouts, invalid
data, counters), the compensator (core/compensator.py: KF, tracking, the variance model of
core/variance.py, noise from data of core/noise.py) and the decision (the detector of
core/methods.py and the cascade guard of core/decision.py); this class runs the modes,
isolation and reconfiguration.

- Calibration lasts ``calibration_time`` s of stamp time (forward steps of at most
  ``sensor_timeout`` count; gaps and backward jumps do not). The two-stage KF learns
  X = V H*_m and b from complete epochs; no test runs, the LLRs are 0.
- Noise: ``noise_std`` 0 (per sensor) is estimated during calibration (core/noise.py);
  the KF starts after a warm-up of min(2 s, calibration_time / 4) with a provisional
  estimate. A configured value is kept unless the data show more (then the estimate),
  and one off by more than 2x either way is reported (``noise_warnings``).
- Modified parity (21): p_s = p - X w_hat - b. With ``tracking_time`` 0, X and b are
  frozen at the end of calibration (the paper's assumption b; a filter that keeps
  learning freely absorbs a bias fault into X whenever w has a constant component, 30
  deg/s in Table 2). With tracking_time > 0 they follow slow drift, gated by the
  decision (core/compensator.py). "none" uses the raw parity (Fig. 5);
  "compensated" is eq. (20) with the KF still running (innovation before the update),
  which absorbs a fault: for comparisons only.
- The detector sees the modified parity divided by its whole standard deviation (noise
  plus the KF's uncertainty of X_fix w + b_fix, see ``_test_scale``), rescaled to
  sigma_p: after a calibration in motion nothing changes (scale ~1); after one at rest
  the unlearned misalignment lowers sensitivity (``sensitivity``) instead of isolating
  healthy gyros at the first manoeuvre.
- After calibration (``settle_time`` > 0; 2 s in the node's defaults) the test sees (k + 1) / n
  of the scaled parity for its first n = settle_time * sample_rate monitoring epochs: the
  sensitivity starts at 0 and rises to 1 while the frozen estimates meet data they were not
  calibrated on (a calibration in flight ends without a step). ``evidence_time`` (0.5 s in the
  node's defaults) caps each SPRT step at +B / n, n = evidence_time * sample_rate, and floors
  it at -B / (EVIDENCE_FLOOR_RATIO n); a gross sample (GROSS_Z sigma_p) adds at most
  B / n + B / GROSS_SHARE, out of a credit that refills at B / n per epoch (core/sequential.py
  ``limit_increment``): no burst shorter than n / 3 + 1 / 2 epochs isolates. Both are 0 in
  MonitorConfig (the detector-level studies) and in FdiConfig.paper().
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
  new geometry), statistics restarted. The new set's noise is estimated again from the
  calibration's epochs, projected onto it (core/noise.py ``subset_noise``: what a calibration
  of that set alone finds): the per-sensor split of the whole set gives two sensors that share
  an error (a common mount) less noise than either shows once the other is gone (a development
  flight: 1.81 deg/s on imu2_gz among four, 3.2-3.7 among three, and imu_2 isolated 6 s after
  imu_1). A stored calibration holds no epochs: its noise is kept (with ``remeasure_noise``,
  the noise measured after the load).
- After a stored calibration (``remeasure_noise``) the noise is measured again over the first
  ``calibration_time`` s of monitoring (core/noise.py RunningNoise: deviations from a short
  running mean, which a bias does not move) and the test's variance carries the excess of
  max(stored, the estimate raised to its upper confidence bound) over the stored noise; at the
  window's end the set is configured for max(stored, the estimate), its statistics carried
  over. The sensitivity never rises above the stored noise's; an isolation in the window ends
  it (the set left runs on the noise measured so far).
- B comes from :attr:`designer` (core/designer.py) at once: the exact design if known, else
  (the node's background designer) the bound, never below it, until the exact B is ready;
  :attr:`threshold_source` and each event's say which. Every configuration queues the designs
  of the sets one more isolation reaches. No epoch waits on a design.
- DETECTION_ONLY (4 sensors): the first alarm emits one "detected_not_isolable" event
  (sensor_index -1) and latches :attr:`fault_detected`; the statistics are cleared and
  keep running (they are still published), but a persisting fault emits no further
  events until :meth:`reset` or a reconfiguration: one event per fault, not a stream
  (the faulty sensor is unknown, so there is nothing else to act on).
- ``isolate=False`` (studies such as Fig. 8): alarms are not acted on, the statistics
  run on; timeouts and invalid data still isolate.
"""
from __future__ import annotations

from collections.abc import Callable, Generator
import dataclasses
from dataclasses import dataclass, field
from enum import Enum
import hashlib
import math

import numpy as np

from . import decision
from .block_test import BlockMeanTest, cross_fitted, TRIAL_BLOCKS, TRIAL_GAP
from .compensator import Compensator, LEARN_GATE as COMPENSATOR_LEARN_GATE, REST_SIGMA
from .data_check import Finding, mounting_findings, mounting_fit
from .decision import CascadeGuard
from .designer import BOUND, design_key, EXACT, needs_design, ThresholdDesigner, WAITING
from .error_budget import ErrorBudget, fused_covariance, sensor_error_variance
from .events import BLOCK_TEST, IsolationEvent, Reason, SAMPLE_TEST
from .geometry import Capability, Geometry, GeometryError
from .health import SensorHealth
from .kalman import KalmanConfig, TwoStageKalmanFilter
from .lag import LagTerm, LEARN_LAG_STD, RateSlope
from .methods import DetectorParams, make_detector
from .monitor_state import Dims, MonitorState
from .noise import (calibrated_noise, MIN_NOISE_EPOCHS, noise_in_use, provisional_noise,
                    RunningNoise, second_half, subset_noise)
from .sequential import bound_steps, EVIDENCE_FLOOR_RATIO, GROSS_SHARE, GROSS_Z, ParitySPRT
from .variance import BUDGET_ACCEL, BUDGET_RATE, MotionVariance
from .variance_avg import AveragedMotionVariance

__all__ = ['COMPENSATIONS', 'EpochResult', 'IsolationEvent', 'Mode', 'Monitor', 'MonitorConfig',
           'Reason', 'SCOPES']

COMPENSATIONS = ('modified', 'none', 'compensated')
SCOPES = ('device', 'channel')
#: epochs of stamps kept for onset estimates (the ring's length; the kernel reads it too)
STAMP_RING = 1 << 16
#: calibration epochs of (parity, fused rate) kept for the noise estimate, at most
CALIBRATION_KEPT = 100_000
#: the KF stops learning while a statistic is over this fraction of B (a fault is rising)
LEARN_GATE = COMPENSATOR_LEARN_GATE
#: the low-frequency test's phases after a calibration that left X unseen (core/block_test.py):
#: none (it runs, or is off), waiting for the learning KF's first step on motion, measuring its
#: block noise in motion (the window: its sums and block means are kernel state, its end the
#: core's, _end_block_window; with block_window_trial its epochs run in the core)
BLOCK_RUNS, BLOCK_WAITING, BLOCK_MEASURING = 0, 1, 2
#: stand-in noise (rad/s) before the first estimate, for the fused covariance only (the
#: gyros' default of MonitorConfig.noise_unknown)
_NOISE_UNKNOWN = 1e-3
#: a configured noise off by more than this factor from the estimate is reported
NOISE_WARN_RATIO = 2.0


class Mode(str, Enum):
    CALIBRATING = 'calibrating'
    MONITORING = 'monitoring'
    DETECTION_ONLY = 'detection_only'
    NO_FDI = 'no_fdi'


@dataclass(frozen=True, eq=False)
class EpochResult:
    """
    One epoch of a Monitor.

    ``fused_rate`` is the fused measurement in the sensors' own units: the angular rate (rad/s)
    of the gyros' Monitor, the specific force (m/s^2) of the accelerometers' Monitor (whose
    results come as ``accel`` of the gyros'); the name is the gyros' case, which every face
    reads.
    """

    stamp: float
    mode: Mode
    processed: bool  # the epoch went through the KF / detector (all active sensors valid)
    # (3,) sensor units (rad/s; m/s^2 for accelerometers), NaN if < 3 usable
    fused_rate: np.ndarray
    fused_covariance: np.ndarray  # (3, 3)
    parity: np.ndarray  # (m,) original sensor order, 0 if inactive, NaN if not computed
    modified_parity: np.ndarray
    controlled_parity: np.ndarray
    llr: np.ndarray  # (m,) detector statistic, 0 if inactive
    threshold: float
    active: np.ndarray  # (m,) bool
    present: np.ndarray  # (m,) bool: a valid sample this epoch
    events: tuple[IsolationEvent, ...] = ()
    calibrated: bool = False  # calibration ended at this epoch
    # sensor units: sqrt of the model-error variance s^2(t) (core/variance.py)
    motion_std: float = 0.0
    #: the accelerometers' result of the same epoch (core/pipeline.py; None without them):
    #: fused_rate is then the fused specific force at the body origin, m/s^2
    accel: 'EpochResult | None' = None


@dataclass(frozen=True, eq=False)
class MonitorConfig:
    """
    What the Monitor needs; ``FdiConfig.monitor_config()`` builds it from the node's parameters.

    ``isolate=False`` runs the statistics without acting on alarms.
    """

    names: tuple[str, ...]
    noise_std: np.ndarray  # per sensor, sensor units (rad/s, m/s^2); 0 = estimate from data
    sample_rate: float
    calibration_time: float = 10.0
    compensation: str = 'modified'
    detector: DetectorParams = field(default_factory=DetectorParams)
    kalman: KalmanConfig = field(default_factory=KalmanConfig)
    sensor_timeout: float = 0.5
    max_consecutive_invalid: int = 25
    isolate: bool = True
    #: (misalignment rad, scale factor, bias in sensor units) std of the sensor errors left in the
    #: fused rate (core/error_budget.py); (0, 0, 0) = noise only.
    error_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: scale the modified parity by its calibrated uncertainty (core/compensator.py)
    calibration_covariance: bool = True
    #: sensor units per LSB per sensor (0 = unknown): floor of the noise estimate (LSB / sqrt 12)
    quantization: np.ndarray | float = 0.0
    #: s, bandwidth of the tracking of X and b after calibration; 0 = frozen (the paper)
    tracking_time: float = 0.0
    #: the motion-aware variance model (core/variance.py)
    motion_model: bool = False
    #: the lag term: each sensor's apparent delay on the angular acceleration, learned and
    #: removed from the parity before the test (core/lag.py)
    lag_model: bool = False
    #: device index per sensor (channels of one IMU); None = each sensor its own device
    devices: tuple[int, ...] | None = None
    device_names: tuple[str, ...] | None = None
    isolation_scope: str = 'device'
    #: s: an alarm on another device this soon after an isolation is a cascade
    cascade_window: float = 1.0
    #: sensor units: stand-in noise before the first estimate (fused covariance only);
    #: rad/s for gyros, m/s^2 for accelerometers
    noise_unknown: float = _NOISE_UNKNOWN
    #: the motion-aware variance's error budget (core/variance.py): (relative error of the
    #: fused value, s of its rate of change); unit-free, the same form for any sensor
    motion_budget: tuple[float, float] = (BUDGET_RATE, BUDGET_ACCEL)
    #: s; > 0: the variance model's first feature is the fused value's departure from its
    #: mean over this time (accelerometers: gravity), 0: the value itself (gyros)
    motion_reference_time: float = 0.0
    #: what the sensors are, named in the events (IsolationEvent.kind): gyro | accel
    kind: str = 'gyro'
    #: s: the least time of evidence that carries an SPRT statistic from 0 to B (one epoch
    #: adds at most B / (evidence_time * sample_rate), takes back at most a quarter of that;
    #: a gross sample at most B / GROSS_SHARE more, out of a credit); 0 = unbounded (the paper)
    evidence_time: float = 0.0
    #: s: after calibration the test's sensitivity rises linearly from 0 to 1 over this
    #: time (the estimates settle; it never starts high); 0 = at once (the paper)
    settle_time: float = 0.0
    #: s: > 0 adds the low-frequency test (core/block_test.py): a CUSUM on the parity's means
    #: over blocks of this time, scaled by their spread measured in calibration; the set's
    #: false-alarm budget is split in halves between it and the per-sample test; 0 = off (the
    #: paper, the detector-level studies, and the node's default: params_spec.py says why)
    block_time: float = 0.0
    #: the low-frequency test decides in its re-measure window too, on the spread of the
    #: window's blocks before every run under way (core/block_test.py, the window's trial);
    #: False = it holds until the window's end
    block_window_trial: bool = False
    #: s: > 0 the motion-aware variance is the exponential mean over this time of the one-epoch
    #: unbiased estimate, per group of parity components V does not couple (co-aligned IMUs: per
    #: axis; core/variance_avg.py), instead of the envelope of one isotropic estimate; 0 = the
    #: envelope (core/variance.py)
    motion_average_time: float = 0.0
    #: s: > 0, the KF that learns X after a calibration at rest weighs each epoch it steps on
    #: with the motion budget's lag part as an error correlated over this time, R + (2 T / dt)
    #: (motion_budget[1] |w_dot|)^2 per sensor (Monitor._lag_weight); 0 = the noise alone (the
    #: default: the budget is a prior, and on a synchronised tactical set it is hundreds of
    #: times the noise, so the learning there slows for nothing)
    learn_lag_time: float = 0.0
    #: each sensor's clock lag a state of the KF that learns X after a calibration that left X
    #: unseen, beside X, regressor h_j . w_dot (core/kalman.py LagKalmanFilter; prior std
    #: core/lag.py LEARN_LAG_STD): X and the lag estimated jointly; False = X alone (the default)
    learn_lag: bool = False
    #: the KF that learns X after a calibration at rest drops a waiting epoch when some
    #: statistic rose by learn_gate B since it, not while one stands over it (core/compensator.py)
    learn_rise: bool = False
    #: after a stored calibration is loaded, the noise is measured again over the first
    #: ``calibration_time`` s of monitoring and the test runs on max(stored, measured so far
    #: raised to an upper confidence bound) (core/noise.py RunningNoise); False = the stored
    #: noise stands
    remeasure_noise: bool = False
    #: the KF that learns X after a calibration at rest adds to R the model error its
    #: innovations show beyond H P H^T + R (covariance matching, core/kalman.py ModelErrorMatch)
    learn_model_error: bool = False

    def __post_init__(self) -> None:
        m = len(self.names)
        object.__setattr__(self, 'names', tuple(self.names))
        for name in ('noise_std', 'quantization'):
            a = np.broadcast_to(np.asarray(getattr(self, name), float), (m,)).copy()
            if not np.all(np.isfinite(a) & (a >= 0)):
                raise ValueError(f'{name}: must be finite and >= 0, got {getattr(self, name)}')
            a.flags.writeable = False
            object.__setattr__(self, name, a)
        if self.compensation not in COMPENSATIONS:
            raise ValueError(
                f"compensation: {self.compensation!r} is not one of {', '.join(COMPENSATIONS)}"
            )
        if self.isolation_scope not in SCOPES:
            raise ValueError(
                f"isolation_scope: {self.isolation_scope!r} is not one of {', '.join(SCOPES)}"
            )
        for name in ('sample_rate', 'sensor_timeout'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f'{name}: must be finite and > 0, got {v}')
        if self.kind not in ('gyro', 'accel'):
            raise ValueError(f'kind: {self.kind!r} is not one of gyro, accel')
        if not (math.isfinite(self.noise_unknown) and self.noise_unknown > 0):
            raise ValueError(f'noise_unknown: must be finite and > 0, got {self.noise_unknown}')
        if len(self.motion_budget) != 2 or not all(
            math.isfinite(v) and v >= 0 for v in self.motion_budget
        ):
            raise ValueError(
                f'motion_budget: expected 2 finite values >= 0, got {self.motion_budget}'
            )
        object.__setattr__(self, 'motion_budget', tuple(float(v) for v in self.motion_budget))
        for name in (
            'calibration_time',
            'tracking_time',
            'cascade_window',
            'motion_reference_time',
            'evidence_time',
            'settle_time',
            'block_time',
            'motion_average_time',
            'learn_lag_time',
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f'{name}: must be finite and >= 0, got {v}')
        if np.any(self.noise_std == 0) and self.calibration_time <= 0:
            raise ValueError('noise_std: 0 (estimate) needs calibration_time > 0')
        if len(self.error_std) != 3 or not all(
            math.isfinite(v) and v >= 0 for v in self.error_std
        ):
            raise ValueError(f'error_std: expected 3 finite values >= 0, got {self.error_std}')
        object.__setattr__(self, 'error_std', tuple(float(v) for v in self.error_std))
        if self.max_consecutive_invalid < 1:
            raise ValueError(
                f'max_consecutive_invalid: must be >= 1, got {self.max_consecutive_invalid}'
            )
        devices = tuple(range(m)) if self.devices is None else tuple(int(d) for d in self.devices)
        if len(devices) != m or min(devices, default=0) < 0:
            raise ValueError(f'devices: expected {m} indices >= 0, got {self.devices}')
        object.__setattr__(self, 'devices', devices)
        n_dev = max(devices, default=-1) + 1
        names = self.device_names
        if names is None:
            names = tuple(
                self.names[devices.index(d)] if d in devices else f'device_{d}'
                for d in range(n_dev)
            )
        if len(names) != n_dev:
            raise ValueError(f'device_names: {len(names)} names for {n_dev} devices')
        object.__setattr__(self, 'device_names', tuple(names))

    @classmethod
    def for_geometry(
        cls, geometry: Geometry, noise_std, sample_rate: float, **kw
    ) -> 'MonitorConfig':
        """Names gyro_1..m (tests, studies)."""
        return cls(names=tuple(f'gyro_{i + 1}' for i in range(geometry.m)), noise_std=noise_std,
                   sample_rate=sample_rate, **kw)


_DETECTORS: dict[tuple, object] = {}


def motion_variance(config: MonitorConfig, dt: float) -> MotionVariance:
    """Return the motion variance: averaged per group (motion_average_time) or envelope."""
    kw = {'budget': config.motion_budget, 'reference_time': config.motion_reference_time}
    if config.motion_average_time > 0:
        return AveragedMotionVariance(dt, config.motion_average_time, **kw)
    return MotionVariance(dt, **kw)


def _detector(params: DetectorParams, geometry: Geometry, noise: np.ndarray,
              evidence_steps: tuple[float, float] = (0.0, 0.0)):
    """
    make_detector, cached: the threshold design is costly and detectors are stateless.

    ``evidence_steps`` (n, n_d), n > 0: ParitySPRT.limit_increment(n, n_d), is part of the key:
    a shared detector is never changed after it is made.
    """
    n, n_d = (float(v) for v in evidence_steps)
    key = (params, geometry.axes.tobytes(), noise.tobytes(), n, n_d)
    d = _DETECTORS.get(key)
    if d is None:
        if len(_DETECTORS) > 256:
            _DETECTORS.clear()
        d = make_detector(params, geometry, noise)
        limit = getattr(d, 'limit_increment', None)
        if limit is not None and n > 0:
            limit(n, n_d)
        _DETECTORS[key] = d
    return d


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def geometry_digest(names: tuple[str, ...], axes: np.ndarray) -> str:
    """Identity of a sensor set for a stored calibration: names and axes (1e-6)."""
    h = hashlib.sha256('\n'.join(names).encode())
    h.update(np.round(np.asarray(axes, float), 6).tobytes())
    return h.hexdigest()[:16]


@dataclass
class _PreparedSet:
    """
    The configuration of a set one isolation reaches, built ahead, outside any epoch.

    Adopted by the reconfiguration when ``parent`` is the set in force, ``kf_from`` its KF and
    ``noise_in`` its noise (else the epoch builds it itself). ``noise``: what the set runs on
    (the largest-noise fallback applied); ``detectors``: by B (the bound, the exact B).
    """

    parent: bytes
    kf_from: object
    noise_in: np.ndarray
    noise: np.ndarray
    geometry: Geometry
    cov: np.ndarray
    budget: ErrorBudget
    keep: list
    kf: object
    comp: tuple
    motion: tuple
    guard: tuple
    detectors: dict
    #: what a compiled Monitor builds ahead for the set (fast/monitor.py: its state's buffers)
    ahead: object = None


class Monitor:
    """FDI over one geometry; feed :meth:`update` one sample-set at a time."""

    def __init__(self, geometry: Geometry, config: MonitorConfig,
                 designer: ThresholdDesigner | None = None) -> None:
        """
        Monitor ``geometry`` with ``config``.

        ``designer``: where B comes from (None: the waiting one, offline; the node's works in
        the background, core/designer.py).
        """
        if len(config.names) != geometry.m:
            raise ValueError(f'names: {len(config.names)} names for {geometry.m} sensors')
        self.geometry0 = geometry
        #: geometries of the sets one isolation can reach, built ahead (outside any epoch) with
        #: their designs (_prepare_reachable), so the epoch that isolates finds its set's
        #: geometry and capability ready for the event; keyed by the active indices' bytes (intp)
        self._reachable: dict[bytes, Geometry] = {}
        self.config = config
        self.m = geometry.m
        self.names = config.names
        self.devices = np.asarray(config.devices, dtype=np.intp)
        self.device_names = config.device_names
        self._configured_noise = np.asarray(config.noise_std, float)
        self._floor = np.asarray(config.quantization, float) / math.sqrt(12.0)
        self._budget = any(v > 0 for v in config.error_std)
        self._dt = 1.0 / config.sample_rate
        #: monitoring epochs over which the sensitivity rises after calibration
        self._settle_n = config.settle_time * config.sample_rate
        self.health = SensorHealth(self.m, config.sensor_timeout, config.max_consecutive_invalid)
        self._motion = motion_variance(config, self._dt)
        self._guard = CascadeGuard(config.cascade_window)
        self._lag = LagTerm(self._dt) if config.lag_model else None
        #: the learning KF's lag regressor (``learn_lag``)
        self._slope = RateSlope(self._dt) if config.learn_lag else None
        self._init_block_test(config)
        self._comp = self._new_compensator(config)
        self._zeros = _readonly(np.zeros(self.m))
        self._nan3 = _readonly(np.full(3, np.nan))
        self._nan33 = _readonly(np.full((3, 3), np.nan))
        self._nan_m = _readonly(np.full(self.m, np.nan))
        self._idx = np.arange(self.m)
        self._kf: TwoStageKalmanFilter | None = None
        self._fallback: dict[bytes, tuple | None] = {}
        self.noise_estimate = np.full(self.m, np.nan)
        self.noise_warnings: tuple[tuple[str, float, float], ...] = ()
        #: the mounting check of the last calibration (core/data_check.py)
        self.mounting_findings: tuple[Finding, ...] = ()
        self.inconsistent_reason = ''
        self.designer: ThresholdDesigner = WAITING if designer is None else designer
        self._threshold_source = EXACT
        self._pending = None  # the design key of a B on the bound, until the exact one is ready
        #: called with an isolation's events the moment they are decided, before the
        #: reconfiguration that follows them (~7 ms at six gyros: subset, KF transfer, guard,
        #: variance, B); the epoch's result carries the same objects. The node publishes them
        #: from here, so an isolation is announced without waiting for the new configuration.
        self.on_isolated: Callable[[list[IsolationEvent]], None] | None = None
        self._next_geom: tuple[bytes, Geometry | None] | None = None  # _isolate -> _configure
        #: the sets one isolation of the current set reaches, each with every constant of its
        #: configuration (_PreparedSet), built ahead (outside any epoch) by _prepare_reachable
        #: while monitoring; keyed by the active indices' bytes. A new dict per configuration.
        self._prepared: dict[bytes, _PreparedSet] = {}
        #: the noise of each set one isolation reaches (_subset_noise), estimated ahead with it
        self._reachable_noise: dict[bytes, np.ndarray] = {}
        #: the low-frequency test's block noise of each such set (BlockMeanTest.subset)
        self._reachable_block: dict[bytes, np.ndarray] = {}
        #: how the last reconfiguration after an isolation was built: "prepared" (adopted) or
        #: "inline" (nothing ready: built in the epoch); "" before any
        self.reconfiguration_source = ''
        #: reconfigurations that adopted a prepared set / built it in the epoch
        self.reconfigurations_prepared = 0
        self.reconfigurations_inline = 0
        self._adopted: _PreparedSet | None = None  # the set the last _configure adopted
        self.reset()

    def _init_block_test(self, config: MonitorConfig) -> None:
        """
        Set the SPRT's parameters and the low-frequency block test beside it (if any).

        The false-alarm budget in halves when the block test runs beside: each test is designed
        for twice the set's mtbf, so the two false-alarm rates add up to the set's.
        """
        self._params = config.detector
        self._block = None
        self._block_state = None
        self._block_phase = BLOCK_RUNS
        self._block_rest = False  # the last calibration was at rest, and the test is on
        self._at_rest = False  # the last calibration was at rest (its own rule)
        self._block_rev0 = 0  # the compensator's revision at the calibration's end
        self._block_window = None  # the window's sums (a BlockState) while measuring
        #: the window's block means (window_blocks, ma), rows 0.._block_n - 1 gathered so far
        self._block_means = np.zeros((0, 0))
        self._block_n = 0
        self._block_ends: list[int] = []  # the epoch each window block ended at (the trial's)
        self._block_trial = None  # the window's trial (a BlockState), with block_window_trial
        self._trial_blocks = 0  # the window's blocks its constants are from
        if config.block_time > 0 and config.detector.method in ('advanced', 'modified'):
            mtbf = 2.0 * config.detector.false_alarm_mtbf
            self._params = dataclasses.replace(config.detector, false_alarm_mtbf=mtbf)
            self._block = BlockMeanTest(config.block_time, config.sample_rate,
                                        config.detector.design_fault_ratio, mtbf)

    def _new_compensator(self, config: MonitorConfig) -> Compensator:
        """
        Return the compensator of the parity (21) for ``config``.

        Learning the unseen X after calibration: gyros only (accelerometers meet gravity at
        rest, so their X is never unseen in the same way; not validated for them).
        """
        return Compensator(self._dt, config.tracking_time, config.calibration_covariance,
                           learn_unseen=config.kind == 'gyro',
                           evidence_steps=self._evidence_steps()[0]
                           if config.detector.method in ('advanced', 'modified') else 0.0,
                           floor_steps=self._evidence_steps()[1]
                           if config.detector.method in ('advanced', 'modified') else 0.0,
                           learn_rise=config.learn_rise,
                           model_error=config.learn_model_error)

    # counters (core/health.py)
    @property
    def samples(self) -> np.ndarray:
        return self.health.samples

    @property
    def invalid(self) -> np.ndarray:
        return self.health.invalid

    @property
    def missing(self) -> np.ndarray:
        return self.health.missing

    @property
    def epochs(self) -> int:
        return self.health.epochs

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Re-admit every sensor and calibrate again (counters are kept)."""
        self._active = np.ones(self.m, dtype=bool)
        self.health.restart()
        self._k = 0
        self._k0 = 0
        self._ring = np.zeros(STAMP_RING)
        self._mode = Mode.CALIBRATING
        self._guard = CascadeGuard(self.config.cascade_window)
        self._start_calibration()

    def recalibrate(self) -> None:
        """Calibrate again with the sensors active now (the node's ~/calibrate)."""
        self.health.restart()
        self._mode = Mode.CALIBRATING
        self._start_calibration()

    def _start_calibration(self) -> None:
        self._calib_elapsed = 0.0
        #: (the calibrated set, the second half of its calibration's compensated parity, parity
        #: and LS rate): the noise of every set an isolation reaches is estimated from them
        self._noise_rows: tuple[np.ndarray, tuple] | None = None
        self._block_phase = BLOCK_RUNS
        self._calib_p: list[np.ndarray] = []
        self._calib_w: list[np.ndarray] = []
        self._calib_g: list[np.ndarray] = []  # the lag term's regressors (core/lag.py)
        self._warm: list[np.ndarray] = []
        self._noise = np.where(
            self._configured_noise > 0, self._configured_noise, self.config.noise_unknown
        )
        self._noise_known = bool(np.all(self._configured_noise > 0))
        self._drop_noise_window()
        self._motion.reset_envelope()
        self._kf = None
        self._configure(np.flatnonzero(self._active), kf='new' if self._noise_known else None)

    def notify_time_jump(self) -> None:
        """Backward jump of stamp time: timeout clocks restart, no isolation."""
        self.health.notify_time_jump()

    @property
    def mode(self) -> Mode:
        return self._mode

    @property
    def active(self) -> np.ndarray:
        return self._active.copy()

    @property
    def capability(self) -> Capability:
        """Return what the active set can do (isolation, detection only, none)."""
        return self._capability

    @property
    def fault_detected(self) -> bool:
        """Tell whether a fault was detected with a non-isolating set (latched until reset)."""
        return self._fault_detected

    @property
    def inconsistent(self) -> bool:
        """Tell whether the cascade guard holds isolations back (latched till statistics clear)."""
        return self._guard.latched

    @property
    def threshold(self) -> float:
        return self._threshold

    @property
    def block_statistic(self) -> np.ndarray | None:
        """
        Return the low-frequency test's statistics S_j per sensor (m,), 0 where inactive.

        None while the test does not run on the active set (off, calibrating, unmeasured);
        in its re-measure window the window's trial's, once it steps (``block_window_trial``).
        """
        bstate = self._block_state if self._block_state is not None else self._block_trial
        if bstate is None:
            return None
        out = np.zeros(self.m)
        out[self._idx] = bstate.llr
        return out

    @property
    def block_length(self) -> int:
        """Return the low-frequency test's epochs per block (0: no block test configured)."""
        return 0 if self._block is None else self._block.n_block

    @property
    def block_threshold(self) -> float:
        """Return B_b of the low-frequency test on the active set (NaN while it does not run)."""
        running = self._block_state is not None or self._block_trial is not None
        return self._block.threshold if running else math.nan

    @property
    def threshold_source(self) -> str:
        """Return "exact" (designed, given or eq. 7) or "bound" (until the exact B is ready)."""
        return self._threshold_source

    @property
    def geometry(self) -> Geometry | None:
        """Geometry of the active sensors (None below 3)."""
        return self._geom

    @property
    def kalman(self) -> TwoStageKalmanFilter | None:
        return self._kf

    @property
    def noise_std(self) -> np.ndarray:
        """Noise the test runs on (sensor units): configured, or estimated at calibration."""
        return self._noise.copy()

    @property
    def motion_coefficients(self) -> tuple[float, float]:
        """Learned (c_w, c_a) of the variance model: sensor units per sensor unit, s."""
        c = np.atleast_2d(self._motion.coef)  # per group with motion_average_time: the largest
        c = c.max(axis=0) if c.shape[0] else np.zeros(2)
        return float(math.sqrt(c[0])), float(math.sqrt(c[1]))

    @property
    def lag_estimate(self) -> tuple[np.ndarray, np.ndarray] | None:
        """
        Return the lag term's (tau, its std) per sensor of the active set, s (core/lag.py).

        Least-norm: a lag common to all sensors (of one axis, when co-aligned) is not
        observable and not in it. None without ``lag_model``.
        """
        lag = self._lag
        if lag is None:
            return None
        return lag.tau.copy(), np.sqrt(lag.tau_var)

    @property
    def sensitivity(self) -> float:
        """
        Smallest scale of the last epoch's test (1 = nothing lowers it).

        Calibration at rest or violent motion give << 1.
        """
        scale = self._comp.scale_last
        if scale is None or self._mode not in (Mode.MONITORING, Mode.DETECTION_ONLY):
            return 1.0
        return float(scale.min())

    def _configure(self, idx: np.ndarray, kf: object = 'transfer') -> None:
        """
        Precompute everything the per-epoch path needs for the active set ``idx``.

        ``kf``: "new" (prior), "transfer" (reconfiguration), "keep" (the end of calibration) or
        None (noise not known yet). The set prepared ahead is adopted when it is still valid
        (:meth:`_adoptable`); else each piece is built here.
        """
        self._fault_detected = False
        old_idx = self._idx
        self._idx = idx = np.asarray(idx, dtype=np.intp)
        if idx.size != old_idx.size:  # calibration buffers are per active set
            self._warm, self._calib_p, self._calib_w, self._calib_g = [], [], [], []
        self._fallback.clear()
        ahead, self._next_geom = self._next_geom, None
        prep = self._adopt_prepared(idx, old_idx, kf)
        g = self._geom = self._set_geometry(idx, prep, ahead)
        self._configure_fusion(idx, g, prep)
        if g is not None and g.can_detect:
            self._configure_detection(idx, old_idx, g, kf, prep)
        else:
            self._clear_detection()
        if self._mode is not Mode.CALIBRATING or self._capability is Capability.NONE:
            self._mode = self._mode_for_capability()  # nothing to calibrate below 4

    def _adopt_prepared(self, idx: np.ndarray, old_idx: np.ndarray,
                        kf: object) -> _PreparedSet | None:
        """
        Return the prepared set a reconfiguration to ``idx`` adopts (None: built here).

        A reconfiguration while monitoring is counted by how it was built.
        """
        prep = self._adoptable(idx, old_idx) if kf == 'transfer' else None
        self._adopted = prep
        if kf == 'transfer' and self._mode is not Mode.CALIBRATING:
            self.reconfiguration_source = 'inline' if prep is None else 'prepared'
            if prep is None:
                self.reconfigurations_inline += 1
            else:
                self.reconfigurations_prepared += 1
        return prep

    def _set_geometry(self, idx: np.ndarray, prep: _PreparedSet | None,
                      ahead: tuple[bytes, Geometry | None] | None) -> Geometry | None:
        """Return the geometry of ``idx``: the prepared set's, the isolation's, else a subset."""
        if prep is not None:
            return prep.geometry
        if ahead is not None and ahead[0] == idx.tobytes():
            return ahead[1]
        return self._subset(idx)

    def _configure_fusion(self, idx: np.ndarray, g: Geometry | None,
                          prep: _PreparedSet | None) -> None:
        """
        Set the fusion's constants of ``idx``: squared noise, error budget, pinv, covariance.

        The covariance is the one of the noise in force before any fallback of the test (the
        prepared set's ``cov`` is built from the same noise, ``noise_in``).
        """
        self._full = idx.size == self.m
        self._noise2 = self._noise**2
        self._noise2_act = self._noise2[idx]
        if prep is not None:
            self._budget_terms = prep.budget
            self._pinv, self._cov = g.pinv, prep.cov
        else:
            self._budget_terms = ErrorBudget(self.geometry0.axes[idx], *self.config.error_std)
            if g is None:
                self._pinv, self._cov = None, self._nan33
            else:
                self._pinv = g.pinv
                self._cov = _readonly(g.fused_covariance(self._noise[idx]))
        self._capability = Capability.NONE if g is None else g.capability
        self._local_devices = self.devices[idx]
        self._axes_act = self.geometry0.axes[idx]
        self._prev_fused: np.ndarray | None = None

    def _configure_detection(self, idx: np.ndarray, old_idx: np.ndarray, g: Geometry,
                             kf: object, prep: _PreparedSet | None) -> None:
        """Set up the KF, the detector, the low-frequency test, compensation, variance, guard."""
        self._V = g.projector
        keep = self._configure_kalman(idx, old_idx, g, kf, prep)
        noise = self._configure_detector(idx, g, prep)
        self._k0 = self._k
        self._configure_block(idx, g)
        self._comp.setup(g, noise, self._kf, keep, None if prep is None else prep.comp)
        if self._mode is not Mode.CALIBRATING and self._kf is not None:
            self._comp.start_tracking(after_setup=True)
            self._learn_lag()
        if prep is not None:
            self._motion.apply(prep.motion)
            self._guard.apply(prep.guard)
        else:
            self._motion.configure(g, noise, self._local_devices)
            self._guard.configure(g, noise, self._local_devices)
        if self._lag is not None:
            self._lag.configure(g, keep)

    def _learn_lag(self) -> None:
        """``learn_lag``: the learning KF gets the sensors' lags as states when it starts."""
        if self._slope is not None:
            self._slope.forget()
            if self._comp.learning:
                self._kf = self._comp.add_lag(LEARN_LAG_STD)

    def _configure_kalman(self, idx: np.ndarray, old_idx: np.ndarray, g: Geometry, kf: object,
                          prep: _PreparedSet | None) -> list[int] | None:
        """
        Set the two-stage KF of ``idx`` as ``kf`` says; return ``keep``.

        ``keep``: the new set's positions in the old one (the states carried over), None when
        nothing is carried. A new KF runs on the noise in force before any fallback of the test.
        """
        if kf == 'new':
            self._kf = TwoStageKalmanFilter(g, self._noise[idx], self._dt, self.config.kalman)
        keep = list(range(idx.size)) if kf == 'keep' and idx.size == old_idx.size else None
        if prep is not None:
            keep, self._kf = prep.keep, prep.kf
        elif kf == 'transfer' and self._kf is not None:
            keep = [int(np.flatnonzero(old_idx == i)[0]) for i in idx]
            self._kf = self._kf.transfer(keep, g)
            self._kf.set_noise(self._noise[idx])
        if kf is None:
            self._kf = None
        return keep

    def _configure_detector(self, idx: np.ndarray, g: Geometry,
                            prep: _PreparedSet | None) -> np.ndarray:
        """
        Build the detector of ``idx`` and queue the sets it reaches; return the noise it runs on.

        Noise not known yet (calibrating from data): no detector, no threshold.
        """
        noise = self._noise[idx]
        if prep is not None:
            noise = prep.noise
            self._noise[idx] = noise
            self._det = self._new_detector(g, noise, self._evidence_steps(), prep.detectors)
        elif self._noise_known:
            steps = self._evidence_steps()
            try:
                self._det = self._new_detector(g, noise, steps)
            except ValueError:
                # unequal noise can leave a sensor whose design fault its parity
                # component cannot carry (a1/sigma_p <= 1.596): the test then runs on
                # the set's largest noise for all, which is never below the data
                noise = np.full(idx.size, float(noise.max()))
                self._noise[idx] = noise
                self._det = self._new_detector(g, noise, steps)
        else:
            self._det, self._state, self._threshold = None, None, math.nan
            self._pending, self._threshold_source = None, EXACT
            return noise
        self._state = self._det.init_state()
        self._threshold = float(self._det.threshold)
        self._prepare_reachable(idx)
        return noise

    def _clear_detection(self) -> None:
        """No detection below 4 sensors (or at rank < 3): no KF, detector, threshold or test."""
        self._V = None
        self._kf = None
        self._det = None
        self._state = None
        self._threshold = math.nan
        self._pending, self._threshold_source = None, EXACT
        self._block_state = None
        self._block_phase = BLOCK_RUNS

    def _configure_block(self, idx: np.ndarray, g: Geometry) -> None:
        """
        Set up the low-frequency test of the active set: its scores, B_b and a new state.

        While its noise is still to be measured in motion the test holds no evidence (no
        state); a window under way starts again on the new set (its components changed).
        """
        self._block_state = None
        self._block_window = None
        self._block_n = 0
        self._block_ends = []
        self._block_trial, self._trial_blocks = None, 0
        block = self._block
        if block is None or self._mode is Mode.CALIBRATING or self._state is None:
            return
        block.configure(idx, g.projector, g.capability is Capability.ISOLATION)
        if not block.ready:
            self._block_phase = BLOCK_RUNS  # off: nothing to measure
        elif self._block_phase == BLOCK_MEASURING:
            self._new_block_window()
        elif self._block_phase == BLOCK_RUNS:
            self._block_state = block.init_state()

    @property
    def block_noise(self) -> np.ndarray | None:
        """Return the block noise s_j per sensor (m,) of the low-frequency test (None: off)."""
        noise = None if self._block is None else self._block.block_noise
        return None if noise is None else noise.copy()

    @property
    def block_measuring(self) -> bool:
        """Whether the low-frequency test measures its block noise in motion (the window)."""
        return self._block_phase == BLOCK_MEASURING

    def _calibration_at_rest(self) -> bool:
        """
        Whether the calibration's typical epoch was at rest (its rates kept, the active set's).

        median_k (w_k - w_c)^T C^-1 (w_k - w_c) <= REST_SIGMA^2, w_c their mean and C the fused
        rate's noise covariance (the compensator's rule for "moving", core/compensator.py):
        the median, so that heavy-tailed samples, which pass that rule as motion, do not.
        """
        if not self._calib_w or self._geom is None:
            return False
        w = np.array(self._calib_w)
        d = w - w.mean(axis=0)
        inv = np.linalg.pinv(self._geom.fused_covariance(self._noise[self._idx]))
        return float(np.median(np.einsum('ka,ab,kb->k', d, inv, d))) <= REST_SIGMA**2

    def _block_after_calibration(self) -> None:
        """
        Hold the block test after a calibration at rest that left X unseen (rest's block noise).

        The compensator learns X then; the test holds no evidence until the window in motion
        measured its noise again (core/block_test.py).
        """
        if self._comp.learning and self._block_rest:
            self.hold_block_for_motion()

    def _block_window_step(self, ps_test: np.ndarray, k: int, fused: np.ndarray,
                           scale: np.ndarray | None):
        """
        Wait for the learning KF's first step on motion, then gather the window's block means.

        The start is checked after _track (the KF steps there, in the core); at the window's
        end the block noise is raised (BlockMeanTest.remeasure) and the test starts. With
        ``block_window_trial`` the window's trial steps on each block mean before that
        (:meth:`_block_trial_step`): its state is returned when it stepped (None else), and
        the window ends at the first block of its length or after with no run of the trial
        under way (the run goes on to its decision on the spread it started on).
        """
        if self._block_phase == BLOCK_WAITING:
            if self._comp.revision == self._block_rev0:
                return None
            self.start_block_window()
        pbar = self._block_step(self._block_window, ps_test, k, fused, scale, window=True)
        if pbar is None:
            return None
        block = self._block
        full = self._block_n + 1 >= block.window_blocks
        trial = None
        if self.config.block_window_trial and not (full and self._block_trial is None):
            trial = self._block_trial_step(pbar, k)
        self._add_block_mean(pbar, k)
        if full and (trial is None or not np.any(trial.llr > 0.0)):  # no run under way
            self._end_block_window()
            return None
        return trial

    def _add_block_mean(self, pbar: np.ndarray, k: int) -> None:
        """
        Keep the window's block mean ``pbar`` that ended at epoch ``k`` (row _block_n).

        The rows run out only with the window's trial (the window then ends at the first
        block of its length or after with no run under way, in the core): they double.
        """
        if self._block_n == self._block_means.shape[0]:
            self._block_means = np.concatenate(
                [self._block_means, np.zeros_like(self._block_means)], axis=0)
        self._block_means[self._block_n] = pbar
        self._block_n += 1
        if self.config.block_window_trial:
            self._block_ends.append(k)

    def _end_block_window(self) -> None:
        """
        End the re-measure window (its block means all gathered): raise the block noise, run.

        BlockMeanTest.remeasure on a copy of the means (their array is the kernel's state
        while epochs run compiled), then the test starts on the active set.
        """
        means = self._block_means[:self._block_n].copy()
        self._block.remeasure(means, self._idx, self._V)
        self._reachable_block = {}  # measured before the window: the next isolation's own
        self._block_phase = BLOCK_RUNS
        self._configure_block(self._idx, self._geom)

    def _new_block_window(self) -> None:
        """Empty sums and room for window_blocks block means of the active set; no trial."""
        self._block_window = self._block.init_state()
        self._block_means = np.zeros((self._block.window_blocks, self._idx.size))
        self._block_n = 0
        self._block_ends = []
        self._block_trial, self._trial_blocks = None, 0

    @property
    def block_window_rows(self) -> int:
        """Block means the re-measure window holds at its end (1 without the block test)."""
        return 1 if self._block is None else self._block.window_blocks

    def _block_trial_step(self, pbar: np.ndarray, k: int):
        """
        Step the window's trial on the block mean ``pbar`` that ended at epoch ``k``.

        Its constants are from the window's blocks before the first block of every run of S
        under way (this block, if none), less the TRIAL_GAP blocks just before it
        (BlockMeanTest.trial; the cut moves only forward): no block a statistic sums, nor a
        bias's first part block, is in the spread it is weighed against (core/block_test.py).
        Nothing (None) while fewer than TRIAL_BLOCKS blocks are before the cut.
        """
        block, st = self._block, self._block_trial
        if st is None:
            st = self._block_trial = block.init_state()
        running = st.llr > 0.0
        ends = self._block_ends
        c = (int(np.searchsorted(ends, int(np.min(st.last_reset[running])), side='right'))
             if running.any() else len(ends))
        n = c - TRIAL_GAP
        if n < TRIAL_BLOCKS:
            st.last_reset[:] = k
            st.k = k
            return None
        if n != self._trial_blocks:
            if not block.trial(self._block_means[:n].copy(), self._idx, self._V):
                return None
            self._trial_blocks = n
        block.step_mean(st, pbar, k)
        return st

    @property
    def calibrated_at_rest(self) -> bool:
        """Whether the last calibration's typical epoch was at rest (the rule of REST_SIGMA)."""
        return self._at_rest

    def moving(self, rate: np.ndarray) -> bool:
        """
        Whether ``rate`` (3,) moved off the last calibration's mean rate w_c.

        (w - w_c)^T C^-1 (w - w_c) > REST_SIGMA^2, C the active set's fused noise covariance
        (the compensator's rule for "moving"). False while calibrating or for a non-finite rate.
        """
        if self._mode is Mode.CALIBRATING or self._comp.rest_inv is None:
            return False
        rate = np.asarray(rate, float)
        return bool(np.all(np.isfinite(rate))) and self._comp.rest_distance(rate) > 1.0

    @property
    def block_waiting(self) -> bool:
        """Whether the low-frequency test waits for the motion to measure its noise in."""
        return self._block_phase == BLOCK_WAITING

    def hold_block_for_motion(self) -> None:
        """
        Hold the low-frequency test until :meth:`start_block_window` (its noise is rest's).

        For a Monitor whose own rule does not see the motion its block means depend on: the
        accelerometers' carry the unconfigured lever arms' terms w_dot x r + w x (w x r) of the
        body's rotation, which the gyros' rate shows (the caller's rule, core/pipeline.py). The
        test then holds no evidence, as after a calibration at rest that left X unseen
        (core/block_test.py). Nothing unless the test runs.
        """
        if self._block_state is not None and self._block_phase == BLOCK_RUNS:
            self._block_phase = BLOCK_WAITING
            self._block_rev0 = self._comp.revision
            self._block_state = None

    def start_block_window(self) -> None:
        """Start the window that measures the block noise in motion (the test waits for it)."""
        if self._block_phase == BLOCK_WAITING:
            self._block_phase = BLOCK_MEASURING
            self._new_block_window()

    def _subset(self, idx: np.ndarray) -> Geometry | None:
        """Return the geometry of the active set ``idx`` (None below 3 or at rank < 3)."""
        g = self._reachable.get(idx.astype(np.intp, copy=False).tobytes())
        if g is not None:
            return g
        try:
            return self.geometry0.subset(idx.tolist()) if idx.size >= 3 else None
        except GeometryError:
            return None

    def _evidence_steps(self) -> tuple[float, float]:
        """(n, n_d) of ParitySPRT.limit_increment from ``evidence_time`` (0, 0: unbounded)."""
        n = self.config.evidence_time * self.config.sample_rate
        return n, n * EVIDENCE_FLOOR_RATIO

    def _new_detector(self, g: Geometry, noise: np.ndarray,
                      steps: tuple[float, float] = (0.0, 0.0), built: dict | None = None):
        """
        Build the detector of a configuration, its B from the designer at once (never a wait).

        B on the bound: the design key is kept, :meth:`_poll_design` switches to the exact B.
        ``built``: detectors of this configuration built ahead, by B (taken if B is one of them).
        """
        params = self._params
        self._pending, self._threshold_source = None, EXACT
        if not needs_design(params):
            return _detector(params, g, noise, steps)
        b, source = self.designer.threshold(params, g, noise)
        det = None if built is None else built.get(b)
        if det is None:
            det = _detector(dataclasses.replace(params, threshold=b), g, noise, steps)
        if source == BOUND:
            self._pending = (params, g, noise.copy(), design_key(params, g, noise), steps)
            self._threshold_source = BOUND
        return det

    def poll_design(self) -> None:
        """Switch to the exact B if it is ready and the bound is in force (cheap otherwise)."""
        if self._pending is not None:
            self._poll_design()

    def _poll_design(self) -> None:
        """Switch from the bound to the exact B once the designer has it (the LLRs run on)."""
        b = self.designer.poll(self._pending[3])
        if b is not None:
            self._switch_design(b)

    def _switch_design(self, b: float) -> None:
        params, g, noise, _, steps = self._pending
        self._pending = None
        self._det = _detector(dataclasses.replace(params, threshold=b), g, noise, steps)
        self._threshold = float(b)
        self._threshold_source = EXACT

    def _prepare_reachable(self, idx: np.ndarray) -> None:
        """
        Queue the designs and the sets of every set one isolation of the set ``idx`` can reach.

        Each device removed (isolation_scope device), or each channel (channel): the noise is
        the one that set will run on (the same fallback to the largest as :meth:`_configure`).
        The epoch only takes what the build reads (the set, the noise, the KF); the rest is a
        build in pieces (None between them) that ThresholdDesigner.build_step runs later.
        """
        params = self._params
        self._reachable_noise = noises = {}
        self._reachable_block = blocks = {}
        if not (self.designer.background and needs_design(params)):
            return
        idx = idx.copy()
        geometry0, noise_all, rows = self.geometry0, self._noise.copy(), self._noise_rows
        reachable = self._reachable
        self._prepared = prepared = {}
        # the whole configuration too once calibrated (the KF no longer steps: its transfer
        # and the test's constants are fixed until the next configuration), except with
        # compensation "compensated", whose KF runs on every epoch
        kf = (self._kf if self._mode is not Mode.CALIBRATING
              and self.config.compensation != 'compensated' else None)

        def configurations():
            local = self.devices[idx]
            if self.config.isolation_scope == 'device':
                drops = [idx[local == d] for d in dict.fromkeys(local.tolist())]
            else:
                drops = [idx[[j]] for j in range(idx.size)]
            for drop in drops:
                rest = np.setdiff1d(idx, drop).astype(np.intp)
                if rest.size < 4:
                    continue
                try:
                    g = geometry0.subset(rest.tolist())
                except GeometryError:
                    continue
                g.capability  # computed here, read by the isolation's event
                reachable[rest.tobytes()] = g
                if not g.can_detect:  # nothing to design for
                    continue
                yield None
                own = self._subset_noise(rows, rest, g)
                if own is not None:
                    noises[rest.tobytes()] = own
                own_block = None if self._block is None else self._block.subset(rest, g.projector)
                if own_block is not None:
                    blocks[rest.tobytes()] = own_block
                noise = noise_all[rest] if own is None else own
                try:
                    self.designer.keys_of(params, g, noise)
                except ValueError:
                    noise = np.full(rest.size, float(noise.max()))
                yield params, g, noise
                if kf is not None:
                    prepared[rest.tobytes()] = yield from self._prepare_set(
                        idx, rest, g, noise, noise, kf)
                    yield None

        self.designer.prepare_later(configurations)

    def _prepare_set(self, parent: np.ndarray, idx: np.ndarray, g: Geometry,
                     noise_in: np.ndarray, noise: np.ndarray, kf: TwoStageKalmanFilter
                     ) -> Generator[None, None, '_PreparedSet']:
        """
        Build every constant of the set ``idx`` reached from ``parent`` (outside any epoch).

        What :meth:`_configure` computes from the geometry, the noise and the calibrated KF: the
        fused covariance, the error budget, the KF's transfer, the test's constants, the
        variance model's and the guard's projections, and the detector for the B the designer
        has now (and for the exact B when its design comes back, on the designer's thread).
        A generator: it yields None after each piece (ThresholdDesigner.build_step stops there)
        and returns the set.
        """
        keep = [int(np.flatnonzero(parent == i)[0]) for i in idx]
        new_kf = kf.transfer(keep, g)
        new_kf.set_noise(noise_in)
        yield None
        devices = self.devices[idx]
        comp = Compensator.plan(g, noise, new_kf)
        cov = _readonly(g.fused_covariance(noise_in))
        budget = ErrorBudget(self.geometry0.axes[idx], *self.config.error_std)
        yield None
        motion = self._motion.plan(g, noise, devices)
        yield None
        guard = CascadeGuard.plan(g, noise, devices)
        yield None
        detectors: dict[float, object] = {}
        prep = _PreparedSet(
            parent=parent.tobytes(), kf_from=kf, noise_in=noise_in.copy(), noise=noise,
            geometry=g, cov=cov, budget=budget, keep=keep, kf=new_kf, comp=comp, motion=motion,
            guard=guard, detectors=detectors)
        params, steps = self._params, self._evidence_steps()

        def build(b: float) -> None:
            if b not in detectors:
                detectors[b] = _detector(dataclasses.replace(params, threshold=b), g, noise,
                                         steps)
        try:
            self.designer.when_known(params, g, noise, build)
        except ValueError:
            pass  # a design that cannot exist: the epoch meets the error itself (inline)
        return prep

    def _adoptable(self, idx: np.ndarray, old_idx: np.ndarray) -> '_PreparedSet | None':
        """
        Return the prepared set ``idx`` if it is still this configuration's, else None.

        Still valid: reached from the set in force, the same noise, the same calibrated KF.
        """
        prep = self._prepared.get(idx.tobytes())
        if (prep is None or self._mode is Mode.CALIBRATING or prep.kf_from is not self._kf
                or prep.parent != old_idx.tobytes()
                or not np.array_equal(prep.noise_in, self._noise[idx])):
            return None
        return prep

    def _subset_noise(self, rows: tuple[np.ndarray, tuple] | None, idx: np.ndarray,
                      g: Geometry) -> np.ndarray | None:
        """
        Return the noise of the set ``idx`` estimated from the calibration's ``rows`` (None: none).

        As the calibration of that set alone would have (core/noise.py subset_noise, then the
        configured values where the data do not show more, noise_in_use). None without rows (a
        stored calibration), for a set the calibration did not hold, below 4 sensors, or with a
        sensor no parity component sees (V'_ii = 0: nothing measures its noise).
        """
        if rows is None or idx.size < 4:
            return None
        cal_idx, parity = rows
        pos = np.searchsorted(cal_idx, idx)
        if np.any(pos >= cal_idx.size) or not np.array_equal(cal_idx[pos], idx):
            return None
        v = g.projector
        if np.any(np.diag(v) < 1e-9):  # a sensor no parity sees: its noise is not measured
            return None
        est, s_meas, n_used = subset_noise(parity, pos, v, g.pinv, self._floor[idx])
        return noise_in_use(self._configured_noise[idx], est, s_meas, v, n_used)

    def _block_subset(self, idx: np.ndarray, g: Geometry) -> None:
        """
        Give the set ``idx`` left by an isolation the block noise measured for it.

        From the calibration's block means projected onto it (BlockMeanTest.subset; prepared
        ahead with the set, else here): the whole set's per-sensor split understates what two
        sensors sharing an error show once one of them is gone. Kept as it is without
        calibration blocks (a stored calibration: the test is off anyway).
        """
        if self._block is None or self._block.block_noise is None:
            return
        own = self._reachable_block.get(idx.tobytes())
        if own is None:
            own = self._block.subset(idx, g.projector)
        if own is not None:
            self._block.adopt(idx, own)

    def _mode_for_capability(self) -> Mode:
        c = self._capability
        if c is Capability.ISOLATION:
            return Mode.MONITORING
        return Mode.DETECTION_ONLY if c is Capability.DETECTION_ONLY else Mode.NO_FDI

    # ----------------------------------------------------------- calibration
    def _calibration_epoch(
        self, p: np.ndarray, w: np.ndarray, dt: float, extra: float = 0.0
    ) -> np.ndarray:
        """
        One complete epoch while calibrating; returns the compensated parity.

        ``extra``: an isotropic variance per sensor added to the KF's R for this epoch, from
        outside (the largest of the samples' own variances: the accelerometers' lever-arm
        compensation in a turn teaches the filter little), never from its own residual.
        """
        cfg = self.config
        self._calib_elapsed += dt
        if self._kf is None:  # warm-up: noise not known yet, the KF waits for it
            self._warm.append(p)
            warmup = min(2.0, cfg.calibration_time / 4.0)
            if self._calib_elapsed >= warmup and len(self._warm) >= 8:
                idx = self._idx
                prov = provisional_noise(np.array(self._warm), self._V, self._floor[idx])
                self._noise[idx] = np.where(self._configured_noise[idx] > 0,
                                            np.maximum(self._configured_noise[idx], prov), prov)
                self._configure(idx, kf='new')
                self._warm = []
            return p
        lag = self._lag
        if cfg.motion_model or lag is not None:  # learn from the residual before the update
            r = p - self._kf.X @ w - self._kf.b
            if lag is not None:
                lag.regressor(w, dt)
                rc = r + lag.correction()
                lag.learn(r, rc)
                r = rc
            if cfg.motion_model:
                self._motion.update(r, w, dt, fault_free=True, learn=True)
        # Not fed back into the KF's R here: before the filter has converged its own
        # residual is large, an inflated R slows it further, and the loop diverged (a
        # trial: the modified parity at 100 sigma_p after 25 s of 10 deg/s motion).
        ps = self._comp.calibrate(p, w, extra)
        if len(self._calib_p) < CALIBRATION_KEPT:
            self._calib_p.append(p)
            self._calib_w.append(w)
            if lag is not None:
                self._calib_g.append(lag.g)
        if self._calib_elapsed >= cfg.calibration_time:
            self._finish_calibration()
        return ps

    def _finish_calibration(self) -> None:
        """Noise from data, the detector for it, then tracking (or frozen X, b)."""
        idx = self._idx
        kf = self._kf
        conf = self._configured_noise[idx]
        self.noise_warnings = ()
        # a calibration that measured (almost) nothing gives no estimate and no warning; a
        # sensor without a configured noise keeps what there is (it needs one)
        measured = len(self._calib_p) >= MIN_NOISE_EPOCHS or bool(np.any(conf <= 0))
        self.mounting_findings = ()
        if self._calib_p:
            p = np.array(self._calib_p)
            w = np.array(self._calib_w)
            fit = mounting_fit(p, w, self.geometry0.axes[idx])
            self.mounting_findings = tuple(mounting_findings(
                tuple(self.names[i] for i in idx), self.config.kind,
                self.geometry0.axes[idx], fit))
        # the rate calibration saw: learning X later needs a rate that differs from it
        self._comp.rest_rate = w.mean(axis=0) if self._calib_p else np.zeros(3)
        if self._calib_p and measured:
            ps = p - w @ kf.X.T - kf.b
            if self._lag is not None and len(self._calib_g) == len(ps):
                ps = ps + (np.array(self._calib_g) * self._lag.tau) @ self._V.T
            est, s_meas, n_used = calibrated_noise(ps, w, self._V, self._floor[idx])
            self._noise_rows = (idx.copy(), second_half(ps, p, w))
            if self._block is not None:
                rows = cross_fitted(ps, w, self._xfit_ridge(), self._block.n_block)
                self._block.calibrate(rows, idx, self._V, self.m)
            self.noise_estimate[:] = np.nan
            self.noise_estimate[idx] = est
            self._noise[idx] = noise_in_use(conf, est, s_meas, self._V, n_used)
            if len(self._calib_p) >= MIN_NOISE_EPOCHS:
                warn = []
                for i, c, e in zip(idx, conf, est):
                    if c > 0 and (e > NOISE_WARN_RATIO * c or e < c / NOISE_WARN_RATIO):
                        warn.append((self.names[i], float(c), float(e)))
                self.noise_warnings = tuple(warn)
            kf.set_noise(self._noise[idx])
        else:
            self.noise_estimate[:] = np.nan
            if self._block is not None:
                self._block.forget()
        self._at_rest = self._calibration_at_rest()
        self._block_rest = self._block is not None and self._at_rest
        self._calib_p, self._calib_w, self._calib_g = [], [], []
        self._noise_known = True
        self._mode = Mode.MONITORING  # any non-calibrating mode; _configure sets the right one
        self._configure(idx, kf='keep')
        self._block_after_calibration()
        self._just_calibrated = True

    def _xfit_ridge(self) -> float:
        """Return the KF's prior on X as a ridge, sigma_p^2 / x_std^2 (rad/s)^2, mean over p."""
        sp2 = np.einsum('ij,j,ij->i', self._V, self._noise[self._idx] ** 2, self._V)
        return float(np.mean(sp2)) / self.config.kalman.x_std**2

    # ----------------------------------------------------- stored calibration
    def calibration_state(self) -> dict | None:
        """
        Return what a stored calibration holds (core types only).

        None unless calibrated with every sensor active.
        """
        if self._kf is None or not self._full or self._mode is Mode.CALIBRATING:
            return None
        kf = self._kf
        return {
            'digest': geometry_digest(self.names, self.geometry0.axes),
            'names': list(self.names),
            'noise_estimate': [float(v) for v in self.noise_estimate],
            'noise_std': [float(v) for v in self._noise],
            # b as tracked since calibration (the KF's b + the compensator's db)
            'x': kf.x.tolist(), 'b': (kf.b + self._comp.db).tolist(),
            'P': kf.P.tolist(),
            'motion': self._motion.state(),
            **({'lag': self._lag.state()} if self._lag is not None else {}),
        }

    def load_calibration(self, state: dict) -> None:
        """
        Start monitoring from a stored calibration (all sensors active).

        Raises ValueError naming what does not match.
        """
        digest = geometry_digest(self.names, self.geometry0.axes)
        if state.get('digest') != digest or list(state.get('names', [])) != list(self.names):
            raise ValueError('calibration does not match the sensor names and axes')
        m = self.m
        noise = np.asarray(state['noise_std'], float)
        x = np.asarray(state['x'], float)
        b = np.asarray(state['b'], float)
        p = np.asarray(state['P'], float)
        if (
            noise.shape != (m,)
            or x.shape != (3 * m,)
            or b.shape != (m,)
            or p.shape != (4 * m, 4 * m)
        ):
            raise ValueError('calibration arrays have the wrong sizes')
        if not (np.all(np.isfinite(noise)) and np.all(noise > 0) and np.all(np.isfinite(x))
                and np.all(np.isfinite(b)) and np.all(np.isfinite(p))):
            raise ValueError('calibration holds non-finite or non-positive values')
        conf = self._configured_noise
        self._active[:] = True
        self._noise = np.where(conf > 0, np.maximum(conf, noise), noise)
        self._noise_rows = None  # no calibration rows are stored: a set's noise is kept
        self.noise_estimate = np.asarray(state.get('noise_estimate', noise), float).reshape(m)
        self._noise_known = True
        self._motion.load(state['motion'])
        if self._block is not None:  # no calibration blocks are stored: the test stays off
            self._block.forget()
        self._mode = Mode.MONITORING
        self._kf = None
        self._configure(np.arange(m), kf='new')
        self._kf._set_augmented(np.concatenate([x, b]), 0.5 * (p + p.T))
        self._comp.setup(self._geom, self._noise, self._kf)
        self._comp.start_tracking()
        self._learn_lag()
        if self._lag is not None and 'lag' in state:
            self._lag.load(state['lag'])
        self._start_noise_window()

    # ------------------------------------------- the noise measured again after a load
    def _drop_noise_window(self) -> None:
        #: the noise measured in monitoring after a load (RunningNoise; None: none runs)
        self._noise_window: RunningNoise | None = None
        #: its excess variance over the stored noise per active sensor, into the test's variance
        self._noise_excess: np.ndarray | None = None

    def _start_noise_window(self) -> None:
        """``remeasure_noise``: measure the noise over the next calibration_time s, monitoring."""
        self._drop_noise_window()
        cfg = self.config
        epochs = int(round(cfg.calibration_time * cfg.sample_rate))
        if cfg.remeasure_noise and epochs >= MIN_NOISE_EPOCHS and self._V is not None:
            idx = self._idx
            self._noise_window = RunningNoise(self._noise[idx], self._V, self._floor[idx],
                                              cfg.sample_rate, epochs)

    @property
    def noise_measuring(self) -> bool:
        """Whether the noise is measured again after a stored calibration (those epochs: core)."""
        return self._noise_window is not None

    def _noise_window_step(self, ps: np.ndarray, fused: np.ndarray) -> None:
        """
        Add the epoch to the window; from the next epoch the test's variance carries the excess.

        sum_j V_ij^2 (sigma_u,j^2 - sigma_j^2) (Compensator.scale's per-sensor extra): the test
        runs on the detector of the stored noise with the variance of the noise in use, the
        per-component equivalent of the detector of that noise without restarting its
        statistics at each estimate. At the window's end the noise in use becomes the set's
        noise (:meth:`_end_noise_window`).
        """
        win = self._noise_window
        if win.add(ps, fused):
            self._noise_excess = win.noise**2 - win.stored**2
        if win.done:
            self._end_noise_window(reconfigure=True)

    def _end_noise_window(self, reconfigure: bool) -> None:
        """
        Make the noise in use the active set's noise; ``reconfigure``: configure the set for it.

        The detector is designed for that noise and the statistics carry over (the CUSUM scaled
        by B'/B, its last zero and gross credit kept): the test continues on the same evidence.
        Without ``reconfigure`` (an isolation ends the window) the reconfiguration that follows
        takes it.
        """
        win = self._noise_window
        self._drop_noise_window()
        if win is None or np.array_equal(win.noise, win.stored):
            return
        idx = self._idx
        self._noise[idx] = win.noise
        if not reconfigure:
            return
        old, b_old, k0 = self._state, self._threshold, self._k0
        if self._kf is not None:
            self._kf.set_noise(self._noise[idx])
        self._configure(idx, kf='keep')
        self._k0 = k0
        new = self._state
        if (isinstance(old, type(new)) and hasattr(old, 'llr')
                and old.llr.shape == new.llr.shape and b_old > 0):
            for f in dataclasses.fields(new):
                getattr(new, f.name)[...] = getattr(old, f.name)
            new.llr *= self._threshold / b_old

    # ------------------------------------- the compiled Monitor's state (core/monitor_state.py)
    @property
    def parity_ready(self) -> bool:
        """Tell whether the active set has a parity space and a fused rate (>= 4 sensors)."""
        return self._V is not None and self._pinv is not None

    @property
    def detector(self):
        """Return the detector of the active set, None while it has none (noise unknown, < 4)."""
        return self._det if self._state is not None else None

    @property
    def compensator(self) -> Compensator:
        return self._comp

    def state_dims(self) -> Dims:
        """Sizes of this configuration's :class:`MonitorState`."""
        ndev, dmax = self._motion.device_dims()
        return Dims(m=self.m, ma=int(self._idx.size), ndev=ndev, dmax=dmax,
                    calibrating=self._mode is Mode.CALIBRATING, stamp_ring=STAMP_RING,
                    guard_ring=decision.RING, slope_ring=self.slope_ring,
                    window=self.block_window_rows)

    @property
    def slope_ring(self) -> int:
        """Rates the learning KF's lag regressor holds (RateSlope: span + 1; 1 without it)."""
        return 1 if self._slope is None else self._slope.span + 1

    def _sprt(self) -> bool:
        return self._state is not None and isinstance(self._det, ParitySPRT)

    def export_constants(self, st: MonitorState) -> None:
        """
        Write the configuration's constants into ``st`` (once per active set, design, mode).

        While calibrating the test runs on the raw parity and no detector steps: their fields
        stay 0, the calibration KF's are set.
        """
        cfg = self.config
        calibrating = st.dims.calibrating
        modified = cfg.compensation == 'modified' and not calibrating
        sprt = self._sprt() and not calibrating
        put = st.put
        put('monitor.ma', self._idx.size)
        put('monitor.m', self.m)
        put('monitor.full', self._full)
        put('monitor.raw_parity', not modified)
        put('monitor.motion_model', cfg.motion_model)
        put('monitor.calibration_covariance', cfg.calibration_covariance)
        put('monitor.isolate', cfg.isolate)
        put('monitor.budget', self._budget)
        put('monitor.calibrating', calibrating)
        put('monitor.idx', self._idx.astype(np.int64))
        put('monitor.threshold', self._threshold)
        put('monitor.learn_gate', LEARN_GATE)
        put('monitor.calibration_time', cfg.calibration_time)
        evidence = self._evidence_steps() if sprt else (0.0, 0.0)
        cap, floor = bound_steps(*evidence)
        put('monitor.evidence_n', evidence[0])
        put('monitor.settle_n', self._settle_n)
        put('monitor.evidence_dn', floor)
        put('monitor.cap_n', cap)
        put('sprt.gross_z', GROSS_Z)
        put('sprt.gross_share', GROSS_SHARE)
        put('monitor.pinv', self._pinv)
        put('monitor.cov', self._cov)
        put('monitor.noise2_act', self._noise2_act)
        put('monitor.axes_act', self._axes_act)
        put('monitor.V', self._V)
        self.health.export_constants(st)
        self._comp.export_constants(st, modified, cfg.calibration_covariance and not calibrating)
        self._motion.export_constants(st)
        self._budget_terms.export_constants(st)
        if sprt:
            self._det.export_constants(st)
        self._export_block_constants(st)
        st.put('slope.ring', st.dims.slope_ring)
        if self._slope is None:
            st.put('slope.on', False)
        else:
            self._slope.export_constants(st)
        if calibrating:
            self._kf.export_constants(st)

    def _export_block_constants(self, st: MonitorState) -> None:
        """Write the low-frequency test's constants: off (0) unless it runs on the active set."""
        block = self._block
        on = self._block_state is not None and not st.dims.calibrating
        window = self._block_window is not None and not st.dims.calibrating
        st.put('window.on', window)
        st.put('window.blocks', st.dims.window)
        if block is None:
            st.put('block.on', False)
            return
        block.export_constants(st, on, self._block_model() is not None, window)

    def export_state(self, st: MonitorState) -> None:
        """
        Write the state into ``st``: scalars copied, arrays shared (core/monitor_state.py).

        From here until :meth:`import_state` what the state holds is the Monitor's.
        """
        st.put('monitor.k', self._k)
        pf = self._prev_fused
        st.put('monitor.has_prev_fused', pf is not None)
        if pf is not None:
            st.put('monitor.prev_fused', pf)
        st.put('monitor.calib_elapsed', self._calib_elapsed)
        st.put('kf.stepped', False)
        st.bind('monitor.active', self._active)
        st.bind('monitor.stamp_ring', self._ring)
        self.health.export_state(st)
        self._motion.export_state(st)
        self._comp.export_state(st)
        self._guard.export_state(st)
        if self._sprt():
            ParitySPRT.export_state(st, self._state)
        if self._block_state is not None and not st.dims.calibrating:
            BlockMeanTest.export_state(st, self._block_state)
        if self._block_window is not None and not st.dims.calibrating:
            self._export_window(st)
        if self._slope is not None:
            self._slope.export_state(st)
        if st.dims.calibrating:
            self._kf.export_state(st)

    def _export_window(self, st: MonitorState) -> None:
        """Copy the re-measure window's count, epoch and means so far; share its arrays."""
        win = self._block_window
        st.put('window.count', win.count)
        st.put('window.k', win.k)
        st.put('window.n', self._block_n)
        win.total = st.share('window.total', win.total)
        win.regressor = st.share('window.regressor', win.regressor)
        self._block_means = st.share('window.means', self._block_means)

    def _import_window(self, st: MonitorState) -> None:
        win = self._block_window
        win.count = int(st.get('window.count'))
        win.k = int(st.get('window.k'))
        self._block_n = int(st.get('window.n'))
        win.total = st.take('window.total', win.total)
        win.regressor = st.take('window.regressor', win.regressor)
        self._block_means = st.take('window.means', self._block_means)

    def import_state(self, st: MonitorState) -> None:
        """Read the state back from ``st`` (after epochs run on it elsewhere)."""
        self._k = int(st.get('monitor.k'))
        if st.get('monitor.has_prev_fused'):
            self._prev_fused = st.get('monitor.prev_fused').copy()
        self._calib_elapsed = st.get('monitor.calib_elapsed')
        self._active = st.take('monitor.active', self._active)
        self._ring = st.take('monitor.stamp_ring', self._ring)
        self.health.import_state(st)
        self._motion.import_state(st)
        self._comp.import_state(st)
        self._guard.import_state(st)
        if self._sprt():
            ParitySPRT.import_state(st, self._state)
        if self._block_state is not None and not st.dims.calibrating:
            BlockMeanTest.import_state(st, self._block_state)
        if self._block_window is not None and not st.dims.calibrating:
            self._import_window(st)
        if self._slope is not None:
            self._slope.import_state(st)
        if st.dims.calibrating:
            self._kf.import_state(st)

    def record_calibration(self, parity: np.ndarray, rate: np.ndarray) -> None:
        """Keep rows of (p, w) of calibration epochs run elsewhere, for the noise estimate."""
        room = max(0, CALIBRATION_KEPT - len(self._calib_p))
        self._calib_p.extend(parity[:room])
        self._calib_w.extend(rate[:room])

    def end_calibration(self) -> None:
        """End the calibration now (its time was reached in epochs run elsewhere)."""
        self._finish_calibration()

    def decide(self, stamp: float) -> list[IsolationEvent]:
        """Return the decision on the statistics of the last detector epoch (run elsewhere)."""
        k, stamp = self._k - 1, float(stamp)
        stat = self._det.statistic(self._state)
        new = self._decide(self._det, self._state, stat, self._threshold, self._idx, k, stamp)
        bstate = self._block_state  # as update: the block test decides at a block's end
        if not new and bstate is not None and BlockMeanTest.ended(bstate, k) \
                and not self._guard.latched:
            new = self._decide_block(bstate, self._idx, k, stamp)
        return new

    # ------------------------------------------------------------- isolation
    def isolate(
        self, index: int, reason: str, stamp: float, onset: float | None = None
    ) -> IsolationEvent | None:
        """
        Isolate sensor ``index`` (original order) from outside; None if it is already isolated.

        E.g. "persisted" at start or "clock" (core.pipeline). ``onset`` defaults to ``stamp``.
        """
        index = int(index)
        if not 0 <= index < self.m:
            raise ValueError(f'index: {index} is not a sensor (0..{self.m - 1})')
        if not self._active[index]:
            return None
        llr = self._llr_of(index)
        return self._isolate([index], Reason(reason), float(stamp), [llr],
                             float(stamp if onset is None else onset))[0]

    def isolate_group(
        self, indices, reason: str, stamp: float, onset: float | None = None
    ) -> list[IsolationEvent]:
        """
        :meth:`isolate` for several sensors at once (one reconfiguration).

        Those still active, in the order given; [] if none is (core.pipeline: a device isolated by
        the other Monitor).
        """
        group = [int(i) for i in indices]
        if any(not 0 <= i < self.m for i in group):
            raise ValueError(f'indices: {group} are not all sensors (0..{self.m - 1})')
        group = [i for i in group if self._active[i]]
        if not group:
            return []
        llrs = [self._llr_of(i) for i in group]
        return self._isolate(
            group, Reason(reason), float(stamp), llrs, float(stamp if onset is None else onset)
        )

    def _llr_of(self, index: int) -> float:
        if self._state is None:
            return math.nan
        local = np.flatnonzero(self._idx == index)
        return float(self._det.statistic(self._state)[local[0]]) if local.size else math.nan

    def _isolate(self, indices: list[int], reason: Reason, stamp: float, llrs: list[float],
                 onset: float, test: str = '', threshold: float | None = None
                 ) -> list[IsolationEvent]:
        """
        Isolate ``indices``; the events state ``test``'s statistics ``llrs`` and its threshold.

        ``threshold`` None: the per-sample test's B and its source; given: the low-frequency
        test's B_b, computed for its share of the budget at calibration (exact, no bound).
        """
        if threshold is None:
            threshold, source = self._threshold, self._threshold_source
        else:
            source = EXACT
        self._end_noise_window(reconfigure=False)  # the set left runs on the noise in use
        self._active[indices] = False
        idx = np.flatnonzero(self._active).astype(np.intp)
        g = self._subset(idx)  # the capability after it, which the event states
        self._next_geom = (idx.tobytes(), g)
        if g is not None and self._mode is not Mode.CALIBRATING:
            own = self._reachable_noise.get(idx.tobytes())
            if own is None:
                own = self._subset_noise(self._noise_rows, idx, g)
            if own is not None:
                self._noise[idx] = own
            self._block_subset(idx, g)
        capability = Capability.NONE if g is None else g.capability
        events = [
            IsolationEvent(
                stamp=stamp,
                sensor_index=i,
                sensor_name=self.names[i],
                reason=reason,
                llr=llr,
                threshold=threshold,
                onset_stamp=onset,
                active_sensors=tuple(self.names[j] for j in idx),
                capability=capability,
                device=self.device_names[self.devices[i]],
                kind=self.config.kind,
                threshold_source=source,
                test=test,
            )
            for i, llr in zip(indices, llrs)
        ]
        try:
            if self.on_isolated is not None:
                self.on_isolated(events)
        finally:  # the new configuration even if the announcement raised
            self._configure(idx)
            self._block_after_isolation()
        return events

    def _block_after_isolation(self) -> None:
        """
        Measure the set left's block noise in flight before its low-frequency test runs again.

        The calibration's block means projected onto the set left (BlockMeanTest.subset) show
        only the motion the calibration had: an error two sensors share that the flight's later
        motion excites (a scale of one axis the calibration's rates did not reach), split
        between the pair while both were in the set, is one sensor's fault signature once the
        other is gone. So the test of the set left waits for a window of its own block means,
        as after a calibration at rest (core/block_test.py ``remeasure``); the per-sample test
        runs meanwhile. Nothing while calibrating, with the test off, or while it still waits
        for the motion after a calibration at rest (its window is the one that follows).
        """
        if self._mode is not Mode.CALIBRATING and self._block_state is not None:
            self.hold_block_for_motion()
            self.start_block_window()

    def _onset_stamp(self, k_onset: int, stamp: float) -> float:
        """Stamp of detector epoch ``k_onset`` (first epoch after the last zero)."""
        k_onset = max(int(k_onset), self._k0)
        if self._k - k_onset < STAMP_RING:
            return float(self._ring[k_onset % STAMP_RING])
        return stamp - (self._k - k_onset) * self._dt

    def _event(self, reason: Reason, stamp: float, llr: float, onset: float, test: str,
               threshold: float) -> IsolationEvent:
        """Return an event that isolates nothing: ``test``'s statistic ``llr`` vs its threshold."""
        source = self._threshold_source if test == SAMPLE_TEST else EXACT
        return IsolationEvent(
            stamp=stamp, sensor_index=-1, sensor_name='', reason=reason, llr=llr,
            threshold=threshold, onset_stamp=onset,
            active_sensors=tuple(self.names[i] for i in self._idx), capability=self._capability,
            kind=self.config.kind, threshold_source=source, test=test)

    # ----------------------------------------------------------------- epoch
    def update(self, stamp: float, rates: np.ndarray, invalid: np.ndarray | None = None,
               offsets: np.ndarray | None = None, variance: np.ndarray | None = None,
               testable: bool = True) -> EpochResult:
        """
        One sample-set.

        ``rates`` (m,) in sensor units (rad/s, m/s^2), NaN where missing or invalid; ``invalid``
        (m,) marks samples that came with a bad value (see module doc); ``offsets`` (m,) s, each
        sample's stamp minus ``stamp`` (unsynchronised devices): their error h_j .
        w_dot dt_j enters the test's variance; ``variance`` (m,) sensor units^2, each sample's own
        extra variance (the accelerometers' lever-arm compensation), into the test's variance the
        same way. ``testable`` False: the samples count as received for the sensors' health (no
        timeout, nothing invalid) but the epoch is not processed: statistics held, parity and fused
        value NaN (the accelerometers while no fused gyro rate exists).

        The steps, one method each (the compiled kernel has a function of the same name for
        each, docs/architecture.md): _health_step, _fused_rate, parity, _calibration_result
        while calibrating, else _monitoring_result: _compensate, _stamp_ring, _settle, _sprt_step,
        _guard_record, _track, _decide.
        """
        if self._pending is not None:
            self._poll_design()
        stamp = float(stamp)
        rates = np.asarray(rates, dtype=float)
        valid = np.isfinite(rates)
        all_valid = bool(valid.all())
        dt, events = self._health_step(stamp, valid, all_valid, invalid)
        self._just_calibrated = False
        if not testable:
            return self._held(stamp, valid, events)

        idx = self._idx
        if self._full:
            m_act, complete = rates, all_valid
        else:
            m_act = rates[idx]
            complete = all_valid or bool(valid[idx].all())
        mode = self._mode
        fused, cov = self._fused_rate(rates, valid, m_act, complete)
        base = {'stamp': stamp, 'mode': mode, 'fused_rate': fused, 'fused_covariance': cov,
                'threshold': self._threshold, 'present': valid}
        if mode is Mode.NO_FDI or self._V is None:
            z = self._zeros
            return EpochResult(
                processed=complete,
                parity=z,
                modified_parity=z,
                controlled_parity=z,
                llr=z,
                active=self._active.copy(),
                events=tuple(events),
                **base,
            )
        if not complete:
            llr = np.zeros(self.m)
            if mode is not Mode.CALIBRATING and self._state is not None:
                llr[idx] = self._det.statistic(self._state)
            n = self._nan_m
            return EpochResult(processed=False, parity=n, modified_parity=n, controlled_parity=n,
                               llr=llr, active=self._active.copy(), events=tuple(events), **base)

        p = self._V @ m_act  # parity
        if mode is Mode.CALIBRATING:
            return self._calibration_result(p, fused, dt, variance, events, base)
        return self._monitoring_result(stamp, p, fused, dt, offsets, variance, idx, events, base)

    def _monitoring_result(self, stamp: float, p: np.ndarray, fused: np.ndarray, dt: float,
                           offsets: np.ndarray | None, variance: np.ndarray | None,
                           idx: np.ndarray, events: list[IsolationEvent],
                           base: dict) -> EpochResult:
        """
        Run a complete monitoring epoch on the parity ``p``: compensate, test, track, decide.

        Its own method so update keeps the steps every epoch shares (health, fused rate, parity)
        and this one the steps after calibration, in the kernel's order.
        """
        ps, ps_test, s2, visible, ps_raw = self._compensate(p, fused, dt, offsets, variance)
        k = self._stamp_ring(stamp)
        # the guard sees the parity under one scale per epoch: a single fault stays in its
        # device's span, which unequal scales per component would tilt out of it
        scale = self._comp.scale_last if ps_test is not ps else None
        ps_test = self._settle(ps_test, k)
        pc, stat = self._sprt_step(ps_test, k)
        threshold = self._threshold
        bstate = self._block_state
        block_done = bstate is not None and self._block_step(bstate, ps_test, k, fused, scale)
        self._guard_record(k, ps, scale)
        self._track(ps, p, fused, stat, threshold, visible, variance, ps_raw)
        if self._block_phase != BLOCK_RUNS:
            trial = self._block_window_step(ps_test, k, fused, scale)
            if trial is not None:
                bstate, block_done = trial, True
        parity, mod, ctrl, llr = self._scatter(p, ps, pc, stat if not self._full else stat.copy())
        if self.config.isolate:
            new = self._decide(self._det, self._state, stat, threshold, idx, k, stamp)
            if not new and block_done and not self._guard.latched:
                new = self._decide_block(bstate, idx, k, stamp)
            events += new
        if self._noise_window is not None:
            self._noise_window_step(ps, fused)
        return EpochResult(
            processed=True,
            parity=parity,
            modified_parity=mod,
            controlled_parity=ctrl,
            llr=llr,
            active=self._active.copy(),
            events=tuple(events),
            motion_std=math.sqrt(s2),
            **base,
        )

    def _health_step(self, stamp: float, valid: np.ndarray, all_valid: bool,
                     invalid: np.ndarray | None) -> tuple[float, list[IsolationEvent]]:
        """SensorHealth.update, then the isolations it asks for; returns (dt, events)."""
        inv = None if invalid is None else np.asarray(invalid, dtype=bool)
        dt, failing = self.health.update(stamp, valid, all_valid, inv, self._active)
        events: list[IsolationEvent] = []
        for i, reason in failing:
            if self._active[i]:
                events += self._isolate([i], reason, stamp, [self._llr_of(i)], stamp)
        return dt, events

    def _fused_rate(self, rates: np.ndarray, valid: np.ndarray, m_act: np.ndarray,
                    complete: bool) -> tuple[np.ndarray, np.ndarray]:
        """
        Fused rate (15) w = H+ m over the active sensors and its covariance.

        With the error budget the covariance is H+ diag(noise^2 + budget(w)) H+^T; an epoch
        an active sensor misses falls back to the active sensors present (_fused_fallback).
        """
        if complete and self._pinv is not None:
            fused = self._pinv @ m_act
            cov = self._cov
            if self._budget:
                cov = fused_covariance(self._pinv, self._noise2_act + self._budget_terms(fused))
            return fused, cov
        return self._fused_fallback(rates, valid & self._active)

    def _largest_own_variance(self, variance: np.ndarray) -> float:
        """Return the largest of the active sensors' own variances (the KF's isotropic extra R)."""
        return float((variance if self._full else variance[self._idx]).max())

    def _calibration_result(self, p: np.ndarray, fused: np.ndarray, dt: float,
                            variance: np.ndarray | None, events: list[IsolationEvent],
                            base: dict) -> EpochResult:
        """Run a complete calibration epoch (_calibration_epoch); its result has no test, llr 0."""
        extra = 0.0 if variance is None else self._largest_own_variance(variance)
        ps = self._calibration_epoch(p, fused, dt, extra)
        parity, mod = self._scatter(p, ps)
        base['threshold'] = self._threshold
        return EpochResult(
            processed=True,
            parity=parity,
            modified_parity=mod,
            controlled_parity=mod,
            llr=self._zeros,
            active=self._active.copy(),
            events=tuple(events),
            calibrated=self._just_calibrated,
            motion_std=math.sqrt(self._motion.s2),
            **base,
        )

    def _compensate(
        self, p: np.ndarray, fused: np.ndarray, dt: float, offsets: np.ndarray | None,
        variance: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray, float, bool, np.ndarray | None]:
        """
        Compensate the parity; returns (p_s, p_s for the test, s^2, visible, p_s before lag).

        "modified" (21): p_s = p - X w - b (+ the lag term), the motion variance s^2, the skew of
        unsynchronised stamps and each sample's own variance, and the test scale
        (Compensator.scale); "none": p; "compensated" (20): the innovation of the still-running
        KF. ``visible``: the rate shows the X a calibration at rest left unlearned.
        """
        cfg = self.config
        comp = cfg.compensation
        if comp == 'none':
            return p, p, 0.0, False, None
        if comp != 'modified':  # "compensated" (20): innovation of the still-running filter
            kf = self._kf
            ps = p - kf.X @ fused - kf.b
            kf.step(p, fused)
            return ps, ps, 0.0, False, None
        s2 = 0.0
        ps = ps_raw = self._comp.modified(p, fused)
        # an epoch whose rate shows the X still unlearned (the KF steps on it in _track)
        visible = self._comp.visible(fused)
        lag = self._lag
        if lag is not None:
            lag.regressor(fused, dt)
            ps = ps + lag.correction()
        if self._slope is not None:
            self._slope.update(fused, dt, self._comp.moved)
        if cfg.motion_model:
            # there the residual is X's unlearned part, which W already carries: not a
            # motion model to learn
            s2 = self._motion.update(
                ps, fused, dt, fault_free=False,
                learn=not (self._guard.latched or visible)
            )
        skew = self._skew_variance(fused, dt, offsets, variance)
        per = getattr(self._motion, 'components', None)  # per component (motion_average_time)
        ps_test = (
            ps * self._comp.scale(fused, s2 if per is None else per, skew)
            if (cfg.calibration_covariance or cfg.motion_model or skew is not None)
            else ps
        )
        return ps, ps_test, s2, visible, ps_raw

    def _skew_variance(self, fused: np.ndarray, dt: float, offsets: np.ndarray | None,
                       variance: np.ndarray | None) -> np.ndarray | None:
        """
        Sum the test's extra variance per active sensor (None: none); keep w for the next epoch.

        Unsynchronised stamps: (h_j . w_dot dt_j)^2, w_dot the fused rate differenced over the
        epoch; each sample's own variance (accelerometers: lever arm); the lag term's.
        """
        idx = self._idx
        skew = None
        prev, self._prev_fused = self._prev_fused, fused
        if offsets is not None and prev is not None and dt > 0:
            off = offsets if self._full else offsets[idx]
            skew = (self._axes_act @ ((fused - prev) / dt) * off) ** 2
        if variance is not None:
            own = variance if self._full else variance[idx]
            skew = own if skew is None else skew + own
        if self._lag is not None:
            own = self._lag.variance()
            skew = own if skew is None else skew + own
        if self._noise_excess is not None:
            own = self._noise_excess
            skew = own if skew is None else skew + own
        return skew

    def _stamp_ring(self, stamp: float) -> int:
        """Put the epoch's stamp into the onset ring; returns the epoch's k."""
        k = self._k
        self._ring[k % STAMP_RING] = stamp
        self._k = k + 1
        return k

    def _settle(self, ps_test: np.ndarray, k: int) -> np.ndarray:
        """Sensitivity (k + 1) / n_s for the first n_s epochs after calibration (settle_time)."""
        if k < self._settle_n:
            return ps_test * ((k + 1) / self._settle_n)
        return ps_test

    def _sprt_step(self, ps_test: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Step the detector (control, bounded increment); returns (controlled, statistic)."""
        det, state = self._det, self._state
        pc = det.step(state, ps_test, k)
        return pc, det.statistic(state)

    def _guard_record(self, k: int, ps: np.ndarray, scale: np.ndarray | None) -> None:
        """CascadeGuard.record: the parity under one scale per epoch (the scales' mean)."""
        s_bar = 1.0 if scale is None else float(scale.mean())
        self._guard.record(k, ps * s_bar, s_bar)

    def _track(self, ps: np.ndarray, p: np.ndarray, fused: np.ndarray, stat: np.ndarray,
               threshold: float, visible: bool, variance: np.ndarray | None,
               ps_raw: np.ndarray | None) -> None:
        """
        Run Compensator.learn ("modified"): X and b follow while no fault rises.

        Learning while the guard is not latched and no per-sample statistic is over LEARN_GATE
        B; the lag term learns under the same gate. Not gated by the low-frequency test's
        statistics: its reference, alpha_j / 2 block sigmas, is of the order of the lag beta
        tau_t the tracking leaves on a healthy bias drift of slope beta, and a gate at
        LEARN_GATE B_b (one block's largest step) would freeze b at that lag, so the drift
        then grows the block mean by beta each second until S reaches B_b. Ungated, a bias
        found within seconds loses t / tau_t of itself to the tracking meanwhile (3 % in 2 s).
        """
        if self.config.compensation != 'modified':
            return
        learn = (not self._guard.latched) and float(stat.max()) < LEARN_GATE * threshold
        if self._comp.learning:
            extra = 0.0
            if visible and variance is not None:
                extra = self._largest_own_variance(variance)
            if visible:
                extra += self._lag_weight()
            self._comp.learn(ps, learn, p, fused, extra, float(stat.max()) / threshold,
                             None if self._slope is None else self._slope.regressor,
                             stat / threshold if self.config.learn_rise else None,
                             self._guard.latched)
        else:
            self._comp.learn(ps, learn)
        if self._lag is not None and learn:
            self._lag.learn(ps_raw, ps)

    def _lag_weight(self) -> float:
        """
        Return the learning KF's extra R for this epoch, (2 T / dt) (b_a |w_dot|)^2 (rad/s)^2.

        T = learn_lag_time, b_a = motion_budget[1] (s), w_dot the LS rate's change over the
        epoch (the motion variance's; 0 without the motion model). Why: unsynchronised clocks
        and filters put tau_j h_j . w_dot into the parity, which the KF's model lacks; at a
        take-off w_dot and w are correlated over the seconds X is learned in (the rate's ramp
        is w / t in w_dot), so the KF took the lag for X, at 10-30x its own std, and the test
        then alarmed on a healthy IMU. An error correlated over T teaches as much as one sample
        per 2 T, hence its variance times 2 T / dt: the KF needs longer motion, over which the
        lag averages out.
        """
        t = self.config.learn_lag_time
        if t <= 0:
            return 0.0
        acc = self._motion.acc
        b = self.config.motion_budget[1]
        return 2.0 * t / self._dt * b * b * float(acc @ acc)

    def _held(self, stamp: float, valid: np.ndarray, events: list[IsolationEvent]) -> EpochResult:
        """
        Return an epoch not processed (``testable`` False).

        Statistics held, nothing NaN-free to publish; the next processed epoch does not difference
        against the last one.
        """
        llr = np.zeros(self.m)
        if self._mode not in (Mode.CALIBRATING, Mode.NO_FDI) and self._state is not None:
            llr[self._idx] = self._det.statistic(self._state)
        self._prev_fused = None
        self._motion.forget_rate()
        if self._lag is not None:
            self._lag.forget_rate()
        if self._slope is not None:
            self._slope.forget()
        n = self._nan_m
        return EpochResult(
            stamp=stamp,
            mode=self._mode,
            processed=False,
            fused_rate=self._nan3,
            fused_covariance=self._nan33,
            parity=n,
            modified_parity=n,
            controlled_parity=n,
            llr=llr,
            threshold=self._threshold,
            active=self._active.copy(),
            present=valid,
            events=tuple(events),
        )

    def _decide(self, det, state, stat: np.ndarray, threshold: float, idx: np.ndarray, k: int,
                stamp: float, test: str = SAMPLE_TEST) -> list[IsolationEvent]:
        """
        Alarm -> isolation, "detected_not_isolable" or "inconsistent" (core/decision.py).

        ``det`` is the per-sample test (``test`` SAMPLE_TEST) or the low-frequency one
        (BLOCK_TEST): the events carry the statistic and threshold of the test that decided.
        """
        guard = self._guard
        if guard.latched:
            np.minimum(stat, threshold, out=stat)  # held at B until it clears
            guard.release(stat, threshold)
            return []
        alarm, which = det.alarm(state)
        if not alarm:
            return []
        j = int(which)
        if j >= 0:
            onset_k = int(det.onset(state)[j]) + 1
            i = int(idx[j])
            why = guard.check(j, stat, threshold, onset_k, k, stamp, int(self.devices[i]),
                              self._local_devices)
            if why:
                guard.latched = True
                self.inconsistent_reason = why
                ev = self._event(Reason.INCONSISTENT, stamp, float(stat[j]),
                                 self._onset_stamp(onset_k, stamp), test, threshold)
                np.minimum(stat, threshold, out=stat)
                return [ev]
            onset = self._onset_stamp(onset_k, stamp)
            if self.config.isolation_scope == 'device':
                group = [int(c) for c in idx[self._local_devices == self.devices[i]]]
                group.sort(key=lambda c: c != i)  # the alarmed channel first
            else:
                group = [i]
            if test == SAMPLE_TEST:
                llrs = [self._llr_of(c) for c in group]
            else:
                local = {int(c): n for n, c in enumerate(idx)}
                llrs = [float(stat[local[c]]) for c in group]
            guard.isolated(stamp, int(self.devices[i]))
            return self._isolate(group, Reason.SPRT, stamp, llrs, onset, test,
                                 None if test == SAMPLE_TEST else threshold)
        if self._fault_detected:
            det.clear(state, np.True_)
            return []
        jm = int(np.argmax(stat))
        onset = self._onset_stamp(int(det.onset(state)[jm]) + 1, stamp)
        ev = self._event(Reason.DETECTED_NOT_ISOLABLE, stamp, float(stat[jm]), onset, test,
                         threshold)
        self._fault_detected = True
        det.clear(state, np.True_)
        return [ev]

    def _block_step(self, bstate, ps_test: np.ndarray, k: int, fused: np.ndarray,
                    scale: np.ndarray | None, window: bool = False):
        """
        Step the low-frequency test, with the compensator's model covariance W where kept.

        The scale given is the one ps_test carries: the test scale times the settle ramp.
        ``window``: only the block mean (BlockMeanTest.block_mean, the re-measure window's).
        """
        run = self._block.block_mean if window else self._block.step
        model = self._block_model()
        if model is None:
            return run(bstate, ps_test, k)
        if k < self._settle_n:
            ramp = (k + 1) / self._settle_n
            scale = np.full(ps_test.size, ramp) if scale is None else scale * ramp
        return run(bstate, ps_test, k, fused, scale, model)

    def _block_model(self) -> np.ndarray | None:
        """Return the W (ma, 4, 4) the block mean is scaled by ("modified" with it), else None."""
        comp = self._comp
        model = getattr(comp, 'W', None) if comp.calibration_covariance else None
        return model if self.config.compensation == 'modified' else None

    def _decide_block(self, bstate, idx: np.ndarray, k: int,
                      stamp: float) -> list[IsolationEvent]:
        """Decide on the low-frequency test's alarm, on the per-sample test's decision path."""
        block = self._block
        new = self._decide(block, bstate, bstate.llr, block.threshold, idx, k, stamp, BLOCK_TEST)
        if any(e.reason is Reason.INCONSISTENT for e in new):
            block.clear(bstate, True)  # its evidence starts again (the guard latched)
        return new

    def _scatter(self, *local: np.ndarray) -> list[np.ndarray]:
        """
        Active-set vectors -> (m,) arrays in sensor order, 0 for inactive sensors.

        No two results share memory (the caller passes no array the detector keeps).
        """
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
        if self._budget:
            var = self._noise2[sub] + sensor_error_variance(
                self.geometry0.axes[sub], fused, *self.config.error_std
            )
            cov = fused_covariance(pinv, var)
        return fused, cov
