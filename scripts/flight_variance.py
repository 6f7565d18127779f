"""
What holds the test's sensitivity down on a shared flight: the terms of its variance, per epoch.

Runs one flight of ../shared/realdata/ansfl_quad in the core Monitor (``compiled: False``) with
the study's parameters (cli/results_flight USER + no_accel, gyros), wrapping
Compensator.scale and Monitor._compensate to record, per monitoring epoch past the 2 s ramp:
sigma_p^2, the motion term V_ii s^2, the KF's model term v^T W_i v, the extra (skew) term, the
modified parity p_s; then prints the sensitivity sigma_p / sqrt(var), each term's share of the
variance beyond sigma_p^2, the scaled parity p_s / sqrt(var) (the test assumes rms 1), the
parity's measured variance per axis against sigma_p^2, the motion model's envelope against its
unbiased one-epoch estimate, and W's largest eigenvalue at the start and the end.

    python scripts/flight_variance.py Horizontal/path_16 [--set motion_average_time=0.5]
        [--inject imu3_gx:bias:12:0.1745]
"""
from __future__ import annotations

import argparse
import math

import numpy as np
from redundant_imu_fdi.cli.realdata import evaluate, parse_set
from redundant_imu_fdi.cli.results_flight import DEFAULT_SOURCE, no_accel, USER
from redundant_imu_fdi.core import compensator, monitor

DEG = 180.0 / math.pi
SETTLE = 240  # epochs: the 2 s ramp at 120 Hz


def record(name: str, extra: dict, inject: list[str]) -> dict[str, np.ndarray]:
    """Run the flight with the wrappers on; per monitoring epoch the recorded terms."""
    rows, cur = [], {}
    scale0, comp0, sprt0 = (compensator.Compensator.scale, monitor.Monitor._compensate,
                            monitor.Monitor._sprt_step)

    def scale(self, w, s2, skew=None):
        s = scale0(self, w, s2, skew)
        v4 = np.r_[w, 1.0]
        cur.update(sp2=self._sp2.copy(), mot=self._vii * s2,
                   wq=np.maximum(np.einsum('a,iab,b->i', v4, self.W, v4), 0.0),
                   ex=self._v2 @ skew if skew is not None else np.zeros_like(s),
                   top=float(np.linalg.eigvalsh(self.W[:, :3, :3])[:, -1].max()))
        return s

    def compensate(self, *a):
        out = comp0(self, *a)
        cur.update(ps=np.array(out[0]), s2=out[2], lx=self._motion.last_excess)
        return out

    def sprt(self, ps_test, k):
        rows.append(dict(cur))
        return sprt0(self, ps_test, k)

    compensator.Compensator.scale, monitor.Monitor._compensate = scale, compensate
    monitor.Monitor._sprt_step = sprt
    try:
        params = {**USER, **no_accel(), 'compiled': False, **extra}
        evaluate(DEFAULT_SOURCE / name / 'IMU_1.csv', params, inject, fmt='ansfl_quad')
    finally:
        compensator.Compensator.scale, monitor.Monitor._compensate = scale0, comp0
        monitor.Monitor._sprt_step = sprt0
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def report(d: dict[str, np.ndarray]) -> None:
    """Print the figures of the module docstring."""
    top = d['top']
    d = {k: v[SETTLE:] for k, v in d.items()}
    sp2, ps = d['sp2'], d['ps']
    var = sp2 + d['mot'] + d['wq'] + d['ex']
    pct = [10, 50, 90]
    print('epochs', len(ps), '| sensitivity p10/50/90',
          np.percentile(np.sqrt(sp2 / var), pct).round(2))
    for key, what in (('mot', 'motion V_ii s^2'), ('wq', 'model v^T W v'), ('ex', 'skew')):
        print(f'{what}: / sigma_p^2 p10/50/90', np.percentile(d[key] / sp2, pct).round(3),
              '| share of the variance beyond sigma_p^2',
              round(float(d[key].sum() / (var - sp2).sum()), 3))
    z = ps / np.sqrt(var)
    print('scaled parity rms', round(float(np.sqrt(np.mean(z**2))), 2), 'per channel',
          np.sqrt(np.mean(z**2, axis=0)).round(2))
    print('E[p_s^2] / sigma_p^2 per channel', (np.mean(ps**2, axis=0) / sp2.mean(0)).round(2))
    for a, axis in enumerate('xyz'):
        ex = float(np.mean((ps[:, a::3] ** 2 - sp2[:, a::3]) / 0.75))
        print(f'  {axis}: measured excess per sensor {DEG * math.sqrt(max(ex, 0.0)):.2f} deg/s')
    print(f"s(t) used: mean {DEG * math.sqrt(d['s2'].mean()):.2f} deg/s rms; (envelope only) "
          f"unbiased one-epoch estimate's mean {DEG * math.sqrt(max(d['lx'].mean(), 0.0)):.2f}")
    print(f'W: largest eigenvalue of W_i[:3, :3] at calibration end {top[0]:.2e}, at the end '
          f'{top[-1]:.2e}')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('flight')
    ap.add_argument('--set', action='append', default=[])
    ap.add_argument('--inject', action='append', default=[])
    args = ap.parse_args(argv)
    report(record(args.flight, parse_set(args.set), args.inject))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
