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
    wall, cpu, pcpu = time.perf_counter, time.thread_time_ns, time.process_time_ns
    th.KNOWN_ROOTS.clear()  # a cold cache: the node's first start
    tmp = tempfile.mkdtemp(prefix='bench_iso_window_')
    os.environ['XDG_CACHE_HOME'] = tmp
    cfg = FdiConfig.defaults().replace(sample_rate=float(rate), calibration_time=calibration,
                                       event_log=os.path.join(tmp, 'events.jsonl'),
                                       calibration_file=os.path.join(tmp, 'cal.yaml'))
    out = QuietOutputs(wall)
    session = FdiSession(cfg, out, background_designs=True, silence=lambda stamp: [0.0] * 6)
    session.load_calibration()
    designer = session.designer
    has_idle = hasattr(session, 'idle_step')
    use_idle = idle and has_idle
    if use_idle:
        session.idle_builds = True
    pieces: list = []  # (wall s, cpu ns, idle?)
    replies: list = []  # (wall s, cpu ns) of each design taken back, on the reply thread
    saves: list = []  # (wall s, cpu ns) of each cache save in this process
    in_idle = [False]
    step = designer.build_step

    def timed_step():
        if not designer._builds:  # noqa: SLF001 - a look-up, no piece
            return step()
        c = cpu()
        left = step()
        pieces.append((wall(), cpu() - c, in_idle[0]))
        return left
    designer.build_step = timed_step
    done = designer._done  # noqa: SLF001 - timed where it runs (the reply thread)

    def timed_done(*a):
        c = cpu()
        done(*a)
        replies.append((wall(), cpu() - c))
    designer._done = timed_done  # noqa: SLF001
    if designer.on_designed is not None:  # the tree whose node process saves the cache
        save = designer.on_designed

        def timed_save():
            c = cpu()
            save()
            saves.append((wall(), cpu() - c))
        designer.on_designed = timed_save
    ended: list = []
    report = session.pipeline.on_calibrated
    session.pipeline.on_calibrated = lambda stamp: (ended.append(stamp), report(stamp))
    push, period, pad = session.push, 1.0 / rate, pad_us * 1e-6
    lag = np.zeros(n)
    set_wall = np.zeros(n)
    set_cpu = np.zeros(n, dtype=np.int64)
    proc_at = np.zeros(n + 1, dtype=np.int64)
    main_at = np.zeros(n + 1, dtype=np.int64)
    marks: dict = {'isolation': [], 'event_after_ms': [], 'source': []}
    cal_k = None
    t_stamp = 1.7e9
    start = wall() + 0.05
    for k in range(n):
        due = start + k * period
        while True:  # the input thread with nothing waiting until the set is due
            now = wall()
            if now >= due:
                break
            if use_idle:
                in_idle[0] = True
                left = session.idle_step()
                in_idle[0] = False
                if left:
                    continue
            time.sleep(max(0.0, due - wall()))
        a = wall()
        lag[k] = a - due
        proc_at[k], main_at[k] = pcpu(), cpu()
        row = values[k].tolist()
        results = []
        c = cpu()
        for i in range(6):
            results += push(i, t_stamp + k * period, row[i])
        set_cpu[k] = cpu() - c
        set_wall[k] = wall() - a
        if pad:
            end = wall() + pad
            while wall() < end:
                pass
        if cal_k is None and ended:
            cal_k = k
        events = [ev for r in results for ev in r.events]
        if events:
            marks['isolation'].append(k)
            marks['event_after_ms'].append((out.event_at[-1] - a) * 1e3 if out.event_at else None)
            marks['source'].append(events[0].threshold_source)
    proc_at[n], main_at[n] = pcpu(), cpu()
    stats = {'designed': designer.designed, 'bound_used': designer.bounds_used,
             'pending_at_end': designer.pending}
    session.close()
    th.KNOWN_ROOTS.clear()
    delay = (lag + set_wall) * 1e3  # ms: the set's outputs after its due time
    w = int(round(WINDOW * rate))
    k_fault = int(round(min(o for _, o in faults) * rate))
    base0 = (cal_k or 0) + w
    baseline = {'sets': int(k_fault - base0),
                'delay_max_ms': float(delay[base0:k_fault].max()),
                'delay_p99_ms': float(np.percentile(delay[base0:k_fault], 99)),
                'lag_over_period_sets': int((lag[base0:k_fault] > period).sum()),
                'set_cpu_median_us': float(np.median(set_cpu[base0:k_fault]) / 1e3)}

    def window(what: str, k0: int, extra: dict) -> dict:
        k1 = min(n, k0 + w)
        t0, t1 = start + k0 * period, start + k1 * period
        pw = [(c, i) for t, c, i in pieces if t0 <= t < t1 + period]
        rw = [c for t, c in replies if t0 <= t < t1 + period]
        sw = [c for t, c in saves if t0 <= t < t1 + period]
        other = (proc_at[k1] - proc_at[k0]) - (main_at[k1] - main_at[k0])
        d = delay[k0:k1]
        return dict(what=what, at_s=k0 / rate, sets=k1 - k0, **extra,
                    delay_max_ms=float(d.max()),
                    delay_max_over_baseline=float(d.max() / baseline['delay_max_ms']),
                    lag_over_period_sets=int((lag[k0:k1] > period).sum()),
                    set_cpu_ms=float(set_cpu[k0:k1].sum() / 1e6),
                    set_cpu_max_us=float(set_cpu[k0:k1].max() / 1e3),
                    pieces_after_set=sum(not i for _, i in pw),
                    pieces_after_set_cpu_ms=sum(c for c, i in pw if not i) / 1e6,
                    pieces_idle=sum(bool(i) for _, i in pw),
                    pieces_idle_cpu_ms=sum(c for c, i in pw if i) / 1e6,
                    replies=len(rw), reply_thread_cpu_ms=sum(rw) / 1e6,
                    cache_saves_in_process=len(sw), cache_save_cpu_ms=sum(sw) / 1e6,
                    other_threads_cpu_ms=float(other / 1e6))
    windows = []
    if cal_k is not None:
        windows.append(window('calibration_end', cal_k, {}))
    for j, k in enumerate(marks['isolation']):
        windows.append(window(f'isolation {j + 1}', k, {
            'event_after_ms': marks['event_after_ms'][j], 'threshold_source': marks['source'][j]}))
    return {'rate_hz': rate, 'pad_us': pad_us, 'idle_builds': use_idle,
            'session_has_idle_step': has_idle, 'compiled': bool(session.compiled),
            'no_fault': baseline, 'windows': windows, 'designs': stats,
            'pieces_total': len(pieces),
            'pieces_idle_total': sum(bool(i) for _, _, i in pieces)}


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
