"""
fdi_node over loopback DDS: nominal bag, time jump + silent gyro, parameters.

One node process for the module: the nominal bag (60 s) at 2x (no isolation), then the same bag
again from stamp 1700000030 to 1700000045.5, which jumps 30 s back in time (the assembly resets,
no isolation; the Monitor keeps monitoring), with gyro_6 silent from stamp 1700000040 (isolated
by timeout, while monitoring). Inputs are reliable for the test run (see
test_node.py). Bad parameter files are checked on their own short-lived processes.
"""
from __future__ import annotations

import os
import struct
import time

import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from redundant_imu_fdi.core.event_log import read_events
from redundant_imu_fdi.ros.conversions import stamp_to_sec
from ros_helpers import ensure_rclpy, ROOT, script, spin_until, start_process
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import Imu
from test_node import Dashboard, play_into, RATE, TEST_PARAMS, write_params

BAG = ROOT / 'bags' / 'nominal.mcap'
LAST_STAMP = 1700000000.0 + 2999 / 50.0
SILENT_FROM = 1700000040.0
#: where the second play starts: 30 s back from the first play's end (time_jump_threshold 1 s),
#: 10 s of sets from all six before gyro_6 falls silent
REPLAY_FROM = 1700000030.0
#: where it ends: the timeout isolation falls by SILENT_FROM + sensor_timeout + sync_wait + 0.04
#: (44.04 s); the node is waited for until its last sample (45.48 s) - sync_wait - 0.05 (44.43 s).
#: The rest of the bag (to 60 s) would add 14.5 s of five healthy gyros (a sixth of the module's
#: samples) and nothing the test asserts: no false isolation is shown on the nominal bag's whole
#: 60 s (test_nominal_bag_isolates_nothing).
REPLAY_TO = 1700000045.5
# Its own node name: the fault-bag run of test_node.py stopped a node called
# redundant_imu_fdi just before, and a service client can match that stale server.
NODE_NAME = f'fdi_nominal_{os.getpid()}'
NODE = '/' + NODE_NAME
RELIABLE = QoSProfile(
    depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
)


def replay_dropping(node, bag, rate, drop_topic, drop_from, dashboard, until_stamp, timeout=40.0,
                    start_from=0.0, stop_at=float('inf')):
    """
    Publish the bag's gyro messages (raw CDR) at `rate`, leaving out `drop_topic`.

    Messages stamped before `start_from` or from `stop_at` on are not played; `drop_topic`'s are
    left out from stamp `drop_from` on. The dashboard spins in between.
    """
    pubs = {
        f'/gyros/gyro_{i}': node.create_publisher(Imu, f'/gyros/gyro_{i}', RELIABLE)
        for i in range(1, 7)
    }
    deadline = time.monotonic() + 20
    while (
        any(p.get_subscription_count() < 1 for p in pubs.values()) and time.monotonic() < deadline
    ):
        spin_until(dashboard.node, lambda: False, 0.05)
    spin_until(dashboard.node, lambda: False, 1.0)  # let the node's readers match these writers
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic in pubs]
        t_wall0, t_log0 = None, None
        for conn, log_ns, data in reader.messages(connections=conns):
            sec, nsec = struct.unpack_from('<iI', data, 4)  # CDR LE header: Header.stamp first
            stamp = sec + nsec * 1e-9
            if stamp < start_from:
                continue
            if stamp >= stop_at:
                break
            if t_log0 is None:  # the first message played: the pace's origin
                t_wall0, t_log0 = time.monotonic(), log_ns
            if conn.topic == drop_topic and stamp >= drop_from:
                continue
            while (delay := t_wall0 + (log_ns - t_log0) * 1e-9 / rate - time.monotonic()) > 0:
                spin_until(dashboard.node, lambda: False, min(delay, 0.01))
            pubs[conn.topic].publish(bytes(data))
    done = spin_until(
        dashboard.node,
        lambda: bool(dashboard.health)
        and stamp_to_sec(dashboard.health[-1].header.stamp) >= until_stamp - 1e-3,
        timeout,
    )
    for p in pubs.values():
        node.destroy_publisher(p)
    return done


@pytest.fixture(scope='module')
def nominal(tmp_path_factory):
    ensure_rclpy()
    import rclpy

    tmp = tmp_path_factory.mktemp('fdi_nominal')
    log = tmp / 'events.jsonl'
    params = write_params(tmp / 'test.yaml', event_log=str(log), **TEST_PARAMS)
    proc = start_process([script('fdi_node'), '--ros-args', '-r', f'__node:={NODE_NAME}',
                          '--params-file', str(params)],
                         log_path=tmp / 'fdi_node.log')
    node = rclpy.create_node('test_nominal_dashboard')
    dash = Dashboard(node, NODE)
    assert spin_until(
        node, lambda: node.count_publishers(f'{NODE}/health') >= 1, 30.0
    ), proc.output()
    assert play_into(node, BAG, RATE, dash, LAST_STAMP), proc.output()
    state = {
        'proc': proc,
        'node': node,
        'dash': dash,
        'log': log,
        'events_after_nominal': list(dash.events),
        'modes_after_nominal': [h.mode for h in dash.health],
        'records_after_nominal': read_events(log),  # the later tests add to the log
    }
    yield state
    node.destroy_node()
    proc.stop()


