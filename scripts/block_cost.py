#!/usr/bin/env python3
"""
What the low-frequency test (``block_time``) costs per monitoring epoch, compiled and in the core.

The compiled FastMonitor (the node's default path) and the core Monitor, each with
``block_time`` 0 and 0.5 s, the flight study's parameters (``cli.results_flight.USER`` +
``no_accel()``: four co-aligned IMUs, 12 gyro channels, 120 Hz, 10 s calibration, noise
estimated), fed the same synthetic flight (``sim.flight``, seeded) interleaved call by call, so
all see the same machine state. Times each monitoring ``update`` on its own in the thread's CPU
time (thread_time_ns: another process's load does not count) and prints the median, p90 and
mean per Monitor and the ratios, compiled with the test over compiled without first; the
calibration epochs are not timed, nor a first run of each compiled configuration (numba
loads its kernels at their first calls). Each configuration runs as two Monitors, built in the
order A B B A and pooled; the order of the calls is drawn anew every epoch.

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


def _warm(t: np.ndarray, rows: np.ndarray) -> None:
    """
    Run both compiled configurations into monitoring once, untimed.

    numba's first calls in a process load the kernels (~0.4 s): the first Monitor timed would
    pay it.
    """
    for bt in (0.0, 0.5):
        cfg = _config(bt)
        mon = FastMonitor(cfg.geometry(), cfg.monitor_config())
        for s, x in zip(t, rows):
            mon.update(float(s), x)
            if mon.mode is not Mode.CALIBRATING and mon.fast_epochs > 0:
                break
        for s, x in zip(t[-200:], rows[-200:]):
            mon.update(float(s) + t[-1], x)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--duration', type=float, default=40.0, help='s of synthetic flight')
    ap.add_argument('--seed', type=int, default=2)
    a = ap.parse_args()
    t, g, _ = flight(FlightSpec(duration=a.duration, seed=a.seed))
    rows = g.reshape(t.size, 12)
    _warm(t, rows)
    order = []  # (label, Monitor): each configuration twice, built in the order A B B A
    for kind, cls in (('compiled', FastMonitor), ('core', Monitor)):
        for bt in (0.0, 0.5, 0.5, 0.0):
            cfg = _config(bt)
            order.append((f'{kind}, block_time {bt}', cls(cfg.geometry(), cfg.monitor_config())))
    ns = {label: [] for label, _ in order}
    clock = time.thread_time_ns
    rng = np.random.default_rng(a.seed)
    for s, x in zip(t, rows):
        # a new order every epoch (seeded): a call meets the caches the one before it left
        # (one after a core Monitor's ~300 us of Python was measured ~1.6x slower), so each
        # Monitor must follow each other one as often
        for j in rng.permutation(len(order)):
            label, mon = order[j]
            timed = mon.mode is not Mode.CALIBRATING
            c0 = clock()
            mon.update(float(s), x)
            if timed:
                ns[label].append(clock() - c0)
    out = {}
    for label, v in ns.items():
        us = np.array(v) / 1e3
        out[label] = (float(np.median(us)), float(np.percentile(us, 90)), float(us.mean()),
                      us.size)
        print(f'{label}: median {out[label][0]:.1f} us, p90 {out[label][1]:.1f} us, '
              f'mean {out[label][2]:.1f} us over {out[label][3]} monitoring epochs (two Monitors)')
    fast_off, fast_on, off, on = out.values()
    for name, x, y in (('compiled 0.5 / compiled 0', fast_on, fast_off),
                       ('core 0.5 / core 0', on, off), ('core 0.5 / compiled 0', on, fast_off)):
        print(f'{name}: median {x[0] / y[0]:.2f}, mean {x[2] / y[2]:.2f}')
    print('compiled epochs per Monitor (block_time 0, 0.5, 0.5, 0): ' + ', '.join(
        str(mon.fast_epochs) for _, mon in order[:4]))


if __name__ == '__main__':
    main()
