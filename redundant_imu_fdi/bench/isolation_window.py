"""
What the node's input thread does in the second after an isolation, paced at the sample rate.

The node's session (FdiSession, the designer in the background, the output policy, the event
log) without a transport, as bench/core_timing.transition_epoch_cost builds it, but fed in real
time: set k is due at k / rate s from the start and waits for it. Between two sets the loop is
the input thread with nothing waiting: where the session has ``idle_step`` (the builds run in
the input's idle moments) it runs it there, as fast_io.InputLoop does, else it sleeps.
``pad_us``: CPU burned after each set, standing for the node's DDS work (take, publish) so the
in-process loop has the node's headroom (at 1 kHz the node uses ~0.9 of a core; the session
alone ~0.15): a backlog then shows as lag.

Per set: lag (its start after its due time), wall and CPU of its pushes (this thread). Per
window (the ``WINDOW`` s from the set that ends calibration, and from each isolating set), what
ran: the build pieces (after a set, or idle), the design-reply thread's CPU (detectors, and the
cache save where the node process saves), the other threads' CPU (process minus this thread:
reply, fsync, calibration store), the largest output delay (lag + the set's wall: the fused
rate's delay past its due time) against the same before the first fault (the "no-fault max").

Runs against whichever tree is first on sys.path (no relative import), so two trees compare in
one session: ``PYTHONPATH=OLD python redundant_imu_fdi/bench/isolation_window.py`` (a tree whose
bench/core_timing has QuietOutputs).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

#: s of sets taken after the set that ends calibration, and after each isolating set
WINDOW = 1.0


class _Timed:
    """
    The designer's work, timed where it runs: build pieces, design replies, cache saves.

    Wraps the designer's methods in place (one session per run); ``in_idle`` is set by the loop
    while a piece runs in an idle moment.
    """

    def __init__(self, designer, wall, cpu) -> None:
        self.pieces: list = []  # (wall s, cpu ns, idle?)
        self.replies: list = []  # (wall s, cpu ns) of each design taken back, on the reply thread
        self.saves: list = []  # (wall s, cpu ns) of each cache save in this process
        self.in_idle = False
        step = designer.build_step

        def timed_step():
            if not designer._builds:  # noqa: SLF001 - a look-up, no piece
                return step()
            c = cpu()
            left = step()
            self.pieces.append((wall(), cpu() - c, self.in_idle))
            return left
        designer.build_step = timed_step
        done = designer._done  # noqa: SLF001 - timed where it runs (the reply thread)

        def timed_done(*a):
            c = cpu()
            done(*a)
            self.replies.append((wall(), cpu() - c))
        designer._done = timed_done  # noqa: SLF001
        if designer.on_designed is not None:  # the tree whose node process saves the cache
            save = designer.on_designed

            def timed_save():
                c = cpu()
                save()
                self.saves.append((wall(), cpu() - c))
            designer.on_designed = timed_save


class _Paced:
    """Per set of a paced run: its lag, wall and CPU, the process and thread CPU at its start."""

    def __init__(self, n: int, rate: float) -> None:
        self.n, self.rate, self.period = n, rate, 1.0 / rate
        self.lag = np.zeros(n)
        self.set_wall = np.zeros(n)
        self.set_cpu = np.zeros(n, dtype=np.int64)
        self.proc_at = np.zeros(n + 1, dtype=np.int64)
        self.main_at = np.zeros(n + 1, dtype=np.int64)
        self.marks: dict = {'isolation': [], 'event_after_ms': [], 'source': []}
        self.cal_k = None
        self.start = 0.0

    def delay_ms(self) -> np.ndarray:
        """Return each set's outputs after its due time, ms (lag + the set's wall)."""
        return (self.lag + self.set_wall) * 1e3


def _wait_due(session, timed: _Timed, due: float, use_idle: bool, wall) -> None:
    """Be the input thread with nothing waiting until ``due``: idle builds, else sleep."""
    while True:
        now = wall()
        if now >= due:
            return
        if use_idle:
            timed.in_idle = True
            left = session.idle_step()
            timed.in_idle = False
            if left:
                continue
        time.sleep(max(0.0, due - wall()))


def _paced_run(session, out, timed: _Timed, values: np.ndarray, rate: float, pad_us: float,
               use_idle: bool, ended: list) -> _Paced:
    """Feed set k of ``values`` at its due time k / rate; return each set's timing."""
    wall, cpu, pcpu = time.perf_counter, time.thread_time_ns, time.process_time_ns
    n = values.shape[0]
    p = _Paced(n, rate)
    push, period, pad = session.push, p.period, pad_us * 1e-6
    t_stamp = 1.7e9
    p.start = start = wall() + 0.05
    for k in range(n):
        due = start + k * period
        _wait_due(session, timed, due, use_idle, wall)
        a = wall()
        p.lag[k] = a - due
        p.proc_at[k], p.main_at[k] = pcpu(), cpu()
        row = values[k].tolist()
        results = []
        c = cpu()
        for i in range(6):
            results += push(i, t_stamp + k * period, row[i])
        p.set_cpu[k] = cpu() - c
        p.set_wall[k] = wall() - a
        if pad:
            end = wall() + pad
            while wall() < end:
                pass
        if p.cal_k is None and ended:
            p.cal_k = k
        events = [ev for r in results for ev in r.events]
        if events:
            p.marks['isolation'].append(k)
            after = (out.event_at[-1] - a) * 1e3 if out.event_at else None
            p.marks['event_after_ms'].append(after)
            p.marks['source'].append(events[0].threshold_source)
    p.proc_at[n], p.main_at[n] = pcpu(), cpu()
    return p


