#!/usr/bin/env python3
"""
The accelerometers' block test with unconfigured lever arms: calibrated at rest, then turning.

The MIMU4444 layout (8 IMUs, 1.3 cm lever arms, 62.5 Hz; synthetic, healthy): at rest for 35 s
(the default 30 s calibration), then smooth random turns of std S rad/s per axis faded in over
2 s (correlation time 1 s), the origin accelerating by 3 m/s^2 rms; 100 s. Configured with
``accel_positions`` 0 (or, with ``--positions``, the true ones). Per S, seed and
``accel_block_time`` (0 and 0.5 s) the first accelerometer event: every one is false (no
fault is injected). The per-sample test's motion-aware variance absorbs an uncompensated
lever arm; the block test, its noise measured at rest, does not.

    python scripts/accel_block_lever.py [--positions] [--seeds 3,4] S...
"""
import argparse

import numpy as np
from redundant_imu_fdi.cli.realdata import parse_set
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.pipeline import FdiPipeline
from redundant_imu_fdi.formats import mimu4444 as M
from redundant_imu_fdi.sim import simulate, SmoothRandom
from redundant_imu_fdi.sim.specific_force import simulate_accel

RATE = 62.5
REST = 35.0  # s
DURATION = 100.0  # s


class AfterRest:
    """A trajectory at rest until ``start``, then ``inner`` faded in over ``ramp`` s."""

    def __init__(self, inner: SmoothRandom, start: float, ramp: float = 2.0) -> None:
        self.inner, self.start, self.ramp = inner, start, ramp

    def rate(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, float)
        x = np.clip((t - self.start) / self.ramp, 0.0, 1.0)
        return self.inner.rate(t) * (x * x * (3.0 - 2.0 * x))[..., None]


def config(positions: bool, block_time: float, extra: dict | None = None) -> FdiConfig:
    """Return the node's configuration of the layout, gyros and accelerometers (+ extra)."""
    axes = np.vstack(M.ROTATIONS).ravel().tolist()
    names = [f'imu{k + 1}_g{a}' for k in range(8) for a in 'xyz']
    topics = [f'/imu_{k + 1}/data' for k in range(8) for _ in range(3)]
    pos = M.POSITIONS if positions else np.zeros((8, 3))
    return FdiConfig.from_mapping({
        'sensor_names': names, 'sensor_topics': topics, 'sensor_fields': ['x', 'y', 'z'] * 8,
        'sensor_axes': axes, 'sample_rate': RATE,
        'accel_names': [s.replace('_g', '_a') for s in names], 'accel_topics': topics,
        'accel_fields': ['x', 'y', 'z'] * 8, 'accel_axes': axes,
        'accel_positions': np.repeat(np.asarray(pos, float), 3, axis=0).ravel().tolist(),
        'saturation_limit': M.GYRO_SATURATION_LIMIT,
        'accel_saturation_limit': M.ACCEL_SATURATION_LIMIT, 'accel_block_time': block_time,
        **(extra or {})})


def first_event(cfg: FdiConfig, gyro, acc) -> str:
    """Push every sample in stamp order; return the first accelerometer event, or 'none'."""
    pipe = FdiPipeline(cfg)
    m, n = cfg.m, cfg.n_accel
    for k in range(gyro.t.size):
        st = float(gyro.t[k])
        out = []
        for i in range(m):
            out += pipe.push(i, st, float(gyro.measurements[k, i]))
        for i in range(n):
            out += pipe.push(m + i, st, float(acc.measurements[k, i]))
        for r in out:
            if r.accel is not None and r.accel.events:
                e = r.accel.events[0]
                return f'{e.sensor_name} at {e.stamp:.1f} s ({e.reason.value})'
    return 'none'


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--positions', action='store_true', help='configure the true positions')
    ap.add_argument('--seeds', default='3,4')
    ap.add_argument('stds', nargs='+', type=float, help='rad/s per axis')
    ap.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                    help='a node parameter on top of the case (YAML value; repeatable)')
    args = ap.parse_args()
    extra = parse_set(args.set)
    axes = np.vstack(M.ROTATIONS)
    for std in args.stds:
        for seed in (int(s) for s in args.seeds.split(',')):
            traj = AfterRest(SmoothRandom(seed=seed, std=std, correlation_time=1.0), REST)
            g = simulate(axes, DURATION, RATE, traj, noise_std=np.radians(0.2), errors=None,
                         seed=seed, t0=1.0)
            a = simulate_accel(axes, np.repeat(M.POSITIONS, 3, axis=0), DURATION, RATE, traj,
                               acceleration=SmoothRandom(seed=seed + 1, std=3.0,
                                                         correlation_time=1.0),
                               noise_std=0.06, errors=None, seed=seed, t0=1.0)
            for bt in (0.0, 0.5):
                ev = first_event(config(args.positions, bt, extra), g, a)
                print(f'positions {"configured" if args.positions else "0"}, {std:g} rad/s rms, '
                      f'seed {seed}, accel_block_time {bt:g}: first accelerometer event {ev}',
                      flush=True)


if __name__ == '__main__':
    main()
