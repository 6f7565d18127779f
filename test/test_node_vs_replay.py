"""
One output policy for the node and replay.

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

With accelerometers (test_node_accel's bag: four IMUs, gyros and accelerometers on one Imu
topic each, a 10-sigma bias on imu3_ay from 20 s) every output is compared, message by message:
~/isolation_events, ~/fused_imu (rates and specific force), ~/health, ~/accel_health,
~/calibration and ~/accel_calibration, field by field and exactly (one session, one pipeline:
the same floating-point operations), and the diagnostic levels as above.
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


def _replay_messages(bag: Path, out: Path, params: dict, topics: dict[str, type]) -> dict:
    """Output topic -> the messages the replay wrote into fdi.mcap (deserialized), in order."""
    from rclpy.serialization import deserialize_message
    from rosbags.rosbag2 import Reader

    from redundant_imu_fdi.cli.replay import run_replay
    from redundant_imu_fdi.config import FdiConfig

    run_replay(bag, FdiConfig.from_mapping(params), out, plots=False)
    got: dict[str, list] = {t: [] for t in topics}
    with Reader(out / 'fdi.mcap') as reader:
        conns = [c for c in reader.connections if c.topic in topics]
        for c, _, d in reader.messages(connections=conns):
            got[c.topic].append(deserialize_message(bytes(d), topics[c.topic]))
    return got


def _replay_arrays(bag: Path, out: Path) -> list:
    from diagnostic_msgs.msg import DiagnosticArray

    return _replay_messages(bag, out, PARAMS, {'/diagnostics': DiagnosticArray})['/diagnostics']


def _node_messages(bag: Path, name: str, params: dict, topics: dict[str, type],
                   msgtype: type) -> dict:
    """
    Run the bag through an in-process node named ``name``; ~/ output -> the messages received.

    ``topics``: output name relative to the node (``fused_imu``; ``/diagnostics`` absolute) ->
    its type; the inputs (``msgtype`` on sensor_topics) are fed by calling the node's own
    subscription callbacks in bag order.
    """
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message
    from rosbags.rosbag2 import Reader

    from redundant_imu_fdi.ros.fdi_node import FdiNode

    ensure_rclpy()
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    overrides += [Parameter('fast_io', value=False), Parameter('autostart', value=False)]
    node = FdiNode(parameter_overrides=overrides,
                   cli_args=['--ros-args', '-r', f'__node:={name}'])
    listener = rclpy.create_node(f'{name}_listener')
    got: dict[str, list] = {t: [] for t in topics}
    qos = QoSProfile(depth=10000, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE)
    latched = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

    def on_diagnostics(arr) -> None:
        if any(s.name.startswith(name + ': ') for s in arr.status):
            got['/diagnostics'].append(arr)
    for topic, mt in topics.items():
        if topic == '/diagnostics':
            listener.create_subscription(DiagnosticArray, topic, on_diagnostics, qos)
        else:
            durable = topic in ('isolation_events', 'calibration', 'accel_calibration')
            listener.create_subscription(mt, f'/{name}/{topic}', got[topic].append,
                                         latched if durable else qos)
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
        while not got['/diagnostics'] and time.monotonic() < end:
            spin(0.05)
        assert got['/diagnostics'], 'no /diagnostics from the node'
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        end = time.monotonic() + 20.0
        outputs = [f'/{name}/{t}' for t in topics if t != '/diagnostics']
        while (not all(listener.count_publishers(t) for t in outputs)
               and time.monotonic() < end):
            spin(0.05)
        inputs = set(node.config.sensor_topics)
        subs = {s.topic_name: s for s in node.subscriptions if s.topic_name in inputs}
        assert set(subs) == inputs  # fast_io false: plain subscriptions, the executor's
        with Reader(bag) as reader:
            conns = [c for c in reader.connections if c.topic in inputs]
            for k, (conn, _, data) in enumerate(reader.messages(connections=conns)):
                subs[conn.topic].callback(deserialize_message(bytes(data), msgtype))
                if k % 150 == 149:  # the node's timers, the listener's deliveries
                    spin()
        assert node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS  # the flush
        n = -1
        while n != sum(map(len, got.values())):  # every message delivered
            n = sum(map(len, got.values()))
            spin(0.5)
        return got
    finally:
        ex.shutdown()
        listener.destroy_node()
        node.destroy_node()


def _node_arrays(bag: Path, name: str) -> list:
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import Imu

    return _node_messages(bag, name, PARAMS, {'/diagnostics': DiagnosticArray},
                          Imu)['/diagnostics']


def _monitored(arrays, name: str) -> list:
    """Return the node's arrays once it monitors (module docstring: earlier ones left out)."""
    out = []
    for arr in arrays:
        values = {kv.key: kv.value for s in arr.status if s.name == f'{name}: gyro set'
                  for kv in s.values}
        if 'lifecycle_state' not in values and values.get('epochs') != '0':
            out.append(arr)
    return out


