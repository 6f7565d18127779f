"""
Per-call cost of the core: Monitor epoch, Kalman filter steps (perf_counter_ns).

Each call is timed on its own, so the median and p90 are over calls, not averages of
batches; the timer's own cost (~0.1 us) is included and not subtracted.
"""
from __future__ import annotations

from contextlib import contextmanager
import os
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


def calibration_epoch_cost(seed: int = 3, compiled: dict | None = None) -> dict:
    """
    Us per Monitor.update of the calibration epochs, the core and compiled Monitors interleaved.

    Defaults (6 gyros, 50 Hz, 30 s of calibration): the epochs every compiled Monitor runs in
    the kernel are timed (after the warm-up, before the calibration's end), called as the
    pipeline calls them, one sample set at a time (the node's per-sample path). Process CPU
    time per call (time.process_time_ns), so other processes' load is not counted.
    ``compiled``: name -> Monitor class to time beside the core (default {'fast': FastMonitor});
    each is also checked to give the core's calibration (its noise estimate to 1e-12, its B).
    """
    from redundant_imu_fdi import fast
    from redundant_imu_fdi.core.monitor import Mode, Monitor

    if not fast.available():
        return {'fast_unavailable': fast.reason()}
    from redundant_imu_fdi.fast.monitor import FastMonitor
    from redundant_imu_fdi.fast.replay import prepare

    prepare()
    compiled = compiled or {'fast': FastMonitor}
    cfg = FdiConfig.defaults()
    n = int(np.ceil(cfg.calibration_time * cfg.sample_rate)) + 2
    sim = simulate(cfg.geometry(), n / cfg.sample_rate, cfg.sample_rate,
                   SmoothRandom(seed=seed), seed=seed)
    mons = {'core': Monitor(cfg.geometry(), cfg.monitor_config())}
    mons.update((k, c(cfg.geometry(), cfg.monitor_config())) for k, c in compiled.items())
    ns = {k: [] for k in mons}
    flags = np.zeros(cfg.m, dtype=bool)  # as the pipeline calls it: SampleSet.invalid
    clock = time.process_time_ns
    for k in range(n):
        stamp, row = float(sim.t[k]), sim.measurements[k]
        # timed: an epoch that every compiled Monitor starts and ends calibrating in the kernel
        timed = all(c.mode is Mode.CALIBRATING and c.state is not None
                    for name, c in mons.items() if name != 'core')
        for name, mon in mons.items():
            a = clock()
            mon.update(stamp, row, flags)
            b = clock()
            if timed and mon.mode is Mode.CALIBRATING:
                ns[name].append(b - a)
    calls = min(len(v) for v in ns.values())
    out = {k: _stats(np.asarray(v[:calls], dtype=np.int64)) for k, v in ns.items()}
    ref = mons['core']
    for k, mon in mons.items():
        out[k]['same_calibration'] = bool(
            np.allclose(mon.noise_std, ref.noise_std, rtol=1e-12, atol=0.0)
            and mon.threshold == ref.threshold)
    return out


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


class QuietOutputs:
    """A SessionOutputs that publishes nothing (the session's own costs, no transport's)."""

    def __init__(self, clock) -> None:
        self.event_at: list[int] = []  # clock() at each event published
        self._clock = clock

    def fused(self, r) -> None:
        pass

    def health(self, r) -> None:
        pass

    def event(self, ev) -> None:
        self.event_at.append(self._clock())

    def calibration(self, r, source, path, monitors) -> None:
        pass

    def diagnostics(self, stamp, statuses) -> None:
        pass

    def log(self, level, text) -> None:
        pass


#: rad/s: the default noise_std (1 deg/h), as bench/load.py
WHITE_NOISE = 4.8481e-6


def biased_gyros(rate: float, seconds: float, faults: tuple, seed: int) -> np.ndarray:
    """Return (n, 6) white gyro noise, a 10 sigma bias from each (gyro, onset s) of ``faults``."""
    n = int(round(seconds * rate))
    values = np.random.default_rng(seed).standard_normal((n, 6)) * WHITE_NOISE
    for gyro, onset in faults:
        values[int(round(onset * rate)):, gyro] += 10.0 * WHITE_NOISE
    return values


