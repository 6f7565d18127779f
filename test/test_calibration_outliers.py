"""
A calibration at rest with heavy-tailed noise and bursts leaves X within its own covariance.

At rest the fused rate is noise: a Student-t sample or a burst on one gyro enters the parity
and the rate (the KF's regressor) at once, X w then fits it, and the Gaussian update shrank
the covariance as if X had been seen. With ``kf_robust`` the calibration KF's update is
robust (core/kalman.py: an innovation beyond its 1 - 1e-4 chi2 quantile weighed as one at it).
Four co-aligned IMUs of sim/flight.py at rest for the 30 s calibration, with its noise
(t(3), scale 1.5 deg/s, 0.5 bursts of 25 deg/s per s) and no scale or misalignment error,
so the true X is 0 (the clock offsets act only through motion): X_i^T W_i,X^-1 X_i per
parity component is chi2(3) if W is honest.

The KF that learns X after a calibration at rest (core/compensator.py) is robust with it: a
robust calibration that ends in the first motion weighs those epochs down, X's covariance
stays wide there, and a Gaussian learning step then took a jerk's unmodelled residual for X
at the full gain of that covariance (the array recording that boots at rest, then turns).
"""
from pathlib import Path

from four_dots import four_dots_config
import numpy as np
import pytest
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.compensator import Compensator
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.kalman import KalmanConfig, TwoStageKalmanFilter
from redundant_imu_fdi.core.monitor import Monitor
from redundant_imu_fdi.sim.flight import flight, FlightSpec
from script_loader import load_script

DEG = np.pi / 180.0

IMUS = 4


def _d2(cfg: FdiConfig, seed: int) -> np.ndarray:
    """X_i^T W_i,X^-1 X_i per component at the end of a 30 s calibration at rest."""
    t, g, _ = flight(FlightSpec(duration=30.5, static_time=60.0, seed=seed, scale_std=0.0,
                                misalignment_std=0.0))
    mon = Monitor(cfg.geometry(), cfg.monitor_config())
    calibrated = False
    for stamp, row in zip(t, g.reshape(t.size, 3 * IMUS)):
        if mon.update(float(stamp), row).calibrated:
            calibrated = True
            break
    assert calibrated
    comp = mon.compensator
    return np.array([x @ np.linalg.solve(w[:3, :3], x) for x, w in zip(comp.X, comp.W)])


@pytest.mark.parametrize('seed', [0, 1, 2, 3])
def test_calibration_at_rest_with_outliers_keeps_x_within_its_covariance(seed):
    """
    With ``kf_robust`` the mean d2 stays near 3; with the Gaussian update (the default) not.

    Honest: each d2 a chi2(3) draw, mean 3; the 12 components span 9 directions, so their
    mean varies by about sqrt(2 * 3 / 3) = 1.4: 6 is 2 of that over. Measured, seeds 0-5:
    mean 1.6-4.7 (largest component 4.2-15.7); with the Gaussian update 9.0-16.7 (37-69).
    """
    cfg = four_dots_config(calibration_time=30.0)  # the node's default calibration
    robust = _d2(cfg.replace(kf_robust=True), seed)
    gaussian = _d2(cfg, seed)
    assert robust.mean() < 6.0 <= gaussian.mean(), (robust, gaussian)


