"""
Three IMUs on the shared flights: from the start, and left after one is removed.

The criterion for a monitor that must hold with three co-aligned IMUs (every Pixhawk has three;
four lose one to a fault). Per flight of ../shared/realdata/ansfl_quad, healthy, the study's
parameters (cli/results_flight USER: calibration 10 s, noise estimated; gyros only):

- ``from the start``: each choice of 3 of the 4 IMUs (the recording's parameters restricted to
  them, :func:`redundant_imu_fdi.cli.results_flight.imu_subset`), the whole flight;
- ``imu_3 removed``: all four, with a gross fault on all three gyros of imu_3 from REMOVE_AT s
  (a bias of GROSS rad/s: isolated at once, so the three left run on from there as they would
  after an isolation; the public feed has no external removal).

Printed: per run the isolations of healthy IMUs (every one is false), and the largest
statistic / B over the healthy IMUs' channels (the removed IMU's own excluded); then the totals.
``--second SIZE`` (deg/s) adds the cost side: a bias of SIZE on SECOND_CHANNEL from
SECOND_AT s, once in the set of imu_1, imu_2, imu_4 from the start and once after imu_3's
removal; its delay to the first isolation of imu_2 (None: not by the flight's end).
``--json FILE`` writes the runs. ``--set NAME=VALUE`` adds a parameter to the study's row
(e.g. ``lag_model=true``).

``--synthetic``: the same runs on synthetic flights instead (sim/flight.py, the 4 IMUs' own
clocks 0, +4, -3, +6 ms, Student-t(3) noise and bursts, motion from the first sample): SEEDS x
MAX_RATES, SYNTHETIC_TIME s each, a development signal that is no shared flight.

    python scripts/three_imus.py [--flights Horizontal/path_1 ...] [--held-out] [--second 10]
        [--synthetic] [--set NAME=VALUE ...] [--json out.json]
"""
from __future__ import annotations

import argparse
from itertools import combinations
import json
import math
from pathlib import Path
import tempfile

from redundant_imu_fdi.cli import results_flight as rf
from redundant_imu_fdi.cli.realdata import evaluate, parse_set
from redundant_imu_fdi.sim.flight import flight, FlightSpec, write_csv

REMOVE_AT = 12.0  # s: 2 s after the 10 s calibration, the study's onset
GROSS = 1.0  # rad/s on each axis of the removed IMU (57 deg/s: isolated within a few epochs)
REMOVED = 'imu_3'
SECOND_CHANNEL = 'imu2_gy'
SECOND_AT = 20.0  # s: 8 s after the removal
SEEDS = tuple(range(10))  # --synthetic
MAX_RATES = (100.0, 200.0, 380.0)  # deg/s: FlightSpec.max_rate, the flights' 100-380 deg/s
SYNTHETIC_TIME = 60.0  # s


def _device(channel: str) -> str:
    return f"imu_{channel.split('_')[0][3:]}"


def healthy_outcome(r: dict, faulty: str | None) -> dict:
    """Isolations of IMUs other than ``faulty``, and their channels' largest statistic / B."""
    wrong = [(d['channel'], round(d['t'], 2)) for d in r['isolations']
             if _device(d['channel']) != faulty]
    stats = [v for ch, v in r['max_stat_over_b'].items() if _device(ch) != faulty]
    return {'isolations': wrong, 'max_stat': max(stats, default=0.0),
            'removed_at': min((d['t'] for d in r['isolations']
                               if _device(d['channel']) == faulty), default=None)}


def second_fault(name: str, rec: Path, size: float) -> list[dict]:
    """SIZE deg/s on SECOND_CHANNEL at SECOND_AT: imus 1,2,4 from the start; after the removal."""
    base = rf.gyro_extra()
    fault = f'{SECOND_CHANNEL}:bias:{SECOND_AT}:{size * rf.DEG}'
    k = REMOVED.split('_')[1]
    runs = [('imus 1,2,4', {**base, **rf.imu_subset(rec, (1, 2, 4))}, [fault]),
            (f'{REMOVED} removed', base,
             [f'imu{k}_g{a}:bias:{REMOVE_AT}:{GROSS}' for a in 'xyz'] + [fault])]
    out = []
    for case, extra, inject in runs:
        r = evaluate(rec, extra, inject, fmt='ansfl_quad')
        hit = [d['t'] for d in r['isolations'] if d['channel'].startswith('imu2_')
               and d['t'] >= SECOND_AT]
        others = sorted({d['channel'] for d in r['isolations']
                         if _device(d['channel']) not in ('imu_2', REMOVED)})
        out.append({'flight': name, 'case': f'{case} + {size:g} deg/s {SECOND_CHANNEL}',
                    'delay': min(hit) - SECOND_AT if hit else None, 'others': others})
    return out


