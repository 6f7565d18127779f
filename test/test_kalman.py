"""Two-stage vs augmented Kalman filter on the model (12)-(19); reconfiguration; eq. (20)."""
import copy

import numpy as np
import pytest

from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.kalman import AugmentedKalmanFilter, KalmanConfig, TwoStageKalmanFilter
from redundant_imu_fdi.sim import Fault, simulate

SIGMA = 4.8481e-6  # rad/s, 1 deg/h per sample
RATE = 50.0
DT = 1.0 / RATE


@pytest.fixture(scope='module')
def geometry():
    return Geometry.dodecahedron()


@pytest.fixture(scope='module')
def run(geometry):
    """180 s of Table 2 with Table 1 errors, no fault."""
    return simulate(geometry, 180.0, RATE, noise_std=SIGMA, errors='table1', seed=3)


def parity_and_rate(geometry, measurements):
    return measurements @ geometry.projector.T, geometry.fused(measurements)


def run_filter(f, parity, rate):
    for p, w in zip(parity, rate):
        f.step(p, w)
    return f


def _run_pair(geometry, run, bias_walk: float, duration: float):
    """
    Run the two-stage and the augmented filter side by side over the first ``duration`` s.

    Return both and their largest gaps (_compare's four, the innovation's in sigma), taken every
    250 steps and at the last.
    """
    cfg = KalmanConfig(bias_walk=bias_walk)
    p, w = parity_and_rate(geometry, run.measurements[: int(duration * RATE)])
    ts = TwoStageKalmanFilter(geometry, np.full(6, SIGMA), DT, cfg)
    aug = AugmentedKalmanFilter(geometry, np.full(6, SIGMA), DT, cfg)
    worst, innov_gap = np.zeros(4), 0.0
    for k in range(len(p)):
        ts.step(p[k], w[k])
        aug.step(p[k], w[k])
        if k % 250 == 0 or k == len(p) - 1:
            worst = np.maximum(worst, _compare(ts, aug))
            innov_gap = max(innov_gap, np.max(np.abs(ts.innovation - aug.innovation)) / SIGMA)
    return ts, aug, worst, innov_gap


@pytest.fixture(scope='module')
def default_pair(geometry, run):
    """
    Both filters of the default model (constant bias) over the whole run, run once.

    test_two_stage_equals_augmented compares them along the way; converged (the two-stage one)
    and test_transfer_after_isolation (the augmented one) read where they ended.
    """
    assert KalmanConfig() == KalmanConfig(bias_walk=0.0)  # the default model is this one
    return _run_pair(geometry, run, 0.0, 180.0)


@pytest.fixture(scope='module')
def converged(geometry, run, default_pair):
    p, w = parity_and_rate(geometry, run.measurements)
    return default_pair[0], p, w


def _compare(f1, f2):
    """Differences in units of the reference's own std (scale-free over 1e-3..1e-12)."""
    z1, z2 = np.r_[f1.x, f1.b], np.r_[f2.x, f2.b]
    p1, p2 = f1.P, f2.P
    d = np.sqrt(np.diag(p2))
    return (
        np.max(np.abs(z1 - z2) / d),
        np.max(np.abs(p1 - p2) / np.outer(d, d)),
        np.linalg.norm(z1 - z2) / np.linalg.norm(z2),
        np.linalg.norm(p1 - p2) / np.linalg.norm(p2),
    )


@pytest.mark.parametrize('bias_walk, duration', [(0.0, 180.0), (1e-7, 40.0)])
def test_two_stage_equals_augmented(geometry, run, default_pair, bias_walk, duration):
    ts, aug, worst, innov_gap = (default_pair if (bias_walk, duration) == (0.0, 180.0)
                                 else _run_pair(geometry, run, bias_walk, duration))
    # Algebraically equal filters: the measured gap is rounding (<= 3e-10 over 9000 steps with the
    # near-constant default model), so 1e-9 is the tolerance with margin, on estimates (per
    # std and overall), and on covariances (per correlation entry and in Frobenius norm).
    assert worst.max() < 1e-9, worst
    # The innovation is y minus a prediction of up to ~100 sigma: rounding of the
    # prediction at 1e-10 relative is 1e-8 sigma.
    assert innov_gap < 1e-8, innov_gap
    s_ref = aug.innovation_cov
    np.testing.assert_allclose(ts.innovation_cov, s_ref, rtol=0, atol=1e-9 * np.abs(s_ref).max())


