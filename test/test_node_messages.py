"""ros/conversions.py and ros/diagnostics.py without DDS: messages from core results."""
import math
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
import numpy as np
import pytest
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core import monitor
from redundant_imu_fdi.core.geometry import Capability, Geometry
from redundant_imu_fdi.ros import conversions as conv
from redundant_imu_fdi.ros.diagnostics import diagnostic_array, hardware_ids, SensorState, SetState
from redundant_imu_fdi_msgs.msg import IsolationEvent
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64

ROOT = Path(__file__).resolve().parents[1]


def _result(stamp=1700000012.25, m=6, seed=0):
    rng = np.random.default_rng(seed)
    g = Geometry.dodecahedron()
    sigma = np.full(m, 4.8481e-6)
    return monitor.EpochResult(
        stamp=stamp,
        mode=monitor.Mode.MONITORING,
        processed=True,
        fused_rate=rng.normal(size=3),
        fused_covariance=g.fused_covariance(sigma),
        parity=rng.normal(size=m),
        modified_parity=rng.normal(size=m),
        controlled_parity=rng.normal(size=m),
        llr=np.abs(rng.normal(size=m)),
        threshold=12.5,
        active=np.array([True, True, False, True, True, True]),
        present=np.ones(m, bool),
        events=(),
    )


def test_inputs_give_stamp_and_value():
    imu = Imu()
    imu.header.stamp.sec, imu.header.stamp.nanosec = 1700000001, 250_000_000
    imu.angular_velocity.x, imu.angular_velocity.y = 0.1, -0.2
    assert conv.imu_sample(imu, 'y') == (1700000001.25, -0.2)
    v = Vector3Stamped()
    v.header.stamp.sec = 5
    v.vector.z = 3.0
    assert conv.sample_extractor('vector3_stamped', 'z')(v) == (5.0, 3.0)
    assert conv.float64_sample(Float64(data=2.5), 7.0) == (7.0, 2.5)
    with pytest.raises(ValueError, match='sensor_types'):
        conv.sample_extractor('twist', 'x')


def test_stamp_round_trip_to_the_nanosecond():
    for t in (1700000020.0, 1700000020.123456789, 0.5):
        st = conv.sec_to_stamp(t)
        assert 0 <= st.nanosec < 1_000_000_000
        assert abs(conv.stamp_to_sec(st) - t) < 1e-6  # float64 at 1.7e9 s resolves ~0.2 us
    assert conv.sec_to_stamp(math.nan).sec == 0


def test_fused_imu_follows_rep145():
    r = _result()
    msg = conv.fused_imu_msg(r, 'base_link')
    assert msg.header.frame_id == 'base_link'
    assert conv.stamp_to_sec(msg.header.stamp) == pytest.approx(r.stamp, abs=1e-6)
    assert [
        msg.angular_velocity.x,
        msg.angular_velocity.y,
        msg.angular_velocity.z,
    ] == pytest.approx(r.fused_rate)
    np.testing.assert_allclose(
        np.reshape(msg.angular_velocity_covariance, (3, 3)), r.fused_covariance
    )
    assert msg.orientation_covariance[0] == -1 and msg.linear_acceleration_covariance[0] == -1
    reused = conv.fused_imu_msg(r, 'base_link', out=Imu())
    assert reused.orientation_covariance[0] == -1
    nan = monitor.EpochResult(**{**r.__dict__, 'fused_rate': np.full(3, np.nan),
                                 'fused_covariance': np.full((3, 3), np.nan)})
    assert conv.fused_imu_msg(nan, 'b').angular_velocity_covariance[0] == -1  # "not provided"


def test_health_msg_arrays_in_sensor_order():
    r = _result()
    names = [f'gyro_{i + 1}' for i in range(6)]
    msg = conv.health_msg(r, names, 'advanced', 'base_link')
    assert msg.mode == 'monitoring' and msg.method == 'advanced' and msg.threshold == 12.5
    assert list(msg.names) == names
    np.testing.assert_array_equal(msg.llr, r.llr)
    np.testing.assert_array_equal(msg.controlled_parity, r.controlled_parity)
    assert list(msg.active) == [True, True, False, True, True, True]


