#!/usr/bin/env python3
"""
Cut the committed real-data excerpt: `python scripts/make_realdata_excerpt.py` (make excerpt).

Writes bags/mimu4444_exp1_excerpt.mcap (+ .params.yaml, the `import` parameter file) and
bags/LICENSE.mimu4444 (the data's MIT licence and attribution) from
DATA/exp_1/data.bin, DATA = ../shared/realdata/mimu4444 beside the repository by default.
Deterministic: the same data and code give the same messages.

The window, 0 s to 95 s of exp_1, and why: exp_1 holds the board still in about 20
poses for 22-24 s each, turned by hand between them in 1-2 s at up to 3 rad/s, then
shakes it for 100 s (495.7-597.2 s: up to 50 rad/s, all the saturated samples). No
still stretch reaches 35 s (the longest, 27.8 s, leads into the shaking), so every 30 s
calibration window holds one turn; the recording's own start has the longest still
start followed by turns and rests:

    0.0-24.2 still | 24.2-25.3 turn (inside the 30 s calibration)
    25.3-48.1 still (monitoring at rest) | 48.2-49.7 turn (where the detector
    before the motion model isolated 14 channels in 0.2 s) | 49.7-72.0 still (22 s:
    room for a bias injected at rest and isolated within 20 s) | 72.0-73.1 turn |
    73.2-95.0 still

95 s x 8 IMUs x 62.5 Hz = 47,504 messages, about 1.9 MB: under the 5 MB limit, and
short enough for tests that replay it (24 channels through the per-sample pipeline).
The shaking (and saturation) stays out; cut it with --start 440 --end 600 for a look
(about 3.5 MB), not committed.
"""
from __future__ import annotations

import argparse
from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from redundant_imu_fdi.bag.imu_bag import write_imu_bag  # noqa: E402
from redundant_imu_fdi.formats import mimu4444  # noqa: E402
from redundant_imu_fdi.formats.params import params_path, write_params  # noqa: E402

DEFAULT_DATA = ROOT.parent / 'shared' / 'realdata' / 'mimu4444'
RECORDING = 'exp_1'
START, END = 0.0, 95.0  # s of recording time (module docstring)
NAME = 'mimu4444_exp1_excerpt'
MAX_BYTES = 5_000_000
UPSTREAM = ('https://github.com/hcarlsso/Self-Calibration-Inertial-Sensor-Arrays-BCD.jl, folder '
            'experimental_data/calibration/exp_1/data.bin (commit 2f2a8b1)')


def attribution(start: float, end: float, name: str) -> str:
    return (
        f'bags/{name}.mcap and bags/{name}.params.yaml are derived from the MIMU4444\n'
        'inertial-sensor-array recordings published with "Self-Calibration of Inertial\n'
        'Sensor Arrays" (H. Carlsson et al.), from\n'
        f'{UPSTREAM},\n'
        'under the MIT licence below (Copyright (c) 2021 Håkan Carlsson).\n'
        f'Changes: seconds {start:g} to {end:g} of recording time, converted by\n'
        'scripts/make_realdata_excerpt.py to sensor_msgs/Imu messages (gyro rad/s,\n'
        'accelerometer m/s^2, stamps 1700000000 s + recording time).\n'
    )


def make(
    data: Path, out_dir: Path, start: float = START, end: float = END, name: str = NAME
) -> Path:
    src = data / RECORDING / 'data.bin'
    rec = mimu4444.load_recording(src).window(start, end)
    bag = out_dir / f'{name}.mcap'
    write_imu_bag(bag, rec, overwrite=True, extra={'recording': f'mimu4444/{RECORDING}',
                                                   'upstream': UPSTREAM})
    write_params(params_path(bag), rec, bag)
    licence = (data / 'LICENSE').read_text(encoding='utf-8')
    (out_dir / 'LICENSE.mimu4444').write_text(
        attribution(start, end, name) + '\n' + licence, encoding='utf-8'
    )
    size = bag.stat().st_size
    if size > MAX_BYTES:
        raise SystemExit(f'{bag}: {size / 1e6:.2f} MB, over the {MAX_BYTES / 1e6:g} MB limit')
    n = sum(imu.n for imu in rec.imus)
    print(f'{bag}: {size / 1e6:.2f} MB, {n} messages, {start:g}-{end:g} s of {src}')
    return bag


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--data', type=Path, default=DEFAULT_DATA,
                        help=f'the mimu4444 directory (default {DEFAULT_DATA})')
    parser.add_argument(
        '--out', type=Path, default=ROOT / 'bags', help='output directory (default bags/)'
    )
    parser.add_argument('--start', type=float, default=START)
    parser.add_argument('--end', type=float, default=END)
    parser.add_argument('--name', default=NAME, help=f'bag name without suffix (default {NAME})')
    args = parser.parse_args(argv)
    if not (args.data / RECORDING / 'data.bin').is_file():
        parser.error(f'--data: no {RECORDING}/data.bin in {args.data}')
    make(args.data, args.out, args.start, args.end, args.name)
    return 0


if __name__ == '__main__':
    sys.exit(main())
