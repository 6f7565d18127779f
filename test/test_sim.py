"""Simulator: eq. (8), Table 1 errors, Table 2 trajectory, faults, reproducibility."""
import numpy as np
import pytest
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.sim import (
    ConstantRate, DEG, DEG_PER_HOUR, Fault, FAULT_KINDS, fault_onset_index, FaultError, no_errors,
    parse_fault, SensorErrors, simulate, Sinusoid, SmoothRandom, table1_errors, Table2,
    TABLE2_AXIS, TRAJECTORIES,
)

G = Geometry.dodecahedron()
SIGMA = DEG_PER_HOUR


def run(faults=(), **kw):
    kw.setdefault('duration', 20.0)
    kw.setdefault('trajectory', Sinusoid(period=7.0))
    return simulate(G, faults=faults, seed=kw.pop('seed', 3), **kw)


# --- reproducibility -------------------------------------------------------------------

def test_same_seed_same_run_and_different_seed_differs():
    faults = [
        Fault(1, 'spikes', 2.0, size=8.0, probability=0.05),
        Fault(4, 'nan', 5.0, probability=0.1),
    ]
    a, b, c = run(faults), run(faults), run(faults, seed=4)
    np.testing.assert_array_equal(a.measurements, b.measurements)  # NaN == NaN here
    np.testing.assert_array_equal(a.errors.misalignment, b.errors.misalignment)
    assert not np.allclose(a.errors.bias, c.errors.bias)
    assert np.nanmax(np.abs(a.measurements - c.measurements)) > SIGMA


def test_noise_and_errors_do_not_depend_on_faults_or_error_choice():
    nominal = run()
    faulty = run([Fault(2, 'bias', 10.0, size=6.0), Fault(0, 'nan', 1.0, probability=0.5)])
    d = faulty.measurements - nominal.measurements
    np.testing.assert_array_equal(d[:, [1, 3, 4, 5]], 0.0)  # untouched sensors: bit-identical
    k0 = fault_onset_index(faulty, faulty.faults[0])
    np.testing.assert_array_equal(d[:k0, 2], 0.0)
    # ideal sensors with the same seed: the same noise, only the error term differs
    ideal = run(errors=None)
    expected = (
        nominal.true_rate @ (nominal.errors.measurement_matrix(G) - G.axes).T + nominal.errors.bias
    )
    np.testing.assert_allclose(
        nominal.measurements - ideal.measurements, expected, rtol=0, atol=1e-15
    )


# --- measurement model (8) ----------------------------------------------------------------

def test_ideal_noiseless_measurements_are_h_omega():
    r = simulate(G, 10.0, trajectory=SmoothRandom(seed=5), noise_std=0.0, errors=None)
    np.testing.assert_allclose(r.measurements, r.true_rate @ G.axes.T, rtol=0, atol=1e-17)
    assert r.t.shape == (500,) and r.t[0] == 0.0 and r.t[-1] == pytest.approx(499 / 50)
    assert not r.missing.any()


def test_parity_with_errors_is_v_hstar_omega_plus_bstar():
    r = simulate(G, 180.0, noise_std=0.0, errors='table1', seed=11)
    v = G.projector
    e = r.errors
    expected = (r.true_rate @ e.h_star(G).T + e.bias_star) @ v.T
    parity = r.measurements @ v.T
    # float precision: |m| <= 30 deg/s = 0.52 rad/s, so rounding is ~1e-16 rad/s
    np.testing.assert_allclose(parity, expected, rtol=0, atol=1e-14)
    # and the uncertain factors really show: parity of order 1e-4 rad/s at 30 deg/s
    assert np.abs(parity).max() > 1e-5


