"""Threshold design of the folded-parity CUSUM: ARL, Siegmund, eq. (7), design_threshold."""
import math

import numpy as np
import pytest
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.threshold import (
    arl, design_threshold, detection_delay_arl, kl_information, lorden_bound, MIN_ALPHA,
    siegmund_arl, threshold_eq7, threshold_for_arl, ThresholdDesignError,
)

SIGMA = 4.8481e-6
THREE_YEARS = 9.4608e7


def simulated_run_lengths(alpha, threshold, mu, runs, rng, max_steps=200_000):
    """Run lengths of the CUSUM max(0, S + alpha(|z| - alpha/2)) >= B, vectorized over runs."""
    s = np.zeros(runs)
    length = np.zeros(runs, dtype=np.int64)
    alive = np.ones(runs, dtype=bool)
    for k in range(1, max_steps + 1):
        idx = np.flatnonzero(alive)
        if idx.size == 0:
            break
        z = rng.standard_normal(idx.size) + mu
        s[idx] = np.maximum(0.0, s[idx] + alpha * (np.abs(z) - alpha / 2.0))
        hit = s[idx] >= threshold
        length[idx[hit]] = k
        alive[idx[hit]] = False
    assert not alive.any(), 'runs did not end'
    return length


@pytest.mark.parametrize(
    'alpha, target, mu',
    [(4.24, 300.0, 0.0), (2.5, 1000.0, 0.0), (4.24, None, 2.0)],
)
def test_arl_matches_simulation(alpha, target, mu):
    rng = np.random.default_rng(11)
    b = threshold_for_arl(alpha, target) if target else 10.0
    expected = arl(alpha, b, mu)
    lengths = simulated_run_lengths(alpha, b, mu, runs=4000, rng=rng)
    # Run lengths are near-geometric (std ~ mean) in control, narrower under a fault:
    # the mean of 4000 has a relative SE <= 1.6 %; 6 % is ~4 SE.
    se = lengths.std() / math.sqrt(lengths.size)
    assert abs(lengths.mean() - expected) < max(4 * se, 0.01 * expected), (
        lengths.mean(),
        expected,
    )
    assert abs(lengths.mean() / expected - 1) < 0.06


@pytest.mark.parametrize('alpha', [2.0, 4.24, 8.0])
@pytest.mark.parametrize('target', [1e2, 1e6, 1e11])
def test_arl_converged(alpha, target):
    b = threshold_for_arl(alpha, target)
    if b < 1e-6:  # alpha = 8: one sample beyond alpha/2 already gives ARL > 1e2
        assert arl(alpha, b) >= target
        return
    # threshold_for_arl inverts arl (its tolerance is 1e-5 on ln ARL)
    assert abs(arl(alpha, b) / target - 1) < 1e-4
    # Brook & Evans chain, Richardson-extrapolated: the default grid agrees with a
    # 4x finer one to 1 % over 1e2..1e11 (measured <= 1e-4)
    assert abs(arl(alpha, b) / arl(alpha, b, n_states=800) - 1) < 0.01


def test_siegmund_cross_check():
    for alpha, target in [
        (2.0, 1e3),
        (2.0, 1e10),
        (3.0, 1e6),
        (4.24, 1e3),
        (4.24, 1e10),
        (6.0, 1e6),
    ]:
        b = threshold_for_arl(alpha, target)
        ratio = siegmund_arl(alpha, b) / target
        # exact-tilt Siegmund: within an order of magnitude (measured 0.2..1)
        assert 0.1 < ratio < 10, (alpha, target, ratio)
    # the moment-matched Gaussian form is far off at the design alpha (docstring)
    b = threshold_for_arl(4.24, 1e8)
    assert siegmund_arl(4.24, b, method='moments') > 1e3 * 1e8


