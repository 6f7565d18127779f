"""
fdi_node over loopback DDS with one gyro's bad clock.

One node process for the module. Short simulator bags (ideal sensors, Table 2 motion,
50 Hz, 6 s; a 10 sigma bias on gyro_5 from 3.6 s), made in the fixture; gyro_2's header
stamps altered by bag/retime.py (log times kept: the samples arrive when they did) from
2.6 s on, or one message only. They are played into the node one after the other at 2x
(reliable, as in test_node.py; the test's publishers are kept across bags), with
~/reset between them; every bag starts at the same stamp, so each bag after the first
is also a whole-set time jump back of 6 s. The node
runs with the default sync_wait (0.1 s) and sensor_timeout (0.5 s): a clock offence
isolates after 0.25 s of consensus time. The offline pipeline on the same bag
(read_samples -> FdiPipeline) gives the expected events: the node must agree.
"""
from __future__ import annotations

import os
import time

import pytest
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from redundant_imu_fdi.bag.reader import read_samples
from redundant_imu_fdi.bag.retime import retime
from redundant_imu_fdi.bag.synth import write_sim_bag
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.pipeline import FdiPipeline
from redundant_imu_fdi.ros.conversions import stamp_to_sec
from redundant_imu_fdi.sim import Fault, simulate, Table2
from ros_helpers import ensure_rclpy, script, spin_until, start_process
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger
from test_node import Dashboard, write_params

STAMP0 = 1700000000.0
DURATION, RATE_HZ = 6.0, 50.0
LAST_STAMP = STAMP0 + (DURATION * RATE_HZ - 1) / RATE_HZ
CLOCK_FROM, BIAS_ONSET = 2.6, 3.6  # s after STAMP0 (calibration: 0-2 s)
PLAY_RATE = 2.0
PARAMS = {
    'calibration_time': 2.0,
    'input_qos': 'reliable',
    'stale_timeout': 3.0,
    'diagnostics_period': 0.25,
}
RELIABLE = QoSProfile(
    depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
)
NODE_NAME = f'fdi_clock_{os.getpid()}'
NODE = '/' + NODE_NAME
#: scenario -> (offset of gyro_2's stamps in s, number of messages altered: None = all)
SCENARIOS = {
    'good': (None, None),
    'ahead_0.12': (0.12, None),
    'ahead_0.7': (0.7, None),
    'behind_5': (-5.0, None),
    'jump_1e8': (1e8, None),
    'single_0.7': (0.7, 1),
}
PERSISTENT = [k for k, (off, n) in SCENARIOS.items() if off is not None and n is None]


def _play(pubs, bag, dash) -> bool:
    """
    Play the bag's gyro messages (raw CDR) at PLAY_RATE x their log times.

    Through publishers kept across bags (no discovery per bag), spinning the dashboard; True
    once the node has fused the bag's last epoch.
    """
    dash.health.clear()
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic in pubs]
        t_wall0, t_log0 = time.monotonic(), None
        for conn, log_ns, data in reader.messages(connections=conns):
            t_log0 = log_ns if t_log0 is None else t_log0
            while (delay := t_wall0 + (log_ns - t_log0) * 1e-9 / PLAY_RATE - time.monotonic()) > 0:
                spin_until(dash.node, lambda: False, min(delay, 0.01))
            pubs[conn.topic].publish(bytes(data))
    return spin_until(dash.node, lambda: bool(dash.health) and
                      stamp_to_sec(dash.health[-1].header.stamp) >= LAST_STAMP - 1e-3, 20.0)


def _offline(bag, cfg: FdiConfig) -> list:
    pipe = FdiPipeline(cfg)
    res = []
    for i, stamp, value in read_samples(
        bag, cfg.sensor_topics, cfg.sensor_types, cfg.sensor_fields
    ):
        res += pipe.push(i, stamp, value)
    res += pipe.flush()
    return [(e.sensor_name, e.reason, e.stamp) for r in res for e in r.events]


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    ensure_rclpy()
    import rclpy

    tmp = tmp_path_factory.mktemp('fdi_clock')
    cfg = FdiConfig.defaults().replace(**PARAMS)
    sim = simulate(
        cfg.geometry(),
        DURATION,
        RATE_HZ,
        Table2(),
        faults=[Fault(4, 'bias', BIAS_ONSET, size=10.0)],
        seed=31,
        errors=None,
    )
    bags = {'good': write_sim_bag(tmp / 'good.mcap', sim)}
    for name, (offset, count) in SCENARIOS.items():
        if offset is not None:
            bags[name] = tmp / f'{name}.mcap'
            assert retime(bags['good'], bags[name], '/gyros/gyro_2', offset, CLOCK_FROM, count) > 0
    params = write_params(tmp / 'clock.yaml', event_log=str(tmp / 'events.jsonl'), **PARAMS)
    proc = start_process([script('fdi_node'), '--ros-args', '-r', f'__node:={NODE_NAME}',
                          '--params-file', str(params)], log_path=tmp / 'fdi_node.log')
    node = rclpy.create_node('test_clock_dashboard')
    dash = Dashboard(node, NODE)
    reset = node.create_client(Trigger, f'{NODE}/reset')
    assert spin_until(
        node, lambda: node.count_publishers(f'{NODE}/health') >= 1, 30.0
    ), proc.output()
    assert reset.wait_for_service(timeout_sec=10.0)
    pubs = {
        f'/gyros/gyro_{i}': node.create_publisher(Imu, f'/gyros/gyro_{i}', RELIABLE)
        for i in range(1, 7)
    }
    assert spin_until(node, lambda: all(p.get_subscription_count() for p in pubs.values()), 20.0)
    spin_until(node, lambda: False, 1.0)  # the node's readers match these writers too
    out = {}
    for name, bag in bags.items():
        n_events = len(dash.events)
        assert _play(pubs, bag, dash), f'{name}: {proc.output()[-3000:]}'
        n_diag = len(dash.diagnostics)
        # a periodic array after the end
        spin_until(node, lambda: len(dash.diagnostics) > n_diag + 1, 2.0)
        gyro_2 = {kv.key: kv.value for kv in dash.last_status()[f'{NODE_NAME}: gyro_2'].values}
        out[name] = {
            'events': [
                (e.sensor_name, e.reason_text, stamp_to_sec(e.header.stamp))
                for e in dash.events[n_events:]
            ],
            'expected': _offline(bag, cfg),
            'gyro_2': gyro_2,
            'active': list(dash.health[-1].active),
        }
        future = reset.call_async(Trigger.Request())
        assert spin_until(node, future.done, 10.0) and future.result().success
    out['log'] = proc.output()
    yield out
    node.destroy_node()
    proc.stop()


