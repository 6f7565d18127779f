"""
The output messages of a session, built once for the node and for ``replay``.

:class:`OutputMessages` turns what an FdiSession emits (epochs, events, calibrations, statuses)
into the messages the node publishes and the replay writes into fdi.mcap, keyed by the
output's ``~/`` name (interface.OUTPUTS). With ``fast_io`` fused_imu and health are rclpy's
bytes from patched templates (fast_io.FusedImuSerializer / HealthSerializer); otherwise message
objects, serialized by rclpy when ``serialized`` (the replay writes bytes). Events, calibrations
and /diagnostics (rare) are always message objects first.
"""
from __future__ import annotations

from typing import Any, Sequence

from rclpy.serialization import serialize_message

from . import conversions as conv
from . import fast_io
from .diagnostics import to_array


class OutputMessages:
    """Builders for one configuration's outputs (body_frame_id, names, method, fast_io)."""

    def __init__(self, cfg, serialized: bool = False) -> None:
        frame, names, method = cfg.body_frame_id, list(cfg.sensor_names), cfg.method
        accel = list(cfg.accel_names)
        self.frame = frame
        self.serialized = serialized
        if cfg.fast_io:
            self.fused = fast_io.FusedImuSerializer(frame)
            self.health = fast_io.HealthSerializer(names, method, frame)
            self.accel_health = fast_io.HealthSerializer(accel, method, frame) if accel else None
        elif serialized:
            def fused(r):
                return serialize_message(conv.fused_imu_msg(r, frame))

            def health(r):
                return serialize_message(conv.health_msg(r, names, method, frame))

            def accel_health(r):
                return serialize_message(conv.health_msg(r, accel, method, frame))

            self.fused, self.health = fused, health
            self.accel_health = accel_health if accel else None
        else:
            self.fused = lambda r: conv.fused_imu_msg(r, frame)
            self.health = lambda r: conv.health_msg(r, names, method, frame)
            self.accel_health = (
                (lambda r: conv.health_msg(r, accel, method, frame)) if accel else None
            )

    def _out(self, msg) -> Any:
        return serialize_message(msg) if self.serialized else msg

    def event(self, ev) -> Any:
        """~/isolation_events."""
        return self._out(conv.isolation_event_msg(ev, self.frame))

    def calibrations(self, result, source: str, path: str,
                     monitors: Sequence[Any]) -> list[tuple[str, Any]]:
        """(output name, message): ~/calibration, and ~/accel_calibration with accelerometers."""
        names = ('calibration', 'accel_calibration')
        return [(name, self._out(conv.calibration_msg(mon, result.stamp, source, path,
                                                      self.frame)))
                for name, mon in zip(names, monitors)]

    def diagnostics(self, stamp: float, statuses) -> Any:
        """/diagnostics stamped ``stamp`` (s; the node gives its clock, the replay data time)."""
        return self._out(to_array(conv.sec_to_stamp(stamp), statuses))
