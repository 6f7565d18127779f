"""
The learning KF with each sensor's clock lag as a state beside X (``learn_lag``).

core/kalman.py LagKalmanFilter: p = C x - V (g o tau) + b + V nu, g = H w_dot. Four co-aligned
IMUs: a lag common to an axis's sensors moves no parity, so lags are compared after removing
each axis's mean (the filter's estimate has it 0: those directions keep their zero-mean prior).
"""
from __future__ import annotations

import math
from pathlib import Path

from four_dots import four_dots_config
import numpy as np
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.kalman import LagKalmanFilter, TwoStageKalmanFilter
from redundant_imu_fdi.core.lag import LEARN_LAG_STD, RateSlope
from redundant_imu_fdi.core.monitor import Monitor
from redundant_imu_fdi.fast.monitor import not_covered
from redundant_imu_fdi.sim.flight import flight, FlightSpec
from script_loader import load_script

RATE = 120.0
DT = 1.0 / RATE
DEG = math.pi / 180.0
SIGMA = 0.1 * DEG  # rad/s, MEMS white noise per sample
#: s: the IMUs' clock lags (the sim's four-DOT offsets)
TAU = np.repeat([0.0, 0.015, -0.010, 0.025], 3)


def _four() -> Geometry:
    return Geometry(np.tile(np.eye(3), (4, 1)))


