"""
The lifecycle node ``redundant_imu_fdi``: six gyro topics (and accelerometers) in, FDI outputs out.

A thin rclpy layer over ``core.pipeline.FdiPipeline`` (assembly + Monitor); nothing of the
algorithm is here, and what is published when is ``output_policy.OutputPolicy`` (shared
with the replay). Topics (relative names resolve in the node's namespace):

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

- Lifecycle (issue 12): the outputs are lifecycle publishers created at configure;
  subscriptions and the stale timer exist only while active (deactivate = stop
  listening; the pipeline keeps its state, so activate resumes; cleanup drops it).
  /diagnostics is a plain publisher that lives as long as the node, so it speaks in
  every state: while active the gyro, device and set statuses; otherwise one status
  under the set's name (output_policy.lifecycle_status): WARN unconfigured or inactive,
  ERROR when the last configure or activate failed, with the reason.
- ``autostart`` (``ros2 run``): :meth:`FdiNode.autostart` takes the configure and activate
  transitions itself, as a lifecycle manager would request them; when configure fails
  the executable exits 1 with the reason logged. Under a manager (the launch file:
  autostart false, lifecycle events) a failed configure leaves the node unconfigured,
  saying why on /diagnostics, until a configure succeeds.
- ``fast_io`` (ros/fast_io.py): raw-CDR inputs on an input thread of their own and
  template serializers; false: plain rclpy subscriptions on the executor and message
  objects. Read at configure (structural).
- ``compiled`` (fast/monitor.py): the gyro Monitor is a FastMonitor, its common epoch one
  compiled call (numba), every other epoch the core's; false (or numba missing: one line
  on stderr): the pure-Python core, the tested reference. Read at configure.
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
- STALE is node-clock silence: a gyro with a message since the last stale tick is not
  silent, whatever the time since the tick before.
- Accelerometers (``accel_*``, issue 10): an accelerometer on a gyro's Imu topic is read
  from the same subscription (``linear_acceleration``), one on a topic of its own from
  its Imu or Vector3Stamped; each is channel m + j of the pipeline, and the per-channel
  counters (messages, stamps, silence) run over all m + n. Their events, diagnostics
  (a status per channel, the devices over both, an "accel set" status), ~/accel_health
  and ~/accel_calibration (FdiHealth / FdiCalibration of the accelerometers' Monitor,
  published with ~/health and ~/calibration; topics of their own rather than new
  fields: an empty float64[] in every gyros-only message made rclpy's buffer longer
  than its CDR, which rosbags refuses to read) and ~/fused_imu linear_acceleration come
  from the accelerometers' Monitor; the event log and persist_isolations hold them by
  name (names are unique over both), ~/reset and ~/calibrate cover both, and the stored
  calibration holds both.
"""
from __future__ import annotations

import math
import os
import sys
import threading
from types import SimpleNamespace
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from redundant_imu_fdi_msgs.msg import FdiCalibration, FdiHealth, IsolationEvent
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from . import conversions as conv
from . import fast_io
from .diagnostics import to_array
from .inputs import channel_groups, input_qos, message_callback
from .names import check_topics
from .parameters import NodeParameters
from ..calibration_file import CalibrationStore
from ..config import ConfigError, FdiConfig, unknown_parameters_error
from ..output_policy import event_channel, lifecycle_status, OutputPolicy, set_state, SetState
from ..params_spec import LIVE, SPEC

NODE_NAME = 'redundant_imu_fdi'

