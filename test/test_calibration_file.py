"""
Stored calibration and the replay's calibration outputs.

redundant_imu_fdi/calibration_file.py on its own (atomic write, exact read-back, every
way a file can be unusable), then through ``redundant-imu-fdi replay``: a calibration
learned on one log serves the next log of the same vehicle, a bad file warns and
calibrates afresh, noise configured 3x the data's warns per channel, an inconsistent
alarm is an event and an ERROR, and two 3-axis IMUs get one status per device.

Simulated sensor sets: the same Table 1 errors (one seeded draw, "the vehicle") with
other noise and motion seeds for each "log". 1 deg/h white noise, 50 Hz, dodecahedron.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
import re

import numpy as np
import pytest
from redundant_imu_fdi import calibration_file as cf
from redundant_imu_fdi.bag.synth import write_sim_bag
from redundant_imu_fdi.cli.main import main
from redundant_imu_fdi.cli.replay import calibration_target
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.monitor import Mode
from redundant_imu_fdi.core.pipeline import FdiPipeline
from redundant_imu_fdi.sim import ConstantRate, Fault, simulate, SmoothRandom, table1_errors
from redundant_imu_fdi_msgs.msg import IsolationEvent
from rosbags.highlevel import AnyReader
import yaml

SIGMA = 4.8481e-6  # rad/s (1 deg/h), the simulator's noise
STAMP0 = 1_700_000_000.0
GEOMETRY = Geometry.dodecahedron()
VEHICLE = table1_errors(GEOMETRY, np.random.default_rng(11))  # one sensor set's errors
NS = '/redundant_imu_fdi'
OK, WARN, ERROR = 0, 1, 2  # DiagnosticStatus levels as rosbags reads them (ints)


def _feed(pipeline: FdiPipeline, sim) -> list:
    """Return the simulated sample-sets through the pipeline, sensor by sensor, in stamp order."""
    out = []
    for k, t in enumerate(sim.t):
        for i in range(sim.measurements.shape[1]):
            out += pipeline.push(i, STAMP0 + t, float(sim.measurements[k, i]))
    return out + pipeline.flush()


def _params(path: Path, **params) -> Path:
    # rcl reads a bare y as a bool (PyYAML writes it bare): quote it as a ROS user must
    text = yaml.safe_dump({'/**': {'ros__parameters': params}})
    path.write_text(re.sub(r'(?m)^(\s*- )y$', r'\1"y"', text))
    return path


def _messages(mcap: Path, topic: str) -> list:
    with AnyReader([mcap]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [
            reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)
        ]


def _set_status(arr):
    return next(s for s in arr.status if s.name.endswith(': gyro set'))


# ------------------------------------------------------------------ the module
CFG = FdiConfig.defaults().replace(calibration_time=2.0)


@pytest.fixture(scope='module')
def calibrated():
    """Return a pipeline after a 2 s calibration in motion, and the document it stores."""
    pipeline = FdiPipeline(CFG)
    ended = []
    pipeline.on_calibrated = ended.append
    sim = simulate(GEOMETRY, 3.0, trajectory=SmoothRandom(seed=5), errors=VEHICLE, seed=5)
    _feed(pipeline, sim)
    assert len(ended) == 1  # one end of calibration, at 2 s of stamp time
    store = cf.CalibrationStore('', CFG.sample_rate)
    doc = cf.document(pipeline.monitor.calibration_state(), ended[0], CFG.sample_rate)
    return pipeline, store, doc, ended[0]


def test_write_is_atomic_and_reads_back_exactly(calibrated, tmp_path, monkeypatch):
    _, _, doc, stamp = calibrated
    path = tmp_path / 'sub' / 'calibration.yaml'
    cf.write(path, doc)  # creates the directory
    back = cf.read(path, CFG.sample_rate)
    for key in cf.STATE_KEYS:
        assert back[key] == doc[key], key  # floats round-trip bit for bit (repr)
    assert back['stamp'] == stamp and back['sample_rate'] == 50.0 and back['format'] == cf.FORMAT
    assert os.listdir(path.parent) == ['calibration.yaml']  # no temporary file left
    before = path.read_bytes()

    def broken_replace(src, dst):
        raise OSError('disk full')
    monkeypatch.setattr(cf.os, 'replace', broken_replace)
    with pytest.raises(OSError, match='disk full'):
        cf.write(path, {**doc, 'noise_std': [1.0] * 6})
    assert path.read_bytes() == before  # the old file, whole
    assert os.listdir(path.parent) == ['calibration.yaml']


def test_a_loaded_calibration_monitors_from_the_first_sample(calibrated, tmp_path):
    pipeline, _, doc, _ = calibrated
    path = tmp_path / 'calibration.yaml'
    cf.write(path, doc)
    fresh = FdiPipeline(CFG)
    store = cf.CalibrationStore(str(path), CFG.sample_rate, CFG.calibration_max_age)
    res = store.load_into(fresh.monitor)
    assert res.loaded and not res.warning and store.warning == '' and 'loaded' in store.status
    assert fresh.monitor.mode is Mode.MONITORING
    state = fresh.monitor.calibration_state()
    for key in ('digest', 'names', 'noise_std'):
        assert state[key] == doc[key], key
    # the filter holds x as x_bar + blend b_hat (two-stage form): loading splits the file's x
    # into those and the state joins them again, a rounding of one ulp of the largest term
    for key in ('x', 'b'):
        np.testing.assert_allclose(state[key], doc[key], rtol=0,
                                   atol=4e-16 * np.abs(doc[key]).max(), err_msg=key)
    # symmetrised on load: its asymmetry was rounding, ~1e-12 of its largest entry
    np.testing.assert_allclose(state['P'], doc['P'], rtol=0, atol=1e-12 * np.abs(doc['P']).max())
    sim = simulate(GEOMETRY, 0.2, trajectory=ConstantRate((0.0, 0.0, 0.0)), errors=VEHICLE, seed=6)
    results = _feed(fresh, sim)
    assert results[0].mode is Mode.MONITORING and results[0].processed
    assert results[0].threshold == pytest.approx(pipeline.monitor.threshold)


def _corrupt(text: str, doc: dict) -> str:
    return text[: len(text) // 2] + '\n  - [unclosed'


BAD_FILES = [  # (id, how the file or the configuration differs, status)
    ('not_yaml', lambda text, doc: '\x00\x01: [', 'corrupt'),
    ('truncated', _corrupt, 'corrupt'),
    ('a_list', lambda text, doc: '- 1\n- 2\n', 'corrupt'),
    ('other_format', lambda text, doc: yaml.safe_dump({**doc, 'format': 2}), 'corrupt'),
    (
        'no_P',
        lambda text, doc: yaml.safe_dump({k: v for k, v in doc.items() if k != 'P'}),
        'corrupt',
    ),
    ('nan_bias', lambda text, doc: yaml.safe_dump({**doc, 'b': [math.nan] * 6}), 'corrupt'),
    (
        'other_names',
        lambda text, doc: yaml.safe_dump({**doc, 'names': [f'g{i}' for i in range(6)]}),
        'mismatch',
    ),
    ('other_rate', lambda text, doc: yaml.safe_dump({**doc, 'sample_rate': 100.0}), 'mismatch'),
    (
        '31_days_old',
        lambda text, doc: yaml.safe_dump(
            {**doc, 'written_unix': doc['written_unix'] - 31 * 86400}
        ),
        'stale',
    ),
]


@pytest.mark.parametrize('make, status', [b[1:] for b in BAD_FILES], ids=[b[0] for b in BAD_FILES])
def test_an_unusable_file_is_a_warning_and_a_fresh_calibration(calibrated, tmp_path, make, status):
    _, _, doc, _ = calibrated
    path = tmp_path / 'calibration.yaml'
    cf.write(path, doc)
    path.write_text(make(path.read_text(), doc))
    fresh = FdiPipeline(CFG)
    store = cf.CalibrationStore(str(path), CFG.sample_rate, CFG.calibration_max_age)
    res = store.load_into(fresh.monitor)  # never raises
    assert res.status == status and res.warning and not res.loaded
    assert (
        store.warning == res.message
        and f'({status}: ' in res.message
        and 'calibrating afresh' in res.message
    )
    assert fresh.monitor.mode is Mode.CALIBRATING
    sim = simulate(GEOMETRY, 2.5, trajectory=SmoothRandom(seed=7), errors=VEHICLE, seed=7)
    results = _feed(fresh, sim)
    assert results[0].mode is Mode.CALIBRATING and results[-1].mode is Mode.MONITORING
    assert sum(r.calibrated for r in results) == 1


def test_another_geometry_is_a_mismatch(calibrated, tmp_path):
    _, _, doc, _ = calibrated
    path = tmp_path / 'calibration.yaml'
    cf.write(path, doc)
    # two gyros swapped: same names, other axes
    axes = np.asarray(CFG.sensor_axes)[[1, 0, 2, 3, 4, 5]]
    other = CFG.replace(sensor_axes=axes.ravel().tolist())
    fresh = FdiPipeline(other)
    res = cf.CalibrationStore(str(path), other.sample_rate).load_into(fresh.monitor)
    assert res.status == 'mismatch' and 'other sensor axes' in res.message
    assert fresh.monitor.mode is Mode.CALIBRATING


def test_no_file_is_a_first_start_and_age_limits(calibrated, tmp_path):
    _, _, doc, _ = calibrated
    path = tmp_path / 'calibration.yaml'
    fresh = FdiPipeline(CFG)
    res = cf.CalibrationStore(str(path), CFG.sample_rate, CFG.calibration_max_age).load_into(
        fresh.monitor
    )
    assert res.status == 'none' and not res.warning  # a first start: not a warning
    assert cf.CalibrationStore('', CFG.sample_rate).load_into(fresh.monitor).status == 'off'
    old = {**doc, 'written_unix': doc['written_unix'] - 400 * 86400}
    cf.write(path, old)
    assert (
        cf.CalibrationStore(str(path), CFG.sample_rate, 0.0)
        .load_into(FdiPipeline(CFG).monitor)
        .loaded
    )
    # the clock is behind the file
    future = {**doc, 'written_unix': doc['written_unix'] + 400 * 86400}
    cf.write(path, future)
    assert (
        cf.CalibrationStore(str(path), CFG.sample_rate, 86400.0)
        .load_into(FdiPipeline(CFG).monitor)
        .loaded
    )


def test_replay_writes_only_where_told():
    default = FdiConfig.defaults()
    assert calibration_target(default, None) == ''  # the node's default path: the vehicle's file
    assert (
        calibration_target(
            default.replace(calibration_file='~/.ros/redundant_imu_fdi/calibration.yaml'), None
        )
        == ''
    )
    assert (
        calibration_target(default.replace(calibration_file='/tmp/x/cal.yaml'), None)
        == '/tmp/x/cal.yaml'
    )
    assert calibration_target(default.replace(calibration_file=''), None) == ''
    assert calibration_target(default, 'out/cal.yaml') == 'out/cal.yaml'


# --------------------------------------------------------------------- replay
@pytest.fixture(scope='module')
def logs(tmp_path_factory):
    """
    Two logs of one vehicle.

    A (36 s in motion: the default 30 s calibration), and B (12 s at rest, a 10 sigma bias on
    gyro_5 from 6 s).
    """
    tmp = tmp_path_factory.mktemp('logs')
    a = simulate(GEOMETRY, 36.0, trajectory=SmoothRandom(seed=1), errors=VEHICLE, seed=1)
    b = simulate(GEOMETRY, 12.0, trajectory=ConstantRate((0.0, 0.0, 0.0)), errors=VEHICLE, seed=2,
                 faults=(Fault(sensor=4, kind='bias', onset=6.0, size=10.0),))
    return tmp, write_sim_bag(tmp / 'a.mcap', a), write_sim_bag(tmp / 'b.mcap', b)


def test_a_calibration_learned_on_one_log_serves_the_next(logs, tmp_path):
    _, a, b = logs
    cal = tmp_path / 'vehicle' / 'calibration.yaml'
    assert (
        main(
            [
                'replay',
                str(a),
                '--out',
                str(tmp_path / 'a'),
                '--no-plots',
                '--calibration-out',
                str(cal),
            ]
        )
        == 0
    )
    s = json.loads((tmp_path / 'a' / 'summary.json').read_text())
    assert s['calibration']['writes'] == 1 and s['calibration']['written_to'] == str(cal)
    assert s['first_epoch_mode'] == 'calibrating' and s['isolations'] == []
    assert cf.read(cal, 50.0)['names'] == s['sensors']

    assert (
        main(
            [
                'replay',
                str(b),
                '--out',
                str(tmp_path / 'b'),
                '--no-plots',
                '--calibration',
                str(cal),
            ]
        )
        == 0
    )
    s = json.loads((tmp_path / 'b' / 'summary.json').read_text())
    assert s['calibration']['load_status'] == 'loaded' and s['calibration']['writes'] == 0
    # booted at rest, monitoring from the first sample
    assert s['first_epoch_mode'] == 'monitoring'
    # 10 sigma on gyro_5 at 6 s: isolated within 0.5 s as after a calibration of its own
    # (each sample adds ~20 to a CUSUM against B ~ 24), and nothing else
    assert [(e['sensor'], e['reason']) for e in s['isolations']] == [('gyro_5', 'sprt')]
    assert 6.0 <= s['isolations'][0]['stamp'] - STAMP0 <= 6.5
    msgs = _messages(tmp_path / 'b' / 'fdi.mcap', f'{NS}/calibration')
    assert [(m.source, m.file) for m in msgs] == [('loaded', str(cal))]
    # learned from the first log's 30 s: the estimate covers the largest parity
    # component, so it is at or a few standard errors (7 % each) above the truth
    assert all(SIGMA * 0.95 <= v <= SIGMA * 1.25 for v in msgs[0].noise_std)

    # the same log without it spends its 12 s calibrating (30 s): the fault goes unseen
    assert main(['replay', str(b), '--out', str(tmp_path / 'b0'), '--no-plots']) == 0
    s0 = json.loads((tmp_path / 'b0' / 'summary.json').read_text())
    assert s0['first_epoch_mode'] == 'calibrating' and s0['isolations'] == []


@pytest.mark.parametrize('bad', ['corrupt', 'mismatch'])
def test_replay_with_a_bad_calibration_fails_or_with_fallback_warns_and_calibrates(
    logs, tmp_path, capsys, bad
):
    _, a, _ = logs
    cal = tmp_path / 'calibration.yaml'
    if bad == 'corrupt':
        cal.write_text('format: 1\nnames: [gyro_1\n')
    else:  # a calibration of another sensor set (the two-IMU channels renamed)
        doc = {'format': 1, 'written_unix': 0.0, 'sample_rate': 50.0, 'digest': '0' * 16,
               'names': [f'imu_{i}' for i in range(6)], 'noise_estimate': [SIGMA] * 6,
               'noise_std': [SIGMA] * 6, 'x': [0.0] * 18, 'b': [0.0] * 6,
               'P': np.eye(24).tolist(), 'motion': {'coef': [0.0, 0.0]}}
        cf.write(cal, doc)
    out = tmp_path / 'out'
    args = ['replay', str(a), '--out', str(out), '--no-plots', '--calibration', str(cal),
            '--calibration-out', str(cal)]
    assert main(args) == 2  # the file was asked for: unusable is an error without the option
    assert f'({bad}: ' in capsys.readouterr().err
    assert main(args + ['--calibration-fallback']) == 0
    assert f'({bad}: ' in capsys.readouterr().err
    s = json.loads((out / 'summary.json').read_text())
    assert s['calibration']['load_status'] == bad and s['first_epoch_mode'] == 'calibrating'
    assert s['calibration']['writes'] == 1 and s['calibration']['warning'] == ''
    assert cf.read(cal, 50.0)['names'] == s['sensors']  # the fresh calibration replaced it
    diags = _messages(out / 'fdi.mcap', '/diagnostics')
    first, last = _set_status(diags[0]), _set_status(diags[-1])
    assert first.level == WARN and f'({bad}: ' in first.message
    assert last.level == OK and 'stored' in {kv.key: kv.value for kv in last.values}['calibration']


def test_replay_with_a_missing_calibration_file_is_an_error(logs, tmp_path):
    _, a, _ = logs
    assert main(['replay', str(a), '--out', str(tmp_path), '--no-plots', '--calibration',
                 str(tmp_path / 'nowhere.yaml')]) == 2


def test_noise_configured_3x_the_datas_warns_naming_each_channel(logs, tmp_path):
    _, a, _ = logs
    params = _params(tmp_path / 'p.yaml', noise_std=3 * SIGMA)
    assert (
        main(
            ['replay', str(a), '--params', str(params), '--out', str(tmp_path / 'o'), '--no-plots']
        )
        == 0
    )
    s = json.loads((tmp_path / 'o' / 'summary.json').read_text())
    names = [f'gyro_{i}' for i in range(1, 7)]
    assert [w['sensor'] for w in s['noise_warnings']] == names
    for n in names:
        est, in_use = s['noise'][n]['estimate'], s['noise'][n]['in_use']
        # the estimate is of the simulator's sigma: per sensor on a skewed set within about +-30 %
        # (core/noise.py); [0.5, 1.5] sigma keeps it on the warning side of 3 sigma / 2
        assert 0.5 * SIGMA < est < 1.5 * SIGMA, (n, est)
        assert s['noise'][n]['configured'] == pytest.approx(3 * SIGMA)
        assert in_use == pytest.approx(3 * SIGMA)  # the larger of configured and data
    assert s['isolations'] == []
    last = _messages(tmp_path / 'o' / 'fdi.mcap', '/diagnostics')[-1]
    by = {st.name: st for st in last.status}
    for n in names:
        st = by[f'redundant_imu_fdi: {n}']
        est = s['noise'][n]['estimate']
        assert st.level == WARN
        assert f'noise {est:.3g} rad/s measured, {3 * SIGMA:.3g} rad/s configured' in st.message
    gs = _set_status(last)
    assert gs.level == WARN and 'more than 2x on gyro_1, gyro_2' in gs.message
    cal = _messages(tmp_path / 'o' / 'fdi.mcap', f'{NS}/calibration')
    assert (
        len(cal) == 1
        and cal[0].source == 'calibrated'
        and list(cal[0].noise_warning) == [True] * 6
    )
    assert list(cal[0].noise_estimate) == pytest.approx([s['noise'][n]['estimate'] for n in names])


def test_two_faults_at_once_are_one_inconsistent_event_and_an_error(tmp_path):
    """
    Six single-gyro devices.

    10 sigma on gyro_1 and gyro_4 at 14 s. The first alarm isolates one of them; the second device
    alarming within cascade_window (1 s) is not a second isolation but one inconsistent event,
    latched (the faults stay).
    """
    sim = simulate(GEOMETRY, 20.0, trajectory=SmoothRandom(seed=3), errors=VEHICLE, seed=3,
                   faults=(Fault(sensor=0, kind='bias', onset=14.0, size=10.0),
                           Fault(sensor=3, kind='bias', onset=14.0, size=10.0)))
    bag = write_sim_bag(tmp_path / 'two_faults.mcap', sim)
    params = _params(tmp_path / 'p.yaml', calibration_time=10.0)
    assert (
        main(
            [
                'replay',
                str(bag),
                '--params',
                str(params),
                '--out',
                str(tmp_path / 'o'),
                '--no-plots',
            ]
        )
        == 0
    )
    s = json.loads((tmp_path / 'o' / 'summary.json').read_text())
    assert len(s['isolations']) == 1 and s['isolations'][0]['sensor'] in ('gyro_1', 'gyro_4')
    assert len(s['inconsistent']) == 1 and s['detections_not_isolable'] == []
    inc = s['inconsistent'][0]
    assert inc['index'] == -1 and inc['sensor'] is None
    # The first alarm: no sample of a 10 sigma bias on one gyro is gross (about 7 sigma_p, under
    # GROSS_Z), so each SPRT step adds at most B / (evidence_time * rate): it comes after the
    # onset and within evidence_time of it, plus 0.5 s for the two-stage filter absorbing part
    # of the step. The second device alarms within cascade_window of that isolation.
    cfg = FdiConfig.defaults()
    first = s['isolations'][0]['stamp'] - STAMP0
    assert 14.0 <= first <= 14.0 + cfg.evidence_time + 0.5, first
    assert first < inc['stamp'] - STAMP0 <= first + cfg.cascade_window, (first, inc['stamp'])
    events = _messages(tmp_path / 'o' / 'fdi.mcap', f'{NS}/isolation_events')
    last = events[-1]
    assert (last.reason, last.reason_text, last.sensor_index, last.sensor_name) == (
        IsolationEvent.REASON_INCONSISTENT, 'inconsistent', -1, '')
    gs = _set_status(_messages(tmp_path / 'o' / 'fdi.mcap', '/diagnostics')[-1])
    values = {kv.key: kv.value for kv in gs.values}
    assert gs.level == ERROR and 'inconsistent: a second device alarmed' in gs.message
    assert values['inconsistent'] == 'true' and values['inconsistent_reason'].startswith(
        'a second device'
    )


def test_two_imus_get_a_status_per_device_and_lose_a_whole_one(tmp_path):
    """
    bags/two_imus.yaml's layout (two 3-axis IMUs, dodecahedron channels) with device_names.

    10 sigma on gyro_2 (imu_a) at 14 s: device scope takes imu_a out.
    """
    topics, fields = ['/imu_a/data'] * 3 + ['/imu_b/data'] * 3, ['x', 'y', 'z'] * 2
    sim = simulate(GEOMETRY, 16.0, trajectory=SmoothRandom(seed=3), errors=VEHICLE, seed=3,
                   faults=(Fault(sensor=1, kind='bias', onset=14.0, size=10.0),))
    bag = write_sim_bag(tmp_path / 'imus.mcap', sim, topics=topics, fields=fields)
    params = _params(tmp_path / 'p.yaml', sensor_topics=topics, sensor_fields=fields,
                     device_names=['imu_a', 'imu_b'], calibration_time=10.0)
    assert (
        main(
            [
                'replay',
                str(bag),
                '--params',
                str(params),
                '--out',
                str(tmp_path / 'o'),
                '--no-plots',
            ]
        )
        == 0
    )
    s = json.loads((tmp_path / 'o' / 'summary.json').read_text())
    assert sorted(e['sensor'] for e in s['isolations']) == ['gyro_1', 'gyro_2', 'gyro_3']
    assert len({e['stamp'] for e in s['isolations']}) == 1  # one stamp for the whole device
    assert [
        e.device for e in _messages(tmp_path / 'o' / 'fdi.mcap', f'{NS}/isolation_events')
    ] == ['imu_a'] * 3
    diags = _messages(tmp_path / 'o' / 'fdi.mcap', '/diagnostics')
    for arr, level_a in ((diags[0], OK), (diags[-1], ERROR)):
        by = {st.name: st for st in arr.status}
        a, b = by['redundant_imu_fdi: device imu_a'], by['redundant_imu_fdi: device imu_b']
        assert (a.hardware_id, b.hardware_id) == ('imu_a', 'imu_b')
        assert a.level == level_a and b.level == OK
        assert [by[f'redundant_imu_fdi: gyro_{i}'].hardware_id for i in range(1, 7)] == [
            'imu_a'
        ] * 3 + ['imu_b'] * 3
    a = {st.name: st for st in diags[-1].status}['redundant_imu_fdi: device imu_a']
    assert all(f'gyro_{i}: isolated (sprt)' in a.message for i in (1, 2, 3))
    assert {kv.key: kv.value for kv in a.values}['isolated'] == '3'
