#!/usr/bin/env python3
"""
After an isolation with the low-frequency test: how close the three left come to B.

Every bias and stuck fault on every gyro channel of the shared flights (``--channels``, all 12
by default), the study's parameters (cli/results_flight USER, gyros only) with ``block_time``
(0.5 s by default) in the core Monitor (``compiled: False``), each run from the onset to
``--horizon`` s after it (or the flight's end). ``Monitor.update`` is wrapped (public
properties only) to record, from the epoch the faulty IMU is first isolated, the largest
statistic of every healthy channel left: the per-sample test's llr / B and the block test's
S / B_b, with its channel and stamp (recording time, s). Printed one line per run, then the
runs whose healthy statistic after the isolation came closest to its threshold.

    python scripts/block_after.py [--flights Horizontal/path_1 ...] [--kinds bias,stuck]
        [--sizes 10] [--onset 12] [--horizon 15] [--channels imu1_gx ...]
        [--set NAME=VALUE ...] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import tempfile

import numpy as np

from redundant_imu_fdi.bag.synth import DEFAULT_STAMP0
from redundant_imu_fdi.cli import results_flight as rf
from redundant_imu_fdi.cli.realdata import evaluate, parse_set
from redundant_imu_fdi.core.monitor import Mode, Monitor
from redundant_imu_fdi.formats import ansfl_quad
from redundant_imu_fdi.sim.flight import flight, FlightSpec, write_csv

CHANNELS = tuple(f'imu{i}_g{a}' for i in range(1, 5) for a in 'xyz')
GROSS = 1.0  # rad/s on each gyro of a removed IMU (kind ``remove``: scripts/three_imus.py's)
SEEDS = tuple(range(10))  # --synthetic
MAX_RATES = (100.0, 200.0, 380.0)  # deg/s: FlightSpec.max_rate (scripts/three_imus.py's)
SYNTHETIC_TIME = 60.0  # s


class AfterRecorder:
    """The largest healthy statistics before and after the faulty IMU's first isolation."""

    def __init__(self, faulty: str) -> None:
        self.faulty = faulty
        self.t_iso: float | None = None
        self.events: list[tuple[float, str, str]] = []
        self.best = {'sample': (0.0, '', math.nan), 'block': (0.0, '', math.nan)}
        self.before = {'sample': (0.0, '', math.nan), 'block': (0.0, '', math.nan)}

    def install(self) -> None:
        """Wrap Monitor.update (this process); the gyros' Monitor only."""
        rec, update = self, Monitor.update

        def update_w(mon, stamp, *a, **kw):
            out = update(mon, stamp, *a, **kw)
            if mon.config.kind == 'gyro':
                rec.epoch(mon, float(stamp) - DEFAULT_STAMP0, out)
            return out

        Monitor.update = update_w

    def epoch(self, mon: Monitor, t: float, out) -> None:
        own = self.faulty.replace('_', '') + '_'
        for e in out.events:
            self.events.append((t, e.sensor_name, e.test or 'sample'))
            if self.t_iso is None and e.sensor_name.startswith(own) and e.sensor_index >= 0:
                self.t_iso = t
        if out.mode is Mode.CALIBRATING or not out.processed:
            return
        names = mon.names
        healthy = np.array([n.split('_')[0] != self.faulty.replace('_', '') for n in names])
        live = healthy & np.asarray(out.active, bool)
        if not live.any():
            return
        # the stats that decided this epoch's events are the ones before the reconfiguration
        slot = self.best if self.t_iso is not None and t > self.t_iso else self.before
        ratio = np.where(live, out.llr / out.threshold, 0.0)
        j = int(np.argmax(ratio))
        if ratio[j] > slot['sample'][0]:
            slot['sample'] = (float(ratio[j]), names[j], t)
        stat = mon.block_statistic
        if stat is not None and math.isfinite(mon.block_threshold):
            ratio = np.where(live, stat / mon.block_threshold, 0.0)
            j = int(np.argmax(ratio))
            if ratio[j] > slot['block'][0]:
                slot['block'] = (float(ratio[j]), names[j], t)


