"""
Soak: hours of nominal operation through the Monitor, simulated in chunks.

Table 1 uncertain factors, SmoothRandom motion (not the paper's Table 2), 50 Hz, the
node's defaults (B from a 3-year MTBF). The sensor errors are drawn once and the
simulator is called chunk by chunk with a continuing t0 (the trajectory is a function of
time alone), so memory stays bounded for any duration. ``compiled`` runs the same epochs
through the FastMonitor (the numba kernel, equal to the core per element:
test_fast_equivalence.py), the Monitor the node runs by default.
"""
from __future__ import annotations

import time

import numpy as np
from redundant_imu_fdi.bench.runs import make_monitor
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.sim import simulate, SmoothRandom, table1_errors

TRAJECTORY = {'std': 0.1745, 'correlation_time': 2.0}  # 10 deg/s per axis, 2 s correlation


def soak(hours: float, seed: int = 11, chunk_s: float = 600.0, compiled: bool = False) -> dict:
    """Run ``hours`` of nominal data through a Monitor of the node's defaults (core or kernel)."""
    cfg = FdiConfig.defaults()
    g = cfg.geometry()
    errors = table1_errors(g, np.random.default_rng(seed))
    traj = SmoothRandom(seed=seed, **TRAJECTORY)
    if compiled:
        from redundant_imu_fdi.fast.monitor import FastMonitor

        mon = FastMonitor(g, cfg.monitor_config())
    else:
        mon = make_monitor(cfg)
    total = hours * 3600.0
    events, best, best_at, epochs = [], 0.0, float('nan'), 0
    threshold = float('nan')
    t0 = time.perf_counter()
    start = 0.0
    chunk = 0
    while start < total - 1e-9:
        dur = min(chunk_s, total - start)
        sim = simulate(
            g, dur, cfg.sample_rate, traj, errors=errors, seed=seed * 1000 + chunk, t0=start
        )
        for stamp, row in zip(sim.t.tolist(), sim.measurements):
            r = mon.update(stamp, row)
            if r.events:
                events.extend(r.events)
            if r.mode.value == 'monitoring':
                f = float(r.llr.max())
                if f > best:
                    best, best_at, threshold = f, stamp, float(r.threshold)
        epochs += sim.n
        start += dur
        chunk += 1
    return {'hours': hours, 'epochs': epochs, 'isolations': len(events),
            'events': [(e.sensor_name, e.reason, e.stamp) for e in events],
            'max_llr': best, 'threshold': threshold,
            'max_llr_fraction_of_B': best / threshold if threshold == threshold else float('nan'),
            'max_llr_stamp_s': best_at, 'wall_s': time.perf_counter() - t0,
            'monitor': 'compiled' if compiled else 'core',
            'trajectory': f'SmoothRandom(std=10 deg/s, correlation_time=2 s, seed={seed})'}
