"""
The low-frequency test of the set left after an isolation: its block noise is measured for it.

Four co-aligned IMUs (12 gyros) of which imu_1 and imu_2 share an error (a common mount's
vibration), the low-frequency block test on (block_time 0.5 s). The per-sensor split of the
four-IMU block means (core/block_test.py) gives the pair less block noise than imu_2 shows
among three; after imu_1's isolation the test measures the set left's block noise again from
the calibration's block means projected onto it, never below the split. Synthetic, seeded.
"""
from __future__ import annotations


from bound_designer import BoundOnlyDesigner
import numpy as np
from redundant_imu_fdi.core.block_test import block_means, BlockMeanTest, sigma_upper
from redundant_imu_fdi.core.geometry import Geometry
from shared_error_pair import CAL, DEG, errors, feed, monitor, OTHER_STD, RATE, rate

K_ISO = int((CAL + 2.0) * RATE)  # imu_1 removed 2 s after the calibration


def _implied(noise: np.ndarray) -> np.ndarray:
    """Each component's block-mean std sqrt((V' diag(s^2) V')_ii) of imu_2-4 (9,)."""
    v = Geometry.from_axes(np.tile(np.eye(3), (3, 1))).projector
    return np.sqrt(np.einsum('ij,j,ij->i', v, noise**2, v))


def test_the_set_left_block_noise_covers_what_its_block_means_show():
    """
    After imu_1's isolation imu_2's block noise is the three-IMU calibration's, not the split's.

    Among four every component carries the shared error as 1/2 of itself, so the split gives
    all twelve gyros one level; among three imu_2's component carries 2/3 of it, imu_3's
    1/3: with the shared error alone the split lies sqrt(2) below imu_2's (its own noise and
    the others' take it to 1.34 here). A Monitor of imu_2-4 alone calibrated on the same
    epochs is the reference: its block noise covers its block means' spread by construction
    (core/noise.py ``solve_sensor_noise``). The two could differ by the two KFs'
    compensation (four and three IMUs): equal to 0.1 % here, 5 % allowed. Before this change
    the set left ran on the split: every component's implied block std 0.746 of the
    reference's.
    """
    n = K_ISO + int(RATE)
    t = np.arange(n) / RATE
    m = np.tile(rate(t), 4) + errors(n, seed=7)
    four, three = monitor((0, 1, 2, 3), 0.5), monitor((1, 2, 3), 0.5)
    assert feed(four, t[:K_ISO], m[:K_ISO]) == []
    assert feed(three, t[:K_ISO], m[:K_ISO, 3:]) == []
    split = four.block_noise[3:].copy()
    four.isolate_group([0, 1, 2], 'persisted', float(t[K_ISO]))
    left, own = four.block_noise[3:], three.block_noise
    assert np.all(left >= split)  # never below the split
    ref = _implied(own)
    assert np.all(_implied(left) >= 0.95 * ref)
    assert np.all(_implied(split)[:3] < 0.85 * ref[:3])  # imu_2's: what the split understated
    np.testing.assert_allclose(left[:3], own[:3], rtol=0.05)


def test_the_set_prepared_ahead_has_the_block_noise_measured_inline():
    """
    The block noise of a set prepared ahead (a background designer) is the one measured inline.

    The prepared set is built between epochs (ThresholdDesigner.build_step) from the same
    stored block means; the isolation adopts it (reconfiguration_source "prepared").
    """
    n = K_ISO
    t = np.arange(n) / RATE
    m = np.tile(rate(t), 4) + errors(n, seed=7)
    designer = BoundOnlyDesigner()
    ahead, inline = monitor((0, 1, 2, 3), 0.5, designer), monitor((0, 1, 2, 3), 0.5)
    feed(ahead, t, m)
    feed(inline, t, m)
    while designer.build_step():
        pass
    for mon in (ahead, inline):
        mon.isolate_group([0, 1, 2], 'persisted', float(t[-1]))
    assert ahead.reconfiguration_source == 'prepared'
    np.testing.assert_allclose(ahead.block_noise, inline.block_noise, rtol=1e-12)
    # imu_1 keeps the four-IMU split (one level here); the set left is raised above it
    assert np.all(ahead.block_noise[3:] > inline.block_noise[0])


