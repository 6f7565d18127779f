"""
The lag term (core/lag.py): each sensor's apparent delay on the angular acceleration.

Four co-aligned IMUs: a lag common to the sensors of one axis moves no parity, so the
estimates are compared after removing each axis's mean (the least-norm solution has it 0).
"""
from __future__ import annotations

import math

from four_dots import four_dots_config, OFFSETS, RATE, run_beside_the_core
import numpy as np
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.lag import LagTerm
from redundant_imu_fdi.core.monitor import Monitor
from redundant_imu_fdi.fast.monitor import not_covered
from redundant_imu_fdi.sim.flight import flight, FlightSpec

DEG = math.pi / 180.0


def _relative(tau: np.ndarray) -> np.ndarray:
    """(4, 3) lags of four co-aligned IMUs less each axis's mean (the observable part)."""
    t = np.asarray(tau, float).reshape(4, 3)
    return t - t.mean(axis=0)


def test_least_squares_recovers_the_lags_of_exact_parities():
    """
    Parities built as -V (g o tau) + noise: tau back to 1 % in the observable subspace.

    Regressors known exactly here (no differencing noise): the fit is unbiased, and the
    noise (1e-3 of the lag term's rms) leaves an error far below 1 %; the stated std covers
    the error (within 5 std).
    """
    rng = np.random.default_rng(7)
    geo = Geometry(np.tile(np.eye(3), (4, 1)))
    lag = LagTerm(1.0 / RATE)
    lag.configure(geo)
    tau = np.repeat(np.array(OFFSETS)[:, None], 3, axis=1).ravel()
    for _ in range(2000):
        g = geo.axes @ rng.normal(0.0, 5.0, 3)  # rad/s^2 on each sensor's axis
        ps = -geo.projector @ (g * tau)
        ps = ps + geo.projector @ rng.normal(0.0, 1e-3 * float(np.sqrt(np.mean(ps**2))), 12)
        lag.g = g
        lag.learn(ps, ps + lag.correction())
    lag.solve()
    err = _relative(lag.tau) - _relative(tau)
    assert np.abs(err).max() <= 0.01 * np.abs(_relative(tau)).max()
    assert np.all(np.abs(err).ravel() <= 5.0 * np.sqrt(lag.tau_var) + 1e-9)
    # least-norm: no lag common to an axis's sensors (it is not observable)
    assert np.abs(lag.tau.reshape(4, 3).sum(axis=0)).max() < 1e-9


def _run(rates: np.ndarray, t: np.ndarray, lag_model: bool, onset: float):
    """(first isolation's delay after onset or None, its sensor, the lag estimate at onset)."""
    cfg = four_dots_config()
    mon = Monitor(cfg.geometry(), cfg.monitor_config(lag_model=lag_model))
    at_onset = None
    for s, x in zip(t, rates):
        if at_onset is None and s >= onset:
            at_onset = mon.lag_estimate
        for ev in mon.update(float(s), x).events:
            return float(s) - onset, ev.sensor_name, at_onset
    return None, None, at_onset


def test_synthetic_unsynchronised_flight_lags_converge_and_bias_is_found_sooner():
    """
    Four IMUs 0, +15, -10, +25 ms late (sim/flight.py), 0.5 deg/s noise, calibrated in flight.

    By 12 s (2 s after a calibration that started moving) the learned lags match the
    injected ones within 45 % + 1 ms, each with its sign. Why so wide: the regressor is the
    differenced fused rate, whose noise attenuates a least-squares slope by var(signal) /
    (var(signal) + var(noise)) (13 % at 30 s, measured with and without the noise), the
    first-order expansion of a 25 ms delay on the 0.45 s sinusoid loses 4 %, and the first
    seconds of the fit meet a filter that has not converged (35 % low at 12 s, 14 % at 30 s).
    A 10 deg/s bias on g6 (imu 2, x) from 12 s: isolated, its IMU only, within 5 s with the
    term, and not sooner (here: not within 5 s) without it, where the motion-aware variance
    charges the lags' deviation as model error.
    """
    spec = FlightSpec(duration=17.0, seed=4, offsets=OFFSETS, noise_std=0.5 * DEG)
    t, g, _ = flight(spec)
    rates = g.reshape(t.size, 12).copy()
    onset = 12.0
    rates[t >= onset, 6] += 10.0 * DEG
    delay, name, est = _run(rates, t, True, onset)
    assert est is not None
    true = _relative(np.repeat(np.array(OFFSETS)[:, None], 3, axis=1))
    err = np.abs(_relative(est[0]) - true)
    assert np.all(err <= 0.45 * np.abs(true) + 1e-3), err
    assert np.all(np.sign(_relative(est[0])) == np.sign(true))
    assert delay is not None and delay <= 5.0 and name in ('g6', 'g7', 'g8')
    base, _, none = _run(rates, t, False, onset)
    assert none is None
    assert base is None or base > delay


def test_compiled_monitor_leaves_the_lag_term_to_the_core():
    """lag_model is outside the kernel: every epoch, calibration included, runs in the core."""
    cfg = four_dots_config()
    mc = cfg.monitor_config(lag_model=True)
    assert 'lag_model' in not_covered(mc)
    assert not_covered(cfg.monitor_config()) == ''
    fast, core = run_beside_the_core(cfg, mc)
    np.testing.assert_array_equal(fast.lag_estimate[0], core.lag_estimate[0])
