"""
The "Real flights" section of docs/results.md.

Quadrotor flight segments (four Xsens DOT IMUs, 120 Hz, each segment starting in the air),
read with formats/ansfl_quad.py and run through cli.realdata.evaluate (the offline pipeline,
the compiled Monitor where it covers the method) with only the user-level parameters
(USER: channels, axes, rate from the files; calibration 10 s; noise estimated).

Per flight and method (this project's default, ``method: px4``), gyros only unless asked:

- healthy: the isolations (every one is false: the IMUs are believed healthy);
- a bias on FAULT_CHANNEL from ONSET (and from LATE_ONSET for 10 deg/s where the flight is
  long enough) for each size of SIZES (:func:`bias_schedule`): the delay to the first
  isolation of its IMU within HORIZON s (5 deg/s: within HORIZON_5 s, the issue's window, or to
  the segment's end), and anything else isolated. The smallest bias (:func:`smallest_within`)
  is the smallest swept size from which every larger one is isolated within HORIZON in every
  run, an upper bound at the sweep's resolution (:func:`smallest_bounds`, :func:`half_verdict`:
  the goal's verdict compares the intervals);
- the channel stuck (its output frozen at its value at ONSET) and noise x3 on it (white noise
  of std sqrt(8) times its estimated noise added: the total is three times the estimate),
  each run to HORIZON_5 s after the onset or the segment's end;
- with the accelerometers on (default method only): healthy, and ACCEL_SIZE on each of
  ACCEL_CHANNELS (z, then x of imu_3) from each of ACCEL_ONSETS that fits, each run to
  HORIZON s after the onset: the delay to the first isolation of its IMU.

ArduPilot's gyro consistency check is applied to the same samples and the same faults as its
arming check does, run continuously over the whole segment (:func:`ardupilot_study`): each gyro
against the primary, vector difference over 5 deg/s, in two readings (AP_RULES): failed when it
has not passed for 10 s (AP_Arming with a pass time per gyro: "5 deg/s for 10 s", the row the
table compares), and failed at the first inconsistent sample (AP_Arming as it is now, whose 10 s
is the time it must pass before it clears). Its gyros are low-passed first as ArduPilot's are
(INS_GYRO_FILTER 20 Hz; two first-order sections here). FAULT_CHANNEL is on imu_3, not the
primary imu_1: a fault on the primary makes every other gyro inconsistent with it, which this
rule cannot tell apart.

The flights are split up front: DEVELOPMENT (the segments the detector's choices for flight were
made on) and the rest, reported apart as held out.
"""
from __future__ import annotations

import math
import os
from pathlib import Path
import time
from typing import Any, Callable

import numpy as np

DEG = math.pi / 180.0
REPO = Path(__file__).resolve().parents[2]
DEFAULT_SOURCE = REPO / '..' / 'shared' / 'realdata' / 'ansfl_quad'
#: chosen before any run: two early horizontal sessions, one of the rough later ones, two
#: vertical; every other segment is held out
DEVELOPMENT = ('Horizontal/path_1', 'Horizontal/path_2', 'Horizontal/path_16',
               'Vertical/path_1', 'Vertical/path_6')
USER = {'calibration_time': 10.0, 'noise_std': [0.0]}
#: settings of this project's row beyond USER: none by default (its row is the node's
#: defaults, the bounded SPRT step and the settling after calibration included); --set adds
FLIGHT: dict[str, Any] = {}
#: the IMUs every Monitor run keeps (1-based; None: all): --imus, a vehicle with fewer IMUs
IMUS: tuple[int, ...] | None = None
FAULT_IMU = 'imu_3'
FAULT_CHANNEL = 'imu3_gx'
ACCEL_CHANNELS = ('imu3_az', 'imu3_ax')
ACCEL_SIZE = 5.0  # m/s^2
ACCEL_ONSETS = (12.0,)  # s of recording time: more with --accel-onsets
ONSET = 12.0  # s of recording time: 2 s after the 10 s calibration
LATE_ONSET = 20.0  # s: the second onset of the 10 deg/s bias
SIZES = (3.0, 5.0, 7.0, 10.0, 14.0, 20.0, 28.0)  # deg/s
DELAY_SIZES = (5.0, 10.0, 20.0)  # deg/s: the table's delay columns
HORIZON = 5.0  # s
HORIZON_5 = 15.0  # s: the window for 5 deg/s
METHODS = ('default', 'px4')
AP_THRESHOLD = 5.0 * DEG  # rad/s
AP_TIME = 10.0  # s
AP_FILTER_HZ = 20.0  # INS_GYRO_FILTER
TITLE = 'Real flights'


def flights(source: Path) -> list[tuple[str, Path, bool]]:
    """(name, IMU_1.csv, held out) of every segment under ``source``, development first."""
    found = sorted(
        (p.parent for p in Path(source).glob('*/path_*/IMU_1.csv')),
        key=lambda d: (d.parent.name, int(d.name.split('_')[1])),
    )
    out = [(f'{d.parent.name}/{d.name}', d / 'IMU_1.csv') for d in found]
    dev = [(n, p, False) for n, p in out if n in DEVELOPMENT]
    return dev + [(n, p, True) for n, p in out if n not in DEVELOPMENT]


