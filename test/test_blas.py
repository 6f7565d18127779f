"""
Every threshold design on one BLAS thread (redundant_imu_fdi/blas.py), wherever it runs.

The chain's LAPACK solve gives other last bits of B on two BLAS threads than on one. A process
that started on two (OPENBLAS_NUM_THREADS=2: what a 2-core machine gets by default) must still
design the B of a process that started on one (a Dask worker, make test), both in the process
(blas.pin_designs, as FdiSession and the Monte Carlo pin it) and in the design worker process the
node sends its designs to (core/designer.py starts it on one thread). Processes of their own,
because threads raised or lowered later in a process do not give the bits of a process started
on that many.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytest.importorskip('threadpoolctl', reason='threadpoolctl (requirements.lock) pins the BLAS '
                    'threads of a process; without it designs run on the threads BLAS starts')

#: one root of the chain that moves with the threads (1.7448809558058467 on one thread,
#: ...8587 on two with this lock's OpenBLAS), cheap: 0.2 s of CPU
ALPHA, TARGET = 6.0, 1000.0

PROBE = """
import json, sys
import numpy as np
from redundant_imu_fdi import blas
from redundant_imu_fdi.core import threshold as th
from redundant_imu_fdi.core.designer import design_key, ThresholdDesigner
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.methods import DetectorParams

alpha, target, pin = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3] == 'pin'
out = {'threads': blas.threads_text()}
if pin:
    blas.pin_designs()
out['root'] = th.threshold_for_arl(alpha, target)
if pin:
    # a node's design, by the background designer's worker process (m = 4: two roots, of a
    # short target, mtbf 2 s at 50 Hz), and the same design in this process
    g = Geometry(axes=np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0.6, 0.48, 0.64]]))
    params = DetectorParams(false_alarm_mtbf=2.0, sample_rate=50.0)
    noise = np.full(4, 1e-3)
    th.KNOWN_ROOTS.clear()
    designer = ThresholdDesigner(background=True, idle_worker=False)
    designer.prepare(params, g, noise)
    assert designer.wait(120.0)
    out['worker'] = designer.ready(design_key(params, g, noise))
    designer.close()
    th.KNOWN_ROOTS.clear()
    th._cached_threshold.cache_clear()
    out['in_process'] = th.design_b(6.0, g, noise, 50.0, 2.0)
print(json.dumps(out))
"""


def _probe(threads: int, pin: bool) -> dict:
    """Run PROBE in a process started with BLAS on ``threads``; its results (floats exact)."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS=str(threads), OMP_NUM_THREADS=str(threads),
               MKL_NUM_THREADS=str(threads), REDUNDANT_IMU_FDI_NO_THRESHOLD_CACHE='1')
    out = subprocess.run([sys.executable, '-c', PROBE, repr(ALPHA), repr(TARGET),
                          'pin' if pin else 'free'],
                         env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_design_gives_the_same_b_bits_on_two_blas_threads_as_on_one():
    one, two = _probe(1, pin=True), _probe(2, pin=True)
    assert (one['threads'], two['threads']) == ('blas threads 1', 'blas threads 2')
    # in the process (pinned), in the design worker, and the whole design: the same bits
    assert two['root'] == one['root']
    assert two['worker'] == one['worker'] == one['in_process'] == two['in_process']
    # the probe can fail: unpinned, two threads move this root's last bits
    free = _probe(2, pin=False)
    assert free['threads'] == 'blas threads 2'
    assert free['root'] != one['root'] and free['root'] == pytest.approx(one['root'], rel=1e-9)
