"""
The node's parameters as one validated, frozen dataclass (no ROS import).

``FdiConfig`` has one field per entry of params_spec.SPEC (the one parameter table):
its fields, defaults and per-parameter checks (type, range, choices) come from there;
the checks that involve several parameters are code here, each naming the parameter.
Per-sensor parameters marked 1|m accept one value for all sensors or one per sensor
and are stored expanded, as tuples of length m. The node, ``replay --params`` and the
tests build it with :meth:`FdiConfig.from_mapping` or :meth:`FdiConfig.from_yaml`;
:meth:`FdiConfig.pipeline_config` gives the core its own configs (core/ never imports
this module).

Decisions where the table is silent:

- m is set by ``sensor_names`` if given, else by ``sensor_axes``, else 6; missing
  names default to ``gyro_1..m``, missing topics to ``/gyros/<name>``; ``sensor_axes``
  defaults to the dodecahedron only when m = 6 (otherwise it is required).
- ``sensor_axes`` is ``double[3m]`` (row by row) as ROS parameters require; a nested
  m x 3 list is accepted by from_mapping (Python callers), not in a parameter file
  (rcl refuses nested lists, so from_yaml does too).
- Integers are accepted for doubles; booleans are never accepted as numbers.
- ``block_time`` under two sample periods is valid and turns the gyros' low-frequency test
  off, said by :meth:`FdiConfig.notices` (the node logs it at configure): ROS passes every
  declared parameter, so the default cannot be told from the same value given, and the
  default must not refuse a valid ``sample_rate``. ``accel_block_time`` (default 0) under
  two periods is refused.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import difflib
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from .core.geometry import Geometry, GeometryError
from .core.kalman import KalmanConfig
from .core.methods import DetectorParams
from .core.monitor import MonitorConfig
from .core.pipeline import PipelineConfig
from .core.threshold import MAX_TARGET_ARL, MIN_ALPHA
from .core.threshold import THRESHOLD_METHODS  # noqa: F401 - re-exported
from .interface import NODE_NAME
from .params_spec import ACCEL_TYPES, MAX_LEVER_ARM  # noqa: F401 - re-exported
from .params_spec import COMPENSATIONS, INPUT_QOS, SENSOR_FIELDS, SENSOR_TYPES  # noqa: F401
from .params_spec import ConfigError, COUNTERS, MAX_DESIGN_FAULT_RATIO, PARAMS, SPEC  # noqa: F401
from .units import DEG_H


def _kalman_defaults() -> dict[str, float]:
    """Return the paper's kf_*: core.kalman.KalmanConfig's (the filter owns its model)."""
    k = KalmanConfig()
    return {'kf_tau': k.tau, 'kf_x_std': k.x_std, 'kf_bias_std': k.bias_std}


_KF = _kalman_defaults()

#: The value of a parameter left out that follows other parameters (a rule the spec
#: cannot say): from the fields built so far and the counts.
_DERIVED: dict[str, Callable[[dict[str, Any], dict[str, int]], Any]] = {
    'sensor_names': lambda out, counts: tuple(f'gyro_{i + 1}' for i in range(counts['m'])),
    'sensor_topics': lambda out, counts: tuple(f'/gyros/{n}' for n in out['sensor_names']),
    'accel_topics': lambda out, counts: tuple(f'/accels/{n}' for n in out['accel_names']),
}


def _spec_fields(cls: type) -> type:
    """Give ``cls`` one annotated field per spec entry, with its default, in spec order."""
    annotations = dict(cls.__dict__.get('__annotations__', {}))
    for p in PARAMS:
        annotations[p.name] = p.annotation
        setattr(cls, p.name, p.field_default())
    cls.__annotations__ = annotations
    return cls


@dataclass(frozen=True)
@_spec_fields
class FdiConfig:
    """
    Validated parameters (SI units), one field per params_spec entry.

    Build with :meth:`from_mapping`; the constructor validates too, so a hand-built
    instance is checked the same way.
    """

    # ------------------------------------------------------------------ build
    @classmethod
    def defaults(cls) -> 'FdiConfig':
        return cls()

    @classmethod
    def paper(cls, **changes: Any) -> 'FdiConfig':
        """
        Return the paper's set-up as explicit parameters.

        Its figures and the Monte Carlo keep them: tactical gyros of 1 deg/h configured,
        X and b frozen after calibration, no motion model, the per-sample test alone (no
        low-frequency test: the paper's method), the Table 1-sized priors of
        core.kalman.KalmanConfig.
        """
        d = {'noise_std': [DEG_H], 'tracking_time': 0.0, 'motion_model': False,
             'evidence_time': 0.0, 'settle_time': 0.0, 'block_time': 0.0, **_KF}
        d.update(changes)
        return cls.from_mapping(d)

    @classmethod
    def from_mapping(cls, d: Mapping[str, Any]) -> 'FdiConfig':
        """Build from parameter name -> value (ROS 2 YAML style); unknown names refused."""
        if not isinstance(d, Mapping):
            raise ConfigError('parameters', f'expected a mapping, got {type(d).__name__}')
        unknown = sorted(set(d) - set(SPEC))
        if unknown:
            raise unknown_parameters_error(unknown)
        given: dict[str, Any] = {}
        for name, v in d.items():
            p = SPEC[name]
            # None: an empty array as some ROS paths give it
            given[name] = p.accept([] if v is None and p.is_array else v)
        counts = _counts(given)
        _check_accel_names(given, counts)
        out: dict[str, Any] = {}
        for p in PARAMS:
            count = counts.get(p.per)
            if p.name in given:
                out[p.name] = p.to_field(given[p.name], count)
            elif p.name in _DERIVED:
                out[p.name] = _DERIVED[p.name](out, counts)
            elif p.per and not p.broadcast and count != p.default_count():
                raise ConfigError(p.name, f'required for {p.items(count)} (the default is '
                                          f'for {p.default_count()}: {p.shown or p.default})')
            else:
                out[p.name] = p.to_field(list(p.default) if p.is_array else p.default, count)
        return cls(**out)

    @classmethod
    def from_yaml(cls, path: str | Path, node_name: str = NODE_NAME) -> 'FdiConfig':
        """
        Build from a ROS 2 parameter file.

        ``/**``, ``node_name`` or ``/node_name`` -> ``ros__parameters``; node-specific
        keys override ``/**`` (as ROS 2 does). Values are read as rcl reads them
        (param_yaml: ``1e-6`` is a double), so the file means to the replay what it
        means to the node.
        """
        from . import param_yaml

        p = str(path)
        try:
            with open(p, encoding='utf-8') as f:
                doc = param_yaml.load(f)
        except (OSError, param_yaml.ParamFileError) as e:
            raise ConfigError(p, ' '.join(f'cannot read parameter file: {e}'.split())) from e
        if not isinstance(doc, dict):
            raise ConfigError(p, 'not a ROS 2 parameter file (top level is not a mapping)')
        params: dict[str, Any] = {}
        found = False
        for key in ('/**', node_name, '/' + node_name.lstrip('/')):
            if key not in doc:
                continue
            sect = doc[key]
            if not isinstance(sect, dict) or not isinstance(sect.get('ros__parameters'), dict):
                raise ConfigError(p, f"key {key!r} has no 'ros__parameters' mapping")
            try:
                params.update(param_yaml.flatten(sect['ros__parameters']))
            except param_yaml.ParamFileError as e:
                raise ConfigError(e.parameter, e.reason) from None
            found = True
        if not found:
            raise ConfigError(p, f"no '/**' or '{node_name}' key with ros__parameters")
        return cls.from_mapping(params)

    # --------------------------------------------------------------- validate
    def __post_init__(self) -> None:
        for p in PARAMS:  # type, range, choices: the spec's
            p.check(p.to_ros(getattr(self, p.name)))
        for p in PARAMS:  # sizes: one (or three) per counted item
            if not p.per:
                continue
            counter = COUNTERS[p.per]
            value, count = getattr(self, p.name), len(getattr(self, counter))
            if p.width == 3 and any(len(row) != 3 for row in value):
                raise ConfigError(p.name, 'each row must have 3 components')
            if len(value) != count:
                raise ConfigError(p.name, f'{len(value)} entries for {p.items(count)} '
                                          f'({counter})')
        m = len(self.sensor_names)
        if m < 4:
            raise ConfigError('sensor_names',
                              f'{m} sensors given, at least 4 are needed for FDI')
        for name in ('sensor_names', 'sensor_topics'):
            if any(not v for v in getattr(self, name)):
                raise ConfigError(name, 'empty entry')
        dup = sorted({v for v in self.sensor_names if self.sensor_names.count(v) > 1})
        if dup:
            raise ConfigError('sensor_names', f'duplicate entries {dup}')
        # Several channels may share a topic (two 3-axis IMUs as six gyros), each with its
        # own field; the same (topic, field) twice would feed one signal to two sensors.
        channels = list(zip(self.sensor_topics, self.sensor_fields))
        dup = sorted({f'{t}[{f}]' for t, f in channels if channels.count((t, f)) > 1})
        if dup:
            raise ConfigError('sensor_topics',
                              f'the same topic and field for two sensors: {dup}')
        shared = {}
        for t, kind in zip(self.sensor_topics, self.sensor_types):
            if shared.setdefault(t, kind) != kind:
                raise ConfigError('sensor_types', f'topic {t} given two message types')
        try:
            geometry = Geometry.from_axes(
                self.sensor_axes, name='sensor_axes', labels=self.sensor_names
            )
        except GeometryError as e:
            msg = str(e)
            if msg.startswith('sensor_axes: '):
                msg = msg.split(': ', 1)[1]
            raise ConfigError('sensor_axes', msg) from None
        n_dev = len(dict.fromkeys(self.sensor_topics + self.accel_topics))
        if self.device_names and len(self.device_names) != n_dev:
            raise ConfigError('device_names', f'{len(self.device_names)} names for {n_dev} '
                              'devices (topics of gyros then accelerometers, in order of first '
                              'appearance)')
        if self.device_names and len(set(self.device_names)) != len(self.device_names):
            raise ConfigError('device_names', 'duplicate entries')
        sig = np.asarray(self.noise_std, float)
        if np.any(sig == 0) and self.calibration_time <= 0:
            raise ConfigError('noise_std', '0 (estimate from data) needs calibration_time > 0')
        self._check_ranges()
        self._check_accel()
        # a1 = F V_kk (parity mean of a bias F on sensor k), sigma_p,k = sqrt((V R V)_kk)
        floor = 1.0 if np.all(sig == 0) else sig[sig > 0].min()
        sig = np.where(sig > 0, sig, floor)
        a1 = self.design_fault_ratio * sig * np.diag(geometry.projector)
        alpha = float(np.min(a1 / geometry.parity_std(sig)))
        if alpha <= MIN_ALPHA:
            raise ConfigError(
                'design_fault_ratio',
                f'too small: a1/sigma_p = {alpha:.3f} <= {MIN_ALPHA:.3f}, the CUSUM would '
                'drift up with no fault (E|p| > a1/2)',
            )

    def _check_ranges(self) -> None:
        """
        Check the ranges that depend on other parameters.

        The fixed ends are the spec's. Outside them the node misbehaves (sync_wait 1e9
        stalled the fused rate at the first dropout); each refusal names the parameter,
        the range in force and why.
        """
        period = 1.0 / self.sample_rate

        def within(name: str, lo: float, hi: float, why: str = '') -> None:
            v, p = getattr(self, name), SPEC[name]
            unit = f' {p.unit}' if p.unit and p.unit != '1' else ''
            if not lo <= v <= hi:
                raise ConfigError(name, f'must be in [{lo:.4g}, {hi:.4g}]{unit}, got {v:.4g}: '
                                        f'{why or p.note}')

        within('sensor_timeout', 2.0 * period, 10.0)
        within('sync_wait', 0.0, min(1.0, self.sensor_timeout))
        within('time_jump_threshold', max(2.0 * period, self.sync_wait), 60.0)
        within('health_decimation', 1, max(1, int(60.0 * self.sample_rate)),
               'at least one ~/health per minute')
        within('false_alarm_mtbf', 1.0, MAX_TARGET_ARL / (self.m * self.sample_rate),
               f'the threshold design resolves run lengths (m x mtbf x sample_rate) up to '
               f'{MAX_TARGET_ARL:.0e} samples')

    def _check_accel(self) -> None:
        """
        Check the accelerometer parameters, each refusal naming its parameter.

        The spec checks types, choices, ranges and the counts; here: none or at least 4
        channels, names unique across gyros and accelerometers, unit axes (1e-3) of rank
        3; a topic carries one message type, and a topic with ``linear_acceleration`` is
        an Imu (a gyro's Vector3Stamped holds its rate, not a specific force); with
        accelerometers, accel_block_time 0 or at least two periods.
        """
        n = len(self.accel_names)
        if 0 < n < 4:
            raise ConfigError('accel_names', f'{n} accelerometers given, at least 4 are needed '
                                             'for FDI (or none)')
        for name in ('accel_names', 'accel_topics'):
            if any(not v for v in getattr(self, name)):
                raise ConfigError(name, 'empty entry')
        both = self.sensor_names + self.accel_names
        dup = sorted({v for v in self.accel_names if both.count(v) > 1})
        if dup:
            raise ConfigError('accel_names',
                              f'duplicate entries (across gyros and accelerometers) {dup}')
        channels = list(zip(self.accel_topics, self.accel_fields))
        dup = sorted({f'{t}[{f}]' for t, f in channels if channels.count((t, f)) > 1})
        if dup:
            raise ConfigError('accel_topics',
                              f'the same topic and field for two accelerometers: {dup}')
        kinds = dict(zip(self.sensor_topics, self.sensor_types))
        for t, kind in zip(self.accel_topics, self.accel_types):
            other = kinds.setdefault(t, kind)
            if other != kind:
                raise ConfigError('accel_types',
                                  f'topic {t} given two message types ({other}, {kind})')
        shared = [t for t, kind in zip(self.accel_topics, self.accel_types)
                  if kind == 'vector3_stamped' and t in self.sensor_topics]
        if shared:  # its one vector is the gyro's rate: the topic has no linear_acceleration
            raise ConfigError('accel_topics', f"{shared[0]} is a gyro's Vector3Stamped topic: "
                                              'it has no linear_acceleration (an accelerometer '
                                              'shares an Imu topic, or has its own)')
        if not n:
            return
        try:
            g = Geometry.from_axes(self.accel_axes, name='accel_axes', labels=self.accel_names)
        except GeometryError as e:
            msg = str(e)
            if msg.startswith('accel_axes: '):
                msg = msg.split(': ', 1)[1]
            raise ConfigError('accel_axes', msg) from None
        _check_block('accel_block_time', self.accel_block_time, self.period)
        sig = np.asarray(self.accel_noise_std, float)
        if np.any(sig == 0) and self.calibration_time <= 0:
            raise ConfigError('accel_noise_std',
                              '0 (estimate from data) needs calibration_time > 0')
        sig = np.where(sig > 0, sig, 1.0 if np.all(sig == 0) else sig[sig > 0].min())
        a1 = self.design_fault_ratio * sig * np.diag(g.projector)
        alpha = float(np.min(a1 / g.parity_std(sig)))
        if alpha <= MIN_ALPHA:  # the design fault as for the gyros (see __post_init__)
            raise ConfigError('design_fault_ratio', 'too small for the accelerometers: '
                                                    f'a1/sigma_p = {alpha:.3f} <= {MIN_ALPHA:.3f}')
        if self.false_alarm_mtbf > MAX_TARGET_ARL / (n * self.sample_rate):
            raise ConfigError('false_alarm_mtbf',
                              f'must be at most {MAX_TARGET_ARL / (n * self.sample_rate):.4g} s '
                              f'with {n} accelerometers (n x mtbf x sample_rate <= '
                              f'{MAX_TARGET_ARL:.0e})')

    # ---------------------------------------------------------------- derived
    @property
    def block_time_in_force(self) -> float:
        """
        Return the gyros' block time the Monitor runs: 0 (off) under two sample periods.

        A block mean needs two samples; not a refusal (module docstring): the default and
        the same value given are alike, and a valid low ``sample_rate`` is not refused.
        """
        return 0.0 if self.block_time < 2.0 * self.period else self.block_time

    def notices(self) -> tuple[str, ...]:
        """Return the warnings of these parameters: what is valid but not done as given."""
        if 0.0 < self.block_time < 2.0 * self.period:
            return (f'block_time {self.block_time:.4g} s is under two periods at sample_rate '
                    f'{self.sample_rate:.4g} Hz ({2.0 * self.period:.4g} s): the low-frequency '
                    'test is off (a block mean needs two samples; set block_time 0 to say so, '
                    'or at least two periods to run it)',)
        return ()

    @property
    def m(self) -> int:
        return len(self.sensor_names)

    @property
    def period(self) -> float:
        return 1.0 / self.sample_rate

    def geometry(self) -> Geometry:
        return Geometry.from_axes(self.sensor_axes)

    def noise_std_array(self) -> np.ndarray:
        return np.asarray(self.noise_std, float)

    def devices(self) -> tuple[tuple[int, ...], tuple[str, ...]]:
        """
        Return the device index per sensor and the device names.

        Channels sharing a topic are one IMU, in order of first appearance over the gyro
        then the accelerometer topics; the names are ``device_names``, else the topics,
        all devices (an accelerometer on a gyro's topic is that gyro's device).
        """
        order = list(dict.fromkeys(self.sensor_topics + self.accel_topics))
        index = tuple(order.index(t) for t in self.sensor_topics)
        names = tuple(self.device_names) if self.device_names else tuple(order)
        return index, names

    def kalman_config(self) -> KalmanConfig:
        return KalmanConfig(tau=self.kf_tau, x_std=self.kf_x_std, bias_std=self.kf_bias_std,
                            bias_walk=self.kf_bias_walk, robust=self.kf_robust)

    def detector_params(self) -> DetectorParams:
        """Return the DetectorParams that core.methods.make_detector takes."""
        return DetectorParams(
            method=self.method,
            sample_rate=self.sample_rate,
            design_fault_ratio=self.design_fault_ratio,
            false_alarm_mtbf=self.false_alarm_mtbf,
            threshold=self.threshold if self.threshold > 0 else None,
            threshold_method=self.threshold_method,
            px4_rate_threshold=self.px4_rate_threshold,
            px4_angle_threshold=self.px4_angle_threshold,
            glt_persistence=self.glt_persistence,
        )

    def monitor_config(self, **overrides: Any) -> MonitorConfig:
        """Return the core.monitor.MonitorConfig of these parameters (overrides: studies)."""
        kw: dict[str, Any] = {
            'names': self.sensor_names,
            'noise_std': self.noise_std_array(),
            'sample_rate': self.sample_rate,
            'calibration_time': self.calibration_time,
            'compensation': self.compensation,
            'detector': self.detector_params(),
            'kalman': self.kalman_config(),
            'sensor_timeout': self.sensor_timeout,
            'error_std': (self.misalignment_std, self.scale_factor_std, self.bias_std),
            'max_consecutive_invalid': self.max_consecutive_invalid,
            'quantization': np.asarray(self.quantization, float),
            'tracking_time': self.tracking_time,
            'motion_model': self.motion_model,
            'devices': self.devices()[0],
            'device_names': self.devices()[1][: max(self.devices()[0]) + 1],
            'isolation_scope': self.isolation_scope,
            'cascade_window': self.cascade_window,
            'evidence_time': self.evidence_time,
            'settle_time': self.settle_time,
            'lag_model': self.lag_model,
            'block_time': self.block_time_in_force,
            'block_window_trial': self.block_window_trial,
            'motion_average_time': self.motion_average_time,
            'learn_lag_time': self.learn_lag_time,
            'learn_lag': self.learn_lag,
            'learn_rise': self.learn_rise,
            'remeasure_noise': self.remeasure_noise,
            'learn_model_error': self.learn_model_error,
        }
        kw.update(overrides)
        return MonitorConfig(**kw)

    # accelerometers
    @property
    def n_accel(self) -> int:
        return len(self.accel_names)

    def accel_geometry(self) -> Geometry:
        return Geometry.from_axes(self.accel_axes, name='accel_axes')

    def accel_positions_array(self) -> np.ndarray:
        """Return the (n, 3) positions, m, body frame."""
        return np.asarray(self.accel_positions, float).reshape(self.n_accel, 3)

    def accel_devices(self) -> tuple[int, ...]:
        """
        Return the device index per accelerometer, in the numbering of :meth:`devices`.

        An accelerometer on a gyro's topic is that gyro's device.
        """
        order = list(dict.fromkeys(self.sensor_topics + self.accel_topics))
        return tuple(order.index(t) for t in self.accel_topics)

    def accel_monitor_config(self, **overrides: Any) -> MonitorConfig | None:
        """
        Return the MonitorConfig of the accelerometers' Monitor (None without them).

        The gyros' settings with the accelerometers' channels, noise, quantization and
        their accel_* parameters (priors, error-budget bias, PX4 thresholds, the block
        test's accel_block_time, not the gyros' block_time) and the
        specific-force constants ACCEL_* (stand-in noise, motion budget).
        """
        if not self.n_accel:
            return None
        index = self.accel_devices()
        det = dataclasses.replace(self.detector_params(),
                                  px4_rate_threshold=self.accel_px4_rate_threshold,
                                  px4_angle_threshold=self.accel_px4_angle_threshold)
        kw: dict[str, Any] = {
            'names': self.accel_names,
            'noise_std': np.asarray(self.accel_noise_std, float),
            'sample_rate': self.sample_rate,
            'calibration_time': self.calibration_time,
            'compensation': self.compensation,
            'detector': det,
            'kalman': KalmanConfig(
                tau=self.kf_tau, x_std=self.accel_kf_x_std, bias_std=self.accel_kf_bias_std,
                bias_walk=0.0, robust=self.kf_robust
            ),
            'sensor_timeout': self.sensor_timeout,
            'error_std': (self.misalignment_std, self.scale_factor_std, self.accel_bias_std),
            'max_consecutive_invalid': self.max_consecutive_invalid,
            'quantization': np.asarray(self.accel_quantization, float),
            'tracking_time': self.tracking_time,
            'motion_model': self.motion_model,
            'devices': index,
            'device_names': self.devices()[1][: max(index) + 1],
            'isolation_scope': self.isolation_scope,
            'cascade_window': self.cascade_window,
            'evidence_time': self.evidence_time,
            'settle_time': self.settle_time,
            'block_time': self.accel_block_time,
            'block_window_trial': self.block_window_trial,
            'noise_unknown': ACCEL_NOISE_UNKNOWN,
            'motion_budget': ACCEL_MOTION_BUDGET,
            'motion_reference_time': (
                self.tracking_time if self.tracking_time > 0 else ACCEL_REFERENCE_TIME
            ),
            'kind': 'accel',
        }
        kw.update(overrides)
        return MonitorConfig(**kw)

    def to_ros_parameters(self) -> dict[str, Any]:
        """Return name -> value with ROS 2 types (lists, sensor_axes as double[3m])."""
        return {p.name: p.to_ros(getattr(self, p.name)) for p in PARAMS}

    def stamp_groups(self) -> list[tuple]:
        """
        Return one key per channel, equal for channels whose stamps come from one clock.

        Those are the channels of one stamped topic (gyros, then accelerometers: a
        topic's gyro and accelerometer channels share a clock); Float64 sensors are
        stamped on arrival, one by one.
        """
        topics = self.sensor_topics + self.accel_topics
        kinds = self.sensor_types + self.accel_types
        return [(t, k) if k != 'float64' else ('float64', i)
                for i, (t, k) in enumerate(zip(topics, kinds))]

    def pipeline_config(self, **monitor_overrides: Any) -> PipelineConfig:
        """Return the core's configs of these parameters (core.pipeline.FdiPipeline's)."""
        n = self.n_accel
        return PipelineConfig(
            geometry=self.geometry(), monitor=self.monitor_config(**monitor_overrides),
            sync_tolerance=self.sync_tolerance, sync_wait=self.sync_wait,
            time_jump_threshold=self.time_jump_threshold,
            saturation_limit=self.saturation_limit, stamp_groups=tuple(self.stamp_groups()),
            clock_isolation_time=0.5 * self.sensor_timeout,
            accel_geometry=self.accel_geometry() if n else None,
            accel_monitor=self.accel_monitor_config(),
            accel_positions=tuple(self.accel_positions),
            accel_saturation_limit=self.accel_saturation_limit)

    def replace(self, **changes: Any) -> 'FdiConfig':
        """Return a copy with some parameters changed (ROS-style values, validated)."""
        d = self.to_ros_parameters()
        d.update(changes)
        return FdiConfig.from_mapping(d)


# -- accelerometers ---------------------------------------------------------------------
# Their KF priors, error-budget bias and PX4 thresholds are parameters (params_spec: accel_*,
# the counterparts of the gyros' kf_x_std, kf_bias_std, bias_std, px4_*). The constants below
# are the counterparts of MonitorConfig constants that are not parameters for the gyros either.
#: m/s^2, stand-in noise before the first estimate (fused covariance only)
ACCEL_NOISE_UNKNOWN = 0.05
#: the motion-aware variance's budget for specific force: relative error, s of |f_dot|
ACCEL_MOTION_BUDGET = (0.1, 2e-3)
#: s: without tracking (tracking_time 0), the slow mean of the specific force that the
#: variance model's features depart from (with tracking: tracking_time)
ACCEL_REFERENCE_TIME = 60.0


def _counts(given: Mapping[str, Any]) -> dict[str, int]:
    """
    Return each count (m: the sensors).

    From its parameter (sensor_names) if given, else from a given three-per-item array
    (sensor_axes), else from its parameter's default.
    """
    counts = {}
    for symbol, counter in COUNTERS.items():
        rows = [p.name for p in PARAMS if p.per == symbol and p.width == 3 and p.name in given]
        if counter in given:
            counts[symbol] = len(given[counter])
        elif rows and counter in _DERIVED:  # names that follow the count (gyro_1..m)
            counts[symbol] = len(given[rows[0]]) // 3
        else:
            counts[symbol] = len(SPEC[counter].default)
    return counts


def _check_block(name: str, value: float, period: float) -> None:
    """Refuse a block time under two periods but 0 (off): a block mean needs two samples."""
    if 0.0 < value < 2.0 * period:
        raise ConfigError(name, f'must be 0 (off) or at least two periods ({2.0 * period:.4g} '
                                f's), got {value:.4g} s: a block mean needs two samples')


def _check_accel_names(given: Mapping[str, Any], counts: dict[str, int]) -> None:
    """
    Refuse accelerometer names before the sizes that follow from them.

    A set of 1-3 accelerometers, or a name a gyro has, is the fault of ``accel_names``,
    not of the arrays sized by it (the bad parameter is named).
    """
    names = tuple(given.get('accel_names') or ())
    if 0 < len(names) < 4:
        raise ConfigError('accel_names', f'{len(names)} accelerometers given, at least 4 are '
                                         'needed for FDI (or none)')
    gyros = (tuple(given['sensor_names']) if 'sensor_names' in given
             else _DERIVED['sensor_names']({}, counts))
    both = gyros + names
    dup = sorted({v for v in names if both.count(v) > 1})
    if dup:
        raise ConfigError('accel_names',
                          f'duplicate entries (across gyros and accelerometers) {dup}')


def unknown_parameters_error(unknown) -> ConfigError:
    """
    Refuse names that are no parameter (typos such as ``sampel_rate``), not ignore them.

    A misspelt parameter would silently keep its default; the nearest name is given.
    """
    names = sorted(str(n) for n in unknown)
    hints = []
    for n in names:
        close = difflib.get_close_matches(n, list(SPEC), n=1)
        hints.append(f'{n} (did you mean {close[0]}?)' if close else n)
    return ConfigError(names[0], f'unknown parameter(s): {", ".join(hints)}')