def no_accel() -> dict[str, list]:
    """Parameters that take the accelerometers out (the gyros alone)."""
    from .results_real import NO_ACCEL

    return dict(NO_ACCEL)


def _extra(method: str, accel: bool) -> dict[str, Any]:
    extra = dict(USER)
    if not accel:
        extra.update(no_accel())
    if method != 'default':
        extra['method'] = method
    else:
        extra.update(FLIGHT)
    return extra


def gyro_extra(method: str = 'default') -> dict[str, Any]:
    """Return the study's parameters of ``method``'s row, gyros only (USER, no accelerometers)."""
    return _extra(method, False)


def imu_subset(rec: Path, imus: tuple[int, ...], accel: bool = False) -> dict[str, Any]:
    """
    Return the recording's channel parameters restricted to IMUs ``imus`` (1-based: imu_1...).

    Every per-channel list (names, topics, fields, quantization; axes three values a channel,
    accelerometer positions too) and device_names keep the chosen IMUs' entries only: a
    vehicle with those IMUs alone. ``accel``: the accelerometers' too (else none: gyros only).
    """
    from redundant_imu_fdi.formats import ansfl_quad, params

    rec_ = ansfl_quad.load_recording(rec)
    keep = {f'imu_{i}' for i in imus}
    missing = keep - {imu.name for imu in rec_.imus}
    if missing:
        raise ValueError(f'imus: {sorted(missing)} not in the recording')
    mask = [imu.name in keep for imu in rec_.imus for _ in range(3)]
    full = params.node_parameters(rec_)
    out: dict[str, Any] = {'device_names': [imu.name for imu in rec_.imus if imu.name in keep]}
    for key, value in full.items():
        if not isinstance(value, list) or key == 'device_names':
            continue
        if key.startswith('accel_') and not accel:
            out[key] = []
            continue
        per = len(value) // len(mask) if len(value) % len(mask) == 0 else 0
        if per:
            out[key] = [v for k, v in enumerate(value) if mask[k // per]]
    return out


# ------------------------------------------------------------------ the fault schedule
def bias_schedule(sizes: tuple[float, ...], duration: float) -> list[tuple[float, float, float]]:
    """
    Return (size deg/s, onset s, window s) of every bias run a ``duration`` s segment fits.

    Each size from ONSET (10 deg/s from LATE_ONSET too) where onset + HORIZON fits. The window
    is HORIZON; for 5 deg/s HORIZON_5 cut at the segment's end: its delay column counts the
    runs whose whole HORIZON_5 fits, its within-HORIZON outcome counts every run.
    """
    out = []
    for size in sizes:
        for onset in (ONSET, LATE_ONSET) if size == 10.0 else (ONSET,):
            if onset + HORIZON <= duration:
                window = HORIZON_5 if size == 5.0 else HORIZON
                out.append((size, onset, min(window, duration - onset)))
    return out


def kind_window(duration: float) -> float | None:
    """Return the stuck and noise runs' window (from ONSET): HORIZON_5 cut at the end, or None."""
    return None if ONSET + HORIZON > duration else min(HORIZON_5, duration - ONSET)


def kind_size(kind: str, noise_std: float) -> float | None:
    """Return the injection size: stuck 0 (unused); noise ×3 sqrt(8) × the estimated std."""
    if kind == 'noise':
        return math.sqrt(8.0) * noise_std if math.isfinite(noise_std) else None
    return 0.0


def _end(onset: float, window: float, duration: float) -> float | None:
    """Return the replay's end: onset + window, or None (the segment's end) when it is reached."""
    return onset + window if onset + window < duration else None


# ------------------------------------------------------------------ ArduPilot
#: the two readings of ArduPilot's gyro arming check, each run continuously: 'ardupilot', a
#: gyro failed once it has not been within AP_THRESHOLD of the primary for AP_TIME (AP_Arming
#: with one pass time per gyro); 'ardupilot_now', inconsistent at the first sample over
#: AP_THRESHOLD (AP_Arming as it is now: the AP_TIME of passes it then needs only delays the
#: clearing, not the first failure)
AP_RULES = {'ardupilot': AP_TIME, 'ardupilot_now': 0.0}


def low_pass(x: np.ndarray, rate: float, cutoff: float) -> np.ndarray:
    """Two first-order low-pass sections at ``cutoff`` Hz along axis 0."""
    alpha = 1.0 - math.exp(-2.0 * math.pi * cutoff / rate)
    y = np.array(x, float)
    for _ in range(2):
        acc = y[0].copy()
        for k in range(y.shape[0]):
            acc += alpha * (y[k] - acc)
            y[k] = acc
    return y


def consistency_flags(t: np.ndarray, g: np.ndarray, threshold: float,
                      hold: float) -> list[float | None]:
    """
    Return the first time each IMU fails (None: never), ``g`` (n, imus, 3) rad/s filtered.

    Inconsistent: |g_i - g_primary| > threshold (vector norm); failed when it has been
    inconsistent for ``hold`` s without a pass (hold 0: at the first inconsistent sample).
    The primary (IMU 0) is never failed by the rule itself.
    """
    bad = np.linalg.norm(g - g[:, :1, :], axis=2) > threshold  # (n, imus)
    out: list[float | None] = [None]
    for i in range(1, g.shape[1]):
        last_pass = np.maximum.accumulate(np.where(~bad[:, i], np.arange(t.size), 0))
        hit = np.flatnonzero(bad[:, i] & (t - t[last_pass] >= hold))
        out.append(float(t[hit[0]]) if hit.size else None)
    return out


def ardupilot_flags(t: np.ndarray, gyro: np.ndarray, rate: float,
                    threshold: float = AP_THRESHOLD, hold: float = AP_TIME) -> list[float | None]:
    """Return consistency_flags on the gyros low-passed as ArduPilot's are (AP_FILTER_HZ)."""
    return consistency_flags(t, low_pass(gyro, rate, AP_FILTER_HZ), threshold, hold)


def ardupilot_samples(rec_path: Path) -> tuple[np.ndarray, np.ndarray, list[str], float]:
    """Return (t, gyro (n, imus, 3) rad/s, names, rate) of a recording, cut to its shortest IMU."""
    from redundant_imu_fdi.formats import ansfl_quad

    rec = ansfl_quad.load_recording(rec_path)
    n = min(imu.n for imu in rec.imus)
    gyro = np.stack([imu.gyro[:n] for imu in rec.imus], axis=1)
    names = [c for imu in rec.imus for c in imu.channel_names]
    return rec.imus[0].t[:n], gyro, names, rec.sample_rate()


def faulty_gyro(samples: tuple, faults: list[tuple[str, float, float]]) -> np.ndarray:
    """Return the gyros (n, imus, 3) with ``faults`` (kind, onset, size) on FAULT_CHANNEL."""
    from .realdata import inject, Injection

    t, gyro, names, _ = samples
    if not faults:
        return gyro
    n, ch = t.size, names.index(FAULT_CHANNEL)
    flat = gyro.reshape(n, -1).T.ravel()  # channel-major, channels in ``names`` order
    idx = np.repeat(np.arange(len(names)), n)
    vals = inject(idx, np.tile(t, len(names)), flat,
                  [Injection(ch, k, o, s) for k, o, s in faults], 0.0, 0.0)
    return vals.reshape(len(names), n).T.reshape(gyro.shape)


def ardupilot_run(samples: tuple, faults: list[tuple[str, float, float]]) -> dict[str, list]:
    """Return the flags of every AP_RULES rule, ``faults`` (kind, onset, size) on FAULT_CHANNEL."""
    t, rate = samples[0], samples[3]
    g = low_pass(faulty_gyro(samples, faults), rate, AP_FILTER_HZ)
    return {rule: consistency_flags(t, g, AP_THRESHOLD, hold) for rule, hold in AP_RULES.items()}


def ardupilot_outcome(flags: list[float | None], onset: float, window: float) -> dict[str, Any]:
    """Return the delay to FAULT_IMU's failure in [onset, onset + window]; others by then."""
    fi = int(FAULT_IMU.split('_')[1]) - 1
    hit = flags[fi]
    found = hit is not None and onset <= hit <= onset + window
    return {'delay': hit - onset if found else None, 'window': window,
            'others': [f'imu_{i + 1}' for i, f in enumerate(flags)
                       if f is not None and i != fi and f <= onset + window]}


def ardupilot_study(rec: Path, duration: float, sizes: tuple[float, ...],
                    kinds: tuple[str, ...], noise_std: float) -> dict[str, dict]:
    """Run every AP_RULES rule on the Monitor runs' faults (``noise_std``: the estimate)."""
    samples = ardupilot_samples(rec)
    out = {rule: {'healthy': [(f'imu_{i + 1}', f) for i, f in enumerate(flags) if f is not None],
                  'bias': {}}
           for rule, flags in ardupilot_run(samples, []).items()}
    for size, onset, window in bias_schedule(sizes, duration):
        for rule, flags in ardupilot_run(samples, [('bias', onset, size * DEG)]).items():
            out[rule]['bias'][(size, onset)] = ardupilot_outcome(flags, onset, window)
    window = kind_window(duration)
    for kind in kinds:
        size = kind_size(kind, noise_std)
        if window is None or size is None:
            continue
        for rule, flags in ardupilot_run(samples, [(kind, ONSET, size)]).items():
            out[rule][kind] = ardupilot_outcome(flags, ONSET, window)
    return out


# ------------------------------------------------------------------ runs
def _run(rec: Path, method: str, accel: bool = False, inject: list[str] = (),
         end: float | None = None) -> dict[str, Any]:
    from .realdata import evaluate

    return evaluate(rec, _with_imus(rec, _extra(method, accel), accel), list(inject),
                    fmt='ansfl_quad', end=end)


def _with_imus(rec: Path, extra: dict[str, Any], accel: bool) -> dict[str, Any]:
    """Return ``extra`` restricted to IMUS (unchanged when IMUS is None)."""
    return extra if IMUS is None else {**extra, **imu_subset(rec, IMUS, accel)}


def _device_of(channel: str) -> str:
    return channel.split('_')[0]


def fault_outcome(r: dict, channel: str, onset: float, accel: bool = False) -> dict[str, Any]:
    """Delay to the first isolation of ``channel``'s IMU; what else was isolated."""
    pool = r['accel_isolations'] if accel else r['isolations']
    dev = _device_of(channel)
    mine = [d for d in pool if _device_of(d['channel']) == dev and d['t'] >= onset]
    first = min((d['t'] for d in mine), default=None)
    others = sorted({d['channel'] for d in r['isolations'] + r.get('accel_isolations', [])
                     if _device_of(d['channel']) != dev})
    return {'delay': None if first is None else first - onset, 'others': others,
            'events': [d['reason'] for d in r['other_events'] + r.get('accel_other_events', [])]}


def accel_study(rec: Path, duration: float,
                accel_onsets: tuple[float, ...] = ACCEL_ONSETS) -> dict[str, Any]:
    """Run the default method with the accelerometers on: healthy, ACCEL_SIZE per channel."""
    h = _run(rec, 'default', accel=True)
    res: dict[str, Any] = {
        'accel_healthy': [(d['channel'], d['t']) for d in h['accel_isolations']
                          + h['isolations']],
        'accel_max_stat': max(h['accel_max_stat_over_b'].values(), default=0.0),
        'accel_bias': {}}
    for channel in ACCEL_CHANNELS:
        for onset in accel_onsets:
            if onset + HORIZON > duration:
                continue
            r = _run(rec, 'default', accel=True, inject=[f'{channel}:bias:{onset}:{ACCEL_SIZE}'],
                     end=onset + HORIZON)
            res['accel_bias'][(channel, onset)] = fault_outcome(r, channel, onset, accel=True)
    return res


def method_study(rec: Path, method: str, duration: float, sizes: tuple[float, ...],
                 kinds: tuple[str, ...]) -> dict[str, Any]:
    """Run one method on one flight, gyros only: healthy, the bias schedule, stuck, noise."""
    res: dict[str, Any] = {}
    healthy = _run(rec, method)
    res['healthy'] = [(d['channel'], d['t']) for d in healthy['isolations']]
    res['healthy_events'] = [d['reason'] for d in healthy['other_events']]
    res['max_stat'] = max(healthy['max_stat_over_b'].values(), default=0.0)
    res['calibrated_at'] = healthy['calibrated_at']
    res['noise_est'] = est = healthy['noise_estimate'].get(FAULT_CHANNEL, math.nan)
    res['bias'] = {}
    for size, onset, window in bias_schedule(sizes, duration):
        r = _run(rec, method, inject=[f'{FAULT_CHANNEL}:bias:{onset}:{size * DEG}'],
                 end=_end(onset, window, duration))
        res['bias'][(size, onset)] = {**fault_outcome(r, FAULT_CHANNEL, onset), 'window': window}
    window = kind_window(duration)
    for kind in kinds:
        size = kind_size(kind, est)
        if window is None or size is None:
            continue
        r = _run(rec, method, inject=[f'{FAULT_CHANNEL}:{kind}:{ONSET}:{size}'],
                 end=_end(ONSET, window, duration))
        res[kind] = {**fault_outcome(r, FAULT_CHANNEL, ONSET), 'window': window}
    return res


def study_flight(name: str, rec: Path, sizes: tuple[float, ...] = SIZES,
                 methods: tuple[str, ...] = METHODS, accel: bool = True,
                 kinds: tuple[str, ...] = ('stuck', 'noise'),
                 accel_onsets: tuple[float, ...] = ACCEL_ONSETS) -> dict[str, Any]:
    """Run everything on one flight (module docstring); ArduPilot's rules on the same faults."""
    from redundant_imu_fdi.formats import ansfl_quad

    t0, c0 = time.perf_counter(), time.process_time()
    duration = ansfl_quad.load_recording(rec).duration
    out: dict[str, Any] = {'name': name, 'duration': duration, 'methods': {}}
    for method in methods:
        out['methods'][method] = method_study(rec, method, duration, sizes, kinds)
        if accel and method == 'default':
            out['methods'][method].update(accel_study(rec, duration, accel_onsets))
    est = next((r['noise_est'] for r in out['methods'].values()), math.nan)
    if IMUS is None:  # its rules index the recording's four IMUs (imu_1 the primary)
        out['methods'].update(ardupilot_study(rec, duration, sizes, kinds, est))
    out['wall_s'] = time.perf_counter() - t0
    out['cpu_s'] = time.process_time() - c0
    return out


# ------------------------------------------------------------------ summary
ROWS = (('default', "this project's default"), ('px4', '`method: px4` (PX4 EKF2 selector)'),
        ('ardupilot', "ArduPilot's gyro consistency (5 deg/s for 10 s, continuous)"),
        ('ardupilot_now', "ArduPilot's check as it is now (fails at the first sample over "
                          '5 deg/s), continuous'))


def bias_runs(studies: list[dict], method: str, size: float,
              full_window: bool = False) -> list[dict]:
    """Return every ``size`` deg/s bias run's outcome (``full_window``: those not cut short)."""
    want = (HORIZON_5 if size == 5.0 else HORIZON) if full_window else 0.0
    return [v for s in studies for (sz, _), v in s['methods'][method]['bias'].items()
            if sz == size and v.get('window', want) >= want - 1e-9]


def smallest_within(studies: list[dict], method: str, sizes: tuple[float, ...]) -> float | None:
    """
    Return the smallest swept size from which every larger one is isolated within HORIZON.

    In every run of that size (each flight, each onset) and of every larger size run; None
    when even the largest size run fails somewhere.
    """
    smallest = None
    for size in sorted(sizes, reverse=True):
        runs = bias_runs(studies, method, size)
        if not runs:
            continue
        if not all(v['delay'] is not None and v['delay'] <= HORIZON for v in runs):
            break
        smallest = size
    return smallest


def smallest_bounds(studies: list[dict], method: str,
                    sizes: tuple[float, ...]) -> tuple[float, float]:
    """
    Return (lo, hi): the smallest bias lies in (lo, hi] at the sweep's resolution.

    hi is :func:`smallest_within` (inf: none up to the largest size), lo the largest swept size
    under hi missed within HORIZON in some run (0: hi is the smallest swept size run). A swept
    size is only an upper bound: the true smallest may be anywhere above the size missed.
    """
    hi = smallest_within(studies, method, sizes)
    top = math.inf if hi is None else hi
    missed = [z for z in sizes if z < top and bias_runs(studies, method, z)]
    return (max(missed) if missed else 0.0), top


def half_verdict(default: tuple[float, float], px4: tuple[float, float]) -> str:
    """
    Return whether the default's smallest bias is at most half of PX4's, given both intervals.

    Each is (lo, hi] (:func:`smallest_bounds`): 'holds' when hi_default <= lo_px4 / 2 (true
    for any values in the intervals), 'does not hold' when lo_default >= hi_px4 / 2 (the
    default's exceeds lo_default), else 'undecided at this resolution'.
    """
    if default[1] <= px4[0] / 2.0:
        return 'holds'
    if default[0] >= px4[1] / 2.0:
        return 'does not hold'
    return 'undecided at this resolution'


def _interval(name: str, lo: float, hi: float) -> str:
    """Return 'default 32 deg/s (over 30)': the size found, the largest missed below it."""
    if math.isinf(hi):
        return f'{name} none up to {lo:g} deg/s'
    return f'{name} {hi:g} deg/s' + (f' (over {lo:g})' if lo > 0 else ' (at most)')


def summarize(studies: list[dict], method: str, sizes: tuple[float, ...] = SIZES) -> dict:
    """Return the table's row for one method over ``studies``."""
    rows = [s['methods'][method] for s in studies]
    delays = {}
    for size in DELAY_SIZES:
        runs = bias_runs(studies, method, size, full_window=True)
        delays[size] = ([v['delay'] for v in runs if v['delay'] is not None], len(runs))
    found = {}
    for kind in ('stuck', 'noise'):
        runs = [r[kind] for r in rows if kind in r]
        found[kind] = (sum(v['delay'] is not None for v in runs), len(runs))
    wrong = sum(bool(v.get('others')) for r in rows for v in
                list(r['bias'].values()) + [r[k] for k in ('stuck', 'noise') if k in r])
    return {'healthy': sum(len(r['healthy']) for r in rows),
            'flights_with': sum(bool(r['healthy']) for r in rows), 'n': len(studies),
            'smallest': smallest_within(studies, method, sizes), 'delays': delays,
            'found': found, 'wrong': wrong}


def _delay_cell(got: list[float], n: int) -> str:
    if not n:
        return '–'
    if not got:
        return f'never (0 of {n})'
    return (f'median {np.median(got):.2f} s, max {max(got):.2f} s ({len(got)} of {n})')


TABLE_HEAD = [
    '| method | flights | healthy isolations (flights with any) | smallest bias isolated within '
    '5 s in every run | delay at 5 deg/s (15 s window) | delay at 10 deg/s | delay at 20 deg/s '
    '| stuck found (15 s) | noise ×3 found (15 s) | fault runs with another IMU isolated |',
    '|---|---|---|---|---|---|---|---|---|---|']


def table(studies: list[dict], methods=ROWS, group: str = 'all',
          sizes: tuple[float, ...] = SIZES) -> list[str]:
    """Return the markdown rows of the Real flights table, one per method, under TABLE_HEAD."""
    L = list(TABLE_HEAD)
    for key, label in methods:
        if not studies or key not in studies[0]['methods']:
            continue
        s = summarize(studies, key, sizes)
        ran = any(st['methods'][key]['bias'] for st in studies)
        smallest = f"{s['smallest']:g} deg/s" if s['smallest'] is not None else \
            (f'none up to {max(sizes):g} deg/s' if ran else 'not run')
        found = {k: (f'{a} of {b}' if b else 'not run') for k, (a, b) in s['found'].items()}
        L.append(f"| {label} | {group} ({s['n']}) | {s['healthy']} ({s['flights_with']} of "
                 f"{s['n']}) | {smallest} | "
                 + ' | '.join(_delay_cell(*s['delays'][z]) for z in DELAY_SIZES)
                 + f" | {found['stuck']} | {found['noise']} | {s['wrong']} |")
    return L


def sweep_line(studies: list[dict], methods=ROWS, sizes: tuple[float, ...] = SIZES) -> str:
    """Return, per method, the runs of each swept size isolated within HORIZON (found/runs)."""
    parts = []
    for key, label in methods:
        if not studies or key not in studies[0]['methods']:
            continue
        cells = []
        for size in sizes:
            runs = bias_runs(studies, key, size)
            hit = sum(v['delay'] is not None and v['delay'] <= HORIZON for v in runs)
            cells.append(f'{size:g}: {hit}/{len(runs)}')
        parts.append(f"{label.split(' (')[0]} {', '.join(cells)}")
    return (f'Bias runs isolated within {HORIZON:g} s, per size (deg/s: found/runs): '
            + '; '.join(parts) + '.') if parts else ''


def wrong_runs(studies: list[dict], method: str) -> list[str]:
    """Return the fault runs of ``method`` that isolated another IMU: flight, fault, channels."""
    out = []
    for s in studies:
        r = s['methods'][method]
        runs = [(f'{size:g} deg/s at {onset:g} s', v) for (size, onset), v in r['bias'].items()]
        runs += [(kind, r[kind]) for kind in ('stuck', 'noise') if kind in r]
        out += [f"{s['name']} {what}: {', '.join(v['others'])}" for what, v in runs
                if v.get('others')]
    return out


def goal_line(studies: list[dict], sizes: tuple[float, ...] = SIZES) -> str:
    """Return whether the goal holds: zero false isolations, a smallest bias <= half PX4's."""
    if not studies or not {'default', 'px4'} <= set(studies[0]['methods']):
        return ''
    d = summarize(studies, 'default', sizes)
    clean = d['healthy'] == 0 and d['wrong'] == 0
    bd, bp = smallest_bounds(studies, 'default', sizes), smallest_bounds(studies, 'px4', sizes)
    why = f"{_interval('default', *bd)}, {_interval('PX4', *bp)}"
    if 0 < bp[0] and not math.isinf(bd[1]) and not math.isinf(bp[1]):
        why += f'; ratio {bd[0] / bp[1]:.2f}-{bd[1] / bp[0]:.2f}'
    return (f"Goal: zero false isolations {'holds' if clean else 'does not hold'} "
            f"({d['healthy']} healthy, {d['wrong']} fault runs with another IMU); smallest "
            f"bias at most half of PX4's {half_verdict(bd, bp)} ({why}).")


def accel_table(studies: list[dict]) -> list[str]:
    """Markdown rows: the accelerometers (default method) over ``studies``."""
    runs = [s['methods']['default'] for s in studies
            if 'accel_healthy' in s['methods'].get('default', {})]
    if not runs:
        return []
    healthy = sum(len(r['accel_healthy']) for r in runs)
    flights_with = sum(bool(r['accel_healthy']) for r in runs)
    L = ['| accelerometers on | healthy isolations (flights with any) | largest statistic / B '
         'healthy | ' + ' | '.join(f'{ACCEL_SIZE:g} m/s² on {c}: within {HORIZON:g} s'
                                   for c in ACCEL_CHANNELS)
         + ' | fault runs with another IMU isolated |',
         '|---|---|---|' + '---|' * len(ACCEL_CHANNELS) + '---|']
    cells = []
    wrong = 0
    for c in ACCEL_CHANNELS:
        out = [v for r in runs for (ch, _), v in r['accel_bias'].items() if ch == c]
        cells.append(_delay_cell([v['delay'] for v in out if v['delay'] is not None], len(out)))
        wrong += sum(bool(v['others']) for v in out)
    L.append(f"| this project's default | {healthy} ({flights_with} of {len(runs)}) | "
             f"{max(r['accel_max_stat'] for r in runs):.3f} | " + ' | '.join(cells)
             + f' | {wrong} |')
    return L


def plot_flight(path: Path, rec: Path, title: str) -> None:
    """max_k stat_k / B against time with the body rate |w|, default method, healthy."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import tempfile

    from .realdata import evaluate

    with tempfile.TemporaryDirectory() as tmp:
        r = evaluate(rec, _with_imus(rec, _extra('default', False), False), fmt='ansfl_quad',
                     series=Path(tmp))
        ser = np.load(r['series'])
        t, x = ser['t'], ser['stat_over_b'].astype(float)
        w = np.linalg.norm(ser['fused_rate'], axis=1) / DEG
    fig, ax = plt.subplots(figsize=(8, 3.8))
    ax.plot(t, np.nanmax(np.where(np.isnan(x), -np.inf, x), axis=1), 'C0', lw=1.0,
            label='max over channels of statistic / B')
    ax.axhline(1.0, color='k', ls='--', lw=1.0, label='B')
    ax.set_xlabel('recording time (s)')
    ax.set_ylabel('statistic / B')
    ax.set_ylim(0, 1.2)
    ax2 = ax.twinx()
    ax2.plot(t, w, 'C1', lw=0.6, alpha=0.6, label='|w| (deg/s)')
    ax2.set_ylabel('body rate |w| (deg/s)')
    ax.set_title(title, fontsize=10)
    ax.legend(loc='upper left', fontsize=8)
    ax2.legend(loc='upper right', fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _intro(source: Path, studies: list[dict], sizes: tuple[float, ...],
           accel_onsets: tuple[float, ...]) -> str:
    """Return the first paragraph: the data, the configuration, the faults, the command."""
    return (
        f'Source: `{os.path.relpath(source, REPO)}` ({len(studies)} segments: a DJI Phantom 4 '
        'with four Xsens DOT IMUs, 120 Hz, every segment starting in the air; D. Hurwitz and '
        'I. Klein 2023, not committed). Configured: what the files give (channels, axes, '
        "rate) and `calibration_time: 10`, `noise_std: [0.0]`; everything else the node's "
        'defaults (device scope). Injected on '
        f'`{FAULT_CHANNEL}` from {ONSET:g} s (10 deg/s also from {LATE_ONSET:g} s where the '
        f'segment is long enough), each run ending {HORIZON:g} s after the onset '
        f"({HORIZON_5:g} s, or the segment's end, for 5 deg/s, stuck and noise). Bias sizes "
        f"swept: {', '.join(f'{z:g}' for z in sizes)} deg/s; \"smallest bias\" is the "
        f'smallest of them from which every larger one is isolated within {HORIZON:g} s in '
        'every run of every flight, an upper bound on the true one (the goal says "holds" '
        "only if the default's is at most half the largest size PX4 missed, \"does not hold\" "
        "only if the largest size the default missed is at least half PX4's, else "
        '"undecided at this resolution"); the 5 deg/s delay column counts the runs whose whole '
        f'{HORIZON_5:g} s fits. Stuck: the output frozen at its value at the onset. Noise ×3: '
        "white noise of std sqrt(8) × the channel's estimated noise added (the total three "
        f'times the estimate). Accelerometers: {ACCEL_SIZE:g} m/s² on '
        f"{' and '.join(f'`{c}`' for c in ACCEL_CHANNELS)} from "
        f"{', '.join(f'{o:g}' for o in accel_onsets)} s. ArduPilot's rules get the same "
        f'samples and faults, on {FAULT_IMU} (the primary is imu_1). Command: `make results` '
        '(this section: `python -m redundant_imu_fdi.cli.results_flight`).\n')


def _per_flight(studies: list[dict], method: str) -> list[str]:
    """Markdown rows: one per flight, the ``method`` row's runs."""
    L = ['| flight | duration (s) | healthy isolations | max stat/B | 10 deg/s delays (s) '
         '| accelerometers: healthy isolations | accelerometers: max stat/B | '
         + ' | '.join(f'{ACCEL_SIZE:g} m/s² on {c}: delays (s)' for c in ACCEL_CHANNELS)
         + ' |', '|---|---|---|---|---|---|---|' + '---|' * len(ACCEL_CHANNELS)]
    for s in studies:
        r = s['methods'][method]
        d10 = [v['delay'] for (sz, _), v in r['bias'].items() if sz == 10.0]
        d10s = ', '.join('never' if d is None else f'{d:.2f}' for d in d10) or '–'
        iso = ', '.join(f'{c} {t:.1f} s' for c, t in r['healthy'][:3]) or 'none'
        acc = r.get('accel_healthy')
        acc_s = '–' if acc is None else (', '.join(f'{c} {t:.1f} s' for c, t in acc[:3])
                                         or 'none')
        ab = r.get('accel_bias')
        ab_s = [', '.join('never' if v['delay'] is None else f"{v['delay']:.2f}"
                          for (ch, _), v in (ab or {}).items() if ch == c) or '–'
                for c in ACCEL_CHANNELS]
        amax = '–' if acc is None else f"{r['accel_max_stat']:.3f}"
        L.append(f"| {s['name']}{' (held out)' if s['held_out'] else ''} | {s['duration']:.1f} "
                 f"| {iso} | {r.get('max_stat', 0.0):.3f} | {d10s} | {acc_s} | {amax} | "
                 + ' | '.join(ab_s) + ' |')
    return L


def section(source: Path, figdir: Path, names: tuple[str, ...] | None = None,
            sizes: tuple[float, ...] = SIZES, progress: Callable[[str], None] | None = None,
            plots: int = 3, methods: tuple[str, ...] = METHODS, accel: bool = True,
            kinds: tuple[str, ...] = ('stuck', 'noise'),
            accel_onsets: tuple[float, ...] = ACCEL_ONSETS) -> str:
    """Return the section's markdown (figures into figdir); ``names`` limits the flights."""
    t0, c0 = time.perf_counter(), time.process_time()
    L: list[str] = [f'## {TITLE}\n']
    found = flights(source)
    if names is not None:
        found = [f for f in found if f[0] in names]
    if not found:
        L.append(f'Flights not found at `{os.path.relpath(source, REPO)}` (*/path_*/IMU_1.csv): '
                 'section skipped.\n')
        return '\n'.join(L) + '\n'
    studies = []
    for name, rec, held in found:
        if progress:
            progress(name)
        s = study_flight(name, rec, sizes, methods, accel, kinds, accel_onsets)
        s['held_out'] = held
        studies.append(s)
    dev = [s for s in studies if not s['held_out']]
    out = [s for s in studies if s['held_out']]
    L.append(_intro(source, studies, sizes, accel_onsets))
    groups = [('development', dev), ('held out', out)] + ([('all', studies)] if dev and out
                                                          else [])
    for label, group in groups:
        if not group:
            continue
        L.append(f"### Flights: {label} ({', '.join(s['name'] for s in group)})\n")
        L += table(group, group=label, sizes=sizes)
        L += ['', sweep_line(group, sizes=sizes), '', goal_line(group, sizes), '']
        for key in [m for m in methods if m in group[0]['methods']]:
            wrong = wrong_runs(group, key)
            L += [f"Fault runs of {key} that isolated another IMU: {'; '.join(wrong)}.", ''] \
                if wrong else []
        if accel:
            L += accel_table(group) + ['']
    L.append(f'### Per flight (method {methods[0]})\n' if methods else '')
    L += (_per_flight(studies, methods[0]) if methods else []) + ['']
    for s in studies[:plots]:
        fig = f"flight_{s['name'].replace('/', '_')}.png"
        rec = next(p for n, p, _ in found if n == s['name'])
        plot_flight(figdir / fig, rec, f"{s['name']}: statistic / B and body rate (default)")
        L.append(f'![{fig}](figures/{fig})\n')
    L.append(f'Wall time of this section: {time.perf_counter() - t0:.0f} s; CPU time of its '
             f'process: {time.process_time() - c0:.0f} s.\n')
    return '\n'.join(L) + '\n'


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog='redundant_imu_fdi.cli.results_flight',
                                 description='the "Real flights" section, printed')
    ap.add_argument('--source', default=str(DEFAULT_SOURCE))
    ap.add_argument('--flights', nargs='*', default=None, help='names, e.g. Vertical/path_6')
    ap.add_argument('--held-out', action='store_true',
                    help='the held-out flights only (every one not in DEVELOPMENT)')
    ap.add_argument('--sizes', default=','.join(f'{s:g}' for s in SIZES),
                    help="deg/s, or 'none' (no gyro bias runs)")
    ap.add_argument('--methods', default=','.join(METHODS), help='default,px4')
    ap.add_argument('--kinds', default='stuck,noise', help="stuck,noise or 'none'")
    ap.add_argument('--no-accel', action='store_true', help='gyros only')
    ap.add_argument('--accel-onsets', default=','.join(f'{o:g}' for o in ACCEL_ONSETS),
                    help='s of recording time: the accelerometer bias onsets')
    ap.add_argument('--plots', type=int, default=3, help='flights plotted')
    ap.add_argument('--figures', default='out/figures')
    ap.add_argument('--imus', default=None,
                    help='the IMUs kept, e.g. 1,2,4 (a vehicle with three; ArduPilot rows left '
                         f'out); fault runs need {FAULT_IMU}: else --sizes none --kinds none')
    ap.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                    help="a parameter of the default row beyond the node's defaults, e.g. "
                         'lag_model=true (repeatable)')
    args = ap.parse_args(argv)
    if args.set:
        from .realdata import parse_set

        FLIGHT.update(parse_set(args.set))
    figdir = Path(args.figures)
    figdir.mkdir(parents=True, exist_ok=True)
    sizes = tuple(float(x) for x in args.sizes.split(',') if x and x != 'none')
    onsets = tuple(float(x) for x in args.accel_onsets.split(','))
    kinds = tuple(k for k in args.kinds.split(',') if k and k != 'none')
    if args.imus:
        global IMUS
        IMUS = tuple(int(x) for x in args.imus.split(','))
        if int(FAULT_IMU.split('_')[1]) not in IMUS and (sizes or kinds):
            ap.error(f'--imus {args.imus}: the faults go on {FAULT_IMU}; add it, or give '
                     '--sizes none --kinds none')
    names = tuple(args.flights) if args.flights else None
    if args.held_out:
        names = tuple(n for n, _, held in flights(Path(args.source))
                      if held and (names is None or n in names))
    print(section(Path(args.source), figdir, names,
                  sizes, progress=lambda n: print('…', n, flush=True), plots=args.plots,
                  methods=tuple(args.methods.split(',')), accel=not args.no_accel,
                  kinds=kinds, accel_onsets=onsets))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
