"""
cli/results_real.py pieces that need no recording.

The rest stretch that places the injected fault, the missing-source note, the "before" parameters
(the paper's model with the user's parameters), the accelerometers' row with and without its
injection run.
"""
from __future__ import annotations

import numpy as np

from redundant_imu_fdi.cli import results_real as rr
from redundant_imu_fdi.config import FdiConfig


def test_rest_onset_is_the_first_long_enough_still_stretch_after_calibration():
    t = np.arange(0.0, 200.0, 0.016)
    rate = np.full(t.size, 1.0)
    rate[(t >= 10) & (t < 40)] = 0.01  # still, but it starts before calibration ends (30 s)
    rate[(t >= 50) & (t < 65)] = 0.01  # still for 15 s only: too short
    rate[(t >= 80) & (t < 120)] = 0.03  # the one
    rate[(t >= 150) & (t < 190)] = 0.0
    assert abs(rr.rest_onset(t, rate, after=45.0) - 80.0) < 0.02
    # from 30 s the first stretch has only 10 s left: skipped
    assert abs(rr.rest_onset(t, rate, after=30.0) - 80.0) < 0.02
    assert abs(rr.rest_onset(t, rate, after=0.0) - 10.0) < 0.02
    assert rr.rest_onset(t, np.full(t.size, 0.2), after=0.0) is None


def test_missing_recordings_leave_a_note_not_an_error(tmp_path):
    text = rr.section(tmp_path / 'nowhere', tmp_path)
    assert '## Real recordings' in text and 'not found' in text and 'skipped' in text
    assert not list(tmp_path.glob('*.png'))


def test_before_is_the_paper_model_with_the_user_parameters():
    extra = rr.before_extra()
    cfg = FdiConfig.paper(**extra)
    assert cfg.noise_std[0] == 3.49e-3 and cfg.kf_x_std == 0.02 and cfg.kf_bias_std == 0.05236
    paper = FdiConfig.paper()
    assert (cfg.tracking_time, cfg.motion_model, cfg.kf_tau) == (
        paper.tracking_time,
        False,
        paper.kf_tau,
    )
    # the row runs on the node's defaults with these --set: the paper model has no
    # low-frequency test, whatever the default's block_time
    assert extra['block_time'] == paper.block_time == 0.0
    # the printed command sets the same values
    cmd = rr.before_command('REC')
    for k in extra:
        assert f'--set {k}=' in cmd


def _accel_study(injected, run: bool = True) -> dict:
    healthy = {'accel_max_stat_over_b': {'imu1_ax': 0.2, 'imu5_ax': 0.4},
               'accel_motion_coefficients': [0.01, 0.002], 'accel_isolations': [],
               'accel_other_events': [], 'accel_threshold': 12.5, 'accel_held_epochs': 3,
               'accel_saturated_samples': 0}
    return {'name': 'rec', 'onset': 49.4, 'healthy': healthy,
            'accel': {'injected': injected, 'inject_run': run}}


def test_accel_row_gives_the_injection_outcome_or_that_it_was_not_run():
    f = {'delay_s': 1.25, 'with_it': ['imu5_ay'], 'gyros_with_it': ['imu5_gx'], 'others': []}
    row = rr._accel_row(_accel_study(f))
    assert row.count('|') == 10 and '| 0.400 (imu5_ax) | none |' in row
    assert row.endswith('| from 49.4 s: 1.25 s; with it imu5_ay, imu5_gx; other isolations none |')
    missed = rr._accel_row(_accel_study({'delay_s': None}))
    assert missed.endswith('| from 49.4 s: not isolated |')
    assert rr._accel_row(_accel_study(None, run=False)).endswith('| not run with --quick |')
