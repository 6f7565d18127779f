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
