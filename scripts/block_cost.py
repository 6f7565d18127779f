#!/usr/bin/env python3
"""
What the low-frequency test (``block_time``) costs per monitoring epoch of the core Monitor.

Two core Monitors, ``block_time`` 0 and 0.5 s, and the compiled FastMonitor with
``block_time`` 0 (the node's default path; with the test on every epoch runs in the core),
the flight study's parameters
(``cli.results_flight.USER`` + ``no_accel()``: four co-aligned IMUs, 12 gyro channels, 120 Hz,
10 s calibration, noise estimated), fed the same synthetic flight (``sim.flight``, seeded)
interleaved call by call, so both see the same machine state. Times each monitoring
``update`` on its own (perf_counter_ns) and prints the median, p90 and mean per Monitor and
their ratio; the calibration epochs are run first and not timed.

    python scripts/block_cost.py [--duration 40] [--seed 2]
"""
import argparse
import time

import numpy as np
from redundant_imu_fdi.cli.results_flight import no_accel, USER
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.monitor import Mode, Monitor
from redundant_imu_fdi.fast.monitor import FastMonitor
from redundant_imu_fdi.sim.flight import flight, FlightSpec


def _config(block_time: float) -> FdiConfig:
    return FdiConfig.from_mapping({
        **USER, **no_accel(), 'sample_rate': 120.0, 'block_time': block_time,
        'sensor_axes': np.tile(np.eye(3), (4, 1)).ravel().tolist(),
        'sensor_names': [f'imu{i // 3 + 1}_g{"xyz"[i % 3]}' for i in range(12)],
        'sensor_topics': [f'/imu{i // 3 + 1}' for i in range(12)],
        'sensor_fields': ['x', 'y', 'z'] * 4, 'sensor_types': ['imu']})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--duration', type=float, default=40.0, help='s of synthetic flight')
    ap.add_argument('--seed', type=int, default=2)
    a = ap.parse_args()
    t, g, _ = flight(FlightSpec(duration=a.duration, seed=a.seed))
    rows = g.reshape(t.size, 12)
    mons = {}
    for bt in (0.0, 0.5):
        cfg = _config(bt)
        mons[f'core, block_time {bt}'] = Monitor(cfg.geometry(), cfg.monitor_config())
    cfg = _config(0.0)
    mons['compiled, block_time 0.0'] = FastMonitor(cfg.geometry(), cfg.monitor_config())
    ns = {bt: [] for bt in mons}
    clock = time.perf_counter_ns
    for s, x in zip(t, rows):
        for bt, mon in mons.items():
            timed = mon.mode is not Mode.CALIBRATING
            c0 = clock()
            mon.update(float(s), x)
            if timed:
                ns[bt].append(clock() - c0)
    out = {}
    for bt, v in ns.items():
        us = np.array(v) / 1e3
        out[bt] = (float(np.median(us)), float(np.percentile(us, 90)), float(us.mean()), us.size)
        print(f'{bt}: median {out[bt][0]:.1f} us, p90 {out[bt][1]:.1f} us, '
              f'mean {out[bt][2]:.1f} us over {out[bt][3]} monitoring epochs')
    off, on, fast = (out[k] for k in mons)
    print(f'core 0.5 / core 0: median {on[0] / off[0]:.2f}, mean {on[2] / off[2]:.2f}; '
          f'core 0.5 / compiled 0: median {on[0] / fast[0]:.2f}, mean {on[2] / fast[2]:.2f}')


if __name__ == '__main__':
    main()
