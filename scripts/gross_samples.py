"""
Healthy synthetic flights with gross samples, and the IMUs they lose (core/sequential.py).

    python scripts/gross_samples.py [--seconds 60] [--rates 50,100,200] [--seeds 0,1,2]

Four co-aligned IMUs of sim/flight.py (Student-t(3) noise, bursts; no fault injected), the
flight study's user-level parameters (cli/results_flight USER, gyros only: calibration 10 s,
noise estimated), 120 Hz, through the compiled Monitor. Printed: every isolation (each is
false; the channel that alarmed: its IMU's other axes go with it), its statistic against B,
and how far that channel's sample at the epoch lies from the median of the same axis over the
four IMUs (deg/s); then the count of flights with any.
"""
from __future__ import annotations

import argparse
import math

import numpy as np
from redundant_imu_fdi.cli.results_flight import no_accel, USER
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.fast.monitor import FastMonitor
from redundant_imu_fdi.sim.flight import flight, FlightSpec

DEG = math.pi / 180.0
IMUS = 4


def four_imus() -> FdiConfig:
    """Return the study's parameters on four co-aligned IMUs of three gyros each."""
    m = 3 * IMUS
    return FdiConfig.from_mapping({
        **USER, **no_accel(), 'sample_rate': 120.0,
        'sensor_axes': np.tile(np.eye(3), (IMUS, 1)).ravel().tolist(),
        'sensor_names': [f'imu{i // 3 + 1}_g{"xyz"[i % 3]}' for i in range(m)],
        'sensor_topics': [f'/imu{i // 3 + 1}' for i in range(m)],
        'sensor_fields': ['x', 'y', 'z'] * IMUS, 'sensor_types': ['imu']})


def run(cfg: FdiConfig, seconds: float, max_rate: float, seed: int) -> list[str]:
    """Return a line per isolation of one healthy synthetic flight."""
    t, g, _ = flight(FlightSpec(duration=seconds, seed=seed, max_rate=max_rate * DEG))
    rows = g.reshape(t.size, 3 * IMUS)
    names = list(cfg.sensor_names)
    mon = FastMonitor(cfg.geometry(), cfg.monitor_config())
    lines = []
    for stamp, x in zip(t, rows):
        for e in mon.update(float(stamp), x).events:
            if e.sensor_index < 0 or e.llr < e.threshold:  # the IMU's other axes go with it
                continue
            i = names.index(e.sensor_name)
            axis = x.reshape(IMUS, 3)[:, i % 3]
            dev = (x[i] - np.median(axis)) / DEG
            lines.append(f'rate {max_rate:.0f} seed {seed} t {stamp:.3f} {e.sensor_name} '
                         f'test {e.test} llr {e.llr:.1f} B {e.threshold:.1f} '
                         f'sample - median of its axis {dev:+.1f} deg/s')
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    ap.add_argument('--seconds', type=float, default=60.0)
    ap.add_argument('--rates', default='50,100,200', help='FlightSpec max_rate, deg/s')
    ap.add_argument('--seeds', default='0,1,2')
    a = ap.parse_args()
    cfg = four_imus()
    flights = hit = 0
    for rate in (float(v) for v in a.rates.split(',')):
        for seed in (int(v) for v in a.seeds.split(',')):
            lines = run(cfg, a.seconds, rate, seed)
            flights += 1
            hit += bool(lines)
            print('\n'.join(lines) if lines else f'rate {rate:.0f} seed {seed}: none')
    print(f'{hit} of {flights} healthy flights lost an IMU')


if __name__ == '__main__':
    main()