@pytest.mark.parametrize(
    'reason,code',
    [
        ('sprt', IsolationEvent.REASON_SPRT),
        ('timeout', IsolationEvent.REASON_TIMEOUT),
        ('detected_not_isolable', IsolationEvent.REASON_DETECTED_NOT_ISOLABLE),
    ],
)
def test_isolation_event_msg(reason, code):
    index = -1 if reason == 'detected_not_isolable' else 2
    ev = monitor.IsolationEvent(
        stamp=1700000020.4,
        sensor_index=index,
        sensor_name='gyro_3' if index >= 0 else '',
        reason=reason,
        llr=14.0,
        threshold=12.5,
        onset_stamp=1700000020.02,
        active_sensors=('gyro_1', 'gyro_2', 'gyro_4', 'gyro_5', 'gyro_6'),
        capability=Capability.DETECTION_ONLY,
    )
    msg = conv.isolation_event_msg(ev)
    assert msg.reason == code and msg.reason_text == reason
    assert msg.sensor_index == index and msg.sensor_name == ('gyro_3' if index >= 0 else '')
    assert (
        msg.capability == IsolationEvent.CAPABILITY_DETECTION_ONLY
        and msg.capability_text == 'detection_only'
    )
    assert conv.stamp_to_sec(msg.onset) == pytest.approx(1700000020.02, abs=1e-6)
    assert len(msg.active_sensors) == 5


def _levels(arr):
    return {s.name: s.level[0] for s in arr.status}


def test_diagnostic_levels_and_values():
    cfg = FdiConfig.defaults()
    names, topics = list(cfg.sensor_names), list(cfg.sensor_topics)
    live = {'samples': 100, 'silent_for': 0.1, 'last_stamp': 1700000001.0}
    sensors = [
        SensorState(llr=1.0, rejected={'late': 2, 'duplicate': 1}, **live),      # OK
        # WARN: 7 > 0.5 * 12
        SensorState(llr=7.0, **live),
        SensorState(llr=0.0, active=False, isolation_reason='sprt', **live),   # ERROR
        SensorState(llr=0.0, samples=5, silent_for=2.0),                        # STALE: 2 s > 1 s
        # ERROR beats STALE
        SensorState(llr=0.0, active=False, isolation_reason='timeout', samples=5, silent_for=5.0),
        # never heard: STALE
        SensorState(),
    ]
    arr = diagnostic_array(
        conv.sec_to_stamp(10.0),
        names,
        topics,
        sensors,
        SetState(mode='monitoring', capability='isolation', threshold=12.0, epochs=99),
        cfg,
    )
    lv = _levels(arr)
    assert [lv[f'redundant_imu_fdi: {n}'] for n in names] == [
        DiagnosticStatus.OK[0], DiagnosticStatus.WARN[0], DiagnosticStatus.ERROR[0],
        DiagnosticStatus.STALE[0], DiagnosticStatus.ERROR[0], DiagnosticStatus.STALE[0]]
    by_name = {s.name: s for s in arr.status}
    g1 = by_name['redundant_imu_fdi: gyro_1']
    values = {kv.key: kv.value for kv in g1.values}
    assert g1.hardware_id == '/gyros/gyro_1'
    assert (
        values['rejected'] == '3' and values['rejected_late'] == '2' and values['samples'] == '100'
    )
    assert float(values['threshold']) == 12.0 and values['active'] == 'true'
    assert 'sprt' in by_name['redundant_imu_fdi: gyro_3'].message
    gs = by_name['redundant_imu_fdi: gyro set']
    set_values = {kv.key: kv.value for kv in gs.values}
    assert set_values['mode'] == 'monitoring' and set_values['active'] == '4'
    assert gs.level == DiagnosticStatus.WARN  # two gyros isolated


def test_set_status_error_without_fdi():
    cfg = FdiConfig.defaults()
    sensors = [
        SensorState(silent_for=0.0, active=i < 3, isolation_reason='' if i < 3 else 'sprt')
        for i in range(6)
    ]
    arr = diagnostic_array(conv.sec_to_stamp(1.0), cfg.sensor_names, cfg.sensor_topics, sensors,
                           SetState(mode='no_fdi', capability='none', threshold=12.0), cfg)
    assert arr.status[-1].level == DiagnosticStatus.ERROR


