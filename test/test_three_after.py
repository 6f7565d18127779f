"""
The three IMUs left after an isolation: their noise is the one a calibration of them alone finds.

Four co-aligned IMUs (12 gyros) of which imu_1 and imu_2 share an error (a common mount's
vibration): the per-sensor split of the four-IMU parity (core/noise.py) cannot tell a shared
error from noise that nobody has, and gives both less than either shows among three. After
imu_1's isolation the Monitor estimates the noise of the set left again from the calibration's
epochs projected onto it (core/noise.py ``subset_noise``). Synthetic, seeded; one test on a
development flight of ../shared (skipped without it).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from redundant_imu_fdi.cli import results_flight as rf
from redundant_imu_fdi.cli.realdata import evaluate
from redundant_imu_fdi.core.geometry import Geometry
from shared_error_pair import CAL, DEG, errors, feed, monitor, RATE, rate

SHARED = Path(__file__).resolve().parents[1] / '..' / 'shared' / 'realdata' / 'ansfl_quad'


def test_the_set_left_runs_on_the_noise_its_own_calibration_finds():
    """
    After imu_1's isolation, imu_2-4's noise is the three-IMU calibration's, not the split's.

    Among four the split finds one level for all twelve gyros (4.5 deg/s: imu_2's shared
    error shows as 1/2 of itself in its parity, against 3/4 for its own); among three imu_2
    shows 6.3-7.4 deg/s and imu_3, imu_4 2.1-2.3. Before this change the set left kept the
    four-IMU values, and imu_2's scaled parity then had an rms of about 1.6 where the set's
    own calibration gives 1.15 (both calibrations absorb some noise into X and b, so neither
    is 1). The two estimates come from the same epochs (V' S p is the three-IMU parity
    exactly) but two KFs (four and three IMUs), so two compensations: 3 % apart at most here.
    The rms is over the 2400 epochs after the isolation, 3 channels (standard error ~1 %).
    """
    n = int((CAL + 22.0) * RATE)
    t = np.arange(n) / RATE
    e = errors(n, seed=7)
    m = np.tile(rate(t), 4) + e
    four, three = monitor((0, 1, 2, 3)), monitor((1, 2, 3))
    k_iso = int((CAL + 2.0) * RATE)
    assert feed(four, t[:k_iso], m[:k_iso]) == []
    split = four.noise_std[3:]
    events = four.isolate_group([0, 1, 2], 'persisted', float(t[k_iso]))
    assert [ev.sensor_name for ev in events] == ['imu1_gx', 'imu1_gy', 'imu1_gz']
    feed(three, t[:k_iso], m[:k_iso, 3:])
    np.testing.assert_allclose(four.noise_std[3:], three.noise_std, rtol=0.03)
    # what the test then sees on imu_2's channels: its parity over sigma_p of each noise
    g3 = Geometry.from_axes(np.tile(np.eye(3), (3, 1)))
    p = e[k_iso:, 3:] @ g3.projector[:3].T

    def rms(noise: np.ndarray) -> float:
        return float(np.sqrt(np.mean((p / g3.parity_std(noise)[:3]) ** 2)))

    assert rms(four.noise_std[3:]) == pytest.approx(rms(three.noise_std), rel=0.03)
    assert rms(four.noise_std[3:]) < 0.8 * rms(split)


def test_a_fault_among_the_three_left_is_still_isolated():
    """
    After imu_1's isolation, a 12 deg/s bias on imu3_gy (6 of its 2 deg/s) isolates imu_3 alone.

    The set left runs on its own noise (imu_3's about 2.5 deg/s, where the four-IMU split gave
    about 5.8); the fault is isolated within 5 s of its onset and nothing else is.
    """
    n = int((CAL + 14.0) * RATE)
    t = np.arange(n) / RATE
    m = np.tile(rate(t), 4) + errors(n, seed=8)
    onset = CAL + 6.0
    m[t >= onset, 7] += 12.0 * DEG
    mon = monitor((0, 1, 2, 3))
    k_iso = int((CAL + 2.0) * RATE)
    assert feed(mon, t[:k_iso], m[:k_iso]) == []
    mon.isolate_group([0, 1, 2], 'persisted', float(t[k_iso]))
    events = feed(mon, t[k_iso:], m[k_iso:])
    assert {ev.device for ev in events} == {'imu_3'}, events
    assert min(ev.stamp for ev in events) - onset < 5.0


@pytest.mark.skipif(not (SHARED / 'Vertical' / 'path_1' / 'IMU_1.csv').is_file(),
                    reason='../shared/realdata/ansfl_quad not present (not committed)')
def test_a_development_flight_keeps_imu_2_after_imu_1_is_removed():
    """
    Vertical/path_1 (development), imu_1 removed at 12 s by a gross fault: imu_2 is kept.

    The defaults, gyros only, noise estimated. Before this change imu_2 was isolated at 19.14 s
    (its statistic 1.010 B; imus 2-4 from the start: 0.429 B); with it 0.31 B.
    """
    rec = SHARED / 'Vertical' / 'path_1' / 'IMU_1.csv'
    r = evaluate(rec, rf.gyro_extra(), [f'imu1_g{a}:bias:12.0:1.0' for a in 'xyz'],
                 fmt='ansfl_quad')
    assert {d['channel'].split('_')[0] for d in r['isolations']} == {'imu1'}, r['isolations']
    assert max(v for c, v in r['max_stat_over_b'].items() if not c.startswith('imu1')) < 1.0
