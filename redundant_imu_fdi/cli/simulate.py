"""
`redundant-imu-fdi simulate OUT`: a synthetic rosbag2 in the node's input convention.

The core simulator (sim/) writes /gyros/gyro_1..6 (sensor_msgs/Imu, rate in
angular_velocity.x) plus the truth on /truth/angular_velocity, /truth/faults and
/truth/info (bag/synth.py). Stamps are 1700000000 s + simulation time.

``--fault SENSOR:KIND:ONSET[:SIZE]``, repeatable: SENSOR is a 0-based index or a sensor
name (gyro_3 = index 2), KIND one of sim.FAULT_KINDS, ONSET in s of simulation time
(from the start of the run, not the bag stamp), SIZE in the kind's unit: F/N for a bias
(noise_std units), noise_std per second for a ramp, a factor for noise, a relative change
for scale, a size (F/N) for spikes, a probability for nan (and spikes use 1 %).
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

from .common import CliError, one_line
from ..units import DEG_H

NAMES = tuple(f'gyro_{i + 1}' for i in range(6))
#: Peak memory per sample-set of simulate + write_sim_bag, bytes: tracemalloc peaks of
#: 270-310 (table2) and 1900-3100 (random) per set for 2e4-8e4 sets, rounded up.
MEMORY_PER_SET = 3200
#: Bag bytes per sample-set (six Imu messages and the truth): 186-224 measured (mcap).
BAG_BYTES_PER_SET = 250


def add_parser(sub) -> None:
    from redundant_imu_fdi.sim import FAULT_KINDS, TRAJECTORIES

    p = sub.add_parser('simulate', help='write a synthetic rosbag2 (input convention + truth)',
                       description=__doc__.strip().splitlines()[0],
                       epilog=__doc__.split('\n\n', 2)[2],
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('out', metavar='OUT', help='output bag (.mcap file, .db3 file, or a directory)')
    p.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    p.add_argument('--trajectory', choices=tuple(TRAJECTORIES), default='table2')
    p.add_argument('--duration', type=float, default=60.0, metavar='S', help='s (default 60)')
    p.add_argument(
        '--rate', type=float, default=50.0, metavar='HZ', help='sample rate (default 50)'
    )
    p.add_argument('--noise', type=float, default=DEG_H, metavar='RAD_S',
                   help='white noise std, rad/s (default 4.8481e-6 = 1 deg/h)')
    p.add_argument(
        '--errors',
        choices=('table1', 'none'),
        default='table1',
        help='uncertain factors: Table 1 misalignment/scale factor/bias, or ideal sensors',
    )
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--fault', action='append', default=[], metavar='SENSOR:KIND:ONSET[:SIZE]',
                   help=f"a fault (repeatable); KIND in {', '.join(FAULT_KINDS)}")
    p.add_argument('--overwrite', action='store_true', help='replace OUT if it exists')
    p.set_defaults(func=run)


def parse_fault(text: str, names=NAMES):
    """SENSOR:KIND:ONSET[:SIZE] -> sim.Fault (SENSOR an index or a name)."""
    from redundant_imu_fdi.sim import Fault, FaultError

    parts = text.split(':')
    if not 3 <= len(parts) <= 4:
        raise CliError(f'--fault: expected SENSOR:KIND:ONSET[:SIZE], got {text!r}')
    sensor = parts[0].strip()
    index = names.index(sensor) if sensor in names else None
    if index is None:
        try:
            index = int(sensor)
        except ValueError:
            raise CliError(
                f"--fault: sensor {sensor!r} is neither an index nor one of {', '.join(names)}"
            ) from None
    kw: dict[str, float] = {}
    try:
        if len(parts) == 4:
            size = float(parts[3])
            if parts[1] == 'nan':
                kw['probability'] = size
            else:
                kw['size'] = size
        return Fault(sensor=index, kind=parts[1].strip(), onset=float(parts[2]), **kw)
    except (ValueError, FaultError) as e:
        raise CliError(f'--fault {text!r}: {one_line(e)}') from None


def _size(n_bytes: float) -> str:
    for unit, scale in (('TB', 1e12), ('GB', 1e9), ('MB', 1e6)):
        if n_bytes >= scale:
            return f'{n_bytes / scale:.3g} {unit}'
    return f'{n_bytes / 1e3:.3g} kB'


def check_size(duration: float, rate: float, out: Path) -> None:
    """Refuse a run that will not fit in memory (or its bag on the disk), with the sizes."""
    import shutil

    import psutil

    n = duration * rate
    need, avail = n * MEMORY_PER_SET, psutil.virtual_memory().available
    if need > avail:
        raise CliError(
            f'--duration {duration:g} s at {rate:g} Hz: {n:.4g} sample-sets need about '
            f'{_size(need)} of memory ({MEMORY_PER_SET} bytes each), {_size(avail)} available '
            f'(at most ~{avail / MEMORY_PER_SET / rate:.4g} s at this rate)'
        )
    parent = next((p for p in (out.absolute(), *out.absolute().parents) if p.exists()), Path('/'))
    bag, free = n * BAG_BYTES_PER_SET, shutil.disk_usage(parent).free
    if bag > free:
        raise CliError(
            f'--duration {duration:g} s at {rate:g} Hz: the bag needs about {_size(bag)}, '
            f'{_size(free)} free on {parent}'
        )


def run(args: argparse.Namespace) -> int:
    from redundant_imu_fdi.bag.synth import write_sim_bag
    from redundant_imu_fdi.core.geometry import Geometry
    from redundant_imu_fdi.sim import TRAJECTORIES, FaultError, simulate

    for name, v in (('--duration', args.duration), ('--rate', args.rate), ('--noise', args.noise)):
        if not (math.isfinite(v) and v > 0):
            raise CliError(f'{name}: must be finite and > 0, got {v}')
    faults = [parse_fault(f) for f in args.fault]
    last = (round(args.duration * args.rate) - 1) / args.rate  # s, the last sample's time
    for text, f in zip(args.fault, faults):
        if f.onset > last + 1e-6 / args.rate:
            raise CliError(
                f'--fault {text!r}: onset {f.onset:g} s is after the last sample of the run '
                f'({last:g} s, --duration {args.duration:g}): the fault would never act'
            )
    out = Path(args.out)
    check_size(args.duration, args.rate, out)
    try:
        result = simulate(
            Geometry.dodecahedron(),
            args.duration,
            args.rate,
            TRAJECTORIES[args.trajectory](),
            args.noise,
            None if args.errors == 'none' else 'table1',
            faults,
            args.seed,
        )
    except (ValueError, FaultError) as e:
        raise CliError(one_line(e)) from None
    try:
        path = write_sim_bag(
            out,
            result,
            storage=args.storage,
            overwrite=args.overwrite,
            extra={'trajectory': args.trajectory, 'errors': args.errors, 'command': 'simulate'},
        )
    except FileExistsError as e:
        raise CliError(f'{out}: exists (use --overwrite): {one_line(e)}') from None
    except (OSError, ValueError) as e:
        raise CliError(f'{out}: {one_line(e)}') from None
    print(
        f'wrote {path}: {result.n} sample-sets x {result.m} gyros at {args.rate:g} Hz, '
        f'{args.duration:g} s, trajectory {args.trajectory}, errors {args.errors}, seed '
        f'{args.seed}'
        + ''.join(f'\n  fault: {f.describe()}' for f in faults)
    )
    return 0
