"""
Four co-aligned 3-axis IMUs at 120 Hz (as the quadrotor's DOTs), for tests of the flight terms.

The configuration a user gives (``results_flight.USER``) and a core-only check: a Monitor option
the kernel does not cover must leave every epoch, calibration included, to the core.
"""
from __future__ import annotations

import numpy as np
from redundant_imu_fdi.cli import results_flight as rf
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.monitor import Monitor, MonitorConfig
from redundant_imu_fdi.fast.monitor import FastMonitor
from redundant_imu_fdi.sim.flight import flight, FlightSpec

RATE = 120.0
#: s: the IMUs' sampling delays in the synthetic flights (the real DOTs': 5-35 ms per axis)
OFFSETS = (0.0, 0.015, -0.010, 0.025)


def four_dots_config(**extra) -> FdiConfig:
    """Return the node's configuration of four co-aligned IMUs, user-level parameters only."""
    return FdiConfig.from_mapping({
        **rf.USER, 'sample_rate': RATE,
        'sensor_axes': np.tile(np.eye(3), (4, 1)).ravel().tolist(),
        'sensor_names': [f'g{i}' for i in range(12)],
        'sensor_topics': [f'/imu{i // 3}' for i in range(12)],
        'sensor_fields': ['x', 'y', 'z'] * 4, 'sensor_types': ['imu'], **extra})


def run_beside_the_core(cfg: FdiConfig, mc: MonitorConfig) -> tuple[FastMonitor, Monitor]:
    """
    Feed a 10.6 s synthetic flight to a FastMonitor and a core Monitor of ``mc``; return both.

    Asserts every epoch's llr equal and that no epoch ran compiled.
    """
    t, g, _ = flight(FlightSpec(duration=10.6, seed=2, offsets=OFFSETS))
    fast = FastMonitor(cfg.geometry(), mc)
    core = Monitor(cfg.geometry(), mc)
    for s, x in zip(t, g.reshape(t.size, 12)):
        a, b = fast.update(float(s), x), core.update(float(s), x)
        np.testing.assert_array_equal(a.llr, b.llr)
    assert fast.fast_epochs == 0 and fast.core_epochs > 0
    return fast, core
