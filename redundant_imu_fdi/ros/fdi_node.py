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

Decisions, and why:

- Lifecycle: the outputs are lifecycle publishers created at configure;
  subscriptions and the stale timer exist only while active (deactivate = stop
  listening; the pipeline keeps its state, so activate resumes; cleanup drops it).
  /diagnostics is a plain publisher that lives as long as the node, so it speaks in
  every state: while active the gyro, device and set statuses; otherwise one status
  under the set's name (output_policy.lifecycle_status): WARN unconfigured or inactive,
  ERROR when the last transition failed, with the reason.
- A ``~/change_state`` request the current state has not got (a second configure, an id
  that does not exist) is answered ``success: false`` with a WARN naming the state and the
  transition (ros/lifecycle_guard.py); rclpy would raise inside its service and end the
  process. A transition that raises returns ERROR with the exception kept (ros/lifecycle.py):
  rcl runs on_error, which drops the inputs and the pipeline, so the node's state, rcl's
  (unconfigured) and /diagnostics (ERROR: the transition, the exception, the state) agree.
- Parameter files (ros/param_files.py): checked before rclpy.init, so a missing one, one
  that is not YAML or a bare y among strings is one line on stderr and exit 2, not an
  rcl traceback. Each configure logs which node name's sections applied from which files
  (INFO) and WARNs about a file with none for this node.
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
  sensor topic rcl would refuse, fail configure with the name: a typo must not silently
  keep a default, and a bad topic must not surface as an exception at activate.
- Parameters (params_spec, declared typed by ros/parameters.py): a set is normalised in
  the pre-set callback (an integer for a double, one value for a 1|m array), checked in
  the on-set callback (ros/parameter_sets.py: the spec's type, range and choices, then the
  whole set with FdiConfig and the topic names) and takes effect in the post-set callback. Live
  parameters apply at once in any state. Structural ones are refused while active
  (reason given) and staged while unconfigured or inactive: applied at the next
  configure (cleanup, configure), never to the running pipeline, which ``self.config``
  describes. A set is refused when it makes a valid set of parameters invalid; when
  they are invalid already (a configure failed on them) it is accepted if the spec
  takes the value, so they can be fixed one at a time.
