"""The five detectors behind make_detector, on synthetic white-noise parity p = V (f + nu)."""
import math

import numpy as np
import pytest
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.methods import DetectorParams, make_detector, METHODS

SIGMA = 4.8481e-6  # 1 deg/h in rad/s, the node's default noise
DODECA = Geometry.dodecahedron()
ONSET, EPOCHS = 300, 600
# PX4's defaults (7 deg/s) are for MEMS gyros; scaled to this noise so that the rule
# itself is exercised: a 10 sigma bias puts 5 sigma on its own |p_k| and at most
# 2.24 sigma on the others (|V_ik| = 0.224), no fault about 0.56 sigma. A rate
# threshold of 3.5 sigma sits between; the accumulator needs ~1.5 sigma * 1 s.
PX4_SCALED = {'px4_rate_threshold': 3.5 * SIGMA, 'px4_angle_threshold': 1.5 * SIGMA}


def params(method, **kw):
    if method == 'px4':
        kw = {**PX4_SCALED, **kw}
    return DetectorParams(method=method, **kw)


def bias_parity(geometry, faulty, size, seed, epochs=EPOCHS, onset=ONSET):
    """Return (epochs, runs, m) parity: run r has a ``size`` sigma bias on faulty[r] from onset."""
    rng = np.random.default_rng(seed)
    runs = len(faulty)
    f = np.zeros((epochs, runs, geometry.m))
    f[onset:, np.arange(runs), faulty] = size * SIGMA
    return (f + SIGMA * rng.standard_normal(f.shape)) @ geometry.projector


def run(det, parity):
    """Return the first alarm epoch (-1 if none), its index and onset per run, batched path."""
    runs = parity.shape[1]
    st = det.init_state((runs,))
    first = np.full(runs, -1)
    index = np.full(runs, -2)
    onset = np.full(runs, -2)
    for k in range(parity.shape[0]):
        det.step(st, parity[k], k)
        alarm, idx = det.alarm(st)
        new = alarm & (first < 0)
        if new.any():
            first[new] = k
            index[new] = idx[new]
            on = det.onset(st)
            onset[new] = on[new, np.maximum(idx[new], 0)]
    return first, index, onset


@pytest.mark.parametrize('method', METHODS)
def test_isolates_a_10_sigma_bias_on_every_sensor(method):
    det = make_detector(params(method), DODECA, SIGMA)
    assert det.isolating
    faulty = np.arange(6)  # run r: fault on sensor r
    first, index, onset = run(det, bias_parity(DODECA, faulty, 10.0, seed=11))
    # No alarm before the onset: with the designed 3-year system MTBF the chance of a
    # false alarm in 6 x 300 epochs is ~1e-6 (for px4-scaled, no-fault |p| is 0.56 sigma
    # against a 3.5 sigma rate threshold: the accumulator cannot grow).
    assert np.all(first >= ONSET), first
    # Isolated after the onset, the right sensor, within 2 s (100 epochs). A 10 sigma bias
    # gives every method a margin: SPRT/Nikiforov cross in 1-2 epochs (Lorden delay
    # ln(gamma)/I ~ 22/25), GLT needs 3 detecting epochs at ~50 % each, px4 ~1 s.
    assert np.all(first < ONSET + 100), first
    np.testing.assert_array_equal(index, faulty)
    # The onset estimate: the statistic was last 0 at most 10 epochs before the fault
    # (under no fault each statistic returns to 0 within a few epochs) and not after
    # the alarm.
    assert np.all(onset >= ONSET - 10) and np.all(onset <= first), (onset, first)


@pytest.mark.parametrize('method', METHODS)
def test_four_sensors_detect_but_do_not_isolate(method):
    g4 = DODECA.subset([0, 1, 2, 3])
    kw = (
        {'px4_rate_threshold': 1.8 * SIGMA, 'px4_angle_threshold': 1.0 * SIGMA}
        if method == 'px4'
        else {}
    )
    det = make_detector(params(method, **kw), g4, SIGMA)
    assert not det.isolating
    # Sensor 0 has V_00 = 0.36: a 10 sigma bias is 6 sigma on the single parity scalar
    # (px4: 3.6 sigma on |p_0| against 1.8; no fault |p_i| <= 0.48 sigma on average).
    faulty = np.zeros(4, dtype=int)
    first, index, _ = run(det, bias_parity(g4, faulty, 10.0, seed=12))
    assert np.all(first >= ONSET), first  # see the 6-sensor test
    assert np.all(first > 0), first  # detected (in every run)
    np.testing.assert_array_equal(index, -1)  # not isolable


