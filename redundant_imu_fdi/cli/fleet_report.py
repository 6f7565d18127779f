"""
DIR/fleet.md and its figures, from the fleet document (cli/fleet.py's fleet.json).

Figures (matplotlib, Agg): fleet_isolations.png (isolation events per vehicle and sensor, and the
detections no sensor was named for), fleet_statistic.png (each log's largest LLR / B per sensor,
one panel per vehicle, the line at 1 is B) and fleet_noise.png (each log's noise estimate per gyro,
deg/h as in the paper, against the log's start stamp; fleet_accel_noise.png the accelerometers',
m/s^2, when the configuration has them). Logs are placed at their start stamp when
every log of the vehicle has a distinct absolute one (after 2001), else one after the other in name
order.

The watch list is a reading aid, not an FDI decision: a sensor whose latest noise
estimate is WATCH_NOISE_RATIO times the median of its earlier ones (at least
WATCH_HISTORY earlier logs), or whose largest LLR / B in its latest log reached
WATCH_FRACTION without an isolation.
"""
from __future__ import annotations

import math
from pathlib import Path
import time
from typing import Any

import numpy as np

from .plots import sensor_colours

WATCH_NOISE_RATIO = 1.5
WATCH_HISTORY = 2
WATCH_FRACTION = 0.5
NOT_DRAWN = '(figure not drawn: fleet --no-plots)'
ABSOLUTE_STAMP = 1e9  # s: a stamp after 2001-09-09 is taken as a date (UTC)
EXIT_TEXT = {
    0: 'every bag ok, nothing detected',
    1: 'every bag ok, a sensor isolated or a fault detected',
    2: 'a bag failed',
}


def _plt():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


def when(stamp: float | None) -> str:
    if stamp is None:
        return '-'
    if stamp >= ABSOLUTE_STAMP:
        return time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime(stamp))
    return f'{stamp:.3f} s'


def _by_vehicle(entries: list[dict]) -> dict[str, list[dict]]:
    """Vehicle -> its ok logs, by start stamp then name (vehicles in name order)."""
    out: dict[str, list[dict]] = {}
    for e in entries:
        if e['status'] == 'ok':
            out.setdefault(e['vehicle'], []).append(e)
    for logs in out.values():
        logs.sort(
            key=lambda e: (
                e['first_stamp'] if e['first_stamp'] is not None else math.inf,
                e['name'],
            )
        )
    return dict(sorted(out.items()))


#: s: the least span of a dated time axis (one log alone otherwise gets matplotlib's years)
MIN_AXIS_SPAN = 600.0


def _x(logs: list[dict]):
    """
    Positions of a vehicle's logs and the axis label.

    Datetimes if every log has an absolute start stamp and the starts differ (at least two
    logs), else 1..n (the logs named on the axis).
    """
    import datetime as dt

    stamps = [e['first_stamp'] for e in logs]
    if (len(stamps) > 1 and all(s is not None and s >= ABSOLUTE_STAMP for s in stamps)
            and len(set(stamps)) == len(stamps)):
        return [dt.datetime.fromtimestamp(s, dt.timezone.utc) for s in stamps], 'log start (UTC)'
    return list(range(1, len(logs) + 1)), 'log (by start stamp, then name)'


def _fit_dates(ax, x: list) -> None:
    """Make a dated axis span the logs (with a margin), labelled in dates and times that fit."""
    import datetime as dt

    import matplotlib.dates as mdates

    span = (max(x) - min(x)).total_seconds()
    pad = dt.timedelta(seconds=max(0.05 * span, 0.5 * max(MIN_AXIS_SPAN - span, 0.0), 1.0))
    ax.set_xlim(min(x) - pad, max(x) + pad)
    loc = mdates.AutoDateLocator(minticks=3, maxticks=7)
    ax.xaxis.set_major_locator(loc)
    ax.xaxis.set_major_formatter(mdates.ConciseDateFormatter(loc))


def isolation_counts(entries: list[dict], sensors: list[str]) -> dict[str, dict[str, int]]:
    """Vehicle -> sensor -> isolation events; key None: detections not isolable."""
    out: dict[str, dict[str, int]] = {}
    for e in entries:
        if e['status'] != 'ok':
            continue
        row = out.setdefault(e['vehicle'], {**{s: 0 for s in sensors}, None: 0})
        for ev in e['isolations']:
            row[ev['sensor']] = row.get(ev['sensor'], 0) + 1
        row[None] += len(e['detections_not_isolable'])
    return dict(sorted(out.items()))


