"""
`redundant-imu-fdi import` of the formats vehicles write.

ArduPilot DataFlash (.bin), PX4 ULog (.ulg), CSV + YAML mapping; units and frames to REP-103, the
mounting from the log (or --mounting), OUT.params.yaml, and an imported ArduPilot log replayed to
an isolation. Logs are written by test/vehicle_logs.py (seeded).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from redundant_imu_fdi.bag.reader import read_samples
from redundant_imu_fdi.cli.main import main
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.formats import detect, FORMATS, load
from redundant_imu_fdi.formats import frames
from redundant_imu_fdi.formats import params as fparams
from vehicle_logs import write_dataflash, write_ulog
import yaml

F = frames.FRD_TO_FLU
STAMP0 = 1700000000.0
NOISE = 4.8481e-6  # rad/s, the default noise_std: the imported parameter file tunes nothing


def body_rates(n: int, rate: float, seed: int = 3) -> np.ndarray:
    """(n, 3) FLU body rates: 2 s at rest, then a smooth turn of up to 0.5 rad/s."""
    t = np.arange(n) / rate
    w = np.zeros((n, 3))
    m = t >= 2.0
    tm = t[m] - 2.0
    w[m] = 0.5 * np.stack(
        [np.sin(0.9 * tm), np.sin(0.5 * tm + 1.0), np.sin(0.7 * tm + 2.0)], axis=1
    )
    return w


def _bag_samples(out: Path) -> tuple[FdiConfig, np.ndarray]:
    cfg = FdiConfig.from_yaml(fparams.params_path(out))
    return cfg, np.asarray(
        list(read_samples(out, cfg.sensor_topics, cfg.sensor_types, cfg.sensor_fields))
    )


def _channel(a: np.ndarray, i: int) -> np.ndarray:
    return a[a[:, 0] == i]


def test_formats_are_registered_and_detected_by_content(tmp_path):
    assert {'mimu4444', 'ardupilot', 'ulog', 'csv'} <= set(FORMATS)
    n = 10
    t = 1_000_000 + 20_000 * np.arange(n)
    z = np.zeros((1, n, 3))
    log = write_dataflash(tmp_path / 'a.dat', t, z, z)  # no suffix help: the content tells
    assert detect(log).name == 'ardupilot'
    ulg = write_ulog(tmp_path / 'b.dat', t, z, z, [1])
    assert detect(ulg).name == 'ulog'
    (tmp_path / 'c.csv').write_text('t,x\n')
    assert detect(tmp_path / 'c.csv').name == 'csv'


# ------------------------------------------------------------------ ArduPilot
@pytest.mark.parametrize('old_style', [False, True], ids=['IMU with instance I', 'IMU IMU2 IMU3'])
def test_ardupilot_log_imports_three_imus_in_flu_with_the_logged_values(
    tmp_path, old_style, capsys
):
    rate, n = 100.0, 400
    t_us = 5_000_000 + np.round(np.arange(n) * 1e6 / rate).astype(np.int64)
    w = body_rates(n, rate)
    rng = np.random.default_rng(1)
    gyro_frd = np.stack([(F @ w.T).T + rng.normal(0, 0.01, (n, 3)) for _ in range(3)])
    accel_frd = np.broadcast_to([0.1, 0.2, -9.80665], (3, n, 3)) + rng.normal(0, 0.05, (3, n, 3))
    log = write_dataflash(
        tmp_path / 'flight.bin',
        t_us,
        gyro_frd,
        accel_frd,
        {'AHRS_ORIENTATION': 2.0},
        old_style=old_style,
    )
    out = tmp_path / 'flight.mcap'
    assert main(['import', str(log), '--out', str(out), '--stamp0', str(STAMP0)]) == 0
    assert '3 IMUs (ardupilot)' in capsys.readouterr().out
    cfg, a = _bag_samples(out)
    assert cfg.sensor_names == tuple(f'imu{k}_g{c}' for k in range(3) for c in 'xyz')
    assert cfg.sensor_topics == tuple(f'/imu_{k}/data' for k in range(3) for _ in range(3))
    # already in the body frame (AHRS_ORIENTATION applied by ArduPilot): identity mounting
    np.testing.assert_array_equal(np.asarray(cfg.sensor_axes), np.tile(np.eye(3), (3, 1)))
    assert cfg.sample_rate == pytest.approx(rate)
    for k in range(3):
        for c in range(3):
            s = _channel(a, 3 * k + c)
            # the logged float32 value, y and z negated (FRD -> FLU)
            np.testing.assert_array_equal(
                s[:, 2], (F @ gyro_frd[k].astype(np.float32).astype(float).T).T[:, c]
            )
            np.testing.assert_allclose(
                s[:, 1] - STAMP0, (t_us - t_us[0]) * 1e-6, rtol=0, atol=1e-6
            )
    text = fparams.params_path(out).read_text()
    assert 'AHRS_ORIENTATION = 2, applied by the autopilot' in text and 'converted to FLU' in text


def test_ardupilot_format_without_a_message_is_not_an_imu(tmp_path, capsys):
    # IMU and IMU2 logged, IMU3 only declared (the firmware writes the format of every type it
    # could log): two IMUs, the third left out and said so, its topic not in the parameters
    rate, n = 100.0, 300
    t_us = 5_000_000 + np.round(np.arange(n) * 1e6 / rate).astype(np.int64)
    rng = np.random.default_rng(2)
    gyro = rng.normal(0, 0.01, (2, n, 3))
    accel = np.broadcast_to([0.0, 0.0, -9.80665], (2, n, 3)) + rng.normal(0, 0.05, (2, n, 3))
    log = write_dataflash(tmp_path / 'phantom.bin', t_us, gyro, accel, old_style=True,
                          declared_only=1)
    rec = load(log)
    assert [s.name for s in rec.imus] == ['imu_0', 'imu_1'] and all(s.n == n for s in rec.imus)
    assert rec.info['instances'] == 2 and rec.info['instances_without_samples'] == 1
    out = tmp_path / 'phantom.mcap'
    assert main(['import', str(log), '--out', str(out), '--stamp0', str(STAMP0)]) == 0
    captured = capsys.readouterr()
    assert '2 IMUs (ardupilot)' in captured.out
    assert 'warning: IMU3: a format in the log but not one message: not an IMU' in captured.err
    text = fparams.params_path(out).read_text()
    assert '# Warning: IMU3: a format in the log but not one message: not an IMU, left out' in text
    cfg, a = _bag_samples(out)
    assert cfg.m == 6 and '/imu_2/data' not in cfg.sensor_topics
    assert sorted(set(a[:, 0].astype(int))) == list(range(6))


@pytest.mark.parametrize('summary_only', [False, True], ids=['full', 'summary-only'])
def test_replay_lists_configured_topics_it_cannot_read_and_warns(tmp_path, capsys, summary_only):
    # gyro_6's topic recorded without one message (a connection, no data: the phantom IMU of an
    # earlier import), gyro_5's not recorded at all: both listed, both warned about
    import json

    from redundant_imu_fdi.bag.synth import write_sim_bag
    from redundant_imu_fdi.core.geometry import Geometry
    from redundant_imu_fdi.sim import Fault, simulate

    sim = simulate(Geometry.dodecahedron(), 2.0, 50.0, seed=3, faults=[Fault(5, 'dropout', 0.0)])
    topics = [f'/gyros/gyro_{i}' for i in range(1, 5)] + ['/elsewhere/gyro_5', '/gyros/gyro_6']
    bag = write_sim_bag(tmp_path / 'b.mcap', sim, topics=topics)
    out = tmp_path / 'o'
    argv = ['replay', str(bag), '--out', str(out)] + (['--summary-only'] if summary_only
                                                      else ['--no-plots'])
    assert main(argv) == 0
    err = capsys.readouterr().err
    s = json.loads((out / 'summary.json').read_text())
    got = {d['topic']: d for d in s['topics_not_read']}
    assert set(got) == {'/gyros/gyro_5', '/gyros/gyro_6'}
    assert got['/gyros/gyro_5']['found'] is None
    assert got['/gyros/gyro_6']['found'] == ['sensor_msgs/msg/Imu']
    assert got['/gyros/gyro_6']['messages'] == 0
    assert 'warning: /gyros/gyro_5 (gyro_5) is not in the bag' in err
    assert 'warning: /gyros/gyro_6 (gyro_6) is recorded without a message' in err


def test_ardupilot_replayed_isolates_a_bias_on_one_imu_axis(tmp_path, capsys):
    """
    An imported 3-IMU log (9 parallel channels) through replay with the imported parameter file.

    A 10 sigma bias on imu_1's y axis at 45 s (after the 30 s calibration) is isolated on imu1_gy
    within 2 s, and nothing is isolated before.
    """
    rate, n = 50.0, 3000
    t_us = 1_000_000 + np.round(np.arange(n) * 1e6 / rate).astype(np.int64)
    w = body_rates(n, rate, seed=4)
    rng = np.random.default_rng(8)
    flu = np.stack([w + rng.normal(0, NOISE, (n, 3)) for _ in range(3)])
    flu[1, int(45 * rate):, 1] += 10 * NOISE
    log = write_dataflash(
        tmp_path / 'f.bin', t_us, np.einsum('ij,knj->kni', F, flu), np.zeros((3, n, 3))
    )
    out = tmp_path / 'f.mcap'
    assert main(['import', str(log), '--out', str(out), '--stamp0', str(STAMP0)]) == 0
    rdir = tmp_path / 'r'
    assert main(['replay', str(out), '--params', str(fparams.params_path(out)), '--out', str(rdir),
                 '--summary-only']) == 0
    import json

    s = json.loads((rdir / 'summary.json').read_text())
    assert s['epochs'] == n and s['sensors'][4] == 'imu1_gy'
    first = s['isolations'][0]
    assert first['sensor'] == 'imu1_gy', s['isolations']
    assert STAMP0 + 45.0 <= first['stamp'] < STAMP0 + 47.0


# ------------------------------------------------------------------ PX4
def test_ulog_mounting_from_the_logs_parameters(tmp_path):
    """
    Imu_0 internal (board rotation yaw 180), imu_1 external, imu_2 internal.

    imu_1 has CAL_GYRO1_ROT = 2, yaw 90; a 1.5 deg level adjustment on y. Each sensor reads
    R^T (F w) in its own FRD axes; imported, each reads rotation @ w (FLU) to float32
    precision.
    """
    rate, n = 200.0, 400
    t_us = 2_000_000 + np.round(np.arange(n) * 1e6 / rate).astype(np.int64)
    w = body_rates(n, rate)
    params = {
        'SENS_BOARD_ROT': 4,
        'SENS_BOARD_Y_OFF': 1.5,
        'CAL_GYRO0_ID': 100,
        'CAL_GYRO0_ROT': -1,
        'CAL_GYRO1_ID': 200,
        'CAL_GYRO1_ROT': 2,
        'CAL_GYRO2_ID': 300,
        'CAL_GYRO2_ROT': -1,
    }
    level = frames.euler_dcm(0.0, math.radians(1.5), 0.0)
    r_bs = [
        level @ frames.px4_rotation(4),
        level @ frames.px4_rotation(2),
        level @ frames.px4_rotation(4),
    ]
    sensor = np.stack([(r.T @ F @ w.T).T for r in r_bs])
    accel = np.stack([(r.T @ np.array([0.0, 0.0, -9.80665])) * np.ones((n, 1)) for r in r_bs])
    log = write_ulog(tmp_path / 'px4.ulg', t_us, sensor, accel, [100, 200, 300], params,
                     utc_offset_us=1_750_000_000_000_000)
    rec = load(log)
    assert rec.format == 'ulog' and [s.name for s in rec.imus] == ['imu_0', 'imu_1', 'imu_2']
    assert 'CAL_GYRO1_ROT = 2 (external)' in rec.info['mounting'] and rec.info['warnings'] == []
    for s, r in zip(rec.imus, r_bs):
        np.testing.assert_allclose(s.rotation, frames.flu_mounting(r), atol=1e-12)
        # float32 of <= 0.5 rad/s
        np.testing.assert_allclose(s.gyro, (s.rotation @ w.T).T, atol=1e-6)
        np.testing.assert_allclose(
            s.accel, np.broadcast_to(s.rotation @ [0, 0, 9.80665], (n, 3)), atol=1e-5
        )
    np.testing.assert_array_equal(rec.imus[0].t, (t_us - t_us[0]) * 1e-6)
    # the first GPS message's UTC minus its boot time, at the first IMU sample
    assert rec.info['start_utc'] == pytest.approx(1_750_000_000.0 + t_us[0] * 1e-6, abs=1e-6)
    # the log as pyulog itself writes it (it writes a log it parsed; it has no API to build
    # one): the same recording
    from pyulog import ULog

    again = tmp_path / 'rewritten.ulg'
    ULog(str(log)).write_ulog(str(again))
    rec2 = load(again)
    assert rec2.info == rec.info and [s.name for s in rec2.imus] == [s.name for s in rec.imus]
    for a, b in zip(rec.imus, rec2.imus):
        for field in ('t', 'gyro', 'accel', 'rotation'):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    out = tmp_path / 'px4.mcap'
    assert main(['import', str(log), '--out', str(out)]) == 0
    cfg, a = _bag_samples(out)
    # --stamp0 defaults to the log's UTC
    assert a[0, 1] == pytest.approx(rec.info['start_utc'], abs=1e-6)
    np.testing.assert_allclose(
        np.asarray(cfg.sensor_axes)[3:6], frames.flu_mounting(r_bs[1]), atol=1e-12
    )


def test_ulog_sensor_combined_only_and_low_rates_are_warned(tmp_path, capsys):
    n = 100
    t_us = 1_000_000 + 50_000 * np.arange(n)  # 20 Hz
    g = np.full((1, n, 3), [0.1, 0.2, 0.3])
    log = write_ulog(tmp_path / 'c.ulg', t_us, g, np.zeros((1, n, 3)), [1], combined_only=True)
    out = tmp_path / 'c.mcap'
    assert main(['import', str(log), '--out', str(out)]) == 0
    err = capsys.readouterr().err
    assert 'only sensor_combined' in err and '20 Hz (< 50 Hz)' in err
    text = fparams.params_path(out).read_text()
    assert '# Warning: only sensor_combined' in text
    # 3 channels: FdiConfig refuses (>= 4 for FDI)
    doc = yaml.safe_load(text)['/**']['ros__parameters']
    assert doc['sensor_names'] == ['imu0_gx', 'imu0_gy', 'imu0_gz']
    a = np.asarray(list(read_samples(out, ['/imu_0/data'] * 3, ['imu'], ['x', 'y', 'z'])))
    np.testing.assert_allclose(
        [_channel(a, c)[0, 2] for c in range(3)], [0.1, -0.2, -0.3], rtol=1e-6
    )


def test_vehicle_log_errors_name_the_file(tmp_path, capsys):
    bad = tmp_path / 'bad.ulg'
    bad.write_bytes(b'ULog\x01\x12\x35' + bytes(5))
    assert main(['import', str(bad), '--out', str(tmp_path / 'x.mcap')]) == 2
    assert 'bad.ulg' in capsys.readouterr().err
    n = 5
    t = 1_000 * np.arange(1, n + 1)
    z = np.zeros((1, n, 3))
    log = write_dataflash(tmp_path / 'noimu.bin', t, z, z)
    data = log.read_bytes()
    log.write_bytes(data[: data.index(b'\xa3\x95\x83')])  # formats and params, no IMU message
    assert main(['import', str(log), '--out', str(tmp_path / 'y.mcap')]) == 2
    assert 'no IMU message' in capsys.readouterr().err


# ------------------------------------------------------------------ CSV
def test_csv_with_a_mapping_two_imus_at_two_rates(tmp_path):
    rows = ['time_ms,g1x,g1y,g1z,a1x,a1y,a1z,g2x,g2y,g2z']
    for k in range(20):
        second = f'{k:.1f},{2 * k:.1f},{3 * k:.1f}' if k % 2 == 0 else ',,'
        rows.append(f'{10 * k},{k},{k + 1},{k + 2},0,0,-1,{second}')
    (tmp_path / 'log.csv').write_text('\n'.join(rows) + '\n')
    mapping = {
        'time': {'column': 'time_ms', 'unit': 'ms'},
        'gyro_unit': 'deg/s',
        'accel_unit': 'g',
        'frame': 'frd',
        'imus': {
            'left': {'gyro': ['g1x', 'g1y', 'g1z'], 'accel': ['a1x', 'a1y', 'a1z']},
            'right': {
                'gyro': ['g2x', 'g2y', 'g2z'],
                'rotation': [[0, 1, 0], [-1, 0, 0], [0, 0, 1]],
            },
        },
    }
    (tmp_path / 'log.yaml').write_text(yaml.safe_dump(mapping))
    rec = load(tmp_path / 'log.csv')
    left, right = rec.imus
    assert left.n == 20 and right.n == 10  # the right IMU's blank rows are not samples
    np.testing.assert_allclose(left.t, np.arange(20) * 0.010)
    np.testing.assert_allclose(right.t, np.arange(0, 20, 2) * 0.010)
    d = math.pi / 180
    np.testing.assert_allclose(left.gyro[3], [3 * d, -4 * d, -5 * d])  # deg/s -> rad/s, FRD -> FLU
    np.testing.assert_allclose(left.accel[0], [0, 0, 9.80665])
    np.testing.assert_allclose(right.rotation, [[0, -1, 0], [1, 0, 0], [0, 0, 1]])  # F R F
    out = tmp_path / 'log.mcap'
    assert main(['import', str(tmp_path / 'log.csv'), '--out', str(out)]) == 0
    cfg, _ = _bag_samples(out)
    assert cfg.sensor_names[:3] == ('left_gx', 'left_gy', 'left_gz') and cfg.m == 6


def test_csv_mapping_errors_name_the_field(tmp_path, capsys):
    (tmp_path / 'd.csv').write_text('t,x,y,z\n0,1,2,3\n')
    assert main(['import', str(tmp_path / 'd.csv'), '--out', str(tmp_path / 'o.mcap')]) == 2
    assert 'no mapping (d.yaml' in capsys.readouterr().err
    cases = [
        (
            {'time': {'column': 't'}, 'imus': {'a': {'gyro': ['x', 'y', 'w']}}},
            "imus.a.gyro: column 'w'",
        ),
        (
            {'time': {'column': 't', 'unit': 'min'}, 'imus': {'a': {'gyro': ['x', 'y', 'z']}}},
            "unit: 'min'",
        ),
        (
            {
                'time': {'column': 't'},
                'gyro_unit': 'rpm',
                'imus': {'a': {'gyro': ['x', 'y', 'z']}},
            },
            'gyro_unit',
        ),
        (
            {'time': {'column': 'tt'}, 'imus': {'a': {'gyro': ['x', 'y', 'z']}}},
            "time.column: 'tt'",
        ),
        ({'time': {'column': 't'}, 'imus': {}}, 'mapping imus'),
        (
            {
                'time': {'column': 't'},
                'imus': {'a': {'gyro': ['x', 'y', 'z'], 'rotation': [[2, 0, 0]] * 3}},
            },
            'imus.a',
        ),
    ]
    for k, (m, expected) in enumerate(cases):
        mp = tmp_path / f'm{k}.yaml'
        mp.write_text(yaml.safe_dump(m))
        assert main(['import', str(tmp_path / 'd.csv'), '--out', str(tmp_path / f'o{k}.mcap'),
                     '--mapping', str(mp)]) == 2
        assert expected in capsys.readouterr().err, expected
    # --mapping is the csv format's option only
    assert main(['import', str(tmp_path / 'd.csv'), '--format', 'ulog', '--mapping', 'x.yaml',
                 '--out', str(tmp_path / 'p.mcap')]) == 2
    assert 'not an option of the ulog format' in capsys.readouterr().err


def test_ardupilot_low_rate_and_a_single_imu_are_warned(tmp_path):
    n = 40
    t = 1_000_000 + 40_000 * np.arange(n)  # 25 Hz
    g = np.zeros((1, n, 3))
    rec = load(write_dataflash(tmp_path / 'slow.bin', t, g, g))
    assert rec.sample_rate() == pytest.approx(25.0)
    assert any('imu_0: logged at 25 Hz (< 50 Hz)' in w for w in rec.info['warnings'])
    assert '1 IMU in the log: no redundancy to check' in rec.info['warnings']
    fast = load(write_dataflash(tmp_path / 'fast.bin', 1_000_000 + 2_500 * np.arange(n),
                                np.zeros((2, n, 3)), np.zeros((2, n, 3))))
    assert fast.info['warnings'] == []  # 400 Hz, two IMUs


def test_mounting_option_overrides_the_logs(tmp_path, capsys):
    n = 20
    t = 1_000_000 + 10_000 * np.arange(n)
    g = np.zeros((2, n, 3))
    log = write_dataflash(tmp_path / 'm.bin', t, g, g)
    mount = tmp_path / 'mount.yaml'
    mount.write_text('imu_1: [[0, -1, 0], [1, 0, 0], [0, 0, 1]]\n')
    out = tmp_path / 'm.mcap'
    assert main(['import', str(log), '--out', str(out), '--mounting', str(mount)]) == 0
    axes = np.asarray(FdiConfig.from_yaml(fparams.params_path(out)).sensor_axes)
    np.testing.assert_array_equal(axes[:3], np.eye(3))
    np.testing.assert_array_equal(axes[3:], [[0, -1, 0], [1, 0, 0], [0, 0, 1]])
    mount.write_text('imu_7: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n')
    assert (
        main(['import', str(log), '--out', str(tmp_path / 'n.mcap'), '--mounting', str(mount)])
        == 2
    )
    assert 'imu_7: no such IMU' in capsys.readouterr().err
    mount.write_text('imu_0: [[1, 0, 0], [0, 1, 0], [0, 0, -1]]\n')  # a reflection
    assert (
        main(['import', str(log), '--out', str(tmp_path / 'r.mcap'), '--mounting', str(mount)])
        == 2
    )
    assert 'not a rotation' in capsys.readouterr().err


def test_px4_rotation_table_matches_its_names():
    """Spot checks of the PX4 enum against the rotation its name says (sensor -> body)."""
    yaw90 = frames.px4_rotation(2)
    np.testing.assert_array_equal(yaw90 @ [1, 0, 0], [0, 1, 0])  # sensor x = body y
    np.testing.assert_array_equal(frames.px4_rotation(8) @ [0, 1, 0], [0, -1, 0])  # roll 180
    # pitch 90: x up
    np.testing.assert_array_equal(frames.px4_rotation(24) @ [1, 0, 0], [0, 0, -1])
    for v in range(len(frames.PX4_ROTATIONS)):
        r = frames.px4_rotation(v)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)
    with pytest.raises(ValueError, match='not a PX4 rotation'):
        frames.px4_rotation(42)
