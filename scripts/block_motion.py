#!/usr/bin/env python3
"""
The low-frequency test's blocks on one recording, against the motion: what makes S_j climb.

Runs ``cli.realdata.evaluate`` in the core Monitor (``compiled: False``) with ``block_time``
(default 0.5 s) and records, through the public methods (``Monitor.update``,
``BlockMeanTest.calibrate`` and ``step``), every monitoring epoch's test parity, rate, test
scale and motion std, and every block: its end stamp, the board rate (mean and largest |w|),
the scaled block mean pbar, the model term's scale r (``model_scale``), the scores z, the
statistic S after the step, and per component the motion part the per-sample test charges,

    m_i = mean_k s_k,i sqrt(V_ii) s(t_k)          (s(t) the motion std, s_k,i the test scale)

its size were it one constant over the block, against the block noise sqrt(D_i) measured in
calibration, and the tracked b (``Monitor.compensator.b``). Stamps are recording time (s).
Writes ``blocks.csv`` (one row per block), ``blocks.npz`` (per component, the blocks of the
first active set), ``channels.txt`` (per channel: the block noise, the largest S / B_b and
its stamp) and ``summary.txt`` into ``--out``.

    python scripts/block_motion.py [--rec ../shared/realdata/mimu4444/exp_1/data.bin]
        [--out /tmp/block_motion] [--block-time 0.5] [--set name=value ...]
"""
import argparse
import csv
import json
import math
from pathlib import Path

import numpy as np

from redundant_imu_fdi.bag.synth import DEFAULT_STAMP0
from redundant_imu_fdi.cli.realdata import evaluate
from redundant_imu_fdi.core.block_test import BlockMeanTest
from redundant_imu_fdi.core.monitor import Monitor

REPO = Path(__file__).resolve().parents[1]
DEFAULT_REC = REPO.parent / 'shared' / 'realdata' / 'mimu4444' / 'exp_1' / 'data.bin'


class Recorder:
    """What the wrapped public methods saw, epoch by epoch and block by block."""

    def __init__(self) -> None:
        self.monitor = None
        self.stamp = math.nan
        self.motion_std = 0.0
        self.calibration = None
        self.epochs: list[tuple] = []
        self.blocks: list[dict] = []
        self.events: list[tuple] = []
        self._rows: list[tuple] = []

    def install(self) -> None:
        """Wrap Monitor.update, BlockMeanTest.calibrate and BlockMeanTest.step (this process)."""
        rec = self
        update, calibrate, step = Monitor.update, BlockMeanTest.calibrate, BlockMeanTest.step

        def update_w(mon, stamp, *a, **kw):
            if mon.config.kind == 'gyro':
                rec.monitor, rec.stamp = mon, float(stamp) - DEFAULT_STAMP0
            out = update(mon, stamp, *a, **kw)
            if mon.config.kind == 'gyro':
                rec.motion_std = out.motion_std
                for e in out.events:
                    rec.events.append((float(stamp) - DEFAULT_STAMP0, e.reason.name,
                                       e.sensor_name))
            return out

        def calibrate_w(test, residual, idx, projector, m):
            calibrate(test, residual, idx, projector, m)
            rec.calibration = (np.array(residual), np.array(idx), test.n_block)

        def step_w(test, state, parity, k, rate=None, scale=None, model=None):
            rec.epoch(test, state, parity, rate, scale, model)
            done = step(test, state, parity, k, rate, scale, model)
            if done:
                rec.block_end(test, state)
            return done

        Monitor.update, BlockMeanTest.calibrate, BlockMeanTest.step = (
            update_w, calibrate_w, step_w)

    def epoch(self, test, state, parity, rate, scale, model) -> None:
        """Keep the epoch; at a block's first epoch, the model W in use."""
        s = np.ones_like(parity) if scale is None else np.array(scale)
        w = np.zeros(3) if rate is None else np.array(rate)
        self._rows.append((self.stamp, np.array(parity), w, s, self.motion_std,
                           None if model is None else np.array(model)))

    def block_end(self, test: BlockMeanTest, state) -> None:
        """Summarise the block just stepped (the rows since the last block end)."""
        rows, self._rows = self._rows, []
        mon = self.monitor
        idx = np.flatnonzero(mon.active)
        v = mon.geometry.projector
        noise = mon.noise_std[idx]
        sp = np.sqrt((v**2) @ noise**2)  # sigma_p,i
        par = np.array([r[1] for r in rows])
        w = np.array([r[2] for r in rows])
        s = np.array([r[3] for r in rows])
        ms = np.array([r[4] for r in rows])
        pbar = par.mean(axis=0)
        r = np.ones_like(pbar)
        if rows[-1][5] is not None:
            u = np.mean(s[:, :, None] * np.c_[w, np.ones(len(w))][:, None, :], axis=0)
            r = test.model_scale(u, rows[-1][5])
        d = test.block_variance
        z = test.score_matrix @ (r * pbar)
        motion = np.mean(s * np.sqrt(np.diag(v))[None, :] * ms[:, None], axis=0)
        noise_part = np.mean(s * sp[None, :], axis=0)  # sigma_p,i s_k,i: the scaled noise
        self.blocks.append({
            't': rows[-1][0], 't0': rows[0][0], 'n': len(rows), 'idx': idx,
            'w_mean': float(np.mean(np.linalg.norm(w, axis=1))),
            'w_max': float(np.max(np.linalg.norm(w, axis=1))),
            'motion_std': float(np.mean(ms)), 'scale': s.mean(axis=0), 'r': r, 'pbar': pbar,
            'sqrt_d': np.sqrt(d), 'z': z, 'llr': np.array(state.llr), 'motion': motion,
            'noise_part': noise_part, 'threshold': test.threshold,
            'b': np.array(mon.compensator.b),
        })


