"""
The "Real recordings" section of docs/results.md.

Each MIMU4444 recording (exp_1-exp_3 for development, exp_4 held out: same settings,
never used for a choice) goes through cli.realdata.evaluate three times:

- healthy, with only what the recording gives (geometry, rate, saturation) and the
  node's defaults: the largest statistic over B, the isolations (all false alarms),
  the noise estimates and the learned motion coefficients, and the plot of
  max_k stat_k / B against the board's rate |w| (the fused rate);
- the same with 3 deg/s (0.05236 rad/s) added to INJECT_CHANNEL from the start of the
  first stretch after calibration where |w| < REST_RATE for REST_SPAN s (found in the
  healthy run's fused rate): the delay to its isolation and what else was isolated;
- "before": FdiConfig.paper() (noise configured, X and b frozen, no motion model, the
  paper's KF tau) with the reporter's parameters (noise 0.2 deg/s, priors 2 % and
  3 deg/s), channel scope as before devices existed (BEFORE_EXTRA), gyros only;
- accelerometers, when the recording's parameters have them (the import
  writes them with the positions of IMU_positions.csv): the healthy run's accelerometer
  figures (isolations, largest statistic over B, noise, held epochs, stat/B against |w|),
  and a fourth run with ACCEL_INJECT_SIZE (1 m/s^2) on ACCEL_INJECT_CHANNEL from the same
  onset at rest.

The source is a directory of exp_*/data.bin, or one imported bag (the committed
excerpt, for the test suite); a missing source leaves a note, not an error.
"""
from __future__ import annotations

import math
import os
from pathlib import Path
import tempfile
import time
from typing import Any

import numpy as np

DEVELOPMENT = ('exp_1', 'exp_2', 'exp_3')
HELD_OUT = 'exp_4'
INJECT_CHANNEL = 'imu5_gx'
INJECT_SIZE = math.radians(3.0)  # rad/s (3 deg/s)
ACCEL_INJECT_CHANNEL = 'imu5_ax'
ACCEL_INJECT_SIZE = 1.0  # m/s^2
REST_RATE = 0.05  # rad/s: |w| below this is "at rest"
REST_SPAN = 20.0  # s of rest wanted after the onset
DEG = math.pi / 180.0
REPO = Path(__file__).resolve().parents[2]
DEFAULT_SOURCE = REPO / '..' / 'shared' / 'realdata' / 'mimu4444'
EXCERPT = REPO / 'bags' / 'mimu4444_exp1_excerpt.mcap'
#: The figures of the code before the real-data model (noise from data, motion-aware
#: variance, cascade guard), as reported with it (exp_1 only).
FIRST_REPORTED = (
    (
        "user's parameters (noise 0.2 deg/s, priors 3 deg/s and 2 %)",
        '15 of 24 within 75 s (14 in 0.2 s at 48.5 s)',
    ),
    ('the same, noise_std 25× (5 deg/s)', '8'),
    ('the same, default KF priors', '16 (at the end of calibration)'),
)


def before_extra() -> dict[str, Any]:
    """Return the old behaviour as parameters: FdiConfig.paper()'s model with the user's values."""
    from redundant_imu_fdi.config import FdiConfig

    p = FdiConfig.paper()
    return {
        'noise_std': [3.49e-3],
        'tracking_time': p.tracking_time,
        'motion_model': p.motion_model,
        'kf_tau': p.kf_tau,
        'evidence_time': p.evidence_time,
        'settle_time': p.settle_time,
        'block_time': p.block_time,
        'kf_x_std': 0.02,
        'kf_bias_std': 0.05236,
        'isolation_scope': 'channel',
        **NO_ACCEL,
    }


#: the parameters that take the accelerometers out (the code before them had none)
NO_ACCEL = {
    k: []
    for k in (
        'accel_names',
        'accel_topics',
        'accel_types',
        'accel_fields',
        'accel_axes',
        'accel_positions',
        'accel_noise_std',
        'accel_quantization',
    )
}


def before_command(rec: str) -> str:
    sets = ' '.join(f'--set {k}={_yaml(v)}' for k, v in before_extra().items())
    return f'redundant-imu-fdi realdata {rec} {sets}'


def _yaml(v) -> str:
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, list):
        return '[' + ','.join(f'{x:g}' for x in v) + ']'
    return f'{v:g}' if isinstance(v, float) else str(v)


