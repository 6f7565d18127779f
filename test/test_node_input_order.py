"""
A node that falls behind hands its inputs on in stamp order (fast_io.InputLoop, input_order).

The flaky test_node_reliability::test_dropped_sets_counted_in_the_diagnostics, made
deterministic: an FdiNode in this process (fast_io true, 50 Hz, sync window W = 0.1 s,
sensor_timeout 0.5 s so a clock offence isolates after 0.25 s of consensus time). After
calibration the test holds the node's state lock (its input thread cannot hand anything on),
publishes 50 sets with gyro_4 silent for the first 10 (its queue is 10 sets shorter than the
others'), then lets go. Round robin over the queues served gyro_4 200 ms ahead of the others
for 40 sets (0.8 s): isolated "clock". In stamp order: no clock rejection, no event, every
set assembled (the 10 without gyro_4 incomplete, none missing). Inputs are reliable with a
deep queue, so no sample is lost whatever the load; no timing is asserted.
"""
from __future__ import annotations

import os
import threading
import time

import numpy as np

from ros_helpers import ensure_rclpy, wait_until

RATE = 50.0
STAMP0 = 1_700_000_000.0
NOISE = 4.8481e-6
PARAMS = {'event_log': '', 'calibration_file': '', 'calibration_time': 2.0, 'threshold': 24.0,
          'input_qos': 'reliable', 'stale_timeout': 30.0, 'autostart': False}


def test_a_backlog_with_one_short_queue_isolates_nothing():
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu

    from redundant_imu_fdi.ros.fdi_node import FdiNode
    from redundant_imu_fdi_msgs.msg import IsolationEvent

    ensure_rclpy()
    name = f'fdi_input_order_{os.getpid()}'
    node = FdiNode(parameter_overrides=[Parameter(k, value=v) for k, v in PARAMS.items()],
                   cli_args=['--ros-args', '-r', f'__node:={name}'])
    test = rclpy.create_node(f'input_order_test_{os.getpid()}')
    reliable = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.RELIABLE)
    latched = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    last = [0.0]
    events: list = []
    test.create_subscription(
        Imu, f'/{name}/fused_imu',
        lambda m: last.__setitem__(0, m.header.stamp.sec + m.header.stamp.nanosec * 1e-9),
        reliable)
    test.create_subscription(IsolationEvent, f'/{name}/isolation_events', events.append, latched)
    pubs = [test.create_publisher(Imu, f'/gyros/gyro_{i + 1}', reliable) for i in range(6)]
    rng = np.random.default_rng(11)
    msg = Imu()

    def publish(k0: int, n: int, silent=()) -> None:
        for k in range(k0, k0 + n):
            sec, nsec = divmod(int(round((STAMP0 + k / RATE) * 1e9)), 1_000_000_000)
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
            for i, pub in enumerate(pubs):
                if i not in silent:
                    msg.angular_velocity.x = float(rng.normal(0.0, NOISE))
                    pub.publish(msg)
            time.sleep(0.002)

    ex = SingleThreadedExecutor()
    ex.add_node(node)
    ex.add_node(test)
    spinner = threading.Thread(target=ex.spin, daemon=True)
    try:
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS, node.config_error
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        spinner.start()
        assert wait_until(lambda: all(p.get_subscription_count() for p in pubs)
                          and test.count_publishers(f'/{name}/fused_imu') > 0, 30.0)
        time.sleep(0.5)  # the node's readers match the writers too
        publish(0, 150)  # 3 s: calibrated at 2 s
        assert wait_until(lambda: last[0] >= STAMP0 + 140 / RATE, 30.0), last[0] - STAMP0
        with node._lock:  # the node is behind: its input thread hands nothing on
            publish(150, 10, silent={3})
            publish(160, 40)
            time.sleep(1.0)  # let the reliable writers deliver into the queues
        publish(200, 30)
        assert wait_until(lambda: last[0] >= STAMP0 + 220 / RATE, 30.0), last[0] - STAMP0
        with node._lock:
            p = node._pipeline
            clock = int(p.assembler.rejected_by_reason['clock'].sum())
            incomplete, missing = p.incomplete_sets, p.missing_sets
            active = list(p.monitor.active)
    finally:
        ex.shutdown()
        spinner.join(5.0)
        node.destroy_node()
        test.destroy_node()
    assert [(e.sensor_name, e.reason_text) for e in events] == []
    assert clock == 0 and active == [True] * 6
    assert (incomplete, missing) == (10, 0)
