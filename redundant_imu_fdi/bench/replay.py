"""
Replay throughput.

`redundant-imu-fdi replay BAG --out DIR` on a synthetic bag, timed end to end in this process (bag
reading, assembly, Monitor, writing fdi.mcap, summary.json and the plots), epochs from its
summary.json.
"""
from __future__ import annotations

import json
from pathlib import Path
import tempfile
import time

from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.sim import Fault, simulate, SmoothRandom


def make_bag(path: Path, duration: float, seed: int = 5) -> Path:
    """
    Return a 10 sigma bias on gyro_3 halfway through the monitoring part.

    Halfway after the default calibration_time, so the replay runs both modes and one
    isolation.
    """
    from redundant_imu_fdi.bag.synth import write_sim_bag

    cfg = FdiConfig.defaults()
    cal = min(cfg.calibration_time, duration)
    sim = simulate(cfg.geometry(), duration, cfg.sample_rate, SmoothRandom(seed=seed), seed=seed,
                   faults=[Fault(2, 'bias', cal + (duration - cal) / 2, size=10.0)])
    return write_sim_bag(path, sim, overwrite=True)


def replay_throughput(duration: float = 600.0, workdir: str | None = None) -> dict:
    """epochs/s of the CLI replay of a ``duration`` s, 50 Hz, six-gyro bag."""
    from redundant_imu_fdi.cli.main import main

    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        bag = make_bag(Path(tmp) / 'bench.mcap', duration)
        out = Path(tmp) / 'out'
        argv = ['replay', str(bag), '--out', str(out)]
        t0 = time.perf_counter()
        rc = main(argv)
        wall = time.perf_counter() - t0
        if rc not in (0, None):
            raise RuntimeError(f"redundant-imu-fdi {' '.join(argv)} exited {rc}")
        summary = json.loads((out / 'summary.json').read_text())
        epochs = int(summary['epochs'])
    return {'bag_duration_s': duration, 'epochs': epochs, 'wall_s': wall,
            'epochs_per_s': epochs / wall, 'isolations': len(summary.get('isolations', [])),
            'command': f'redundant-imu-fdi replay BAG({duration:g} s, 50 Hz, 6 gyros) --out DIR'}
