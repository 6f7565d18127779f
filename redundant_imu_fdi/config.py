"""The node's parameters as one validated, frozen dataclass (no ROS import).

``FdiConfig`` holds the parameter table of docs/architecture.md, one field per
parameter. Per-sensor parameters marked 1|m accept one value for all sensors or one per
sensor and are stored expanded, as tuples of length m. The node, ``replay --params``
and the tests build it with :meth:`FdiConfig.from_mapping` or :meth:`FdiConfig.from_yaml`.

Decisions where the table is silent:

- m is set by ``sensor_names`` if given, else by ``sensor_axes``, else 6; missing
  names default to ``gyro_1..m``, missing topics to ``/gyros/<name>``; ``sensor_axes`` defaults to the dodecahedron only when m = 6 (otherwise it is
  required).
- ``sensor_axes`` is ``double[3m]`` (row by row) as ROS parameters require; a nested
  m x 3 list is accepted by from_mapping (Python callers), not in a parameter file
  (rcl refuses nested lists, so from_yaml does too).
- Integers are accepted for doubles; booleans are never accepted as numbers.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .core.geometry import DODECAHEDRON_AXES, Geometry, GeometryError
from .core.kalman import KalmanConfig
from .core.methods import METHODS, DetectorParams
from .core.threshold import MAX_TARGET_ARL, MIN_ALPHA

SENSOR_TYPES = ("imu", "vector3_stamped", "float64")
SENSOR_FIELDS = ("x", "y", "z")
COMPENSATIONS = ("modified", "none", "compensated")
THRESHOLD_METHODS = ("arl", "eq7")
INPUT_QOS = ("sensor_data", "reliable")
DEG_H = math.pi / 180.0 / 3600.0  # 1 deg/h in rad/s
#: design_fault_ratio's upper bound (also threshold --a1-ratio's): a larger design fault
#: only detects faults far beyond any gyro error the test is for.
MAX_DESIGN_FAULT_RATIO = 100.0


def _kalman_defaults() -> dict[str, float]:
    """kf_* defaults from core.kalman.KalmanConfig (the filter owns its model)."""
    k = KalmanConfig()
    return {"kf_tau": k.tau, "kf_x_std": k.x_std, "kf_bias_std": k.bias_std, "kf_bias_walk": k.bias_walk}


_KF = _kalman_defaults()


class ConfigError(ValueError):
    """A bad parameter; the message starts with the parameter's name."""

    def __init__(self, parameter: str, reason: str):
        super().__init__(f"{parameter}: {reason}")
        self.parameter = parameter
        self.reason = reason


def _default_names(m: int) -> tuple[str, ...]:
    return tuple(f"gyro_{i + 1}" for i in range(m))