def test_min_alpha_refused():
    assert MIN_ALPHA == pytest.approx(1.5958, abs=1e-4)
    with pytest.raises(ThresholdDesignError, match='drifts upward'):
        threshold_for_arl(1.5, 1e4)
    with pytest.raises(ThresholdDesignError, match='alpha'):
        threshold_for_arl(MIN_ALPHA, 1e4)
    # ratio 2 on the dodecahedron: alpha = 2 sqrt(0.5) = 1.41
    with pytest.raises(ThresholdDesignError, match='design_fault_ratio'):
        design_threshold(2.0, Geometry.dodecahedron(), [SIGMA] * 6, 50.0, THREE_YEARS)
    # just above the limit a (long) threshold exists
    assert threshold_for_arl(1.7, 1e4) > 10.0
    # below the limit the statistic drifts up: the run length grows only ~ B (not e^B)
    assert arl(1.5, 40.0) < 1e3


def test_eq7_reading():
    # B = ln(a1^2 / (2 sigma^2) * T), T in samples: one e-fold of T adds 1 to B
    b1 = threshold_eq7(5.0, 1.0, THREE_YEARS, 50.0)
    b2 = threshold_eq7(5.0, 1.0, THREE_YEARS * math.e, 50.0)
    assert b2 - b1 == pytest.approx(1.0, abs=1e-12)
    assert b1 == pytest.approx(math.log(12.5 * THREE_YEARS * 50.0), rel=1e-12)
    # The paper's 10-sigma fault on the dodecahedron: a1 = 5 sigma, sigma_p = sigma/sqrt2.
    # It gives ~25.5, not the paper's 5.0813 (module docstring).
    b_paper = threshold_eq7(5.0 * SIGMA, SIGMA / math.sqrt(2), THREE_YEARS, 50.0)
    assert abs(b_paper - 5.0813) > 10.0
    with pytest.raises(ValueError, match='sigma'):
        threshold_eq7(1.0, 0.0, 1.0, 50.0)


def test_design_threshold_dodecahedron():
    g = Geometry.dodecahedron()
    d = design_threshold(6.0, g, [SIGMA] * 6, 50.0, THREE_YEARS)
    assert d.method == 'arl' and d.threshold == d.threshold_arl
    assert all(abs(a - 6.0 * math.sqrt(0.5)) < 1e-3 for a in d.alpha)
    assert 15.0 < d.threshold < 35.0
    # union bound: each sensor gets m x the system target; the shortest sensor ARL is
    # the target (tolerance of threshold_for_arl) and the m sensors together give one
    # false alarm per three years
    assert d.mtbf_sensor_s == 6 * THREE_YEARS
    assert d.arl_sensor_samples == pytest.approx(6 * THREE_YEARS * 50.0, rel=1e-3)
    assert d.false_alarms_per_hour_system == pytest.approx(3600.0 / THREE_YEARS, rel=1e-3)
    e = design_threshold(6.0, g, [SIGMA] * 6, 50.0, THREE_YEARS, method='eq7')
    assert e.threshold == e.threshold_eq7 and np.isfinite(e.arl_sensor_samples)
    with pytest.raises(ValueError, match='threshold_method'):
        design_threshold(6.0, g, [SIGMA] * 6, 50.0, THREE_YEARS, method='magic')


def test_short_targets_for_false_alarm_study():
    """The 1 min / 10 min targets of the system-level test are served (per-sensor ARL = m T)."""
    g = Geometry.dodecahedron()
    for t in (60.0, 600.0):
        d = design_threshold(6.0, g, [SIGMA] * 6, 50.0, t)
        assert d.arl_sensor_samples == pytest.approx(6 * t * 50.0, rel=1e-3)
        assert d.false_alarms_per_hour_system == pytest.approx(3600.0 / t, rel=1e-3)


def test_delay_and_lorden():
    assert kl_information(10.0 * SIGMA, SIGMA, 0.5) == pytest.approx(25.0)
    gamma = 1e9
    info = kl_information(6.0 * SIGMA, SIGMA, 0.5)
    assert lorden_bound(gamma, info) == pytest.approx(math.log(gamma) / 9.0)
    alpha = 6.0 * math.sqrt(0.5)
    b = threshold_for_arl(alpha, gamma)
    delay = detection_delay_arl(alpha, b, mu=alpha)  # the design fault itself
    # the CUSUM on |p| is near-optimal: within 1.5x of the bound, and not below it
    # by more than the finite-threshold overshoot effect (measured ratio 1.2)
    assert 0.9 * lorden_bound(gamma, info) < delay < 1.5 * lorden_bound(gamma, info)
