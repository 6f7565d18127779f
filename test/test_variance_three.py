"""
The motion variance with three co-aligned IMUs (core/variance.py, MIN_REST_DEVICES).

Removing the most deviating IMU leaves one pair, which cannot see the third IMU's own
motion-driven error; with fewer than three devices left the unit removed is a channel. These
tests drive MotionVariance directly with a synthetic parity (V of the set times the sensors'
errors), seeded.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.variance import MotionVariance

DEG = math.pi / 180.0
DT = 1.0 / 120.0
NOISE = 1e-4  # rad/s: far below the model error, so the noise term does not decide
RATE = np.array([1.0, 0.0, 0.0])  # rad/s: budget (0.1 rad/s)^2, above every error here


def _variance(n_imus: int) -> tuple[MotionVariance, np.ndarray]:
    g = Geometry.from_axes(np.tile(np.eye(3), (n_imus, 1)))
    mv = MotionVariance(DT)
    mv.configure(g, np.full(3 * n_imus, NOISE), np.repeat(np.arange(n_imus), 3))
    return mv, g.projector


def _excess(mv: MotionVariance, v: np.ndarray, errors: np.ndarray) -> np.ndarray:
    """Return each epoch's one-epoch unbiased estimate (last_excess), a row of errors each."""
    out = []
    for e in errors:
        mv.update(v @ e, RATE, DT, fault_free=False, learn=False)
        out.append(mv.last_excess)
    return np.array(out)


def test_three_imus_see_the_third_imus_own_error():
    """
    Only imu_3 has model error (2 deg/s per axis): the estimate carries it, the pair did not.

    Its parity energy is 2/3 |e_3|^2; removing its largest channel leaves 2/3 of the two
    smaller e_a^2 (mean about 0.9 sigma^2 for three chi2(1)), over dof 5: about 0.12 sigma^2.
    The pair (imu_1, imu_2) that removing the whole of imu_3 left gives noise only: ~0 here.
    0.05 sigma^2 is below the expectation by more than 10 standard errors of the mean of
    4000 epochs.
    """
    rng = np.random.default_rng(3)
    sigma = 2.0 * DEG
    e = NOISE * rng.standard_normal((4000, 9))
    e[:, 6:] += sigma * rng.standard_normal((4000, 3))
    mv, v = _variance(3)
    assert np.mean(_excess(mv, v, e)) > 0.05 * sigma**2


def test_three_imus_a_channel_fault_does_not_raise_the_estimate():
    """
    A bias on imu2_gy (the largest normalised component) leaves the estimate as it was.

    The removed unit is that channel, so the estimate is the same for 0.5 and 5 rad/s, to
    rounding, with model error on every sensor.
    """
    rng = np.random.default_rng(4)
    e = 1.0 * DEG * rng.standard_normal((500, 9))
    runs = []
    for b in (0.5, 5.0):
        f = e.copy()
        f[:, 4] += b
        mv, v = _variance(3)
        runs.append(_excess(mv, v, f))
    np.testing.assert_allclose(runs[0], runs[1], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize('n_imus, units', [(2, 2), (3, 9), (4, 4)])
def test_units_are_channels_only_where_a_device_leaves_a_pair(n_imus, units):
    """Two IMUs (dof_D = 0) and four keep device units; three get one unit per channel."""
    mv, _ = _variance(n_imus)
    assert mv.device_dims()[0] == units


def test_three_imus_learn_only_in_calibration():
    """After calibration a channel-unit set does not learn (not robust to a device's fault)."""
    rng = np.random.default_rng(5)
    mv, v = _variance(3)
    for e in 1.0 * DEG * rng.standard_normal((200, 9)):
        mv.update(v @ e, RATE * (1 + rng.random()), DT, fault_free=False, learn=True)
    assert mv.state()['sfy'] == [0.0, 0.0]
    for e in 1.0 * DEG * rng.standard_normal((200, 9)):
        mv.update(v @ e, RATE * (1 + rng.random()), DT, fault_free=True, learn=True)
    assert mv.state()['sfy'][0] > 0.0
