"""
`redundant-imu-fdi import`, the committed MIMU4444 excerpt, and the `realdata` evaluation.

Import is formats -> rosbag2 + OUT.params.yaml; on small synthetic data.bin files and on
bags/mimu4444_exp1_excerpt.mcap (never on ../shared).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from redundant_imu_fdi.bag.reader import bag_topics, read_samples
from redundant_imu_fdi.bag.typestore import typestore
from redundant_imu_fdi.cli.main import main
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.formats import mimu4444 as mm
from redundant_imu_fdi.formats import params as fparams
from rosbags.highlevel import AnyReader
import yaml

ROOT = Path(__file__).resolve().parents[1]
EXCERPT = ROOT / 'bags' / 'mimu4444_exp1_excerpt.mcap'
STAMP0 = 1700000000.0
RATE = 62.5
STEP = 1_024_000  # ticks per packet at 64 MHz
IMU = 'sensor_msgs/msg/Imu'
NOISE_LSB = 2.0  # white noise of the synthetic gyros, LSB
# gyro noise after rounding to the LSB: sqrt(2^2 + 1/12) LSB
NOISE = math.sqrt(NOISE_LSB**2 + 1 / 12) * mm.GYRO_LSB


def synthetic_bin(path: Path, seconds: float, seed: int = 9, saturate: int = 0) -> dict:
    """
    Return a MIMU4444 data.bin of the 8 IMUs on a board at rest, then turning.

    Turning from 3 s at up to 0.6 rad/s: each IMU reads R_k w + its own bias + white noise,
    rounded to the LSB; ``saturate`` consecutive samples of imu3_gy from 2 s are raw +32767.
    """
    rng = np.random.default_rng(seed)
    n = int(round(seconds * RATE))
    t = np.arange(n) / RATE
    w = np.zeros((n, 3))
    move = t >= 3.0
    tm = t[move] - 3.0
    w[move] = 0.6 * np.stack(
        [np.sin(0.9 * tm), np.sin(0.5 * tm + 1.0), np.sin(0.7 * tm + 2.0)], axis=1
    )
    bias = rng.normal(0.0, 0.005, (8, 3))  # rad/s, ~0.3 deg/s
    gyro = (
        np.einsum('kij,nj->nki', mm.ROTATIONS, w)
        + bias
        + rng.normal(0, NOISE_LSB * mm.GYRO_LSB, (n, 8, 3))
    )
    graw = np.rint(gyro / mm.GYRO_LSB).astype(int)
    k0 = int(2.0 * RATE)
    graw[k0: k0 + saturate, 2, 1] = 32767
    g_board = np.array([0.0, 0.0, 9.80665])
    araw = np.rint(np.einsum('kij,j->ki', mm.ROTATIONS, g_board) / mm.ACCEL_LSB).astype(int)
    araw = np.broadcast_to(araw, (n, 8, 3)) + rng.integers(-3, 4, (n, 8, 3))
    ticks = 4_000_000_000 + STEP * np.arange(n)  # crosses the 2**32 wrap after ~4.7 s
    path.write_bytes(b'\x00\x17' + mm.encode(ticks, graw, araw))
    return {'n': n, 't': t, 'graw': graw, 'araw': araw}


@pytest.fixture(scope='module')
def imported(tmp_path_factory):
    d = tmp_path_factory.mktemp('imp')
    src = d / 'data.bin'
    truth = synthetic_bin(src, 6.0, saturate=4)
    out = d / 'rec.mcap'
    assert main(['import', str(src), '--out', str(out)]) == 0
    return src, out, truth


# ------------------------------------------------------------------ import
def test_import_writes_one_imu_topic_per_imu_with_exact_values(imported):
    src, out, truth = imported
    topics = bag_topics(out)
    assert topics == {
        **{f'/imu_{k}/data': IMU for k in range(1, 9)},
        '/import/info': 'std_msgs/msg/String',
    }
    cfg = FdiConfig.from_yaml(fparams.params_path(out))
    samples = list(read_samples(out, cfg.sensor_topics, cfg.sensor_types, cfg.sensor_fields))
    n = truth['n']
    assert len(samples) == 24 * n
    a = np.asarray(samples)
    for i in range(24):
        mine = a[a[:, 0] == i]
        k, c = divmod(i, 3)
        np.testing.assert_array_equal(mine[:, 2], truth['graw'][:, k, c] * mm.GYRO_LSB)
        # float stamps of ~1.7e9 s
        np.testing.assert_allclose(mine[:, 1] - STAMP0, truth['t'], rtol=0, atol=1e-6)
    # the saturated samples keep their raw value, at or over the node's limit
    sat = a[(a[:, 0] == 7) & (a[:, 2] >= cfg.saturation_limit)]
    assert sat.shape[0] == 4 and np.all(sat[:, 2] == 32767 * mm.GYRO_LSB)


def test_import_messages_carry_stamp_frame_and_acceleration(imported):
    _, out, truth = imported
    with AnyReader([out], default_typestore=typestore()) as reader:
        conns = [c for c in reader.connections if c.topic in ('/imu_2/data', '/import/info')]
        msgs = {}
        for c, log_ns, raw in reader.messages(connections=conns):
            msgs.setdefault(c.topic, []).append((log_ns, reader.deserialize(raw, c.msgtype)))
    imu2 = msgs['/imu_2/data']
    assert len(imu2) == truth['n']
    log_ns, m3 = imu2[3]
    ns = int(STAMP0 * 1e9) + STEP * 3 * 1000 // 64  # 3 packets of 16 ms
    assert (m3.header.stamp.sec, m3.header.stamp.nanosec) == divmod(
        ns, 1_000_000_000
    ) and log_ns == ns
    assert m3.header.frame_id == 'imu_2'
    np.testing.assert_array_equal(
        [m3.linear_acceleration.x, m3.linear_acceleration.y, m3.linear_acceleration.z],
        truth['araw'][3, 1] * mm.ACCEL_LSB,
    )
    np.testing.assert_array_equal(
        [m3.angular_velocity.x, m3.angular_velocity.y, m3.angular_velocity.z],
        truth['graw'][3, 1] * mm.GYRO_LSB,
    )
    assert m3.orientation_covariance[0] == -1 and m3.linear_acceleration_covariance[0] == 0
    info = json.loads(msgs['/import/info'][0][1].data)
    assert info['format'] == 'mimu4444' and info['reader']['packets'] == truth['n']
    assert info['reader']['first_offset'] == 2 and info['stamp0'] == STAMP0


def test_params_file_loads_with_24_channels_on_the_mounting(imported):
    _, out, _ = imported
    cfg = FdiConfig.from_yaml(fparams.params_path(out))
    assert cfg.m == 24
    assert cfg.sensor_names[:4] == ('imu1_gx', 'imu1_gy', 'imu1_gz', 'imu2_gx')
    assert cfg.sensor_topics == tuple(f'/imu_{k}/data' for k in range(1, 9) for _ in range(3))
    assert cfg.sensor_fields == ('x', 'y', 'z') * 8 and set(cfg.sensor_types) == {'imu'}
    axes = np.asarray(cfg.sensor_axes)
    for k in range(8):
        # row c = axis of channel c
        np.testing.assert_array_equal(axes[3 * k: 3 * k + 3], mm.ROTATIONS[k])
    # imu2_gx (bottom face) measures along -y of the board, imu2_gz along -z
    assert axes[3].tolist() == [0, -1, 0] and axes[5].tolist() == [0, 0, -1]
    assert cfg.sample_rate == 62.5
    assert cfg.saturation_limit == mm.GYRO_SATURATION_LIMIT
    assert (
        math.degrees(cfg.saturation_limit) == pytest.approx(32766.5 / 16.4)
        and math.degrees(cfg.saturation_limit) < 2000
    )
    # nothing tuned: noise, KF and threshold parameters keep their defaults
    doc = yaml.safe_load(fparams.params_path(out).read_text())['/**']['ros__parameters']
    given = {
        'sensor_names',
        'sensor_topics',
        'sensor_types',
        'sensor_fields',
        'sensor_axes',
        'sample_rate',
        'saturation_limit',
    }
    assert set(doc) == given | (set(fparams.OPTIONAL) & fparams.known_parameters())


def test_params_writer_adds_the_optional_parameters_once_config_knows_them(imported):
    src, _, _ = imported
    rec = mm.load_recording(src)
    p = fparams.node_parameters(rec)
    assert p['quantization'] == mm.GYRO_LSB  # one value: every channel has the same LSB
    assert p['device_names'] == [f'imu_{k}' for k in range(1, 9)]
    today = fparams.params_yaml(rec, 'x.mcap', known=frozenset({'sensor_names', 'sensor_axes'}))
    assert '\n    # quantization: ' in today and '\n    quantization:' not in today
    later = fparams.params_yaml(
        rec, 'x.mcap', known=frozenset({'sensor_names', 'sensor_axes', 'quantization'})
    )
    doc = yaml.safe_load(later)['/**']['ros__parameters']
    assert doc == {
        'sensor_names': p['sensor_names'],
        'sensor_axes': p['sensor_axes'],
        'quantization': mm.GYRO_LSB,
    }


def test_import_options_and_errors(tmp_path, imported, capsys):
    src, out, truth = imported
    assert main(['import', str(src), '--out', str(out)]) == 2
    assert 'exists (use --overwrite)' in capsys.readouterr().err
    cut = tmp_path / 'cut.mcap'
    assert (
        main(
            [
                'import',
                str(src),
                '--out',
                str(cut),
                '--format',
                'mimu4444',
                '--start',
                '1',
                '--end',
                '2.5',
            ]
        )
        == 0
    )
    cfg = FdiConfig.from_yaml(tmp_path / 'cut.params.yaml')
    stamps = sorted(
        {s for _, s, _ in read_samples(cut, cfg.sensor_topics, ['imu'], cfg.sensor_fields)}
    )
    in_window = truth['t'][(truth['t'] >= 1) & (truth['t'] < 2.5)]
    assert len(stamps) == in_window.size and stamps[0] - STAMP0 == pytest.approx(
        in_window[0], abs=1e-6
    )
    junk = tmp_path / 'junk.bin'
    junk.write_bytes(bytes(1000))
    assert main(['import', str(junk), '--out', str(tmp_path / 'j.mcap')]) == 2
    assert 'format not recognised (matching: mimu4444, ardupilot)' in capsys.readouterr().err
    assert (
        main(['import', str(junk), '--format', 'mimu4444', '--out', str(tmp_path / 'j.mcap')]) == 2
    )
    assert 'no valid MIMU4444 packet' in capsys.readouterr().err
    assert main(['import', str(tmp_path / 'missing.bin'), '--out', str(tmp_path / 'm.mcap')]) == 2
    assert main(['import', str(src), '--out', str(tmp_path / 'e.mcap'), '--start', '50']) == 2
    assert 'no sample' in capsys.readouterr().err


# ------------------------------------------------------------------ the committed excerpt
def test_excerpt_bag_topics_counts_rates_and_stamps():
    assert EXCERPT.stat().st_size <= 5_000_000
    lic = (ROOT / 'bags' / 'LICENSE.mimu4444').read_text(encoding='utf-8')
    assert 'MIT License' in lic and 'Håkan Carlsson' in lic and 'hcarlsso/Self-Calibration' in lic
    cfg = FdiConfig.from_yaml(fparams.params_path(EXCERPT))
    assert (
        cfg.m == 24
        and cfg.sample_rate == 62.5
        and cfg.saturation_limit == mm.GYRO_SATURATION_LIMIT
    )
    np.testing.assert_array_equal(np.asarray(cfg.sensor_axes).reshape(8, 3, 3), mm.ROTATIONS)
    assert bag_topics(EXCERPT) == {
        **{f'/imu_{k}/data': IMU for k in range(1, 9)},
        '/import/info': 'std_msgs/msg/String',
    }
    a = np.asarray(
        list(read_samples(EXCERPT, cfg.sensor_topics, cfg.sensor_types, cfg.sensor_fields))
    )
    n = 5938  # 0 <= t < 95 s at 16 ms
    assert a.shape[0] == 24 * n
    for i in range(24):
        s = a[a[:, 0] == i, 1]
        assert s.size == n and np.all(np.diff(s) > 0)
        assert s[0] - STAMP0 == pytest.approx(0.0, abs=1e-6) and 94.9 < s[-1] - STAMP0 < 95.0
        assert 1.0 / np.median(np.diff(s)) == pytest.approx(62.5, rel=1e-4)
    assert np.all(np.abs(a[:, 2]) < cfg.saturation_limit)  # the window holds no saturated sample


def test_excerpt_axes_match_the_data():
    """
    During the turn at 24.2-25.3 s every channel follows the board rate along its configured axis.

    The least-squares board rate from the 24 channels explains each to a few % of its motion (a
    bottom IMU read with identity axes would be off by > 100 %).
    """
    cfg = FdiConfig.from_yaml(fparams.params_path(EXCERPT))
    a = np.asarray(
        list(read_samples(EXCERPT, cfg.sensor_topics, cfg.sensor_types, cfg.sensor_fields))
    )
    y = np.stack([a[a[:, 0] == i, 2] for i in range(24)], axis=1)  # (n, 24)
    t = np.arange(y.shape[0]) / RATE
    rest, turn = y[t < 20], y[(t > 24.0) & (t < 25.5)]
    h = np.asarray(cfg.sensor_axes)
    z = turn - rest.mean(axis=0)  # static biases out
    w = np.linalg.lstsq(h, z.T, rcond=None)[0].T  # (n, 3) board rate
    assert np.max(np.linalg.norm(w, axis=1)) > 1.0  # a real turn (rad/s)
    resid = z - w @ h.T
    rel = np.sqrt((resid**2).mean(axis=0) / (z**2).mean(axis=0))
    assert np.all(rel < 0.1), rel


# ------------------------------------------------------------------ realdata
@pytest.fixture(scope='module')
def eval_bin(tmp_path_factory):
    d = tmp_path_factory.mktemp('eval')
    src = d / 'data.bin'
    synthetic_bin(src, 14.0, seed=3, saturate=5)
    return src


# the synthetic gyros' noise, a 5 s calibration, a bias prior that covers their biases
SETTINGS = [
    '--set',
    'calibration_time=5',
    '--set',
    f'noise_std={NOISE:.6e}',
    '--set',
    'kf_bias_std=0.02',
]


def _realdata_json(capsys, *args) -> list[dict]:
    assert main(['realdata', *map(str, args), '--json']) == 0
    return json.loads(capsys.readouterr().out)


def test_realdata_isolates_an_injected_bias_and_nothing_else(eval_bin, capsys, tmp_path):
    """
    A 10-sigma bias on imu3_gx from 8 s (6 s after a 5 s calibration, while turning).

    isolated, first and alone, within 2 s (the design F/N is 6; the Monte Carlo delay at F/N 10 is
    ~0.1 s for six gyros, 2 s is a wide margin for 24 and quantization).
    """
    size = 10 * NOISE
    (r,) = _realdata_json(capsys, eval_bin, *SETTINGS, '--inject', f'imu3_gx:bias:8:{size}',
                          '--series', tmp_path)
    # epochs with a saturated sample do not count
    assert r['channels'] == 24 and 5.0 <= r['calibrated_at'] < 5.2
    # device scope (the default): the alarmed channel first, then the rest of its IMU
    assert [d['channel'] for d in r['isolations']] == ['imu3_gx', 'imu3_gy', 'imu3_gz']
    assert {d['reason'] for d in r['isolations']} == {'sprt'}
    (f,) = r['injected']
    assert f['others_isolated_before'] == 0 and 0 <= f['delay_s'] < 2.0
    assert r['saturated_samples'] == 5 == r['saturated_in_file'] and r['saturated_by_channel'] == {
        'imu3_gy': 5
    }
    assert r['max_stat_over_b']['imu3_gx'] >= 1.0
    s = np.load(r['series'])
    assert s['stat_over_b'].shape == (r['epochs'], 24) and s['t'][0] == pytest.approx(
        0.0, abs=1e-6
    )


def test_realdata_on_data_bin_and_on_its_imported_bag_agree(eval_bin, capsys, tmp_path):
    bag = tmp_path / 'e.mcap'
    assert main(['import', str(eval_bin), '--out', str(bag)]) == 0
    capsys.readouterr()
    a, b = _realdata_json(capsys, eval_bin, bag, *SETTINGS, '--inject', 'imu5_gz:ramp:7:0.01')
    assert (a['source'], b['source']) == ('mimu4444', 'bag')
    assert a['epochs'] == b['epochs'] == 14 * 62.5
    assert a['isolations'] == b['isolations'] and a['isolations'][0]['channel'] == 'imu5_gz'
    assert a['max_stat_over_b'] == b['max_stat_over_b']
    assert a['saturated_samples'] == b['saturated_samples'] == 5
    # healthy: nothing isolated (the threshold is designed for one false alarm in 3 years)
    (c,) = _realdata_json(capsys, eval_bin, *SETTINGS)
    assert c['isolations'] == [] and c['other_events'] == [] and c['final_mode'] == 'monitoring'
    assert max(c['max_stat_over_b'].values()) < 1.0


def test_realdata_errors(eval_bin, tmp_path, capsys):
    assert main(['realdata', str(eval_bin), '--inject', 'imu9_gx:bias:1:1']) == 2
    assert 'neither an index nor a channel name' in capsys.readouterr().err
    assert main(['realdata', str(eval_bin), '--inject', '3:drift:1:1']) == 2
    assert main(['realdata', str(eval_bin), '--set', 'noise_std=-1']) == 2
    assert 'noise_std' in capsys.readouterr().err
    bare = tmp_path / 'bare.mcap'
    bare.write_bytes(EXCERPT.read_bytes()[:0])
    assert main(['realdata', str(bare)]) == 2
    assert 'params.yaml beside the bag' in capsys.readouterr().err
