"""
One output policy (issue 12).

A bag through fdi_node and through ``replay`` gives the same sequence of diagnostic levels per
status.

The bag (bag/synth.py, the committed bags' motion, errors and noise; 24 s at 50 Hz,
calibration 10 s to keep it short): a 10-sigma bias on gyro_3 from 15 s (isolated, sprt;
WARN on the way up) and gyro_5 silent from 20 s (isolated, timeout; four gyros left:
detection only). The node (fast_io false: its input callbacks are the plain
subscriptions' ones) is built in this process and fed by calling those callbacks with the
bag's messages in bag order, the order in which the replay reads them (fast_io is only
how bytes are made: the replay keeps its default); its /diagnostics are received over
loopback DDS by a second node. The replay writes its /diagnostics into fdi.mcap. Per
status name (after the node-name prefix), the levels with consecutive repeats removed
must be equal.

What is left out, and why:

- the node's arrays before its first epoch (``epochs`` 0 on the set status; with
  ``lifecycle_state`` while not yet active): at activate the node has heard no gyro, so
  every gyro is STALE; the replay starts at its first sample and has no such array;
- STALE itself: the node's is node-clock silence, the replay's data-time silence, so they
  cannot agree in general. Here neither occurs: stale_timeout is 10 s, the node is fed
  without pause, and gyro_5's data-time silence is isolated (ERROR beats STALE) after
  sensor_timeout (0.5 s). The test asserts no STALE on either side.

The node's own periodic arrays (node clock) are in its sequence: they repeat the levels
of the epoch-triggered ones, which are made by the same policy from the same epochs.
"""
from __future__ import annotations

import os
from pathlib import Path
import time

import pytest
from ros_helpers import ensure_rclpy, two_fault_bag

SEED = 2003  # scripts/make_bags.py's: the committed bags' motion, errors and noise
STALE = 3
#: both sides. Kept short: health every 50 epochs (no diagnostics depend on it), B fixed
#: (the designed one, ~24, costs seconds of ARL design at each reconfiguration)
PARAMS = {'event_log': '', 'calibration_file': '', 'stale_timeout': 10.0, 'health_decimation': 50,
          'calibration_time': 10.0, 'threshold': 24.0}


@pytest.fixture(scope='module')
def bag(tmp_path_factory) -> Path:
    return two_fault_bag(tmp_path_factory.mktemp('policy') / 'two_faults.mcap', SEED)


def _levels(arrays, prefix: str) -> dict[str, list[int]]:
    """Status name (prefix stripped) -> levels, consecutive repeats removed."""
    out: dict[str, list[int]] = {}
    for arr in arrays:
        for s in arr.status:
            if not s.name.startswith(prefix + ': '):
                continue
            seq = out.setdefault(s.name[len(prefix) + 2:], [])
            if not seq or seq[-1] != s.level[0]:
                seq.append(s.level[0])
    return out


def _replay_arrays(bag: Path, out: Path) -> list:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message
    from rosbags.rosbag2 import Reader

    from redundant_imu_fdi.cli.replay import run_replay
    from redundant_imu_fdi.config import FdiConfig

    run_replay(bag, FdiConfig.defaults().replace(**PARAMS), out, plots=False)
    with Reader(out / 'fdi.mcap') as reader:
        conns = [c for c in reader.connections if c.topic == '/diagnostics']
        return [deserialize_message(bytes(d), DiagnosticArray)
                for _, _, d in reader.messages(connections=conns)]


def _node_arrays(bag: Path, name: str) -> list:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message
    from rosbags.rosbag2 import Reader
    from sensor_msgs.msg import Imu

    from redundant_imu_fdi.ros.fdi_node import FdiNode

    ensure_rclpy()
    params = [Parameter(k, value=v) for k, v in PARAMS.items()]
    params += [Parameter('fast_io', value=False), Parameter('autostart', value=False)]
    node = FdiNode(parameter_overrides=params, cli_args=['--ros-args', '-r', f'__node:={name}'])
    listener = rclpy.create_node(f'{name}_listener')
    arrays: list = []
    qos = QoSProfile(depth=10000, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE)

    def on_diagnostics(arr) -> None:
        if any(s.name.startswith(name + ': ') for s in arr.status):
            arrays.append(arr)
    listener.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, qos)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    ex.add_node(listener)

    def spin(seconds: float = 0.0) -> None:
        end = time.monotonic() + seconds
        while True:
            ex.spin_once(timeout_sec=0.0)
            ex.spin_once(timeout_sec=0.0)
            if time.monotonic() >= end:
                return
            time.sleep(0.005)

    try:
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS, node.config_error
        # matched both ways before the data: the periodic array of the unconfigured or
        # inactive node arrives
        end = time.monotonic() + 20.0
        while not arrays and time.monotonic() < end:
            spin(0.05)
        assert arrays, 'no /diagnostics from the node'
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        topics = set(node.config.sensor_topics)
        subs = {s.topic_name: s for s in node.subscriptions if s.topic_name in topics}
        assert set(subs) == topics  # fast_io false: plain subscriptions, the executor's
        with Reader(bag) as reader:
            conns = [c for c in reader.connections if c.topic in topics]
            for k, (conn, _, data) in enumerate(reader.messages(connections=conns)):
                subs[conn.topic].callback(deserialize_message(bytes(data), Imu))
                if k % 150 == 149:  # 25 epochs: the node's timers, the listener's deliveries
                    spin()
        assert node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS  # the flush
        n = -1
        while n != len(arrays):  # every array delivered
            n = len(arrays)
            spin(0.5)
        return arrays
    finally:
        ex.shutdown()
        listener.destroy_node()
        node.destroy_node()


def test_node_and_replay_publish_the_same_diagnostic_levels(bag, tmp_path):
    name = f'fdi_vs_replay_{os.getpid()}'
    node_arrays = []
    for arr in _node_arrays(bag, name):
        values = {kv.key: kv.value for s in arr.status if s.name == f'{name}: gyro set'
                  for kv in s.values}
        if 'lifecycle_state' not in values and values.get('epochs') != '0':
            node_arrays.append(arr)
    node = _levels(node_arrays, name)
    replay = _levels(_replay_arrays(bag, tmp_path / 'replay'), 'redundant_imu_fdi')
    # what the bag holds, so the comparison is not of two empty or constant sequences
    OK, WARN, ERROR = 0, 1, 2
    assert replay['gyro_3'] == [OK, WARN, ERROR] and replay['gyro_5'] == [OK, ERROR]
    assert replay['gyro set'] == [OK, WARN] and replay['device /gyros/gyro_3'] == [OK, WARN, ERROR]
    assert all(STALE not in seq for seq in list(node.values()) + list(replay.values()))
    assert node == replay
