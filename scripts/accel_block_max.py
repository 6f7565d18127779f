#!/usr/bin/env python3
"""
The accelerometers' low-frequency test on healthy recordings: its largest statistic / B_b.

The flight study prints the per-sample test's largest statistic only. This runs each healthy
recording through the session (``FdiSession``, the pure-Python core Monitor: its block
statistic is read after every epoch) with the flight study's parameters and the
accelerometers on (``cli.results_flight.USER``; the array recordings: their own), and
``accel_block_time`` (default 0.5 s), and prints per recording the largest
``block_statistic / block_threshold`` over the epochs it ran (and its channel), the per-sample
test's largest statistic / B, and the isolations. Names: ansfl_quad segments
(``Horizontal/path_16``) or MIMU4444 experiments (``exp_1``), read from ../shared/realdata.

    python scripts/accel_block_max.py [--block-time 0.5] NAME...
"""
import argparse
from pathlib import Path

import numpy as np
from redundant_imu_fdi.bag.synth import DEFAULT_STAMP0
from redundant_imu_fdi.cli.realdata import load_samples
from redundant_imu_fdi.cli.results_flight import USER
from redundant_imu_fdi.session import FdiSession

SHARED = Path(__file__).resolve().parents[1].parent / 'shared' / 'realdata'


def _source(name: str) -> tuple[Path, dict, str]:
    """Return the recording's path, the parameters beyond its own, and its format."""
    if name.startswith('exp_'):
        return SHARED / 'mimu4444' / name / 'data.bin', {}, 'auto'
    return SHARED / 'ansfl_quad' / name / 'IMU_1.csv', dict(USER), 'ansfl_quad'


def block_max(name: str, block_time: float) -> str:
    """Run one healthy recording in the core; return its line."""
    path, extra, fmt = _source(name)
    extra.update({'accel_block_time': block_time, 'compiled': False})
    s = load_samples(path, extra, None, fmt, None, None, DEFAULT_STAMP0)
    session = FdiSession(s.cfg, None, event_log=False, calibration_file='',
                         background_save=False, guard=False, compiled=False)
    acc = session.pipeline.accel_monitor
    best = np.zeros(s.cfg.n_accel)
    per_sample = np.zeros(s.cfg.n_accel)
    epochs = [0]
    events: list = []

    def seen(results: list) -> None:
        for r in results:
            events.extend(r.events + (r.accel.events if r.accel is not None else []))
            a = r.accel
            if a is not None and a.mode.value != 'calibrating':
                np.fmax(per_sample, a.llr / a.threshold, out=per_sample)
        stat = acc.block_statistic
        if stat is not None:
            np.maximum(best, stat / acc.block_threshold, out=best)
            epochs[0] += 1

    session.on_results = seen
    session.feed(zip(s.idx.tolist(), s.stamps.tolist(), s.values.tolist()))
    j = int(np.argmax(best))
    names = s.cfg.accel_names
    return (f'{name} accel_block_time {block_time:g}: epochs with the block test {epochs[0]}, '
            f'max block stat/B_b {best[j]:.3f} ({names[j]}); per-sample max stat/B '
            f'{per_sample.max():.3f}; isolations and events {len(events)}')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--block-time', type=float, default=0.5)
    ap.add_argument('names', nargs='+')
    args = ap.parse_args()
    for name in args.names:
        print(block_max(name, args.block_time), flush=True)


if __name__ == '__main__':
    main()