EVENTS_QOS = QoSProfile(
    depth=1000,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: ~/calibration: latched, the last one only
CALIBRATION_QOS = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: History depth of ~/fused_imu and ~/health.
OUTPUT_DEPTH = 100
#: /diagnostics period before a configure has validated diagnostics_period, s.
DEFAULT_DIAGNOSTICS_PERIOD = 1.0


class FdiNode(LifecycleNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._params = NodeParameters(self)  # declared typed, from params_spec
        self.config: FdiConfig | None = None
        #: why the last configure (or activate) failed; None after one succeeded
        self.config_error: ConfigError | None = None
        self.lifecycle_state = 'unconfigured'
        self._failure = ''  # "configure failed: <config_error>" for /diagnostics
        # the input thread (fast_io.InputLoop) and the executor's callbacks change the
        # state below under this lock
        self._lock = threading.Lock()
        self._inputs = fast_io.InputLoop(self, self._lock)  # the inputs with fast_io
        self._subs: list = []  # the inputs without fast_io (plain subscriptions)
        # configure: pipeline, policy, event log, stored calibration, counters
        self._pipeline = None
        self._policy: OutputPolicy | None = None
        self._event_log = None
        self._calibration: CalibrationStore | None = None
        self._rx: list[int] = []  # messages per gyro
        self._last_stamp: list[float] = []  # stamp of each gyro's last sample
        self._bad_messages = 0
        self._internal_errors = 0
        self._log_failures = 0  # records that did not reach the disk, in all
        self._log_unsaved = 0  # ... since the last reset record that did
        self._log_error = ''  # why the last of them failed
        self._log_problem = ''  # what EventLog.problem() said last
        self._out_frame: str | None = None  # body_frame_id of the output builders
        self._fused_out = None  # result -> Imu (bytes with fast_io)
        self._health_out = None  # result -> FdiHealth (bytes with fast_io)
        self._accel_health_out = None  # the accelerometers' result -> FdiHealth
        self._outputs = SimpleNamespace(  # OutputPolicy's outputs: the publishers below
            fused=self._publish_fused, health=self._publish_health, event=self._emit_event,
            calibration=self._publish_calibration,
            diagnostics=lambda stamp: self._publish_diagnostics())
        self._fused_pub = None
        self._health_pub = None
        self._events_pub = None
        self._calibration_pub = None
        self._accel_health_pub = None  # with accelerometers (issue 10)
        self._accel_calibration_pub = None
        self._reset_srv = None
        self._calibrate_srv = None
        # activate: node-clock silence per gyro (STALE)
        self._stale_timer = None
        self._stale_seen: list[int] = []  # messages per gyro at the last stale tick
        self._seen_at: list[float] = []  # node clock of the tick that saw a new message
        self._ever: list[bool] = []  # a message ever seen
        self._stale_bytes = b''
        # every state: /diagnostics, a plain publisher (it must speak while unconfigured)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._diag_timer = self.create_timer(self._declared_period(),
                                             self._locked(self._publish_diagnostics))
        self.add_pre_set_parameters_callback(self._params.pre_set)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)

    def _declared_period(self) -> float:
        """diagnostics_period as given, if it is one FdiConfig would take, else the default."""
        v = self.get_parameter('diagnostics_period').value
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and 0.05 <= v <= 60.0
        return float(v) if ok else DEFAULT_DIAGNOSTICS_PERIOD

    # ------------------------------------------------------------- lifecycle
    def autostart(self) -> bool:
        """
        Configure, then activate, with ``autostart`` (``ros2 run``).

        Both by the node's own transitions, the ones a lifecycle manager would request. False if
        either failed (the reason is logged and on /diagnostics); True without autostart (the
        node waits, unconfigured, for a manager).
        """
        if not self.get_parameter('autostart').value:
            return True
        if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            return False
        return self.trigger_activate() == TransitionCallbackReturn.SUCCESS

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            unknown = self._unknown_overrides()
            if unknown:  # a typo in a parameter file would silently keep the default
                raise unknown_parameters_error(unknown)
            self.config = FdiConfig.from_mapping(self._parameter_mapping())
            check_topics(self.config, self.get_name(), self.get_namespace())
            self._build()
        except ConfigError as e:
            return self._failed('configure', e)
        except Exception as e:  # noqa: BLE001 - a failed configure must not kill the process
            return self._failed('configure', ConfigError('parameters', f'{type(e).__name__}: {e}'))
        self.config_error, self._failure = None, ''
        self.lifecycle_state = 'inactive'
        self.get_logger().info(
            f'configured: {self.config.m} gyros, {self.config.n_accel} accelerometers, '
            f'method {self.config.method}, '
            f'threshold {self._pipeline.monitor.threshold:.4g}, {self.config.sample_rate:g} Hz')
        self._publish_diagnostics()
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        ret = super().on_activate(state)  # activates the lifecycle publishers
        self._start_io()
        with self._lock:
            self.config_error, self._failure = None, ''
            self.lifecycle_state = 'active'
            self._publish_diagnostics()
        return ret

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_io()
        self.lifecycle_state = 'inactive'
        ret = super().on_deactivate(state)
        self._publish_diagnostics()
        return ret

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._teardown_build()
        self.lifecycle_state = 'unconfigured'
        self._publish_diagnostics()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_io()
        self._teardown_build()
        self.lifecycle_state = 'finalized'
        return TransitionCallbackReturn.SUCCESS

    def _failed(self, transition: str, err: ConfigError) -> TransitionCallbackReturn:
        """Fail a transition: logged, nothing of it left, the reason on /diagnostics."""
        self.config_error = err
        self._failure = f'{transition} failed: {err}'
        self.get_logger().error(self._failure)
        self._teardown_build()
        self._publish_diagnostics()
        return TransitionCallbackReturn.FAILURE

    # ----------------------------------------------------------------- build
    def _unknown_overrides(self) -> list[str]:
        """
        Return the names given in a parameter file or by ``-p`` that the node does not declare.

        rclpy would ignore them: allow_undeclared_parameters is off.
        """
        return sorted(set(self._parameter_overrides) - set(self._parameters))

    def _parameter_mapping(self) -> dict[str, Any]:
        """
        Return what FdiConfig.from_mapping is given at configure.

        NodeParameters.mapping: an override refused at start raises here, naming the
        parameter.
        """
        return self._params.mapping()

    def _build(self) -> None:
        """Pipeline, output policy, event log, publishers, services (configure)."""
        from ..core.event_log import EventLog, isolated_since_reset
        from ..core.pipeline import FdiPipeline

        cfg = self.config
        self._pipeline = FdiPipeline(cfg)
        if cfg.compiled:  # before the stored calibration is loaded into it
            from ..fast.replay import use_fast

            use_fast(self._pipeline, 'the node')
        self._policy = policy = OutputPolicy(cfg.m, self._outputs, n=cfg.n_accel)
        m = cfg.m + cfg.n_accel  # per channel: the gyros, then the accelerometers
        self._rx = [0] * m
        self._last_stamp = [math.nan] * m
        self._internal_errors = 0
        self._bad_messages = 0
        self._out_frame = None
        self._log_failures = 0
        self._log_unsaved = 0
        self._log_error = ''
        self._log_problem = ''
        path = os.path.expanduser(cfg.event_log) if cfg.event_log else ''
        try:
            self._event_log = EventLog(path) if path else None
        except OSError as e:
            raise ConfigError('event_log', f'cannot open {path!r}: {e}') from e
        self._calibration = CalibrationStore(
            cfg.calibration_file, cfg.sample_rate, cfg.calibration_max_age
        )
        loaded = self._calibration.load_into(self._pipeline)  # both Monitors (issue 10)
        if loaded.warning:
            self.get_logger().warning(loaded.message)
        elif loaded.status != 'off':
            self.get_logger().info(loaded.message)
        policy.calibration_pending = 'loaded' if loaded.loaded else ''
        self._pipeline.on_calibrated = self._on_calibrated
        if cfg.persist_isolations and path and os.path.exists(path):
            stamp = math.nan  # the first epoch's stamp, at publication (OutputPolicy.held_events)
            for record in isolated_since_reset(path):
                name = record.get('sensor_name', '')
                # by name (unique over gyros and accelerometers): the log outlives a
                # reordering of sensor_names / accel_names
                accel = name in cfg.accel_names
                names = cfg.accel_names if accel else cfg.sensor_names
                monitor = self._pipeline.accel_monitor if accel else self._pipeline.monitor
                index = names.index(name) if name in names else -1
                if index < 0 or not monitor.active[index]:
                    continue
                ev = monitor.isolate(index, 'persisted', stamp)
                policy.isolation_reason[event_channel(ev, cfg.m)] = 'persisted'
                policy.held_events.append(ev)
                self.get_logger().warning(
                    f'{name} kept isolated: logged in {path} since the last '
                    'reset (persist_isolations; call ~/reset to re-admit)')
        # depth 100: the input thread can emit several epochs in one burst, and a reliable
        # subscriber must not lose any of them to a short history
        self._fused_pub = self.create_lifecycle_publisher(Imu, '~/fused_imu', OUTPUT_DEPTH)
        self._health_pub = self.create_lifecycle_publisher(FdiHealth, '~/health', OUTPUT_DEPTH)
        self._events_pub = self.create_lifecycle_publisher(
            IsolationEvent, '~/isolation_events', EVENTS_QOS
        )
        self._calibration_pub = self.create_lifecycle_publisher(
            FdiCalibration, '~/calibration', CALIBRATION_QOS
        )
        if cfg.n_accel:  # the accelerometers' Monitor: the same messages on topics of their own
            self._accel_health_pub = self.create_lifecycle_publisher(
                FdiHealth, '~/accel_health', OUTPUT_DEPTH
            )
            self._accel_calibration_pub = self.create_lifecycle_publisher(
                FdiCalibration, '~/accel_calibration', CALIBRATION_QOS)
        self._reset_srv = self.create_service(Trigger, '~/reset', self._on_reset)
        self._calibrate_srv = self.create_service(Trigger, '~/calibrate', self._on_calibrate)

    def _teardown_build(self) -> None:
        for pub in (self._fused_pub, self._health_pub, self._events_pub, self._calibration_pub,
                    self._accel_health_pub, self._accel_calibration_pub):
            if pub is not None:
                self.destroy_lifecycle_publisher(pub)
        self._fused_pub = self._health_pub = self._events_pub = self._calibration_pub = None
        self._accel_health_pub = self._accel_calibration_pub = None
        for srv in (self._reset_srv, self._calibrate_srv):
            if srv is not None:
                self.destroy_service(srv)
        self._reset_srv = self._calibrate_srv = None
        if self._event_log is not None:
            self._event_log.close()
        self._event_log = None
        self._pipeline = None
        self._policy = None
        self._calibration = None

    def _start_io(self) -> None:
        cfg = self.config
        qos = input_qos(cfg.input_qos, cfg.sample_rate)
        self._restart_diag_timer()
        tick = min(0.2, cfg.stale_timeout / 5.0)
        self._stale_seen = list(self._rx)
        now = self._now()
        self._seen_at = [now] * len(self._rx)
        self._ever = [n > 0 for n in self._rx]
        self._stale_bytes = b''
        self._stale_timer = self.create_timer(tick, self._locked(self._on_stale_tick))
        clock = self.get_clock()
        for topic, kind, channels in channel_groups(cfg):
            msgtype = conv.INPUT_TYPES[kind]
            process = self._make_process()
            if cfg.fast_io:  # raw CDR, taken by the input thread
                def decode(data, k=kind):
                    return self._decode(data, k)
                cb = fast_io.raw_input_callback(kind, channels, process, decode, clock)
                self._inputs.subscribe(msgtype, topic, cb, qos)
            else:  # plain rclpy: the executor takes them
                cb = self._guarded(message_callback(kind, channels, process, clock))
                self._subs.append(self.create_subscription(msgtype, topic, cb, qos))
        self._inputs.start()  # nothing to start without fast_io

    def _stop_io(self) -> None:
        for sub in self._inputs.clear() + self._subs:  # the input thread has ended
            self.destroy_subscription(sub)
        self._subs = []
        if self._stale_timer is not None:
            self.destroy_timer(self._stale_timer)
            self._stale_timer = None
        if self._pipeline is not None:
            with self._lock:
                try:
                    self._handle(self._pipeline.flush())
                except Exception as e:  # noqa: BLE001
                    self.get_logger().error(f'flush failed: {type(e).__name__}: {e}')

    def _locked(self, callback):
        """Run ``callback`` under the state lock (timers, on the executor's thread)."""
        lock = self._lock

        def run(*args):
            with lock:
                return callback(*args)
        return run

    def _guarded(self, callback):
        """
        Return an input callback on the executor (fast_io false).

        Under the state lock, and an exception is counted (``internal_errors``), never raised into
        the executor.
        """
        lock = self._lock

        def run(msg):
            with lock:
                try:
                    callback(msg)
                except Exception as e:  # noqa: BLE001
                    self._internal_errors += 1
                    self.get_logger().error(f'input callback: {type(e).__name__}: {e}',
                                            throttle_duration_sec=5.0)
        return run

    def destroy_node(self) -> None:
        """
        Destroy the node and its lifecycle state machine, so its DDS participant goes now.

        rclpy's LifecycleNode leaves its state machine (the ~/transition_event publisher and a
        reference to the rcl node) to the garbage collector, and the participant lives as long
        as the rcl node: in a process that goes on (tests), until a cyclic collection. Each such
        participant keeps its participant id (and ports), so the next ones take higher ids; two
        participants past the 4 that unicast discovery announces to (Fast DDS
        maxInitialPeersRange) never meet (test_node_parameters).
        """
        self._inputs.stop()
        super().destroy_node()
        self._state_machine.destroy_when_not_in_use()

    def _restart_diag_timer(self) -> None:
        if self._diag_timer is not None:
            self.destroy_timer(self._diag_timer)
        self._diag_timer = self.create_timer(
            self.config.diagnostics_period, self._locked(self._publish_diagnostics)
        )

    # ------------------------------------------------------------- data path
    def _make_process(self):
        """
        One lean closure: (sensor, stamp, value) -> pipeline -> outputs.

        A topic may carry several channels (two 3-axis IMUs as six gyros): one
        subscription, one call per channel, in sensor order. With fast_io the input
        callback reads stamp and value at their CDR offsets (fast_io.raw_input_callback):
        at 1000 Hz on six topics, building a message object per sample is most of the
        node's time (issue 5). Bytes of another layout are deserialized and go the
        message path; bytes that do not deserialize are counted (``bad_messages``) and
        dropped.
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
                self.get_logger().error(f'pipeline error on sensor {i}: {type(e).__name__}: {e}',
                                        throttle_duration_sec=5.0)
                return
            if assembler.time_jumps != jumps[0]:
                jumps[0] = assembler.time_jumps
                self.get_logger().warning(
                    f'time jumped back to {assembler.newest:.3f} s (most gyros at once): '
                    'sample-set assembly reset, no isolation',
                    throttle_duration_sec=5.0,
                )
            if results:
                handle(results)

        return process

    def _decode(self, data: bytes, kind: str):
        """Return the message of bytes the raw reader did not take, or None (counted, logged)."""
        try:
            return deserialize_message(data, conv.INPUT_TYPES[kind])
        except Exception as e:  # noqa: BLE001 - a bad message never reaches the executor
            self._bad_messages += 1
            self.get_logger().error(f'undecodable {kind} message ({len(data)} bytes) dropped: '
                                    f'{type(e).__name__}: {e}', throttle_duration_sec=5.0)
            return None

    def _output_builders(self) -> None:
        """
        fused_imu and health builders for the current body_frame_id (a live parameter).

        With fast_io rclpy's bytes from patched templates (fast_io), else message objects.
        """
        cfg = self.config
        frame, names, method = cfg.body_frame_id, list(cfg.sensor_names), cfg.method
        accel = list(cfg.accel_names)
        self._out_frame = frame
        if cfg.fast_io:
            self._fused_out = fast_io.FusedImuSerializer(frame)
            self._health_out = fast_io.HealthSerializer(names, method, frame)
            self._accel_health_out = (
                fast_io.HealthSerializer(accel, method, frame) if accel else None
            )
        else:
            self._fused_out = lambda r: conv.fused_imu_msg(r, frame)
            self._health_out = lambda r: conv.health_msg(r, names, method, frame)
            self._accel_health_out = (
                (lambda r: conv.health_msg(r, accel, method, frame)) if accel else None
            )

    def _handle(self, results) -> None:
        """Epochs -> OutputPolicy -> the publishers (under the state lock)."""
        if not results:  # the flush at deactivate may have nothing
            return
        cfg = self.config
        if cfg.body_frame_id != self._out_frame:
            self._output_builders()
        self._policy.handle(results, cfg.warn_fraction, cfg.health_decimation)

    def _publish_fused(self, r) -> None:
        self._fused_pub.publish(self._fused_out(r))

    def _publish_health(self, r) -> None:
        self._health_pub.publish(self._health_out(r))
        if self._accel_health_out is not None:  # the accelerometers' Monitor, same stamp
            self._accel_health_pub.publish(self._accel_health_out(r.accel))

    def _on_calibrated(self, stamp: float) -> None:
        """End of a calibration (in the pipeline, before the next epoch): store it."""
        store = self._calibration
        doc = store.snapshot(self._pipeline, stamp)  # both Monitors (issue 10)
        store.save(doc, background=True)
        self._policy.calibration_pending = 'calibrated'
        for monitor, param, unit in ((self._pipeline.monitor, 'noise_std', 'rad/s'),
                                     (self._pipeline.accel_monitor, 'accel_noise_std', 'm/s^2')):
            for name, configured, estimate in (
                monitor.noise_warnings if monitor is not None else ()
            ):
                self.get_logger().warning(
                    f'{name}: noise {estimate:.3g} {unit} measured, {param} {configured:.3g} '
                    f'{unit} configured (off by more than 2x)'
                )

    def _publish_calibration(self, r, source: str) -> None:
        """~/calibration (latched) for the calibration in force."""
        path = str(self._calibration.path) if self._calibration.path is not None else ''
        self._calibration_pub.publish(conv.calibration_msg(
            self._pipeline.monitor, r.stamp, source, path, self.config.body_frame_id))
        if self._pipeline.accel_monitor is not None:  # one stored calibration holds both
            self._accel_calibration_pub.publish(conv.calibration_msg(
                self._pipeline.accel_monitor, r.stamp, source, path, self.config.body_frame_id))

    def _emit_event(self, ev, fresh: bool) -> None:
        """
        Log (fsync) first, then publish: a published event is always on disk.

        A held (persisted) event is on record already: published only.
        """
        if not fresh:
            self._events_pub.publish(conv.isolation_event_msg(ev, self.config.body_frame_id))
            return
        if self._event_log is not None:
            try:
                self._event_log.append(ev)
            except Exception as e:  # noqa: BLE001
                self._log_failed(e, 'the event is published but not on disk')
        self._events_pub.publish(conv.isolation_event_msg(ev, self.config.body_frame_id))
        reason = conv.enum_text(ev.reason)
        monitor = self._pipeline.accel_monitor if ev.kind == 'accel' else self._pipeline.monitor
        who = ev.sensor_name or (f'nothing isolated ({monitor.inconsistent_reason})'
                                 if reason == 'inconsistent' else 'fault detected, not isolable')
        if ev.kind == 'accel':
            who = f'accelerometers: {who}'
        self.get_logger().warning(
            f'{reason}: {who} at '
            f'{ev.stamp:.3f} (llr {ev.llr:.3g} / B {ev.threshold:.3g}); active: '
            f"{', '.join(ev.active_sensors)}")

    def _log_failed(self, err: Exception, consequence: str) -> None:
        """
        Count a record not written.

        The set goes ERROR until a reset record is written (issue 11);
        persist_isolations cannot restore what is not on disk.
        """
        self._log_failures += 1
        self._log_unsaved += 1
        reason = getattr(err, 'strerror', None) or f'{type(err).__name__}: {err}'
        self._log_error = f'write failed: {reason}'
        self.get_logger().error(
            f'event log {self.config.event_log}: {self._log_error}; {consequence}'
        )

    def _event_log_state(self) -> str:
        """Return 'off', 'ok', or why records are (or will be) lost."""
        if self._event_log is None:
            return 'off'
        if self._log_unsaved:
            return self._log_error
        problem = self._event_log.problem()
        if problem != self._log_problem:
            self._log_problem = problem
            if problem:
                self.get_logger().error(
                    f'event log: {problem}; the next isolation will not be on disk'
                )
        return problem or 'ok'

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

    def _silent_for(self) -> list[float]:
        """
        Node-clock s since each gyro's last message.

        0 if one came since the last stale tick, inf if none ever did.
        """
        now = self._now()
        return [0.0 if n != self._stale_seen[i] else now - self._seen_at[i] if self._ever[i]
                else math.inf for i, n in enumerate(self._rx)]

    def _set_fields(self) -> dict[str, Any]:
        """Return the node's own SetState fields: messages and exceptions counted, event log."""
        log = self._event_log_state()
        persist = ('on' if log == 'ok' else 'broken') if self.config.persist_isolations else 'off'
        return {'bad_messages': self._bad_messages,
                'internal_errors': self._internal_errors + self._inputs.errors,
                'event_log': log, 'event_log_failures': self._log_failures,
                'persist_isolations': persist}

    def set_state(self) -> SetState:
        """Return the set status's state now (configured only)."""
        p = self._pipeline
        return set_state(p.monitor, self.config.method, self._policy.epochs, self._calibration,
                         incomplete_sets=p.incomplete_sets, missing_sets=p.missing_sets,
                         **self._set_fields())

    def _publish_diagnostics(self) -> None:
        """
        /diagnostics now.

        The gyro, device and set statuses while active, else the lifecycle state (and why the last
        transition failed).
        """
        state = self.lifecycle_state
        if state == 'finalized':
            return
        if state == 'active' and self._pipeline is not None:
            statuses = self._policy.statuses(self._pipeline, self.config, self._rx,
                                             self._last_stamp, self._silent_for(),
                                             self._calibration, prefix=self.get_name(),
                                             **self._set_fields())
        else:
            statuses = [lifecycle_status(self.get_name(), state, self._failure)]
        self._diag_pub.publish(to_array(self.get_clock().now().to_msg(), statuses))

    # --------------------------------------------------------------- service
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._lock:
            return self._reset(response)

    def _reset(self, response: Trigger.Response) -> Trigger.Response:
        if self._pipeline is None:
            response.success, response.message = False, 'not configured'
            return response
        self._pipeline.reset()
        self._policy.restart(readmit=True)
        newest = self._pipeline.assembler.newest
        stamp = newest if math.isfinite(newest) else self._now()
        if self._event_log is not None:
            try:
                self._event_log.append_reset(stamp)
                self._log_unsaved, self._log_error = 0, ''  # what was lost is reset now
            except Exception as e:  # noqa: BLE001
                self._log_failed(e, 'the log still holds the isolations before this reset')
        n = self.config.n_accel
        what = f'{self.config.m} gyros' + (f' and {n} accelerometers' if n else '')
        self.get_logger().info(f'reset: all {what} re-admitted, calibrating again')
        self._publish_diagnostics()
        response.success = True
        response.message = (
            f'{what} re-admitted; calibrating for {self.config.calibration_time:g} s'
        )
        return response

    def _on_calibrate(
        self, request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        with self._lock:
            if self._pipeline is None:
                response.success, response.message = False, 'not configured'
                return response
            self._pipeline.recalibrate()  # gyros and accelerometers (issue 10)
            self._policy.restart(readmit=False)
            n = int(sum(bool(a) for a in self._pipeline.monitor.active))
            what = f'the {n} active gyros'
            acc = self._pipeline.accel_monitor
            if acc is not None:
                what += f' and {int(sum(bool(a) for a in acc.active))} active accelerometers'
            self.get_logger().info(f'calibrate: calibrating again with {what}')
            self._publish_diagnostics()
            response.success = True
            path = self._calibration.path
            response.message = (f'calibrating for {self.config.calibration_time:g} s with {what}'
                                + ('' if path is None else f'; then stored in {path}'))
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
    """
    SingleThreadedExecutor; FDI_NODE_EXECUTOR=events tries rclpy's experimental EventsExecutor.

    It stays opt-in: in trials here (rclpy 7.1.6, Fast DDS) it delivered no message at all, to this
    lifecycle node, to the plain relay and to a plain node in one process, spun at 100 % CPU and
    ignored SIGTERM. With fast_io the input subscriptions are not the executor's anyway
    (fast_io.InputLoop): it runs timers, services and parameters.
    """
    if os.environ.get('FDI_NODE_EXECUTOR') == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return SingleThreadedExecutor()


def main(args: list[str] | None = None) -> int:
    """
    Console script ``fdi_node``.

    Exit code 1 when autostart's configure or activate fails (the node logs why). With fast_io the
    process-wide interpreter settings are made here (fast_io.tune_interpreter), after autostart:
    gc.freeze then covers the pipeline built at configure.
    """
    rclpy.init(args=args)
    node = FdiNode()
    rc = 0
    try:
        if not node.autostart():
            rc = 1
        else:
            if node.get_parameter('fast_io').value is True:
                fast_io.tune_interpreter()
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


if __name__ == '__main__':
    main()
