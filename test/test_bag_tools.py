"""Bag tools: committed bags, synthesizer, reader, player and recorder over loopback DDS."""
from __future__ import annotations

import math
from pathlib import Path
import signal
import time

import numpy as np
import pytest
from redundant_imu_fdi.bag.reader import (
    bag_topics, BagError, read_info, read_samples, read_truth,
)
from redundant_imu_fdi.bag.synth import write_sim_bag
from redundant_imu_fdi.bag.typestore import IMU, typestore
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.sim import DEG_PER_HOUR, Fault, simulate
from ros_helpers import ROOT, script, spin_until, wait_for_subscribers
from rosbags.rosbag2 import Reader
from script_loader import load_script

BAGS = ROOT / 'bags'
GYRO_TOPICS = [f'/gyros/gyro_{i}' for i in range(1, 7)]
STAMP0 = 1700000000.0
MAX_BAG_BYTES = 5 * 1024 * 1024


def _load_make_bags():
    return load_script(ROOT / 'scripts' / 'make_bags.py', 'make_bags')


def _messages(path: Path) -> list[tuple[str, str, int, bytes]]:
    with Reader(path) as reader:
        return [(c.topic, c.msgtype, t, bytes(d)) for c, t, d in reader.messages()]


def _small_run(faults=(), seed=7, duration=2.0):
    return simulate(Geometry.dodecahedron(), duration, sample_rate=50.0, noise_std=DEG_PER_HOUR,
                    faults=faults, seed=seed)


def _samples_by_sensor(samples, m=6):
    out = [[] for _ in range(m)]
    for i, stamp, value in samples:
        out[i].append((stamp, value))
    return out


# ---- committed bags ------------------------------------------------------------------

@pytest.mark.parametrize('name', ['nominal', 'bias_fault', 'two_imus'])
def test_committed_bag_is_small_mcap(name):
    path = BAGS / f'{name}.mcap'
    assert path.is_file()
    assert path.stat().st_size <= MAX_BAG_BYTES
    assert path.read_bytes()[:8] == b'\x89MCAP0\r\n'


def test_make_bags_regenerates_the_committed_messages(tmp_path):
    """
    Message-for-message (topic, type, log time, CDR bytes), not byte-for-byte.

    The container also records the rosbags version and its zstd output, which may change with the
    library without any message changing.
    """
    make_bags = _load_make_bags()
    assert make_bags.main([str(tmp_path)]) == 0
    for spec in make_bags.BAGS:
        fresh, committed = tmp_path / f'{spec.name}.mcap', BAGS / f'{spec.name}.mcap'
        assert _messages(fresh) == _messages(committed), f'{committed} is stale: run make bags'


def test_bias_fault_bag_matches_simulator():
    """Reader output = the simulator's run for the script's seed, exactly."""
    make_bags = _load_make_bags()
    res = simulate(
        Geometry.dodecahedron(),
        make_bags.DURATION,
        sample_rate=make_bags.RATE,
        trajectory=make_bags.SmoothRandom(seed=make_bags.SEED),
        noise_std=make_bags.NOISE,
        faults=(Fault(2, 'bias', 45.0, 10.0),),
        seed=make_bags.SEED,
    )
    per = _samples_by_sensor(
        read_samples(BAGS / 'bias_fault.mcap', GYRO_TOPICS, ['imu'], ['x'])
    )
    for i in range(6):
        stamps, values = np.array(per[i]).T
        assert len(stamps) == res.n == 3000
        # float64 ulp at 1.7e9 s is 2.4e-7
        np.testing.assert_allclose(stamps, STAMP0 + res.t, rtol=0, atol=1e-6)
        np.testing.assert_array_equal(values, res.measurements[:, i])
    truth = read_truth(BAGS / 'bias_fault.mcap')
    np.testing.assert_array_equal(truth.true_rate, res.true_rate)
    assert truth.faults == [
        {
            'sensor': 2,
            'kind': 'bias',
            'onset': 45.0,
            'size': 10.0,
            'end': None,
            'probability': 0.01,
            'sensor_name': 'gyro_3',
            'onset_stamp': STAMP0 + 45.0,
        }
    ]
    info = read_info(BAGS / 'bias_fault.mcap')
    assert info['seed'] == make_bags.SEED and info['sample_rate'] == 50.0
    np.testing.assert_allclose(info['axes'], Geometry.dodecahedron().axes)


def test_two_imus_bag_carries_the_same_channels_as_nominal():
    nominal = list(read_samples(BAGS / 'nominal.mcap', GYRO_TOPICS, ['imu'], ['x']))
    packed = list(
        read_samples(
            BAGS / 'two_imus.mcap',
            ['/imu_a/data'] * 3 + ['/imu_b/data'] * 3,
            ['imu'],
            list('xyzxyz'),
        )
    )
    assert sorted(packed) == sorted(nominal) and len(packed) == 18000


# ---- synthesizer and reader ----------------------------------------------------------

