"""
The node's outputs: its lifecycle publishers, and the session's output interface on them.

:class:`OutputPublishers` creates the publishers of one configuration at configure (the
accelerometers' topics only with accelerometers) and destroys them at cleanup;
:class:`NodeOutputs` is what the FdiSession emits to (session.SessionOutputs): each output goes
to its publisher as OutputMessages builds it. Log lines and /diagnostics arrays from the input
thread are handed to the executor (deferred.py): each costs more than an epoch.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from redundant_imu_fdi_msgs.msg import FdiCalibration, FdiHealth, IsolationEvent
from sensor_msgs.msg import Imu

from .deferred import DeferredWork
from .outputs import OutputMessages

#: ~/isolation_events: every event, kept for a late subscriber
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
#: History depth of ~/fused_imu and ~/health: the input thread can emit several epochs in one
#: burst, and a reliable subscriber must not lose any of them to a short history.
OUTPUT_DEPTH = 100


class OutputPublishers:
    """The lifecycle publishers of one configuration and the message builders for it."""

    def __init__(self, node: Any, cfg) -> None:
        self._node = node
        self.messages = OutputMessages(cfg)
        self.fused = self.health = self.events = self.calibration = None
        self.accel_health = self.accel_calibration = None
        create = node.create_lifecycle_publisher
        try:
            self.fused = create(Imu, '~/fused_imu', OUTPUT_DEPTH)
            self.health = create(FdiHealth, '~/health', OUTPUT_DEPTH)
            self.events = create(IsolationEvent, '~/isolation_events', EVENTS_QOS)
            self.calibration = create(FdiCalibration, '~/calibration', CALIBRATION_QOS)
            if cfg.n_accel:  # the accelerometers' Monitor: the same messages, topics of their own
                self.accel_health = create(FdiHealth, '~/accel_health', OUTPUT_DEPTH)
                self.accel_calibration = create(FdiCalibration, '~/accel_calibration',
                                                CALIBRATION_QOS)
        except Exception:
            self.destroy()  # none of them left behind
            raise

    def reconfigure(self, cfg) -> None:
        """Build the messages for ``cfg`` (a live change of body_frame_id)."""
        self.messages = OutputMessages(cfg)

    def destroy(self) -> None:
        """Destroy every publisher (cleanup, a failed transition)."""
        for pub in (self.fused, self.health, self.events, self.calibration,
                    self.accel_health, self.accel_calibration):
            if pub is not None:
                self._node.destroy_lifecycle_publisher(pub)
        self.fused = self.health = self.events = self.calibration = None
        self.accel_health = self.accel_calibration = None


class NodeOutputs:
    """
    The session's outputs (session.SessionOutputs): the node's publishers and logger.

    ``publishers()``: the OutputPublishers in force; ``publish_diagnostics(statuses)`` builds and
    publishes a /diagnostics array; ``on_input_thread()``: True on the input thread, whose log
    lines and arrays ``deferred`` hands to the executor.
    """

    def __init__(self, publishers: Callable[[], OutputPublishers],
                 publish_diagnostics: Callable[[Any], None], deferred: DeferredWork,
                 on_input_thread: Callable[[], bool], logger: Any) -> None:
        self._pubs = publishers
        self._publish = publish_diagnostics
        self._deferred = deferred
        self._on_input_thread = on_input_thread
        self._logger = logger

    def fused(self, r) -> None:
        pubs = self._pubs()
        pubs.fused.publish(pubs.messages.fused(r))

    def health(self, r) -> None:
        pubs = self._pubs()
        pubs.health.publish(pubs.messages.health(r))
        if r.accel is not None:  # the accelerometers' Monitor, same stamp
            pubs.accel_health.publish(pubs.messages.accel_health(r.accel))

    def event(self, ev) -> None:
        pubs = self._pubs()
        pubs.events.publish(pubs.messages.event(ev))

    def calibration(self, r, source: str, path: str, monitors) -> None:
        pubs = self._pubs()
        by_name = {'calibration': pubs.calibration, 'accel_calibration': pubs.accel_calibration}
        for name, msg in pubs.messages.calibrations(r, source, path, monitors):
            by_name[name].publish(msg)

    def diagnostics(self, stamp: float, statuses) -> None:
        # the statuses are this epoch's; building and publishing them is the executor's
        self._now_or_later(self._publish, statuses)

    def log(self, level: str, text: str) -> None:
        self._now_or_later(self._log, level, text)

    def _now_or_later(self, fn, *args) -> None:
        """
        ``fn(*args)`` on the executor: deferred from the input thread (deferred.py), else now.

        Now only after what was deferred before it, so lines and arrays keep their order.
        """
        if self._on_input_thread():
            self._deferred.defer(fn, *args)
        else:
            self._deferred.run()
            fn(*args)

    def _log(self, level: str, text: str) -> None:
        # one call site per severity: rclpy refuses two severities from one call site
        logger = self._logger
        if level == 'error':
            logger.error(text)
        elif level == 'warning':
            logger.warning(text)
        elif level == 'info':
            logger.info(text)
        else:
            logger.debug(text)
