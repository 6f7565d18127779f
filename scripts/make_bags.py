#!/usr/bin/env python3
"""
Write the committed synthetic bags: `python scripts/make_bags.py bags` (make bags).

Every bag: dodecahedron, 50 Hz, 60 s, SmoothRandom motion (default std, seed fixed),
Table 1 errors, white noise 1 deg/h, stamps from 1700000000 s. Deterministic: the same
script and simulator give the same messages (test/test_bag_tools.py checks it).
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from redundant_imu_fdi.bag.synth import write_sim_bag  # noqa: E402
from redundant_imu_fdi.core.geometry import Geometry  # noqa: E402
from redundant_imu_fdi.sim import DEG_PER_HOUR, Fault, simulate, SmoothRandom  # noqa: E402

SEED = 2003  # the paper's year; one seed for errors, noise and motion of every bag
RATE = 50.0
DURATION = 60.0  # the default node calibrates 30 s, then monitors 15 s before the fault
NOISE = DEG_PER_HOUR  # 4.8481e-6 rad/s


@dataclass(frozen=True)
class BagSpec:
    name: str
    faults: tuple[Fault, ...] = ()
    topics: tuple[str, ...] | None = None
    fields: tuple[str, ...] | None = None
    description: str = ''
    extra: dict = field(default_factory=dict)


BAGS = (
    BagSpec('nominal', description='no fault'),
    BagSpec('bias_fault', faults=(Fault(sensor=2, kind='bias', onset=45.0, size=10.0),),
            description='bias of 10 sigma (F/N = 10) on gyro_3 (index 2) from t = 45 s'),
    BagSpec('two_imus', topics=('/imu_a/data',) * 3 + ('/imu_b/data',) * 3,
            fields=('x', 'y', 'z') * 2,
            description='nominal, the six channels as two 3-axis Imu topics (x/y/z); '
                        'see bags/two_imus.yaml'),
)


def make(spec: BagSpec, out_dir: Path, storage: str = 'mcap') -> Path:
    """Simulate and write one bag; returns its path."""
    result = simulate(Geometry.dodecahedron(), DURATION, sample_rate=RATE,
                      trajectory=SmoothRandom(seed=SEED), noise_std=NOISE, errors='table1',
                      faults=spec.faults, seed=SEED)
    suffix = '.mcap' if storage == 'mcap' else '.db3'
    path = out_dir / f'{spec.name}{suffix}'
    extra = {'trajectory': 'random', 'trajectory_seed': SEED, 'duration': DURATION,
             'bag': spec.name, 'description': spec.description, **spec.extra}
    return write_sim_bag(path, result, topics=spec.topics, fields=spec.fields, storage=storage,
                         extra=extra, overwrite=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('out_dir', type=Path)
    parser.add_argument('--only', nargs='*', choices=[b.name for b in BAGS])
    args = parser.parse_args(argv)
    for spec in BAGS:
        if args.only and spec.name not in args.only:
            continue
        path = make(spec, args.out_dir)
        print(f'{path}: {path.stat().st_size / 1e6:.2f} MB  ({spec.description})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
