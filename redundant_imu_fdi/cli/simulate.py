"""`redundant-imu-fdi simulate OUT`: a synthetic rosbag2 in the node's input convention.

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

DEG_H = math.pi / 180.0 / 3600.0
NAMES = tuple(f"gyro_{i + 1}" for i in range(6))


def add_parser(sub) -> None:
    from redundant_imu_fdi.sim import FAULT_KINDS, TRAJECTORIES

    p = sub.add_parser("simulate", help="write a synthetic rosbag2 (input convention + truth)",
                       description=__doc__.splitlines()[0], epilog=__doc__.split("\n\n", 2)[2],
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("out", metavar="OUT", help="output bag (.mcap file, .db3 file, or a directory)")
    p.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    p.add_argument("--trajectory", choices=tuple(TRAJECTORIES), default="table2")
    p.add_argument("--duration", type=float, default=60.0, metavar="S", help="s (default 60)")
    p.add_argument("--rate", type=float, default=50.0, metavar="HZ", help="sample rate (default 50)")
    p.add_argument("--noise", type=float, default=DEG_H, metavar="RAD_S",
                   help="white noise std, rad/s (default 4.8481e-6 = 1 deg/h)")
    p.add_argument("--errors", choices=("table1", "none"), default="table1",
                   help="uncertain factors: Table 1 misalignment/scale factor/bias, or ideal sensors")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--fault", action="append", default=[], metavar="SENSOR:KIND:ONSET[:SIZE]",
                   help=f"a fault (repeatable); KIND in {', '.join(FAULT_KINDS)}")
    p.add_argument("--overwrite", action="store_true", help="replace OUT if it exists")
    p.set_defaults(func=run)


def parse_fault(text: str, names=NAMES):
    """SENSOR:KIND:ONSET[:SIZE] -> sim.Fault (SENSOR an index or a name)."""
    from redundant_imu_fdi.sim import Fault, FaultError

    parts = text.split(":")
    if not 3 <= len(parts) <= 4:
        raise CliError(f"--fault: expected SENSOR:KIND:ONSET[:SIZE], got {text!r}")
    sensor = parts[0].strip()
    index = names.index(sensor) if sensor in names else None
    if index is None:
        try:
            index = int(sensor)
        except ValueError:
            raise CliError(f"--fault: sensor {sensor!r} is neither an index nor one of {', '.join(names)}") from None
    kw: dict[str, float] = {}
    try:
        if len(parts) == 4:
            size = float(parts[3])
            if parts[1] == "nan":
                kw["probability"] = size
            else:
                kw["size"] = size
        return Fault(sensor=index, kind=parts[1].strip(), onset=float(parts[2]), **kw)
    except (ValueError, FaultError) as e:
        raise CliError(f"--fault {text!r}: {one_line(e)}") from None


def run(args: argparse.Namespace) -> int:
    from redundant_imu_fdi.bag.synth import write_sim_bag
    from redundant_imu_fdi.core.geometry import Geometry
    from redundant_imu_fdi.sim import TRAJECTORIES, FaultError, simulate

    for name, v in (("--duration", args.duration), ("--rate", args.rate), ("--noise", args.noise)):
        if not (math.isfinite(v) and v > 0):
            raise CliError(f"{name}: must be finite and > 0, got {v}")
    faults = [parse_fault(f) for f in args.fault]
    try:
        result = simulate(Geometry.dodecahedron(), args.duration, args.rate, TRAJECTORIES[args.trajectory](),
                          args.noise, None if args.errors == "none" else "table1", faults, args.seed)
    except (ValueError, FaultError) as e:
        raise CliError(one_line(e)) from None
    out = Path(args.out)
    try:
        path = write_sim_bag(out, result, storage=args.storage, overwrite=args.overwrite,
                             extra={"trajectory": args.trajectory, "errors": args.errors, "command": "simulate"})
    except FileExistsError as e:
        raise CliError(f"{out}: exists (use --overwrite): {one_line(e)}") from None
    except (OSError, ValueError) as e:
        raise CliError(f"{out}: {one_line(e)}") from None
    print(f"wrote {path}: {result.n} sample-sets x {result.m} gyros at {args.rate:g} Hz, "
          f"{args.duration:g} s, trajectory {args.trajectory}, errors {args.errors}, seed {args.seed}"
          + "".join(f"\n  fault: {f.describe()}" for f in faults))
    return 0
