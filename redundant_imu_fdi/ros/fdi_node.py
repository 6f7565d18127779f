"""The lifecycle node ``redundant_imu_fdi``: six gyro topics (and accelerometers) in, FDI outputs out.

A thin rclpy layer over ``core.pipeline.FdiPipeline`` (assembly + Monitor); nothing of the
algorithm is here. Topics (relative names resolve in the node's namespace):

- in: ``sensor_topics`` (Imu / Vector3Stamped / Float64 per ``sensor_types``) and
  ``accel_topics`` (Imu / Vector3Stamped per ``accel_types``), QoS per ``input_qos``;
- out: ``~/fused_imu`` (Imu), ``~/health`` (FdiHealth, every ``health_decimation``
  epochs), ``~/isolation_events`` (IsolationEvent; reliable, transient local, depth 1000),
  ``/diagnostics`` (DiagnosticArray every ``diagnostics_period`` and at once on a change),
  ``~/calibration`` (FdiCalibration; reliable, transient local, depth 1: the calibration
  in force, published at the first monitored epoch after each calibration or a load);
  with accelerometers ``~/accel_health`` and ``~/accel_calibration``, the same for them;
- services ``~/reset`` and ``~/calibrate`` (std_srvs/Trigger).

Decisions where the issue is silent:

- Subscriptions and timers exist only while active (deactivate = stop listening; the
  pipeline keeps its state, so activate resumes). Publishers are lifecycle publishers.
- A parameter given (file or ``-p``) that the node does not declare, e.g. a typo, and a
  sensor topic rcl would refuse, fail configure with the name (issue 11).
- Runtime parameter changes are validated as a whole with FdiConfig. LIVE_PARAMETERS are
  applied at once; every other parameter is structural: refused while active (reason
  given), accepted while unconfigured or inactive and applied at the next configure /
  activate (the pipeline is rebuilt: a rebuilt pipeline calibrates again).
- Every isolation event is appended to the event log (fsynced) before it is published; a
  failing log never holds back the event, and is loud: the set status goes ERROR with the
  reason, ``event_log_failures`` counts the lost records and ``persist_isolations`` reads
  broken, until a reset record is written (issue 11). The log is also probed at every
  /diagnostics (EventLog.problem), so an unwritable log shows before the next event.
- With persist_isolations the sensors logged since the last reset are isolated again at
  configure (reason "persisted", not logged a second time). The event is published with
  the first epoch and stamped with its stamp: data time, like every other event (at
  configure there is no data time yet; the node clock may be another time base).
- ~/reset re-admits all sensors, calibrates again and appends a reset record to the log,
  stamped with the newest accepted sample stamp (a held bad stamp never counts).
- Stored calibration (``calibration_file``, redundant_imu_fdi/calibration_file.py): read
  at configure (before persisted isolations are restored); when it matches, the node
  monitors from its first sample. A missing file is a first start (info); a corrupt,
  mismatching or stale one a WARN on the set status with the reason, until the fresh
  calibration is stored over it. Written at the end of every calibration (start,
  ~/reset, ~/calibrate) with every gyro active, from a thread (an fsync must not stall
  the input path); a failed write is a WARN too. ``~/calibrate`` calibrates again with
  the gyros active now and re-admits none (``~/reset`` re-admits all, then calibrates).
- A time jump is reported when the assembly resets (a majority of the gyros jumped),
  never for one gyro's bad stamps: those are that gyro's clock fault (core.assembly).
- An exception from the pipeline on one message is counted (``internal_errors`` in the
  diagnostics) and logged throttled; the node never dies of a bad message.
- Accelerometers (``accel_*``, issue 10): an accelerometer on a gyro's Imu topic is read
  from the same subscription (``linear_acceleration``), one on a topic of its own from
  its Imu or Vector3Stamped; each is channel m + j of the pipeline. Their events,
  diagnostics (a status per channel, the devices over both, an "accel set" status),
  ~/accel_health and ~/accel_calibration (FdiHealth / FdiCalibration of the
  accelerometers' Monitor, published with ~/health and ~/calibration; topics of their
  own rather than new fields: empty float64 arrays in every gyros-only message would
  make rclpy's serialized buffers longer than their CDR, which rosbags refuses to read)
  and ~/fused_imu linear_acceleration come from the accelerometers' Monitor; the event log and
  persist_isolations hold them by name (names are unique over both), ~/reset and
  ~/calibrate cover both, and the stored calibration holds both.
"""
from __future__ import annotations

