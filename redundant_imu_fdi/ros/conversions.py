"""Messages <-> numbers for the node and the offline replay (no node state here).

Inputs give ``(stamp_s, value)``; outputs are built from a core ``EpochResult`` or
``IsolationEvent``. The offline replay serializes the same messages into an MCAP with
``rclpy.serialization``, so what a bag holds and what the node publishes are identical.
"""
from __future__ import annotations

import array
import math
import struct
from typing import Any, Callable, Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64

from redundant_imu_fdi_msgs.msg import FdiCalibration, FdiHealth, IsolationEvent

#: sensor_types value -> message class.
INPUT_TYPES: dict[str, type] = {"imu": Imu, "vector3_stamped": Vector3Stamped, "float64": Float64}
#: sensor_types whose stamp is the arrival time given by the caller (the weakest option:
#: transport delay and jitter enter the sample-set assembly).
ARRIVAL_STAMPED = frozenset({"float64"})

REASON_CODES: dict[str, int] = {
    "sprt": IsolationEvent.REASON_SPRT,
    "timeout": IsolationEvent.REASON_TIMEOUT,
    "invalid_data": IsolationEvent.REASON_INVALID_DATA,
    "detected_not_isolable": IsolationEvent.REASON_DETECTED_NOT_ISOLABLE,
    # re-isolated at start from the event log (persist_isolations)
    "persisted": IsolationEvent.REASON_PERSISTED,
    # its stamps stayed off the consensus of the other sensors (core.assembly rule 2)
    "clock": IsolationEvent.REASON_CLOCK,
    # more alarms than one fault explains (core/decision.py): nothing isolated
    "inconsistent": IsolationEvent.REASON_INCONSISTENT,
}
CAPABILITY_CODES: dict[str, int] = {
    "isolation": IsolationEvent.CAPABILITY_ISOLATION,
    "detection_only": IsolationEvent.CAPABILITY_DETECTION_ONLY,
    "none": IsolationEvent.CAPABILITY_NONE,
}

_NO_DATA = np.array([-1.0, 0, 0, 0, 0, 0, 0, 0, 0])  # REP-145: element 0 = -1 means "not provided"