def _learned_d2(seed: int, robust: bool) -> np.ndarray:
    """
    X_i^T W_i,X^-1 X_i error per component after a calibration at rest and 0.67 s of learning.

    Four co-aligned IMUs at 120 Hz, MEMS errors (scale / misalignment 3e-3, bias 0.5 deg/s),
    0.1 deg/s Gaussian noise; 10 s at rest calibrate the KF (the node's priors), so the learning
    starts (core/compensator.py); then smooth turns of about 1 rad/s, the 21st epoch carrying
    30 sigma_p more on gyro 5's parity (what a jerk puts there through a clock's lag). The
    learning step is the Compensator's, with no statistic rising (evidence 0: the test's
    motion-aware variance covered the residual, its R does not); the snapshot after epoch 80,
    the KF having stepped on epoch 20 (learn_delay 60 epochs).
    """
    rng = np.random.default_rng(seed)
    g = Geometry.from_axes(np.tile(np.eye(3), (4, 1)))
    m, v, dt, noise = g.m, g.projector, 1.0 / 120.0, 0.1 * DEG
    err = rng.normal(0.0, 3e-3, (m, 3))
    bias = rng.normal(0.0, 0.5 * DEG, m)
    kf = TwoStageKalmanFilter(g, np.full(m, noise), dt,
                              KalmanConfig(x_std=0.05, bias_std=0.1, robust=robust))
    comp = Compensator(dt, 60.0, True, evidence_steps=60.0, floor_steps=240.0)
    comp.setup(g, np.full(m, noise), kf)
    spike = 30.0 * g.parity_std(np.full(m, noise))[5]
    for _ in range(1200):  # at rest
        x = (g.axes + err) @ np.zeros(3) + bias + rng.normal(0.0, noise, m)
        comp.calibrate(v @ x, g.pinv @ x, 0.0)
    comp.start_tracking()
    assert comp.learning
    t = np.arange(81) * dt
    rates = np.c_[1.5 * np.sin(np.pi * t), np.sin(0.6 * np.pi * t + 1.0),
                  0.8 * np.cos(0.8 * np.pi * t)]
    for k, wt in enumerate(rates):
        x = (g.axes + err) @ wt + bias + rng.normal(0.0, noise, m)
        if k == 20:
            x[5] += spike
        w, p = g.pinv @ x, v @ x
        comp.visible(w)
        comp.learn(comp.modified(p, w), True, p, w, 0.0, 0.0)
    e = comp.X - v @ err
    return np.array([d @ np.linalg.solve(w[:3, :3], d) for d, w in zip(e, comp.W)])


@pytest.mark.parametrize('seed', [0, 1, 2, 3])
def test_robust_learning_after_a_calibration_at_rest_weighs_an_outlier_down(seed):
    """
    With ``kf_robust`` the learning KF's steps are robust too: mean d2 near 3 after the spike.

    Honest: as above, the mean of 12 chi2(3) draws over 9 directions varies by about 1.4, so 6
    is 2 of that over. Measured, seeds 0-5: 1.5-3.4 robust; Gaussian learning (the default, and
    kf_robust before its learning was robust) 9.6-16.2, the spiked component 68-123.
    """
    robust = _learned_d2(seed, True)
    gaussian = _learned_d2(seed, False)
    assert robust.mean() < 6.0 <= gaussian.mean(), (robust, gaussian)


def _take_off_events(robust: bool, until: float) -> list:
    """Return the events of boot_at_rest.py's heavy-tailed flight, seed 7, up to ``until``."""
    boot = load_script(Path(__file__).resolve().parents[1] / 'scripts' / 'boot_at_rest.py',
                       'boot_at_rest')
    cfg, t, rows, _ = boot.data('flight', 7, 200.0, 210.0, 10.0, 0.0, {'kf_robust': robust})
    mon = Monitor(cfg.geometry(), cfg.monitor_config())
    events = []
    for stamp, row in zip(t[t < until], rows[t < until]):
        events += mon.update(float(stamp), row).events
    return events


def test_robust_update_clears_the_heavy_tailed_take_off():
    """
    A boot at rest, heavy tails (t(3), bursts), then a take-off at 60 s: no healthy IMU lost.

    The flight of ``scripts/boot_at_rest.py --case flight``, seed 7 (docs/results.md "Boot at
    rest, then motion"): with the Gaussian update the calibration at rest learned X from the
    outliers and imu_3 was isolated at 61.1 s, the learning KF not yet stepped once; with
    ``kf_robust`` (its learning robust as well) nothing to 75 s.
    """
    gaussian = _take_off_events(False, 62.0)
    assert [e.sensor_name[:4] for e in gaussian if e.sensor_index >= 0][:1] == ['imu3'], gaussian
    assert _take_off_events(True, 75.0) == []
