"""
replay, replay --summary-only and fleet with accelerometers.

The bag of test_node_accel.py (four IMUs, a 10-sigma bias on imu3_ay from 20 s) through the node's
pipeline offline; accelerometer isolations listed like the gyros' by name, with their kind, and the
per-sensor statistics covering both.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
from redundant_imu_fdi.bag.typestore import typestore
from redundant_imu_fdi.cli.main import main
from rosbags.rosbag2 import Reader
from test_node_accel import ACCELS, GYROS, make_bag, ONSET, parameters, write_params

NS = '/redundant_imu_fdi'
FAULTY = ['imu3_ax', 'imu3_ay', 'imu3_az']


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('replay_accel')
    path = tmp / 'logs' / 'veh' / 'accel_fault.mcap'
    path.parent.mkdir(parents=True)
    make_bag(path)
    params = write_params(tmp / 'accel.yaml', **parameters(calibration_file=''))
    return {'bag': path, 'params': params, 'tmp': tmp}


@pytest.fixture(scope='module')
def full(bag):
    out = bag['tmp'] / 'full'
    assert (
        main(['replay', str(bag['bag']), '--params', str(bag['params']), '--out', str(out)]) == 0
    )
    return json.loads((out / 'summary.json').read_text()), out


def test_summary_lists_accelerometer_isolations_by_name_and_kind(full):
    s, _ = full
    acc = [e for e in s['isolations'] if e['kind'] == 'accel']
    gyr = [e for e in s['isolations'] if e['kind'] == 'gyro']
    assert (
        sorted(e['sensor'] for e in acc) == FAULTY
        and sorted(e['sensor'] for e in gyr) == GYROS[6:9]
    )
    first = next(e for e in acc if e['sensor'] == 'imu3_ay')
    assert first['index'] == ACCELS.index('imu3_ay') == 7 and first['reason'] == 'sprt'
    assert ONSET <= first['stamp'] <= ONSET + 0.5 and first['llr'] >= first['threshold']
    assert first['threshold'] == pytest.approx(s['accel_threshold'])
    assert all(e['index'] == ACCELS.index(e['sensor']) for e in acc)
    assert s['accel_sensors'] == ACCELS and s['sensors'] == GYROS
    assert s['accel_active_sensors_final'] == [a for a in ACCELS if a not in FAULTY]
    assert s['active_sensors_final'] == [g for g in GYROS if g not in GYROS[6:9]]
    assert s['detections_not_isolable'] == [] and s['inconsistent'] == []


def test_summary_per_sensor_statistics_include_the_accelerometers(full):
    s, _ = full
    assert list(s['rejected_by_sensor']) == GYROS + ACCELS and s['rejected_samples'] == 0
    assert list(s['noise']) == GYROS + ACCELS
    # the noise learned in calibration, m/s^2 for the accelerometers (0.06 simulated; the
    # estimate in turns is up to 20 % high, measured 0.067-0.070)
    for a in ACCELS:
        assert s['noise'][a]['kind'] == 'accel' and 0.05 <= s['noise'][a]['estimate'] <= 0.08
    assert s['noise']['imu1_gx']['kind'] == 'gyro' and s['noise']['imu1_gx']['estimate'] < 0.01
    assert set(s['accel_motion_coefficients']) == {'c_w', 'c_a'}
    assert 0.5 < s['accel_max_llr_fraction_of_threshold']  # the fault went over B
    assert s['accel_threshold_final'] > 0 and s['topics_not_read'] == []


def test_fdi_mcap_carries_the_accelerometer_outputs(full, bag):
    s, out = full
    store = typestore()
    with Reader(out / 'fdi.mcap') as reader:
        conns = {c.topic: c for c in reader.connections}

        def read(topic):
            return [
                store.deserialize_cdr(d, c.msgtype)
                for c, _, d in reader.messages(connections=[conns[topic]])
            ]

        events = read(f'{NS}/isolation_events')
        assert sorted((e.sensor_kind, e.sensor_name) for e in events) == sorted(
            [('accel', a) for a in FAULTY] + [('gyro', g) for g in GYROS[6:9]])
        health, accel_health = read(f'{NS}/health'), read(f'{NS}/accel_health')
        assert list(accel_health[-1].names) == ACCELS and accel_health[-1].mode == 'monitoring'
        assert [bool(a) for a in accel_health[-1].active] == [a not in FAULTY for a in ACCELS]
        assert [h.header.stamp for h in accel_health] == [h.header.stamp for h in health]
        fused = read(f'{NS}/fused_imu')
        f = fused[-1].linear_acceleration
        assert (
            np.isfinite([f.x, f.y, f.z]).all() and fused[-1].linear_acceleration_covariance[0] > 0
        )
        diag = read('/diagnostics')[-1]
        by = {st.name: st for st in diag.status}
        assert (
            by['redundant_imu_fdi: imu3_ay'].level == 2
            and 'sprt' in by['redundant_imu_fdi: imu3_ay'].message
        )
        assert 'redundant_imu_fdi: accel set' in by
        cal = read(f'{NS}/accel_calibration')
        assert list(cal[-1].names) == ACCELS and len(cal[-1].noise_std) == 12
        assert cal[-1].header.stamp == read(f'{NS}/calibration')[-1].header.stamp
    assert (out / 'accel_llr.png').stat().st_size > 5000


def test_summary_only_gives_the_same_summary(full, bag, monkeypatch):
    """
    The compiled batch pass (fast/replay.py) with accelerometers: the full replay's summary.

    Every key but the timings equal: the isolations by name, kind and stamp, the max fractions of
    both sets, the noise. The pass is the batch one (the assembler kernel took the samples, both
    Monitors ran compiled epochs), not the per-sample loop.
    """
    from redundant_imu_fdi.fast.assembly import BatchAssembler
    from redundant_imu_fdi.fast.monitor import FastMonitor

    s, _ = full
    made, monitors = [], []
    init, fast_init = BatchAssembler.__init__, FastMonitor.__init__

    def spy(self, *a, **k):
        init(self, *a, **k)
        made.append(self)

    def spy_monitor(self, *a, **k):
        fast_init(self, *a, **k)
        monitors.append(self)

    monkeypatch.setattr(BatchAssembler, '__init__', spy)
    monkeypatch.setattr(FastMonitor, '__init__', spy_monitor)
    out = bag['tmp'] / 'summary_only'
    assert main(['replay', str(bag['bag']), '--params', str(bag['params']), '--out', str(out),
                 '--summary-only']) == 0
    t = json.loads((out / 'summary.json').read_text())
    assert not (out / 'fdi.mcap').exists()
    (asm,) = made
    samples = len(GYROS + ACCELS) * t['epochs']
    assert asm.m == len(GYROS + ACCELS) and asm.kernel_samples > 0.9 * samples, asm.kernel_samples
    gyro, accel = monitors  # both swapped in (fast/swap.use_fast), both ran compiled epochs
    assert accel.names == tuple(ACCELS) and gyro.fast_epochs > 0 and accel.fast_epochs > 0
    assert t['accel_max_llr_fraction_of_threshold'] >= 1 and any(
        e['kind'] == 'accel' for e in t['isolations'])
    skip = {'elapsed_s', 'epochs_per_second', 'setup_s'}
    assert {k: v for k, v in t.items() if k not in skip} == {
        k: v for k, v in s.items() if k not in skip
    }


def test_fleet_entries_carry_the_accelerometers(full, bag):
    s, _ = full
    out = bag['tmp'] / 'fleet'
    rc = main(
        ['fleet', str(bag['tmp'] / 'logs'), '--params', str(bag['params']), '--out', str(out)]
    )
    assert rc == 1  # every bag ok, a sensor isolated
    doc = json.loads((out / 'fleet.json').read_text())
    assert doc['sensors'] == GYROS and doc['accel_sensors'] == ACCELS
    (e,) = doc['bags']
    assert (
        e['isolations'] == s['isolations']
        and e['accel_active_sensors_final'] == s['accel_active_sensors_final']
    )
    assert list(e['sensors']) == GYROS + ACCELS
    assert (
        e['sensors']['imu3_ay']['kind'] == 'accel'
        and e['sensors']['imu3_ay']['max_llr_fraction_of_threshold'] >= 1
    )
    assert e['sensors']['imu3_ay']['noise_estimate'] == pytest.approx(
        s['noise']['imu3_ay']['estimate'], rel=1e-12
    )
    assert all(
        e['sensors'][a]['max_llr_fraction_of_threshold'] < 1.0 for a in ACCELS if a not in FAULTY
    )
    md = (out / 'fleet.md').read_text()
    assert 'imu3_ay' in md
    # the accelerometers' noise over time: a figure of their own (m/s^2)
    png = out / 'fleet_accel_noise.png'
    assert '(fleet_accel_noise.png)' in md and png.stat().st_size > 5000


def test_an_accelerometer_topic_not_in_the_bag_is_named(bag, tmp_path):
    params = write_params(
        tmp_path / 'p.yaml',
        **parameters(
            calibration_file='',
            accel_topics=[f'/acc/{a}' for a in ACCELS],
            accel_types=['vector3_stamped'],
        ),
    )
    assert main(['replay', str(bag['bag']), '--params', str(params), '--out', str(tmp_path / 'o'),
                 '--summary-only']) == 0
    s = json.loads((tmp_path / 'o' / 'summary.json').read_text())
    assert [d['sensor'] for d in s['topics_not_read']] == ACCELS
    assert s['topics_not_read'][0] == {
        'sensor': 'imu1_ax',
        'topic': '/acc/imu1_ax',
        'configured': 'geometry_msgs/msg/Vector3Stamped',
        'found': None,
    }
    # never heard from, the accelerometers time out; on topics of their own they are
    # devices of their own, so the gyros stay (device scope couples a topic's channels)
    assert [(e['sensor'], e['reason']) for e in s['isolations']] == [
        (a, 'timeout') for a in ACCELS
    ]
    assert s['active_sensors_final'] == GYROS and s['accel_active_sensors_final'] == []