def test_shipped_parameter_file_is_the_defaults():
    """config/redundant_imu_fdi.yaml lists every parameter with its default value."""
    import yaml

    from redundant_imu_fdi.params_spec import PARAMS

    params = yaml.safe_load((ROOT / 'config' / 'redundant_imu_fdi.yaml').read_text())['/**'][
        'ros__parameters'
    ]
    # device_names and the accelerometers' names, topics, axes and positions default to
    # empty arrays, which a ROS parameter file cannot hold (no type): the file documents
    # them in comments
    empty = {p.name for p in PARAMS if p.is_array and not p.default}
    assert empty == {
        'device_names',
        'accel_names',
        'accel_topics',
        'accel_axes',
        'accel_positions',
    }
    assert set(params) == set(FdiConfig.defaults().to_ros_parameters()) - empty
    assert FdiConfig.from_mapping(params) == FdiConfig.defaults()


@pytest.mark.parametrize('state, level, words', [
    (SetState(mode='monitoring', sensitivity=0.2), DiagnosticStatus.WARN, '~/reset while moving'),
    (SetState(mode='detection_only', capability='detection_only', fault_detected=True),
     DiagnosticStatus.ERROR, 'not isolable'),
    (SetState(mode='monitoring', sensitivity=0.97), DiagnosticStatus.OK, 'monitoring'),
])
def test_set_status_reports_low_sensitivity_and_unisolable_fault(state, level, words):
    cfg = FdiConfig.defaults()
    sensors = [
        SensorState(active=True, samples=1, last_stamp=1.0, silent_for=0.0) for _ in range(6)
    ]
    if state.fault_detected:  # two isolated before the third fault
        sensors[0] = SensorState(active=False, isolation_reason='sprt')
        sensors[1] = SensorState(active=False, isolation_reason='sprt')
    arr = diagnostic_array(
        conv.sec_to_stamp(1.0), cfg.sensor_names, cfg.sensor_topics, sensors, state, cfg
    )
    st = arr.status[-1]
    assert st.level == level and words in st.message
    values = {kv.key: kv.value for kv in st.values}
    assert float(values['sensitivity']) == pytest.approx(state.sensitivity, abs=1e-3)
    assert values['fault_detected'] == str(state.fault_detected).lower()


def test_status_names_carry_the_node_name():
    cfg = FdiConfig.defaults()
    sensors = [SensorState(active=True, silent_for=0.0) for _ in range(6)]
    arr = diagnostic_array(conv.sec_to_stamp(1.0), cfg.sensor_names, cfg.sensor_topics, sensors,
                           SetState(mode='monitoring'), cfg, prefix='fdi_rear')
    assert [s.name for s in arr.status] == [f'fdi_rear: gyro_{i}' for i in range(1, 7)] + [
        f'fdi_rear: device /gyros/gyro_{i}' for i in range(1, 7)] + ['fdi_rear: gyro set']


def _two_imus() -> FdiConfig:
    return FdiConfig.from_yaml(ROOT / 'bags' / 'two_imus.yaml').replace(
        device_names=['imu_a', 'imu_b']
    )


