"""The node's raw (CDR) input readers and pre-serialized outputs (fast_io) vs rclpy."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip('rclpy')
from geometry_msgs.msg import Vector3Stamped  # noqa: E402, I100 (after the importorskip)
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from redundant_imu_fdi.ros import conversions as conv  # noqa: E402
from redundant_imu_fdi.ros import fast_io  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402


@pytest.mark.parametrize('frame_id', ['', 'a', 'gyro_1', 'abcdefg', 'x' * 13])
def test_raw_readers_match_the_message_path(frame_id):
    rng = np.random.default_rng(len(frame_id))
    imu = Imu()
    imu.header.frame_id = frame_id
    imu.header.stamp.sec, imu.header.stamp.nanosec = 1_700_000_000, int(rng.integers(0, 10**9))
    w = rng.standard_normal(3).tolist()
    imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = w
    data = serialize_message(imu)
    stamp, v = fast_io.raw_stamped_vector('imu')(data)
    assert (stamp, v[0]) == conv.imu_sample(imu, 'x') and list(v) == w
    vs = Vector3Stamped(header=imu.header)
    vs.vector.z = w[2]
    stamp, v = fast_io.raw_stamped_vector('vector3_stamped')(serialize_message(vs))
    assert (stamp, v[2]) == conv.vector3_sample(vs, 'z')
    # truncated or foreign layouts are refused (the node then deserializes or counts it)
    assert fast_io.raw_stamped_vector('imu')(data[:-1]) is None
    assert fast_io.raw_stamped_vector('imu')(data[:15]) is None
    assert fast_io.raw_stamped_vector('imu')(serialize_message(vs)) is None


def test_raw_float64():
    assert fast_io.raw_float64(serialize_message(Float64(data=2.5))) == 2.5
    assert fast_io.raw_float64(b'\x00\x01\x00\x00') is None


class _Result:
    pass


def test_serializers_give_the_message_builders_bytes():
    rng = np.random.default_rng(1)
    names = [f'g{i}' for i in range(6)]
    fused, health = fast_io.FusedImuSerializer('base_link'), fast_io.HealthSerializer(
        names, 'advanced', 'base_link'
    )
    from redundant_imu_fdi_msgs.msg import FdiHealth

    for k in range(50):
        r = _Result()
        r.stamp = float(rng.uniform(0, 2e9)) if k % 7 else 0.0
        r.fused_rate = rng.standard_normal(3)
        r.fused_covariance = rng.standard_normal((3, 3))
        if k % 5 == 0:
            r.fused_covariance[0, 0] = np.nan  # -> REP-145 "not provided"
        r.mode, r.threshold = ('calibrating', 'monitoring')[k % 2], float(rng.uniform())
        r.llr, r.parity, r.modified_parity, r.controlled_parity = (
            rng.standard_normal(6) for _ in range(4)
        )
        r.active, r.present = rng.uniform(size=6) > 0.3, rng.uniform(size=6) > 0.3
        # compared after a round trip: padding bytes may differ, the fields may not
        assert serialize_message(deserialize_message(fused(r), Imu)) == \
            serialize_message(conv.fused_imu_msg(r, 'base_link'))
        assert serialize_message(deserialize_message(health(r), FdiHealth)) == \
            serialize_message(conv.health_msg(r, names, 'advanced', 'base_link'))
