"""
Messages <-> numbers for the node and the offline replay (no node state here).

Inputs give ``(stamp_s, value)``; outputs are built from a core ``EpochResult`` or
``IsolationEvent``. The offline replay serializes the same messages into an MCAP with
``rclpy.serialization``, so what a bag holds and what the node publishes are identical.
The raw-CDR readers and the template serializers of the same messages are in
``fast_io``.
"""
from __future__ import annotations

import array
import math
from typing import Any, Callable, Sequence

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped
import numpy as np
from redundant_imu_fdi_msgs.msg import FdiCalibration, FdiHealth, IsolationEvent
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64

from ..output_policy import enum_text

#: sensor_types value -> message class.
INPUT_TYPES: dict[str, type] = {'imu': Imu, 'vector3_stamped': Vector3Stamped, 'float64': Float64}
#: sensor_types whose stamp is the arrival time given by the caller (the weakest option:
#: transport delay and jitter enter the sample-set assembly).
ARRIVAL_STAMPED = frozenset({'float64'})

REASON_CODES: dict[str, int] = {
    'sprt': IsolationEvent.REASON_SPRT,
    'timeout': IsolationEvent.REASON_TIMEOUT,
    'invalid_data': IsolationEvent.REASON_INVALID_DATA,
    'detected_not_isolable': IsolationEvent.REASON_DETECTED_NOT_ISOLABLE,
    # re-isolated at start from the event log (persist_isolations)
    'persisted': IsolationEvent.REASON_PERSISTED,
    # its stamps stayed off the consensus of the other sensors (core.assembly rule 2)
    'clock': IsolationEvent.REASON_CLOCK,
    # more alarms than one fault explains (core/decision.py): nothing isolated
    'inconsistent': IsolationEvent.REASON_INCONSISTENT,
}
CAPABILITY_CODES: dict[str, int] = {
    'isolation': IsolationEvent.CAPABILITY_ISOLATION,
    'detection_only': IsolationEvent.CAPABILITY_DETECTION_ONLY,
    'none': IsolationEvent.CAPABILITY_NONE,
}

NO_DATA = np.array([-1.0, 0, 0, 0, 0, 0, 0, 0, 0])  # REP-145: element 0 = -1 means "not provided"