def _parse_set(items: list[str]) -> dict:
    out = {}
    for it in items:
        k, v = it.split('=', 1)
        try:
            out[k] = json.loads(v)
        except json.JSONDecodeError:
            out[k] = v
    return out


def _write(rec: Recorder, names: list[str], out: Path, result: dict) -> None:
    """blocks.csv, channels.txt and summary.txt (module docstring)."""
    out.mkdir(parents=True, exist_ok=True)
    bl = rec.blocks
    with open(out / 'blocks.csv', 'w', newline='') as f:
        wr = csv.writer(f)
        wr.writerow(['t0', 't', 'w_mean_dps', 'w_max_dps', 'motion_std_dps', 'top', 'top_z',
                     'top_S_over_B', 'top_pbar_over_sqrtD', 'top_r', 'top_scale',
                     'top_motion_over_sqrtD', 'median_motion_over_sqrtD', 'n_abs_z_over_3'])
        for b in bl:
            j = int(np.argmax(b['llr'])) if b['llr'].max() > 0 else int(np.argmax(abs(b['z'])))
            ratio = b['motion'] / b['sqrt_d']
            wr.writerow([f"{b['t0']:.2f}", f"{b['t']:.2f}", f"{math.degrees(b['w_mean']):.2f}",
                         f"{math.degrees(b['w_max']):.2f}", f"{math.degrees(b['motion_std']):.3f}",
                         names[b['idx'][j]], f"{b['z'][j]:.2f}",
                         f"{b['llr'][j] / b['threshold']:.3f}",
                         f"{b['pbar'][j] / b['sqrt_d'][j]:.2f}", f"{b['r'][j]:.3f}",
                         f"{b['scale'][j]:.3f}", f'{ratio[j]:.2f}',
                         f'{np.median(ratio):.2f}', int(np.sum(abs(b['z']) > 3))])
    _channels(rec, names, out)
    same = [b for b in bl if np.array_equal(b['idx'], bl[0]['idx'])]
    np.savez(out / 'blocks.npz', names=np.array(names)[bl[0]['idx']],
             **{key: np.array([b[key] for b in same])
                for key in ('t', 'w_mean', 'w_max', 'motion_std', 'scale', 'r', 'pbar',
                            'sqrt_d', 'z', 'llr', 'motion', 'noise_part', 'threshold', 'b')})
    with open(out / 'summary.txt', 'w') as f:
        f.write(f"isolations {[(e['channel'], e['t']) for e in result['isolations']]}\n")
        f.write(f"other events {result['other_events']}\n")
        f.write(f'events seen by the wrapper (stamp, reason, channel): {rec.events}\n')
        f.write(f'blocks {len(bl)}, B_b {bl[0]["threshold"] if bl else math.nan:.3f}\n')
        _correlation(bl, f)


