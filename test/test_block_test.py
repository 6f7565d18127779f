"""
The low-frequency test (core/block_test.py, ``block_time``): a CUSUM on the parity's block means.

Unit checks of its scale and bound on seeded Gaussian data; a synthetic flight
(sim/flight.py) whose vibration is white and large, where a bias under the per-sample test's
reach is found by the block test within 5 s with no healthy isolation; one shared flight
replayed (skipped without ../shared).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from redundant_imu_fdi.cli import results_flight as rf
from redundant_imu_fdi.cli.realdata import evaluate
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core import chi_square, threshold
from redundant_imu_fdi.core.block_test import (
    BLOCK_EVIDENCE, BLOCK_FLOOR_RATIO, block_means, BLOCK_STEPS, BlockMeanTest, cross_fitted,
    sigma_upper, sum_spread_upper, TRIAL_BLOCKS
)
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.monitor import Mode, Monitor, MonitorConfig
from redundant_imu_fdi.fast.monitor import FastMonitor, not_covered
from redundant_imu_fdi.sim.flight import flight, FlightSpec, write_csv
from script_loader import load_script

DEG = math.pi / 180.0
SHARED = Path(__file__).resolve().parents[1] / '..' / 'shared' / 'realdata' / 'ansfl_quad'
needs_shared = pytest.mark.skipif(
    not (SHARED / 'Horizontal' / 'path_1' / 'IMU_1.csv').is_file(),
    reason='../shared/realdata/ansfl_quad not present (the flights are not committed)',
)


def _coaligned(imus: int = 4) -> Geometry:
    return Geometry.from_axes(np.tile(np.eye(3), (imus, 1)))


def _calibrated(noise: np.ndarray, n: int = 1200,
                seed: int = 0) -> tuple[BlockMeanTest, Geometry]:
    """Return a block test (0.5 s at 120 Hz) calibrated on white parity of noise ``noise``."""
    g = _coaligned(len(noise) // 3)
    rng = np.random.default_rng(seed)
    p = (rng.normal(size=(n, g.m)) * noise) @ g.projector.T
    t = BlockMeanTest(0.5, 120.0, 6.0, 2 * 9.4608e7)
    t.calibrate(p, np.arange(g.m), g.projector, g.m)
    t.configure(np.arange(g.m), g.projector, True)
    return t, g


def test_b_b_is_the_chains_root_found_once_and_then_looked_up(monkeypatch):
    """
    B_b is threshold_for_arl's root for its alphas; a configure that needs it again finds it.

    The roots go into core.threshold.KNOWN_ROOTS (what threshold_cache saves and loads): a
    reconfiguration, or a process given the kept roots, runs no root-find, with the same bits.
    """
    monkeypatch.setattr(threshold, 'KNOWN_ROOTS', {})
    calls = []
    find = threshold.threshold_for_arl
    monkeypatch.setattr(threshold, 'threshold_for_arl',
                        lambda a, target: calls.append((a, target)) or find(a, target))
    t, g = _calibrated(np.full(12, 2.0 * DEG))
    assert calls and set(calls) == set(threshold.KNOWN_ROOTS)
    assert t.threshold == max(find(a, target) for a, target in calls)
    first, calls[:] = t.threshold, []
    t.configure(np.arange(g.m), g.projector, True)  # the same set again: looked up
    again = BlockMeanTest(0.5, 120.0, 6.0, 2 * 9.4608e7)  # another test given the kept roots
    again.block_noise = t.block_noise
    again.configure(np.arange(g.m), g.projector, True)
    assert calls == [] and t.threshold == again.threshold == first


def test_block_noise_is_the_block_means_spread_bounded_above():
    """
    White noise: the block noise per sensor is sigma / sqrt(n_b), raised by the chi-square bound.

    20 blocks give the 95 % bound sqrt(20 / chi2_ppf(0.05, 20)) = 1.36; the solved block noise
    must lie between the true sigma / sqrt(60) and 2x that (the bound times sampling error).
    """
    noise = np.full(12, 2.0 * DEG)
    t, _ = _calibrated(noise)
    true = 2.0 * DEG / math.sqrt(60)
    assert t.ready
    assert np.all(t.block_noise > true) and np.all(t.block_noise < 2.0 * true)
    x = np.random.default_rng(3).normal(size=(20, 1))
    assert sigma_upper(x)[0] == pytest.approx(
        math.sqrt(np.mean(x**2) * 20 / chi_square.ppf(0.05, 20)))
    assert block_means(np.arange(10.0)[:, None], 4)[:, 0].tolist() == [1.5, 5.5]


def test_cross_fitted_rows_show_what_the_calibrations_fit_took_up():
    """
    cross_fitted raises a component's block spread by what a fit on other rows leaves.

    10 s of turns (4-5.6 s periods) at 120 Hz, rows compensated by their own X fit (what a
    calibration leaves). White noise (500 channels): the block mean square kept or raised a
    little (median ratio 1.09: the other quarters' own X error is taken off, and a channel is
    never lowered). An error of w_dot (a lag of 50, -30, 20 ms on the three axes, plus noise):
    in-sample the fit took up its part along w, cross-fitted the block mean square is 1.48x
    the in-sample one (the X of the fit leaves 11.6x in the next 10 s: the rows show part of
    it, never more).
    """
    n = 1200
    t = np.arange(2 * n) / 120.0
    w = np.column_stack([np.sin(2 * math.pi * t / p + k) for k, p in enumerate((4.0, 4.8, 5.6))])
    rng = np.random.default_rng(0)

    def own_fit(y: np.ndarray) -> np.ndarray:
        return y - w @ np.linalg.lstsq(w[:n], y[:n], rcond=None)[0]

    def mean_square(x: np.ndarray) -> np.ndarray:
        return np.mean(block_means(x, 60) ** 2, axis=0)

    white = own_fit(rng.normal(0.0, 1.0, (2 * n, 500)))[:n]
    ratio = mean_square(cross_fitted(white, w[:n], 0.0, 60)) / mean_square(white)
    assert np.all(ratio >= 1.0 - 1e-12) and 1.0 < float(np.median(ratio)) < 1.2
    w_dot = np.gradient(w, 1.0 / 120.0, axis=0)
    lagged = own_fit(-(w_dot @ np.array([[0.05], [-0.03], [0.02]]))
                     + 0.2 * rng.normal(size=(2 * n, 1)))
    raised = mean_square(cross_fitted(lagged[:n], w[:n], 0.0, 60)) / mean_square(lagged[:n])
    assert 1.3 < raised[0] < mean_square(lagged[n:])[0] / mean_square(lagged[:n])[0]


def test_block_noise_measured_in_motion_no_bias_hides_in_it_and_never_falls():
    """
    BlockMeanTest.remeasure: the window's spread about its own mean, and of 4-block sums.

    Seeded white block means (60 blocks, the rest calibration's level): the same noise with
    a constant offset of 50 block sigmas added (a bias present over the whole window is its
    mean, not its spread) and never below the calibration's. The same means smoothed over 4
    blocks (correlated, as the lag term's are in flight): the batch means of 4-block sums
    raise the noise over one block's spread (their sum's spread is what the CUSUM meets).
    """
    t, g = _calibrated(np.full(12, 2.0 * DEG))
    rest = t.block_noise.copy()
    idx = np.arange(12)
    rng = np.random.default_rng(5)
    means = (rng.normal(size=(60, 12)) * 3.0 * rest) @ g.projector.T
    t.remeasure(means, idx, g.projector)
    plain = t.block_noise.copy()
    assert np.all(plain >= rest) and np.all(plain > 2.0 * rest)
    t.block_noise = rest.copy()
    t.remeasure(means + (50.0 * 3.0 * rest) @ g.projector.T, idx, g.projector)
    np.testing.assert_allclose(t.block_noise, plain, rtol=1e-9)
    t.block_noise = rest.copy()
    t.remeasure(0.01 * means, idx, g.projector)  # quieter than rest: rest's stands
    np.testing.assert_array_equal(t.block_noise, rest)
    c = np.cumsum(np.vstack([np.zeros((3, 12)), means]), axis=0)
    smooth = (c[3:] - np.vstack([np.zeros((3, 12)), c[:-6]])) / 4.0  # 4-block running means
    one = sigma_upper(smooth, centred=True)
    assert np.all(2.0 * sum_spread_upper(smooth, 4) > 1.3 * one)
    t.block_noise = rest.copy()
    t.remeasure(smooth, idx, g.projector)
    # the solve per sensor scatters (NNLS on 12 components): its rms over the sensors, about
    # 1.3-1.4x here against a long-run factor of about 1.6 before the two bounds differ
    rms = float(np.sqrt(np.mean(t.block_noise**2)))
    assert rms > 1.2 * float(np.sqrt(np.mean(solve_noise(one, g)**2)))


def solve_noise(s: np.ndarray, g: Geometry) -> np.ndarray:
    """Return the per-sensor noise one block's spread alone gives (core/noise.py's solve)."""
    from redundant_imu_fdi.core.noise import solve_sensor_noise
    return solve_sensor_noise(s, g.projector, np.zeros(g.m), 60)


def test_scores_have_unit_variance_and_point_at_the_faulty_sensor():
    """
    Unequal noise per IMU: z has unit variance, and a bias points at its own sensor.

    Unit variance under no fault (the Sigma^+ scaling); a bias on one sensor puts the largest
    |z| on that sensor, not on a quieter sensor of its axis.

    Tolerance: 4000 seeded block means give the variance to +-5 % (4.5 standard errors).
    """
    noise = np.repeat([4.0, 1.0, 2.0, 1.0], 3) * DEG
    t, g = _calibrated(noise, n=6000)
    rng = np.random.default_rng(1)
    s = t.block_noise
    pbar = (rng.normal(size=(4000, 12)) * s) @ g.projector.T
    z = np.array([t.scores(row) for row in pbar])
    assert np.all(np.abs(z.var(axis=0) - 1.0) < 0.05)
    for j in range(12):
        shift = g.projector[:, j] * 5.0 * s[j]  # 5 block sigmas on sensor j
        assert int(np.argmax(np.abs(t.scores(shift)))) == j


def _steady(rate: np.ndarray, m: int) -> np.ndarray:
    """Return the block's mean regressor u_i = [w; 1] of a constant rate and test scale 1."""
    return np.tile(np.r_[rate, 1.0], (m, 1))