- Every isolation event is published the moment the Monitor decides it, before the
  reconfiguration that follows (session.FdiSession, Monitor.on_isolated), and written to
  the event log before it is published (fsynced on the log's own thread right after); a
  failing log never holds back the event, and is loud: the set status goes ERROR with the
  reason, ``event_log_failures`` counts the lost records and ``persist_isolations`` reads
  broken, until a reset record is written: persist_isolations cannot restore what is not on
  disk. The log is also probed at every
  /diagnostics (EventLog.problem), so an unwritable log shows before the next event.
- On the input thread only what decides runs: the epochs, the statuses of a /diagnostics array
  due at once, the event's log record and its publication. Its log lines and the building and
  publishing of those arrays run on the executor thread, in order (ros/deferred.py): each cost
  more than an epoch, and at an isolation they held up the deciding sample and the sets after
  it. Lines and arrays of any other thread go out at once, after the deferred ones.
- With persist_isolations the sensors logged since the last reset are isolated again at
  configure (reason "persisted", not logged a second time). The event is published with
  the first epoch and stamped with its stamp: data time, like every other event (at
  configure there is no data time yet; the node clock may be another time base).
- ~/reset (ros/services.py) re-admits all sensors, calibrates again and appends a reset
  record to the log, stamped with the newest accepted sample stamp (a held bad stamp never
  counts).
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
- STALE is node-clock silence (ros/silence.py): a gyro with a message since the last stale
  tick is not silent, whatever the time since the tick before.
- Accelerometers (``accel_*``): an accelerometer on a gyro's Imu topic is read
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

from collections.abc import Sequence
import math
import os
import sys
import threading
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from . import fast_io
from . import param_files
from . import parameter_sets
from .deferred import DeferredWork
from .diagnostics import to_array
from .lifecycle import TransitionRecord
from .lifecycle_guard import guard_change_state
from .names import check_topics
from .parameters import NodeParameters
from .publishers import NodeOutputs, OutputPublishers
from .services import NodeServices
from .silence import SilenceWatch
from .subscriptions import NodeInputs
from ..config import ConfigError, FdiConfig, unknown_parameters_error
from ..interface import NODE_NAME
from ..output_policy import lifecycle_status, OutputPolicy, SetState
from ..session import FdiSession

RCLError = _rclpy.RCLError

#: /diagnostics period before a configure has validated diagnostics_period, s.
DEFAULT_DIAGNOSTICS_PERIOD = 1.0


class FdiNode(LifecycleNode):
    """
    The lifecycle node: the parts below, composed; each transition builds or drops some.

    configure: the session (pipeline, policy, event log, stored calibration, counters), the
    publishers (publishers.py) and services (services.py); activate: the inputs
    (subscriptions.py) and the silence watch (silence.py); every state: the parameters
    (parameters.py, parameter_sets.py), /diagnostics, the deferred work (deferred.py) and the
    transition record (lifecycle.py).
    """

    def __init__(self, argv: Sequence[str] | None = None, **kwargs: Any) -> None:
        """
        Declare the parameters; nothing is built before configure.

        ``argv``: the process arguments rclpy.init read, for the parameter files configure
        reports (param_files.sources_report); main() passes them.
        """
        super().__init__(NODE_NAME, **kwargs)
        self._argv = None if argv is None else [*argv, *(kwargs.get('cli_args') or ())]
        # a transition the current state has not got: success false and a WARN, never an
        # RCLError out of rclpy's service callback (which ends the process)
        guard_change_state(self, lambda text: self.get_logger().warning(text))
        self._record = TransitionRecord()
        self._params = NodeParameters(self)  # declared typed, from params_spec
        self.config: FdiConfig | None = None
        # the input thread (fast_io.InputLoop) and the executor's callbacks change the
        # state below under this lock
        self._lock = threading.Lock()
        self._inputs = NodeInputs(self, self._lock)
        self._session: FdiSession | None = None  # configure .. cleanup
        self._output_pubs: OutputPublishers | None = None
        self._trigger_services: NodeServices | None = None
        self._stale_timer = None  # activate .. deactivate: node-clock silence (STALE)
        self._silence = SilenceWatch()
        # every state: /diagnostics, a plain publisher (it must speak while unconfigured)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # the input thread's log lines and /diagnostics arrays, run by the executor (deferred.py)
        self._wake = self.create_guard_condition(lambda: self._deferred.run())
        self._deferred = DeferredWork(wake=self._wake.trigger, on_error=lambda text: (
            self.get_logger().error(f'deferred output failed: {text}')))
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

    @property
    def lifecycle_state(self) -> str:
        """Return the state the node reports: unconfigured, inactive, active or finalized."""
        return self._record.state

    @property
    def config_error(self) -> ConfigError | None:
        """Return why the last configure (or activate) failed; None after one succeeded."""
        return self._record.config_error

    @property
    def session(self) -> FdiSession | None:
        """Return the running FdiSession while configured, else None."""
        return self._session

    @property
    def _pipeline(self):
        """Return the session's pipeline (None while unconfigured)."""
        return self._session.pipeline if self._session is not None else None

    @property
    def _policy(self) -> OutputPolicy | None:
        """Return the session's output policy (None while unconfigured)."""
        return self._session.policy if self._session is not None else None

    def gyro_set_state(self) -> SetState:
        """Return the gyro set status's state now (configured only)."""
        return self._session.gyro_set_state()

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
            self._report_parameter_sources()
        except Exception as e:  # noqa: BLE001 - a report, never a reason to fail configure
            self.get_logger().warning(f'parameter sources not reported: {type(e).__name__}: {e}')
        try:
            unknown = self._unknown_overrides()
            if unknown:  # a typo in a parameter file would silently keep the default
                raise unknown_parameters_error(unknown)
            self.config = FdiConfig.from_mapping(self._parameter_mapping())
            check_topics(self.config, self.get_name(), self.get_namespace())
            for text in self.config.notices():  # valid, not done as given (block_time)
                self.get_logger().warning(text)
            self._build()
        except ConfigError as e:
            return self._failed('configure', e)
        except Exception as e:  # noqa: BLE001 - a failed configure must not kill the process
            return self._failed('configure', ConfigError('parameters', f'{type(e).__name__}: {e}'))
        self._record.succeeded('inactive')
        b = self._pipeline.monitor.threshold
        threshold = (f'threshold {b:.4g}' if math.isfinite(b) else
                     'threshold designed after calibration (noise estimated from the data)')
        self.get_logger().info(
            f'configured: {self.config.m} gyros, {self.config.n_accel} accelerometers, '
            f'method {self.config.method}, {threshold}, {self.config.sample_rate:g} Hz')
        self._publish_diagnostics()
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            ret = super().on_activate(state)  # activates the lifecycle publishers
            self._start_io()
        except Exception as e:  # noqa: BLE001 - on_error makes the state tell the truth
            return self._raise_to_on_error('activate', e)
        with self._lock:
            self._record.succeeded('active')
            self._publish_diagnostics()
        return ret

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._stop_io()
            self._record.state = 'inactive'
            ret = super().on_deactivate(state)
        except Exception as e:  # noqa: BLE001
            return self._raise_to_on_error('deactivate', e)
        self._publish_diagnostics()
        return ret

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._teardown_build()
        except Exception as e:  # noqa: BLE001
            return self._raise_to_on_error('cleanup', e)
        self._record.state, self._record.failure = 'unconfigured', ''
        self._publish_diagnostics()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._stop_io()
            self._teardown_build()
        except Exception as e:  # noqa: BLE001
            return self._raise_to_on_error('shutdown', e)
        self._deferred.run()  # before the state says finalized (no /diagnostics after it)
        self._record.state = 'finalized'
        return TransitionCallbackReturn.SUCCESS

    def _raise_to_on_error(self, transition: str, err: Exception) -> TransitionCallbackReturn:
        """Keep why ``transition`` raised (TransitionRecord.raised); rcl then runs on_error."""
        self._record.raised(transition, err, self.get_logger().error)
        return TransitionCallbackReturn.ERROR

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """
        After a transition raised: drop what was built and say so; rcl goes to unconfigured.

        The node's own state, ``lifecycle_state`` and /diagnostics (ERROR, the reason) then
        agree with rcl's. If even the teardown raises, FAILURE: rcl finalizes the node.
        """
        try:
            self._stop_io()
            self._teardown_build()
        except Exception as e:  # noqa: BLE001
            self._record.lost(state.label, e, self.get_logger().error)
            return TransitionCallbackReturn.FAILURE
        self._record.recovered(state.label, self.get_logger().error)
        self._publish_diagnostics()
        return TransitionCallbackReturn.SUCCESS

    def _failed(self, transition: str, err: ConfigError) -> TransitionCallbackReturn:
        """Fail a transition: logged, nothing of it left, the reason on /diagnostics."""
        self._record.failed(transition, err, self.get_logger().error)
        self._teardown_build()
        self._publish_diagnostics()
        return TransitionCallbackReturn.FAILURE

    def _report_parameter_sources(self) -> None:
        """Log which node name's parameters apply, from which files (param_files)."""
        logger = self.get_logger()
        for level, text in param_files.sources_report(
                self.get_fully_qualified_name(), self._argv, len(self._parameter_overrides)):
            if level == 'warning':
                logger.warning(text)
            else:
                logger.info(text)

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
        """Build the session (pipeline, policy, event log, calibration), publishers, services."""
        cfg = self.config
        outputs = NodeOutputs(lambda: self._output_pubs, self._publish_statuses, self._deferred,
                              self._inputs.is_current, self.get_logger())
        self._session = session = FdiSession(
            cfg, outputs, prefix=self.get_name(),
            silence=lambda stamp: self._silent_for(), now=self._now, compiled_as='the node',
            input_errors=lambda: self._inputs.errors, background_designs=True)
        self._output_pubs = OutputPublishers(self, cfg)
        session.load_calibration()  # before persisted isolations are restored
        session.restore_isolations()
        self._trigger_services = NodeServices(self, lambda: self._session, self._lock,
                                              self._publish_diagnostics)

    def _teardown_build(self) -> None:
        if self._output_pubs is not None:
            self._output_pubs.destroy()
        self._output_pubs = None
        if self._trigger_services is not None:
            self._trigger_services.destroy()
        self._trigger_services = None
        if self._session is not None:
            self._session.close()
        self._session = None

    def _start_io(self) -> None:
        """Activate: the /diagnostics period, the silence watch and the inputs."""
        cfg = self.config
        self._restart_diag_timer()
        self._silence.start(self._session.received, self._now())
        tick = min(0.2, cfg.stale_timeout / 5.0)
        self._stale_timer = self.create_timer(tick, self._locked(self._on_stale_tick))
        self._inputs.subscribe(cfg, self._session)

    def _stop_io(self) -> None:
        self._inputs.unsubscribe()
        if self._stale_timer is not None:
            self.destroy_timer(self._stale_timer)
            self._stale_timer = None
        if self._session is not None:
            with self._lock:
                try:
                    self._session.flush()
                except Exception as e:  # noqa: BLE001
                    self.get_logger().error(f'flush failed: {type(e).__name__}: {e}')

    def _locked(self, callback):
        """Run ``callback`` under the state lock (timers, on the executor's thread)."""
        lock = self._lock

        def run(*args):
            with lock:
                return callback(*args)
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
        self._deferred.run()  # the input thread's last lines
        super().destroy_node()
        self._state_machine.destroy_when_not_in_use()

    # ------------------------------------------------------------ diagnostics
    def _restart_diag_timer(self) -> None:
        if self._diag_timer is not None:
            self.destroy_timer(self._diag_timer)
        self._diag_timer = self.create_timer(
            self.config.diagnostics_period, self._locked(self._publish_diagnostics)
        )

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_stale_tick(self) -> None:
        if self._silence.tick(self._session.received, self._now(), self.config.stale_timeout):
            self._publish_diagnostics()

    def _silent_for(self) -> list[float]:
        """Node-clock s since each channel's last message (silence.SilenceWatch.silent_for)."""
        return self._silence.silent_for(self._session.received, self._now())

    def _publish_diagnostics(self) -> None:
        """
        /diagnostics now.

        The gyro, device and set statuses while active, else the lifecycle state (and why the last
        transition failed).
        """
        self._deferred.run()  # older arrays and lines of the input thread first
        state = self.lifecycle_state
        if state == 'finalized':
            return
        if state == 'active' and self._session is not None:
            statuses = self._session.statuses(self._silent_for())
        else:
            statuses = [lifecycle_status(self.get_name(), state, self._record.failure)]
        self._diag_pub.publish(to_array(self.get_clock().now().to_msg(), statuses))

    def _publish_statuses(self, statuses) -> None:
        """/diagnostics of the session's ``statuses`` (computed in their epoch), stamped now."""
        if self.lifecycle_state != 'finalized':
            self._diag_pub.publish(to_array(self.get_clock().now().to_msg(), statuses))

    # ------------------------------------------------------------ parameters
    def _on_set_parameters(self, params) -> SetParametersResult:
        """Validate a set (the on-set callback, parameter_sets.set_refusal)."""
        why = parameter_sets.set_refusal(
            self._params, params, self.lifecycle_state == 'active',
            self.config if self._pipeline is not None else None,
            self.get_name(), self.get_namespace())
        if why is not None:
            return SetParametersResult(successful=False, reason=str(why))
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, params) -> None:
        """
        Apply a set (the post-set callback).

        Live changes reach the running config at once; structural ones are staged (the
        parameters hold them until the next configure).
        """
        self._params.accepted(params)
        live, staged = parameter_sets.live_and_staged(params)
        if self._pipeline is None:
            return  # nothing runs: the next configure reads every parameter
        if live:
            with self._lock:
                old, self.config = self.config, self.config.replace(**live)
                self._session.config = self.config
                if self.config.body_frame_id != old.body_frame_id:
                    self._output_pubs.reconfigure(self.config)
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

    Exit code 1 when autostart's configure or activate fails (the node logs why); 2 with one line
    on stderr when a parameter file is missing, not YAML or refused by rcl (param_files). With
    fast_io the process-wide interpreter settings are made here (fast_io.tune_interpreter), after
    autostart: gc.freeze then covers the pipeline built at configure.
    """
    argv = sys.argv if args is None else list(args)
    try:
        for path in param_files.params_files(argv):
            param_files.check_file(path)
        rclpy.init(args=args)
    except (param_files.ParamFileError, RCLError) as e:
        print(f'fdi_node: error: {param_files.rcl_one_line(e)}', file=sys.stderr)
        sys.exit(2)
    node = FdiNode(argv)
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