def test_node_and_replay_publish_the_same_diagnostic_levels(bag, tmp_path):
    name = f'fdi_vs_replay_{os.getpid()}'
    node = _levels(_monitored(_node_arrays(bag, name), name), name)
    replay = _levels(_replay_arrays(bag, tmp_path / 'replay'), 'redundant_imu_fdi')
    # what the bag holds, so the comparison is not of two empty or constant sequences
    OK, WARN, ERROR = 0, 1, 2
    assert replay['gyro_3'] == [OK, WARN, ERROR] and replay['gyro_5'] == [OK, ERROR]
    assert replay['gyro set'] == [OK, WARN] and replay['device /gyros/gyro_3'] == [OK, WARN, ERROR]
    assert all(STALE not in seq for seq in list(node.values()) + list(replay.values()))
    assert node == replay


def _nan_safe(v):
    """Return ``v``, a NaN as the string 'nan': two NaNs compare equal, nothing else does."""
    return 'nan' if isinstance(v, float) and v != v else v


def _fields(msg, names: tuple[str, ...]) -> tuple:
    """Return the message's ``names`` (dotted paths), arrays as tuples: comparable exactly."""
    out = []
    for path in names:
        v = msg
        for part in path.split('.'):
            v = getattr(v, part)
        if hasattr(v, '__len__') and not isinstance(v, str):
            out.append(tuple(_nan_safe(x) for x in (v.tolist() if hasattr(v, 'tolist') else v)))
        else:
            out.append(_nan_safe(v))
    return tuple(out)


#: per output: the fields compared (every field a session computes; frame and names are config)
COMPARED = {
    'isolation_events': ('header.stamp.sec', 'header.stamp.nanosec', 'sensor_kind',
                         'sensor_index', 'sensor_name', 'reason', 'llr', 'threshold',
                         'active_sensors', 'device'),
    'fused_imu': ('header.stamp.sec', 'header.stamp.nanosec', 'angular_velocity.x',
                  'angular_velocity.y', 'angular_velocity.z', 'linear_acceleration.x',
                  'linear_acceleration.y', 'linear_acceleration.z'),
    'health': ('header.stamp.sec', 'header.stamp.nanosec', 'mode', 'llr', 'parity',
               'modified_parity', 'threshold', 'active'),
    'accel_health': ('header.stamp.sec', 'header.stamp.nanosec', 'llr', 'threshold', 'active'),
    'calibration': ('header.stamp.sec', 'header.stamp.nanosec', 'source', 'noise_estimate',
                    'noise_std', 'threshold'),
    'accel_calibration': ('header.stamp.sec', 'header.stamp.nanosec', 'source',
                          'noise_estimate', 'noise_std', 'threshold'),
}


@pytest.fixture(scope='module')
def accel_bag(tmp_path_factory) -> Path:
    from test_node_accel import make_bag

    path = tmp_path_factory.mktemp('policy_accel') / 'accel_fault.mcap'
    make_bag(path)
    return path


def test_node_and_replay_give_the_same_outputs_with_accelerometers(accel_bag, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from redundant_imu_fdi_msgs.msg import FdiCalibration, FdiHealth, IsolationEvent
    from sensor_msgs.msg import Imu
    from test_node_accel import parameters

    params = parameters(event_log='', calibration_file='', threshold=24.0,
                        health_decimation=10)
    types = {'isolation_events': IsolationEvent, 'fused_imu': Imu, 'health': FdiHealth,
             'accel_health': FdiHealth, 'calibration': FdiCalibration,
             'accel_calibration': FdiCalibration}
    name = f'fdi_vs_replay_accel_{os.getpid()}'
    node = _node_messages(accel_bag, name, params,
                          {**types, '/diagnostics': DiagnosticArray}, Imu)
    replay = _replay_messages(accel_bag, tmp_path / 'replay', params,
                              {**{f'/redundant_imu_fdi/{t}': mt for t, mt in types.items()},
                               '/diagnostics': DiagnosticArray})
    for topic, fields in COMPARED.items():
        mine = [_fields(m, fields) for m in node[topic]]
        theirs = [_fields(m, fields) for m in replay[f'/redundant_imu_fdi/{topic}']]
        assert mine == theirs, topic
    # what the bag holds, so the comparison is not of empty sequences: the accelerometer
    # imu3_ay isolated by the SPRT, its device's other channels after it; both Monitors
    # calibrated once; the whole bag fused (30 s at 50 Hz)
    events = {(e.sensor_kind, e.sensor_name, e.reason_text) for e in node['isolation_events']}
    assert ('accel', 'imu3_ay', 'sprt') in events
    assert sorted(e[1] for e in events) == sorted(f'imu3_{k}{a}' for k in 'ag' for a in 'xyz')
    assert len(node['calibration']) == len(node['accel_calibration']) == 1
    assert len(node['fused_imu']) >= 1400 and len(node['accel_health']) >= 140
    levels = _levels(_monitored(node['/diagnostics'], name), name)
    assert levels == _levels(replay['/diagnostics'], 'redundant_imu_fdi')
    assert levels['imu3_ay'][-1] == 2  # ERROR: isolated
