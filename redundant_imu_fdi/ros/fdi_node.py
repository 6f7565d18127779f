"""The lifecycle node ``redundant_imu_fdi``: six gyro topics in, FDI outputs out.

A thin rclpy layer over ``core.pipeline.FdiPipeline`` (assembly + Monitor); nothing of the
algorithm is here. Topics (relative names resolve in the node's namespace):

- in: ``sensor_topics`` (Imu / Vector3Stamped / Float64 per ``sensor_types``), QoS per
  ``input_qos``;
- out: ``~/fused_imu`` (Imu), ``~/health`` (FdiHealth, every ``health_decimation``
  epochs), ``~/isolation_events`` (IsolationEvent; reliable, transient local, depth 1000),
  ``/diagnostics`` (DiagnosticArray every ``diagnostics_period`` and at once on a change),
  ``~/calibration`` (FdiCalibration; reliable, transient local, depth 1: the calibration
  in force, published at the first monitored epoch after each calibration or a load);
- services ``~/reset`` and ``~/calibrate`` (std_srvs/Trigger).

Decisions where the issue is silent:

- Subscriptions and timers exist only while active (deactivate = stop listening; the
  pipeline keeps its state, so activate resumes). Publishers are lifecycle publishers.
- A parameter given (file or ``-p``) that the node does not declare, e.g. a typo, and a
  sensor topic rcl would refuse, fail configure with the name (issue 11).
- Parameters (params_spec, declared typed by ros/parameters.py): a set is normalised in
  the pre-set callback (an integer for a double, one value for a 1|m array), checked in
  the on-set callback (the spec's type, range and choices, then the whole set with
  FdiConfig and the topic names) and takes effect in the post-set callback. Live
  parameters apply at once in any state. Structural ones are refused while active
  (reason given) and staged while unconfigured or inactive: applied at the next
  configure (cleanup, configure), never to the running pipeline, which ``self.config``
  describes. A set is refused when it makes a valid set of parameters invalid; when
  they are invalid already (a configure failed on them) it is accepted if the spec
  takes the value, so they can be fixed one at a time.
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
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.serialization import deserialize_message
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from redundant_imu_fdi_msgs.msg import FdiCalibration, FdiHealth, IsolationEvent

from ..calibration_file import CalibrationStore
from ..config import ConfigError, FdiConfig, unknown_parameters_error
from ..params_spec import LIVE, SPEC
from . import conversions as conv
from .diagnostics import SensorState, SetState, diagnostic_array, hardware_ids
from .diagnostics import sensor_states as _sensor_states, set_state as _set_state
from .inputs import InputLoop, channel_groups, input_callback, input_qos
from .names import check_topics
from .parameters import NodeParameters

NODE_NAME = "redundant_imu_fdi"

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
        self._params = NodeParameters(self)  # declared typed, from params_spec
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
        self.add_pre_set_parameters_callback(self._params.pre_set)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)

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
            f"configured: {self.config.m} gyros, method {self.config.method}, "
            f"threshold {self._pipeline.monitor.threshold:.4g}, {self.config.sample_rate:g} Hz")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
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
        """
        Return what FdiConfig.from_mapping is given at configure.

        NodeParameters.mapping: an override refused at start raises here, naming the
        parameter.
        """
        return self._params.mapping()

    def _build(self) -> None:
        """Pipeline, event log, publishers, service (configure)."""
        from ..core.event_log import EventLog, isolated_since_reset
        from ..core.pipeline import FdiPipeline

        cfg = self.config
        self._pipeline = FdiPipeline(cfg)
        m = cfg.m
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
        loaded = self._calibration.load_into(self._pipeline.monitor)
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
                # by name: the log outlives a reordering of sensor_names
                index = cfg.sensor_names.index(name) if name in cfg.sensor_names else -1
                if index < 0 or not self._pipeline.monitor.active[index]:
                    continue
                ev = self._pipeline.monitor.isolate(index, "persisted", stamp)
                self._isolation_reason[index] = "persisted"
                self._pending_events.append(ev)
                self.get_logger().warning(
                    f"{cfg.sensor_names[index]} kept isolated: logged in {path} since the last "
                    "reset (persist_isolations; call ~/reset to re-admit)")
        # depth 100: the input thread can emit several epochs in one burst, and a reliable
        # subscriber must not lose any of them to a short history
        self._fused_pub = self.create_lifecycle_publisher(Imu, "~/fused_imu", OUTPUT_DEPTH)
        self._health_pub = self.create_lifecycle_publisher(FdiHealth, "~/health", OUTPUT_DEPTH)
        self._events_pub = self.create_lifecycle_publisher(IsolationEvent, "~/isolation_events", EVENTS_QOS)
        self._diag_pub = self.create_lifecycle_publisher(DiagnosticArray, "/diagnostics", 10)
        self._calibration_pub = self.create_lifecycle_publisher(FdiCalibration, "~/calibration", CALIBRATION_QOS)
        self._reset_srv = self.create_service(Trigger, "~/reset", self._on_reset)
        self._calibrate_srv = self.create_service(Trigger, "~/calibrate", self._on_calibrate)

    def _teardown_build(self) -> None:
        for attr in ("_fused_pub", "_health_pub", "_events_pub", "_diag_pub", "_calibration_pub"):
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
        self._seen_at = [now] * cfg.m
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
        """(fused_imu, health) serializers for the current body_frame_id (a live parameter)."""
        cfg = self.config
        if self._ser_frame != cfg.body_frame_id:
            self._ser_frame = cfg.body_frame_id
            self._ser = (conv.FusedImuSerializer(cfg.body_frame_id),
                         conv.HealthSerializer(cfg.sensor_names, cfg.method, cfg.body_frame_id))
        return self._ser

    def _handle(self, results) -> None:
        cfg = self.config
        dec = cfg.health_decimation
        if not results:  # the flush at deactivate may have nothing
            return
        fused_bytes, health_bytes = self._serializers()
        diag_now = False
        if self._pending_events:
            self._publish_persisted(results[0].stamp)
            diag_now = True
        for r in results:
            self._epochs += 1
            for ev in r.events:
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
            if r.mode is not self._last_mode:
                self._last_mode = r.mode
                diag_now = True
        self._last_result = r
        warn = (r.llr > cfg.warn_fraction * r.threshold).tobytes()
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
        doc = store.snapshot(self._pipeline.monitor, stamp)
        store.save(doc, background=True)
        self._calibration_pending = "calibrated"
        warnings = self._pipeline.monitor.noise_warnings
        for name, configured, estimate in warnings:
            self.get_logger().warning(
                f"{name}: noise {estimate:.3g} rad/s measured, noise_std {configured:.3g} rad/s configured "
                "(off by more than 2x)")

    def _publish_calibration(self, stamp: float) -> None:
        """~/calibration (latched) for the calibration in force."""
        source, self._calibration_pending = self._calibration_pending, ""
        path = str(self._calibration.path) if self._calibration.path is not None else ""
        self._calibration_pub.publish(conv.calibration_msg(
            self._pipeline.monitor, stamp, source, path, self.config.body_frame_id))

    def _emit_event(self, ev) -> None:
        """Log (fsync) first, then publish: a published event is always on disk."""
        if ev.sensor_index >= 0:
            self._isolation_reason[ev.sensor_index] = conv.enum_text(ev.reason)
        if self._event_log is not None:
            try:
                self._event_log.append(ev)
            except Exception as e:  # noqa: BLE001
                self._log_failed(e, "the event is published but not on disk")
        self._events_pub.publish(conv.isolation_event_msg(ev, self.config.body_frame_id))
        reason = conv.enum_text(ev.reason)
        who = ev.sensor_name or (f"nothing isolated ({self._pipeline.monitor.inconsistent_reason})"
                                 if reason == "inconsistent" else "fault detected, not isolable")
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

    def sensor_states(self) -> list[SensorState]:
        now = self._now()
        ever = getattr(self, "_ever", None)
        silent = [now - self._seen_at[i] if ever and ever[i] else math.inf for i in range(self.config.m)]
        return _sensor_states(self._pipeline.monitor, self._last_result, self._rx, self._last_stamp,
                              self._isolation_reason, silent, self._rejected())

    def _rejected(self) -> list[dict[str, int]]:
        """Per sensor: reason -> count, from the pipeline's counters."""
        counts = self._pipeline.rejected_by_reason  # reason -> (m,) counts
        return [{k: int(v[i]) for k, v in counts.items()} for i in range(self.config.m)]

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
                               prefix=self.get_name())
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
        self._isolation_reason = [""] * self.config.m
        self._last_result = None
        self._last_mode = None
        self._warn_bytes = b""
        self.get_logger().info("reset: all gyros re-admitted, calibrating again")
        self._publish_diagnostics()
        response.success = True
        response.message = (f"{self.config.m} gyros re-admitted; calibrating for "
                            f"{self.config.calibration_time:g} s")
        return response

    def _on_calibrate(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._lock:
            if self._pipeline is None:
                response.success, response.message = False, "not configured"
                return response
            monitor = self._pipeline.monitor
            monitor.recalibrate()
            self._calibration_pending = ""
            self._last_result = None
            self._last_mode = None
            self._warn_bytes = b""
            n = int(sum(bool(a) for a in monitor.active))
            self.get_logger().info(f"calibrate: calibrating again with the {n} active gyros")
            self._publish_diagnostics()
            response.success = True
            path = self._calibration.path
            response.message = (f"calibrating for {self.config.calibration_time:g} s with the {n} active gyros"
                                + ("" if path is None else f"; then stored in {path}"))
            return response

    # ------------------------------------------------------------ parameters
    def _on_set_parameters(self, params) -> SetParametersResult:
        """Validate a set (the on-set callback); _after_set_parameters has its effects."""
        err = self._params.refusal(params)  # the spec's type, range, choices (pre-set)
        if err is not None:
            return SetParametersResult(successful=False, reason=str(err))
        changes = {p.name: conv.parameter_value(p.value) for p in params if p.name in SPEC}
        structural = sorted(n for n in changes if SPEC[n].change != LIVE)
        if structural and self.lifecycle_state == 'active':
            return SetParametersResult(successful=False, reason=(
                f'{structural[0]}: structural parameter, changeable only while unconfigured '
                'or inactive (deactivate first; applied at the next configure)'))
        err = self._check_set(changes)
        if err is not None:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _check_set(self, changes: dict[str, Any]) -> ConfigError | None:
        """Return the refusal of ``changes`` as a whole (FdiConfig, topic names), or None."""
        def check(values: dict[str, Any]) -> None:
            cfg = FdiConfig.from_mapping(NodeParameters.given(values))
            check_topics(cfg, self.get_name(), self.get_namespace())

        values = self._params.values()
        try:
            check({**values, **changes})
        except ConfigError as e:
            try:
                check(values)
            except ConfigError:
                return None  # invalid before: to be fixed one parameter at a time
            return e
        live = {n: v for n, v in changes.items() if SPEC[n].change == LIVE}
        if live and self._pipeline is not None:  # what runs, with the live changes
            try:
                self.config.replace(**live)
            except ConfigError as e:
                return e
        return None

    def _after_set_parameters(self, params) -> None:
        """
        Apply a set (the post-set callback).

        Live changes reach the running config at once; structural ones are staged (the
        parameters hold them until the next configure).
        """
        self._params.accepted(params)
        changes = {p.name: conv.parameter_value(p.value) for p in params if p.name in SPEC}
        live = {n: v for n, v in changes.items() if SPEC[n].change == LIVE}
        staged = sorted(n for n in changes if SPEC[n].change != LIVE)
        if self._pipeline is None:
            return  # nothing runs: the next configure reads every parameter
        if live:
            with self._lock:
                old, self.config = self.config, self.config.replace(**live)
            period_changed = self.config.diagnostics_period != old.diagnostics_period
            if period_changed and self.lifecycle_state == 'active':
                self._restart_diag_timer()
        if staged:
            self.get_logger().info(f"{', '.join(staged)} staged: applied at the next configure "
                                   '(cleanup, configure); the running pipeline keeps its values')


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