def run(name: str, rec_path: Path, channel: str, kind: str, size: float, onset: float,
        horizon: float, extra: dict) -> dict:
    """One fault run; its isolations and the largest healthy statistics after the isolation."""
    faulty = 'imu_' + channel.split('_')[0][3:]
    duration = ansfl_quad.load_recording(rec_path).duration
    end = onset + horizon if onset + horizon < duration else None
    if kind == 'remove':  # a gross bias on the IMU's three gyros: removed at once
        inject = [f"{channel.split('_')[0]}_g{a}:bias:{onset}:{GROSS}" for a in 'xyz']
    else:
        inject = [f'{channel}:{kind}:{onset}:{size * rf.DEG if kind == "bias" else 0.0}']
    recorder = AfterRecorder(faulty)
    saved = Monitor.update
    recorder.install()
    try:
        r = evaluate(rec_path, extra, inject, fmt='ansfl_quad', end=end)
    finally:
        Monitor.update = saved
    others = [(c, round(t, 2), test) for t, c, test in recorder.events
              if c and not c.startswith(faulty.replace('_', '') + '_')]
    return {'flight': name, 'channel': channel, 'kind': kind, 'size': size, 'onset': onset,
            't_iso': recorder.t_iso,
            'iso_test': next((test for t, c, test in recorder.events if t == recorder.t_iso
                              and c.startswith(faulty.replace('_', ''))), None),
            'others': others, 'after': recorder.best, 'before': recorder.before,
            'events': [d['reason'] for d in r['other_events']]}


def _fmt(s: tuple) -> str:
    return f'{s[0]:.3f} {s[1]} {s[2]:.2f}' if s[1] else '0'


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--source', default=str(rf.DEFAULT_SOURCE))
    ap.add_argument('--flights', nargs='*', default=list(rf.DEVELOPMENT))
    ap.add_argument('--channels', nargs='*', default=list(CHANNELS))
    ap.add_argument('--kinds', default='bias,stuck')
    ap.add_argument('--sizes', default='10', help='deg/s of the bias runs')
    ap.add_argument('--onset', type=float, default=rf.ONSET)
    ap.add_argument('--horizon', type=float, default=15.0)
    ap.add_argument('--block-time', type=float, default=0.5)
    ap.add_argument('--set', action='append', default=[], help='NAME=VALUE: into the row')
    ap.add_argument('--synthetic', action='store_true', help="scripts/three_imus.py's flights")
    ap.add_argument('--held-out', action='store_true', help='the held-out flights')
    ap.add_argument('--json', default=None)
    args = ap.parse_args(argv)
    extra = {**rf.gyro_extra(), 'block_time': args.block_time, 'compiled': False,
             **parse_set(args.set)}
    found = {n: p for n, p, _ in rf.flights(Path(args.source))}
    if args.held_out:
        args.flights = [n for n, _, held in rf.flights(Path(args.source)) if held]
    sizes = [float(s) for s in args.sizes.split(',')]
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        if args.synthetic:
            found = synthetic(Path(tmp))
            args.flights = list(found)
        runs = sweep(args, found, sizes, extra)
    done = [r for r in runs if r['t_iso'] is not None]
    for test in ('sample', 'block'):
        done.sort(key=lambda r: -r['after'][test][0])
        print(f'closest to B after the isolation ({test} test):')
        for r in done[:8]:
            print(f"  {r['flight']:18s} {r['channel']} {r['kind']} {r['size']:g} iso "
                  f"{r['t_iso']:.2f}: {_fmt(r['after'][test])}")
    lost = [r for r in runs if r['others']]
    print(f'{len(done)} of {len(runs)} runs isolated the faulty IMU; {len(lost)} lost another')
    if args.json:
        Path(args.json).write_text(json.dumps(runs, indent=1))
    return 0


def synthetic(folder: Path) -> dict[str, Path]:
    """Synthetic flights (sim/flight.py; scripts/three_imus.py's): name -> IMU_1.csv."""
    out = {}
    for rate in MAX_RATES:
        for seed in SEEDS:
            t, g, a = flight(FlightSpec(duration=SYNTHETIC_TIME, seed=seed,
                                        max_rate=math.radians(rate)))
            out[f'synthetic {rate:g} seed {seed}'] = write_csv(folder / f'{rate:g}_{seed}', t,
                                                               g, a)
    return out


def sweep(args: argparse.Namespace, found: dict[str, Path], sizes: list[float],
          extra: dict) -> list[dict]:
    """Every run the arguments select, printed one line each."""
    runs = []
    for name in args.flights:
        for kind in args.kinds.split(','):
            for size in (sizes if kind == 'bias' else [0.0]):
                chans = args.channels if kind != 'remove' else \
                    list(dict.fromkeys(c.split('_')[0] + '_gx' for c in args.channels))
                for ch in chans:
                    row = run(name, found[name], ch, kind, size, args.onset, args.horizon,
                              extra)
                    runs.append(row)
                    iso = 'never' if row['t_iso'] is None else \
                        f"{row['t_iso'] - args.onset:.2f} s ({row['iso_test']})"
                    after = row['after']
                    print(f'{name:18s} {ch} {kind} {size:g}: {iso}; after: sample '
                          f"{_fmt(after['sample'])}, block {_fmt(after['block'])}"
                          f"; others {row['others'] or 'none'}", flush=True)
    return runs


if __name__ == '__main__':
    raise SystemExit(main())
