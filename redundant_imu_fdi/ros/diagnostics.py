"""
/diagnostics as a DiagnosticArray: the statuses of ``output_policy`` packed into messages.

What the statuses say (levels, messages, key-values, names) is decided in
redundant_imu_fdi/output_policy.py, without ROS, for the node and the replay alike; this
module only builds the diagnostic_msgs of them.
"""
from __future__ import annotations

from typing import Sequence

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from ..output_policy import (  # noqa: F401 - re-exported: the diagnostics' vocabulary
    accel_diagnostics, AccelDiagnostics, diagnostic_statuses, ERROR, event_channel,
    hardware_ids, OK, PREFIX, sensor_states, SensorState, set_state_of, SetState, STALE,
    Status, WARN)


def to_array(now_stamp: Time, statuses: Sequence[Status]) -> DiagnosticArray:
    """``DiagnosticArray`` of ``statuses`` stamped ``now_stamp``."""
    arr = DiagnosticArray()
    arr.header.stamp = now_stamp
    arr.status = [to_msg(s) for s in statuses]
    return arr


def to_msg(s: Status) -> DiagnosticStatus:
    st = DiagnosticStatus(level=bytes([s.level]), name=s.name, hardware_id=s.hardware_id,
                          message=s.message)
    st.values = [KeyValue(key=k, value=v) for k, v in s.values]
    return st


def diagnostic_array(now_stamp: Time, names: Sequence[str], hardware: Sequence[str],
                     sensors: Sequence[SensorState], state: SetState, config,
                     prefix: str = PREFIX,
                     accel: AccelDiagnostics | None = None) -> DiagnosticArray:
    """
    ``DiagnosticArray`` for ``now_stamp`` (output_policy.diagnostic_statuses).

    ``config`` gives warn_fraction and stale_timeout; ``accel``: the accelerometers' part.
    """
    return to_array(now_stamp, diagnostic_statuses(names, hardware, sensors, state,
                                                   config.warn_fraction, config.stale_timeout,
                                                   prefix, accel))
