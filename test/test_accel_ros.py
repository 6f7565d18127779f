"""
The accelerometers' ROS face without DDS.

Accelerometer channels in the input path, the message builders and their pre-serialized forms, and
the diagnostics' statuses.
"""
from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.events import IsolationEvent as CoreEvent
from redundant_imu_fdi.core.geometry import Capability
from redundant_imu_fdi.core.monitor import Mode
from redundant_imu_fdi.ros import conversions as conv
from redundant_imu_fdi.ros import fast_io
from redundant_imu_fdi.ros.diagnostics import (
    AccelDiagnostics, diagnostic_array, event_channel, hardware_ids, SensorState, SetState,
)
from redundant_imu_fdi.ros.inputs import channel_groups, message_callback
from redundant_imu_fdi_msgs.msg import FdiCalibration, FdiHealth, IsolationEvent
from sensor_msgs.msg import Imu
from test_node_accel import ACCELS, GYROS, parameters, TOPICS


def _cfg(**extra) -> FdiConfig:
    return FdiConfig.from_mapping(parameters(**extra))


def test_accelerometers_share_their_gyros_subscription_at_channel_m_plus_j():
    cfg = _cfg()
    groups = channel_groups(cfg)
    assert [(t, k) for t, k, _ in groups] == [(f'/imu_{i}/data', 'imu') for i in range(1, 5)]
    assert groups[2][2] == [(6, 'x'), (7, 'y'), (8, 'z'), (18, 'linear_acceleration.x'),
                            (19, 'linear_acceleration.y'), (20, 'linear_acceleration.z')]
    assert sum(len(c) for _, _, c in channel_groups(cfg, accel=False)) == 12
    # an accelerometer topic of its own, Vector3Stamped: its vector
    own = _cfg(accel_topics=[f'/acc/{a}' for a in ACCELS], accel_types=['vector3_stamped'])
    g = {t: (k, c) for t, k, c in channel_groups(own)}
    assert g['/acc/imu1_ay'] == ('vector3_stamped', [(13, 'y')])


def _callback(raw: bool, kind: str, channels, process, msgtype):
    """Return the node's input callback: fast_io's raw one (CDR bytes) or the message one."""
    if raw:
        return fast_io.raw_input_callback(kind, channels, process,
                                          lambda data: deserialize_message(data, msgtype), None)
    return message_callback(kind, channels, process, None)


@pytest.mark.parametrize('raw', [True, False])
def test_input_callback_reads_rate_and_linear_acceleration_of_one_imu(raw):
    (topic, kind, channels), = [g for g in channel_groups(_cfg()) if g[0] == '/imu_2/data']
    msg = Imu()
    msg.header.frame_id = 'imu_2'
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_700_000_001, 250_000_000
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = 0.1, 0.2, 0.3
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = (
        1.5,
        -2.5,
        9.75,
    )
    got = []
    cb = _callback(raw, kind, channels, lambda i, t, v: got.append((i, t, v)), Imu)
    cb(serialize_message(msg) if raw else msg)
    t = 1_700_000_001.25
    assert got == [
        (3, t, 0.1),
        (4, t, 0.2),
        (5, t, 0.3),
        (15, t, 1.5),
        (16, t, -2.5),
        (17, t, 9.75),
    ]


@pytest.mark.parametrize('raw', [True, False])
def test_input_callback_reads_an_accelerometer_topic_of_its_own(raw):
    own = _cfg(accel_topics=[f'/acc/{a}' for a in ACCELS], accel_types=['vector3_stamped'])
    (topic, kind, channels), = [g for g in channel_groups(own) if g[0] == '/acc/imu2_az']
    msg = Vector3Stamped()
    msg.header.stamp.sec = 1_700_000_002
    msg.vector.x, msg.vector.y, msg.vector.z = 1.0, 2.0, 9.5
    got = []
    cb = _callback(raw, kind, channels, lambda i, t, v: got.append((i, t, v)), Vector3Stamped)
    cb(serialize_message(msg) if raw else msg)
    assert got == [(12 + ACCELS.index('imu2_az'), 1_700_000_002.0, 9.5)]


@pytest.mark.parametrize('frame_id', ['', 'a', 'imu_1', 'x' * 13])
def test_raw_reader_of_linear_acceleration_matches_the_message(frame_id):
    rng = np.random.default_rng(len(frame_id))
    msg = Imu()
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_700_000_000, int(rng.integers(0, 10**9))
    w, f = rng.standard_normal(3).tolist(), rng.standard_normal(3).tolist()
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = w
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = f
    msg.angular_velocity_covariance = rng.standard_normal(9)  # in between: must be skipped
    data = serialize_message(msg)
    stamp, v = fast_io.raw_stamped_vector('imu', accel=True)(data)
    assert stamp == conv.imu_sample(msg)[0] and list(v) == w + f
    assert fast_io.raw_stamped_vector('imu', accel=True)(data[:-1]) is None
    with pytest.raises(ValueError, match='linear_acceleration'):
        fast_io.raw_stamped_vector('vector3_stamped', accel=True)
    assert (
        fast_io.raw_stamped_vector('imu', accel=True)(serialize_message(Vector3Stamped())) is None
    )