def _channels(rec: Recorder, names: list[str], out: Path) -> None:
    """Per channel: block noise (deg/s), the calibration's block count, the largest S / B_b."""
    res, idx, n = rec.calibration
    nb = res.shape[0] // n
    first = rec.blocks[0]
    with open(out / 'channels.txt', 'w') as f:
        f.write(f'calibration: {res.shape[0]} epochs, {nb} blocks\n')
        f.write('channel  sqrt(D_i) deg/s  calib block-mean rms deg/s  max S/B_b  at t\n')
        cal = np.sqrt(np.mean(
            res[: nb * n].reshape(nb, n, -1).mean(axis=1) ** 2, axis=0))
        same = [b for b in rec.blocks if np.array_equal(b['idx'], first['idx'])]
        llr = np.array([b['llr'] for b in same])
        for c, i in enumerate(first['idx']):
            j = int(np.argmax(llr[:, c]))
            f.write(f"{names[i]:9s} {math.degrees(first['sqrt_d'][c]):.4f} "
                    f'{math.degrees(cal[c]):.4f} {llr[j, c] / first["threshold"]:.3f} '
                    f"{same[j]['t']:.2f}\n")


def _correlation(bl: list[dict], f) -> None:
    """How the blocks' largest |z| follows the motion (rank correlations)."""
    if len(bl) < 3:
        return
    zmax = np.array([np.max(abs(b['z'])) for b in bl])
    w = np.array([b['w_mean'] for b in bl])
    mot = np.array([np.median(b['motion'] / b['sqrt_d']) for b in bl])

    def rank(x):
        return np.argsort(np.argsort(x)).astype(float)

    for name, x in (('mean |w|', w), ('median m_i / sqrt(D_i)', mot)):
        f.write(f'rank correlation of max |z| with {name}: '
                f'{np.corrcoef(rank(zmax), rank(x))[0, 1]:.3f}\n')
    still = w < 0.05
    for lab, sel in (('|w| < 0.05 rad/s', still), ('|w| >= 0.05 rad/s', ~still)):
        if sel.any():
            f.write(f'blocks {lab}: {int(sel.sum())}, max |z| median {np.median(zmax[sel]):.2f}'
                    f', 99th pct {np.percentile(zmax[sel], 99):.2f}, share with |z| > 3 '
                    f'{np.mean(zmax[sel] > 3):.3f}\n')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--rec', type=Path, default=DEFAULT_REC)
    ap.add_argument('--out', type=Path, default=Path('/tmp/block_motion'))
    ap.add_argument('--block-time', type=float, default=0.5)
    ap.add_argument('--set', nargs='*', default=[], help='name=value (JSON) parameters')
    a = ap.parse_args()
    rec = Recorder()
    rec.install()
    params = {'block_time': a.block_time, 'compiled': False, **_parse_set(a.set)}
    result = evaluate(a.rec, params)
    _write(rec, list(rec.monitor.names), a.out, result)
    print((a.out / 'summary.txt').read_text())


if __name__ == '__main__':
    main()
