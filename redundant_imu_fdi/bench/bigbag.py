"""
Long logs for the memory bench.

A one-hour 1 kHz six-gyro log, 3.6 M epochs), written block by block in bounded memory.

The simulator (sim.simulate) holds the whole run and writes ~7 messages per epoch one by
one: for 3.6 M epochs that is minutes and gigabytes before the replay starts. Here the
six dodecahedron gyros of FdiConfig.defaults() see a smooth body rate (a sum of
sinusoids, 0.3 rad/s), constant biases and white noise, and each block of epochs is
turned into sensor_msgs/Imu messages by patching a serialized template (stamp and
angular_velocity.x), the layout bag/synth.py writes; no truth topics. Nominal: nothing
to isolate, the replay runs calibration then monitoring for the whole hour.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from redundant_imu_fdi.bag.synth import default_names, DEFAULT_STAMP0, default_topics
from redundant_imu_fdi.bag.typestore import (
    IMU,
    message_writer,
    open_writer,
    typestore,
    value_offset,
)
from redundant_imu_fdi.config import FdiConfig

NOISE = 2e-3  # rad/s per sample (a MEMS gyro at 1 kHz)
BLOCK = 20_000  # epochs per block


def _imu_template(frame_id: str, variance: float) -> bytes:
    store = typestore()
    t = store.types
    vec = t['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)
    cov_o, cov_w, cov_a = np.zeros(9), np.zeros(9), np.zeros(9)
    cov_o[0] = cov_a[0] = -1.0
    cov_w[0] = variance
    msg = t[IMU](
        header=t['std_msgs/msg/Header'](
            stamp=t['builtin_interfaces/msg/Time'](sec=0, nanosec=0), frame_id=frame_id
        ),
        orientation=t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=cov_o,
        angular_velocity=vec,
        angular_velocity_covariance=cov_w,
        linear_acceleration=vec,
        linear_acceleration_covariance=cov_a,
    )
    return bytes(store.serialize_cdr(msg, IMU))


def write_imu_log(path: Path, duration: float, rate: float = 1000.0, seed: int = 21) -> Path:
    """Return a nominal six-gyro bag of ``duration`` s at ``rate`` Hz (module docstring)."""
    cfg = FdiConfig.defaults()
    axes = cfg.geometry().axes
    m = axes.shape[0]
    names, rng = default_names(m), np.random.default_rng(seed)
    topics = default_topics(names)
    freq = rng.uniform(0.05, 0.5, size=(3, 3))  # Hz, three sinusoids per axis
    phase = rng.uniform(0, 2 * np.pi, size=(3, 3))
    bias = rng.normal(0.0, 5e-3, size=m)
    n = int(round(duration * rate))
    t0 = np.int64(round(DEFAULT_STAMP0 * 1e9))
    with open_writer(path, 'mcap', overwrite=True) as writer:
        store = typestore()
        conns = [writer.add_connection(tp, IMU, typestore=store) for tp in topics]
        write = message_writer(writer)
        tpls = [np.frombuffer(_imu_template(nm, NOISE**2), dtype=np.uint8) for nm in names]
        offs = [value_offset(bytes(tp), IMU) for tp in tpls]
        for a in range(0, n, BLOCK):
            k = np.arange(a, min(n, a + BLOCK))
            ts = t0 + np.rint(k * (1e9 / rate)).astype(np.int64)
            t = k / rate
            w = np.zeros((k.size, 3))
            for ax in range(3):
                for j in range(3):
                    w[:, ax] += 0.1 * np.sin(2 * np.pi * freq[ax, j] * t + phase[ax, j])
            meas = w @ axes.T + bias + rng.normal(0.0, NOISE, size=(k.size, m))
            sec = (ts // 1_000_000_000).astype('<i4')
            nsec = (ts % 1_000_000_000).astype('<u4')
            rows = []
            for i in range(m):
                r = np.tile(tpls[i], (k.size, 1))
                r[:, 4:8] = sec.view(np.uint8).reshape(-1, 4)
                r[:, 8:12] = nsec.view(np.uint8).reshape(-1, 4)
                r[:, offs[i]:offs[i] + 8] = meas[:, i].astype('<f8').view(np.uint8).reshape(-1, 8)
                rows.append(r)
            tl = ts.tolist()
            for j in range(k.size):
                for i in range(m):
                    write(conns[i], tl[j], rows[i][j].tobytes())
    return Path(path)


def params_file(path: Path, rate: float = 1000.0) -> Path:
    """Return the node's parameters for these logs: the defaults at ``rate``."""
    path.write_text(f'/**:\n  ros__parameters:\n    sample_rate: {float(rate)!r}\n')
    return path