class _R:
    """The EpochResult fields the builders read."""


def _result(rng, m: int, n: int | None, k: int) -> _R:
    def one(size: int, mode) -> _R:
        r = _R()
        r.stamp = [0.0, 1.7e9 + rng.random(), 12.5][k % 3]
        r.mode = mode
        r.threshold = 30 * rng.random()
        r.fused_rate = rng.normal(size=3) if k % 3 else np.full(3, np.nan)
        r.fused_covariance = rng.normal(size=(3, 3)) if k % 4 else np.full((3, 3), np.nan)
        for name in ('llr', 'parity', 'modified_parity', 'controlled_parity'):
            setattr(r, name, rng.normal(size=size))
        r.active, r.present = rng.random(size) < 0.5, rng.random(size) < 0.5
        return r

    r = one(m, list(Mode)[k % 4])
    r.accel = None if n is None else one(n, list(Mode)[(k // 4) % 4])
    if r.accel is not None and k % 5 == 0:  # held: no fused specific force this epoch
        r.accel.fused_rate = np.full(3, np.nan)
    return r


def _same(a: bytes, b: bytes, cls) -> bool:
    # rclpy leaves CDR padding bytes uninitialised, so equal messages are compared decoded
    return len(a) == len(b) and repr(deserialize_message(a, cls)) == repr(
        deserialize_message(b, cls)
    )


@pytest.mark.parametrize('n', [None, 4, 12])
@pytest.mark.parametrize('frame', ['', 'base_link'])
def test_fused_imu_serializer_with_accelerometers_gives_the_builders_message(n, frame):
    rng = np.random.default_rng(0 if n is None else n + 1)
    fused = fast_io.FusedImuSerializer(frame)
    for k in range(32):
        r = _result(rng, 6, n, k)
        assert _same(fused(r), serialize_message(conv.fused_imu_msg(r, frame)), Imu)


def test_accelerometer_health_is_an_fdi_health_of_their_result():
    """~/accel_health: the same message and serializer, over the accelerometers' result."""
    rng = np.random.default_rng(5)
    health = fast_io.HealthSerializer(ACCELS, 'advanced', 'base_link')
    for k in range(16):
        r = _result(rng, 12, 12, k).accel
        data = health(r)
        assert _same(
            data, serialize_message(conv.health_msg(r, ACCELS, 'advanced', 'base_link')), FdiHealth
        )
        msg = deserialize_message(data, FdiHealth)
        assert list(msg.names) == ACCELS and list(msg.llr) == list(r.llr)
    assert all(t is not None for t in health._templates.values())  # the template path, no fallback


def test_fused_imu_linear_acceleration_convention():
    rng = np.random.default_rng(3)
    r = _result(rng, 6, 12, 1)
    r.accel.fused_rate = np.array([0.1, -0.2, 9.8])
    r.accel.fused_covariance = np.diag([1e-3, 2e-3, 3e-3])
    msg = conv.fused_imu_msg(r, 'base_link')
    la = msg.linear_acceleration
    assert (la.x, la.y, la.z) == (0.1, -0.2, 9.8)
    assert list(msg.linear_acceleration_covariance) == [1e-3, 0, 0, 0, 2e-3, 0, 0, 0, 3e-3]
    r.accel.fused_rate = np.full(3, np.nan)  # accelerometers configured, none fused this epoch
    msg = conv.fused_imu_msg(r, 'base_link')
    assert math.isnan(msg.linear_acceleration.x) and msg.linear_acceleration_covariance[0] == -1.0
    r.accel = None  # gyros only: no accelerometers configured: not provided
    msg = conv.fused_imu_msg(r, 'base_link')
    assert (
        msg.linear_acceleration.z == 0.0
        and list(msg.linear_acceleration_covariance) == [-1.0] + [0.0] * 8
    )


def test_isolation_event_names_the_kind_and_the_channel():
    ev = CoreEvent(
        stamp=12.0,
        sensor_index=7,
        sensor_name='imu3_ay',
        reason='sprt',
        llr=30.0,
        threshold=24.0,
        onset_stamp=11.9,
        active_sensors=tuple(a for a in ACCELS if a != 'imu3_ay'),
        capability=Capability.ISOLATION,
        device='/imu_3/data',
        kind='accel',
    )
    msg = conv.isolation_event_msg(ev, 'base_link')
    assert (msg.sensor_kind, msg.sensor_index, msg.sensor_name, msg.device) == (
        'accel',
        7,
        'imu3_ay',
        '/imu_3/data',
    )
    assert event_channel(ev, 12) == 19 and ACCELS[event_channel(ev, 12) - 12] == 'imu3_ay'
    gyro = CoreEvent(12.0, 7, 'imu3_gy', 'sprt', 30.0, 24.0, 11.9, (), Capability.ISOLATION)
    assert conv.isolation_event_msg(gyro).sensor_kind == 'gyro' and event_channel(gyro, 12) == 7
    assert IsolationEvent().sensor_kind == ''


def test_accelerometer_calibration_message_is_an_fdi_calibration_of_their_monitor():
    from redundant_imu_fdi.core.pipeline import FdiPipeline

    pipe = FdiPipeline(_cfg(accel_noise_std=[0.06]))
    msg = conv.calibration_msg(pipe.accel_monitor, 3.0, 'calibrated', '', 'base_link')
    assert list(msg.names) == ACCELS and list(msg.noise_configured) == [0.06] * 12
    assert len(msg.noise_std) == 12 and msg.threshold == pytest.approx(
        pipe.accel_monitor.threshold, nan_ok=True
    )
    assert deserialize_message(serialize_message(msg), FdiCalibration).names == ACCELS


def _states(n: int, changes: dict[int, dict] | None = None) -> list[SensorState]:
    live = {'samples': 10, 'silent_for': 0.0, 'last_stamp': 1.0}
    out = [SensorState(**live) for _ in range(n)]
    for i, kw in (changes or {}).items():
        out[i] = SensorState(**{**live, **kw})
    return out


def test_diagnostics_one_status_per_accelerometer_devices_over_both_and_an_accel_set():
    cfg = _cfg()
    gyro = _states(12)
    acc = _states(
        12,
        {
            7: {'active': False, 'isolation_reason': 'sprt'},
            0: {'llr': 20.0},
            1: {
                'noise_warning': True,
                'noise_estimate': 0.3,
                'noise_configured': 0.06,
                'noise_std': 0.3,
                'unit': 'm/s^2',
            },
        },
    )
    acc_hw = [hardware_ids(cfg)[i] for i in range(12)]  # on the gyros' topics: the same devices
    arr = diagnostic_array(
        conv.sec_to_stamp(1.0),
        cfg.sensor_names,
        hardware_ids(cfg),
        gyro,
        SetState(mode='monitoring', threshold=12.0),
        cfg,
        accel=AccelDiagnostics(ACCELS, acc_hw, acc, SetState(mode='monitoring', threshold=30.0)),
    )
    names = [s.name for s in arr.status]
    p = 'redundant_imu_fdi'
    assert names == (
        [f'{p}: {g}' for g in GYROS]
        + [f'{p}: {a}' for a in ACCELS]
        + [f'{p}: device {t}' for t in dict.fromkeys(TOPICS)]
        + [f'{p}: gyro set', f'{p}: accel set']
    )
    by = {s.name: s for s in arr.status}
    assert (
        by[f'{p}: imu3_ay'].level == DiagnosticStatus.ERROR
        and by[f'{p}: imu3_ay'].message == 'isolated (sprt)'
    )
    # the accelerometers' own threshold: llr 20 is WARN against 30 (0.5 of it), not against the
    # gyros' 12 alone
    assert (
        by[f'{p}: imu1_ax'].level == DiagnosticStatus.WARN
        and 'threshold 30' in by[f'{p}: imu1_ax'].message
    )
    assert 'm/s^2 measured' in by[f'{p}: imu1_ay'].message
    dev = by[f'{p}: device /imu_3/data']
    assert dev.level == DiagnosticStatus.ERROR and 'imu3_ay: isolated (sprt)' in dev.message
    values = {kv.key: kv.value for kv in dev.values}
    assert (
        values['channels'] == 'imu3_gx, imu3_gy, imu3_gz, imu3_ax, imu3_ay, imu3_az'
        and values['isolated'] == '1'
    )
    acc_set = by[f'{p}: accel set']
    assert acc_set.level == DiagnosticStatus.WARN and '1 isolated, 11 active' in acc_set.message
    assert 'noise_std off the estimate by more than 2x on imu1_ay' in acc_set.message
    assert by[f'{p}: gyro set'].level == DiagnosticStatus.OK
    # the set rules read the accelerometers' own state: no FDI left
    arr = diagnostic_array(
        conv.sec_to_stamp(1.0),
        cfg.sensor_names,
        hardware_ids(cfg),
        gyro,
        SetState(mode='monitoring', threshold=12.0),
        cfg,
        accel=AccelDiagnostics(
            ACCELS, acc_hw, _states(12), SetState(mode='no_fdi', capability='none')
        ),
    )
    st = arr.status[-1]
    assert st.level == DiagnosticStatus.ERROR and st.message.startswith(
        '12 accelerometers active: fused specific force'
    )
