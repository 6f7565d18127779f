"""
Write an imported recording (formats.ImuRecording) as a rosbag2.

One sensor_msgs/Imu topic per IMU, the node's input convention (no rclpy).

Per IMU: topic /<name>/data, frame_id <name>, angular_velocity (rad/s) and
linear_acceleration (m/s^2) in the IMU's own axes, header.stamp = stamp0 + recording
time (so no stamp is 0), log time = stamp. orientation_covariance[0] = -1 (no
orientation); the other covariances are 0 (unknown). A saturated sample keeps its raw
(clipped) value: the node rejects |value| >= saturation_limit itself. A missing
accelerometer is written as NaN with linear_acceleration_covariance[0] = -1.
Messages are written in stamp order (ties in IMU order), and ``/import/info``
(std_msgs/String, once, at the first stamp) holds the import's JSON: format, source
file, reader counts, window (s of recording time, if cut), stamp0.

Speed: each IMU's messages are built at once as rows of a byte array (template
message, stamps and values patched column-wise), then written in one loop.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .synth import DEFAULT_STAMP0
from .typestore import IMU, message_writer, open_writer, STRING, typestore, value_offset

INFO_TOPIC = '/import/info'


def imu_template(frame_id: str, accel: bool = True) -> bytes:
    """Return a serialized Imu (stamp 0, values 0) to patch."""
    store = typestore()
    T = store.types
    vec = T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)
    cov_o, cov_a = np.zeros(9), np.zeros(9)
    cov_o[0] = -1.0
    if not accel:
        cov_a[0] = -1.0
    msg = T[IMU](
        header=T['std_msgs/msg/Header'](
            stamp=T['builtin_interfaces/msg/Time'](sec=0, nanosec=0), frame_id=frame_id
        ),
        orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=cov_o,
        angular_velocity=vec,
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=vec,
        linear_acceleration_covariance=cov_a,
    )
    return bytes(store.serialize_cdr(msg, IMU))


def stamps_ns(t: np.ndarray, stamp0: float = DEFAULT_STAMP0) -> np.ndarray:
    """Integer ns stamps: stamp0 + t, each rounded to the ns (the bag's and the replay's)."""
    return np.int64(round(stamp0 * 1e9)) + np.rint(np.asarray(t, float) * 1e9).astype(np.int64)


def imu_messages(imu, stamp0: float = DEFAULT_STAMP0) -> tuple[np.ndarray, np.ndarray]:
    """(stamps ns (n,), messages (n, L) uint8): the IMU's Imu messages, CDR little endian."""
    tpl = np.frombuffer(imu_template(imu.name, imu.accel is not None), np.uint8)
    if tpl[1] != 1:
        raise RuntimeError('typestore serialized big-endian CDR; the writer patches little-endian')
    av = value_offset(tpl.tobytes(), IMU)  # angular_velocity; linear_acceleration 96 bytes on
    n = imu.n
    ns = stamps_ns(imu.t, stamp0)
    rows = np.tile(tpl, (n, 1))
    rows[:, 4:8] = (ns // 1_000_000_000).astype('<i4').view(np.uint8).reshape(n, 4)
    rows[:, 8:12] = (ns % 1_000_000_000).astype('<u4').view(np.uint8).reshape(n, 4)
    rows[:, av: av + 24] = np.ascontiguousarray(imu.gyro, '<f8').view(np.uint8).reshape(n, 24)
    acc = imu.accel if imu.accel is not None else np.full((n, 3), np.nan)
    rows[:, av + 96: av + 120] = np.ascontiguousarray(acc, '<f8').view(np.uint8).reshape(n, 24)
    return ns, rows


def write_imu_bag(path: str | Path, rec, stamp0: float = DEFAULT_STAMP0, overwrite: bool = False,
                  storage: str | None = None, extra: dict[str, Any] | None = None) -> Path:
    """Write ``rec`` at ``path`` (.mcap / .db3 file or a directory); see the module docstring."""
    built = [imu_messages(imu, stamp0) for imu in rec.imus]
    ns = np.concatenate([b[0] for b in built]) if built else np.zeros(0, np.int64)
    dev = np.concatenate([np.full(b[0].shape[0], k) for k, b in enumerate(built)])
    pos = np.concatenate([np.arange(b[0].shape[0]) for b in built])
    order = np.lexsort((dev, ns))
    info = {
        'format': rec.format,
        'source': '/'.join(Path(rec.source).parts[-2:]) if rec.source else '',
        'imus': [imu.name for imu in rec.imus],
        'topics': [imu.topic for imu in rec.imus],
        'stamp0': stamp0,
        'messages': int(ns.shape[0]),
        'window': rec.info.get('window'),
        'reader': {k: v for k, v in rec.info.items() if k != 'window'},
        **(extra or {}),
    }
    store = typestore()
    with open_writer(path, storage, overwrite=overwrite) as writer:
        conns = [writer.add_connection(imu.topic, IMU, typestore=store) for imu in rec.imus]
        c_info = writer.add_connection(INFO_TOPIC, STRING, typestore=store)
        write = message_writer(writer)
        if ns.size:
            text = json.dumps(info, default=_json_default)
            write(
                c_info,
                int(ns[order[0]]),
                bytes(store.serialize_cdr(store.types[STRING](data=text), STRING)),
            )
        msgs = [b[1] for b in built]
        for d, j, ts in zip(dev[order].tolist(), pos[order].tolist(), ns[order].tolist()):
            write(conns[d], ts, msgs[d][j].tobytes())
    return Path(path)


def _json_default(o: object):
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)