def test_filter_learns_misalignment_and_bias(geometry, run, converged):
    f, p, w = converged
    v = geometry.projector
    sigma_p = SIGMA * np.sqrt(np.diag(v))
    last = slice(int(130 * RATE), None)  # 30 deg/s segment, 2500 samples
    modified = p[last] - w[last] @ f.X.T - f.b
    # Noise-level parity after compensation: the sample std of 2500 white samples has a
    # relative SE of 1.4 %, the estimation error of X and b adds < 1 %: 10 % is > 5 SE.
    np.testing.assert_allclose(modified.std(axis=0) / sigma_p, 1.0, atol=0.10)
    # The mean is the residual bias error, O(sigma_p / sqrt(N)); 0.2 sigma_p is ~10 SE.
    assert np.all(np.abs(modified.mean(axis=0)) < 0.2 * sigma_p)
    # Raw parity: 30 deg/s x 5e-4 rad of misalignment is ~50 sigma_p (seeded draw).
    raw_rms = np.sqrt(np.mean(p[last] ** 2, axis=0)) / sigma_p
    assert raw_rms.min() > 3.0 and raw_rms.max() > 10.0, raw_rms
    # Against the truth: with one rotation axis only X n is observable, so compare the
    # compensation at the final rate (its error std is sigma_p / sqrt(N) scale).
    x_true = v @ run.errors.h_star(geometry)
    comp_err = f.compensation(w[-1]) - x_true @ w[-1]
    assert np.all(np.abs(comp_err) < 0.5 * sigma_p), comp_err / sigma_p
    # Isotropic priors keep the estimates in range(V) (module docstring).
    null = np.eye(6) - v
    assert np.abs(null @ f.X).max() < 1e-9 * np.abs(f.X).max()
    assert np.abs(null @ f.b).max() < 1e-9 * np.abs(f.b).max()


def test_transfer_after_isolation(geometry, run, converged, default_pair):
    f6, p6, w6 = converged
    keep = [0, 1, 3, 4, 5]
    g5 = geometry.subset(keep)
    v5 = g5.projector
    t5 = f6.transfer(keep, g5)
    # Exact: x' = V' X[keep], b' = V' b[keep] ...
    np.testing.assert_allclose(t5.X, v5 @ f6.X[keep], rtol=0, atol=1e-15)
    np.testing.assert_allclose(t5.b, v5 @ f6.b[keep], rtol=0, atol=1e-18)
    # ... because V' H'_n = 0 makes V' (V H*)[keep] = V' H*[keep] (the claim, on the truth).
    h_star = run.errors.h_star(geometry)
    np.testing.assert_allclose(
        v5 @ (geometry.projector @ h_star)[keep], v5 @ h_star[keep], atol=1e-15
    )
    # The augmented filter (run beside f6 on the same data) transfers to the same state (same
    # linear map).
    ta5 = default_pair[1].transfer(keep, g5)
    assert max(_compare(t5, ta5)) < 1e-8
    # A 5-sensor filter recomputed from the same data: its parity V' m[keep] = V'S p6
    # is a function of p6, so both are consistent estimates of the same quantity and
    # the 6-sensor one is at least as informed. Compensations agree to a fraction of
    # the noise (the estimation errors are ~0.05 sigma_p).
    m5 = run.measurements[:, keep]
    p5, w5 = parity_and_rate(g5, m5)
    r5 = run_filter(TwoStageKalmanFilter(g5, np.full(5, SIGMA), DT), p5, w5)
    sigma_p5 = g5.parity_std(np.full(5, SIGMA))
    diff = (t5.compensation(w5[-1]) + t5.b) - (r5.compensation(w5[-1]) + r5.b)
    assert np.all(np.abs(diff) < 0.3 * sigma_p5), diff / sigma_p5
    # The transferred filter goes on working on the 5-sensor data (noise-level parity;
    # 1000 samples, SE of the std 2.2 %, tolerance 12 %).
    tail = slice(-1000, None)
    run_filter(t5, p5[tail], w5[tail])
    modified = p5[tail] - w5[tail] @ t5.X.T - t5.b
    np.testing.assert_allclose(modified.std(axis=0) / sigma_p5, 1.0, atol=0.12)


def test_transfer_validates(converged, geometry):
    f = converged[0]
    with pytest.raises(ValueError, match='keep'):
        f.transfer([0, 0, 1, 2, 3], geometry.subset([0, 1, 2, 3, 4]))
    with pytest.raises(ValueError, match='new_geometry'):
        f.transfer([0, 1, 3, 4, 5], geometry.subset([0, 1, 2, 3, 4]))