def test_message_layout_follows_the_input_convention(tmp_path):
    """The patched templates deserialize (rosbags and rclpy) to the documented fields."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Imu

    res = _small_run()
    path = write_sim_bag(tmp_path / 'run.mcap', res)
    with Reader(path) as reader:
        conn = next(c for c in reader.connections if c.topic == '/gyros/gyro_4')
        _, log_ns, data = next(iter(reader.messages(connections=[conn])))
    msg = typestore().deserialize_cdr(data, IMU)
    ros = deserialize_message(bytes(data), Imu)
    for m in (msg, ros):
        assert m.header.frame_id == 'gyro_4'
        assert m.header.stamp.sec == 1700000000 and m.header.stamp.nanosec == 0
        assert m.angular_velocity.x == res.measurements[0, 3]
        assert m.orientation_covariance[0] == -1.0 and m.linear_acceleration_covariance[0] == -1.0
        assert m.angular_velocity_covariance[0] == pytest.approx(DEG_PER_HOUR**2, rel=1e-12)
    assert log_ns == 1700000000 * 10**9


def test_missing_samples_are_absent_and_nan_faults_are_nan_messages(tmp_path):
    faults = (Fault(1, 'dropout', 0.5, end=1.0), Fault(4, 'nan', 1.0, probability=1.0))
    res = _small_run(faults)
    path = write_sim_bag(tmp_path / 'faulty.mcap', res)
    per = _samples_by_sensor(read_samples(path, GYRO_TOPICS, ['imu'], ['x']))
    assert len(per[1]) == res.n - int(res.missing[:, 1].sum()) == res.n - 25
    stamps1 = np.array([s for s, _ in per[1]])
    np.testing.assert_allclose(stamps1, STAMP0 + res.t[~res.missing[:, 1]], atol=1e-6)
    values4 = np.array([v for _, v in per[4]])
    assert (
        len(values4) == res.n and np.isnan(values4[50:]).all() and np.isfinite(values4[:50]).all()
    )


@pytest.mark.parametrize('msg_type', ['vector3_stamped', 'float64'])
def test_other_message_types_round_trip(tmp_path, msg_type):
    res = _small_run()
    path = write_sim_bag(tmp_path / f'{msg_type}.mcap', res, msg_type=msg_type, fields=['z'])
    full = {
        'vector3_stamped': 'geometry_msgs/msg/Vector3Stamped',
        'float64': 'std_msgs/msg/Float64',
    }[msg_type]
    assert {bag_topics(path)[t] for t in GYRO_TOPICS} == {full}
    per = _samples_by_sensor(read_samples(path, GYRO_TOPICS, [msg_type], ['z']))
    for i in range(6):
        stamps, values = np.array(per[i]).T
        np.testing.assert_array_equal(values, res.measurements[:, i])
        # Float64 carries no stamp: its log time (= the sampling instant here) stands in.
        np.testing.assert_allclose(stamps, STAMP0 + res.t, atol=1e-6)


@pytest.mark.parametrize('name', ['run.db3', 'run_dir'])
def test_sqlite3_storage_round_trip(tmp_path, name):
    res = _small_run(seed=11)
    path = write_sim_bag(tmp_path / name, res, storage='sqlite3')
    assert path.is_file() == name.endswith('.db3')
    per = _samples_by_sensor(read_samples(path, GYRO_TOPICS, ['imu'], ['x']))
    np.testing.assert_array_equal(np.array([[v for _, v in p] for p in per]).T, res.measurements)
    np.testing.assert_array_equal(read_truth(path).true_rate, res.true_rate)


def test_samples_come_in_log_time_order(tmp_path):
    path = write_sim_bag(tmp_path / 'run.mcap', _small_run())
    stamps = [s for _, s, _ in read_samples(path, GYRO_TOPICS, ['imu'], ['x'])]
    assert stamps == sorted(stamps) and len(stamps) == 600


def test_bag_errors(tmp_path):
    with pytest.raises(BagError, match='no such file'):
        read_samples(tmp_path / 'absent.mcap', GYRO_TOPICS, ['imu'], ['x'])
    for name in ('garbage.mcap', 'garbage.db3', 'garbage'):
        (tmp_path / name).write_bytes(b'not a bag\n' * 100)
        with pytest.raises(BagError, match='not a readable rosbag2'):
            read_samples(tmp_path / name, GYRO_TOPICS, ['imu'], ['x'])
    with pytest.raises(BagError, match='none of the configured topics'):
        read_samples(BAGS / 'nominal.mcap', ['/other/a', '/other/b'], ['imu'], ['x'])
    # The right topics with the wrong type are not read either.
    with pytest.raises(BagError, match=r'present: /gyros/gyro_1 \[sensor_msgs/msg/Imu\]'):
        read_samples(BAGS / 'nominal.mcap', GYRO_TOPICS, ['float64'], ['x'])
    with pytest.raises(ValueError, match='types'):
        read_samples(BAGS / 'nominal.mcap', GYRO_TOPICS, ['twist'], ['x'])


def test_truth_absent_is_none(tmp_path):
    from redundant_imu_fdi.bag.typestore import open_writer

    with open_writer(tmp_path / 'empty.mcap') as writer:
        writer.add_connection('/x', 'std_msgs/msg/Float64', typestore=typestore())
    assert (
        read_truth(tmp_path / 'empty.mcap') is None and read_info(tmp_path / 'empty.mcap') is None
    )


# ---- player and recorder over loopback DDS -------------------------------------------

def _reliable_keep_all():
    from redundant_imu_fdi.bag.player import qos_profile

    return qos_profile('reliable')


def test_player_publishes_every_message(tmp_path, ros_node, ros_processes):
    """
    bag_play (console script, rate 0) into raw reliable keep-all subscriptions.

    Every message of the bag arrives with its bytes unchanged, in order per topic.
    """
    from sensor_msgs.msg import Imu

    res = _small_run(duration=1.0)
    path = write_sim_bag(tmp_path / 'small.mcap', res)
    expected = {t: [d for topic, _, _, d in _messages(path) if topic == t] for t in GYRO_TOPICS}
    got = {t: [] for t in GYRO_TOPICS}
    subs = [
        ros_node.create_subscription(
            Imu, t, lambda d, t=t: got[t].append(d), _reliable_keep_all(), raw=True
        )
        for t in GYRO_TOPICS
    ]
    proc = ros_processes([script('bag_play'), str(path), '--rate', '0', '--topics', *GYRO_TOPICS,
                          '--wait-subscribers', '1', '--wait-timeout', '20'])
    total = sum(len(v) for v in expected.values())
    assert spin_until(
        ros_node, lambda: sum(len(v) for v in got.values()) >= total, timeout=30
    ), proc.output()
    assert proc.wait(timeout=10) == 0
    assert f'published {total} messages on 6 topics' in proc.output()
    for t in GYRO_TOPICS:
        assert got[t] == expected[t]
    for s in subs:
        ros_node.destroy_subscription(s)


def test_recorder_records_what_the_player_plays(tmp_path, ros_node):
    """
    In-process.

    play() at 10x recorded timing into a BagRecorder on this node; the recorded MCAP reads back to
    the played samples (receive-time log order).
    """
    import threading

    from rclpy.executors import SingleThreadedExecutor

    from redundant_imu_fdi.bag.player import play
    from redundant_imu_fdi.bag.recorder import BagRecorder

    res = _small_run(duration=1.0, seed=3)
    src = write_sim_bag(tmp_path / 'src.mcap', res)
    out = tmp_path / 'rec.mcap'
    recorder = BagRecorder(out, GYRO_TOPICS[:2], types=[IMU, IMU], node=ros_node, qos='reliable')
    recorder.start()
    executor = SingleThreadedExecutor()
    executor.add_node(ros_node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        stats = play(src, rate=10.0, topics=GYRO_TOPICS[:2], wait_subscribers=1, wait_timeout=20.0)
        assert stats.messages == 2 * res.n
        # the executor thread owns the node while it runs: poll the counter (<= 15 s)
        for _ in range(300):
            if sum(recorder.counts.values()) >= 2 * res.n:
                break
            time.sleep(0.05)
    finally:
        executor.shutdown()
        spinner.join(5)
    recorder.stop()
    per = _samples_by_sensor(read_samples(out, GYRO_TOPICS[:2], ['imu'], ['x']), m=2)
    for i in range(2):
        stamps, values = np.array(per[i]).T
        np.testing.assert_array_equal(values, res.measurements[:, i])
        np.testing.assert_allclose(stamps, STAMP0 + res.t, atol=1e-6)


def test_bag_record_cli_survives_sigterm(tmp_path, ros_node, ros_processes):
    """
    Bag_record stopped by SIGTERM leaves a complete MCAP with every acknowledged message.

    Graph-discovered type, auto QoS against a reliable publisher.
    """
    from rclpy.duration import Duration
    from std_msgs.msg import Float64

    out = tmp_path / 'cli.mcap'
    proc = ros_processes([script('bag_record'), str(out), '--topics', '/bag_test/value'])
    pub = ros_node.create_publisher(Float64, '/bag_test/value', _reliable_keep_all())
    assert wait_for_subscribers(pub, 1, timeout=20), proc.output()
    values = [math.pi * k for k in range(50)]
    for v in values:
        pub.publish(Float64(data=v))
    assert pub.wait_for_all_acked(Duration(seconds=10))
    proc.signal(signal.SIGTERM)
    assert proc.wait(timeout=15) == 0, proc.output()
    assert 'recorded 50 messages on 1 of 1 topics' in proc.output()
    got = [v for _, _, v in read_samples(out, ['/bag_test/value'], ['float64'], ['x'])]
    assert got == values
    ros_node.destroy_publisher(pub)