def stamp_to_sec(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def sec_to_stamp(t: float) -> Time:
    """Float seconds -> builtin Time (rounded to the ns); non-finite or negative -> zero."""
    if not math.isfinite(t) or t <= 0.0:
        return Time()
    ns = round(t * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def imu_sample(msg: Imu, field: str = 'x') -> tuple[float, float]:
    """One gyro channel of an Imu: ``angular_velocity.<field>`` at the header stamp."""
    st = msg.header.stamp
    return st.sec + st.nanosec * 1e-9, getattr(msg.angular_velocity, field)


def vector3_sample(msg: Vector3Stamped, field: str = 'x') -> tuple[float, float]:
    st = msg.header.stamp
    return st.sec + st.nanosec * 1e-9, getattr(msg.vector, field)


def float64_sample(msg: Float64, arrival_s: float) -> tuple[float, float]:
    """Float64 carries no stamp: the caller's arrival time is used."""
    return arrival_s, msg.data


def sample_extractor(kind: str, field: str = 'x') -> Callable[..., tuple[float, float]]:
    """``fn(msg[, arrival_s]) -> (stamp_s, value)`` for a sensor_types entry."""
    if kind == 'imu':
        return lambda msg: imu_sample(msg, field)
    if kind == 'vector3_stamped':
        return lambda msg: vector3_sample(msg, field)
    if kind == 'float64':
        return float64_sample
    raise ValueError(
        f'sensor_types: unknown message type {kind!r} (expected one of {sorted(INPUT_TYPES)})'
    )


def fused_imu_msg(result, frame_id: str, out: Imu | None = None) -> Imu:
    """
    sensor_msgs/Imu with the fused angular velocity (rad/s) and its covariance.

    Orientation is not provided (covariance[0] = -1). With fewer than 3 usable sensors
    the rate is NaN and the rate covariance is marked -1 too. Linear acceleration: the
    fused specific force at the body origin (m/s^2) and its covariance when the result
    carries the accelerometers' (``result.accel``); without accelerometers it
    is not provided (0, covariance[0] = -1, as before); with accelerometers but none
    fused this epoch (held: no fused gyro rate; fewer than 3 usable) NaN, covariance[0]
    = -1 (not 0: a reader that skips the covariance must not see free fall).
    ``out`` lets a caller reuse one message (the publish path serializes it at once).
    """
    msg = out if out is not None else Imu()
    msg.header.stamp = sec_to_stamp(result.stamp)
    msg.header.frame_id = frame_id
    w = result.fused_rate
    av = msg.angular_velocity
    av.x, av.y, av.z = float(w[0]), float(w[1]), float(w[2])
    cov = np.asarray(result.fused_covariance, dtype=float).reshape(9)
    msg.angular_velocity_covariance = cov if np.all(np.isfinite(cov)) else NO_DATA
    msg.orientation_covariance[0] = -1.0
    f, fcov = accel_fields(result)
    la = msg.linear_acceleration
    la.x, la.y, la.z = f
    msg.linear_acceleration_covariance = fcov
    return msg


def accel_fields(result) -> tuple[tuple[float, float, float], np.ndarray]:
    """
    Return (linear_acceleration, its covariance (9,)) of ~/fused_imu for ``result``.

    The fused_imu_msg rule: the accelerometers' fused specific force, or (0, 0, 0) /
    (NaN, NaN, NaN) with covariance[0] = -1 (no accelerometers / none fused).
    """
    acc = getattr(result, 'accel', None)
    if acc is None:
        return (0.0, 0.0, 0.0), NO_DATA
    f = np.asarray(acc.fused_rate, dtype=float)
    if not np.isfinite(f).all():
        return (math.nan, math.nan, math.nan), NO_DATA
    cov = np.asarray(acc.fused_covariance, dtype=float).reshape(9)
    return (float(f[0]), float(f[1]), float(f[2])), (cov if np.isfinite(cov).all() else NO_DATA)


def health_msg(result, names: Sequence[str], method: str, frame_id: str = '') -> FdiHealth:
    """``FdiHealth`` of one epoch (arrays in the order of ``names``)."""
    msg = FdiHealth()
    msg.header.stamp = sec_to_stamp(result.stamp)
    msg.header.frame_id = frame_id
    msg.mode = enum_text(result.mode)
    msg.method = method
    msg.threshold = float(result.threshold)
    msg.names = list(names)
    msg.llr = np.asarray(result.llr, dtype=float)
    msg.parity = np.asarray(result.parity, dtype=float)
    msg.modified_parity = np.asarray(result.modified_parity, dtype=float)
    msg.controlled_parity = np.asarray(result.controlled_parity, dtype=float)
    msg.active = [bool(a) for a in result.active]
    msg.present = [bool(p) for p in result.present]
    return msg


def isolation_event_msg(event, frame_id: str = '') -> IsolationEvent:
    """``IsolationEvent`` from a core IsolationEvent (reason / capability as codes and text)."""
    msg = IsolationEvent()
    msg.header.stamp = sec_to_stamp(event.stamp)
    msg.header.frame_id = frame_id
    msg.sensor_kind = getattr(event, 'kind', 'gyro')
    msg.sensor_index = int(event.sensor_index)
    msg.sensor_name = event.sensor_name if event.sensor_index >= 0 else ''
    msg.device = event.device
    reason = enum_text(event.reason)
    msg.reason = REASON_CODES[reason]
    msg.reason_text = reason
    msg.llr = float(event.llr) if math.isfinite(event.llr) else 0.0
    msg.threshold = float(event.threshold)
    msg.threshold_source = getattr(event, 'threshold_source', 'exact')
    msg.test = getattr(event, 'test', '')
    msg.onset = sec_to_stamp(event.onset_stamp)
    msg.active_sensors = list(event.active_sensors)
    capability = enum_text(event.capability)
    msg.capability = CAPABILITY_CODES[capability]
    msg.capability_text = capability
    return msg


def calibration_msg(
    monitor, stamp: float, source: str, file: str = '', frame_id: str = ''
) -> FdiCalibration:
    """
    Build the ``FdiCalibration`` of the calibration in force in ``monitor``.

    Noise estimated, configured and in use, the 2x warnings, the motion model, sensitivity
    and B.
    """
    from redundant_imu_fdi.core.monitor import geometry_digest

    msg = FdiCalibration()
    msg.header.stamp = sec_to_stamp(stamp)
    msg.header.frame_id = frame_id
    msg.source = source
    msg.file = file
    msg.digest = geometry_digest(monitor.names, monitor.geometry0.axes)
    msg.names = list(monitor.names)
    msg.noise_estimate = np.asarray(monitor.noise_estimate, dtype=float)
    msg.noise_configured = np.asarray(monitor.config.noise_std, dtype=float)
    msg.noise_std = np.asarray(monitor.noise_std, dtype=float)
    warned = {w[0] for w in monitor.noise_warnings}
    msg.noise_warning = [n in warned for n in monitor.names]
    c_w, c_a = monitor.motion_coefficients
    msg.motion_rate_coefficient = float(c_w)
    msg.motion_acceleration_coefficient = float(c_a)
    msg.sensitivity = float(monitor.sensitivity)
    msg.threshold = float(monitor.threshold)
    return msg


def parameter_value(v: Any) -> Any:
    """ROS parameter value -> what FdiConfig.from_mapping takes (arrays as lists)."""
    if isinstance(v, (array.array, tuple)):
        return list(v)
    if hasattr(v, 'tolist'):
        return v.tolist()
    return v