def test_bias_fault_absorbed_by_running_filter(geometry):
    """Why (21) needs the frozen bias: a running KF turns a bias fault into b (eq. 20)."""
    fault = 10.0 * SIGMA
    sim = simulate(geometry, 180.0, RATE, noise_std=SIGMA, errors='table1', seed=5,
                   faults=(Fault(sensor=2, kind='bias', onset=100.0, size=fault / SIGMA),))
    p, w = parity_and_rate(geometry, sim.measurements)
    onset = int(100.0 * RATE)
    f = run_filter(TwoStageKalmanFilter(geometry, np.full(6, SIGMA), DT), p[:onset], w[:onset])
    x_frozen, b_frozen = f.X.copy(), f.b
    compensated = np.empty((len(p) - onset, 6))
    for j, k in enumerate(range(onset, len(p))):
        f.step(p[k], w[k])
        compensated[j] = p[k] - f.compensation(w[k]) - f.b
    modified = p[onset:] - w[onset:] @ x_frozen.T - b_frozen
    a1 = fault * geometry.projector[2, 2]  # the fault's mean in parity component 2
    first, end = slice(0, 50), slice(-500, None)  # 1 s after onset, last 10 s
    # Right after the onset (20) shows the fault (mean of 50 samples, SE 0.14 sigma_p
    # = 0.02 a1, so 0.8 a1 is a 10-SE margin)...
    assert compensated[first, 2].mean() > 0.8 * a1
    # ... but the running filter explains it away: b takes it up slowly (a running mean
    # at rest, 80-130 s), and once the body turns at a constant 30 deg/s (130 s) X w
    # and b are not separable and the filter moves the offset into X. 50 s later (20)
    # is back at noise level: |mean| < 0.2 a1 (SE over 500 samples 0.014 a1).
    assert abs(compensated[end, 2].mean()) < 0.2 * a1
    assert f.b[2] - b_frozen[2] > 0.1 * a1
    # The modified parity (21), with what the filter learned before the onset frozen,
    # keeps the full fault (SE 0.014 a1; 10 % tolerance).
    assert abs(modified[end, 2].mean() / a1 - 1.0) < 0.10


def test_validation(geometry):
    with pytest.raises(ValueError, match='noise_std'):
        TwoStageKalmanFilter(geometry, np.r_[np.full(5, SIGMA), 0.0], DT)
    with pytest.raises(ValueError, match='dt'):
        AugmentedKalmanFilter(geometry, np.full(6, SIGMA), 0.0)
    with pytest.raises(ValueError, match='tau'):
        KalmanConfig(tau=-1.0)


def _stepped_pairs(geometry, run, steps: int,
                   config: KalmanConfig = KalmanConfig(robust=True)):
    """Two-stage and augmented filters stepped identically over the first ``steps`` samples."""
    p, w = parity_and_rate(geometry, run.measurements[:steps])
    ts = TwoStageKalmanFilter(geometry, np.full(6, SIGMA), DT, config)
    aug = AugmentedKalmanFilter(geometry, np.full(6, SIGMA), DT, config)
    for k in range(steps):
        ts.step(p[k], w[k])
        aug.step(p[k], w[k])
    return ts, aug, p[steps - 1], w[steps - 1]


def test_robust_update_weighs_an_outlier_at_the_gate(geometry, run):
    """
    robust: below the gate the update is the plain one; an outlier's gain shrinks by 1 / k.

    k = chi2 / gate (core/kalman.py outlier_scale): its innovation covariance becomes k S,
    so the innovation's chi2 under it is the gate, and both filters (algebraically equal)
    stay equal.
    """
    ts, aug, p, w = _stepped_pairs(geometry, run, 500)
    pred = copy.deepcopy(ts)
    pred.predict()  # what step updates from
    x0, b0, p0 = pred.x.copy(), pred.b, pred.P
    # an ordinary epoch (the next sample): robust or not, the same update bit for bit
    plain = copy.deepcopy(ts)
    plain.step(p, w)
    robust = copy.deepcopy(ts)
    robust.step(p, w, robust=True)
    assert float(robust.innovation @ np.linalg.solve(
        robust.innovation_cov, robust.innovation)) < robust.gate
    np.testing.assert_array_equal(robust.x, plain.x)
    np.testing.assert_array_equal(robust.P, plain.P)
    # a burst of 200 sigma on gyro 2: far beyond the gate
    burst = p + 200.0 * SIGMA * geometry.projector[:, 2]
    plain = copy.deepcopy(ts)
    plain.step(burst, w)
    chi2 = float(plain.innovation @ np.linalg.solve(plain.innovation_cov, plain.innovation))
    assert chi2 > 100.0 * plain.gate
    k = chi2 / plain.gate
    for f in (ts, aug):
        f.step(burst, w, robust=True)
    s = ts.innovation_cov
    np.testing.assert_allclose(ts.innovation @ np.linalg.solve(s, ts.innovation), ts.gate,
                               rtol=1e-9)
    # K' = K / k: from the prediction the estimate moves 1 / k as far and the covariance
    # falls 1 / k as much (rounding: 1e-9 of the largest change)
    for got, ref, at in ((ts.x, plain.x, x0), (ts.b, plain.b, b0), (ts.P, plain.P, p0)):
        np.testing.assert_allclose(got - at, (ref - at) / k, rtol=0,
                                   atol=1e-9 * np.abs(ref - at).max())
    assert max(_compare(ts, aug)) < 1e-9


