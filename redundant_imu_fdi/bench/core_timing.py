"""
Per-call cost of the core: Monitor epoch, Kalman filter steps (perf_counter_ns).

Each call is timed on its own, so the median and p90 are over calls, not averages of
batches; the timer's own cost (~0.1 us) is included and not subtracted.
"""
from __future__ import annotations

import time

import numpy as np
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.sim import simulate, SmoothRandom


def _stats(ns: np.ndarray) -> dict:
    us = ns / 1e3
    return {'median_us': float(np.median(us)), 'p90_us': float(np.percentile(us, 90)),
            'mean_us': float(us.mean()), 'calls': int(us.size)}


def monitor_epoch_cost(epochs: int = 20_000, seed: int = 3) -> dict:
    """
    Us per Monitor.update in MONITORING, 6 sensors, Table 1 errors, defaults.

    The calibration epochs are run first and not timed.
    """
    from redundant_imu_fdi.bench.runs import make_monitor

    cfg = FdiConfig.defaults()
    cal = int(np.ceil(cfg.calibration_time * cfg.sample_rate)) + 2
    sim = simulate(cfg.geometry(), (cal + epochs) / cfg.sample_rate, cfg.sample_rate,
                   SmoothRandom(seed=seed), seed=seed)
    mon = make_monitor(cfg)
    t, y = sim.t, sim.measurements
    for k in range(cal):
        mon.update(float(t[k]), y[k])
    ns = np.empty(epochs, dtype=np.int64)
    clock = time.perf_counter_ns
    modes = set()
    for j in range(epochs):
        k = cal + j
        stamp, row = float(t[k]), y[k]
        a = clock()
        r = mon.update(stamp, row)
        ns[j] = clock() - a
        modes.add(r.mode.value)
    out = _stats(ns)
    out['modes'] = sorted(modes)
    return out


def monitor_epoch_cost_pair(epochs: int = 20_000, seed: int = 3) -> dict:
    """
    Time the core Monitor and the compiled FastMonitor (redundant_imu_fdi/fast) together.

    The same epochs, interleaved call by call (the same machine state for both), each called
    as the pipeline calls it (rates and invalid flags): us per update in MONITORING, 6 sensors,
    defaults. ``fast`` is None without numba.
    """
    from redundant_imu_fdi import fast

    if not fast.available():
        return {
            'core': monitor_epoch_cost(epochs, seed),
            'fast': None,
            'fast_unavailable': fast.reason(),
        }
    from redundant_imu_fdi.bench.runs import make_monitor
    from redundant_imu_fdi.fast.monitor import FastMonitor
    from redundant_imu_fdi.fast.replay import prepare

    prepare()
    cfg = FdiConfig.defaults()
    cal = int(np.ceil(cfg.calibration_time * cfg.sample_rate)) + 2
    sim = simulate(cfg.geometry(), (cal + epochs) / cfg.sample_rate, cfg.sample_rate,
                   SmoothRandom(seed=seed), seed=seed)
    core = make_monitor(cfg)
    quick = FastMonitor(cfg.geometry(), cfg.monitor_config())
    t, y = sim.t, sim.measurements
    for k in range(cal):
        core.update(float(t[k]), y[k])
        quick.update(float(t[k]), y[k])
    nc = np.empty(epochs, dtype=np.int64)
    nf = np.empty(epochs, dtype=np.int64)
    clock = time.perf_counter_ns
    flags = np.zeros(y.shape[1], dtype=bool)  # as the pipeline calls it: SampleSet.invalid
    for j in range(epochs):
        k = cal + j
        stamp, row = float(t[k]), y[k]
        a = clock()
        core.update(stamp, row, flags)
        b = clock()
        quick.update(stamp, row, flags)
        c = clock()
        nc[j], nf[j] = b - a, c - b
    sc, sf = _stats(nc), _stats(nf)
    sf['compiled_epochs'] = int(quick.fast_epochs)
    return {'core': sc, 'fast': sf, 'ratio_median': sc['median_us'] / sf['median_us']}


def kalman_step_cost(steps: int = 5_000, seed: int = 4) -> dict:
    """
    Time TwoStageKalmanFilter.step against AugmentedKalmanFilter.step on the same parity data.

    Interleaved call by call so both see the same machine state; ratio = aug / two-stage.
    """
    from redundant_imu_fdi.core.kalman import (
        AugmentedKalmanFilter,
        KalmanConfig,
        TwoStageKalmanFilter,
    )

    cfg = FdiConfig.paper()
    g = cfg.geometry()
    sim = simulate(g, steps / cfg.sample_rate, cfg.sample_rate, SmoothRandom(seed=seed), seed=seed)
    parity = sim.measurements @ g.projector.T
    rate_hat = g.fused(sim.measurements)
    kc = KalmanConfig()
    two = TwoStageKalmanFilter(g, cfg.noise_std_array(), cfg.period, kc)
    aug = AugmentedKalmanFilter(g, cfg.noise_std_array(), cfg.period, kc)
    ns2 = np.empty(steps, dtype=np.int64)
    nsa = np.empty(steps, dtype=np.int64)
    clock = time.perf_counter_ns
    for k in range(steps):
        p, w = parity[k], rate_hat[k]
        a = clock()
        two.step(p, w)
        b = clock()
        aug.step(p, w)
        c = clock()
        ns2[k], nsa[k] = b - a, c - b
    s2, sa = _stats(ns2), _stats(nsa)
    return {'two_stage': s2, 'augmented': sa, 'ratio_median': sa['median_us'] / s2['median_us'],
            'state_dim': int(3 * g.m + g.m)}