def sources(path: Path) -> list[tuple[str, Path, bool]]:
    """(name, recording, held out) in report order; [] when nothing is there."""
    from .realdata import is_bag

    if is_bag(path):
        return [(path.stem, path, False)] if path.exists() else []
    out = [(e, path / e / 'data.bin', False) for e in DEVELOPMENT]
    out.append((HELD_OUT, path / HELD_OUT / 'data.bin', True))
    return [s for s in out if s[1].is_file()]


def rest_onset(t: np.ndarray, rate: np.ndarray, after: float) -> float | None:
    """
    Return the start of the first stretch at or after ``after`` where |rate| < REST_RATE.

    The stretch lasts at least REST_SPAN s (t sorted; a gap in t ends a stretch only through
    |rate|).
    """
    k = t >= after
    t, still = t[k], rate[k] < REST_RATE
    if not still.any():
        return None
    edges = np.diff(np.concatenate(([0], still.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    for a, b in zip(starts, ends):
        if t[b] - t[a] >= REST_SPAN:
            return float(t[a])
    return None


def plot_stat_vs_rate(path: Path, rate: np.ndarray, stat: np.ndarray, title: str) -> None:
    """max_k stat_k / B per monitored epoch against |w| (log x), with the binned max."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.2))
    x = np.maximum(rate, 1e-4)
    ax.scatter(x, stat, s=5, alpha=0.4, lw=0, label='epochs (monitoring)')
    bins = np.logspace(-4, math.log10(max(float(x.max()), 1e-3)) + 1e-9, 31)
    which = np.digitize(x, bins) - 1
    mx = np.full(bins.size - 1, np.nan)
    for j in np.unique(which):
        if 0 <= j < mx.size:
            mx[j] = stat[which == j].max()
    centre = np.sqrt(bins[:-1] * bins[1:])
    ok = np.isfinite(mx)
    ax.plot(centre[ok], mx[ok], 'C3.-', lw=1.2, label='max per rate bin')
    ax.axhline(1.0, color='k', ls='--', lw=1.0, label='threshold B')
    ax.set_xscale('log')
    ax.set_xlabel('board rate |w| (rad/s)')
    ax.set_ylabel('max over channels of statistic / B')
    ax.set_ylim(0, max(1.1, float(np.nanmax(stat)) * 1.05 if stat.size else 1.1))
    ax.set_title(title, fontsize=10)
    ax.legend(loc='upper left', fontsize=8)
    ax.grid(True, which='both', alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def study(name: str, rec: Path, figdir: Path, tmp: Path,
          inject_accel: bool = True) -> dict[str, Any]:
    """Return the runs of one recording, and its figure (inject_accel: the accelerometer run)."""
    from redundant_imu_fdi.core.monitor import Mode

    from .realdata import evaluate

    t0 = time.perf_counter()
    healthy = evaluate(rec, series=tmp)
    ser = np.load(healthy['series'])
    modes = [str(v) for v in ser['modes']]
    monitoring = ser['mode'] != modes.index(Mode.CALIBRATING.value)
    rate = np.linalg.norm(ser['fused_rate'], axis=1)
    x = ser['stat_over_b'].astype(float)
    stat = np.where(np.isnan(x), -np.inf, x).max(axis=1)  # NaN: no statistic that epoch
    shown = monitoring & np.isfinite(stat) & np.isfinite(rate)  # NaN rate: a saturated sample
    fig = f'realdata_{name}_stat_vs_rate.png'
    plot_stat_vs_rate(
        figdir / fig,
        rate[shown],
        stat[shown],
        f"{name}: statistic against the board's rate (defaults; B = {healthy['threshold']:.3g})",
    )
    onset = None
    if healthy['calibrated_at'] is not None:
        onset = rest_onset(ser['t'], rate, healthy['calibrated_at'])
    accel = None
    if healthy.get('accel_channels'):
        a = ser['accel_stat_over_b'].astype(float)
        astat = np.where(np.isnan(a), -np.inf, a).max(axis=1)
        ashown = monitoring & np.isfinite(astat) & np.isfinite(rate)
        afig = f'realdata_{name}_accel_stat_vs_rate.png'
        plot_stat_vs_rate(figdir / afig, rate[ashown], astat[ashown],
                          f"{name}: accelerometers' statistic against the board's rate (B = "
                          f"{healthy['accel_threshold']:.3g})")
        accel = {'figure': afig, 'no_stat': int(np.sum(monitoring & ~ashown)), 'injected': None,
                 'inject_run': inject_accel}
        if onset is not None and inject_accel:
            r = evaluate(
                rec, injections=[f'{ACCEL_INJECT_CHANNEL}:bias:{onset:.3f}:{ACCEL_INJECT_SIZE}']
            )
            f = dict(r['injected'][0])
            first = f['isolated_at']
            f['with_it'] = sorted(d['channel'] for d in r['accel_isolations']
                                  if d['channel'] != ACCEL_INJECT_CHANNEL and first is not None
                                  and abs(d['t'] - first) < 1e-9)
            f['gyros_with_it'] = sorted(d['channel'] for d in r['isolations']
                                        if first is not None and abs(d['t'] - first) < 1e-9)
            f['others'] = sorted({d['channel'] for d in r['accel_isolations'] + r['isolations']
                                  if d['channel'] != ACCEL_INJECT_CHANNEL}
                                 - set(f['with_it']) - set(f['gyros_with_it']))
            f['other_events'] = r['accel_other_events'] + r['other_events']
            accel['injected'] = f
    injected = None
    if onset is not None:
        r = evaluate(rec, injections=[f'{INJECT_CHANNEL}:bias:{onset:.3f}:{INJECT_SIZE}'])
        injected = dict(r['injected'][0])
        first = injected['isolated_at']
        injected['with_it'] = sorted(d['channel'] for d in r['isolations']
                                     if d['channel'] != INJECT_CHANNEL and first is not None
                                     and abs(d['t'] - first) < 1e-9)
        injected['others'] = sorted({d['channel'] for d in r['isolations']
                                     if d['channel'] != INJECT_CHANNEL} - set(injected['with_it']))
        injected['other_events'] = r['other_events']
    before = evaluate(rec, extra=before_extra())
    return {'name': name, 'rec': rec, 'healthy': healthy, 'figure': fig, 'onset': onset,
            'no_stat': int(np.sum(monitoring & ~shown)), 'accel': accel,
            'injected': injected, 'before': before, 'wall_s': time.perf_counter() - t0}


def _peak(r: dict) -> tuple[float, str]:
    ch, v = max(r['max_stat_over_b'].items(), key=lambda kv: kv[1])
    return v, ch


def _iso(r: dict, limit: int = 6) -> str:
    iso = r['isolations']
    if not iso:
        return 'none'
    first = ', '.join(f"{d['channel']} {d['t']:.1f} s" for d in iso[:limit])
    return f'{len(iso)}: {first}' + (' …' if len(iso) > limit else '')


def _events(r: dict) -> str:
    ev = r['other_events']
    if not ev:
        return 'none'
    kinds: dict[str, list[float]] = {}
    for d in ev:
        kinds.setdefault(d['reason'], []).append(d['t'])
    return '; '.join(f'{k} ×{len(v)} (first {v[0]:.1f} s)' for k, v in kinds.items())


def _inj(s: dict) -> str:
    f = s['injected']
    if s['onset'] is None:
        return f'no {REST_SPAN:g} s stretch at rest after calibration'
    if f is None or f['delay_s'] is None:
        return f"from {s['onset']:.1f} s: not isolated"
    text = f"from {s['onset']:.1f} s: {f['delay_s']:.2f} s"
    text += '; with it ' + (', '.join(f['with_it']) if f['with_it'] else 'nothing')
    text += '; other isolations ' + (', '.join(f['others']) if f['others'] else 'none')
    return text


def _row(s: dict) -> str:
    h = s['healthy']
    peak, ch = _peak(h)
    mc = h.get('motion_coefficients')
    mc_txt = f'{mc[0]:.3g} / {mc[1]:.3g}' if mc else '–'
    return (f"| {s['name']} | {h['t_last'] - h['t_first']:.0f} | {h['calibrated_at']:.1f} | "
            f"{h['threshold']:.3g} | {peak:.3f} ({ch}) | {_iso(h)} | {_events(h)} | "
            f"{h['saturated_samples']} | {mc_txt} | {_inj(s)} |")


HEAD = (
    '| recording | duration (s) | calibrated at (s) | B | max stat/B after calibration (channel) '
    '| isolations | other events | saturated samples | motion coefficients c_w / c_a (rad/s per '
    f'rad/s, s) | 3 deg/s bias on {INJECT_CHANNEL} at rest: delay to isolation |\n|' + '---|' * 10
)


def _source_lines(source: Path, found: list, names: list[str], t0: float) -> list[str]:
    """Return what was run on which recordings, and how long the section took (from ``t0``)."""
    L: list[str] = []
    w = L.append
    w(
        f"Source: `{_rel(source)}` ({', '.join(names)}): one MIMU4444 board, 8 MEMS IMUs, 24 gyro "
        'channels believed healthy, so every isolation is a false alarm; '
        + (
            'the committed excerpt of exp_1 (0-95 s) at 62.5 Hz, static poses and turns by hand '
            if len(found) == 1 and found[0][1].suffix == '.mcap'
            else 'about 600 s each at 62.5 Hz, about 20 static poses with turns by hand up to '
                 'the ±2000 deg/s '
            'range '
        )
        + '(recordings: H. Carlsson et al., MIT licence, '
        'bags/LICENSE.mimu4444). Configured: only what the recording gives (channels, mounting, '
        "rate, saturation); every other parameter is the node's default (noise learned in "
        'calibration, motion-aware test, bias tracking, device scope, cascade guard). Run by '
        '`redundant_imu_fdi.cli.realdata.evaluate` (= `redundant-imu-fdi realdata REC`, the '
        f'offline pipeline), {time.perf_counter() - t0:.0f} s for this section (`make results '
        'REALDATA=DIR`, default ../shared/realdata/mimu4444 beside the repository).\n'
    )
    return L


def _injection_lines() -> list[str]:
    """Return how the injected fault is placed: the first long enough rest after calibration."""
    L: list[str] = []
    w = L.append
    w(
        f'The injected fault: +{INJECT_SIZE:.5f} rad/s (3 deg/s) on {INJECT_CHANNEL} from the '
        'start of the first stretch after calibration where the fused |w| stays below '
        f"{REST_RATE:g} rad/s for {REST_SPAN:g} s (found from the healthy run's fused rate, per "
        'recording), to the end of the recording: `redundant-imu-fdi realdata REC --inject '
        f'{INJECT_CHANNEL}:bias:ONSET:{INJECT_SIZE:.5f}`. With device scope the whole IMU '
        f"({INJECT_CHANNEL.split('_')[0]}) leaves at once.\n"
    )
    return L


def _recording_tables(dev: list[dict], out: list[dict]) -> list[str]:
    """Return one row per recording: development ones, then the held-out one (its own table)."""
    L: list[str] = []
    w = L.append
    if dev:
        w('### Development recordings\n')
        w(HEAD)
        for s in dev:
            w(_row(s))
        w('')
    if out:
        w(f'### Held-out check: {HELD_OUT}\n')
        w(
            f'{HELD_OUT} was left out of every choice of the real-data gyro model '
            '(parameters, models, thresholds) '
            'and is run here with exactly the same settings.\n'
        )
        w(HEAD)
        for s in out:
            w(_row(s))
        w('')
    return L


def _noise_lines(ordered: list[dict], out: list[dict]) -> list[str]:
    """Return the calibration's noise estimate per channel and recording (deg/s)."""
    L: list[str] = []
    w = L.append
    w("### Noise estimates (deg/s, from each recording's calibration)\n")
    chans = list(ordered[0]['healthy']['noise_estimate'])
    w(
        '| channel | '
        + ' | '.join(s['name'] + (' (held out)' if s in out else '') for s in ordered)
        + ' |'
    )
    w('|---|' + '---|' * len(ordered))
    for c in chans:
        w(
            f'| {c} | '
            + ' | '.join(_deg(s['healthy']['noise_estimate'][c]) for s in ordered)
            + ' |'
        )
    w('')
    return L


def _rate_figure_lines(ordered: list[dict], out: list[dict]) -> list[str]:
    """Return the statistic-against-rate figures, one per recording, with each one's peak."""
    L: list[str] = []
    w = L.append
    w("### Statistic against the board's rate\n")
    w(
        'Max over channels of statistic / B per monitored epoch against |w| (the fused rate); '
        "red: the largest per rate bin. The variance model lowers the test's sensitivity in fast "
        'turns, where the MEMS gyros disagree by up to ~15 deg/s, and gives it back at rest.\n'
    )
    for s in ordered:
        w(f"![{s['figure']}](figures/{s['figure']})\n")
        w(
            f"{s['name']}{' (held out)' if s in out else ''}: max {_peak(s['healthy'])[0]:.3f} B"
            + (
                f"; {s['no_stat']} monitored epochs without a fused rate or statistic (saturated "
                'samples) not shown'
                if s['no_stat']
                else ''
            )
            + '.\n'
        )
    return L


def _before_after_lines(ordered: list[dict], out: list[dict]) -> list[str]:
    """Return the healthy isolations before the real-data model (reported, reproduced) and now."""
    L: list[str] = []
    w = L.append
    w('### Before and after\n')
    w(
        'Healthy channels isolated. The figures reported on exp_1 with the code before the '
        'real-data model come first; '
        "then the old behaviour reproduced on today's code: `FdiConfig.paper()`'s model (noise "
        'configured, X and b frozen after calibration, no motion model, KF tau 1e9 s) with the '
        "reporter's parameters (noise_std 3.49e-3 rad/s = 0.2 deg/s, kf_x_std 0.02, "
        'kf_bias_std 0.05236 rad/s = 3 deg/s) and channel scope (the old code had no devices). '
        "Today's cascade guard cannot be turned off, so part of the old alarms show up "
        'as `inconsistent` events instead of isolations; the largest statistic shows how far '
        'over B they went. The command, per recording:\n'
    )
    w(f"    {before_command('REC')}\n")
    w('| | ' + ' | '.join(s['name'] + (' (held out)' if s in out else '') for s in ordered) + ' |')
    w('|---|' + '---|' * len(ordered))
    for label, fig in FIRST_REPORTED:
        w(f'| before (as reported): {label} | ' + ' | '.join(
            fig if s['name'] == 'exp_1' else '–' for s in ordered) + ' |')
    w('| before (reproduced): isolations / inconsistent events / max stat/B | ' + ' | '.join(
        _ba(s['before']) for s in ordered) + ' |')
    w('| after (defaults): isolations / inconsistent events / max stat/B | ' + ' | '.join(
        _ba(s['healthy']) for s in ordered) + ' |')
    w('')
    return L


def section(source: Path, figdir: Path, inject_accel: bool = True) -> str:
    """
    Return the markdown of the section, figures written into figdir.

    inject_accel False leaves out the accelerometer injection run (one of four runs per
    recording; results --quick, whose real-data claims test_realdata_excerpt.py checks).
    """
    t0 = time.perf_counter()
    L: list[str] = []
    w = L.append
    w('## Real recordings: gyros (MIMU4444)\n')
    found = sources(source)
    if not found:
        w(
            f'Recordings not found at `{_rel(source)}` (exp_*/data.bin or an imported bag): '
            'section skipped. Put the MIMU4444 recordings there (see bags/README.md), or give '
            'their directory: `make results REALDATA=DIR`.\n'
        )
        return '\n'.join(L) + '\n'
    with tempfile.TemporaryDirectory() as tmp:
        studies = [(held, study(name, rec, figdir, Path(tmp), inject_accel))
                   for name, rec, held in found]
    dev = [s for held, s in studies if not held]
    out = [s for held, s in studies if held]
    names = [s['name'] for _, s in studies]
    L += _source_lines(source, found, names, t0)
    L += _injection_lines()
    L += _recording_tables(dev, out)
    ordered = dev + out
    L += _noise_lines(ordered, out)
    L += _rate_figure_lines(ordered, out)
    L += _before_after_lines(ordered, out)
    if any(s['accel'] for s in ordered):
        _accel_section(w, dev, out)
    return '\n'.join(L) + '\n'


ACCEL_HEAD = (
    '| recording | B | max stat/B after calibration (channel) | isolations | other events | '
    'epochs held (no fused gyro rate) | saturated samples | motion coefficients c_f / c_fdot '
    f'(per m/s², s) | 1 m/s² bias on {ACCEL_INJECT_CHANNEL} at rest: delay to isolation |\n|'
    + '---|' * 9
)


def _accel_row(s: dict) -> str:
    h, a = s['healthy'], s['accel']
    ch, peak = max(h['accel_max_stat_over_b'].items(), key=lambda kv: kv[1])
    mc = h.get('accel_motion_coefficients')
    mc_txt = f'{mc[0]:.3g} / {mc[1]:.3g}' if mc else '–'
    iso = h['accel_isolations']
    iso_txt = (
        'none'
        if not iso
        else f'{len(iso)}: ' + ', '.join(f"{d['channel']} {d['t']:.1f} s" for d in iso[:6])
    )
    ev = _events({'other_events': h['accel_other_events']})
    f = a['injected']
    if s['onset'] is None:
        inj = f'no {REST_SPAN:g} s stretch at rest after calibration'
    elif not a.get('inject_run', True):
        inj = 'not run with --quick'
    elif f is None or f['delay_s'] is None:
        inj = f"from {s['onset']:.1f} s: not isolated"
    else:
        inj = (f"from {s['onset']:.1f} s: {f['delay_s']:.2f} s; with it "
               + (', '.join(f['with_it'] + f['gyros_with_it']) or 'nothing')
               + '; other isolations ' + (', '.join(f['others']) or 'none'))
    return (f"| {s['name']} | {h['accel_threshold']:.3g} | {peak:.3f} ({ch}) | {iso_txt} | {ev} | "
            f"{h['accel_held_epochs']} | {h['accel_saturated_samples']} | {mc_txt} | {inj} |")


def _accel_section(w, dev: list[dict], out: list[dict]) -> None:
    """Real recordings: accelerometers."""
    ordered = [s for s in dev + out if s['accel']]
    w('## Real recordings: accelerometers (MIMU4444)\n')
    w(
        'The same runs: the 24 accelerometer channels (imu1_ax … imu8_az, `linear_acceleration` '
        "of the same topics, the IMUs' mounting as the gyros', positions from IMU_positions.csv: "
        '1.3 cm lever arms) go through the second Monitor on lever-arm-compensated specific '
        'force, with the same defaults and only what the recording gives (`accel_*` of the '
        'import: names, axes, positions, saturation 16 g, quantization). All are believed '
        'healthy. Device scope couples the two Monitors: an IMU isolated by one is isolated by '
        'the other. Epochs held: the accelerometers are not tested while no fused gyro rate '
        'exists (gyros saturated at ±2000 deg/s in the shaking).\n'
    )
    w(
        f'The injected fault: +{ACCEL_INJECT_SIZE:g} m/s² on {ACCEL_INJECT_CHANNEL} from the same '
        "onset at rest as the gyros' injection above: `redundant-imu-fdi realdata REC --inject "
        f'{ACCEL_INJECT_CHANNEL}:bias:ONSET:{ACCEL_INJECT_SIZE:g}`.\n'
    )
    d = [s for s in dev if s['accel']]
    o = [s for s in out if s['accel']]
    if d:
        w('### Development recordings (accelerometers)\n')
        w(ACCEL_HEAD)
        for s in d:
            w(_accel_row(s))
        w('')
    if o:
        w(f'### Held-out check: {HELD_OUT} (accelerometers)\n')
        w(
            f'{HELD_OUT} was left out of every choice of the accelerometer model (the derivative '
            'scheme, the '
            "variance of the compensation, priors, the variance model's reference) and is run "
            'with the same settings.\n'
        )
        w(ACCEL_HEAD)
        for s in o:
            w(_accel_row(s))
        w('')
    w("### Accelerometer noise estimates (m/s², from each recording's calibration)\n")
    chans = list(ordered[0]['healthy']['accel_noise_estimate'])
    w(
        '| channel | '
        + ' | '.join(s['name'] + (' (held out)' if s in o else '') for s in ordered)
        + ' |'
    )
    w('|---|' + '---|' * len(ordered))
    for c in chans:
        w(
            f'| {c} | '
            + ' | '.join(_num(s['healthy']['accel_noise_estimate'][c]) for s in ordered)
            + ' |'
        )
    w('')
    w("### Accelerometers' statistic against the board's rate\n")
    for s in ordered:
        a = s['accel']
        peak = max(s['healthy']['accel_max_stat_over_b'].values())
        w(f"![{a['figure']}](figures/{a['figure']})\n")
        w(
            f"{s['name']}{' (held out)' if s in o else ''}: max {peak:.3f} B"
            + (
                f"; {a['no_stat']} monitored epochs without a statistic or fused rate (held) not "
                'shown'
                if a['no_stat']
                else ''
            )
            + '.\n'
        )


def _num(v: float) -> str:
    return '–' if not math.isfinite(v) else f'{v:.4f}'


def _ba(r: dict) -> str:
    incons = sum(1 for d in r['other_events'] if d['reason'] == 'inconsistent')
    return f"{len(r['isolations'])} of {r['channels']} / {incons} / {_peak(r)[0]:.3g}"


def _deg(v: float) -> str:
    return '–' if not math.isfinite(v) else f'{v / DEG:.3f}'


def _rel(p: Path) -> str:
    return os.path.relpath(Path(p).resolve(), REPO.resolve())