def test_nominal_bag_isolates_nothing(nominal):
    assert nominal['events_after_nominal'] == []
    assert nominal['modes_after_nominal'][-1] == 'monitoring'  # it did leave calibration
    assert not [r for r in nominal['records_after_nominal'] if r.get('type') == 'isolation']


def _set(node, params: dict) -> list:
    client = node.create_client(SetParameters, f'{NODE}/set_parameters')
    assert client.wait_for_service(timeout_sec=10.0)
    req = SetParameters.Request()
    for name, value in params.items():
        pv = ParameterValue()
        if isinstance(value, float):
            pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, value
        elif isinstance(value, int):
            pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, value
        req.parameters.append(ParameterMsg(name=name, value=pv))
    future = client.call_async(req)
    assert spin_until(node, future.done, 10.0)
    node.destroy_client(client)
    return future.result().results


def test_runtime_parameters_live_applied_structural_refused(nominal):
    node, dash = nominal['node'], nominal['dash']
    (ok,) = _set(node, {'warn_fraction': 0.8})
    assert ok.successful, ok.reason
    (bad,) = _set(node, {'warn_fraction': 1.5})
    assert not bad.successful and bad.reason.startswith('warn_fraction')
    (structural,) = _set(node, {'sample_rate': 100.0})
    assert (
        not structural.successful
        and structural.reason.startswith('sample_rate')
        and 'inactive' in structural.reason
    )
    # structural: the Monitor designs B per geometry
    (threshold,) = _set(node, {'threshold': 99.0})
    assert not threshold.successful and threshold.reason.startswith('threshold')
    n = len(dash.diagnostics)
    assert spin_until(node, lambda: len(dash.diagnostics) > n, 3.0)
    values = {kv.key: kv.value for kv in dash.last_status()[f'{NODE_NAME}: gyro set'].values}
    assert float(values['threshold']) != 99.0


def test_time_jump_then_silent_gyro_isolated_by_timeout(nominal):
    node, dash = nominal['node'], nominal['dash']
    # the last sync_wait of sets stays pending: no later sample completes them
    assert replay_dropping(node, BAG, RATE, '/gyros/gyro_6', SILENT_FROM, dash,
                           REPLAY_TO - 0.02 - TEST_PARAMS['sync_wait'] - 0.05,
                           start_from=REPLAY_FROM, stop_at=REPLAY_TO), nominal['proc'].output()
    events = dash.events[len(nominal['events_after_nominal']):]
    # The jump back by 30 s isolates nothing; gyro_6's silence does, once, by timeout:
    # after sensor_timeout of stamp time without it (its last sample is one period
    # before SILENT_FROM), plus at most sync_wait before its absence is final and two
    # periods of stamp granularity.
    assert [(e.sensor_name, e.reason_text) for e in events] == [('gyro_6', 'timeout')]
    t = stamp_to_sec(events[0].header.stamp)
    timeout, wait = TEST_PARAMS['sensor_timeout'], TEST_PARAMS['sync_wait']
    assert SILENT_FROM + timeout - 0.05 <= t <= SILENT_FROM + timeout + wait + 0.04
    assert 'time jumped back' in nominal['proc'].output()
    records = [r for r in read_events(nominal['log']) if r.get('type') == 'isolation']
    assert [r['reason'] for r in records] == ['timeout']


@pytest.mark.parametrize('params,name', [
    ({'noise_std': [-1.0]}, 'noise_std'),
    ({'sensor_axes': [1.0, 0.0, 0.0, 0.0, 1.0]}, 'sensor_axes'),
    ({'sensor_types': ['twist']}, 'sensor_types'),
])
def test_bad_parameter_file_exits_nonzero_naming_it(tmp_path, params, name):
    path = write_params(tmp_path / 'bad.yaml', **params)
    proc = start_process([script('fdi_node'), '--ros-args', '--params-file', str(path)],
                         log_path=tmp_path / 'fdi_node.log')
    try:
        code = proc.wait(30.0)
    finally:
        proc.stop()
    out = (tmp_path / 'fdi_node.log').read_text()
    assert code != 0, out
    assert f'configure failed: {name}:' in out, out
