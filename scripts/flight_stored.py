#!/usr/bin/env python3
"""
A stored calibration across flights, gyros only (docs/results.md "Real flights").

Calibrates on one flight (``cli.realdata.evaluate(..., calibration_out=FILE)``), then runs
another flight from that FILE (``calibration=FILE``: monitoring from its first sample) and
from its own calibration (10 s), healthy and with a 10 deg/s bias on imu3_gx at 12 s.
Parameters: ``cli.results_flight.USER`` + ``no_accel()``, the node's defaults otherwise.
Prints one Markdown row per (target flight, calibration); ``--json FILE`` writes the results.

    python scripts/flight_stored.py [--pairs Horizontal/path_1:Horizontal/path_2 ...]
        [--set remeasure_noise=false] [--held-out]

``--held-out``: the pairs of consecutive held-out segments (HELD_OUT_PAIRS).
"""
import argparse
import json
import math
from pathlib import Path
import tempfile

from redundant_imu_fdi.cli.realdata import evaluate
from redundant_imu_fdi.cli.results_flight import (DEFAULT_SOURCE, DEVELOPMENT, FAULT_CHANNEL,
                                                  flights, no_accel, ONSET, USER)
import yaml

PAIRS = ('Horizontal/path_1:Horizontal/path_2', 'Vertical/path_1:Vertical/path_6',
         'Horizontal/path_2:Horizontal/path_16', 'Horizontal/path_2:Horizontal/path_1',
         'Vertical/path_6:Vertical/path_1', 'Horizontal/path_16:Horizontal/path_2',
         'Horizontal/path_1:Horizontal/path_16', 'Horizontal/path_16:Horizontal/path_1')
BIAS = 10.0 * math.pi / 180.0  # rad/s


def held_out_pairs(recs: dict) -> list[str]:
    """
    Held-out segments N -> N + 1 of one folder (consecutive numbers), both held out.

    The rule, stated before any was run: every held-out segment whose number's successor is
    shared and held out calibrates it (consecutive numbers: most likely one session, as a
    calibration stored before a vehicle's next flight); the development segments are left out.
    """
    dev = set(DEVELOPMENT)
    out = []
    for folder in ('Horizontal', 'Vertical'):
        nums = {int(n.split('_')[-1]) for n in recs if n.startswith(folder + '/') and n not in dev}
        out += [f'{folder}/path_{a}:{folder}/path_{a + 1}' for a in sorted(nums) if a + 1 in nums]
    return out


def _iso(r: dict) -> str:
    got = [f"{d['channel']} {d['t']:.2f} s ({d['reason']})" for d in r['isolations']]
    return '; '.join(got) if got else 'none'


def _delay(r: dict) -> str:
    d = r['injected'][0]['delay_s']
    others = [d2 for d2 in r['isolations'] if not d2['channel'].startswith('imu3')]
    extra = f" (+ {', '.join(d2['channel'] for d2 in others)})" if others else ''
    return ('never' if d is None else f'{d:.2f} s') + extra


def main(argv=None) -> int:
    """Run the pairs, print the table rows."""
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument('--source', default=str(DEFAULT_SOURCE))
    ap.add_argument('--pairs', nargs='*', default=list(PAIRS), metavar='FROM:TO')
    ap.add_argument('--json', default=None, metavar='FILE')
    ap.add_argument('--set', action='append', default=[], metavar='K=V',
                    help='a parameter for every run (YAML value)')
    ap.add_argument('--held-out', action='store_true', help='the held-out pairs instead')
    ap.add_argument('--onset', type=float, default=ONSET, help='s, the bias onset (12)')
    args = ap.parse_args(argv)
    recs = {n: p for n, p, _ in flights(Path(args.source))}
    extra = {**USER, **no_accel()}
    for kv in args.set:
        k, v = kv.split('=', 1)
        extra[k] = yaml.safe_load(v)
    pairs = held_out_pairs(recs) if args.held_out else args.pairs
    fault = [f'{FAULT_CHANNEL}:bias:{args.onset:g}:{BIAS!r}']
    out = []
    print('| flight | calibration | healthy isolations | max stat/B healthy | '
          f'10 deg/s on imu3_gx at {args.onset:g} s: delay |')
    print('|---|---|---|---|---|')
    with tempfile.TemporaryDirectory() as tmp:
        for pair in pairs:
            src, dst = pair.split(':')
            cal = str(Path(tmp) / (src.replace('/', '_') + '.yaml'))
            own_src = evaluate(recs[src], extra, fmt='ansfl_quad', calibration_out=cal)
            rows = [('own (10 s)', None), (f'stored from {src}', cal)]
            for label, cfile in rows:
                healthy = evaluate(recs[dst], extra, fmt='ansfl_quad', calibration=cfile)
                faulty = evaluate(recs[dst], extra, fault, fmt='ansfl_quad', calibration=cfile)
                stat = max(healthy['max_stat_over_b'].items(), key=lambda kv: kv[1])
                print(f'| {dst} | {label} | {_iso(healthy)} | {stat[1]:.3f} ({stat[0]}) | '
                      f'{_delay(faulty)} |', flush=True)
                out.append({'flight': dst, 'calibration': label, 'healthy': healthy,
                            'faulty': faulty, 'source_run': own_src})
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=str))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