@contextmanager
def cold_threshold_cache(prefix: str):
    """
    Run the block with no threshold root known and an empty cache directory: a first start.

    The roots known before and XDG_CACHE_HOME are given back after it.
    """
    import tempfile

    from redundant_imu_fdi.core import threshold as th

    known = dict(th.KNOWN_ROOTS)
    th.KNOWN_ROOTS.clear()
    with tempfile.TemporaryDirectory(prefix=prefix) as cache:
        old = os.environ.get('XDG_CACHE_HOME')
        os.environ['XDG_CACHE_HOME'] = cache
        try:
            yield cache
        finally:
            if old is None:
                os.environ.pop('XDG_CACHE_HOME', None)
            else:
                os.environ['XDG_CACHE_HOME'] = old
            th.KNOWN_ROOTS.clear()
            th.KNOWN_ROOTS.update(known)


def _timed_sets(session, out: QuietOutputs, values: np.ndarray, rate: float, wall, cpu) -> tuple:
    """
    Push every set of ``values`` into the session, each set timed; return what the sets did.

    (rows: (what, set, wall ns, cpu ns, event after ns, threshold source) of the sets that end
    calibration, come first after it and isolate; normal: (wall, cpu) ns of the other monitored
    sets; cpu_at, core_at: per set its CPU ns and the core Monitor's epochs so far.)
    """
    n = values.shape[0]
    ended: list[float] = []  # the end of calibration, when the pipeline reports it
    report = session.pipeline.on_calibrated
    session.pipeline.on_calibrated = lambda stamp: (ended.append(stamp), report(stamp))
    push = session.push
    mon = session.pipeline.monitor
    core_at = np.zeros(n, dtype=np.int64)  # core Monitor epochs so far, after each set
    cpu_at = np.zeros(n, dtype=np.int64)
    cal_k, rows, normal = None, [], []
    t0 = 1.7e9
    for k in range(n):
        stamp, row = t0 + k / rate, values[k].tolist()
        a, c = wall(), cpu()
        results = []
        for i in range(6):
            results += push(i, stamp, row[i])
        w_ns, c_ns = wall() - a, cpu() - c
        cpu_at[k], core_at[k] = c_ns, getattr(mon, 'core_epochs', 0)
        modes = [r.mode.value for r in results]
        events = [ev for r in results for ev in r.events]
        if cal_k is None and ended:
            cal_k = k
            rows.append(('calibration_end', k, w_ns, c_ns, None, ''))
        elif cal_k is not None and k == cal_k + 1:
            rows.append(('first_monitored', k, w_ns, c_ns, None, ''))
        elif events:
            after = out.event_at[-1] - a if out.event_at else None
            rows.append(('isolation', k, w_ns, c_ns, after, events[0].threshold_source))
        elif cal_k is not None and modes:
            normal.append((w_ns, c_ns))
    return rows, normal, cpu_at, core_at


def _fault_spans(faults: tuple, rows: list, rate: float, cpu_at: np.ndarray,
                 core_at: np.ndarray, compiled: bool) -> list[dict]:
    """Return per fault the sets from its onset to its isolation: their CPU, core epochs."""
    isolated = [k for what, k, *_ in rows if what == 'isolation']
    spans = []
    for (gyro, onset), k1 in zip(faults, isolated):
        k0 = int(round(onset * rate))
        c = cpu_at[k0:k1] / 1e3
        spans.append({'gyro': gyro, 'sets': int(k1 - k0), 'cpu_median_us': float(np.median(c)),
                      'cpu_ms': float(c.sum() / 1e3),
                      'core_epochs': (int(core_at[k1 - 1] - core_at[k0 - 1])
                                      if compiled else None)})
    return spans