def test_the_projection_is_the_set_left_block_means():
    """
    BlockMeanTest.subset solves the block means the set left's parity would have had: V' S pbar.

    From the calibration's block means of the four IMUs' parity rows, projected onto imu_2-4:
    their rms raised to the chi-square bound (calibrate's) is what every component of the set
    left's Sigma covers (the solve's scale-up makes it exact, to 1e-9); so does the
    re-measure window's centred spread once one was measured, and the split stays a floor.
    """
    n = int(CAL * RATE)
    e = errors(2 * n, seed=11)
    v4 = Geometry.from_axes(np.tile(np.eye(3), (4, 1))).projector
    v3 = Geometry.from_axes(np.tile(np.eye(3), (3, 1))).projector
    test = BlockMeanTest(0.5, RATE, 6.0, 3600.0)
    idx, left = np.arange(12), np.arange(3, 12)
    test.calibrate(e[:n] @ v4.T, idx, v4, 12)
    split = test.block_noise[left].copy()
    noise = test.subset(left, v3)
    measured = sigma_upper(block_means(e[:n, 3:] @ v3.T, test.n_block))
    assert np.all(_implied(noise) >= measured * (1.0 - 1e-9))
    assert np.all(noise >= split)
    window = block_means(2.0 * e[n:] @ v4.T, test.n_block)  # twice the spread in motion
    test.remeasure(window, idx, v4)
    moving = test.subset(left, v3)
    spread = sigma_upper(block_means(2.0 * e[n:, 3:] @ v3.T, test.n_block), centred=True)
    assert np.all(_implied(moving) >= spread * (1.0 - 1e-9))
    assert np.all(moving >= noise)
    assert test.subset(np.array([0, 1, 2, 13]), v4[:4, :4]) is None  # not the calibration's


def test_a_bias_among_the_three_left_is_still_found_by_the_block_test():
    """
    After imu_1's isolation, a 6 deg/s bias on imu3_gy (3 of its 2 deg/s) isolates imu_3.

    The block test finds it once it runs on the set left, before the per-sample test (design
    fault 6 sigma); imu_3 alone is isolated, within 5 s of the onset. The onset is 2 s after
    the set left's window (the calibration's 20 blocks from the isolation: the test waits for
    its own block means first). A bias that starts inside the window is the per-sample test's
    alone: the window's centred spread takes f (1 - f) b^2 of it (f its fraction of the
    window), so the block test that follows runs on a raised noise (this bias 4 s into the
    window: not found in the 8 s after its onset). The set left's block noise is one level
    here (the three-IMU solve takes the equal-noise model: imu_2's component, which carries
    2/3 of the shared error, sets it), 1.2-1.3 x the split: a bias of 4 deg/s, which the
    block test found on the split 2.5-7 s after the onset (seeds 8-10), is not found within
    8 s, 5 deg/s in 2 of 3 seeds (2.5, 6 s; on the split 2-3 s), before the window was
    added. That is the cost of never running below what the set's block means show.
    """
    onset = K_ISO / RATE + 10.0 + 2.0
    n = int((onset + 8.0) * RATE)
    t = np.arange(n) / RATE
    m = np.tile(rate(t), 4) + errors(n, seed=9)
    m[t >= onset, 7] += 6.0 * DEG
    mon = monitor((0, 1, 2, 3), 0.5)
    assert feed(mon, t[:K_ISO], m[:K_ISO]) == []
    mon.isolate_group([0, 1, 2], 'persisted', float(t[K_ISO]))
    events = feed(mon, t[K_ISO:], m[K_ISO:])
    assert {ev.device for ev in events} == {'imu_3'}, events
    assert {ev.test for ev in events} == {'block'}, events
    assert min(ev.stamp for ev in events) - onset < 5.0


SHARED_MODE = 2.0 * DEG  # rad/s: the amplitude of the slow error imu_3 and imu_4 share


def test_an_error_the_pair_shows_only_in_flight_isolates_nothing_after_an_isolation():
    """
    After imu_3's isolation, a slow error imu_3 and imu_4 share after calibration spares imu_4.

    The flight's later motion can excite what the calibration's did not (on a quadrotor: the
    z scale of two IMUs at yaw rates the calibration never reached). Among four IMUs the
    pair's common error is split between them; imu_3 gone, it is imu_4's fault signature in
    the set left (V' S of (0, 0, 1, 1) is 2/3 of imu_4's own). Four IMUs, 2 deg/s white noise
    each, the shared error on z (2 deg/s: periods 3.7 and 6.1 s) from 1 s after the
    calibration, imu_3 isolated at 2 s, then 30 s. The set left's test waits for a window of
    its own block means (the calibration's length; the per-sample test runs meanwhile) and
    runs on their spread: nothing isolated. Before this change it ran from the isolation on
    the calibration's block noise projected onto the set left, and isolated imu_4 7.5-8.0 s
    after imu_3 (seeds 5-7).
    """
    n = K_ISO + int(30.0 * RATE)
    t = np.arange(n) / RATE
    rng = np.random.default_rng(5)
    m = np.tile(rate(t), 4) + OTHER_STD * rng.standard_normal((n, 12))
    mode = (t >= CAL + 1.0) * SHARED_MODE * (np.sin(2 * np.pi * t / 3.7)
                                             + 0.6 * np.sin(2 * np.pi * t / 6.1))
    m[:, 8] += mode  # imu3_gz
    m[:, 11] += mode  # imu4_gz
    mon = monitor((0, 1, 2, 3), 0.5)
    assert feed(mon, t[:K_ISO], m[:K_ISO]) == []
    mon.isolate_group([6, 7, 8], 'persisted', float(t[K_ISO]))
    assert mon.block_measuring  # the set left's window, before its test runs
    events = feed(mon, t[K_ISO:], m[K_ISO:])
    assert events == [], [(e.stamp - t[K_ISO], e.sensor_name, e.test) for e in events]
    assert mon.block_statistic is not None  # and its test runs after the window
