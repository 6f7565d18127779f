"""
One real recording through `realdata` at a given commit: the figures that tell two trees apart.

    python scripts/realdata_at.py SHA [REC] [--work DIR] [--unbounded] [--learning-off]
        [--compiled]

The commit is checked out with ``git archive SHA`` into DIR/tree-SHA (kept) and run with this
venv, PYTHONPATH = the checkout (as scripts/compare_figures.py does). REC defaults to
../shared/realdata/mimu4444/exp_1/data.bin. The run is `realdata REC --json` with
``compiled: False`` (the core Monitor: no numba compile per tree; ``--compiled`` for the
compiled one) and, with ``--unbounded``, ``evidence_time: 0`` and ``settle_time: 0`` where the
tree's parameter spec has them (the paper's unbounded SPRT; a tree without them has no other).

``--learning-off``: the gyro Monitor's learning KF after a calibration at rest never starts
(``Compensator(learn_unseen=False)``, the accelerometers' setting; no parameter owns it, so the
script sets the constructor's argument). A tree whose Compensator has no such argument is run
as it is.

Printed: one JSON line per recording (B, c_w / c_a, the largest statistic over B after
calibration and its channel, the isolations as (channel, s), the accelerometers' same; where
the tree has the learning KF after a calibration at rest, its KF steps and the monitoring epoch
at which it stopped).
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / 'shared'

#: with ``off`` true, every Compensator is built with learn_unseen=False (a tree without the
#: argument is left as it is)
LEARNING_OFF = """
import inspect
from redundant_imu_fdi.core import compensator
init = compensator.Compensator.__init__
if off and 'learn_unseen' in inspect.signature(init).parameters:
    def no_learning(self, *a, **k):
        k['learn_unseen'] = False
        init(self, *a, **k)
    compensator.Compensator.__init__ = no_learning
"""

#: run inside the checkout: argv = recording, parameters (JSON), learning off (0/1)
RUN = """
import json, sys
from redundant_imu_fdi.cli import realdata
rec, extra, off = sys.argv[1], json.loads(sys.argv[2]), sys.argv[3] == '1'
""" + LEARNING_OFF + """
# what the learning did (gyros): KF steps after calibration, and the epoch after calibration at
# which it stopped (its own count, Compensator._epoch); absent from a tree without it
seen = {'kf_steps': 0, 'stopped_at_epoch': None}
step = getattr(compensator.Compensator, '_learn_unseen', None)
if step is not None:
    def counted(self, *a, **k):
        n, was = self._learn_epochs, self.learning
        step(self, *a, **k)
        seen['kf_steps'] += self._learn_epochs - n
        if was and not self.learning:
            seen['stopped_at_epoch'] = self._epoch
    compensator.Compensator._learn_unseen = counted
r = realdata.evaluate(rec, extra)
r['learning'] = seen if step is not None else None
print(json.dumps(r))
"""


def _top(ratios: dict) -> list | None:
    """Return [channel, value] of the largest statistic over B."""
    return list(max(ratios.items(), key=lambda kv: kv[1])) if ratios else None


def summary(r: dict) -> dict:
    """Return the figures of one `realdata --json` entry that the comparison reads."""
    def isos(key):
        return [(d['channel'], round(d['t'], 1)) for d in r.get(key, [])]
    return {'B': r.get('threshold'), 'c': r.get('motion_coefficients'),
            'max': _top(r.get('max_stat_over_b', {})), 'iso': isos('isolations'),
            'other_events': len(r.get('other_events', [])),
            'accel_B': r.get('accel_threshold'), 'accel_c': r.get('accel_motion_coefficients'),
            'accel_max': _top(r.get('accel_max_stat_over_b', {})),
            'accel_iso': isos('accel_isolations'), 'learning': r.get('learning')}


def main(argv=None) -> int:
    """Check out the commit, run the recording, print its summary."""
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument('sha')
    ap.add_argument('rec', nargs='?',
                    default=str(SHARED / 'realdata' / 'mimu4444' / 'exp_1' / 'data.bin'))
    ap.add_argument('--work', type=Path, default=Path('/tmp/realdata_at'))
    ap.add_argument('--unbounded', action='store_true',
                    help='evidence_time 0, settle_time 0 where the tree has them')
    ap.add_argument('--learning-off', action='store_true',
                    help="the gyros' learning KF after a calibration at rest never starts")
    ap.add_argument('--compiled', action='store_true', help='the compiled Monitor')
    args = ap.parse_args(argv)
    sha = subprocess.run(['git', '-C', str(REPO), 'rev-parse', '--short=7', args.sha],
                         check=True, capture_output=True, text=True).stdout.strip()
    tree = args.work / f'tree-{sha}'
    if not (tree / 'redundant_imu_fdi').is_dir():
        tree.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(['git', '-C', str(REPO), 'archive', sha], check=True,
                                 capture_output=True).stdout
        subprocess.run(['tar', '-x', '-C', str(tree)], input=archive, check=True)
    spec = (tree / 'redundant_imu_fdi' / 'params_spec.py').read_text()
    extra = {'compiled': args.compiled}
    if args.unbounded:
        extra.update({k: 0 for k in ('evidence_time', 'settle_time') if f"'{k}'" in spec})
    env = dict(os.environ, PYTHONPATH=str(tree))
    rec = str(Path(args.rec).resolve())  # the run's working directory is the checkout
    out = subprocess.run([sys.executable, '-c', RUN, rec, json.dumps(extra),
                          '1' if args.learning_off else '0'], cwd=tree, env=env,
                         capture_output=True, text=True)
    if out.returncode:
        sys.stderr.write(out.stderr[-2000:])
        return out.returncode
    r = json.loads(out.stdout.strip().splitlines()[-1])
    print(json.dumps({'sha': sha, 'rec': rec, 'set': extra,
                      'learning_off': args.learning_off, **summary(r)}))
    return 0


if __name__ == '__main__':
    sys.exit(main())