def test_table1_errors_statistics():
    rng = np.random.default_rng(0)
    draws = [table1_errors(G, rng) for _ in range(500)]  # 3000 sensors
    hm = np.concatenate([d.misalignment for d in draws])
    axes = np.tile(G.axes, (500, 1))
    tilted = axes + hm
    # the misaligned axis stays a unit vector; the tilt is perpendicular to first order
    np.testing.assert_allclose(np.linalg.norm(tilted, axis=1), 1.0, atol=1e-12)
    # along-axis component cos(theta) - 1 = -|H_m,i|^2 / 2 up to O(theta^4) ~ 1e-12
    np.testing.assert_allclose(
        np.einsum('ij,ij->i', axes, hm), -0.5 * np.sum(hm**2, axis=1), atol=1e-12
    )
    angle = np.linalg.norm(hm, axis=1)
    sf = np.concatenate([d.scale_factor for d in draws])
    bias = np.concatenate([d.bias for d in draws])
    # RMS of N = 3000 N(0, s) draws: relative standard error 1/sqrt(2N) = 1.3 %; 5 % is ~4 sigma
    assert np.sqrt(np.mean(angle**2)) == pytest.approx(5e-4, rel=0.05)
    assert np.sqrt(np.mean(sf**2)) == pytest.approx(5e-6, rel=0.05)
    assert np.sqrt(np.mean(bias**2)) == pytest.approx(DEG_PER_HOUR, rel=0.05)
    assert no_errors(6).measurement_matrix(G) == pytest.approx(G.axes)


def test_noise_statistics():
    sigma = SIGMA * np.array([1.0, 1.0, 2.0, 0.5, 1.0, 3.0])
    r = simulate(G, 1000.0, trajectory=ConstantRate(), noise_std=sigma, errors=None, seed=2)
    nu = r.measurements  # at rest, ideal sensors: pure noise; N = 50,000 per sensor
    # sample std: relative standard error 1/sqrt(2N) = 0.32 %; 2 % is > 6 sigma
    np.testing.assert_allclose(nu.std(axis=0), sigma, rtol=0.02)
    # mean: standard error sigma/sqrt(N) = 0.0045 sigma; 0.03 sigma is > 6 standard errors
    assert np.all(np.abs(nu.mean(axis=0)) < 0.03 * sigma)
    rho = np.corrcoef(nu.T)[~np.eye(6, dtype=bool)]
    assert np.abs(rho).max() < 0.03  # standard error 1/sqrt(N) = 0.0045; independent sensors
    assert np.all(r.noise_std == sigma)


# --- faults ----------------------------------------------------------------------------------

def diff(fault, **kw):
    nominal, faulty = run(**kw), run([fault], **kw)
    return nominal, faulty, faulty.measurements - nominal.measurements


def test_bias_fault_is_size_times_sigma_from_onset():
    nominal, faulty, d = diff(Fault(3, 'bias', 10.0, size=10.0))
    k0 = fault_onset_index(faulty, faulty.faults[0])
    assert k0 == 500 and faulty.t[k0] == 10.0 and faulty.t[k0 - 1] < 10.0
    np.testing.assert_array_equal(d[:k0], 0.0)
    np.testing.assert_allclose(d[k0:, 3], 10.0 * SIGMA, rtol=1e-6)
    np.testing.assert_array_equal(np.delete(d, 3, axis=1), 0.0)
    assert faulty.faulty()[:, 3].sum() == faulty.n - k0


def test_bias_fault_uses_the_sensor_noise_std_and_t0():
    sigma = SIGMA * np.arange(1.0, 7.0)
    nominal = simulate(G, 4.0, noise_std=sigma, seed=1, t0=10.0)
    faulty = simulate(
        G, 4.0, noise_std=sigma, seed=1, t0=10.0, faults=[Fault(5, 'bias', 12.0, size=-4.0)]
    )
    d = faulty.measurements[:, 5] - nominal.measurements[:, 5]
    assert fault_onset_index(faulty, faulty.faults[0]) == 100
    np.testing.assert_allclose(d[100:], -4.0 * sigma[5], rtol=1e-6)
    np.testing.assert_array_equal(d[:100], 0.0)