def run_flight(name: str, rec: Path) -> list[dict]:
    """Every 3-IMU choice from the start, then imu_3 removed at REMOVE_AT."""
    base = rf.gyro_extra()
    out = []
    for imus in combinations(range(1, 5), 3):
        extra = {**base, **rf.imu_subset(rec, imus)}
        r = evaluate(rec, extra, [], fmt='ansfl_quad')
        out.append({'flight': name, 'case': 'imus ' + ','.join(map(str, imus)),
                    **healthy_outcome(r, None)})
    k = REMOVED.split('_')[1]
    inject = [f'imu{k}_g{a}:bias:{REMOVE_AT}:{GROSS}' for a in 'xyz']
    r = evaluate(rec, base, inject, fmt='ansfl_quad')
    out.append({'flight': name, 'case': f'{REMOVED} removed at {REMOVE_AT:g} s',
                **healthy_outcome(r, REMOVED)})
    return out


def synthetic(folder: Path) -> list[tuple[str, Path, bool]]:
    """(name, IMU_1.csv, False) of every synthetic flight of --synthetic, written under folder."""
    out = []
    for rate in MAX_RATES:
        for seed in SEEDS:
            name = f'synthetic {rate:g} deg/s seed {seed}'
            t, g, a = flight(FlightSpec(duration=SYNTHETIC_TIME, seed=seed,
                                        max_rate=math.radians(rate)))
            out.append((name, write_csv(folder / f'{rate:g}_{seed}', t, g, a), False))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--source', default=str(rf.DEFAULT_SOURCE))
    ap.add_argument('--flights', nargs='*', default=None)
    ap.add_argument('--held-out', action='store_true', help='the held-out flights')
    ap.add_argument('--second', type=float, default=None, help='deg/s: the second fault')
    ap.add_argument('--synthetic', action='store_true', help='the synthetic flights instead')
    ap.add_argument('--set', action='append', default=[], help='NAME=VALUE: into the row')
    ap.add_argument('--json', default=None)
    args = ap.parse_args(argv)
    rf.FLIGHT.update(parse_set(args.set))
    with tempfile.TemporaryDirectory() as tmp:
        found = synthetic(Path(tmp)) if args.synthetic else rf.flights(Path(args.source))
        return study(args, found)


def study(args: argparse.Namespace, found: list[tuple[str, Path, bool]]) -> int:
    """Run and print the runs of ``found`` that the arguments select (module docstring)."""
    if args.flights:
        found = [f for f in found if f[0] in args.flights]
    elif not args.synthetic:
        found = [f for f in found if f[2] == args.held_out]
    runs = []
    if args.second is not None:
        for name, rec, _ in found:
            for row in second_fault(name, rec, args.second):
                runs.append(row)
                d = 'never' if row['delay'] is None else f"{row['delay']:.2f} s"
                print(f"{row['flight']:20s} {row['case']:40s} delay {d}  others "
                      f"{', '.join(row['others']) or 'none'}", flush=True)
        if args.json:
            Path(args.json).write_text(json.dumps(runs, indent=1))
        return 0
    for name, rec, _ in found:
        for row in run_flight(name, rec):
            runs.append(row)
            iso = ', '.join(f'{c} {t:.1f} s' for c, t in row['isolations']) or 'none'
            print(f"{row['flight']:20s} {row['case']:24s} max stat/B {row['max_stat']:.3f}  "
                  f'healthy isolated: {iso}', flush=True)
    groups = [f'synthetic {r:g} deg/s ' for r in MAX_RATES] if args.synthetic else ['']
    for group in groups:
        for label, sel in (('from the start', lambda c: c.startswith('imus')),
                           (f'{REMOVED} removed', lambda c: not c.startswith('imus'))):
            part = [r for r in runs if sel(r['case']) and r['flight'].startswith(group)]
            print(f'{group}{label}: '
                  f"{sum(len(r['isolations']) for r in part)} healthy isolations in "
                  f"{sum(bool(r['isolations']) for r in part)} of {len(part)} runs; largest "
                  f"statistic / B {max((r['max_stat'] for r in part), default=0.0):.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps(runs, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