def watch_list(entries: list[dict], sensors: list[str]) -> list[tuple[str, str, str]]:
    """(vehicle, sensor, why) for the sensors to look at (module docstring)."""
    rows = []
    for vehicle, logs in _by_vehicle(entries).items():
        last = logs[-1]
        isolated = {ev['sensor'] for ev in last['isolations']}
        for s in sensors:
            st = [e['sensors'].get(s, {}) for e in logs]
            est = [x.get('noise_estimate') for x in st]
            now, before = est[-1], [v for v in est[:-1] if v is not None]
            if now is not None and len(before) >= WATCH_HISTORY and np.median(before) > 0:
                ratio = now / float(np.median(before))
                if ratio >= WATCH_NOISE_RATIO:
                    rows.append(
                        (
                            vehicle,
                            s,
                            f'noise estimate {ratio:.2f} x its median over {len(before)} '
                            f"earlier logs (latest: {last['name']})",
                        )
                    )
            f = st[-1].get('max_llr_fraction_of_threshold')
            if f is not None and f >= WATCH_FRACTION and s not in isolated:
                rows.append(
                    (
                        vehicle,
                        s,
                        f"largest LLR reached {f:.2f} B without an isolation ({last['name']})",
                    )
                )
    return rows


def plot_isolations(path: Path, counts: dict[str, dict], sensors: list[str]) -> None:
    plt = _plt()
    vehicles = list(counts) or ['(no bag ok)']
    cols = [*sensors, None]
    fig, ax = plt.subplots(figsize=(max(6.0, 1.2 * len(vehicles) + 3) + 2.0, 4.0))
    width = 0.8 / len(cols)
    x = np.arange(len(vehicles))
    colours = sensor_colours(len(sensors)) + ['0.6']  # not isolable: grey, hatched
    for k, s in enumerate(cols):
        h = [counts.get(v, {}).get(s, 0) for v in vehicles]
        ax.bar(x + (k - (len(cols) - 1) / 2) * width, h, width, label=s or 'not isolable',
               hatch='//' if s is None else None, color=colours[k])
    ax.set_xticks(x, vehicles, rotation=30 if len(vehicles) > 6 else 0)
    ax.set_ylabel('isolation events (all logs)')
    ax.set_title('Isolations per vehicle and sensor')
    ax.yaxis.get_major_locator().set_params(integer=True)
    ax.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
              ncol=1 if len(cols) < 14 else 2)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _per_vehicle_plot(path: Path, entries: list[dict], sensors: list[str], value, ylabel: str,
                      title: str, hline: float | None = None) -> None:
    plt = _plt()
    groups = _by_vehicle(entries)
    n = max(len(groups), 1)
    fig, axes = plt.subplots(n, 1, figsize=(10, 2.4 * n + 0.8), squeeze=False)
    colours = sensor_colours(len(sensors))
    for ax, (vehicle, logs) in zip(axes[:, 0], groups.items()):
        x, xlabel = _x(logs)
        for s in sensors:
            y = [value(e['sensors'].get(s, {})) for e in logs]
            y = [np.nan if v is None else v for v in y]
            ax.plot(x, y, 'o-', ms=4, lw=0.8, label=s, color=colours[sensors.index(s)])
        if hline is not None:
            ax.axhline(hline, color='k', ls='--', lw=1.0, label='B')
        if isinstance(x[0], int):  # logs one after the other: named
            ax.set_xticks(
                x, [e['name'] for e in logs], fontsize=7, rotation=20 if len(logs) > 4 else 0
            )
            ax.set_xlim(0.5, len(x) + 0.5)
        else:
            _fit_dates(ax, x)
        ax.set_title(vehicle, fontsize=9, loc='left')
        ax.set_ylabel(ylabel, fontsize=8)
        ax.set_xlabel(xlabel, fontsize=8)
        ax.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                  ncol=1 if len(sensors) < 12 else 2)
    if not groups:
        axes[0, 0].text(0.5, 0.5, 'no bag ok', ha='center', transform=axes[0, 0].transAxes)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _md_table(head: list[str], rows: list[list[Any]]) -> list[str]:
    return ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)] + \
        ['| ' + ' | '.join(str(c) for c in r) + ' |' for r in rows]


def _fmt(v: float | None, spec: str = '.3g') -> str:
    return '-' if v is None else format(v, spec)


#: the report's figures, in the order write_report draws them
FIGURES = ('fleet_isolations.png', 'fleet_statistic.png', 'fleet_noise.png',
           'fleet_accel_noise.png')


def _head_lines(doc: dict[str, Any]) -> list[str]:
    """Return the title, the command and the counts of bags, with the exit status's meaning."""
    c = doc['counts']
    return [
        '# Fleet report',
        '',
        f"`{doc['command']}`",
        '',
        f"{c['bags']} bags: {c['ok']} ok, {c['error']} failed, {c['with_detections']} with a "
        f"detection, {c['reused']} done by an earlier run with the same configuration. Method "
        f"{doc['method']}, configuration digest {doc['config_digest'][:12]}. Exit status "
        f"{doc['exit_code']} ({EXIT_TEXT[doc['exit_code']]})."
        + ('' if doc.get('complete', True) else ' **Interrupted.**'),
        '',
        '## Isolations per vehicle and sensor',
        '',
    ]


