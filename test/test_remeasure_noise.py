"""
The noise measured again after a stored calibration (``remeasure_noise``; core/noise.py).

A calibration stored on a quieter flight than the one it is loaded on (a vehicle's vibration
changes from flight to flight) runs the test on a noise too low: healthy sensors are isolated.
Measured again over the first calibration_time s of monitoring, never below the stored noise,
the test loses none, and a bias after the load is still isolated: a bias is the parity's mean,
which the running mean of the estimate removes.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.monitor import Monitor
from redundant_imu_fdi.core.noise import RunningNoise, UPPER_Z
from redundant_imu_fdi.sim import Fault, simulate, SmoothRandom

DEG = math.pi / 180.0
SIGMA = 0.2 * DEG  # rad/s: the loaded flight's noise
K = 4.0  # the stored calibration's noise is K times lower
#: the paper's variance (no motion model): the motion-aware variance would absorb part of the
#: missing noise as model error, which is not what this test is about
CFG = FdiConfig.defaults().replace(calibration_time=10.0, motion_model=False)


@pytest.fixture(scope='module')
def stored() -> dict:
    """Return a calibration of 12 s of smooth motion at SIGMA / K, ideal sensors."""
    g = CFG.geometry()
    mon = Monitor(g, CFG.monitor_config())
    cal = simulate(g, 12.0, CFG.sample_rate, SmoothRandom(seed=1), noise_std=SIGMA / K,
                   errors=None, seed=1)
    for t, y in zip(cal.t, cal.measurements):
        mon.update(float(t), y)
    state = mon.calibration_state()
    assert state is not None
    return state


def _run(state: dict, remeasure: bool, duration: float, faults=(), seed: int = 2):
    """Load ``state``, run ``duration`` s at SIGMA; returns (monitor, events, sensitivities)."""
    g = CFG.geometry()
    mon = Monitor(g, CFG.monitor_config(remeasure_noise=remeasure))
    mon.load_calibration(state)
    sim = simulate(g, duration, CFG.sample_rate, SmoothRandom(seed=seed), noise_std=SIGMA,
                   errors=None, seed=seed, faults=list(faults))
    events, sens = [], []
    for t, y in zip(sim.t, sim.measurements):
        r = mon.update(float(t), y)
        events += [(r.stamp, e.sensor_name) for e in r.events]
        sens.append(mon.sensitivity)
    return mon, events, np.array(sens)


def test_a_stored_noise_four_times_low_loses_a_healthy_gyro_only_without_it(stored):
    """
    The stored noise SIGMA / 4: 30 s healthy, a gyro isolated without, none with the estimate.

    Measured (seed 2): without, gyro_2 at 12.46 s; with, the largest statistic 0.10 B and the
    final noise 0.232 deg/s (a calibration of the same data: 0.242).
    """
    _, before, _ = _run(stored, False, 30.0)
    assert before, 'the stored noise alone no longer loses a healthy gyro: the case is moot'
    mon, after, _ = _run(stored, True, 30.0)
    assert after == []
    assert not mon.noise_measuring
    assert np.all(mon.noise_std >= np.asarray(stored['noise_std']))
    assert mon.noise_std == pytest.approx(np.full(6, SIGMA), rel=0.25)


def test_the_sensitivity_never_starts_higher_than_on_the_stored_noise(stored):
    """In the window the test's variance only gains the excess: its scale never rises above."""
    n = int(CFG.calibration_time * CFG.sample_rate)
    *_, off = _run(stored, False, 10.0)
    *_, on = _run(stored, True, 10.0)
    # the window ends at epoch n - 1 (the set then configured anew: no scale until the next)
    assert np.all(on[:n - 1] <= off[:n - 1] + 1e-12)
    assert on[n // 2] < 0.5 * off[n // 2]  # the stored noise is 4 times low: the scale shows it


@pytest.mark.parametrize('onset', [5.0, 15.0])
def test_a_bias_after_the_load_is_isolated_within_a_second_and_a_half(stored, onset):
    """
    6 sigma on gyro_3 in the window (5 s) and after it (15 s): gyro_3 alone, within 1.5 s.

    Measured: 0.56 s and 0.74 s (the stored noise alone: 0.56 and 0.54 s, with the healthy
    losses above).
    """
    _, events, _ = _run(stored, True, onset + 4.0, [Fault(2, 'bias', onset, size=6.0)])
    assert events and events[0][1] == 'gyro_3', events
    assert onset < events[0][0] <= onset + 1.5
    assert [e for e in events if e[1] != 'gyro_3'] == []


def test_running_noise_ignores_a_bias_and_bounds_few_samples_from_above():
    """
    A constant on one component leaves the estimate; a step moves it by about L / n.

    And the bound: before the window's end, the estimate from the same samples is raised by
    UPPER_Z standard errors; at its end it is the estimate itself. Never below the stored.
    """
    rng = np.random.default_rng(0)
    v = FdiConfig.defaults().geometry().projector
    white = rng.normal(0.0, 1.0, (1000, 6)) @ v.T
    w = rng.normal(0.0, 1.0, (1000, 3))
    stored = np.full(6, 0.1)

    def final(ps):
        est = RunningNoise(stored, v, np.zeros(6), 50.0, ps.shape[0])
        for p, r in zip(ps, w):
            est.add(p, r)
        assert est.done
        return est.noise

    clean = final(white)
    assert clean == pytest.approx(np.ones(6), rel=0.15)
    shifted = white + v @ np.r_[0.0, 0.0, 8.0, 0.0, 0.0, 0.0]
    assert final(shifted) == pytest.approx(clean, rel=1e-12)
    step = white.copy()
    step[500:] += v @ np.r_[0.0, 0.0, 8.0, 0.0, 0.0, 0.0]
    assert np.max(final(step) / clean) < 1.05
    est = RunningNoise(stored, v, np.zeros(6), 50.0, 1000)
    for p, r in zip(white[:300], w[:300]):
        est.add(p, r)
    n = int(np.sum(est._motion[:est.n] <= np.median(est._motion[:est.n])))
    assert np.min(est.noise / clean) > 1.0 + 0.5 * UPPER_Z * 1.166 / math.sqrt(n)
    assert np.all(RunningNoise(np.full(6, 5.0), v, np.zeros(6), 50.0, 10).noise == 5.0)