@dataclass(frozen=True)
class FdiConfig:
    """Validated parameters (SI units). Build with :meth:`from_mapping`; the constructor
    validates too, so a hand-built instance is checked the same way."""

    sensor_names: tuple[str, ...] = _default_names(6)
    sensor_topics: tuple[str, ...] = tuple(f"/gyros/gyro_{i + 1}" for i in range(6))
    sensor_types: tuple[str, ...] = ("imu",) * 6
    sensor_fields: tuple[str, ...] = ("x",) * 6
    sensor_axes: tuple[tuple[float, float, float], ...] = tuple(
        tuple(float(v) for v in row) for row in DODECAHEDRON_AXES
    )
    noise_std: tuple[float, ...] = (0.0,) * 6  # 0 = estimate from data during calibration
    quantization: tuple[float, ...] = (0.0,) * 6  # rad/s per LSB, 0 = unknown
    sample_rate: float = 50.0
    body_frame_id: str = "base_link"
    autostart: bool = True
    method: str = "advanced"
    compensation: str = "modified"
    calibration_time: float = 30.0  # 10 s leaves X and b confounded on smooth motion
    design_fault_ratio: float = 6.0
    false_alarm_mtbf: float = 9.4608e7
    threshold: float = 0.0
    threshold_method: str = "arl"
    warn_fraction: float = 0.5
    sensor_timeout: float = 0.5
    max_consecutive_invalid: int = 25
    saturation_limit: float = 0.0
    sync_tolerance: float = 0.5
    sync_wait: float = 0.1
    time_jump_threshold: float = 1.0
    health_decimation: int = 1
    diagnostics_period: float = 1.0
    stale_timeout: float = 1.0
    event_log: str = "~/.ros/redundant_imu_fdi/events.jsonl"
    persist_isolations: bool = False
    calibration_file: str = "~/.ros/redundant_imu_fdi/calibration.yaml"  # "" = off
    calibration_max_age: float = 2.592e6  # s (30 days) of wall clock; 0 = never stale
    input_qos: str = "sensor_data"
    tracking_time: float = 60.0  # s; 0 = X, b frozen after calibration (the paper)
    motion_model: bool = True
    device_names: tuple[str, ...] = ()
    isolation_scope: str = "device"
    cascade_window: float = 1.0
    misalignment_std: float = 5e-4
    scale_factor_std: float = 5e-6
    bias_std: float = 4.8481e-6
    # Priors wide enough for consumer MEMS (mounting off by degrees, 1-3 % scale, biases of
    # a few deg/s); data make them irrelevant within seconds of motion. The Markov model
    # (17) drifts x by about x_std sqrt(2 t / tau): with the wider prior tau must be longer
    # for the same "constant" (1e9 s let X wander by 1.2e-5 in 30 s: 15 % of sensitivity
    # at 10 deg/s on tactical gyros).
    kf_tau: float = 1e12
    kf_x_std: float = 0.05
    kf_bias_std: float = 0.1
    kf_bias_walk: float = _KF["kf_bias_walk"]
    px4_rate_threshold: float = 0.1222
    px4_angle_threshold: float = 0.2618
    glt_persistence: int = 3
    # -- accelerometers (issue 10): the other half of each IMU; () = gyros only. Per
    # channel (n = len(accel_names)); accel_axes / accel_positions stored like sensor_axes.
    accel_names: tuple[str, ...] = ()
    accel_topics: tuple[str, ...] = ()
    accel_types: tuple[str, ...] = ()  # imu (linear_acceleration) | vector3_stamped
    accel_fields: tuple[str, ...] = ()
    accel_axes: tuple[tuple[float, float, float], ...] = ()  # body-frame unit axes
    accel_positions: tuple[tuple[float, float, float], ...] = ()  # m, body frame
    accel_noise_std: tuple[float, ...] = ()  # m/s^2 per sample, 0 = estimate from data
    accel_quantization: tuple[float, ...] = ()  # m/s^2 per LSB, 0 = unknown
    accel_saturation_limit: float = 0.0  # m/s^2, |value| >= limit is saturated; 0 = off

    # ------------------------------------------------------------------ build
    @classmethod
    def defaults(cls) -> "FdiConfig":
        return cls()

    @classmethod
    def paper(cls, **changes: Any) -> "FdiConfig":
        """The paper's set-up as explicit parameters (its figures and the Monte Carlo keep
        them): tactical gyros of 1 deg/h configured, X and b frozen after calibration, no
        motion model, the Table 1-sized priors of core.kalman.KalmanConfig."""
        d = {"noise_std": [DEG_H], "tracking_time": 0.0, "motion_model": False,
             "kf_tau": _KF["kf_tau"], "kf_x_std": _KF["kf_x_std"], "kf_bias_std": _KF["kf_bias_std"]}
        d.update(changes)
        return cls.from_mapping(d)

    @classmethod
    def from_mapping(cls, d: Mapping[str, Any]) -> "FdiConfig":
        """From parameter name -> value (ROS 2 YAML style); unknown names are refused."""
        if not isinstance(d, Mapping):
            raise ConfigError("parameters", f"expected a mapping, got {type(d).__name__}")
        unknown = sorted(set(d) - set(_SPEC))
        if unknown:
            raise unknown_parameters_error(unknown)
        m, axes = _sensor_count(d)
        n = len(_as_list("accel_names", d["accel_names"])) if d.get("accel_names") is not None else 0
        out: dict[str, Any] = {}
        for name, kind in _SPEC.items():
            if name not in d:
                continue
            v = d[name]
            if kind in _ACCEL_KINDS and (v is None or (isinstance(v, (list, tuple)) and not v)):
                continue  # [] is how the node declares these (their default): not given, defaults apply
            if name == "sensor_axes":
                out[name] = axes
            elif kind in _ACCEL_KINDS:
                out[name] = _per_accel(name, v, n, kind)
            elif kind == "per_sensor_str":
                out[name] = _per_sensor(name, v, m, str)
            elif kind == "per_sensor_float":
                out[name] = _per_sensor(name, v, m, float)
            elif kind == "str_list" and v is None:  # an empty string array as ROS gives it
                out[name] = ()
            elif kind == "str_list":
                out[name] = tuple(_scalar(f"{name}[{i}]", x, str) for i, x in enumerate(_as_list(name, v)))
            else:
                out[name] = _scalar(name, v, kind)
        if "sensor_names" not in out:
            out["sensor_names"] = _default_names(m)
        if "sensor_topics" not in out:
            out["sensor_topics"] = tuple(f"/gyros/{n}" for n in out["sensor_names"])
        if axes is not None:
            out["sensor_axes"] = axes
        elif m != 6:
            raise ConfigError("sensor_axes", f"required for {m} sensors (the default is the 6-gyro dodecahedron)")
        for name in ("sensor_types", "sensor_fields", "noise_std", "quantization"):
            if name not in out:
                out[name] = (getattr(cls, name)[0],) * m
        out.update(_accel_defaults(out, n))
        return cls(**out)

    @classmethod
    def from_yaml(cls, path: str | Path, node_name: str = "redundant_imu_fdi") -> "FdiConfig":
        """From a ROS 2 parameter file: ``/**``, ``node_name`` or ``/node_name`` ->
        ``ros__parameters``. Node-specific keys override ``/**`` (as ROS 2 does). Values
        are read as rcl reads them (param_yaml: ``1e-6`` is a double), so the file means
        to the replay what it means to the node."""
        from . import param_yaml

        p = str(path)
        try:
            with open(p, encoding="utf-8") as f:
                doc = param_yaml.load(f)
        except (OSError, param_yaml.ParamFileError) as e:
            raise ConfigError(p, " ".join(f"cannot read parameter file: {e}".split())) from e
        if not isinstance(doc, dict):
            raise ConfigError(p, "not a ROS 2 parameter file (top level is not a mapping)")
        params: dict[str, Any] = {}
        found = False
        for key in ("/**", node_name, "/" + node_name.lstrip("/")):
            if key not in doc:
                continue
            sect = doc[key]
            if not isinstance(sect, dict) or not isinstance(sect.get("ros__parameters"), dict):
                raise ConfigError(p, f"key {key!r} has no 'ros__parameters' mapping")
            try:
                params.update(param_yaml.flatten(sect["ros__parameters"]))
            except param_yaml.ParamFileError as e:
                raise ConfigError(e.parameter, e.reason) from None
            found = True
        if not found:
            raise ConfigError(p, f"no '/**' or '{node_name}' key with ros__parameters")
        return cls.from_mapping(params)

    # --------------------------------------------------------------- validate
    def __post_init__(self) -> None:
        m = len(self.sensor_names)
        if m < 4:
            raise ConfigError("sensor_names", f"{m} sensors given, at least 4 are needed for FDI")
        for name in ("sensor_topics", "sensor_types", "sensor_fields", "sensor_axes", "noise_std",
                     "quantization"):
            n = len(getattr(self, name))
            if n != m:
                raise ConfigError(name, f"{n} entries for {m} sensors (sensor_names)")
        for name in ("sensor_names", "sensor_topics"):
            if any(not v for v in getattr(self, name)):
                raise ConfigError(name, "empty entry")
        dup = sorted({v for v in self.sensor_names if self.sensor_names.count(v) > 1})
        if dup:
            raise ConfigError("sensor_names", f"duplicate entries {dup}")
        # Several channels may share a topic (two 3-axis IMUs as six gyros), each with its
        # own field; the same (topic, field) twice would feed one signal to two sensors.
        channels = list(zip(self.sensor_topics, self.sensor_fields))
        dup = sorted({f"{t}[{f}]" for t, f in channels if channels.count((t, f)) > 1})
        if dup:
            raise ConfigError("sensor_topics", f"the same topic and field for two sensors: {dup}")
        shared = {}
        for t, kind in zip(self.sensor_topics, self.sensor_types):
            if shared.setdefault(t, kind) != kind:
                raise ConfigError("sensor_types", f"topic {t} given two message types")
        for name, allowed in (("sensor_types", SENSOR_TYPES), ("sensor_fields", SENSOR_FIELDS)):
            bad = [v for v in getattr(self, name) if v not in allowed]
            if bad:
                raise ConfigError(name, f"unknown value {bad[0]!r}; expected one of {', '.join(allowed)}")
        for name, allowed in (
            ("method", METHODS),
            ("compensation", COMPENSATIONS),
            ("threshold_method", THRESHOLD_METHODS),
            ("input_qos", INPUT_QOS),
        ):
            if getattr(self, name) not in allowed:
                raise ConfigError(
                    name, f"unknown value {getattr(self, name)!r}; expected one of {', '.join(allowed)}"
                )
        try:
            geometry = Geometry.from_axes(self.sensor_axes, name="sensor_axes")
        except GeometryError as e:
            msg = str(e)
            raise ConfigError("sensor_axes", msg.split(": ", 1)[1] if msg.startswith("sensor_axes: ") else msg)
        sig = np.asarray(self.noise_std, float)
        if not np.all(np.isfinite(sig)) or np.any(sig < 0):
            raise ConfigError("noise_std", f"must be finite and >= 0 rad/s (0 = estimate), got {list(self.noise_std)}")
        q = np.asarray(self.quantization, float)
        if not np.all(np.isfinite(q)) or np.any(q < 0):
            raise ConfigError("quantization", f"must be finite and >= 0 rad/s per LSB, got {list(self.quantization)}")
        if self.isolation_scope not in ("device", "channel"):
            raise ConfigError("isolation_scope", f"unknown value {self.isolation_scope!r}; expected one of device, channel")
        n_dev = len(dict.fromkeys(self.sensor_topics + self.accel_topics))
        if self.device_names and len(self.device_names) != n_dev:
            raise ConfigError("device_names", f"{len(self.device_names)} names for {n_dev} devices "
                              "(topics of gyros then accelerometers, in order of first appearance)")
        if self.device_names and len(set(self.device_names)) != len(self.device_names):
            raise ConfigError("device_names", "duplicate entries")
        sig = np.where(sig > 0, sig, 1.0) if np.all(sig == 0) else np.where(sig > 0, sig, sig[sig > 0].min())
        positive = ("sample_rate", "false_alarm_mtbf", "sensor_timeout", "time_jump_threshold",
                    "diagnostics_period", "stale_timeout", "kf_tau", "kf_x_std", "kf_bias_std",
                    "px4_rate_threshold", "px4_angle_threshold", "design_fault_ratio")
        non_negative = ("calibration_time", "threshold", "saturation_limit", "sync_wait", "kf_bias_walk",
                        "misalignment_std", "scale_factor_std", "bias_std", "tracking_time",
                        "cascade_window", "calibration_max_age")
        for name in positive + non_negative:
            v = getattr(self, name)
            if not math.isfinite(v) or v < 0 or (v == 0 and name in positive):
                raise ConfigError(name, f"must be finite and {'> 0' if name in positive else '>= 0'}, got {v}")
        if np.any(np.asarray(self.noise_std) == 0) and self.calibration_time <= 0:
            raise ConfigError("noise_std", "0 (estimate from data) needs calibration_time > 0")
        for name in ("max_consecutive_invalid", "health_decimation", "glt_persistence"):
            if getattr(self, name) < 1:
                raise ConfigError(name, f"must be >= 1, got {getattr(self, name)}")
        self._check_ranges()
        self._check_accel()
        if not 0.0 < self.warn_fraction < 1.0:
            raise ConfigError("warn_fraction", f"must be in (0, 1), got {self.warn_fraction}")
        if not 0.0 < self.sync_tolerance < 1.0:
            raise ConfigError("sync_tolerance", f"must be in (0, 1) (fraction of the period), got {self.sync_tolerance}")
        # a1 = F V_kk (parity mean of a bias F on sensor k), sigma_p,k = sqrt((V R V)_kk)
        a1 = self.design_fault_ratio * sig * np.diag(geometry.projector)
        alpha = float(np.min(a1 / geometry.parity_std(sig)))
        if alpha <= MIN_ALPHA:
            raise ConfigError(
                "design_fault_ratio",
                f"too small: a1/sigma_p = {alpha:.3f} <= {MIN_ALPHA:.3f}, the CUSUM would drift up "
                "with no fault (E|p| > a1/2)",
            )

    def _check_ranges(self) -> None:
        """Ranges a vehicle user accepts (issue 11). Outside them the node misbehaves
        (sync_wait 1e9 stalled the fused rate at the first dropout, diagnostics_period
        1e-6 published 2,200 arrays/s); each refusal names the parameter, range and why."""
        period = 1.0 / self.sample_rate

        def within(name: str, lo: float, hi: float, unit: str, why: str) -> None:
            v = getattr(self, name)
            if not lo <= v <= hi:
                raise ConfigError(name, f"must be in [{lo:.4g}, {hi:.4g}]{unit}, got {v:.4g}: {why}")

        within("sample_rate", 1.0, 10_000.0, " Hz", "the rates of vehicle gyros")
        within("sensor_timeout", 2.0 * period, 10.0, " s",
               "below two periods a gyro times out on ordinary jitter; above 10 s a dead gyro "
               "stays counted active")
        within("sync_wait", 0.0, min(1.0, self.sensor_timeout), " s",
               "every dropout holds the fused rate back by sync_wait; at most 1 s and at most "
               "sensor_timeout")
        within("time_jump_threshold", max(2.0 * period, self.sync_wait), 60.0, " s",
               "below sync_wait (or two periods) a late sample resets the assembly; above 60 s a "
               "real jump back goes unseen and every later sample is refused as out of order")
        within("stale_timeout", 0.1, 60.0, " s", "node-clock silence before a gyro shows STALE")
        within("diagnostics_period", 0.05, 60.0, " s",
               "/diagnostics is read at about 1 Hz; faster floods the topic, slower hides changes")
        within("health_decimation", 1, max(1, int(60.0 * self.sample_rate)), "",
               "at least one ~/health per minute")
        within("calibration_time", 0.0, 3600.0, " s", "no decision is taken while calibrating")
        within("design_fault_ratio", 0.0, MAX_DESIGN_FAULT_RATIO, "",
               "a larger design fault only detects faults far beyond any gyro error")
        within("false_alarm_mtbf", 1.0, MAX_TARGET_ARL / (self.m * self.sample_rate), " s",
               f"the threshold design resolves run lengths (m x mtbf x sample_rate) up to "
               f"{MAX_TARGET_ARL:.0e} samples")

    def _check_accel(self) -> None:
        """The accelerometer parameters (issue 10), each refusal naming its parameter. With
        accelerometers: at least 4 channels (as for the gyros), names unique across gyros
        and accelerometers, one entry per channel, unit axes (1e-3) of rank 3, finite
        positions; a topic carries one message type, and a topic with
        ``linear_acceleration`` is an Imu (a Vector3Stamped holds one vector: a gyro's or
        an accelerometer's, not both)."""
        n = len(self.accel_names)
        if any(not v for v in self.accel_names):
            raise ConfigError("accel_names", "empty entry")
        if 0 < n < 4:
            raise ConfigError("accel_names", f"{n} accelerometers given, at least 4 are needed for FDI (or none)")
        both = self.sensor_names + self.accel_names
        dup = sorted({v for v in self.accel_names if both.count(v) > 1})
        if dup:
            raise ConfigError("accel_names", f"duplicate entries (across gyros and accelerometers) {dup}")
        for name in ("accel_topics", "accel_types", "accel_fields", "accel_axes", "accel_positions",
                     "accel_noise_std", "accel_quantization"):
            k = len(getattr(self, name))
            if k == 0 and n and name in ("accel_axes", "accel_positions"):
                raise ConfigError(name, f"required with {n} accelerometers (accel_names): double[3n], "
                                  + ("body-frame unit axes" if name == "accel_axes" else "m, body frame"))
            if k != n:
                raise ConfigError(name, f"{k} entries for {n} accelerometers (accel_names)")
        if any(not v for v in self.accel_topics):
            raise ConfigError("accel_topics", "empty entry")
        for name, allowed in (("accel_types", ACCEL_TYPES), ("accel_fields", SENSOR_FIELDS)):
            bad = [v for v in getattr(self, name) if v not in allowed]
            if bad:
                raise ConfigError(name, f"unknown value {bad[0]!r}; expected one of {', '.join(allowed)}")
        channels = list(zip(self.accel_topics, self.accel_fields))
        dup = sorted({f"{t}[{f}]" for t, f in channels if channels.count((t, f)) > 1})
        if dup:
            raise ConfigError("accel_topics", f"the same topic and field for two accelerometers: {dup}")
        kinds = dict(zip(self.sensor_topics, self.sensor_types))
        for t, kind in zip(self.accel_topics, self.accel_types):
            other = kinds.setdefault(t, kind)
            if other != kind:
                raise ConfigError("accel_types", f"topic {t} given two message types ({other}, {kind})")
        shared = [t for t, kind in zip(self.accel_topics, self.accel_types)
                  if kind == "vector3_stamped" and t in self.sensor_topics]
        if shared:  # its one vector is the gyro's rate: the topic has no linear_acceleration
            raise ConfigError("accel_topics", f"{shared[0]} is a gyro's Vector3Stamped topic: it has no "
                              "linear_acceleration (an accelerometer shares an Imu topic, or has its own)")
        if n:
            try:
                Geometry.from_axes(self.accel_axes, name="accel_axes")
            except GeometryError as e:
                msg = str(e)
                raise ConfigError("accel_axes", msg.split(": ", 1)[1] if msg.startswith("accel_axes: ") else msg)
        if any(len(row) != 3 for row in self.accel_positions):
            raise ConfigError("accel_positions", "each position must have 3 components (x, y, z in m)")
        pos = np.asarray(self.accel_positions, float).reshape(n, 3)
        if not np.all(np.isfinite(pos)) or np.any(np.abs(pos) > MAX_LEVER_ARM):
            raise ConfigError("accel_positions", f"must be finite and within {MAX_LEVER_ARM:g} m of the body "
                              f"origin, got {pos.ravel().tolist()}")
        for name, unit in (("accel_noise_std", "m/s^2 (0 = estimate)"), ("accel_quantization", "m/s^2 per LSB")):
            v = np.asarray(getattr(self, name), float)
            if not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ConfigError(name, f"must be finite and >= 0 {unit}, got {list(getattr(self, name))}")
        v = self.accel_saturation_limit
        if not math.isfinite(v) or v < 0:
            raise ConfigError("accel_saturation_limit", f"must be finite and >= 0 m/s^2 (0 = off), got {v}")
        if n and np.any(np.asarray(self.accel_noise_std) == 0) and self.calibration_time <= 0:
            raise ConfigError("accel_noise_std", "0 (estimate from data) needs calibration_time > 0")
        if n:  # the design fault as for the gyros (see __post_init__)
            sig = np.asarray(self.accel_noise_std, float)
            sig = np.where(sig > 0, sig, 1.0) if np.all(sig == 0) else np.where(sig > 0, sig, sig[sig > 0].min())
            g = self.accel_geometry()
            alpha = float(np.min(self.design_fault_ratio * sig * np.diag(g.projector) / g.parity_std(sig)))
            if alpha <= MIN_ALPHA:
                raise ConfigError("design_fault_ratio", f"too small for the accelerometers: a1/sigma_p = "
                                  f"{alpha:.3f} <= {MIN_ALPHA:.3f}")
        if n and self.false_alarm_mtbf > MAX_TARGET_ARL / (n * self.sample_rate):
            raise ConfigError("false_alarm_mtbf", f"must be at most {MAX_TARGET_ARL / (n * self.sample_rate):.4g} s "
                              f"with {n} accelerometers (n x mtbf x sample_rate <= {MAX_TARGET_ARL:.0e})")

    # ---------------------------------------------------------------- derived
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
        """Device index per gyro (channels sharing a topic are one IMU, in order of first
        appearance over the gyro then the accelerometer topics) and the device names
        (``device_names``, else the topics), all devices."""
        order = list(dict.fromkeys(self.sensor_topics + self.accel_topics))
        index = tuple(order.index(t) for t in self.sensor_topics)
        names = tuple(self.device_names) if self.device_names else tuple(order)
        return index, names

    def kalman_config(self) -> KalmanConfig:
        return KalmanConfig(
            tau=self.kf_tau, x_std=self.kf_x_std, bias_std=self.kf_bias_std, bias_walk=self.kf_bias_walk
        )

    def detector_params(self) -> DetectorParams:
        """The DetectorParams that core.methods.make_detector takes."""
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

    def monitor_config(self, **overrides: Any):
        """The core.monitor.MonitorConfig for these parameters (overrides for studies)."""
        from .core.monitor import MonitorConfig

        kw: dict[str, Any] = dict(
            names=self.sensor_names,
            noise_std=self.noise_std_array(),
            sample_rate=self.sample_rate,
            calibration_time=self.calibration_time,
            compensation=self.compensation,
            detector=self.detector_params(),
            kalman=self.kalman_config(),
            sensor_timeout=self.sensor_timeout,
            error_std=(self.misalignment_std, self.scale_factor_std, self.bias_std),
            max_consecutive_invalid=self.max_consecutive_invalid,
            quantization=np.asarray(self.quantization, float),
            tracking_time=self.tracking_time,
            motion_model=self.motion_model,
            devices=self.devices()[0],
            device_names=self.devices()[1][: max(self.devices()[0]) + 1],
            isolation_scope=self.isolation_scope,
            cascade_window=self.cascade_window,
        )
        kw.update(overrides)
        return MonitorConfig(**kw)

    # accelerometers (issue 10)
    @property
    def n_accel(self) -> int:
        return len(self.accel_names)

    def accel_geometry(self) -> Geometry:
        return Geometry.from_axes(self.accel_axes, name="accel_axes")

    def accel_positions_array(self) -> np.ndarray:
        """(n, 3) m, body frame."""
        return np.asarray(self.accel_positions, float).reshape(self.n_accel, 3)

    def accel_devices(self) -> tuple[int, ...]:
        """Device index per accelerometer, in the numbering of :meth:`devices` (an
        accelerometer on a gyro's topic is that gyro's device)."""
        order = list(dict.fromkeys(self.sensor_topics + self.accel_topics))
        return tuple(order.index(t) for t in self.accel_topics)

    def accel_monitor_config(self, **overrides: Any):
        """The MonitorConfig of the accelerometers' Monitor (None without them): the gyros'
        settings with the accelerometers' channels, noise, quantization and the
        specific-force constants of ACCEL_* (priors, stand-in noise, PX4 thresholds)."""
        if not self.n_accel:
            return None
        from .core.monitor import MonitorConfig

        index = self.accel_devices()
        det = dataclasses.replace(self.detector_params(), px4_rate_threshold=ACCEL_PX4_THRESHOLDS[0],
                                  px4_angle_threshold=ACCEL_PX4_THRESHOLDS[1])
        kw: dict[str, Any] = dict(
            names=self.accel_names,
            noise_std=np.asarray(self.accel_noise_std, float),
            sample_rate=self.sample_rate,
            calibration_time=self.calibration_time,
            compensation=self.compensation,
            detector=det,
            kalman=KalmanConfig(tau=self.kf_tau, x_std=ACCEL_KF_X_STD, bias_std=ACCEL_KF_BIAS_STD,
                                bias_walk=0.0),
            sensor_timeout=self.sensor_timeout,
            error_std=(self.misalignment_std, self.scale_factor_std, ACCEL_BIAS_STD),
            max_consecutive_invalid=self.max_consecutive_invalid,
            quantization=np.asarray(self.accel_quantization, float),
            tracking_time=self.tracking_time,
            motion_model=self.motion_model,
            devices=index,
            device_names=self.devices()[1][: max(index) + 1],
            isolation_scope=self.isolation_scope,
            cascade_window=self.cascade_window,
            noise_unknown=ACCEL_NOISE_UNKNOWN,
            motion_budget=ACCEL_MOTION_BUDGET,
            motion_reference_time=self.tracking_time if self.tracking_time > 0 else ACCEL_REFERENCE_TIME,
            kind="accel",
        )
        kw.update(overrides)
        return MonitorConfig(**kw)

    def to_ros_parameters(self) -> dict[str, Any]:
        """name -> value with ROS 2 parameter types (lists for arrays, sensor_axes as
        double[3m])."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in ("sensor_axes", "accel_axes", "accel_positions"):
                v = [float(x) for row in v for x in row]
            elif isinstance(v, tuple):
                v = list(v)
            out[f.name] = v
        return out

    def replace(self, **changes: Any) -> "FdiConfig":
        """A copy with some parameters changed (ROS-style values, validated)."""
        d = self.to_ros_parameters()
        d.update(changes)
        return FdiConfig.from_mapping(d)


# kind of each parameter as it comes from YAML / ROS
_SPEC: dict[str, Any] = {}
for _f in fields(FdiConfig):
    if _f.name == "sensor_axes":
        _SPEC[_f.name] = "axes"
    elif _f.name in ("sensor_types", "sensor_fields"):
        _SPEC[_f.name] = "per_sensor_str"
    elif _f.name in ("noise_std", "quantization"):
        _SPEC[_f.name] = "per_sensor_float"
    elif _f.name in ("sensor_names", "sensor_topics", "device_names", "accel_names"):
        _SPEC[_f.name] = "str_list"
    elif _f.name in ("accel_topics", "accel_types", "accel_fields"):
        _SPEC[_f.name] = "per_accel_str"
    elif _f.name in ("accel_noise_std", "accel_quantization"):
        _SPEC[_f.name] = "per_accel_float"
    elif _f.name in ("accel_axes", "accel_positions"):
        _SPEC[_f.name] = "accel_rows"
    else:
        _SPEC[_f.name] = {"float": float, "int": int, "bool": bool, "str": str}[_f.type]


# -- accelerometers (issue 10) ---------------------------------------------------------
ACCEL_TYPES = ("imu", "vector3_stamped")
_ACCEL_KINDS = ("per_accel_str", "per_accel_float", "accel_rows")
#: m/s^2, prior std of an accelerometer's bias in the KF (consumer MEMS zero-g offsets are
#: up to 80-150 mg; the gyros' kf_bias_std is in rad/s); its random walk is 0
ACCEL_KF_BIAS_STD = 1.5
#: prior std of the accelerometers' V H*_m entries (misalignment, scale): see
#: docs/architecture.md (a wide prior lets slow bias drift at rest, against the tilt
#: jitter of a "still" pose, teach X values that explode in the next turn)
ACCEL_KF_X_STD = 0.005
#: m/s^2, the accelerometers' bias in the fused specific force's error budget (1 mg)
ACCEL_BIAS_STD = 0.0098
#: m/s^2, stand-in noise before the first estimate (fused covariance only)
ACCEL_NOISE_UNKNOWN = 0.05
#: PX4's accelerometer thresholds for method px4 (EKF2_SEL_IMU_ACC m/s^2, EKF2_SEL_IMU_VEL m/s)
ACCEL_PX4_THRESHOLDS = (1.0, 0.5)
#: the motion-aware variance's budget for specific force: relative error, s of |f_dot|
ACCEL_MOTION_BUDGET = (0.1, 2e-3)
#: s: without tracking (tracking_time 0), the slow mean of the specific force that the
#: variance model's features depart from (with tracking: tracking_time)
ACCEL_REFERENCE_TIME = 60.0
#: m: an accelerometer further than this from the body origin is a unit mistake (mm?)
MAX_LEVER_ARM = 100.0


def _per_accel(name: str, v: Any, n: int, kind: str) -> tuple:
    """An accelerometer parameter from YAML / ROS: strings or doubles 1|n, rows double[3n]."""
    if kind == "per_accel_str" and name == "accel_topics":
        if v is None:
            return ()
        return tuple(_scalar(f"{name}[{i}]", x, str) for i, x in enumerate(_as_list(name, v)))
    if kind == "accel_rows":
        raw = [] if v is None else _as_list(name, v)
        if raw and all(isinstance(r, (list, tuple, np.ndarray)) for r in raw):
            if any(len(r) != 3 for r in raw):
                raise ConfigError(name, "each row must have 3 components")
            raw = [x for r in raw for x in r]
        flat = [_scalar(name, x, float) for x in raw]
        if len(flat) != 3 * n:
            raise ConfigError(name, f"{len(flat)} values for {n} accelerometers: expected {3 * n} (double[3n])")
        return tuple(tuple(flat[i: i + 3]) for i in range(0, len(flat), 3))
    vals = [] if v is None else (_as_list(name, v) if isinstance(v, (list, tuple, np.ndarray)) else [v])
    vals = [_scalar(name, x, str if kind == "per_accel_str" else float) for x in vals]
    if len(vals) == 1:
        vals = vals * n
    if len(vals) != n:
        raise ConfigError(name, f"{len(vals)} entries: expected 1 or {n} (one per accelerometer)")
    return tuple(vals)


def _accel_defaults(out: dict[str, Any], n: int) -> dict[str, Any]:
    """Missing accelerometer parameters: topics /accels/<name> (as the gyros' /gyros/<name>),
    imu, x, noise 0 (estimate), quantization 0; axes and positions have no default
    (FdiConfig._check_accel requires them)."""
    names = out.get("accel_names", ())
    d: dict[str, Any] = {}
    if "accel_topics" not in out:
        d["accel_topics"] = tuple(f"/accels/{a}" for a in names)
    for name, value in (("accel_types", "imu"), ("accel_fields", "x"), ("accel_noise_std", 0.0),
                        ("accel_quantization", 0.0)):
        if name not in out:
            d[name] = (value,) * n
    return d


def unknown_parameters_error(unknown) -> ConfigError:
    """Names that are no parameter (typos such as ``sampel_rate``): refused, not ignored,
    since a misspelt parameter would silently keep its default; the nearest name is given."""
    import difflib

    names = sorted(str(n) for n in unknown)
    hints = []
    for n in names:
        close = difflib.get_close_matches(n, list(_SPEC), n=1)
        hints.append(f"{n} (did you mean {close[0]}?)" if close else n)
    return ConfigError(names[0], f"unknown parameter(s): {', '.join(hints)}")


def _scalar(name: str, v: Any, kind: type) -> Any:
    if kind is bool:
        if isinstance(v, bool):
            return v
        raise ConfigError(name, f"expected a bool, got {v!r}")
    if kind is str:
        if isinstance(v, str):
            return v
        hint = " (a bare y, n, yes, no, on or off is a bool to ROS: quote it)" if isinstance(v, bool) else ""
        raise ConfigError(name, f"expected a string, got {v!r}{hint}")
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ConfigError(name, f"expected a {'double' if kind is float else 'integer'}, got {v!r}")
    if kind is int:
        if isinstance(v, (float, np.floating)) and not float(v).is_integer():
            raise ConfigError(name, f"expected an integer, got {v!r}")
        return int(v)
    return float(v)


def _as_list(name: str, v: Any) -> list:
    if isinstance(v, (list, tuple, np.ndarray)):
        return list(v)
    raise ConfigError(name, f"expected a list, got {v!r}")


def _per_sensor(name: str, v: Any, m: int, kind: type) -> tuple:
    """1|m values -> m values."""
    vals = _as_list(name, v) if isinstance(v, (list, tuple, np.ndarray)) else [v]
    vals = [_scalar(name, x, kind) for x in vals]
    if len(vals) == 1:
        vals = vals * m
    if len(vals) != m:
        raise ConfigError(name, f"{len(vals)} entries: expected 1 or {m} (one per sensor)")
    return tuple(vals)


def _sensor_count(d: Mapping[str, Any]) -> tuple[int, tuple | None]:
    """m from sensor_names, else sensor_axes, else 6; axes parsed."""
    axes = None
    if "sensor_axes" in d:
        raw = _as_list("sensor_axes", d["sensor_axes"])
        if raw and all(isinstance(r, (list, tuple, np.ndarray)) for r in raw):
            rows = [_as_list("sensor_axes", r) for r in raw]
            if any(len(r) != 3 for r in rows):
                raise ConfigError("sensor_axes", "each row must have 3 components")
            flat = [x for r in rows for x in r]
        else:
            flat = raw
        flat = [_scalar("sensor_axes", x, float) for x in flat]
        if len(flat) % 3 or not flat:
            raise ConfigError("sensor_axes", f"{len(flat)} values: expected 3 per sensor (double[3m])")
        axes = tuple(tuple(flat[i : i + 3]) for i in range(0, len(flat), 3))
    if "sensor_names" in d:
        return len(_as_list("sensor_names", d["sensor_names"])), axes
    if axes is not None:
        return len(axes), axes
    return 6, None
