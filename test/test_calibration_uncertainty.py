"""
The test is scaled by what calibration left unknown (Monitor._test_scale).

A vehicle that stands still while the two-stage KF calibrates gives it no way to learn
the misalignment (X w = 0 at rest). Without the scaling, the first manoeuvre turns the
unlearned misalignment (5e-4 rad x 10 deg/s ~ 25 sigma_p at 1 deg/h noise) into false
isolations of healthy gyros; with it, the test loses sensitivity instead, and says so.
"""
from dataclasses import dataclass

import numpy as np
import pytest
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.monitor import Monitor
from redundant_imu_fdi.sim import simulate, SmoothRandom, table1_errors


@dataclass(frozen=True)
class RestThenMove:
    rest: float
    move: SmoothRandom

    def rate(self, t):
        t = np.asarray(t, float)
        return np.where((t < self.rest)[..., None], 0.0, self.move.rate(t))


def _run(trajectory, seed, until_first_event=False, **overrides):
    """Return the events and the monitoring epochs' sensitivities (until_first_event: to one)."""
    cfg = FdiConfig.defaults()
    g = cfg.geometry()
    sim = simulate(
        g,
        120.0,
        cfg.sample_rate,
        trajectory,
        errors=table1_errors(g, np.random.default_rng(seed)),
        seed=seed,
    )
    mon = Monitor(g, cfg.monitor_config(**overrides))
    events, sens = [], []
    for t, row in zip(sim.t, sim.measurements):
        r = mon.update(float(t), row)
        events += r.events
        if r.mode.value == 'monitoring':
            sens.append(mon.sensitivity)
        if events and until_first_event:
            break
    return events, np.array(sens)


@pytest.mark.parametrize('seed', [1, 2])
def test_calibration_at_rest_gives_no_false_isolation_and_reports_low_sensitivity(seed):
    rest = RestThenMove(35.0, SmoothRandom(seed=seed))  # calibration (30 s) entirely at rest
    unscaled, _ = _run(rest, seed, until_first_event=True, calibration_covariance=False)
    assert unscaled, 'the scenario must provoke false isolations without the scaling'
    events, sens = _run(rest, seed)
    assert events == []
    # moving at ~10 deg/s with the misalignment unknown (prior 2e-3): sigma_e >> sigma_p
    assert sens.min() < 0.1


@pytest.mark.parametrize('seed', [1, 2])
def test_calibration_in_motion_keeps_full_sensitivity(seed):
    events, sens = _run(SmoothRandom(seed=seed), seed)
    assert events == []
    # 30 s of motion pins X and b to well under sigma_p: the scale stays ~1 (measured
    # >= 0.98 on such runs; 0.95 leaves room for other seeds)
    assert sens.min() > 0.95