import dataclasses
import math
import os
import sys
import threading
import time
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.serialization import deserialize_message
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from redundant_imu_fdi_msgs.msg import FdiCalibration, FdiHealth, IsolationEvent

from ..calibration_file import CalibrationStore
from ..config import ConfigError, FdiConfig, unknown_parameters_error
from . import conversions as conv
from .diagnostics import AccelDiagnostics, SensorState, SetState, accel_diagnostics, diagnostic_array, event_channel
from .diagnostics import hardware_ids
from .diagnostics import sensor_states as _sensor_states, set_state as _set_state
from .inputs import InputLoop, channel_groups, input_callback, input_qos
from .names import check_topics

NODE_NAME = "redundant_imu_fdi"

#: Parameters applied at once while active; all others are structural.
#: (threshold is structural: the Monitor designs B per geometry at each reconfiguration.)
LIVE_PARAMETERS = frozenset({
    "warn_fraction", "health_decimation", "diagnostics_period", "stale_timeout",
    "body_frame_id", "autostart",
})

DESCRIPTIONS: dict[str, str] = {
    "sensor_names": "one name per gyro; the order is the sensor index of every output array",
    "sensor_topics": "input topic per gyro",
    "sensor_types": "(1|m) imu, vector3_stamped or float64 (stamped on arrival: weakest)",
    "sensor_fields": "(1|m) component with the rate: x, y or z",
    "sensor_axes": "body-frame unit axes, row by row (double[3m]); default dodecahedron",
    "noise_std": "(1|m) white noise std per sample, rad/s (4.8481e-6 = 1 deg/h)",
    "sample_rate": "nominal sample rate, Hz",
    "body_frame_id": "frame_id of ~/fused_imu and ~/health (live)",
    "autostart": "configure and activate at start",
    "method": "detector: advanced, modified, glt, px4, nikiforov",
    "compensation": "parity fed to the detector: modified (eq. 21), none, compensated (eq. 20)",
    "calibration_time": "s of calibration after start and after ~/reset",
    "design_fault_ratio": "design bias fault F in units of noise_std",
    "false_alarm_mtbf": "target mean time between false alarms of the set, s",
    "threshold": "decision threshold B; 0 = designed from false_alarm_mtbf",
    "threshold_method": "threshold design: arl or eq7",
    "warn_fraction": "diagnostics WARN when llr > warn_fraction * threshold (live)",
    "sensor_timeout": "s of stamp time without a valid sample -> isolated (timeout)",
    "max_consecutive_invalid": "consecutive invalid samples -> isolated (invalid_data)",
    "saturation_limit": "rad/s; |rate| >= limit is rejected as saturated; 0 = off",
    "sync_tolerance": "stamp tolerance of a sample-set, fraction of the period",
    "sync_wait": "s of stamp time to wait for a late gyro before emitting a set; also the "
                 "sync window of clock faults (how far off the other gyros)",
    "time_jump_threshold": "s; most gyros this far back at once resets the assembly (no isolation)",
    "health_decimation": "publish ~/health every N epochs (live)",
    "diagnostics_period": "period of /diagnostics, s (live)",
    "stale_timeout": "s of node clock without messages -> diagnostics STALE (live)",
    "event_log": "JSON-lines event log path ('' = off)",
    "persist_isolations": "re-isolate the logged gyros at configure until ~/reset",
    "calibration_file": "stored calibration, written at each end of calibration and read at "
                        "configure ('' = off)",
    "calibration_max_age": "s of wall clock after which a stored calibration is stale (0 = never)",
    "input_qos": "sensor_data (best effort) or reliable",
    "kf_tau": "two-stage KF: correlation time of x, s (eq. 17)",
    "kf_x_std": "two-stage KF: prior std of misalignment / scale-factor entries",
    "kf_bias_std": "two-stage KF: prior bias std, rad/s",
    "kf_bias_walk": "two-stage KF: bias random walk, rad/s/sqrt(s) (eq. 18)",
    "px4_rate_threshold": "method px4: inconsistency rate threshold, rad/s",
    "px4_angle_threshold": "method px4: accumulated inconsistency threshold, rad",
    "glt_persistence": "method glt: consecutive alarms before isolating",
    "accel_names": "one name per accelerometer ([] = gyros only); accelerometer index of the accel_* outputs",
    "accel_topics": "input topic per accelerometer (a gyro's Imu topic: the same subscription)",
    "accel_types": "(1|n) imu (linear_acceleration) or vector3_stamped",
    "accel_fields": "(1|n) component with the specific force: x, y or z",
    "accel_axes": "body-frame unit axes of the accelerometers, row by row (double[3n]; required)",
    "accel_positions": "where each accelerometer sits, body frame, m (double[3n]; required)",
    "accel_noise_std": "(1|n) accelerometer white noise std per sample, m/s^2; 0 = estimate",
    "accel_quantization": "(1|n) accelerometer resolution, m/s^2 per LSB; 0 = unknown",
    "accel_saturation_limit": "m/s^2; |specific force| >= limit is rejected as saturated; 0 = off",
}