def transition_epoch_cost(rate: float = 1000.0, seconds: float = 17.0, calibration: float = 3.0,
                          faults: tuple = ((1, 10.0), (4, 15.0)), seed: int = 0) -> dict:
    """
    CPU and wall time of the epochs that end calibration and that isolate, as the node runs them.

    The node's session (FdiSession: compiled Monitor where numba is, the designer in the
    background, the output policy) without a transport, fed ``rate`` Hz of six gyros of white
    noise at the default noise_std with a 10 sigma bias on each (gyro, onset s) of ``faults``,
    from an empty threshold cache (every root designed in this run, off the data path). Each
    sample-set (its six pushes) is timed: CPU (time.process_time_ns of this process: the worker
    process's designs are not in it) and wall. ``event_after_us``: from the start of the deciding
    set's pushes to the event's publication. ``calibration_end``: the set in which the pipeline
    reported the end of calibration; ``first_monitored``: the set after it. ``normal``: the
    monitored sets that decided nothing. ``faults_to_isolation``: per fault, the sets from its
    onset to the set that isolated it: their CPU (median per set, and in all) and how many of
    their epochs the core Monitor ran instead of the compiled kernel (None without numba).
    """
    from redundant_imu_fdi.session import FdiSession

    cfg = FdiConfig.defaults().replace(sample_rate=float(rate), calibration_time=calibration,
                                       event_log='', calibration_file='')
    values = biased_gyros(rate, seconds, faults, seed)
    wall, cpu = time.perf_counter_ns, time.thread_time_ns
    out = QuietOutputs(wall)
    with cold_threshold_cache('bench_cold_cache_'):
        session = FdiSession(cfg, out, background_designs=True,
                             silence=lambda stamp: [0.0] * 6)
        session.load_calibration()
        rows, normal, cpu_at, core_at = _timed_sets(session, out, values, rate, wall, cpu)
        designer = session.designer
        pending, designed, bounds = designer.pending, designer.designed, designer.bounds_used
        session.close()
    spans = _fault_spans(faults, rows, rate, cpu_at, core_at, session.compiled)
    nw = np.array([w for w, _ in normal]) / 1e3
    nc = np.array([c for _, c in normal]) / 1e3
    return {
        'rate_hz': float(rate),
        'compiled': bool(session.compiled),
        'epochs': [{'what': what, 'at_s': k / rate, 'wall_us': w / 1e3, 'cpu_us': c / 1e3,
                    'event_after_us': None if after is None else after / 1e3,
                    'threshold_source': src}
                   for what, k, w, c, after, src in rows],
        'normal': {'wall_median_us': float(np.median(nw)), 'cpu_median_us': float(np.median(nc)),
                   'cpu_p99_us': float(np.percentile(nc, 99)), 'sets': int(nc.size)},
        'designs': {'designed': designed, 'bound_used': bounds, 'pending_at_end': pending},
        'faults_to_isolation': spans,
    }


def window_set_cost(rate: float = 1000.0, calibration: float = 10.0, block_time: float = 0.5,
                    seed: int = 3) -> dict:
    """
    CPU per sample-set of the node's session in the low-frequency test's re-measure window.

    FdiSession as in :func:`transition_epoch_cost` with ``block_time`` s blocks, six gyros of
    the dodecahedron in smooth random motion (a calibration in motion: the block test runs from
    its end), a 10 sigma bias on gyro 2 from calibration + 10 s: after its isolation the set
    left's test waits for a window of its own block means (core/block_test.py ``remeasure``).
    Per set its pushes' CPU (this thread): the median over the window's sets, over the 8 s
    before the fault, the isolating set's, and the core Monitor's epochs in the window (0: the
    window ran compiled).
    """
    from redundant_imu_fdi.session import FdiSession
    from redundant_imu_fdi.sim import Fault

    cfg = FdiConfig.defaults().replace(sample_rate=float(rate), calibration_time=calibration,
                                       event_log='', calibration_file='', block_time=block_time)
    onset = calibration + 10.0
    values = simulate(cfg.geometry(), onset + 12.0, rate, SmoothRandom(seed=seed), seed=seed,
                      faults=[Fault(2, 'bias', onset, size=10.0)]).measurements
    cpu = time.thread_time_ns
    with cold_threshold_cache('bench_window_cache_'):
        session = FdiSession(cfg, QuietOutputs(time.perf_counter_ns), background_designs=True,
                             silence=lambda stamp: [0.0] * 6)
        session.load_calibration()
        mon, push = session.pipeline.monitor, session.push
        sets, window, iso, core = [], [], None, 0
        for k in range(values.shape[0]):
            stamp, row, measuring = 1.7e9 + k / rate, values[k].tolist(), mon.block_measuring
            core0, c = getattr(mon, 'core_epochs', 0), cpu()
            events = [e for i in range(6) for r in push(i, stamp, row[i]) for e in r.events]
            c = cpu() - c
            if events and iso is None:
                iso = c
            elif measuring and iso is not None:
                window.append(c)
                core += getattr(mon, 'core_epochs', 0) - core0
            elif onset - 8.0 <= k / rate < onset:
                sets.append(c)
        session.close()
    return {'window_cpu_median_us': float(np.median(window)) / 1e3 if window else float('nan'),
            'window_sets': len(window), 'window_core_epochs': int(core),
            'before_cpu_median_us': float(np.median(sets)) / 1e3,
            'isolating_cpu_us': float('nan') if iso is None else iso / 1e3,
            'compiled': bool(session.compiled)}