def stamp_to_sec(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def sec_to_stamp(t: float) -> Time:
    """Float seconds -> builtin Time (rounded to the ns); non-finite or negative -> zero."""
    if not math.isfinite(t) or t <= 0.0:
        return Time()
    ns = round(t * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def imu_sample(msg: Imu, field: str = "x") -> tuple[float, float]:
    """One gyro channel of an Imu: ``angular_velocity.<field>`` at the header stamp."""
    st = msg.header.stamp
    return st.sec + st.nanosec * 1e-9, getattr(msg.angular_velocity, field)


def vector3_sample(msg: Vector3Stamped, field: str = "x") -> tuple[float, float]:
    st = msg.header.stamp
    return st.sec + st.nanosec * 1e-9, getattr(msg.vector, field)


def float64_sample(msg: Float64, arrival_s: float) -> tuple[float, float]:
    """Float64 carries no stamp: the caller's arrival time is used."""
    return arrival_s, msg.data


def sample_extractor(kind: str, field: str = "x") -> Callable[..., tuple[float, float]]:
    """``fn(msg[, arrival_s]) -> (stamp_s, value)`` for a sensor_types entry."""
    if kind == "imu":
        return lambda msg: imu_sample(msg, field)
    if kind == "vector3_stamped":
        return lambda msg: vector3_sample(msg, field)
    if kind == "float64":
        return float64_sample
    raise ValueError(f"sensor_types: unknown message type {kind!r} (expected one of {sorted(INPUT_TYPES)})")


def fused_imu_msg(result, frame_id: str, out: Imu | None = None) -> Imu:
    """sensor_msgs/Imu with the fused angular velocity (rad/s) and its covariance.

    Orientation is not provided (covariance[0] = -1). With fewer than 3 usable sensors
    the rate is NaN and the rate covariance is marked -1 too. Linear acceleration: the
    fused specific force at the body origin (m/s^2) and its covariance when the result
    carries the accelerometers' (``result.accel``, issue 10); without accelerometers it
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
    msg.angular_velocity_covariance = cov if np.all(np.isfinite(cov)) else _NO_DATA
    msg.orientation_covariance[0] = -1.0
    f, fcov = accel_fields(result)
    la = msg.linear_acceleration
    la.x, la.y, la.z = f
    msg.linear_acceleration_covariance = fcov
    return msg


def accel_fields(result) -> tuple[tuple[float, float, float], np.ndarray]:
    """(linear_acceleration, its covariance (9,)) of ~/fused_imu for ``result``
    (fused_imu_msg's rule): the accelerometers' fused specific force, or (0, 0, 0) /
    (NaN, NaN, NaN) with covariance[0] = -1 (no accelerometers / none fused)."""
    acc = getattr(result, "accel", None)
    if acc is None:
        return (0.0, 0.0, 0.0), _NO_DATA
    f = np.asarray(acc.fused_rate, dtype=float)
    if not np.isfinite(f).all():
        return (math.nan, math.nan, math.nan), _NO_DATA
    cov = np.asarray(acc.fused_covariance, dtype=float).reshape(9)
    return (float(f[0]), float(f[1]), float(f[2])), (cov if np.isfinite(cov).all() else _NO_DATA)


def health_msg(result, names: Sequence[str], method: str, frame_id: str = "") -> FdiHealth:
    """FdiHealth of one epoch (arrays in the order of ``names``)."""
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


def isolation_event_msg(event, frame_id: str = "") -> IsolationEvent:
    """IsolationEvent from a core IsolationEvent (reason / capability as codes and text)."""
    msg = IsolationEvent()
    msg.header.stamp = sec_to_stamp(event.stamp)
    msg.header.frame_id = frame_id
    msg.sensor_kind = getattr(event, "kind", "gyro")
    msg.sensor_index = int(event.sensor_index)
    msg.sensor_name = event.sensor_name if event.sensor_index >= 0 else ""
    msg.device = event.device
    reason = enum_text(event.reason)
    msg.reason = REASON_CODES[reason]
    msg.reason_text = reason
    msg.llr = float(event.llr) if math.isfinite(event.llr) else 0.0
    msg.threshold = float(event.threshold)
    msg.onset = sec_to_stamp(event.onset_stamp)
    msg.active_sensors = list(event.active_sensors)
    capability = enum_text(event.capability)
    msg.capability = CAPABILITY_CODES[capability]
    msg.capability_text = capability
    return msg


def calibration_msg(monitor, stamp: float, source: str, file: str = "", frame_id: str = "") -> FdiCalibration:
    """FdiCalibration of the calibration in force in ``monitor`` (noise estimated,
    configured and in use, the 2x warnings, the motion model, sensitivity and B)."""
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


def enum_text(value) -> str:
    """Enum (str subclass) or str -> its string value (a core Mode, Capability or reason)."""
    return getattr(value, "value", value)


def parameter_value(v: Any) -> Any:
    """ROS parameter value -> what FdiConfig.from_mapping takes (arrays as lists)."""
    if isinstance(v, (array.array, tuple)):
        return list(v)
    if hasattr(v, "tolist"):
        return v.tolist()
    return v


# --- serialized outputs for the offline replay ---------------------------------------
# The replay writes one fused_imu and one health message per epoch. Building the message
# objects and serializing them with rclpy is most of its time, so each is serialized once
# as a template with the layout-defining strings fixed (frame id, mode, method, names)
# and then patched at its fixed byte offsets (CDR, XCDR1: alignment relative to the
# payload after the 4-byte encapsulation header). The bytes are rclpy's bytes: test
# test_replay_serializers compares them with serialize_message of the message objects.

def _align(pos: int, n: int) -> int:
    return (pos + n - 1) & ~(n - 1)


def _cdr_string_end(buf: bytes, pos: int) -> int:
    """Payload offset just past the CDR string at payload offset ``pos`` (aligned)."""
    pos = _align(pos, 4)
    return pos + 4 + _U32.unpack_from(buf, 4 + pos)[0]


def _stamp_fields(t: float) -> tuple[int, int]:
    """sec_to_stamp's (sec, nanosec) without the message."""
    if not math.isfinite(t) or t <= 0.0:
        return 0, 0
    ns = round(t * 1e9)
    return ns // 1_000_000_000, ns % 1_000_000_000


_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_D = struct.Struct("<d")
_D3 = struct.Struct("<3d")


class FusedImuSerializer:
    """``serialize_message(fused_imu_msg(result, frame_id))``, by patching a template."""

    def __init__(self, frame_id: str) -> None:
        from rclpy.serialization import serialize_message

        self._fallback = lambda r: serialize_message(fused_imu_msg(r, frame_id))
        tpl = serialize_message(fused_imu_msg(_NAN_RESULT, frame_id))
        self._tpl = tpl if tpl[1] & 1 else None  # little-endian host (the template's layout)
        if self._tpl is not None:
            base = 4 + _align(_cdr_string_end(tpl, 8), 8)  # orientation
            self._w, self._cov = base + 104, base + 128  # angular_velocity, its covariance
            self._f, self._fcov = base + 200, base + 224  # linear_acceleration, its covariance
            if len(tpl) != base + 296:
                self._tpl = None

    def __call__(self, result) -> bytes:
        if self._tpl is None:
            return self._fallback(result)
        buf = bytearray(self._tpl)
        _STAMP.pack_into(buf, 4, *_stamp_fields(result.stamp))
        w = result.fused_rate
        _D3.pack_into(buf, self._w, float(w[0]), float(w[1]), float(w[2]))
        cov = np.asarray(result.fused_covariance, dtype=float).reshape(9)
        if not np.isfinite(cov).all():
            cov = _NO_DATA
        buf[self._cov:self._cov + 72] = cov.astype("<f8", copy=False).tobytes()
        if getattr(result, "accel", None) is not None:  # else the template's: 0, covariance[0] = -1
            f, fcov = accel_fields(result)
            _D3.pack_into(buf, self._f, *f)
            buf[self._fcov:self._fcov + 72] = fcov.astype("<f8", copy=False).tobytes()
        return bytes(buf)


class HealthSerializer:
    """``serialize_message(health_msg(result, names, method, frame_id))``, by patching a
    template per mode (the mode string is the one layout field that changes)."""

    def __init__(self, names: Sequence[str], method: str, frame_id: str = "") -> None:
        from rclpy.serialization import serialize_message

        self._serialize = serialize_message
        self.names, self.method, self.frame_id = list(names), method, frame_id
        self._m = len(self.names)
        self._templates: dict[str, tuple | None] = {}

    def _template(self, mode: str) -> tuple | None:
        """(template, threshold offset, [4 float64 array offsets], [2 bool array offsets])."""
        m = self._m
        r = _NanResult(m, mode)
        tpl = self._serialize(health_msg(r, self.names, self.method, self.frame_id))
        if not tpl[1] & 1:
            return None
        pos = _cdr_string_end(tpl, 8)  # frame_id
        pos = _cdr_string_end(tpl, pos)  # mode
        pos = _cdr_string_end(tpl, pos)  # method
        thr = _align(pos, 8)
        pos = _align(thr + 8, 4) + 4  # names: count
        for _ in range(m):
            pos = _cdr_string_end(tpl, pos)
        doubles = []
        for _ in range(4):
            pos = _align(pos, 4) + 4  # count
            pos = _align(pos, 8) if m else pos
            doubles.append(4 + pos)
            pos += 8 * m
        bools = []
        for _ in range(2):
            pos = _align(pos, 4) + 4
            bools.append(4 + pos)
            pos += m
        if len(tpl) != 4 + pos:
            return None
        return tpl, 4 + thr, doubles, bools

    def __call__(self, result) -> bytes:
        mode = enum_text(result.mode)
        entry = self._templates.get(mode, False)
        if entry is False:
            entry = self._templates[mode] = self._template(mode)
        m = self._m
        arrays = (result.llr, result.parity, result.modified_parity, result.controlled_parity)
        flags = (result.active, result.present)
        if entry is None or any(len(a) != m for a in arrays + flags):
            return self._serialize(health_msg(result, self.names, self.method, self.frame_id))
        tpl, thr, doubles, bools = entry
        buf = bytearray(tpl)
        _STAMP.pack_into(buf, 4, *_stamp_fields(result.stamp))
        _D.pack_into(buf, thr, float(result.threshold))
        n = 8 * m
        for off, a in zip(doubles, arrays):
            buf[off:off + n] = np.asarray(a, dtype="<f8").tobytes()
        for off, a in zip(bools, flags):
            buf[off:off + m] = np.asarray(a, dtype=bool).tobytes()
        return bytes(buf)


class _NanResult:
    """The fields health_msg / fused_imu_msg read, for a template."""

    def __init__(self, m: int, mode: str = "calibrating") -> None:
        self.stamp = 0.0
        self.mode = mode
        self.threshold = 0.0
        self.fused_rate = np.zeros(3)
        self.fused_covariance = np.zeros((3, 3))
        self.llr = self.parity = self.modified_parity = self.controlled_parity = np.zeros(m)
        self.active = self.present = np.zeros(m, dtype=bool)


_NAN_RESULT = _NanResult(0)


# --- raw (CDR) inputs for the node's per-message path ----------------------------------
# A raw subscription hands over the CDR bytes; the stamp and the value sit at fixed
# offsets once frame_id's length is known (bag.typestore.value_offset), so no message
# object is built per sample. Anything that does not have the expected layout returns
# None and the caller falls back to deserialize_message (a bad message is counted there).

_RAW_STAMP = (struct.Struct(">iI"), struct.Struct("<iI"))
_RAW_U32 = (struct.Struct(">I"), struct.Struct("<I"))
_RAW_D3 = (struct.Struct(">3d"), struct.Struct("<3d"))
_RAW_D = (struct.Struct(">d"), struct.Struct("<d"))
#: payload bytes after the header's frame_id (aligned to 8) up to the vector, and the
#: minimum payload that must follow it: Imu = orientation + its covariance, then
#: angular_velocity, its covariance, linear_acceleration, its covariance (296 bytes).
_RAW_LAYOUT = {"imu": (104, 296), "vector3_stamped": (0, 24)}


#: payload bytes from an Imu's angular_velocity to its linear_acceleration (the vector
#: and its covariance)
_RAW_ACCEL_AFTER_RATE = 96


def raw_stamped_vector(kind: str, accel: bool = False) -> Callable[[bytes], tuple[float, tuple[float, ...]] | None]:
    """``fn(cdr) -> (stamp_s, (x, y, z))`` of an Imu's angular_velocity or a
    Vector3Stamped's vector, read at its offset; None if the bytes are not that layout.
    ``accel`` (Imu only, issue 10): (x, y, z, ax, ay, az), the angular velocity then the
    linear acceleration."""
    skip, size = _RAW_LAYOUT[kind]
    if accel:
        if kind != "imu":
            raise ValueError(f"{kind}: only an Imu carries linear_acceleration")
        read_rate = raw_stamped_vector(kind)

        def read_both(data: bytes):
            sample = read_rate(data)
            if sample is None:
                return None
            le = data[1]
            base = 4 + ((12 + _RAW_U32[le].unpack_from(data, 12)[0] + 7) & ~7)
            return sample[0], sample[1] + _RAW_D3[le].unpack_from(data, base + skip + _RAW_ACCEL_AFTER_RATE)
        return read_both

    def read(data: bytes):
        n = len(data)
        if n < 16 or data[0] != 0 or data[1] > 1:  # encapsulation: CDR_BE 0x0000 / CDR_LE 0x0001
            return None
        le = data[1]
        (strlen,) = _RAW_U32[le].unpack_from(data, 12)
        if strlen < 1 or 16 + strlen > n or data[15 + strlen] != 0:  # frame_id incl. its NUL
            return None
        base = 4 + ((12 + strlen + 7) & ~7)
        if base + size > n:
            return None
        sec, nsec = _RAW_STAMP[le].unpack_from(data, 4)
        return sec + nsec * 1e-9, _RAW_D3[le].unpack_from(data, base + skip)
    return read


def raw_float64(data: bytes) -> float | None:
    """std_msgs/Float64 ``data`` from CDR bytes; None if the bytes are not that layout."""
    if len(data) < 12 or data[0] != 0 or data[1] > 1:
        return None
    return _RAW_D[data[1]].unpack_from(data, 4)[0]
