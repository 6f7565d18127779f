"""ros.fast_io.InputLoop: the input thread of fdi_node and the relay (fast_io, the load bench)."""
from __future__ import annotations

import threading
import time

import numpy as np
from rclpy.executors import SingleThreadedExecutor
from redundant_imu_fdi.bench.load import LoadResult, pooled
from redundant_imu_fdi.ros.fast_io import InputLoop
from redundant_imu_fdi.ros.inputs import RELIABLE_INPUT_QOS
from ros_helpers import ensure_rclpy
from std_msgs.msg import Float64


def test_takes_every_message_of_every_topic_in_order_on_its_own_thread():
    import rclpy

    ensure_rclpy()
    pub_node = rclpy.create_node('test_input_loop_pub')
    sub_node = rclpy.create_node('test_input_loop_sub')
    got: dict[int, list[float]] = {i: [] for i in range(3)}
    threads: set[str] = set()
    lock = threading.Lock()
    loop = InputLoop(sub_node, lock)

    def on(i):
        def cb(msg):
            threads.add(threading.current_thread().name)
            got[i].append(msg.data)
        return cb

    for i in range(3):
        loop.subscribe(Float64, f'/test_input_loop/t{i}', on(i), RELIABLE_INPUT_QOS, raw=False)
    pubs = [
        pub_node.create_publisher(Float64, f'/test_input_loop/t{i}', RELIABLE_INPUT_QOS)
        for i in range(3)
    ]
    ex = SingleThreadedExecutor()  # spins the subscriber's node: it must never take the inputs
    ex.add_node(sub_node)
    spinner = threading.Thread(target=ex.spin, daemon=True)
    spinner.start()
    try:
        deadline = time.monotonic() + 20.0
        while any(p.get_subscription_count() == 0 for p in pubs) and time.monotonic() < deadline:
            time.sleep(0.05)
        loop.start()
        n = 300
        for k in range(n):
            for p in pubs:
                p.publish(Float64(data=float(k)))
        while sum(map(len, got.values())) < 3 * n and time.monotonic() < deadline:
            time.sleep(0.05)
        loop.stop()
        # stop() joined it
        assert not any(t.name.endswith('_inputs') for t in threading.enumerate())
        for i in range(3):
            assert got[i] == [float(k) for k in range(n)], f'topic {i}: lost or reordered'
        assert threads == {'test_input_loop_sub_inputs'}  # never the executor's thread
    finally:
        loop.stop()
        ex.shutdown()
        pub_node.destroy_node()
        sub_node.destroy_node()


def test_idle_work_runs_under_the_lock_only_once_every_queued_message_is_dispatched():
    """
    InputLoop.idle (the node's builds ahead, FdiSession.idle_step) waits for empty inputs.

    The messages are in the subscriptions' queues before the loop starts (every publisher's
    reliable samples acknowledged), so the first idle call must find all of them dispatched:
    idle work never goes ahead of a waiting sample. While it says work is left the loop polls
    and calls it again (no new message between); after it says none, it runs again once new
    messages were dispatched. Always on the loop's thread, under the lock.
    """
    import rclpy
    from rclpy.duration import Duration

    ensure_rclpy()
    pub_node = rclpy.create_node('test_input_loop_idle_pub')
    sub_node = rclpy.create_node('test_input_loop_idle_sub')
    got: list[tuple[int, float]] = []
    lock = threading.Lock()
    loop = InputLoop(sub_node, lock)
    calls: list[tuple[int, bool, str]] = []  # (messages dispatched, lock held, thread)
    left = 5  # the calls that say work is left

    def idle() -> bool:
        calls.append((len(got), lock.locked(), threading.current_thread().name))
        return len(calls) <= left

    for i in range(3):
        loop.subscribe(Float64, f'/test_input_loop_idle/t{i}',
                       lambda msg, i=i: got.append((i, msg.data)), RELIABLE_INPUT_QOS, raw=False)
    pubs = [pub_node.create_publisher(Float64, f'/test_input_loop_idle/t{i}', RELIABLE_INPUT_QOS)
            for i in range(3)]
    try:
        deadline = time.monotonic() + 20.0
        while any(p.get_subscription_count() == 0 for p in pubs) and time.monotonic() < deadline:
            time.sleep(0.05)
        n = 300  # within the queues' depth (1000): none dropped before the loop takes them
        for k in range(n):
            for p in pubs:
                p.publish(Float64(data=float(k)))
        assert all(p.wait_for_all_acked(Duration(seconds=20)) for p in pubs)
        loop.idle = idle
        loop.start()
        while len(calls) <= left and time.monotonic() < deadline:
            time.sleep(0.01)
        assert [c[0] for c in calls[:left + 1]] == [3 * n] * (left + 1), calls[:left + 2]
        for k in range(n, n + 100):  # after the work ran out: idle again once these are in
            for p in pubs:
                p.publish(Float64(data=float(k)))
        while (not calls or calls[-1][0] < 3 * (n + 100)) and time.monotonic() < deadline:
            time.sleep(0.01)
        loop.stop()
        assert calls[-1][0] == 3 * (n + 100)
        assert {(held, name) for _, held, name in calls} == {
            (True, 'test_input_loop_idle_sub_inputs')}
        for i in range(3):
            assert [v for j, v in got if j == i] == [float(k) for k in range(n + 100)]
    finally:
        loop.stop()
        pub_node.destroy_node()
        sub_node.destroy_node()


def _result(lat: list[float], dropped: int, cpu: float, dur: float) -> LoadResult:
    n = len(lat) + dropped
    return LoadResult(
        'fdi',
        1000.0,
        dur,
        n,
        len(lat),
        dropped,
        0.0,
        0.0,
        0.0,
        cpu,
        0.1,
        100.0,
        101.0,
        'x',
        latencies_ms=np.asarray(lat),
    )


def test_pooled_runs_pool_counts_and_latencies():
    a = _result([1.0] * 98 + [5.0, 9.0], dropped=2, cpu=0.2, dur=10.0)
    b = _result([2.0] * 100, dropped=0, cpu=0.4, dur=30.0)
    p = pooled([a, b])
    assert (p.published_sets, p.received_sets, p.dropped_sets, p.segments) == (202, 200, 2, 2)
    lat = np.r_[a.latencies_ms, b.latencies_ms]
    assert p.latency_p99_ms == np.percentile(lat, 99) and p.latency_max_ms == 9.0
    assert abs(p.cpu_share - 0.35) < 1e-12  # time-weighted: (0.2*10 + 0.4*30) / 40
    assert p.duration_s == 40.0 and 'latencies_ms' not in p.as_dict()
