"""
Per-epoch cost of a FastMonitor around an isolation (1 kHz, the dodecahedron, 10 deg/s at 20 s).

Prints the isolating epoch's time, the median before the onset, the 10 s after the isolation (the
low-frequency test's re-measure window with ``block_time`` > 0) and the 10 s after that. Usage:
``python scripts/iso_window.py [BLOCK_TIME]`` (default 0.5). A stand-alone Monitor designs the
per-sample B inline at the isolating epoch; the node prepares it ahead (bench.core_timing).
"""
import sys
import time

import numpy as np
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.fast.monitor import FastMonitor
from redundant_imu_fdi.sim import Fault, simulate, SmoothRandom

ONSET = 20.0


def main() -> None:
    block = float(sys.argv[1]) if len(sys.argv) > 1 else 0.5
    cfg = FdiConfig.defaults().replace(sample_rate=1000.0, calibration_time=10.0,
                                       block_time=block)
    sim = simulate(cfg.geometry(), 40.0, cfg.sample_rate, SmoothRandom(seed=3), seed=3,
                   faults=[Fault(2, 'bias', ONSET, size=10.0)])
    mon = FastMonitor(cfg.geometry(), cfg.monitor_config())
    dts, iso = [], None
    for k in range(len(sim.t)):
        t0 = time.perf_counter()
        r = mon.update(float(sim.t[k]), sim.measurements[k])
        dts.append(time.perf_counter() - t0)
        if iso is None and any(getattr(e, 'kind', '') != 'calibrated' for e in r.events):
            iso = k
    us = np.array(dts) * 1e6
    t = sim.t
    if iso is None:
        print(f'block_time {block}: no isolation')
        return
    before = us[(t > 12) & (t < ONSET)]
    first, later = us[iso + 1:iso + 10001], us[iso + 10001:]
    print(f'block_time {block}: isolating epoch at {t[iso]:.3f} s, {us[iso]:.0f} us; '
          f'before (12 s to onset) median {np.median(before):.1f} us; '
          f'0-10 s after: median {np.median(first):.1f} us, max {first.max():.0f} us; '
          f'10-20 s after median {np.median(later):.1f} us; '
          f'core epochs {mon.core_epochs}, compiled {mon.fast_epochs}')


if __name__ == '__main__':
    main()