def _z_scale_errors(t: BlockMeanTest, g: Geometry, sigma: float, rate: np.ndarray,
                    trials: int, seed: int, model: np.ndarray | None):
    """
    Scores of one block each with white noise and a per-sensor z scale error ~ N(0, sigma^2).

    Scaled as ``step`` scales a block mean at a constant rate (``model_scale``); ``step``
    itself is exercised by :func:`_cusum_alarms`.

    The scale error is constant over the block (X is a calibration's, not a sample's): it puts
    V (dS o h w) into every sample. Its covariance in the compensator's terms: W_i[2, 2] =
    sigma^2 V_ii on the z components (X_i = sum_j V_ij dS_j h_j^T), 0 elsewhere.
    """
    rng = np.random.default_rng(seed)
    scale = t.model_scale(_steady(rate, g.m), model) if model is not None else 1.0
    z = np.empty((trials, g.m))
    for n in range(trials):
        ds = rng.normal(0.0, sigma, g.m) * np.tile([0.0, 0.0, 1.0], g.m // 3)
        bias = g.projector @ (ds * rate[np.arange(g.m) % 3])
        noise = rng.normal(size=(t.n_block, g.m)) * (0.5 * DEG)
        z[n] = t.scores(scale * (noise @ g.projector.T + bias).mean(axis=0))
    return z


def test_block_mean_weighs_the_unlearned_model_error():
    """
    X left uncertain by calibration (no yaw in it) is one error over a block: not averaged.

    A z scale error of sigma 1 % per sensor at a 30 deg/s yaw rate gives 0.3 deg/s per
    sensor, about 3 block-noise sigmas s_b (white 0.5 deg/s: 0.065 deg/s / sqrt(60) x the
    chi-square bound of 20 calibration blocks, about 1.36, gives s_b ~ 0.09 deg/s). Equal
    noise: Sigma = s_b^2 V and the z score's model part has variance (w sigma / s_b)^2 ~ 11
    without the model term, a healthy flight the CUSUM would isolate. With W given, r_i =
    sqrt(D_i / (D_i + u_i^T W_i u_i)) scales the z components by s_b / sqrt(s_b^2 + (w
    sigma)^2); the error lies along V's z block as the noise does, so the scaled score's
    variance is r^2 (s_true^2 + (w sigma)^2) / s_b^2 <= 1 (s_true <= s_b by the bound). x and
    y, which the error does not touch, keep their scale (r = 1 to 1e-12).

    Tolerance: 3000 seeded blocks give a variance to +-2.6 % (one standard error,
    sqrt(2 / 3000)); the bound 1.12 is 4.6 of them above 1 (the true value is below 1), the
    bound 3 without the model far below its 11.
    """
    noise = np.full(12, 0.5 * DEG)
    t, g = _calibrated(noise)
    sigma = 0.01
    rate = np.array([0.0, 0.0, 30.0 * DEG])
    w = np.zeros((12, 4, 4))
    w[2::3, 2, 2] = sigma**2 * np.diag(g.projector)[2::3]
    plain = _z_scale_errors(t, g, sigma, rate, 3000, 4, None)
    model = _z_scale_errors(t, g, sigma, rate, 3000, 4, w)
    zc = np.arange(12) % 3 == 2
    assert np.all(plain[:, zc].var(axis=0) > 3.0)
    assert np.all(model[:, zc].var(axis=0) < 1.12)
    np.testing.assert_allclose(t.model_scale(_steady(rate, 12), w)[~zc], 1.0, atol=1e-12)
    np.testing.assert_allclose(model[:, ~zc], plain[:, ~zc], rtol=0, atol=1e-12)
    # and the CUSUM (step, which takes u from the rates it is given): no alarm over a 60 s
    # healthy flight (120 blocks) of one seeded draw of dS (imu_4's z 1.7 sigma from its axis's
    # mean: a scaled score near 1.9, below alpha / 2 = 3 sqrt(3/4) = 2.6, so S drifts down);
    # without the model term the same flight isolates (its score near 6.6)
    assert not _cusum_alarms(t, g, sigma, rate, w)
    assert _cusum_alarms(t, g, sigma, rate, None)


def _cusum_alarms(t: BlockMeanTest, g: Geometry, sigma: float, rate: np.ndarray,
                  model: np.ndarray | None) -> bool:
    """120 blocks of one z scale error draw (seed 9) through the CUSUM: whether it alarms."""
    st = t.init_state()
    rng = np.random.default_rng(9)
    ds = rng.normal(0.0, sigma, g.m) * np.tile([0.0, 0.0, 1.0], g.m // 3)
    bias = g.projector @ (ds * rate[np.arange(g.m) % 3])
    k = 0
    for _ in range(120):
        for row in (rng.normal(size=(t.n_block, g.m)) * 0.5 * DEG) @ g.projector.T + bias:
            if model is None:
                t.step(st, row, k)
            else:
                t.step(st, row, k, rate, None, model)
            k += 1
    return bool(t.alarm(st)[0])


def test_no_run_of_fewer_blocks_than_the_evidence_reaches_b():
    """However large the block means, B_b needs BLOCK_EVIDENCE blocks (a burst is one block)."""
    t, g = _calibrated(np.full(12, 2.0 * DEG))
    st = t.init_state()
    huge = g.projector[:, 6] * 1.0  # 1 rad/s on sensor 6: hundreds of block sigmas
    k = 0
    for block in range(int(BLOCK_EVIDENCE)):
        for _ in range(t.n_block):
            done = t.step(st, huge, k)
            k += 1
        assert done
        assert st.llr[6] == pytest.approx(t.threshold * (block + 1) / BLOCK_STEPS)
        assert bool(t.alarm(st)[0]) is (block + 1 == BLOCK_EVIDENCE)
    assert int(t.alarm(st)[1]) == 6
    assert np.all(np.delete(st.llr, 6) == 0.0)  # the control: only the argmax rises


@pytest.mark.parametrize('pattern, alarm', [('cccc', True), ('cccffffcc', True),
                                            ('cccfcfffc', True), ('cccfffffcc', False)])
def test_a_run_of_capped_and_floored_blocks_decides_the_same_for_any_b(pattern, alarm):
    """
    B_b is off the values a clipped block statistic takes: the alarm is the same for every B_b.

    ``pattern``: c a block at the cap (1 rad/s on sensor 6), f one at the floor (a zero mean).
    With a cap of B_b / 4 the clipped statistic takes (4 k - j) B_b / 16 and B_b is one of
    them (16 quarter steps): 'cccffffcc' and 'cccfcfffc' land on it without crossing before,
    and the last bit of the sum decided (19 % and 28 % of B_b values fell short). With the cap
    B_b / (4 - 1/8) they reach 16 / 15.5 B_b and the fourth 15 / 15.5 B_b: half a quarter step
    each side, far beyond a rounding error (~1e-15 B_b). B_b swept by the budget (mtbf).
    """
    t0, g = _calibrated(np.full(12, 2.0 * DEG))
    huge, zero = g.projector[:, 6] * 1.0, np.zeros(g.m)
    seen = set()
    for mtbf in np.geomspace(1e7, 1e9, 60):
        t = BlockMeanTest(0.5, 120.0, 6.0, float(mtbf))
        t.block_noise = t0.block_noise
        t.configure(np.arange(g.m), g.projector, True)
        st = t.init_state()
        k = 0
        for c in pattern:
            for _ in range(t.n_block):
                t.step(st, huge if c == 'c' else zero, k)
                k += 1
        quarter = st.llr[6] * BLOCK_STEPS * BLOCK_FLOOR_RATIO / t.threshold
        assert quarter == pytest.approx(4 * pattern.count('c') - pattern.count('f'), abs=1e-9)
        seen.add(bool(t.alarm(st)[0]))
    assert seen == {alarm}


def test_on_in_the_node_off_in_the_paper_and_the_core_default_and_compiled():
    """
    block_time is 0.5 s in the node's parameters, 0 in FdiConfig.paper() and MonitorConfig.

    The node's default since the flight study (docs/results.md, issue 18 item 2: a 10 deg/s
    bias found within 5 s in more runs, no healthy isolation); the paper's method and the
    detector-level studies have no low-frequency test (the core's own default). On, it runs
    compiled; off, too.
    """
    cfg = FdiConfig.from_mapping({})
    assert cfg.block_time == 0.5 and cfg.accel_block_time == 0.0
    assert cfg.monitor_config().block_time == 0.5 and cfg.notices() == ()
    assert FdiConfig.paper().block_time == 0.0
    assert FdiConfig.paper().monitor_config().block_time == 0.0
    assert MonitorConfig(names=('a', 'b', 'c', 'd'), noise_std=0.1, sample_rate=100.0
                         ).block_time == 0.0
    mc = cfg.monitor_config()
    assert not_covered(mc) == ''
    assert not_covered(cfg.monitor_config(block_time=0.0)) == ''
    with pytest.raises(ValueError, match='block_time'):
        MonitorConfig(names=('a', 'b', 'c', 'd'), noise_std=0.1, sample_rate=100.0,
                      block_time=-1.0)


#: the lowest sample rates: the default 0.5 s is two periods at 4 Hz
LOW_RATE = {'sensor_timeout': 2.0, 'time_jump_threshold': 2.0}


@pytest.mark.parametrize('rate, given', [(2.0, {}), (2.0, {'block_time': 0.5}), (1.0, {}),
                                         (50.0, {'block_time': 0.02})])
def test_a_block_under_two_periods_turns_the_test_off_with_a_warning(rate, given):
    """
    block_time under two sample periods: valid, the test off, a warning naming both.

    ROS passes every declared parameter, so the default and the same value given are alike
    (provenance by value); a valid sample_rate (from 1 Hz) is never refused for the default.
    The parameter keeps its value (what ROS shows); the Monitor runs without the test.
    """
    cfg = FdiConfig.from_mapping({**LOW_RATE, 'sample_rate': rate, **given})
    value = given.get('block_time', 0.5)
    assert cfg.block_time == value and cfg.block_time_in_force == 0.0
    assert cfg.monitor_config().block_time == 0.0
    (text,) = cfg.notices()
    assert text.startswith(f'block_time {value:g} s is under two periods at sample_rate '
                           f'{rate:g} Hz') and 'low-frequency test is off' in text
    mon = Monitor(cfg.geometry(), cfg.monitor_config())
    assert mon._block is None  # no low-frequency test, the per-sample budget whole
    assert mon._params.false_alarm_mtbf == cfg.false_alarm_mtbf


def test_a_block_of_two_periods_runs_and_0_is_off_without_a_warning():
    """At 4 Hz the default 0.5 s is two periods: on; 0 (off as asked) warns of nothing."""
    on = FdiConfig.from_mapping({**LOW_RATE, 'sample_rate': 4.0})
    assert on.notices() == () and on.monitor_config().block_time == 0.5
    assert Monitor(on.geometry(), on.monitor_config())._block.n_block == 2
    off = FdiConfig.from_mapping({**LOW_RATE, 'sample_rate': 2.0, 'block_time': 0.0})
    assert off.notices() == () and off.monitor_config().block_time == 0.0


def test_compiled_monitor_runs_the_block_test_as_the_core_does():
    """
    With block_time on, the monitoring epochs run compiled and give the core's results.

    The flight study's parameters on a synthetic flight (12 gyro channels, 120 Hz, noise
    estimated): 6 s of monitoring, 12 blocks of 0.5 s. Per epoch the per-sample statistics and
    the block statistics S_j agree to 1e-12 of B (the per-sample test's) / B_b (the block
    test's): sums the kernel orders as a loop, ~1e-16 relative each, over at most 12 block
    steps (test_kernel_contract's scale, module docstring there); the events are identical.
    Every monitoring epoch but those the compensator's learning keeps runs compiled.
    """
    cfg = FdiConfig.from_mapping({
        **rf.USER, 'sample_rate': 120.0, 'block_time': 0.5,
        'sensor_axes': np.tile(np.eye(3), (4, 1)).ravel().tolist(),
        'sensor_names': [f'g{i}' for i in range(12)],
        'sensor_topics': [f'/imu{i // 3}' for i in range(12)],
        'sensor_fields': ['x', 'y', 'z'] * 4, 'sensor_types': ['imu']})
    mc = cfg.monitor_config()
    t, g, _ = flight(FlightSpec(duration=16.0, seed=2))
    fast = FastMonitor(cfg.geometry(), mc)
    core = Monitor(cfg.geometry(), mc)
    calibrated = None
    blocks = 0
    for s, x in zip(t, g.reshape(t.size, 12)):
        a, b = fast.update(float(s), x), core.update(float(s), x)
        scale = b.threshold if math.isfinite(b.threshold) else 1.0  # 1: calibrating, llr 0
        np.testing.assert_allclose(a.llr, b.llr, rtol=0, atol=1e-12 * scale)
        assert a.events == b.events
        sa, sb = fast.block_statistic, core.block_statistic
        assert (sa is None) == (sb is None)
        if sb is not None:
            np.testing.assert_allclose(sa, sb, rtol=0, atol=1e-12 * core.block_threshold)
            blocks += 1
        if calibrated is None and fast.mode is Mode.MONITORING:
            calibrated = (fast.fast_epochs, fast.core_epochs)
    assert calibrated is not None and blocks > 600
    monitoring = fast.fast_epochs + fast.core_epochs - sum(calibrated)
    assert fast.fast_epochs - calibrated[0] > 0.9 * monitoring, (fast.fast_epochs, calibrated)


def test_an_isolation_the_block_test_decides_states_its_statistic_and_threshold():
    """
    A ramp the block test isolates: the event names it and carries its S and B_b, not the SPRT's.

    The fault matrix's ramp row (50 Hz Table 2 motion, tactical gyros configured, 1 sigma/s
    on gyro 3 from 5 s after the 30 s calibration; the node's defaults with block_time 0.5 s
    given, the test being opt-in): the block test isolates it, its S_j crossing B_b while the
    per-sample llr is still below B. The event (core and compiled alike: the kernel hands
    the decision to the core) says test "block", llr = S_j >= threshold = B_b (the B_b in
    force, exact: designed at calibration, no bound), and the message and the diagnostics'
    reason carry it. Seeded (the matrix's draw): one run's outcome.
    """
    from redundant_imu_fdi.output_policy import isolation_text
    from redundant_imu_fdi.ros.conversions import isolation_event_msg
    from redundant_imu_fdi.sim import Fault, simulate, Table2

    cfg = FdiConfig.from_mapping({'noise_std': [4.8481e-6], 'block_time': 0.5})
    onset = cfg.calibration_time + 5.0
    sim = simulate(cfg.geometry(), onset + 12.0, 50.0, Table2(),
                   faults=[Fault(2, 'ramp', onset, size=1.0)], seed=100)
    runs = []
    for mon in (Monitor(cfg.geometry(), cfg.monitor_config()),
                FastMonitor(cfg.geometry(), cfg.monitor_config())):
        before = (math.nan, math.nan, None)  # (B_b, B, per-sample llr) of the epoch before
        for t, row in zip(sim.t, sim.measurements):
            r = mon.update(float(t), row)
            if r.events:
                runs.append((r.events, before))
                break
            before = (mon.block_threshold, r.threshold, r.llr.copy())
    (events, (b_b, b, llr)), (fast_events, _) = runs
    assert fast_events == events
    ev = events[0]
    assert (ev.sensor_index, ev.reason.value, ev.test) == (2, 'sprt', 'block'), ev
    assert ev.threshold == b_b and ev.llr >= ev.threshold and ev.threshold_source == 'exact'
    assert ev.threshold != b and llr[2] < b  # the per-sample test had not decided
    msg = isolation_event_msg(ev)
    assert (msg.test, msg.llr, msg.threshold) == ('block', ev.llr, ev.threshold)
    assert isolation_text(ev) == 'sprt (block test)'


def test_after_a_calibration_at_rest_the_block_test_measured_in_motion_finds_a_bias():
    """
    A boot at rest, then smooth turns: the block test re-measured in motion still finds a bias.

    scripts/boot_at_rest.py's imu4 case (4 co-aligned MEMS IMUs, 120 Hz, 0.1 deg/s, static 60
    s, a 30 s calibration at rest, then turns of 10 deg/s rms), seed 0, block_time 0.5 and
    kf_robust: the test holds no evidence until its window in motion ends (about 60.5-90.5 s),
    then a 3 sigma bias on imu3_gx from 120 s is isolated by the block test (1.99 s: its 4
    blocks; the per-sample test alone 2.16 s), nothing else, no event before.
    """
    boot = load_script(Path(__file__).resolve().parents[1] / 'scripts' / 'boot_at_rest.py',
                       'boot_at_rest')
    cfg, t, rows, faulty = boot.data('imu4', 0, 120.0, 125.0, 3.0, 0.5, {'kf_robust': True})
    mon = Monitor(cfg.geometry(), cfg.monitor_config())
    events, measured, ran = [], False, False
    for stamp, row in zip(t, rows):
        events += mon.update(float(stamp), row).events
        measured = measured or mon.block_measuring
        ran = ran or (measured and mon.block_statistic is not None)
    assert measured and ran  # the window in motion, then the test (the set left's waits again)
    first = events[0]
    assert first.sensor_name == 'imu3_gx' and first.test == 'block', events
    assert 120.0 < first.stamp <= 125.0
    assert {e.sensor_name for e in events if e.llr >= e.threshold} == {'imu3_gx'}, events


# ------------------------------------------------------------------ a synthetic flight
def _run(rec: Path, inject=(), end=None, **extra):
    params = {**rf._extra('default', False), **extra}
    return evaluate(rec, params, list(inject), fmt='ansfl_quad', end=end)


@pytest.fixture(scope='module')
def rough(tmp_path_factory) -> Path:
    """
    Return a 17 s synthetic flight, seed 2, with a large white vibration (Student-t(3), 5 deg/s).

    The noise estimated in its calibration is 7.1 deg/s: a 10 deg/s bias (7.5 deg/s on its
    parity component) is 1.2 sigma_p, where the per-sample test, designed for 6 sigma, gains
    nothing in expectation; the vibration is white, so a 0.5 s block mean has 1/sqrt(60) of
    its spread and the bias is several of the block means' sigma (after the 1.42 bound).
    """
    t, g, a = flight(FlightSpec(duration=17.0, seed=2, noise_std=5.0 * DEG))
    return write_csv(tmp_path_factory.mktemp('rough'), t, g, a)


def test_block_test_finds_a_bias_the_per_sample_test_cannot(rough):
    """
    10 deg/s on imu3_gx at 12 s: found within 5 s by the block test only.

    Not within 5 s without the block test (block_time 0 given: the per-sample test alone);
    within 5 s with it (0.5 s blocks; 4.0 s on this seed, at least 2 s by the bound), imu_3
    alone, and the healthy flight loses nothing; the event says the block test decided.
    Seeded: the outcome is one run's, not a rate.
    """
    bias = [f'imu3_gx:bias:12.0:{10 * DEG}']
    without = _run(rough, bias, block_time=0.0)  # the per-sample test alone
    assert rf.fault_outcome(without, 'imu3_gx', 12.0)['delay'] is None, without['isolations']
    healthy = _run(rough, block_time=0.5)
    assert healthy['isolations'] == [] and healthy['other_events'] == []
    r = _run(rough, bias, block_time=0.5)
    out = rf.fault_outcome(r, 'imu3_gx', 12.0)
    assert out['delay'] is not None and 2.0 <= out['delay'] <= 5.0, r['isolations']
    assert out['others'] == [] and r['other_events'] == []
    # the event names the test that decided and states its S against its B_b
    first = r['isolations'][0]
    assert first['test'] == 'block' and first['llr_over_b'] >= 1.0, first


def test_the_windows_trial_finds_a_bias_in_the_turns_after_a_ground_boot(tmp_path):
    """
    Ground boot, turns from 20 s, 5 m/s^2 on imu3_az from 26 s: the trial decides in the window.

    scripts/accel_hover.py's flight (4 co-aligned IMUs, arms of a 6 x 4 x 1 cm box configured
    as 0), seed 1, hover 0, the study's parameters with accel_block_time 0.5: the window
    starts 0.14 s into the turns and holds 16 blocks, so the bias starts inside it. Without
    the trial the test holds until the window's end (28.14 s), whose spread then holds the
    bias: not found by 31 s. With ``block_window_trial``: the block test isolates imu_3 within
    5 s (2.14 s on this seed: 11 clean blocks before it, 4 capped blocks), nothing before.
    Seeded: the outcome is one run's, not a rate.
    """
    hover = load_script(Path(__file__).resolve().parents[1] / 'scripts' / 'accel_hover.py',
                        'accel_hover')
    spec = FlightSpec(duration=40.0, seed=1, static_time=20.0, static_rate=0.0,
                      accel_vibration_std=hover.VIBRATION, accel_positions=hover.BOX,
                      max_rate=200.0 * DEG)
    rec = write_csv(tmp_path / 'boot', *flight(spec))
    bias = [f'imu3_az:bias:26.0:{rf.ACCEL_SIZE}']
    params = {**rf.USER, **rf.FLIGHT, 'accel_block_time': 0.5}
    without = evaluate(rec, params, bias, fmt='ansfl_quad', end=31.0)
    assert rf.fault_outcome(without, 'imu3_az', 26.0, accel=True)['delay'] is None
    r = evaluate(rec, {**params, 'block_window_trial': True}, bias, fmt='ansfl_quad', end=31.0)
    out = rf.fault_outcome(r, 'imu3_az', 26.0, accel=True)
    assert out['delay'] is not None and out['delay'] <= 5.0, r['accel_isolations']
    assert out['others'] == [], out
    first = r['accel_isolations'][0]
    assert first['test'] == 'block' and first['t'] > 26.0, first


# ------------------------------------------------------------------ a shared flight
@needs_shared
def test_shared_flight_block_test_finds_10_deg_s_on_horizontal_1():
    """
    Horizontal 1 (development): 10 deg/s on imu3_gx found within 5 s with block_time 0.5 s.

    Onset 12 s; missed by the defaults within 5 s (docs/results.md); found with the block
    test, imu_3 alone; the healthy flight keeps all four IMUs.
    """
    rec = SHARED / 'Horizontal' / 'path_1' / 'IMU_1.csv'
    healthy = _run(rec, block_time=0.5)
    assert healthy['isolations'] == [] and healthy['other_events'] == []
    r = _run(rec, [f'imu3_gx:bias:12.0:{10 * DEG}'], end=17.0, block_time=0.5)
    out = rf.fault_outcome(r, 'imu3_gx', 12.0)
    assert out['delay'] is not None and out['delay'] <= 5.0, r['isolations']
    assert out['others'] == []


@needs_shared
def test_shared_flight_yaw_calibration_never_saw_isolates_nothing():
    """
    Vertical 4 (held out), healthy, block_time 0.5 s: no isolation, no event.

    Its calibration's yaw rate stays under 2.5 deg/s, its monitoring reaches 5-13 deg/s: the
    z components' X is what the calibration left unknown, and its error (one constant over a
    block) reached 4-9 block sigmas on imu_4's z. Without the model term in the block mean's
    scale the block test isolated imu_4 at 25.0 s (the per-sample statistic at most 0.44 B).
    A regression check of that one flight (nothing is chosen on it); the figure is docs/
    results.md's held-out row.
    """
    rec = SHARED / 'Vertical' / 'path_4' / 'IMU_1.csv'
    healthy = _run(rec, block_time=0.5)
    assert healthy['isolations'] == [] and healthy['other_events'] == []


# ------------------------------------------------------------------ a slow healthy drift
def _drift_run(rate: float, drift: float, duration: float, seed: int) -> list:
    """
    Events of a core Monitor at rest (4 coaligned IMUs, white noise 0.2 deg/s, ``rate`` Hz).

    The flight study's parameters (10 s calibration, noise estimated, tracking 60 s) with
    ``block_time`` 0.5 s; from 12 s on, g3's bias ramps at ``drift`` rad/s per second.
    """
    cfg = FdiConfig.from_mapping({
        **rf.USER, 'sample_rate': rate, 'block_time': 0.5,
        'sensor_axes': np.tile(np.eye(3), (4, 1)).ravel().tolist(),
        'sensor_names': [f'g{i}' for i in range(12)],
        'sensor_topics': [f'/imu{i // 3}' for i in range(12)],
        'sensor_fields': ['x', 'y', 'z'] * 4, 'sensor_types': ['imu']})
    mon = Monitor(cfg.geometry(), cfg.monitor_config())
    rng = np.random.default_rng(seed)
    events = []
    n = int(duration * rate)
    x = rng.normal(0.0, 0.2 * DEG, (n, 12))
    t = np.arange(n) / rate
    x[:, 3] += drift * np.maximum(t - 12.0, 0.0)
    for s, row in zip(t, x):
        events += mon.update(float(s), row).events
    return events


def test_a_drift_the_bias_tracking_follows_isolates_nothing():
    """
    A ramp of a healthy gyro's bias that the tracking of b follows is not a fault.

    The tracking (an exponential mean over tau_t = 60 s) leaves a ramp of slope beta a lag
    beta tau_t, here 0.11 deg/s per minute x 1 min: about 2.5 block sigmas on g3's score
    (white 0.2 deg/s at 100 Hz: s_b ~ 0.2 / sqrt(50) x 1.36 = 0.038 deg/s, z = lag sqrt(V_jj)
    / s_b, V_jj = 3/4), just under the CUSUM's reference alpha / 2 = 3 sqrt(3/4) = 2.6: S
    rises on the blocks whose noise carries z over it and falls back. Were b's tracking
    stopped while a block statistic is over learn_gate B_b (B_b / 4: one block's largest
    step under the cap of that time), one such excursion would freeze the lag and the ramp
    would then add beta per second to the block mean until S reached B_b (with that gate this
    run isolated g3's IMU at 280 s; healthy imu4_gz's warm-up drift, about 0.1 deg/s per
    minute, was isolated so on the array recording exp_1). The per-sample test's reference,
    ~3 sigma_p ~ 0.5 deg/s, is far above the lag. Seeded: one run's outcome over 400 s (about
    780 blocks).
    """
    events = _drift_run(100.0, 0.11 * DEG / 60.0, 400.0, seed=5)
    assert events == [], [(e.stamp, e.sensor_name, e.reason) for e in events]


def test_the_windows_trial_scores_on_the_spread_of_its_blocks_and_keeps_its_design():
    """
    BlockMeanTest.trial: the scores of the noise remeasure would set from the same blocks.

    Seeded white block means of 3 x calibration's block noise (8 blocks): the trial's scores
    are those configure gives after remeasure on them (to rounding), its alpha_j and B_b the
    window's start's (no root found again), the block noise itself untouched (the window's
    end measures it); fewer than TRIAL_BLOCKS blocks change nothing, and quieter blocks than
    calibration's leave calibration's scores (never below its noise).
    """
    t, g = _calibrated(np.full(12, 2.0 * DEG))
    idx = np.arange(12)
    rest = t.block_noise.copy()
    scores0, alpha0, b0 = t.score_matrix, t.alpha.copy(), t.threshold
    rng = np.random.default_rng(3)
    means = (rng.normal(size=(8, 12)) * 3.0 * rest) @ g.projector.T
    assert not t.trial(means[:TRIAL_BLOCKS - 1], idx, g.projector)
    np.testing.assert_array_equal(t.score_matrix, scores0)
    assert t.trial(0.01 * means, idx, g.projector)  # quieter than rest: rest's stands
    np.testing.assert_allclose(t.score_matrix, scores0, rtol=1e-9, atol=1e-9)
    assert t.trial(means, idx, g.projector)
    trial_scores = t.score_matrix
    np.testing.assert_array_equal(t.alpha, alpha0)
    assert t.threshold == b0
    np.testing.assert_array_equal(t.block_noise, rest)  # the window's end measures it
    t.remeasure(means, idx, g.projector)
    t.configure(idx, g.projector, True)
    np.testing.assert_allclose(trial_scores, t.score_matrix, rtol=1e-9, atol=1e-12)
    assert np.all(t.block_noise > 2.0 * rest)  # 3 x the spread, bound above over 7 dof
