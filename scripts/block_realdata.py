#!/usr/bin/env python3
"""
The low-frequency test on one shared flight, compiled and in the core: the same decisions.

``cli.realdata.evaluate`` on an ansfl_quad recording (default Horizontal/path_2, a
development flight), the flight study's parameters (``cli.results_flight.USER`` +
``no_accel()``) with ``block_time`` (default 0.5 s), healthy and with a bias on one gyro axis
(default 10 deg/s on imu3_gx from 12 s), once with ``compiled: True`` and once with False.
Prints each run's isolations (channel, stamp, delay from the onset), its CPU time
(time.process_time: reading the file, set-up and the run) and the run loop's wall time, and
whether the two paths' isolations and events are the same. A first short compiled run is not
timed (numba loads its kernels at their first calls in a process).

    python scripts/block_realdata.py [--flight Horizontal/path_2] [--bias 10] [--onset 12]
"""
import argparse
import math
from pathlib import Path
import time

from redundant_imu_fdi.cli.realdata import evaluate
from redundant_imu_fdi.cli.results_flight import FAULT_CHANNEL, fault_outcome, no_accel, USER

SHARED = Path(__file__).resolve().parents[1].parent / 'shared' / 'realdata' / 'ansfl_quad'


def _run(rec: Path, compiled: bool, block_time: float, inject: list[str]) -> tuple[dict, float]:
    params = {**USER, **no_accel(), 'block_time': block_time, 'compiled': compiled}
    c0 = time.process_time()
    r = evaluate(rec, params, inject, fmt='ansfl_quad')
    return r, time.process_time() - c0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--flight', default='Horizontal/path_2')
    ap.add_argument('--bias', type=float, default=10.0, help='deg/s on imu3_gx')
    ap.add_argument('--onset', type=float, default=12.0, help='s of recording time')
    ap.add_argument('--block-time', type=float, default=0.5)
    a = ap.parse_args()
    rec = SHARED / a.flight / 'IMU_1.csv'
    cases = {'healthy': [], f'{a.bias:g} deg/s': [
        f'{FAULT_CHANNEL}:bias:{a.onset}:{math.radians(a.bias)}']}
    # untimed: numba loads the kernels at their first calls in a process (~1-2 s)
    evaluate(rec, {**USER, **no_accel(), 'block_time': a.block_time}, [], fmt='ansfl_quad',
             end=USER['calibration_time'] + 2.0)
    for case, inject in cases.items():
        got = {}
        for compiled in (True, False):
            r, cpu = _run(rec, compiled, a.block_time, inject)
            iso = [(e['channel'], e['t']) for e in r['isolations']]
            got[compiled] = (iso, r['other_events'])
            line = f'{a.flight} {case}, compiled {compiled}: isolations {iso}'
            if inject:
                out = fault_outcome(r, FAULT_CHANNEL, a.onset)
                line += f", delay {out['delay']}, others {out['others']}"
            print(f'{line}; other events {len(r["other_events"])}; CPU {cpu:.2f} s '
                  f'(run loop wall {r["run_s"]:.2f} s)')
        print(f'{case}: the same isolations and events: {got[True] == got[False]}')


if __name__ == '__main__':
    main()