def _baseline(p: _Paced, k_fault: int) -> dict:
    """Return the figures of the calibrated sets before the first fault (the no-fault max)."""
    delay = p.delay_ms()
    base0 = (p.cal_k or 0) + int(round(WINDOW * p.rate))
    return {'sets': int(k_fault - base0),
            'delay_max_ms': float(delay[base0:k_fault].max()),
            'delay_p99_ms': float(np.percentile(delay[base0:k_fault], 99)),
            'lag_over_period_sets': int((p.lag[base0:k_fault] > p.period).sum()),
            'set_cpu_median_us': float(np.median(p.set_cpu[base0:k_fault]) / 1e3)}


def _window(p: _Paced, timed: _Timed, baseline: dict, what: str, k0: int, extra: dict) -> dict:
    """Return what ran in the WINDOW s of sets from set ``k0``: delays, pieces, other threads."""
    rate, period, delay = p.rate, p.period, p.delay_ms()
    k1 = min(p.n, k0 + int(round(WINDOW * rate)))
    t0, t1 = p.start + k0 * period, p.start + k1 * period
    pw = [(c, i) for t, c, i in timed.pieces if t0 <= t < t1 + period]
    rw = [c for t, c in timed.replies if t0 <= t < t1 + period]
    sw = [c for t, c in timed.saves if t0 <= t < t1 + period]
    other = (p.proc_at[k1] - p.proc_at[k0]) - (p.main_at[k1] - p.main_at[k0])
    d = delay[k0:k1]
    return dict(what=what, at_s=k0 / rate, sets=k1 - k0, **extra,
                delay_max_ms=float(d.max()),
                delay_max_over_baseline=float(d.max() / baseline['delay_max_ms']),
                lag_over_period_sets=int((p.lag[k0:k1] > period).sum()),
                set_cpu_ms=float(p.set_cpu[k0:k1].sum() / 1e6),
                set_cpu_max_us=float(p.set_cpu[k0:k1].max() / 1e3),
                pieces_after_set=sum(not i for _, i in pw),
                pieces_after_set_cpu_ms=sum(c for c, i in pw if not i) / 1e6,
                pieces_idle=sum(bool(i) for _, i in pw),
                pieces_idle_cpu_ms=sum(c for c, i in pw if i) / 1e6,
                replies=len(rw), reply_thread_cpu_ms=sum(rw) / 1e6,
                cache_saves_in_process=len(sw), cache_save_cpu_ms=sum(sw) / 1e6,
                other_threads_cpu_ms=float(other / 1e6))


