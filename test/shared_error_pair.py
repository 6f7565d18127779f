"""
Four co-aligned IMUs of which imu_1 and imu_2 share an error: the set left after imu_1's isolation.

The shared error (a common mount's vibration) is what the per-sensor split of the four-IMU
parity cannot tell from noise nobody has (core/noise.py); test_three_after.py (the per-sample
noise of the set left) and test_block_after.py (its block noise) run on it. Synthetic, seeded.
"""
from __future__ import annotations

import math

import numpy as np
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.monitor import Monitor, MonitorConfig

DEG = math.pi / 180.0
RATE = 120.0  # Hz
CAL = 10.0  # s
SHARED_STD = 8.0 * DEG  # rad/s: the error imu_1 and imu_2 share
OWN_STD = 0.5 * DEG  # rad/s: their own
OTHER_STD = 2.0 * DEG  # rad/s: imu_3's and imu_4's


def errors(n: int, seed: int) -> np.ndarray:
    """(n, 12) sensor errors of the module docstring, Gaussian, seeded."""
    rng = np.random.default_rng(seed)
    e = np.empty((n, 4, 3))
    common = SHARED_STD * rng.standard_normal((n, 3))
    e[:, :2] = common[:, None] + OWN_STD * rng.standard_normal((n, 2, 3))
    e[:, 2:] = OTHER_STD * rng.standard_normal((n, 2, 3))
    return e.reshape(n, 12)


def monitor(imus: tuple[int, ...], block_time: float = 0.0, designer=None) -> Monitor:
    """Return a Monitor of the IMUs ``imus`` (0-based) alone: noise estimated, bounded step."""
    g = Geometry.from_axes(np.tile(np.eye(3), (len(imus), 1)))
    cfg = MonitorConfig(
        names=tuple(f'imu{k + 1}_g{a}' for k in imus for a in 'xyz'),
        noise_std=np.zeros(3 * len(imus)), sample_rate=RATE, calibration_time=CAL,
        devices=tuple(np.repeat(np.arange(len(imus)), 3)),
        device_names=tuple(f'imu_{k + 1}' for k in imus), evidence_time=0.5, settle_time=2.0,
        block_time=block_time)
    return Monitor(g, cfg, designer=designer)


def rate(t: np.ndarray) -> np.ndarray:
    """(n, 3) rad/s: a slow manoeuvre (0.3 rad/s), so the calibration sees motion."""
    return 0.3 * np.column_stack([np.sin(0.7 * t), np.cos(0.5 * t), np.sin(0.3 * t + 1.0)])


def feed(mon: Monitor, t: np.ndarray, m: np.ndarray) -> list:
    """Every event of ``mon`` over the samples (t, m)."""
    events = []
    for tk, row in zip(t, m):
        events += mon.update(float(tk), row).events
    return events
