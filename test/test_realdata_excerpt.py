"""
Issues 9 (item 9) and 10 (item 5) on the committed real excerpt.

The excerpt is bags/mimu4444_exp1_excerpt.mcap (0-95 s of exp_1: 8 MEMS IMUs, 24 healthy
gyro and 24 healthy accelerometer channels, three turns by hand up to 3 rad/s).

Only what the import wrote is configured: channels, topics, mounting, rate and
saturation, and for the accelerometers their axes, positions (IMU_positions.csv),
saturation and quantization; every other parameter is the default (noise learned from
data, motion-aware test, bias tracking, device scope).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from redundant_imu_fdi.cli import realdata
from redundant_imu_fdi.cli.realdata import evaluate

BAG = Path(__file__).resolve().parents[1] / 'bags' / 'mimu4444_exp1_excerpt.mcap'


@pytest.fixture(scope='module')
def healthy() -> dict:
    return evaluate(BAG)


def test_no_healthy_channel_isolated_on_the_real_excerpt(healthy):
    assert healthy['channels'] == 24
    assert healthy['isolations'] == [], healthy['isolations']
    # the turn at 48.2 s took 14 channels down under the paper's white-noise
    # model (the results' "before"); the peak stays below B
    peak = max(healthy['max_stat_over_b'].values())
    assert 0.0 < peak < 1.0
    print(f'\nexcerpt: max statistic / B = {peak:.3f}')


#: 3 deg/s on one gyro from 55 s: 49.7-72.0 s of the excerpt is a still pose
GYRO_BIAS = f'imu5_gx:bias:55:{math.radians(3.0)}'
#: what differs between two runs of one recording: the timings, and where the series went
TIMINGS = ('read_s', 'setup_s', 'run_s', 'epochs_per_s', 'series')


@pytest.fixture(scope='module')
def gyro_bias(tmp_path_factory) -> dict:
    """Return the excerpt with GYRO_BIAS, its series written (evaluate's default: block feed)."""
    return evaluate(BAG, injections=[GYRO_BIAS], series=tmp_path_factory.mktemp('blocks'))


def test_injected_3_deg_s_bias_at_rest_isolated_within_20_s(gyro_bias):
    r = gyro_bias
    (f,) = r['injected']
    assert f['isolated_at'] is not None and 0.0 <= f['delay_s'] <= 20.0, f
    assert f['others_isolated_before'] == 0
    # device scope: imu5 leaves whole, nothing else does (its accelerometers with it)
    assert sorted(d['channel'] for d in r['isolations']) == ['imu5_gx', 'imu5_gy', 'imu5_gz']
    assert sorted(d['channel'] for d in r['accel_isolations']) == ['imu5_ax', 'imu5_ay', 'imu5_az']
    assert {d['t'] for d in r['accel_isolations']} == {f['isolated_at']}


def test_the_block_feed_gives_the_per_sample_feeds_epochs_and_isolations(gyro_bias, tmp_path):
    """
    The block feed of evaluate against the session's push loop, sample by sample: one recording.

    The gyro bias run (isolations of gyros and, by device scope, accelerometers; calibration,
    motion model, tracking): every key of the result but the timings equal, and the series of
    every epoch (stamp, llr / B of the 48 channels, fused rate, mode) exactly equal. The block
    feed needs numba (the assembler kernel): without it this fails, it does not fall back.
    """
    from redundant_imu_fdi.fast.swap import prepare_kernels

    assert prepare_kernels()
    ref = evaluate(BAG, injections=[GYRO_BIAS], series=tmp_path, per_sample=True)
    assert ref['isolations'] and ref['accel_isolations'] and ref['epochs'] > 1000
    assert {k: v for k, v in gyro_bias.items() if k not in TIMINGS} == \
        {k: v for k, v in ref.items() if k not in TIMINGS}
    with np.load(gyro_bias['series']) as got, np.load(ref['series']) as want:
        assert set(got.files) == set(want.files)
        for k in want.files:
            np.testing.assert_array_equal(got[k], want[k], err_msg=k)


def test_the_excerpt_carries_accelerometers_and_none_is_isolated(healthy):
    assert healthy['accel_channels'] == 24
    assert healthy['accel_isolations'] == [] and healthy['accel_other_events'] == []
    peak = max(healthy['accel_max_stat_over_b'].values())
    assert 0.0 < peak < 1.0  # measured 0.12: the turns at 24, 48 and 72 s stay well below B
    assert healthy['accel_final_mode'] == 'monitoring' and healthy['accel_held_epochs'] <= 3
    # the noise learned at rest: MEMS accelerometers of tens of mg (0.02-0.2 m/s^2 per sample)
    est = list(healthy['accel_noise_estimate'].values())
    assert all(0.01 < v < 0.3 for v in est), est
    print(f'\nexcerpt accelerometers: max statistic / B = {peak:.3f}')


def test_injected_1_m_s2_accelerometer_bias_at_rest_isolated_within_20_s():
    # the still pose 49.7-72.0 s; 1 m/s^2 on imu5_ax from 55 s
    r = evaluate(BAG, injections=['imu5_ax:bias:55:1.0'])
    (f,) = r['injected']
    assert f['accel'] and f['isolated_at'] is not None and 0.0 <= f['delay_s'] <= 20.0, f
    assert f['others_isolated_before'] == 0
    # device scope: imu5's accelerometers and gyros leave together, nothing else
    assert sorted(d['channel'] for d in r['accel_isolations']) == ['imu5_ax', 'imu5_ay', 'imu5_az']
    assert sorted(d['channel'] for d in r['isolations']) == ['imu5_gx', 'imu5_gy', 'imu5_gz']
    assert {d['t'] for d in r['isolations']} == {f['isolated_at']}


def test_realdata_reads_the_excerpt_with_the_block_reader_as_the_reference_does():
    """
    The bag arrays of evaluate come from the compiled block reader: the reference's samples.

    Gyros and accelerometers (48 channels), channel, stamp and value each exactly equal (NaN where
    NaN). The block reader is required here: without numba this fails, it does not fall back.
    """
    cfg = realdata.load_samples(BAG, {}, None, 'auto', None, None, 0.0).cfg
    got = realdata._block_arrays(BAG, cfg)
    assert got is not None  # the block reader covers the excerpt
    rows = np.asarray(list(realdata._bag_samples(BAG, cfg)), dtype=float)
    assert cfg.m == cfg.n_accel == 24 and rows.shape == (got[0].size, 3) and rows.shape[0] > 1000
    assert set(np.unique(got[0])) == set(range(48))
    np.testing.assert_array_equal(got[0], rows[:, 0].astype(np.int64))
    np.testing.assert_array_equal(got[1], rows[:, 1])
    np.testing.assert_array_equal(got[2], rows[:, 2])  # NaN at the same places counts as equal
