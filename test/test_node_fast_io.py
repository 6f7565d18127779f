"""
fast_io: the node's performance paths change how, never what.

Two FdiNodes in this process, one with ``fast_io: true`` (raw-CDR inputs on its input
thread, template serializers) and one with ``fast_io: false`` (plain rclpy subscriptions
on the executor, message objects), get one short synthetic stream over loopback DDS: 10 s
at 50 Hz (the committed bags' motion seed), a 10-sigma bias on gyro_3 from 7 s. Outcome:
the same ~/fused_imu messages (stamps, rates, covariances: bit for bit) and the same
isolation event from both; the plain node runs no input thread and its input
subscriptions are not raw.

Inputs are reliable (``input_qos: reliable``) and sync_wait is 1 s of stamp time, so a
topic arriving late on a loaded machine cannot turn one node's set incomplete; B is
fixed (no ARL design: seconds of CPU) and the last sync_wait of sets, still pending when
the stream ends, is published by neither.
"""
from __future__ import annotations

import os
import threading
import time

import numpy as np

from ros_helpers import ensure_rclpy

RATE = 50.0
STAMP0 = 1_700_000_000.0
PARAMS = {'event_log': '', 'calibration_file': '', 'calibration_time': 5.0, 'threshold': 24.0,
          'input_qos': 'reliable', 'sync_wait': 1.0, 'sensor_timeout': 3.0, 'stale_timeout': 10.0,
          'autostart': False}


def _stream() -> np.ndarray:
    from redundant_imu_fdi.core.geometry import Geometry
    from redundant_imu_fdi.sim import DEG_PER_HOUR, Fault, SmoothRandom, simulate

    res = simulate(Geometry.dodecahedron(), 10.0, sample_rate=RATE,
                   trajectory=SmoothRandom(seed=2003), noise_std=DEG_PER_HOUR, errors='table1',
                   seed=2003, faults=(Fault(2, 'bias', 7.0, 10.0),))
    return np.asarray(res.measurements)


def matched(pubs, test, names) -> bool:
    """Each gyro publisher sees both nodes, and both nodes' ~/fused_imu are seen."""
    return (all(p.get_subscription_count() >= 2 for p in pubs)
            and all(test.count_publishers(f'/{n}/fused_imu') >= 1 for n in names.values()))


def test_fast_io_and_plain_rclpy_give_the_same_outputs():
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu

    from redundant_imu_fdi.ros.fdi_node import FdiNode
    from redundant_imu_fdi_msgs.msg import IsolationEvent

    ensure_rclpy()
    pid = os.getpid()
    names = {True: f'fdi_fast_io_{pid}', False: f'fdi_plain_io_{pid}'}
    nodes = {}
    for fast, name in names.items():
        params = [Parameter(k, value=v) for k, v in PARAMS.items()]
        params.append(Parameter('fast_io', value=fast))
        nodes[fast] = FdiNode(parameter_overrides=params,
                              cli_args=['--ros-args', '-r', f'__node:={name}'])
    test = rclpy.create_node(f'fast_io_test_{pid}')
    reliable = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.RELIABLE)
    latched = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    fused = {fast: {} for fast in names}
    events = {fast: [] for fast in names}

    def on_fused(fast):
        def cb(msg):
            fused[fast][(msg.header.stamp.sec, msg.header.stamp.nanosec)] = (
                msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z,
                tuple(msg.angular_velocity_covariance))
        return cb

    for fast, name in names.items():
        test.create_subscription(Imu, f'/{name}/fused_imu', on_fused(fast), reliable)
        test.create_subscription(IsolationEvent, f'/{name}/isolation_events', events[fast].append,
                                 latched)
    pubs = [test.create_publisher(Imu, f'/gyros/gyro_{i + 1}', reliable) for i in range(6)]
    ex = SingleThreadedExecutor()
    for n in (*nodes.values(), test):
        ex.add_node(n)
    spinner = None
    try:
        for n in nodes.values():
            assert n.trigger_configure() == TransitionCallbackReturn.SUCCESS, n.config_error
            assert n.trigger_activate() == TransitionCallbackReturn.SUCCESS
        threads = {t.name for t in threading.enumerate()}
        assert f'{names[True]}_inputs' in threads and f'{names[False]}_inputs' not in threads
        gyro_subs = {fast: [s for s in n.subscriptions if s.topic_name.startswith('/gyros/')]
                     for fast, n in nodes.items()}
        assert [s.raw for s in gyro_subs[True]] == [True] * 6
        assert [s.raw for s in gyro_subs[False]] == [False] * 6
        spinner = threading.Thread(target=ex.spin, daemon=True)
        spinner.start()
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and not matched(pubs, test, names):
            time.sleep(0.05)
        time.sleep(0.5)  # the nodes' readers match the writers too
        meas = _stream()
        msg = Imu()
        for k, row in enumerate(meas):
            sec, nsec = divmod(int(round((STAMP0 + k / RATE) * 1e9)), 1_000_000_000)
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
            for pub, w in zip(pubs, row):
                msg.angular_velocity.x = float(w)
                pub.publish(msg)
            time.sleep(0.002)
        # every set but the last sync_wait (50) is fused by both
        expected = len(meas) - 52
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and min(len(f) for f in fused.values()) < expected:
            time.sleep(0.05)
        # the tail's sets reach the two nodes' publishers at different moments on a loaded
        # machine: compare once both counts are equal and have held for 1 s (or 30 s passed)
        held, counts = time.monotonic(), None
        while time.monotonic() < deadline + 30.0 and time.monotonic() - held < 1.0:
            now = tuple(len(f) for f in fused.values())
            if now != counts or now[0] != now[1]:
                held, counts = time.monotonic(), now
            time.sleep(0.05)
    finally:
        ex.shutdown()
        if spinner is not None:
            spinner.join(5.0)
        for n in (*nodes.values(), test):
            n.destroy_node()
    assert len(fused[True]) >= expected, (len(fused[True]), len(fused[False]))
    assert fused[True] == fused[False]
    got = {fast: [(e.sensor_name, e.reason_text, e.header.stamp.sec, e.header.stamp.nanosec)
                  for e in evs] for fast, evs in events.items()}
    assert [g[:2] for g in got[True]] == [('gyro_3', 'sprt')]
    assert got[True] == got[False]
