#!/usr/bin/env python3
"""
The accelerometers' block test after a calibration in a calm hover: a fault, then turns.

Four co-aligned IMUs at 120 Hz (sim/flight.py), their accelerometers at the corners of a
6 x 4 x 1 cm box, configured as the flights are (positions 0), with the flights' differenced
vibration (x, y, z 2.0, 0.9, 3.3 m/s^2 a sample) and white noise of 0.5 m/s^2. From t = 0 a
calm hover (a smooth random rate of ``--hover`` deg/s per axis), in which the 10 s
calibration counts as at rest by the gyros' rule; from ``--turns`` s the flight's turns (up to
``--max-rate``, 200 deg/s). The study's user-level parameters (cli/results_flight.py) with
``accel_block_time`` 0 and 0.5. Per seed: the healthy run's isolations (every one is false;
each IMU's first, with the Monitor and test that decided it: the gyros' take-off after a
calibration at rest is issue 18 item 5's, not the accelerometers'),
and 5 m/s^2 on imu3_az, then imu3_ax, from ``--onset`` s, each run to 5 s after it: the delay
to imu_3's isolation, and anything else isolated.

    python scripts/accel_hover.py [--seeds 0-4] [--hover 2] [--turns 25] [--onset 12] [--set k=v]
"""
import argparse
import math
from pathlib import Path
import tempfile

from redundant_imu_fdi.cli import results_flight as rf
from redundant_imu_fdi.cli.realdata import evaluate, parse_set
from redundant_imu_fdi.sim.flight import flight, FlightSpec, write_csv

DEG = math.pi / 180.0
VIBRATION = (2.0, 0.9, 3.3)  # m/s^2 a sample, the flights' level (sim/flight.py)
BOX = ((0.03, 0.02, 0.005), (-0.03, 0.02, -0.005), (-0.03, -0.02, 0.005),
       (0.03, -0.02, -0.005))  # m


def seeds(text: str) -> list[int]:
    lo, _, hi = text.partition('-')
    return list(range(int(lo), int(hi or lo) + 1))


def first_isolations(r: dict) -> list[str]:
    """Each IMU isolated: 'imu3 gyro sample 26.44 s', the Monitor and test that decided it."""
    out = {}
    for kind in ('', 'accel_'):
        for d in r[f'{kind}isolations']:
            dev = d['channel'].split('_')[0]
            if d['test'] and (dev not in out or d['t'] < out[dev][0]):
                out[dev] = (d['t'], f"{dev} {kind.rstrip('_') or 'gyro'} {d['test']}")
    return [f'{name} {t:.2f} s' for t, name in sorted(out.values())]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--seeds', default='0-4')
    ap.add_argument('--hover', type=float, default=2.0, help='deg/s per axis')
    ap.add_argument('--turns', type=float, default=25.0, help='s: the turns start')
    ap.add_argument('--onset', type=float, default=12.0, help="s: the 5 m/s^2 bias's start")
    ap.add_argument('--duration', type=float, default=40.0)
    ap.add_argument('--block-times', default='0,0.5')
    ap.add_argument('--max-rate', type=float, default=200.0, help="deg/s: the turns' amplitude")
    ap.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                    help="a node parameter on top of the study's (YAML value; repeatable)")
    args = ap.parse_args()
    extra = parse_set(args.set)
    tmp = Path(tempfile.mkdtemp())
    for seed in seeds(args.seeds):
        spec = FlightSpec(duration=args.duration, seed=seed, static_time=args.turns,
                          static_rate=args.hover * DEG, accel_vibration_std=VIBRATION,
                          accel_positions=BOX, max_rate=args.max_rate * DEG)
        rec = write_csv(tmp / f'seed{seed}', *flight(spec))
        for bt in (float(b) for b in args.block_times.split(',')):
            params = {**rf.USER, **rf.FLIGHT, **extra, 'accel_block_time': bt}  # the default's row
            h = evaluate(rec, params, [], fmt='ansfl_quad')
            healthy = first_isolations(h)
            cells = []
            for ch in rf.ACCEL_CHANNELS:
                r = evaluate(rec, params, [f'{ch}:bias:{args.onset}:{rf.ACCEL_SIZE}'],
                             fmt='ansfl_quad', end=args.onset + rf.HORIZON)
                out = rf.fault_outcome(r, ch, args.onset, accel=True)
                delay = out['delay']
                d = 'never' if delay is None else f'{delay:.2f} s'
                also = f" (also {out['others']})" if out['others'] else ''
                cells.append(f'{ch} {d}{also}')
            top = max(h['accel_max_stat_over_b'].values(), default=0.0)
            print(f"seed {seed}, accel_block_time {bt:g}: healthy isolations {healthy or 'none'}"
                  f' (accel max stat/B {top:.3f}); 5 m/s^2 from {args.onset:g} s: '
                  + '; '.join(cells), flush=True)


if __name__ == '__main__':
    main()