def test_ramp_fault_slope_and_end():
    nominal, faulty, d = diff(Fault(0, 'ramp', 5.0, size=2.0, end=15.0))
    t = faulty.t
    on = (t >= 5.0) & (t < 15.0)
    slope = np.polyfit(t[on], d[on, 0], 1)[0]
    assert slope == pytest.approx(2.0 * SIGMA, rel=1e-6)
    np.testing.assert_allclose(d[on, 0], 2.0 * SIGMA * (t[on] - 5.0), rtol=1e-6, atol=1e-18)
    np.testing.assert_array_equal(d[~on, 0], 0.0)  # drift gone after end


def test_stuck_fault_holds_the_onset_value():
    nominal, faulty, _ = diff(Fault(2, 'stuck', 8.0))
    k0 = fault_onset_index(faulty, faulty.faults[0])
    y, y0 = faulty.measurements[:, 2], nominal.measurements[:, 2]
    np.testing.assert_array_equal(y[k0:], y0[k0])
    np.testing.assert_array_equal(y[:k0], y0[:k0])
    assert np.ptp(y0[k0:]) > 1e-3  # the healthy sensor does move (sinusoid)


def test_noise_fault_multiplies_std():
    r0 = simulate(G, 400.0, trajectory=ConstantRate(), errors=None, seed=6)
    r = simulate(G, 400.0, trajectory=ConstantRate(), errors=None, seed=6,
                 faults=[Fault(1, 'noise', 200.0, size=5.0)])
    k0 = fault_onset_index(r, r.faults[0])
    y = r.measurements[:, 1]
    np.testing.assert_array_equal(y[:k0], r0.measurements[:k0, 1])
    np.testing.assert_allclose(y[k0:], 5.0 * r0.measurements[k0:, 1], rtol=1e-12)
    # 10,000 samples: relative standard error of the std 0.7 %; 4 % is > 5 sigma
    assert y[k0:].std() == pytest.approx(5.0 * SIGMA, rel=0.04)


def test_scale_fault_multiplies_true_rate_term():
    f = Fault(4, 'scale', 3.0, size=0.25)
    r = simulate(G, 10.0, trajectory=Sinusoid(), noise_std=0.0, errors=None, faults=[f])
    k0 = fault_onset_index(r, f)
    h_w = r.true_rate @ G.axes[4]
    np.testing.assert_allclose(r.measurements[k0:, 4], 1.25 * h_w[k0:], rtol=1e-12)
    np.testing.assert_allclose(r.measurements[:k0, 4], h_w[:k0], rtol=1e-12)


def test_dropout_sets_missing_and_nan_then_resumes():
    nominal, faulty, _ = diff(Fault(5, 'dropout', 4.0, end=6.0))
    on = (faulty.t >= 4.0) & (faulty.t < 6.0)
    np.testing.assert_array_equal(faulty.missing[:, 5], on)
    assert not faulty.missing[:, :5].any()
    assert np.isnan(faulty.measurements[on, 5]).all()
    np.testing.assert_array_equal(faulty.measurements[~on], nominal.measurements[~on])
    assert on.sum() == 100


def test_nan_fault_probability():
    f = Fault(0, 'nan', 10.0, probability=0.2)
    r = run([f], duration=210.0)  # 10,000 samples under the fault
    k0 = fault_onset_index(r, f)
    bad = np.isnan(r.measurements[:, 0])
    assert not bad[:k0].any() and not r.missing.any()  # a message arrives, with NaN inside
    # binomial(10000, 0.2): std of the fraction 0.004; 0.02 is 5 sigma
    assert bad[k0:].mean() == pytest.approx(0.2, abs=0.02)
    everything = run([Fault(0, 'nan', 10.0, probability=1.0)])
    assert np.isnan(everything.measurements[k0:, 0]).all()
    assert np.isfinite(everything.measurements[:k0]).all()


