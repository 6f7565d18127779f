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
"""
from four_dots import four_dots_config
import numpy as np
import pytest
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.monitor import Monitor
from redundant_imu_fdi.sim.flight import flight, FlightSpec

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