def run(rate: float = 1000.0, seconds: float = 17.0, calibration: float = 3.0,
        faults: tuple = ((1, 10.0), (4, 15.0)), seed: int = 0, pad_us: float = 0.0,
        idle: bool = True) -> dict:
    """Run the paced session once from a cold threshold cache; return the windows' figures."""
    from redundant_imu_fdi.bench.core_timing import QuietOutputs
    from redundant_imu_fdi.config import FdiConfig
    from redundant_imu_fdi.core import threshold as th
    from redundant_imu_fdi.session import FdiSession

    noise = 4.8481e-6  # rad/s: the default noise_std, as bench/load.py
    n = int(round(seconds * rate))
    values = np.random.default_rng(seed).standard_normal((n, 6)) * noise
    for gyro, onset in faults:
        values[int(round(onset * rate)):, gyro] += 10.0 * noise
    th.KNOWN_ROOTS.clear()  # a cold cache: the node's first start
    tmp = tempfile.mkdtemp(prefix='bench_iso_window_')
    os.environ['XDG_CACHE_HOME'] = tmp
    cfg = FdiConfig.defaults().replace(sample_rate=float(rate), calibration_time=calibration,
                                       event_log=os.path.join(tmp, 'events.jsonl'),
                                       calibration_file=os.path.join(tmp, 'cal.yaml'))
    out = QuietOutputs(time.perf_counter)
    session = FdiSession(cfg, out, background_designs=True, silence=lambda stamp: [0.0] * 6)
    session.load_calibration()
    designer = session.designer
    has_idle = hasattr(session, 'idle_step')
    use_idle = idle and has_idle
    if use_idle:
        session.idle_builds = True
    timed = _Timed(designer, time.perf_counter, time.thread_time_ns)
    ended: list = []
    report = session.pipeline.on_calibrated
    session.pipeline.on_calibrated = lambda stamp: (ended.append(stamp), report(stamp))
    p = _paced_run(session, out, timed, values, rate, pad_us, use_idle, ended)
    stats = {'designed': designer.designed, 'bound_used': designer.bounds_used,
             'pending_at_end': designer.pending}
    session.close()
    th.KNOWN_ROOTS.clear()
    baseline = _baseline(p, int(round(min(o for _, o in faults) * rate)))
    windows = []
    if p.cal_k is not None:
        windows.append(_window(p, timed, baseline, 'calibration_end', p.cal_k, {}))
    for j, k in enumerate(p.marks['isolation']):
        windows.append(_window(p, timed, baseline, f'isolation {j + 1}', k, {
            'event_after_ms': p.marks['event_after_ms'][j],
            'threshold_source': p.marks['source'][j]}))
    return {'rate_hz': rate, 'pad_us': pad_us, 'idle_builds': use_idle,
            'session_has_idle_step': has_idle, 'compiled': bool(session.compiled),
            'no_fault': baseline, 'windows': windows, 'designs': stats,
            'pieces_total': len(timed.pieces),
            'pieces_idle_total': sum(bool(i) for _, _, i in timed.pieces)}


def main(argv: list[str] | None = None) -> int:
    """Print run()'s figures as JSON (one run)."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--rate', type=float, default=1000.0)
    ap.add_argument('--seconds', type=float, default=17.0)
    ap.add_argument('--pad-us', type=float, default=0.0)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--no-idle', action='store_true', help='builds after the sets only')
    a = ap.parse_args(argv)
    r = run(a.rate, a.seconds, seed=a.seed, pad_us=a.pad_us, idle=not a.no_idle)
    import redundant_imu_fdi
    r['tree'] = os.path.dirname(os.path.dirname(redundant_imu_fdi.__file__))
    json.dump(r, sys.stdout, indent=1)
    sys.stdout.write('\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