def test_spikes_fault_size_sign_and_probability():
    f = Fault(3, 'spikes', 10.0, size=20.0, probability=0.05)
    nominal, faulty = run(duration=210.0), run([f], duration=210.0)
    d = faulty.measurements[:, 3] - nominal.measurements[:, 3]
    k0 = fault_onset_index(faulty, f)
    np.testing.assert_array_equal(d[:k0], 0.0)
    hit = d[k0:] != 0.0
    np.testing.assert_allclose(np.abs(d[k0:][hit]), 20.0 * SIGMA, rtol=1e-6)
    # binomial(10000, 0.05): std of the fraction 0.0022; 0.011 is 5 sigma
    assert hit.mean() == pytest.approx(0.05, abs=0.011)
    pos = (d[k0:][hit] > 0).mean()
    assert 0.4 < pos < 0.6  # ~500 spikes, fair sign: std 0.022, bounds 4.5 sigma


def test_faults_compose():
    faults = [
        Fault(0, 'bias', 5.0, size=6.0),
        Fault(0, 'ramp', 10.0, size=1.0),
        Fault(2, 'bias', 12.0, size=-3.0, end=16.0),
        Fault(2, 'dropout', 14.0, end=15.0),
        Fault(4, 'bias', 3.0, size=2.0),
        Fault(4, 'stuck', 8.0),
    ]
    nominal, r = run(), run(faults)
    t, d = r.t, r.measurements - nominal.measurements
    expect0 = 6.0 * SIGMA * (t >= 5.0) + SIGMA * np.clip(t - 10.0, 0.0, None)
    np.testing.assert_allclose(d[:, 0], expect0, rtol=1e-6, atol=1e-18)
    on2 = (t >= 12.0) & (t < 16.0)
    gap = (t >= 14.0) & (t < 15.0)
    np.testing.assert_array_equal(r.missing[:, 2], gap)
    np.testing.assert_allclose(d[on2 & ~gap, 2], -3.0 * SIGMA, rtol=1e-6)
    np.testing.assert_array_equal(d[~on2, 2], 0.0)
    k_stuck = fault_onset_index(r, faults[5])
    # stuck freezes the biased output
    np.testing.assert_array_equal(
        r.measurements[k_stuck:, 4], nominal.measurements[k_stuck, 4] + 2.0 * SIGMA
    )
    np.testing.assert_array_equal(d[:, [1, 3, 5]], 0.0)


@pytest.mark.parametrize(
    'kwargs, field',
    [
        ({'sensor': 0, 'kind': 'bogus', 'onset': 1.0}, 'kind'),
        ({'sensor': 0, 'kind': 'bias', 'onset': -1.0}, 'onset'),
        ({'sensor': -1, 'kind': 'bias', 'onset': 1.0}, 'sensor'),
        ({'sensor': 1.5, 'kind': 'bias', 'onset': 1.0}, 'sensor'),
        ({'sensor': 0, 'kind': 'bias', 'onset': 1.0, 'end': 0.5}, 'end'),
        ({'sensor': 0, 'kind': 'nan', 'onset': 1.0, 'probability': 1.5}, 'probability'),
        ({'sensor': 0, 'kind': 'noise', 'onset': 1.0, 'size': -2.0}, 'size'),
        ({'sensor': 0, 'kind': 'bias', 'onset': 1.0, 'size': float('nan')}, 'size'),
    ],
)
def test_invalid_fault_names_the_field(kwargs, field):
    with pytest.raises(FaultError, match=f'^{field}'):
        Fault(**kwargs)


def test_sensor_out_of_range_and_other_simulate_errors():
    with pytest.raises(FaultError, match='^sensor'):
        simulate(G, 1.0, faults=[Fault(6, 'bias', 0.5)])
    with pytest.raises(ValueError, match='^noise_std'):
        simulate(G, 1.0, noise_std=[1.0, 2.0])
    with pytest.raises(ValueError, match='^duration'):
        simulate(G, 0.0)
    with pytest.raises(ValueError, match='^errors'):
        simulate(G, 1.0, errors=no_errors(5))
    with pytest.raises(ValueError, match='^SensorErrors.bias'):
        SensorErrors(np.zeros((6, 3)), np.zeros(6), np.zeros(5))