@pytest.mark.parametrize('method', METHODS)
def test_batch_and_single_paths_agree(method):
    det = make_detector(params(method), DODECA, SIGMA)
    parity = bias_parity(DODECA, [1, 4, 2], 4.0, seed=13, epochs=200, onset=100)
    batch = det.init_state((3,))
    singles = [det.init_state() for _ in range(3)]
    for k in range(parity.shape[0]):
        out = det.step(batch, parity[k], k)
        a_b, i_b = det.alarm(batch)
        for r in range(3):
            out_s = det.step(singles[r], parity[k, r], k)
            # Matrix products on (m,) and (3, m) may round differently in the last bit.
            np.testing.assert_allclose(out_s, out[r], rtol=1e-12, atol=0)
            np.testing.assert_allclose(det.statistic(singles[r]), det.statistic(batch)[r],
                                       rtol=1e-9, atol=1e-12)
            a_s, i_s = det.alarm(singles[r])
            assert a_s == a_b[r] and i_s == i_b[r]
            np.testing.assert_array_equal(det.onset(singles[r]), det.onset(batch)[r])
            if a_s:
                det.clear(singles[r], np.asarray(True))
        det.clear(batch, a_b)
        assert np.all(det.statistic(batch)[a_b] == 0)


def test_px4_defaults_miss_navigation_grade_faults():
    # The honest baseline: with PX4's 7 deg/s and 1 deg/h gyros, a 10 sigma bias
    # (1.4e-5 deg/s of parity) never brings the accumulator off 0.
    det = make_detector(DetectorParams(method='px4'), DODECA, SIGMA)
    assert det.rate_threshold == pytest.approx(math.radians(7.0))
    first, _, _ = run(det, bias_parity(DODECA, [2], 10.0, seed=14))
    assert first[0] == -1
    # ... while a gross fault of 30 deg/s is isolated: its own residual is V_kk F = 15
    # deg/s, 8 deg/s over the rate threshold, so 15 deg are accumulated in ~2 s.
    first, index, _ = run(det, bias_parity(DODECA, [2], math.radians(30.0) / SIGMA, seed=15))
    assert first[0] > ONSET and index[0] == 2


def test_glt_threshold_from_the_system_target():
    det = make_detector(DetectorParams(method='glt'), DODECA, SIGMA)
    from scipy.stats import chi2

    gamma = 9.4608e7 * 50.0
    assert chi2.sf(det.detection_threshold, 3) == pytest.approx(1.0 / gamma, rel=1e-6)
    assert det.threshold == 3.0


def test_sprt_methods_use_the_designed_or_given_threshold():
    from redundant_imu_fdi.core.threshold import design_threshold

    b = design_threshold(6.0, DODECA, np.full(6, SIGMA), 50.0, 9.4608e7).threshold
    adv = make_detector('advanced', DODECA, SIGMA)
    mod = make_detector('modified', DODECA, SIGMA)
    assert adv.threshold == pytest.approx(b) and mod.threshold == pytest.approx(b)
    assert adv.controlled and not mod.controlled
    assert make_detector(DetectorParams(threshold=5.0813), DODECA, SIGMA).threshold == 5.0813


def test_unknown_method_rejected():
    with pytest.raises(ValueError, match="^method: unknown 'cusum'"):
        DetectorParams(method='cusum')
    with pytest.raises(ValueError, match='^method'):
        make_detector('cusum', DODECA, SIGMA)


@pytest.mark.parametrize(
    'field, value',
    [('design_fault_ratio', 0.0), ('threshold', -1.0), ('sample_rate', math.inf),
     ('glt_persistence', 0), ('false_alarm_mtbf', -3.0)],
)
def test_invalid_params_name_the_field(field, value):
    with pytest.raises(ValueError, match=f'^{field}'):
        DetectorParams(**{field: value})