def test_one_status_per_device_named_by_device_names_at_the_worst_channel_level():
    cfg = _two_imus()
    live = {'samples': 10, 'silent_for': 0.0, 'last_stamp': 1.0}
    # imu_a: WARN
    sensors = [SensorState(**live), SensorState(llr=7.0, **live), SensorState(**live),
               SensorState(**live), SensorState(active=False, isolation_reason='sprt', **live),
               SensorState(samples=10, silent_for=5.0, last_stamp=1.0)]  # imu_b: ERROR beats STALE
    arr = diagnostic_array(conv.sec_to_stamp(1.0), cfg.sensor_names, hardware_ids(cfg), sensors,
                           SetState(mode='monitoring', threshold=12.0), cfg)
    by = {s.name: s for s in arr.status}
    assert [s.name for s in arr.status][6:8] == [
        'redundant_imu_fdi: device imu_a',
        'redundant_imu_fdi: device imu_b',
    ]
    a, b = by['redundant_imu_fdi: device imu_a'], by['redundant_imu_fdi: device imu_b']
    assert (a.level, a.hardware_id) == (DiagnosticStatus.WARN, 'imu_a') and 'gyro_2' in a.message
    assert (b.level, b.hardware_id) == (
        DiagnosticStatus.ERROR,
        'imu_b',
    ) and 'gyro_5: isolated (sprt)' in b.message
    assert [by[f'redundant_imu_fdi: gyro_{i}'].hardware_id for i in range(1, 7)] == [
        'imu_a'
    ] * 3 + ['imu_b'] * 3
    values = {kv.key: kv.value for kv in b.values}
    assert (
        values['channels'] == 'gyro_4, gyro_5, gyro_6'
        and values['active'] == '2'
        and values['isolated'] == '1'
    )
    # all ok: the device is OK; the topic names the device without device_names
    ok = [SensorState(**live) for _ in range(6)]
    plain = FdiConfig.from_yaml(ROOT / 'bags' / 'two_imus.yaml')
    arr = diagnostic_array(conv.sec_to_stamp(1.0), plain.sensor_names, hardware_ids(plain), ok,
                           SetState(mode='monitoring', threshold=12.0), plain)
    dev = [s for s in arr.status if ': device ' in s.name]
    assert [(s.name, s.hardware_id, s.level) for s in dev] == [
        ('redundant_imu_fdi: device /imu_a/data', '/imu_a/data', DiagnosticStatus.OK),
        ('redundant_imu_fdi: device /imu_b/data', '/imu_b/data', DiagnosticStatus.OK)]


def test_noise_off_by_more_than_2x_warns_on_the_channel_with_both_values():
    cfg = FdiConfig.defaults()
    live = {
        'samples': 10,
        'silent_for': 0.0,
        'last_stamp': 1.0,
        'noise_configured': 3e-5,
        'noise_std': 3e-5,
    }
    sensors = [SensorState(noise_estimate=1e-5, noise_warning=True, **live)] + [
        SensorState(noise_estimate=2.9e-5, **live) for _ in range(5)]
    arr = diagnostic_array(conv.sec_to_stamp(1.0), cfg.sensor_names, hardware_ids(cfg), sensors,
                           SetState(mode='monitoring', threshold=12.0), cfg)
    by = {s.name: s for s in arr.status}
    g1 = by['redundant_imu_fdi: gyro_1']
    assert g1.level == DiagnosticStatus.WARN and '1e-05 rad/s measured' in g1.message \
        and '3e-05 rad/s configured' in g1.message
    values = {kv.key: kv.value for kv in g1.values}
    assert float(values['noise_estimate']) == 1e-5 and float(values['noise_configured']) == 3e-5
    assert values['noise_warning'] == 'true'
    assert by['redundant_imu_fdi: gyro_2'].level == DiagnosticStatus.OK
    gs = by['redundant_imu_fdi: gyro set']
    assert gs.level == DiagnosticStatus.WARN and 'more than 2x on gyro_1' in gs.message


def test_inconsistent_latch_is_an_error_with_its_reason_and_a_bad_calibration_file_a_warn():
    cfg = FdiConfig.defaults()
    sensors = [SensorState(samples=10, silent_for=0.0, last_stamp=1.0) for _ in range(6)]
    state = SetState(mode='monitoring', threshold=12.0, inconsistent=True,
                     inconsistent_reason='alarms on several devices at once')
    gs = diagnostic_array(
        conv.sec_to_stamp(1.0), cfg.sensor_names, hardware_ids(cfg), sensors, state, cfg
    ).status[-1]
    assert gs.level == DiagnosticStatus.ERROR
    assert 'inconsistent: alarms on several devices at once' in gs.message
    values = {kv.key: kv.value for kv in gs.values}
    assert (
        values['inconsistent'] == 'true'
        and values['inconsistent_reason'] == 'alarms on several devices at once'
    )
    state = SetState(
        mode='calibrating', calibration_warning='stored calibration x not used (corrupt: not YAML)'
    )
    gs = diagnostic_array(
        conv.sec_to_stamp(1.0), cfg.sensor_names, hardware_ids(cfg), sensors, state, cfg
    ).status[-1]
    assert gs.level == DiagnosticStatus.WARN and 'corrupt: not YAML' in gs.message