EVENTS_QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: ~/calibration: latched, the last one only
CALIBRATION_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: History depth of ~/fused_imu and ~/health.
OUTPUT_DEPTH = 100
#: Immediate /diagnostics on a WARN flip at most this often (s); isolations and mode
#: changes are always immediate.
WARN_REPUBLISH_MIN = 0.1


class FdiNode(LifecycleNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._defaults = FdiConfig.defaults().to_ros_parameters()
        for name, value in self._defaults.items():
            # dynamic typing: a YAML scalar for a (1|m) array, or an int for a double, is
            # then judged by FdiConfig, whose error names the parameter.
            self.declare_parameter(name, value, ParameterDescriptor(
                description=DESCRIPTIONS.get(name, ""), dynamic_typing=True))
        self.config: FdiConfig | None = None
        self.config_error: ConfigError | None = None
        self.lifecycle_state = "unconfigured"
        self._pipeline = None
        self._event_log = None
        # the input thread (InputLoop) and the executor's callbacks change the state
        # below under this lock
        self._lock = threading.Lock()
        self._inputs = InputLoop(self, self._lock)
        self._pending_events: list = []
        self._calibration: CalibrationStore | None = None
        self._calibration_pending = ""  # "calibrated" / "loaded": ~/calibration to publish
        self._rebuild = False
        self.add_on_set_parameters_callback(self._on_set_parameters)

    # ------------------------------------------------------------- lifecycle
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            unknown = self._unknown_overrides()
            if unknown:  # a typo in a parameter file would silently keep the default
                raise unknown_parameters_error(unknown)
            self.config = FdiConfig.from_mapping(self._parameter_mapping())
            check_topics(self.config, self.get_name(), self.get_namespace())
            self._build()
        except ConfigError as e:
            self.config_error = e
            self.get_logger().error(f"bad parameter {e}")
            self._teardown_build()
            return TransitionCallbackReturn.FAILURE
        except Exception as e:  # noqa: BLE001 - a failed configure must not kill the process
            self.config_error = ConfigError("parameters", f"{type(e).__name__}: {e}")
            self.get_logger().error(f"configure failed: {type(e).__name__}: {e}")
            self._teardown_build()
            return TransitionCallbackReturn.FAILURE
        self.lifecycle_state = "inactive"
        self.get_logger().info(
            f"configured: {self.config.m} gyros, {self.config.n_accel} accelerometers, method {self.config.method}, "
            f"threshold {self._pipeline.monitor.threshold:.4g}, {self.config.sample_rate:g} Hz")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self._rebuild:
            try:
                self._teardown_build()
                self.config = FdiConfig.from_mapping(self._parameter_mapping())
                self._build()
            except Exception as e:  # noqa: BLE001
                self.get_logger().error(f"activate: rebuild failed: {e}")
                return TransitionCallbackReturn.FAILURE
        ret = super().on_activate(state)  # activates the lifecycle publishers
        self._start_io()
        with self._lock:
            self.lifecycle_state = "active"
            self._publish_diagnostics()
        return ret

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_io()
        self.lifecycle_state = "inactive"
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._teardown_build()
        self.lifecycle_state = "unconfigured"
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_io()
        self._teardown_build()
        self.lifecycle_state = "finalized"
        return TransitionCallbackReturn.SUCCESS

    # ----------------------------------------------------------------- build
    def _unknown_overrides(self) -> list[str]:
        """Names given in a parameter file or by ``-p`` that the node does not declare
        (rclpy would ignore them: allow_undeclared_parameters is off)."""
        return sorted(set(self._parameter_overrides) - set(self._parameters))

    def _parameter_mapping(self) -> dict[str, Any]:
        return {n: conv.parameter_value(self.get_parameter(n).value) for n in self._defaults}

    def _build(self) -> None:
        """Pipeline, event log, publishers, service (configure)."""
        from ..core.event_log import EventLog, isolated_since_reset
        from ..core.pipeline import FdiPipeline

        cfg = self.config
        self._pipeline = FdiPipeline(cfg)
        # per channel: the gyros, then the accelerometers (FdiPipeline.push's index)
        m = cfg.m + cfg.n_accel
        self._rx = [0] * m
        self._last_stamp = [math.nan] * m
        self._isolation_reason = [""] * m
        self._epochs = 0
        self._internal_errors = 0
        self._last_mode = None
        self._warn_bytes = b""
        self._last_warn_publish = 0.0
        self._last_result = None
        self._bad_messages = 0
        self._ser_frame = None
        self._ser = None
        self._log_failures = 0  # records that did not reach the disk, in all
        self._log_unsaved = 0  # ... since the last reset record that did
        self._log_error = ""  # why the last of them failed
        self._log_problem = ""  # what EventLog.problem() said last
        path = os.path.expanduser(cfg.event_log) if cfg.event_log else ""
        try:
            self._event_log = EventLog(path) if path else None
        except OSError as e:
            raise ConfigError("event_log", f"cannot open {path!r}: {e}") from e
        self._pending_events = []
        self._calibration = CalibrationStore(cfg.calibration_file, cfg.sample_rate, cfg.calibration_max_age)
        loaded = self._calibration.load_into(self._pipeline)  # both Monitors (issue 10)
        if loaded.warning:
            self.get_logger().warning(loaded.message)
        elif loaded.status != "off":
            self.get_logger().info(loaded.message)
        self._calibration_pending = "loaded" if loaded.loaded else ""
        self._pipeline.on_calibrated = self._on_calibrated
        if cfg.persist_isolations and path and os.path.exists(path):
            stamp = math.nan  # the first epoch's stamp, at publication (_publish_persisted)
            for record in isolated_since_reset(path):
                name = record.get("sensor_name", "")
                # by name (unique over gyros and accelerometers): the log outlives a
                # reordering of sensor_names / accel_names
                accel = name in cfg.accel_names
                names = cfg.accel_names if accel else cfg.sensor_names
                monitor = self._pipeline.accel_monitor if accel else self._pipeline.monitor
                index = names.index(name) if name in names else -1
                if index < 0 or not monitor.active[index]:
                    continue
                ev = monitor.isolate(index, "persisted", stamp)
                self._isolation_reason[event_channel(ev, cfg.m)] = "persisted"
                self._pending_events.append(ev)
                self.get_logger().warning(
                    f"{name} kept isolated: logged in {path} since the last "
                    "reset (persist_isolations; call ~/reset to re-admit)")
        # depth 100: the input thread can emit several epochs in one burst, and a reliable
        # subscriber must not lose any of them to a short history
        self._fused_pub = self.create_lifecycle_publisher(Imu, "~/fused_imu", OUTPUT_DEPTH)
        self._health_pub = self.create_lifecycle_publisher(FdiHealth, "~/health", OUTPUT_DEPTH)
        self._events_pub = self.create_lifecycle_publisher(IsolationEvent, "~/isolation_events", EVENTS_QOS)
        self._diag_pub = self.create_lifecycle_publisher(DiagnosticArray, "/diagnostics", 10)
        self._calibration_pub = self.create_lifecycle_publisher(FdiCalibration, "~/calibration", CALIBRATION_QOS)
        if cfg.n_accel:  # the accelerometers' Monitor: the same messages on topics of their own
            self._accel_health_pub = self.create_lifecycle_publisher(FdiHealth, "~/accel_health", OUTPUT_DEPTH)
            self._accel_calibration_pub = self.create_lifecycle_publisher(FdiCalibration, "~/accel_calibration",
                                                                          CALIBRATION_QOS)
        self._reset_srv = self.create_service(Trigger, "~/reset", self._on_reset)
        self._calibrate_srv = self.create_service(Trigger, "~/calibrate", self._on_calibrate)
        self._rebuild = False

    def _teardown_build(self) -> None:
        for attr in ("_fused_pub", "_health_pub", "_events_pub", "_diag_pub", "_calibration_pub",
                     "_accel_health_pub", "_accel_calibration_pub"):
            pub = self.__dict__.pop(attr, None)
            if pub is not None:
                self.destroy_lifecycle_publisher(pub)
        for attr in ("_reset_srv", "_calibrate_srv"):
            srv = self.__dict__.pop(attr, None)
            if srv is not None:
                self.destroy_service(srv)
        if self._event_log is not None and hasattr(self._event_log, "close"):
            self._event_log.close()
        self._event_log = None
        self._pipeline = None

    def _start_io(self) -> None:
        cfg = self.config
        qos = input_qos(cfg.input_qos, cfg.sample_rate)
        self._restart_diag_timer()
        tick = min(0.2, cfg.stale_timeout / 5.0)
        self._stale_seen = list(self._rx)
        now = self._now()
        self._seen_at = [now] * len(self._rx)
        self._ever = [n > 0 for n in self._rx]
        self._stale_bytes = b""
        self._stale_timer = self.create_timer(tick, self._locked(self._on_stale_tick))
        for topic, kind, channels in channel_groups(cfg):
            self._inputs.subscribe(conv.INPUT_TYPES[kind], topic, self._make_callback(channels, kind), qos)
        self._inputs.start()

    def _stop_io(self) -> None:
        for sub in self._inputs.clear():  # the input thread has ended
            self.destroy_subscription(sub)
        for attr in ("_diag_timer", "_stale_timer"):
            t = self.__dict__.pop(attr, None)
            if t is not None:
                self.destroy_timer(t)
        if self._pipeline is not None:
            try:
                self._handle(self._pipeline.flush())
            except Exception as e:  # noqa: BLE001
                self.get_logger().error(f"flush failed: {e}")

    def _locked(self, callback):
        """``callback`` run under the state lock (timers, on the executor's thread)."""
        lock = self._lock

        def run(*args):
            with lock:
                return callback(*args)
        return run

    def destroy_node(self) -> None:
        self._inputs.stop()
        super().destroy_node()

    def _restart_diag_timer(self) -> None:
        t = self.__dict__.pop("_diag_timer", None)
        if t is not None:
            self.destroy_timer(t)
        self._diag_timer = self.create_timer(self.config.diagnostics_period, self._locked(self._publish_diagnostics))

    # ------------------------------------------------------------- data path
    def _make_callback(self, channels: list[tuple[int, str]], kind: str):
        """One lean closure per topic: (stamp, value) of each channel -> pipeline -> outputs.

        A topic may carry several channels (two 3-axis IMUs as six gyros): one
        subscription, one push per channel, in sensor order. With RAW_INPUTS the closure
        takes the CDR bytes (raw subscription) and reads stamp and value at their offsets
        (conversions.raw_*): at 1000 Hz on six topics, building a message object per
        sample is most of the node's time (issue 5). Bytes of another layout are
        deserialized and go the message path; bytes that do not deserialize are counted
        (``bad_messages``) and dropped.
        """
        push = self._pipeline.push
        handle = self._handle
        rx, last = self._rx, self._last_stamp
        assembler = self._pipeline.assembler
        jumps = [assembler.time_jumps]

        def process(i: int, stamp: float, value: float) -> None:
            rx[i] += 1
            last[i] = stamp
            try:
                results = push(i, stamp, value)
            except Exception as e:  # noqa: BLE001 - counted, never raised into the executor
                self._internal_errors += 1
                self.get_logger().error(f"pipeline error on sensor {i}: {type(e).__name__}: {e}",
                                        throttle_duration_sec=5.0)
                return
            if assembler.time_jumps != jumps[0]:
                jumps[0] = assembler.time_jumps
                self.get_logger().warning(
                    f"time jumped back to {assembler.newest:.3f} s (most gyros at once): sample-set "
                    "assembly reset, no isolation", throttle_duration_sec=5.0)
            if results:
                handle(results)

        return input_callback(kind, channels, process, lambda data: self._decode(data, kind), self.get_clock())

    def _decode(self, data: bytes, kind: str):
        """The message of bytes the raw reader did not take, or None (counted, logged)."""
        try:
            return deserialize_message(data, conv.INPUT_TYPES[kind])
        except Exception as e:  # noqa: BLE001 - a bad message never reaches the executor
            self._bad_messages += 1
            self.get_logger().error(f"undecodable {kind} message ({len(data)} bytes) dropped: "
                                    f"{type(e).__name__}: {e}", throttle_duration_sec=5.0)
            return None

    def _serializers(self) -> tuple:
        """(fused_imu, health, accel_health or None) serializers for the current
        body_frame_id (a live parameter)."""
        cfg = self.config
        if self._ser_frame != cfg.body_frame_id:
            self._ser_frame = cfg.body_frame_id
            self._ser = (conv.FusedImuSerializer(cfg.body_frame_id),
                         conv.HealthSerializer(cfg.sensor_names, cfg.method, cfg.body_frame_id),
                         conv.HealthSerializer(cfg.accel_names, cfg.method, cfg.body_frame_id) if cfg.n_accel else None)
        return self._ser

    def _handle(self, results) -> None:
        cfg = self.config
        dec = cfg.health_decimation
        if not results:  # the flush at deactivate may have nothing
            return
        fused_bytes, health_bytes, accel_health_bytes = self._serializers()
        diag_now = False
        if self._pending_events:
            self._publish_persisted(results[0].stamp)
            diag_now = True
        for r in results:
            self._epochs += 1
            # the gyros' events, then the accelerometers' (issue 10), as the pipeline gives them
            for ev in (r.events if r.accel is None else r.events + r.accel.events):
                self._emit_event(ev)
                diag_now = True
            if self._calibration_pending and r.processed and conv.enum_text(r.mode) != "calibrating":
                self._publish_calibration(r.stamp)
                diag_now = True
            w = r.fused_rate
            # pre-serialized (template patched at fixed offsets): rclpy's bytes of
            # fused_imu_msg / health_msg without a message object per epoch
            if w[0] == w[0]:  # finite fused rate (NaN with < 3 usable gyros): publish
                self._fused_pub.publish(fused_bytes(r))
            if self._epochs % dec == 0:
                self._health_pub.publish(health_bytes(r))
                if accel_health_bytes is not None:  # the accelerometers' Monitor, same stamp (issue 10)
                    self._accel_health_pub.publish(accel_health_bytes(r.accel))
            if r.mode is not self._last_mode:
                self._last_mode = r.mode
                diag_now = True
        self._last_result = r
        warn = (r.llr > cfg.warn_fraction * r.threshold).tobytes()
        if r.accel is not None:
            warn += (r.accel.llr > cfg.warn_fraction * r.accel.threshold).tobytes()
        if warn != self._warn_bytes:
            self._warn_bytes = warn
            t = time.monotonic()
            if t - self._last_warn_publish >= WARN_REPUBLISH_MIN:
                self._last_warn_publish = t
                diag_now = True
        if diag_now:
            self._publish_diagnostics()

    def _publish_persisted(self, stamp: float) -> None:
        """The persisted isolations (isolated at configure), stamped with the first
        epoch's stamp: published, not logged again."""
        for ev in self._pending_events:
            ev = dataclasses.replace(ev, stamp=stamp, onset_stamp=stamp)
            self._events_pub.publish(conv.isolation_event_msg(ev, self.config.body_frame_id))
        self._pending_events.clear()

    def _on_calibrated(self, stamp: float) -> None:
        """End of a calibration (in the pipeline, before the next epoch): store it."""
        store = self._calibration
        doc = store.snapshot(self._pipeline, stamp)  # both Monitors (issue 10)
        store.save(doc, background=True)
        self._calibration_pending = "calibrated"
        acc = self._pipeline.accel_monitor
        for monitor, param, unit in ((self._pipeline.monitor, "noise_std", "rad/s"),
                                     (acc, "accel_noise_std", "m/s^2")):
            for name, configured, estimate in (monitor.noise_warnings if monitor is not None else ()):
                self.get_logger().warning(
                    f"{name}: noise {estimate:.3g} {unit} measured, {param} {configured:.3g} {unit} configured "
                    "(off by more than 2x)")

    def _publish_calibration(self, stamp: float) -> None:
        """~/calibration (latched) for the calibration in force."""
        source, self._calibration_pending = self._calibration_pending, ""
        path = str(self._calibration.path) if self._calibration.path is not None else ""
        self._calibration_pub.publish(conv.calibration_msg(
            self._pipeline.monitor, stamp, source, path, self.config.body_frame_id))
        if self._pipeline.accel_monitor is not None:  # one stored calibration holds both
            self._accel_calibration_pub.publish(conv.calibration_msg(
                self._pipeline.accel_monitor, stamp, source, path, self.config.body_frame_id))

    def _emit_event(self, ev) -> None:
        """Log (fsync) first, then publish: a published event is always on disk."""
        if ev.sensor_index >= 0:
            self._isolation_reason[event_channel(ev, self.config.m)] = conv.enum_text(ev.reason)
        if self._event_log is not None:
            try:
                self._event_log.append(ev)
            except Exception as e:  # noqa: BLE001
                self._log_failed(e, "the event is published but not on disk")
        self._events_pub.publish(conv.isolation_event_msg(ev, self.config.body_frame_id))
        reason = conv.enum_text(ev.reason)
        monitor = self._pipeline.accel_monitor if ev.kind == "accel" else self._pipeline.monitor
        who = ev.sensor_name or (f"nothing isolated ({monitor.inconsistent_reason})"
                                 if reason == "inconsistent" else "fault detected, not isolable")
        if ev.kind == "accel":
            who = f"accelerometers: {who}"
        self.get_logger().warning(
            f"{reason}: {who} at "
            f"{ev.stamp:.3f} (llr {ev.llr:.3g} / B {ev.threshold:.3g}); active: "
            f"{', '.join(ev.active_sensors)}")

    def _log_failed(self, err: Exception, consequence: str) -> None:
        """A record not written: counted, and the set goes ERROR until a reset record is
        written (issue 11); persist_isolations cannot restore what is not on disk."""
        self._log_failures += 1
        self._log_unsaved += 1
        reason = getattr(err, "strerror", None) or f"{type(err).__name__}: {err}"
        self._log_error = f"write failed: {reason}"
        self.get_logger().error(f"event log {self.config.event_log}: {self._log_error}; {consequence}")

    def _event_log_state(self) -> str:
        """"off", "ok", or why records are (or will be) lost."""
        if self._event_log is None:
            return "off"
        if self._log_unsaved:
            return self._log_error
        problem = self._event_log.problem()
        if problem != self._log_problem:
            self._log_problem = problem
            if problem:
                self.get_logger().error(f"event log: {problem}; the next isolation will not be on disk")
        return problem or "ok"

    # ------------------------------------------------------------ diagnostics
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_stale_tick(self) -> None:
        now = self._now()
        stale = bytearray()
        timeout = self.config.stale_timeout
        for i, n in enumerate(self._rx):
            if n != self._stale_seen[i]:
                self._stale_seen[i] = n
                self._seen_at[i] = now
                self._ever[i] = True
            stale.append(not self._ever[i] or now - self._seen_at[i] > timeout)
        stale = bytes(stale)
        if stale != self._stale_bytes:
            self._stale_bytes = stale
            self._publish_diagnostics()

    def _silent(self) -> list[float]:
        """Per channel: node-clock s since its last message (inf: never)."""
        now = self._now()
        ever = getattr(self, "_ever", None)
        return [now - self._seen_at[i] if ever and ever[i] else math.inf for i in range(len(self._rx))]

    def sensor_states(self) -> list[SensorState]:
        """The gyros' states (the accelerometers': accel_states)."""
        return _sensor_states(self._pipeline.monitor, self._last_result, self._rx, self._last_stamp,
                              self._isolation_reason, self._silent(), self._rejected())

    def accel_states(self) -> AccelDiagnostics | None:
        """The accelerometers' part of /diagnostics (None without accelerometers)."""
        return accel_diagnostics(self._pipeline, self.config, self._last_result, self._rx, self._last_stamp,
                                 self._isolation_reason, self._silent(), self._rejected(), self._epochs)

    def _rejected(self) -> list[dict[str, int]]:
        """Per channel (gyros, then accelerometers): reason -> count, from the pipeline's counters."""
        counts = self._pipeline.rejected_by_reason  # reason -> (m + n,) counts
        return [{k: int(v[i]) for k, v in counts.items()} for i in range(len(self._rx))]

    def set_state(self) -> SetState:
        log = self._event_log_state()
        return _set_state(self._pipeline.monitor, self.config.method, self._epochs, self._calibration,
                          self._bad_messages, self._internal_errors + self._inputs.errors,
                          event_log=log, event_log_failures=self._log_failures,
                          persist_isolations=("off" if not self.config.persist_isolations else
                                              "on" if log == "ok" else "broken"),
                          incomplete_sets=self._pipeline.incomplete_sets,
                          missing_sets=self._pipeline.missing_sets)

    def _publish_diagnostics(self) -> None:
        if self._pipeline is None or self.lifecycle_state not in ("active", "inactive"):
            return
        if not hasattr(self, "_seen_at"):
            return
        arr = diagnostic_array(self.get_clock().now().to_msg(), self.config.sensor_names,
                               hardware_ids(self.config), self.sensor_states(), self.set_state(), self.config,
                               prefix=self.get_name(), accel=self.accel_states())
        self._diag_pub.publish(arr)

    # --------------------------------------------------------------- service
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._lock:
            return self._reset(response)

    def _reset(self, response: Trigger.Response) -> Trigger.Response:
        if self._pipeline is None:
            response.success, response.message = False, "not configured"
            return response
        self._pipeline.reset()
        self._pending_events.clear()  # persisted isolations not published yet: re-admitted
        self._calibration_pending = ""
        newest = self._pipeline.assembler.newest
        stamp = newest if math.isfinite(newest) else self._now()
        if self._event_log is not None:
            try:
                self._event_log.append_reset(stamp)
                self._log_unsaved, self._log_error = 0, ""  # what was lost is reset now
            except Exception as e:  # noqa: BLE001
                self._log_failed(e, "the log still holds the isolations before this reset")
        self._isolation_reason = [""] * len(self._rx)
        self._last_result = None
        self._last_mode = None
        self._warn_bytes = b""
        n = self.config.n_accel
        what = f"{self.config.m} gyros" + (f" and {n} accelerometers" if n else "")
        self.get_logger().info(f"reset: all {what} re-admitted, calibrating again")
        self._publish_diagnostics()
        response.success = True
        response.message = f"{what} re-admitted; calibrating for {self.config.calibration_time:g} s"
        return response

    def _on_calibrate(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._lock:
            if self._pipeline is None:
                response.success, response.message = False, "not configured"
                return response
            self._pipeline.recalibrate()  # gyros and accelerometers (issue 10)
            self._calibration_pending = ""
            self._last_result = None
            self._last_mode = None
            self._warn_bytes = b""
            n = int(sum(bool(a) for a in self._pipeline.monitor.active))
            what = f"the {n} active gyros"
            acc = self._pipeline.accel_monitor
            if acc is not None:
                what += f" and {int(sum(bool(a) for a in acc.active))} active accelerometers"
            self.get_logger().info(f"calibrate: calibrating again with {what}")
            self._publish_diagnostics()
            response.success = True
            path = self._calibration.path
            response.message = (f"calibrating for {self.config.calibration_time:g} s with {what}"
                                + ("" if path is None else f"; then stored in {path}"))
            return response

    # ------------------------------------------------------------ parameters
    def _on_set_parameters(self, params) -> SetParametersResult:
        changes = {p.name: conv.parameter_value(p.value) for p in params}
        unknown = [n for n in changes if n not in self._defaults and n != "use_sim_time"]
        if unknown:
            return SetParametersResult(successful=False, reason=f"{unknown[0]}: unknown parameter")
        mapping = self._parameter_mapping()
        mapping.update({k: v for k, v in changes.items() if k in self._defaults})
        try:
            new = FdiConfig.from_mapping(mapping)
            check_topics(new, self.get_name(), self.get_namespace())
        except ConfigError as e:
            return SetParametersResult(successful=False, reason=str(e))
        structural = sorted(n for n in changes if n not in LIVE_PARAMETERS and n != "use_sim_time")
        if self.lifecycle_state == "active":
            if structural:
                return SetParametersResult(successful=False, reason=(
                    f"{structural[0]}: structural parameter, changeable only while unconfigured "
                    "or inactive (deactivate first)"))
            with self._lock:
                self._apply_live(new)
        elif self.lifecycle_state == "inactive":
            if structural:
                self._rebuild = True
            else:
                self._apply_live(new)
        return SetParametersResult(successful=True)

    def _apply_live(self, new: FdiConfig) -> None:
        old, self.config = self.config, new
        if old is None or self._pipeline is None:
            return
        if new.diagnostics_period != old.diagnostics_period and self.lifecycle_state == "active":
            self._restart_diag_timer()


def make_executor():
    """SingleThreadedExecutor; FDI_NODE_EXECUTOR=events tries rclpy's experimental
    EventsExecutor. It stays opt-in: in trials here (rclpy 7.1.6, Fast DDS) it delivered
    no message at all, to this lifecycle node, to the plain relay and to a plain node in
    one process, spun at 100 % CPU and ignored SIGTERM. The input subscriptions are not
    the executor's anyway (inputs.InputLoop): it runs timers, services and parameters."""
    if os.environ.get("FDI_NODE_EXECUTOR") == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return SingleThreadedExecutor()


def main(args: list[str] | None = None) -> int:
    """Console script ``fdi_node``; exit code 1 when autostart's configure fails."""
    rclpy.init(args=args)
    node = FdiNode()
    rc = 0
    try:
        if node.get_parameter("autostart").value:
            if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                err = node.config_error
                print(f"fdi_node: configure failed: {err}", file=sys.stderr)
                rc = 1
            elif node.trigger_activate() != TransitionCallbackReturn.SUCCESS:
                print("fdi_node: activate failed", file=sys.stderr)
                rc = 1
        if rc == 0:
            executor = make_executor()
            executor.add_node(node)
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        try:
            node.destroy_node()
        finally:
            if rclpy.ok():
                rclpy.shutdown()
    if rc:
        sys.exit(rc)
    return 0


if __name__ == "__main__":
    main()
