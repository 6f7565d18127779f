"""
The delay of each bias size on each flight: the study's runs, per flight (gyros, the default).

``python scripts/flight_sizes.py NAME... [--sizes 10,16,20,24,28,30] [--set k=v]``: each
bias on ``imu3_gx`` from the study's onsets (cli/results_flight.py ``bias_schedule``), the
delay to its isolation (None: not within the run), and any other IMU isolated.
"""
import argparse
from pathlib import Path

from redundant_imu_fdi.cli import results_flight as rf
from redundant_imu_fdi.cli.realdata import parse_set
from redundant_imu_fdi.formats import ansfl_quad


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument('names', nargs='+', help='e.g. Horizontal/path_16')
    p.add_argument('--sizes', default='10,16,20,24,28,30', help='deg/s')
    p.add_argument('--source', default='../shared/realdata/ansfl_quad')
    p.add_argument('--set', action='append', default=[], metavar='NAME=VALUE')
    a = p.parse_args()
    rf.FLIGHT.update(parse_set(a.set))
    sizes = tuple(float(s) for s in a.sizes.split(','))
    for name, rec, _held in rf.flights(Path(a.source)):
        if name not in a.names:
            continue
        duration = ansfl_quad.load_recording(rec).duration
        res = rf.method_study(rec, 'default', duration, sizes, ())
        for (size, onset), v in res['bias'].items():
            delay = 'none' if v['delay'] is None else f"{v['delay']:.2f} s"
            print(f"{name} {size:g} deg/s from {onset:g} s: {delay}; others {v['others']}")


if __name__ == '__main__':
    main()