def _take_off(duration: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """Rates and their exact slope (n, 3): each axis rises smoothly from rest (w_dot ~ w)."""
    t = np.arange(0.0, duration, DT)
    amp, rise = np.array([1.5, -1.0, 2.0]), np.array([0.8, 1.1, 1.4])
    x = np.clip(t[:, None] / rise, 0.0, 1.0)
    return amp * (3 * x**2 - 2 * x**3), amp * 6 * x * (1 - x) / rise


def _learn(kf, geo: Geometry, x_true: np.ndarray, seed: int, lag: bool):
    """Step ``kf`` on the take-off's parities X w - V (H w_dot o TAU) + V nu."""
    rng = np.random.default_rng(seed)
    v = geo.projector
    for w, a in zip(*_take_off()):
        p = x_true @ w - v @ ((geo.axes @ a) * TAU) + v @ rng.normal(0.0, SIGMA, geo.m)
        if lag:
            kf.step(p, w, rate_dot=a)
        else:
            kf.step(p, w)
    return kf


def _x_error_d2(kf, x_true: np.ndarray) -> float:
    """Mahalanobis distance^2 of X's error under the filter's own covariance (range(V))."""
    e = (kf.X - x_true).ravel()
    p = kf.P[: e.size, : e.size]
    return float(e @ np.linalg.pinv(p, rcond=1e-10, hermitian=True) @ e)


def test_lag_filter_keeps_a_take_off_lag_out_of_x():
    """
    A take-off (the rate rising from rest, w_dot following w): the lag filter learns X and tau.

    The plain filter takes the lag for X. X's error against the filter's own covariance: chi2
    of rank 27 (X in range(V), 9 x 3) for the lag filter, so under 3 x 27 holds with margin
    (seed 3 gives 20); the plain filter's is orders beyond it (1.7e5). The relative lags back
    within 2 ms (the noise leaves 0.7 ms), and none common to an axis (least-norm).
    """
    geo = _four()
    rng = np.random.default_rng(3)
    x_true = geo.projector @ rng.normal(0.0, 2e-3, (12, 3))
    plain = _learn(TwoStageKalmanFilter(geo, np.full(12, SIGMA), DT), geo, x_true, 4, False)
    lagged = _learn(LagKalmanFilter(geo, np.full(12, SIGMA), DT), geo, x_true, 4, True)
    assert _x_error_d2(lagged, x_true) < 3 * 27
    assert _x_error_d2(plain, x_true) > 100 * 27
    rel = lagged.lag.reshape(4, 3)
    true = TAU.reshape(4, 3) - TAU.reshape(4, 3).mean(axis=0)
    assert np.abs(rel - true).max() < 2e-3
    assert np.abs(rel.sum(axis=0)).max() < 1e-9


def test_lag_filter_without_a_regressor_is_the_two_stage_filter():
    """From a stepped filter, no w_dot: X, b and their covariance as the plain filter's."""
    geo = _four()
    rng = np.random.default_rng(5)
    plain = TwoStageKalmanFilter(geo, np.full(12, SIGMA), DT)
    for _ in range(50):
        plain.step(rng.normal(0.0, SIGMA, 12), rng.normal(0.0, 0.5, 3))
    lagged = LagKalmanFilter.from_filter(plain, LEARN_LAG_STD)
    for _ in range(200):
        p, w = rng.normal(0.0, SIGMA, 12), rng.normal(0.0, 0.5, 3)
        plain.step(p, w)
        lagged.step(p, w)
    np.testing.assert_allclose(lagged.x, plain.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(lagged.b, plain.b, rtol=0, atol=1e-15)
    np.testing.assert_allclose(lagged.P, plain.P, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(lagged.lag, np.zeros(12))
    np.testing.assert_allclose(lagged.lag_cov, LEARN_LAG_STD**2 * np.eye(12), rtol=1e-12)


def test_lag_filter_transfer_maps_x_and_b_as_the_plain_filter_and_keeps_the_lags():
    """An isolation: X, b as the two-stage transfer of the same [X; b]; tau' = tau[keep]."""
    geo = _four()
    rng = np.random.default_rng(6)
    x_true = geo.projector @ rng.normal(0.0, 2e-3, (12, 3))
    kf = _learn(LagKalmanFilter(geo, np.full(12, SIGMA), DT), geo, x_true, 7, True)
    keep = list(range(3, 12))
    new_geo = Geometry(geo.axes[keep])
    moved = kf.transfer(keep, new_geo)
    plain = TwoStageKalmanFilter(geo, kf.noise_std, DT)
    plain._set_augmented(np.r_[kf.x, kf.b], kf.P)
    ref = plain.transfer(keep, new_geo)
    assert isinstance(moved, LagKalmanFilter)
    np.testing.assert_allclose(moved.x, ref.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(moved.b, ref.b, rtol=0, atol=1e-12)
    np.testing.assert_allclose(moved.P, ref.P, rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(moved.lag, kf.lag[keep], rtol=0, atol=1e-12)
    np.testing.assert_allclose(moved.lag_cov, kf.lag_cov[np.ix_(keep, keep)], rtol=1e-9,
                               atol=1e-18)


def test_rate_slope_spans_its_time_and_restarts_after_a_gap():
    """w_dot over SLOPE_TIME (6 epochs at 120 Hz): exact on a ramp; 0 again after forget()."""
    s = RateSlope(DT)
    assert s.span == 6
    for k in range(10):
        v = s.update(np.array([0.1, -0.2, 0.3]) * k * DT, DT)
    np.testing.assert_allclose(v, [0.1, -0.2, 0.3], rtol=1e-12)
    s.forget()
    np.testing.assert_array_equal(s.update(np.ones(3), DT), np.zeros(3))


def test_learn_lag_is_covered_by_the_kernel():
    """The compiled Monitor runs learn_lag's epochs (test_fast_equivalence.py: per element)."""
    cfg = four_dots_config()
    assert not_covered(cfg.monitor_config(learn_lag=True)) == ''
    assert not_covered(cfg.monitor_config()) == ''


def test_rate_slope_is_what_the_list_of_its_last_rates_gives():
    """
    The fixed arrays give what the last span + 1 rates and their intervals give, after gaps too.

    Uneven intervals (a jittered clock) and two restarts (dt 0 and negative): the slope is
    (w_k - w_{k-N}) / (sum of the intervals in order), the reference recomputed from lists.
    """
    rng = np.random.default_rng(4)
    s = RateSlope(DT)
    rates, dts = [], []
    for k in range(40):
        dt = 0.0 if k in (11, 25) else (-DT if k == 30 else DT * (1 + 0.2 * rng.standard_normal()))
        w = rng.standard_normal(3)
        if rates and not dt > 0:
            rates, dts = [], []
        rates.append(w)
        if len(rates) > 1:
            dts.append(dt)
        if len(rates) > s.span + 1:
            del rates[0], dts[0]
        span = sum(dts)
        want = (rates[-1] - rates[0]) / span if span > 0 else np.zeros(3)
        np.testing.assert_array_equal(s.update(w, dt), want)


def _boot():
    return load_script(Path(__file__).resolve().parents[1] / 'scripts' / 'boot_at_rest.py',
                       'boot_at_rest')


def test_boot_at_rest_take_off_with_learn_lag_no_healthy_alarm_and_the_bias_found():
    """
    scripts/boot_at_rest.py --case flight --tail-dof 1000 --burst-rate 0, seed 7, the defaults.

    Near-Gaussian noise, four IMUs 0 / +4 / -3 / +6 ms late, 60 s at rest then the synthetic
    flight: the learning KF without the lag state took the take-off's lag for X and isolated a
    healthy imu_4 at 68.4 s; with ``learn_lag`` nothing healthy is isolated over the 210 s run
    and 10 deg/s on imu3_gx from 200 s is isolated within 5 s (0.49 s measured).
    """
    boot = _boot()
    cfg, t, rows, _ = boot.data('flight', 7, 200.0, 210.0, 10.0, 0.0, {},
                                tail_dof=1000.0, burst_rate=0.0)
    mon = Monitor(cfg.geometry(), cfg.monitor_config())
    before = []
    for stamp, row in zip(t[t < 70.0], rows[t < 70.0]):
        before += [e.sensor_name for e in mon.update(float(stamp), row).events]
    assert before[:1] == ['imu4_gz'], before
    r = boot.run('flight', 7, 0.0, 200.0, 10.0, 10.0, {'learn_lag': True}, tail_dof=1000.0,
                 burst_rate=0.0)
    assert r.healthy == [] and r.stat < 1.0, r.events
    assert r.delay <= 5.0, r.events


def test_stored_calibration_and_an_isolation_while_learning_with_the_lag():
    """
    The lag filter's [X; b] is what a calibration stores; a reconfiguration carries the lags.

    The boot-at-rest flight to 61.5 s (learning): the stored state loads into a new Monitor (its
    learning KF again a lag filter, the lag at its prior) with the same X; imu_1 isolated from
    outside, the KF of the 9 sensors left keeps its lag states and learns on (to 80 s: no event).
    """
    boot = _boot()
    cfg, t, rows, _ = boot.data('flight', 7, 200.0, 210.0, 10.0, 0.0, {'learn_lag': True},
                                tail_dof=1000.0, burst_rate=0.0)
    mon = Monitor(cfg.geometry(), cfg.monitor_config())
    for stamp, row in zip(t[t < 61.5], rows[t < 61.5]):
        mon.update(float(stamp), row)
    assert isinstance(mon.kalman, LagKalmanFilter) and mon.compensator.learning
    other = Monitor(cfg.geometry(), cfg.monitor_config())
    other.load_calibration(mon.calibration_state())
    assert isinstance(other.kalman, LagKalmanFilter)
    np.testing.assert_allclose(other.kalman.X, mon.kalman.X, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(other.kalman.lag, np.zeros(12))
    lag = mon.kalman.lag.copy()
    mon.isolate_group([0, 1, 2], 'persisted', 61.5)
    assert isinstance(mon.kalman, LagKalmanFilter) and mon.kalman.m == 9
    np.testing.assert_allclose(mon.kalman.lag, lag[3:], rtol=0, atol=1e-15)
    later = (t >= 61.5) & (t < 80.0)
    events = [e for s, r in zip(t[later], rows[later]) for e in mon.update(float(s), r).events]
    assert events == []


def test_bursts_at_rest_after_the_calibration_do_not_teach_the_lag():
    """
    A boot at rest with the FlightSpec's bursts (25 deg/s, 3 samples) and t(3) noise, to 59 s.

    After the calibration (30 s) the learning runs; a burst on one gyro moves the fused rate
    past REST_SIGMA, so its epochs count as visible and the KF steps on them. At rest w_dot is
    0 and the slope is the burst's own difference: the lag regressor is 0 there (RateSlope), so
    the lag states keep their prior mean 0 (exactly: no gain). With the slope as the regressor
    a lag of 68 ms came from one such epoch here (seeds 0-2: 47-103 ms; the prior's std 20 ms),
    and on the 210 s flight of seed 7 the take-off then taught X that lag.
    """
    boot = _boot()
    cfg = boot.four_imus(learn_lag=True, kf_robust=True, learn_rise=True)
    t, g, _ = flight(FlightSpec(duration=59.0, static_time=60.0, seed=7))
    mon = Monitor(cfg.geometry(), cfg.monitor_config())
    for stamp, row in zip(t, g.reshape(t.size, 12)):
        mon.update(float(stamp), row)
    assert isinstance(mon.kalman, LagKalmanFilter) and mon.compensator.learning
    assert mon.compensator.revision > 0  # the bursts' epochs were stepped on
    np.testing.assert_array_less(np.abs(mon.kalman.lag), 1e-3)


def test_rate_slope_regressor_needs_a_window_in_motion():
    """The regressor is the slope once every rate of a full window moved, else 0."""
    s = RateSlope(DT)
    for k in range(s.span + 1):
        s.update(np.array([0.1, 0.0, 0.0]) * k, DT, moving=k != 0)
    np.testing.assert_array_equal(s.regressor, np.zeros(3))
    s.update(np.array([0.1, 0.0, 0.0]) * (s.span + 1), DT, moving=True)
    np.testing.assert_allclose(s.regressor, [0.1 / DT, 0.0, 0.0], rtol=1e-12)
