"""
Per-epoch cost of a FastMonitor at 1 kHz after a stored calibration is loaded (the dodecahedron).

Calibrates on one simulated run (ideal sensors, 12 s), loads that calibration into a new
Monitor, and runs 25 s of another: with ``remeasure_noise`` the first calibration_time s measure
the noise again in the core Monitor. Prints the median, p99 and max of the first 10 s, the
window's last epoch, and the median after. Usage: ``python scripts/stored_cost.py on|off``.
"""
import sys
import time

import numpy as np
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.fast.monitor import FastMonitor
from redundant_imu_fdi.sim import simulate, SmoothRandom


def main() -> None:
    remeasure = (sys.argv[1] if len(sys.argv) > 1 else 'on') == 'on'
    cfg = FdiConfig.defaults().replace(sample_rate=1000.0, calibration_time=10.0)
    g = cfg.geometry()
    mon = FastMonitor(g, cfg.monitor_config())
    cal = simulate(g, 12.0, cfg.sample_rate, SmoothRandom(seed=1), errors=None, seed=1)
    for t, y in zip(cal.t, cal.measurements):
        mon.update(float(t), y)
    state = mon.calibration_state()
    mon = FastMonitor(g, cfg.monitor_config(remeasure_noise=remeasure))
    mon.load_calibration(state)
    sim = simulate(g, 25.0, cfg.sample_rate, SmoothRandom(seed=2), errors=None, seed=2)
    dts, end = [], None
    for k, (t, y) in enumerate(zip(sim.t, sim.measurements)):
        was = mon.noise_measuring
        t0 = time.perf_counter()
        r = mon.update(float(t), y)
        dts.append(time.perf_counter() - t0)
        if was and not mon.noise_measuring and end is None:
            end = k
        for e in r.events:
            print(f'event at {r.stamp:.3f} s: {e.sensor_name}')
    us = np.array(dts) * 1e6
    first = us[:10000]
    tail = f'the window ended at epoch {end}: {us[end]:.0f} us' if end is not None else 'no window'
    print(f'remeasure_noise {remeasure}: first 10 s median {np.median(first):.1f} us, p99 '
          f'{np.percentile(first, 99):.0f} us, max {first.max():.0f} us; {tail}; after 10.5 s '
          f'median {np.median(us[10500:]):.1f} us; core epochs {mon.core_epochs}, compiled '
          f'{mon.fast_epochs}')


if __name__ == '__main__':
    main()
