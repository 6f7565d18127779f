"""
`redundant-imu-fdi import FILE --out OUT.mcap`.

A recording in a vehicle's or a sensor array's own format as a rosbag2 in the node's input
convention, plus OUT.params.yaml.

The bag has one sensor_msgs/Imu topic per IMU found (/<imu>/data, angular_velocity in
rad/s and linear_acceleration in m/s^2 in the IMU's own axes, header.stamp = --stamp0 +
recording time; --stamp0 defaults to the log's UTC start where it holds one, a GPS
time in ArduPilot and PX4 logs) and /import/info (JSON: format, source, reader counts).
OUT.params.yaml
is the node's parameter file for it: every gyro axis of every IMU as one channel, its
sensitive axis in the board frame from the mounting, the measured rate and the
saturation limit; nothing tuned (formats/params.py).

Formats (--format, default auto: by content, then by suffix): see formats.FORMATS:
mimu4444 (the MIMU4444 array's data.bin), ardupilot (DataFlash .bin), ulog (PX4 .ulg),
csv (with a YAML mapping: --mapping, else FILE.yaml beside FILE.csv; formats/csv_table.py).
Units are SI and frames REP-103 (FLU): the autopilots' FRD data have y and z negated.
The mounting comes from the log where it holds it (formats/ardupilot.py, formats/ulog.py);
--mounting FILE sets it (formats/mounting.py). What the reader warns about (low rates,
one IMU only, dropouts) is printed and written into OUT.params.yaml. --start/--end cut a
window of recording time (s from its start); the stamps keep the recording's time.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

from .common import CliError, one_line


def add_parser(sub) -> None:
    from redundant_imu_fdi.bag.synth import DEFAULT_STAMP0
    from redundant_imu_fdi.formats import FORMATS

    p = sub.add_parser(
        'import',
        help='convert a recording (MIMU4444 data.bin, ...) to a rosbag2 + parameter file',
        description=__doc__.strip().splitlines()[0],
        epilog=__doc__.split('\n\n', 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument('file', metavar='FILE', help='the recording')
    p.add_argument(
        '--out', required=True, metavar='OUT.mcap', help='output bag (.mcap, .db3 or a directory)'
    )
    p.add_argument(
        '--format', default='auto', choices=('auto', *FORMATS), help='input format (default auto)'
    )
    p.add_argument(
        '--start',
        type=float,
        default=None,
        metavar='S',
        help='first second of recording time kept',
    )
    p.add_argument(
        '--end', type=float, default=None, metavar='S', help='recording time to stop at (excluded)'
    )
    p.add_argument(
        '--stamp0',
        type=float,
        default=None,
        metavar='S',
        help=f"header stamp of recording time 0 (default: the log's UTC start if it has one, "
        f'else {DEFAULT_STAMP0:.0f})',
    )
    p.add_argument('--mapping', metavar='YAML', help='csv: the column mapping (default FILE.yaml)')
    p.add_argument(
        '--mounting',
        metavar='YAML',
        help="IMU name -> rotation rows (body frame), overriding the log's",
    )
    p.add_argument(
        '--overwrite', action='store_true', help='replace OUT and OUT.params.yaml if they exist'
    )
    p.set_defaults(func=run)


def load_recording(
    path: str | Path,
    fmt: str | None = 'auto',
    start: float | None = None,
    end: float | None = None,
    mapping: str | None = None,
    mounting: str | None = None,
):
    """formats.load with the CLI's errors, cut to [start, end) of recording time."""
    from redundant_imu_fdi.formats import load
    from redundant_imu_fdi.formats.mounting import apply_mounting, read_mounting

    if not Path(path).exists():
        raise CliError(f'{path}: no such file')
    try:
        rec = load(path, fmt, mapping=mapping)
        if mounting is not None:
            rec = apply_mounting(rec, read_mounting(mounting), mounting)
    except ValueError as e:  # FormatError, and the mounting file's errors
        raise CliError(one_line(e)) from None
    if start is not None or end is not None:
        span = max((float(i.t[-1]) for i in rec.imus if i.n), default=0.0)
        lo = -math.inf if start is None else start
        hi = math.inf if end is None else end
        if not lo < hi:
            raise CliError(f'--start/--end: empty window [{start}, {end})')
        rec = rec.window(lo, hi)
        if not any(imu.n for imu in rec.imus):
            raise CliError(
                f'--start/--end: no sample in [{start}, {end}) s (the recording: 0 to {span:.3f} '
                's)'
            )
    return rec


def run(args: argparse.Namespace) -> int:
    import sys

    from redundant_imu_fdi.bag.imu_bag import write_imu_bag
    from redundant_imu_fdi.bag.synth import DEFAULT_STAMP0
    from redundant_imu_fdi.formats.params import params_path, write_params

    if args.stamp0 is not None and not (math.isfinite(args.stamp0) and args.stamp0 > 0):
        raise CliError(
            f'--stamp0: must be finite and > 0 (a stamp 0 is an unset stamp), got {args.stamp0}'
        )
    rec = load_recording(args.file, args.format, args.start, args.end, args.mapping, args.mounting)
    stamp0 = args.stamp0
    if stamp0 is None:
        stamp0 = float(rec.info.get('start_utc') or DEFAULT_STAMP0)
    out = Path(args.out)
    yaml_path = params_path(out)
    if yaml_path.exists() and not args.overwrite:
        raise CliError(f'{yaml_path}: exists (use --overwrite)')
    try:
        write_imu_bag(out, rec, stamp0=stamp0, overwrite=args.overwrite)
    except FileExistsError:
        raise CliError(f'{out}: exists (use --overwrite)') from None
    except (OSError, ValueError) as e:
        raise CliError(f'{out}: {one_line(e)}') from None
    write_params(yaml_path, rec, out)
    n = sum(imu.n for imu in rec.imus)
    sat = sum(imu.saturated_count() for imu in rec.imus)
    t0 = min(float(i.t[0]) for i in rec.imus if i.n)
    t1 = max(float(i.t[-1]) for i in rec.imus if i.n)
    counts = ', '.join(f'{k} {v}' for k, v in rec.info.items() if isinstance(v, int))
    print(
        f'wrote {out}: {len(rec.imus)} IMUs ({rec.format}), {n} messages, {t0:.3f} to {t1:.3f} s '
        f'at {rec.sample_rate():.4g} Hz, {sat} saturated gyro samples; reader: {counts}'
    )
    print(
        f'wrote {yaml_path}: {3 * len(rec.imus)} gyro channels; mounting: '
        f"{rec.info.get('mounting', 'as read')}"
    )
    for w in rec.info.get('warnings', []):
        print(f'warning: {w}', file=sys.stderr)
    return 0