def _watch_lines(entries: list[dict], sensors: list[str]) -> list[str]:
    """Return the watch list (rising noise, statistic near B without isolation) and its rule."""
    lines = ['## Watch list', '']
    watch = watch_list(entries, sensors)
    lines += (_md_table(['vehicle', 'sensor', 'why'], [list(r) for r in watch]) if watch else
              ['Nothing: no rising noise estimate, no statistic near B without an isolation.'])
    lines += [
        '',
        f'(noise estimate >= {WATCH_NOISE_RATIO} x its median over >= {WATCH_HISTORY} earlier '
        f'logs, or largest LLR >= {WATCH_FRACTION} B in the latest log without an isolation)',
        '',
    ]
    return lines


def _figure_lines(plots: bool, accels: list[str]) -> list[str]:
    """Return the statistic and noise sections: their figures, or the note that none is drawn."""
    lines = [
        '## Largest statistic per sensor',
        '',
        '![statistic](fleet_statistic.png)' if plots else NOT_DRAWN,
        '',
        '## Noise estimate per sensor over time',
        '',
        '![noise](fleet_noise.png)' if plots else NOT_DRAWN,
        '',
    ]
    if accels and plots:
        lines += ['![accelerometer noise](fleet_accel_noise.png)', '']
    return lines


def _log_rows(entries: list[dict]) -> list[list]:
    """Return one table row per log, by vehicle then start time: its isolations and peak."""
    rows = []
    for e in sorted(
        entries, key=lambda e: (e['vehicle'], e['first_stamp'] or math.inf, e['name'])
    ):
        iso = ', '.join(f"{ev['sensor']} ({ev['reason']})" for ev in e['isolations']) or '-'
        if e['detections_not_isolable']:
            iso += f"; {len(e['detections_not_isolable'])} not isolable"
        rows.append(
            [
                e['vehicle'],
                e['name'],
                when(e['first_stamp']),
                e['epochs'],
                e['status'],
                iso,
                _fmt(e['max_llr_fraction_of_threshold']),
            ]
        )
    return rows


def _failed_lines(entries: list[dict]) -> list[str]:
    """Return the failed bags with their errors (none: nothing)."""
    lines: list[str] = []
    failed = [e for e in entries if e['status'] != 'ok']
    if failed:
        lines += ['', '## Failed bags', '']
        lines += _md_table(
            ['bag', 'error'], [[e['bag'], e['error'].replace('|', '\\|')] for e in failed]
        )
    return lines


def write_report(out: Path, doc: dict[str, Any], plots: bool = True) -> Path:
    """
    fleet.md and its three figures in ``out``; returns the .md path.

    The accelerometers (``accel_sensors``) are in the isolations, the watch list and the
    statistic figure after the gyros; the noise figure is the gyros' (deg/h), theirs
    fleet_accel_noise.png (m/s^2). ``plots`` False: the same tables without the figures
    (matplotlib not loaded; figures an earlier run left in ``out`` removed, so none is stale).
    """
    entries, gyros = doc['bags'], doc['sensors']
    sensors = gyros + doc.get('accel_sensors', [])
    counts = isolation_counts(entries, sensors)
    accels = doc.get('accel_sensors', [])
    if plots:
        _draw(out, entries, gyros, accels, counts, sensors)
    else:
        for name in FIGURES:
            (out / name).unlink(missing_ok=True)
    lines = _head_lines(doc)
    lines += _md_table(
        ['vehicle', *sensors, 'not isolable'],
        [[v, *[row.get(s, 0) for s in sensors], row[None]] for v, row in counts.items()],
    )
    lines += ['', '![isolations](fleet_isolations.png)' if plots else NOT_DRAWN, '']
    lines += _watch_lines(entries, sensors) + _figure_lines(plots, accels)
    lines += ['## Logs', '']
    lines += _md_table(
        ['vehicle', 'bag', 'start', 'epochs', 'status', 'isolations', 'max LLR / B'],
        _log_rows(entries),
    )
    lines += _failed_lines(entries)
    path = out / 'fleet.md'
    path.write_text('\n'.join(lines) + '\n')
    return path


def _draw(out: Path, entries: list[dict], gyros: list[str], accels: list[str],
          counts: dict[str, dict], sensors: list[str]) -> None:
    """Draw the report's figures (FIGURES) into ``out``."""
    plot_isolations(out / 'fleet_isolations.png', counts, sensors)
    _per_vehicle_plot(out / 'fleet_statistic.png', entries, sensors,
                      lambda s: s.get('max_llr_fraction_of_threshold'), 'largest LLR / B',
                      'Largest statistic per sensor, log by log', hline=1.0)
    deg_h = 180.0 / math.pi * 3600.0
    _per_vehicle_plot(
        out / 'fleet_noise.png',
        entries,
        gyros,
        lambda s: None if s.get('noise_estimate') is None else s['noise_estimate'] * deg_h,
        'noise estimate (deg/h)',
        'Noise estimate per sensor over time (1 sigma per sample)',
    )
    if accels:
        _per_vehicle_plot(
            out / 'fleet_accel_noise.png',
            entries,
            accels,
            lambda s: s.get('noise_estimate'),
            'noise estimate (m/s^2)',
            'Accelerometer noise estimate per sensor over time (1 sigma per sample)',
        )