def test_parse_fault():
    assert parse_fault('bias:2:100:10') == Fault(2, 'bias', 100.0, size=10.0)
    assert parse_fault('nan:1:5::7:0.5') == Fault(1, 'nan', 5.0, end=7.0, probability=0.5)
    with pytest.raises(FaultError, match='^sensor'):
        parse_fault('bias:x:100')
    with pytest.raises(FaultError, match='^kind'):
        parse_fault('drift:1:100')
    assert set(FAULT_KINDS) == {
        'bias',
        'ramp',
        'stuck',
        'noise',
        'scale',
        'dropout',
        'spikes',
        'nan',
    }


# --- trajectories ----------------------------------------------------------------------------

def test_table2_values_at_sample_times():
    r = simulate(G, 200.0, noise_std=0.0, errors=None)
    axis = np.array(TABLE2_AXIS)
    assert np.linalg.norm(axis) == pytest.approx(1.0)
    for stamp, mag in [
        (5.0, 10.0),
        (15.0, -10.0),
        (10.0, 0.0),
        (100.0, 0.0),
        (150.0, 30.0),
        (199.0, 30.0),
    ]:
        k = int(round(stamp * 50))
        assert r.t[k] == stamp
        np.testing.assert_allclose(r.true_rate[k], mag * DEG * axis, atol=1e-15)
    k = int(2.5 * 50)  # 10 sin(pi/4)
    np.testing.assert_allclose(r.true_rate[k], 10 * DEG * np.sin(np.pi / 4) * axis, atol=1e-15)
    # every dodecahedron sensor sees the Table 2 rate
    assert np.all(np.abs(G.axes @ axis) > 0.01)
    other = Table2(axis=(0.0, 0.0, 2.0))
    np.testing.assert_allclose(other.rate(np.array([150.0])), [[0.0, 0.0, 30 * DEG]])


def test_smooth_random_deterministic_smooth_and_rate_independent():
    traj = SmoothRandom(seed=7)
    t50 = np.arange(0.0, 600.0, 1 / 50)
    w = traj.rate(t50)
    np.testing.assert_array_equal(w, SmoothRandom(seed=7).rate(t50))
    np.testing.assert_allclose(traj.rate(np.arange(0.0, 600.0, 1 / 100))[::2], w, atol=1e-12)
    assert np.abs(SmoothRandom(seed=8).rate(t50) - w).max() > 0.05
    # Gaussian autocorrelation: std of omega'' = sqrt(3) std / T^2 = 0.076 rad/s^3, so a
    # second difference at 20 ms is ~3e-5 rad/s; white noise of the same std would be ~0.4
    assert np.abs(np.diff(w, 2, axis=0)).max() < 2e-3 * traj.std
    # time-average variance of the random-phase sum tends to std^2 (600 s = 300 T);
    # the finite-time std spreads by 5.5 % between seeds (measured over 200 seeds): each of
    # 4 seeds x 3 axes within 30 % (5.5 sigma), their mean (spread 1.6 %) within 10 %
    stds = np.array([SmoothRandom(seed=s).rate(t50[::10]).std(axis=0) for s in range(4)])
    assert np.all(np.abs(stds / traj.std - 1.0) < 0.30)
    assert np.abs(stds.mean() / traj.std - 1.0) < 0.10


def test_trajectory_factories_and_validation():
    t = np.linspace(0.0, 3.0, 7)
    for name, factory in TRAJECTORIES.items():
        w = factory().rate(t)
        assert w.shape == (7, 3) and np.all(np.isfinite(w)), name
    np.testing.assert_array_equal(ConstantRate(rate=(0.1, 0.2, 0.3)).rate(t)[4], [0.1, 0.2, 0.3])
    s = Sinusoid(amplitude=0.5, period=4.0, axis=(1.0, 0.0, 0.0), phase=np.pi / 2)
    np.testing.assert_allclose(s.rate(np.array([0.0, 2.0]))[:, 0], [0.5, -0.5])
    with pytest.raises(ValueError, match='^Sinusoid.period'):
        Sinusoid(period=0.0)
    with pytest.raises(ValueError, match='^Table2.axis'):
        Table2(axis=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match='^SmoothRandom.correlation_time'):
        SmoothRandom(correlation_time=-1.0)
