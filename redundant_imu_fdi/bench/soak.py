"""
Soak: hours of nominal operation through the Monitor, simulated in chunks.

Table 1 uncertain factors, SmoothRandom motion (not the paper's Table 2), 50 Hz, the
node's defaults (B from a 3-year MTBF). The sensor errors are drawn once and the
simulator is called chunk by chunk with a continuing t0 (the trajectory is a function of
time alone), so memory stays bounded for any duration. ``compiled`` runs the same epochs
through the FastMonitor (the numba kernel, equal to the core per element:
test_fast_equivalence.py), the Monitor the node runs by default, its monitoring epochs a block
per kernel call.
"""
from __future__ import annotations

import time

import numpy as np
from redundant_imu_fdi.bench.runs import make_monitor
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.sim import simulate, SmoothRandom, table1_errors

TRAJECTORY = {'std': 0.1745, 'correlation_time': 2.0}  # 10 deg/s per axis, 2 s correlation


def soak(hours: float, seed: int = 11, chunk_s: float = 600.0, compiled: bool = False,
         blocks: bool = True) -> dict:
    """
    Run ``hours`` of nominal data through a Monitor of the node's defaults (core or kernel).

    ``compiled``: the FastMonitor, its monitoring epochs a block per kernel call
    (:func:`_kernel_chunk`; ``blocks`` False: one FastMonitor.update per epoch, the same result).
    """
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
        if compiled and blocks:
            best, best_at, threshold = _kernel_chunk(mon, sim.t, sim.measurements, events,
                                                     (best, best_at, threshold))
        else:
            for stamp, row in zip(sim.t.tolist(), sim.measurements):
                best, best_at, threshold = _epoch(mon.update(stamp, row), events,
                                                  (best, best_at, threshold))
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


def _epoch(r, events: list, peak: tuple) -> tuple:
    """Fold one epoch's result into the events and the peak (max llr, its stamp, its B)."""
    if r.events:
        events.extend(r.events)
    if r.mode.value == 'monitoring':
        f = float(r.llr.max())
        if f > peak[0]:
            return f, r.stamp, float(r.threshold)
    return peak


def _kernel_chunk(mon, t: np.ndarray, y: np.ndarray, events: list, peak: tuple) -> tuple:
    """
    Run a chunk through the FastMonitor: its monitoring epochs in blocks (run_kernel).

    The epochs FastMonitor.update would run one by one in the same kernel, a block per call:
    calibration, an epoch the kernel leaves to the core (FALLBACK) and anything it does not
    cover go through update; an alarm's epoch is decided as update decides it. The peak is
    taken over the same monitoring epochs (test_soak: equal to the per-epoch run).
    """
    from redundant_imu_fdi.core.monitor import Mode

    from ..fast import monitor_kernel as mk

    n, m = t.shape[0], y.shape[1]
    out = np.empty((n, mk.out_width(m)))
    no_offsets = np.zeros(n, dtype=bool)
    i = 0
    while i < n:
        if mon.mode is not Mode.MONITORING or not mon.covered():
            peak = _epoch(mon.update(float(t[i]), y[i]), events, peak)
            i += 1
            continue
        mon.poll_design()
        threshold = float(mon.threshold)
        j, status = mon.run_kernel(t[i:], y[i:], None, None, no_offsets[i:], out[i:])
        done = j + (1 if status == mk.ALARM else 0)
        if done:
            mon.fast_epochs += done
            llr = out[i:i + done, 12 + 3 * m:12 + 4 * m].max(axis=1)
            k = int(np.argmax(llr))
            if llr[k] > peak[0]:
                peak = (float(llr[k]), float(t[i + k]), threshold)
        if status == mk.ALARM:
            events.extend(mon.decide_alarm(float(t[i + j])))
        i += done
        if status == mk.FALLBACK:
            peak = _epoch(mon.update(float(t[i]), y[i]), events, peak)
            i += 1
    return peak