def test_without_kf_robust_the_update_is_gaussian(geometry, run):
    """KalmanConfig.robust False (the default, the paper's update): no gate, an outlier in full."""
    ts, _, p, w = _stepped_pairs(geometry, run, 500, KalmanConfig())
    assert ts.gate == 0.0
    burst = p + 200.0 * SIGMA * geometry.projector[:, 2]
    plain, asked = copy.deepcopy(ts), copy.deepcopy(ts)
    plain.step(burst, w)
    asked.step(burst, w, robust=True)
    np.testing.assert_array_equal(asked.x, plain.x)
    np.testing.assert_array_equal(asked.P, plain.P)


def _model_error_run(geometry, seed: int, match: bool, steps: int = 400, k: float = 10.0):
    """
    Run a KF on a parity that holds an error R lacks: X w + V (noise + e), e of (k - 1) sigma^2.

    The KF's R is the noise alone, so its innovation covariance is k times too small once
    H P H^T has fallen under R. Returns (mean NIS / (m - 3) over the second half, X's error
    chi2 under its covariance / the 9 directions V sees).
    """
    rng = np.random.default_rng(seed)
    v = geometry.projector
    x_true = v @ rng.normal(0.0, 1e-3, (6, 3))
    kf = TwoStageKalmanFilter(geometry, np.full(6, SIGMA), DT, KalmanConfig())
    if match:
        kf.match_model_error()
    nis = []
    for i in range(steps):
        w = rng.normal(0.0, 0.5, 3)  # rad/s, a moving vehicle
        n = rng.normal(0.0, SIGMA, 6) + rng.normal(0.0, np.sqrt(k - 1.0) * SIGMA, 6)
        kf.step(x_true @ w + v @ n, w)
        if i >= steps // 2:
            nis.append(kf.innovation @ np.linalg.solve(kf.innovation_cov, kf.innovation) / 3)
    e = kf.x - x_true.ravel()
    px = kf.P[:18, :18]
    return float(np.mean(nis)), float(e @ np.linalg.solve(px, e)) / 9.0


def test_model_error_match_makes_the_covariance_agree_with_the_innovations(geometry):
    """
    The model-error match makes R what the innovations show (ModelErrorMatch).

    With R k = 10 times too small, NIS and X's error chi2 are 7-10 times
    what the KF's covariance says; with the match both are 1 within a stated margin (means over
    8 seeds of 400 steps). NIS within [0.7, 1.05]: q is taken at its 84 % upper bound, over a
    window of 32 steps of m - 3 = 3 dof that is 17 % over the mean; X's chi2 / 9 within
    [0.6, 1.4] (72 dof over the seeds, and the bound's margin). Without the error (k = 1) the
    same: the match costs the 17 % margin, nothing more.
    """
    before = np.array([_model_error_run(geometry, s, False) for s in range(8)]).mean(axis=0)
    after = np.array([_model_error_run(geometry, s, True) for s in range(8)]).mean(axis=0)
    assert 7.0 < before[0] < 13.0 and 5.0 < before[1] < 14.0, before
    assert 0.7 < after[0] < 1.05 and 0.6 < after[1] < 1.4, after
    clean = np.array([_model_error_run(geometry, s, True, k=1.0) for s in range(8)]).mean(axis=0)
    assert 0.7 < clean[0] < 1.05 and 0.6 < clean[1] < 1.4, clean