def _delay(events, gyro: str) -> float:
    (t,) = [t for name, _, t in events if name == gyro]
    return t - STAMP0 - BIAS_ONSET


def test_good_bag_bias_isolated_as_offline(runs):
    run = runs['good']
    assert [(n, r) for n, r, _ in run['events']] == [('gyro_5', 'sprt')]
    assert run['events'][0][2] == pytest.approx(run['expected'][0][2], abs=1e-6)
    # 10 sigma: a few samples past evidence_time (the bounded SPRT step: no sooner)
    late = FdiConfig.defaults().replace(**PARAMS).evidence_time
    assert late - 0.1 <= _delay(run['events'], 'gyro_5') <= late + 0.1


@pytest.mark.parametrize('scenario', PERSISTENT)
def test_bad_clock_isolated_clock_bias_on_another_still_isolated(runs, scenario):
    """
    gyro_2 off the others from 2.6 s.

    Rejected "clock" (every altered sample but the last, held when the bag ends), isolated with
    reason clock 0.25 s later; no other gyro isolated; gyro_5's bias isolated at the offline
    pipeline's stamp, within 3 periods of its delay in the good bag. Counts: + up to 2 for healthy
    samples of gyro_2 before 2.6 s that DDS delivered late on a loaded machine (seen: one, ~50 ms
    late at 2x, held as a stray stamp and dropped).
    """
    run = runs[scenario]
    assert [(n, r) for n, r, _ in run['events']] == [('gyro_2', 'clock'), ('gyro_5', 'sprt')], run[
        'events'
    ]
    for (_, _, t), (_, _, t_off) in zip(run['events'], run['expected']):
        assert t == pytest.approx(t_off, abs=1e-6)
    clock_at = run['events'][0][2] - STAMP0
    assert CLOCK_FROM + 0.25 - 0.02 <= clock_at <= CLOCK_FROM + 0.25 + 0.05
    assert (
        _delay(run['events'], 'gyro_5')
        <= _delay(runs['good']['events'], 'gyro_5') + 3 / RATE_HZ + 1e-6
    )
    altered = int((DURATION - CLOCK_FROM) * RATE_HZ)
    assert (
        altered - 1
        <= int(run['gyro_2']['rejected_clock']) - _clock_rejects_before(runs, scenario)
        <= altered + 2
    )
    assert run['gyro_2']['isolation_reason'] == 'clock'
    assert run['active'] == [True, False, True, True, False, True]


def test_single_stray_stamp_rejected_once_nothing_else_changes(runs):
    """
    Exactly one "clock" reject offline.

    Over DDS up to 2 more for healthy samples delivered late on a loaded machine (see above); no
    isolation of gyro_2 either way.
    """
    run = runs['single_0.7']
    assert [(n, r) for n, r, _ in run['events']] == [('gyro_5', 'sprt')]
    assert run['events'][0][2] == pytest.approx(runs['good']['events'][0][2], abs=1e-6)
    assert (
        1 <= int(run['gyro_2']['rejected_clock']) - _clock_rejects_before(runs, 'single_0.7') <= 3
    )
    assert run['gyro_2']['active'] == 'true'


def test_whole_set_jumps_between_bags_reset_without_isolating(runs):
    """
    Five bags started over at the first one's stamps.

    Each start is a time jump of every gyro; the node warns and isolates nothing for it (the events
    of each bag are exactly the offline pipeline's, which sees no jump).
    """
    assert runs['log'].count('time jumped back') >= 1  # throttled to one per 5 s
    for name in SCENARIOS:
        assert [(n, r) for n, r, _ in runs[name]['events']] == [
            (n, r) for n, r, _ in runs[name]['expected']
        ]


def _clock_rejects_before(runs, scenario: str) -> int:
    """
    Return gyro_2's rejected_clock after the bag before ``scenario``.

    The counters run on across ~/reset, plus the sample still held at that bag's end,
    counted at the jump.
    """
    names = list(SCENARIOS)
    prev = names[names.index(scenario) - 1]
    held = 1 if prev in PERSISTENT else 0
    return int(runs[prev]['gyro_2'].get('rejected_clock', '0')) + held
