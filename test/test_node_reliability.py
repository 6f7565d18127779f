"""
Reliability of the running node over loopback DDS.

timeouts, bad inputs, backward time jumps, the event log under SIGKILL, persisted isolations,
runtime parameters. The test process publishes the six gyro topics itself, about 3x faster than
real time (stamps advance 20 ms per set, sets go out every ~7 ms), so each node run is a few
seconds.
"""
from __future__ import annotations

import itertools
import json
import math
import os
import signal
import sys
import threading
import time

import numpy as np
import pytest
from ros_helpers import script, wait_until

RATE = 50.0
NOISE = 4.8481e-6
STAMP0 = 1_700_000_000.0
# Each test starts its node under its own name: a node of the same name killed by an
# earlier test can linger in DDS discovery, and a service client matched to that stale
# server gets no answer.
_RUN = itertools.count()
WRONG_TYPE_PUBLISHER = """
import time, rclpy
from std_msgs.msg import Float64
rclpy.init()
n = rclpy.create_node('wrong_type_publisher')
p = n.create_publisher(Float64, '/gyros/gyro_4', 10)
for _ in range(20):
    p.publish(Float64(data=1.0))
    time.sleep(0.02)
n.destroy_node()
rclpy.shutdown()
"""


class Harness:
    """
    Publishers for the six gyros, subscriptions to the node's events / health / diagnostics.

    Spun on a background thread.
    """

    def __init__(self, name: str) -> None:
        self.fdi_name = f'fdi_{os.getpid()}_{next(_RUN)}'
        self.fdi = '/' + self.fdi_name  # the node under test
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import (
            DurabilityPolicy,
            QoSProfile,
            ReliabilityPolicy,
            qos_profile_sensor_data,
        )
        from sensor_msgs.msg import Imu

        from redundant_imu_fdi_msgs.msg import FdiHealth, IsolationEvent

        # a context (DDS participant) of its own per harness: the SIGKILL row leaves the
        # killed node's readers matched in this process's participant until their lease
        # ends, and with data over shared memory a writer that still had them matched
        # then delivered nothing to the next test's node in about 1 run of 3 (never over
        # UDP). A fresh participant never knew the killed node.
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.Imu = Imu
        self.pubs = [
            self.node.create_publisher(Imu, f'/gyros/gyro_{i + 1}', qos_profile_sensor_data)
            for i in range(6)
        ]
        self.events: list = []
        self.health: list = []
        self.diag: list = []
        ev_qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(
            IsolationEvent, f'{self.fdi}/isolation_events', self.events.append, ev_qos
        )
        self.node.create_subscription(FdiHealth, f'{self.fdi}/health', self.health.append, 10)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, 10)
        self.ex = SingleThreadedExecutor(context=self.context)
        self.ex.add_node(self.node)
        self.thread = threading.Thread(target=self.ex.spin, daemon=True)
        self.thread.start()
        self.rng = np.random.default_rng(5)

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy_shutdown(self.context)

    wait = staticmethod(wait_until)

    def wait_node(self, proc, timeout: float = 90.0) -> None:
        # matched both ways, gyro topics and ~/health: a health writer not yet matched on
        # a loaded machine drops what it publishes (volatile), and a test counting health
        # messages then fails for the test's sake, not the node's. The wait ends as soon
        # as both match; 90 s only bounds a start-up that a loaded 2-core machine slowed
        # (imports, threshold design on a cold cache, discovery): 30 s once ran out.
        ok = self.wait(lambda: proc.poll() is not None or (
            all(p.get_subscription_count() for p in self.pubs)
            and self.node.count_publishers(f'{self.fdi}/health') > 0), timeout)
        assert proc.poll() is None, proc.output()[-3000:]
        assert ok, 'node did not subscribe to the gyro topics or publish ~/health'
        time.sleep(0.5)

    def publish(
        self, k0: int, n: int, silent=(), nan=(), pace: float = 0.007, t0: float = STAMP0
    ) -> None:
        """
        Set k0 .. k0+n-1 at stamps t0 + k / RATE.

        ``silent`` gyros publish nothing, ``nan`` gyros publish NaN.
        """
        msg = self.Imu()
        for k in range(k0, k0 + n):
            sec, nsec = divmod(int(round((t0 + k / RATE) * 1e9)), 1_000_000_000)
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
            for i, pub in enumerate(self.pubs):
                if i in silent:
                    continue
                msg.header.frame_id = 'wrong_frame' if i == 2 and k % 10 == 0 else f'gyro_{i + 1}'
                msg.angular_velocity.x = (
                    math.nan if i in nan else float(self.rng.normal(0.0, NOISE))
                )
                pub.publish(msg)
            time.sleep(pace)

    def gyro_status(self, gyro: str):
        for arr in reversed(self.diag):
            for st in arr.status:
                if st.name.endswith(': ' + gyro):
                    return st, {kv.key: kv.value for kv in st.values}
        return None, {}


def _node_args(h: 'Harness', log_path, **params) -> list[str]:
    args = [script('fdi_node'), '--ros-args', '-r', f'__node:={h.fdi_name}',
            '-p', f'event_log:={log_path}', '-p', 'calibration_time:=2.0']
    for k, v in params.items():
        args += ['-p', f'{k}:={v}']
    return args


def rclpy_shutdown(context) -> None:
    import rclpy

    if context.ok():
        rclpy.shutdown(context=context)


@pytest.fixture
def harness(request):
    h = Harness(
        'rel_' + request.node.name[:40].replace('[', '_').replace(']', '_').replace('-', '_')
    )
    yield h
    h.close()


def test_bad_inputs_timeout_time_jump_and_event_log_survive_sigkill(
    harness, ros_processes, tmp_path
) -> None:
    """
    One node run through the data rows, then SIGKILL.

    Outcomes: - NaN samples on gyro_2 (5 sets, below max_consecutive_invalid = 25): counted as
    rejected_non_finite in its diagnostics, no isolation; - an Imu with a wrong frame_id on gyro_3:
    the node reads the rate by topic, not by frame (frames are not checked), so it is used like any
    other sample; - a Float64 on /gyros/gyro_4 (wrong type): DDS never matches it to the node's Imu
    subscription, so the node does not see it at all; no crash; - gyro_6 silent for 1 s of stamp
    time (> sensor_timeout 0.5 s): isolated with reason timeout; when it comes back it stays
    isolated (until ~/reset); - stamps jump back 6 s (a bag replayed in a loop): warning, no
    isolation; - SIGKILL: every event received before the kill is in the log, lines intact.
    """
    h = harness
    log = tmp_path / 'events.jsonl'
    proc = ros_processes(_node_args(h, log))
    h.wait_node(proc)
    h.publish(0, 150)  # 3 s: calibration (2 s) done
    # another participant (DDS refuses two types on one topic in one participant)
    wrong = ros_processes([sys.executable, '-c', WRONG_TYPE_PUBLISHER])
    h.publish(150, 5, nan={1})
    h.publish(155, 45)
    assert wrong.wait(20) == 0, wrong.output()[-2000:]
    h.publish(200, 50, silent={5})  # 1 s without gyro_6
    h.publish(250, 50)  # gyro_6 back
    assert h.wait(lambda: len(h.events) >= 1, 5.0), proc.output()[-3000:]
    h.publish(0, 60)  # backward jump of 6 s
    h.publish(60, 40)
    time.sleep(1.5)  # one diagnostics period
    assert proc.poll() is None, proc.output()[-3000:]
    got = [(e.sensor_name, e.reason_text) for e in h.events]
    assert got == [('gyro_6', 'timeout')], got
    ev = h.events[0]
    stamp = ev.header.stamp.sec + ev.header.stamp.nanosec * 1e-9
    # silent from set 200 (4.0 s); isolated once 0.5 s of stamp time pass without it
    assert STAMP0 + 4.4 < stamp < STAMP0 + 5.1, stamp - STAMP0
    st, vals = h.gyro_status('gyro_2')
    assert st is not None, 'no diagnostics'
    assert int(vals.get('rejected_non_finite', '0')) >= 5, vals
    assert vals['active'] == 'true'
    st6, vals6 = h.gyro_status('gyro_6')
    assert vals6['active'] == 'false' and vals6.get('isolation_reason') == 'timeout'
    assert 'time jumped back' in proc.output()
    # fused output and health kept flowing through all of it
    assert h.health and list(h.health[-1].active) == [True] * 5 + [False]

    proc.signal(signal.SIGKILL)
    proc.wait(5)
    lines = log.read_text().splitlines()
    records = [json.loads(line) for line in lines]  # every line parses
    isolations = [r for r in records if r.get('type') == 'isolation']
    assert [(r['sensor_name'], r['reason']) for r in isolations] == got
    for r, e in zip(isolations, h.events):
        assert r['sensor_index'] == e.sensor_index
        assert math.isclose(r['llr'] or 0.0, e.llr, rel_tol=1e-9, abs_tol=1e-12)


def test_persisted_isolation_survives_restart_until_reset(
    harness, ros_processes, tmp_path
) -> None:
    """
    A log with gyro_3 isolated (sprt) and an earlier, reset isolation of gyro_1.

    A node with persist_isolations keeps gyro_3 (only) isolated from the start, reason persisted,
    until ~/reset re-admits it (and logs the reset). The event is stamped in data time like every
    other event (one time base for the event log): the first epoch's stamp, not the node's clock
    at configure (a wall-clock time, ~1.8e9 s here against data at 1.7e9).
    """
    from std_srvs.srv import Trigger

    from redundant_imu_fdi.core.event_log import EventLog, isolated_since_reset

    h = harness
    log = tmp_path / 'events.jsonl'
    with EventLog(log) as el:
        el.append({'stamp': 1.0, 'sensor_index': 0, 'sensor_name': 'gyro_1', 'reason': 'sprt'})
        el.append_reset(2.0)
        el.append({'stamp': 3.0, 'sensor_index': 2, 'sensor_name': 'gyro_3', 'reason': 'sprt'})
    proc = ros_processes(_node_args(h, log, persist_isolations='true'))
    h.wait_node(proc)
    # isolated from configure on (the diagnostics say so before any data) ...
    assert h.wait(lambda: h.gyro_status('gyro_3')[1].get('isolation_reason') == 'persisted', 5.0)
    assert h.events == []
    # ... and the event comes with the first epoch, in its stamp
    h.publish(0, 150)
    assert h.wait(lambda: len(h.events) >= 1, 10.0), proc.output()[-3000:]
    assert [(e.sensor_name, e.reason_text) for e in h.events] == [('gyro_3', 'persisted')]
    ev = h.events[0]
    assert ev.header.stamp.sec + ev.header.stamp.nanosec * 1e-9 == pytest.approx(STAMP0, abs=1e-6)
    assert ev.onset.sec + ev.onset.nanosec * 1e-9 == pytest.approx(STAMP0, abs=1e-6)
    assert h.wait(lambda: len(h.health) > 100, 5.0)
    assert list(h.health[-1].active) == [True, True, False, True, True, True]
    cli = h.node.create_client(Trigger, f'{h.fdi}/reset')
    assert cli.wait_for_service(timeout_sec=5.0)
    fut = cli.call_async(Trigger.Request())
    assert h.wait(fut.done, 15.0)  # first call may race service discovery
    assert fut.result().success
    n = len(h.health)
    h.publish(150, 50)
    assert h.wait(lambda: len(h.health) > n + 20, 5.0)
    assert list(h.health[-1].active) == [True] * 6
    assert isolated_since_reset(log) == []  # the reset is logged: a restart re-admits all
    assert proc.poll() is None


def test_runtime_parameter_changes_validated_applied_or_refused(
    harness, ros_processes, tmp_path
) -> None:
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, SetParameters

    h = harness
    proc = ros_processes(_node_args(h, tmp_path / 'events.jsonl'))
    h.wait_node(proc)
    setp = h.node.create_client(SetParameters, f'{h.fdi}/set_parameters')
    getp = h.node.create_client(GetParameters, f'{h.fdi}/get_parameters')
    assert setp.wait_for_service(timeout_sec=5.0) and getp.wait_for_service(timeout_sec=5.0)

    def call(client, req):
        fut = client.call_async(req)
        assert h.wait(fut.done, 15.0)  # first call may race service discovery
        return fut.result()

    def set_double(name: str, value: float):
        p = Parameter(
            name=name,
            value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value),
        )
        return call(setp, SetParameters.Request(parameters=[p])).results[0]

    ok = set_double('warn_fraction', 0.7)  # live parameter, valid
    assert ok.successful, ok.reason
    bad = set_double('warn_fraction', 1.5)  # invalid value: refused, the reason names it
    assert not bad.successful and bad.reason.startswith('warn_fraction')
    structural = set_double('sample_rate', 100.0)  # structural while active: refused
    assert not structural.successful and structural.reason.startswith('sample_rate')
    vals = call(getp, GetParameters.Request(names=['warn_fraction', 'sample_rate'])).values
    assert vals[0].double_value == 0.7 and vals[1].double_value == 50.0
    h.publish(0, 30)
    assert proc.poll() is None


# ------------------------------------------- lost events, dropped sets: counted, never silent
def _set_status(h: 'Harness'):
    """Return the last 'gyro set' status of the node under test: (status, values)."""
    for arr in reversed(h.diag):
        for st in arr.status:
            if st.name == f'{h.fdi_name}: gyro set':
                return st, {kv.key: kv.value for kv in st.values}
    return None, {}


def _set_values_become(h: 'Harness', timeout: float, **want: str) -> bool:
    return h.wait(lambda: all(_set_status(h)[1].get(k) == v for k, v in want.items()), timeout)


def _reset(h: 'Harness'):
    from std_srvs.srv import Trigger

    cli = h.node.create_client(Trigger, f'{h.fdi}/reset')
    assert cli.wait_for_service(timeout_sec=5.0)
    fut = cli.call_async(Trigger.Request())
    assert h.wait(fut.done, 15.0)
    h.node.destroy_client(cli)
    return fut.result()


def test_event_log_on_a_full_disk_is_loud(harness, ros_processes) -> None:
    """
    event_log /dev/full (every write: ENOSPC).

    The timeout isolation of gyro_6 is still published, and the set status goes ERROR with the
    reason, event_log_failures 1 and persist_isolations broken (the isolation would not survive a
    restart).
    """
    from diagnostic_msgs.msg import DiagnosticStatus

    h = harness
    proc = ros_processes(_node_args(h, '/dev/full', persist_isolations='true'))
    h.wait_node(proc)
    h.publish(0, 150)  # calibration (2 s) done
    assert _set_values_become(h, 5.0, event_log='ok', persist_isolations='on'), _set_status(h)
    h.publish(150, 50, silent={5})  # gyro_6 silent 1 s > sensor_timeout
    assert h.wait(lambda: len(h.events) >= 1, 5.0), proc.output()[-3000:]
    assert _set_values_become(
        h, 5.0, event_log_failures='1', persist_isolations='broken'
    ), _set_status(h)
    st, values = _set_status(h)
    assert st.level == DiagnosticStatus.ERROR
    assert st.message.startswith(
        'event log failing (write failed: No space left on device): 1 record(s) not on '
        'disk; persist_isolations broken'
    ), st.message
    assert values['event_log'] == 'write failed: No space left on device'
    assert [(e.sensor_name, e.reason_text) for e in h.events] == [('gyro_6', 'timeout')]
    assert 'No space left on device' in proc.output()


def _make_unwritable(path) -> None:
    """Immutable (root ignores permissions) or read-only; skip where neither holds."""
    if os.geteuid() == 0:
        import shutil
        import subprocess

        if (
            shutil.which('chattr') is None
            or subprocess.run(['chattr', '+i', str(path)]).returncode
        ):
            pytest.skip('running as root without chattr +i: no way to make the log unwritable')
    else:
        path.chmod(0o444)
    try:
        open(path, 'ab').close()
    except OSError:
        return
    _make_writable(path)
    pytest.skip(f'{path} stays writable on this file system')


def _make_writable(path) -> None:
    if os.geteuid() == 0:
        import subprocess

        subprocess.run(['chattr', '-i', str(path)], check=False)
    else:
        path.chmod(0o644)


def test_event_log_made_unwritable_mid_run_is_loud_until_a_reset_is_logged(
        harness, ros_processes, tmp_path) -> None:
    """
    The log file made unwritable while the node runs.

    Outcomes: ERROR at the next /diagnostics already (the log is probed, no event needed), then the
    isolation of gyro_6 not on disk (event_log_failures 1, persist_isolations broken), the ~/reset
    record refused too (2); once writable again, a ~/reset writes its record and the set is OK.
    """
    from diagnostic_msgs.msg import DiagnosticStatus

    from redundant_imu_fdi.core.event_log import isolated_since_reset, read_events

    h = harness
    log = tmp_path / 'events.jsonl'
    proc = ros_processes(_node_args(h, log, persist_isolations='true'))
    h.wait_node(proc)
    h.publish(0, 150)
    assert _set_values_become(h, 5.0, event_log='ok', persist_isolations='on'), _set_status(h)
    _make_unwritable(log)
    try:
        assert _set_values_become(
            h, 5.0, persist_isolations='broken', event_log_failures='0'
        ), _set_status(h)
        st, values = _set_status(h)
        assert st.level == DiagnosticStatus.ERROR and 'is not writable' in values['event_log'], (
            st.message,
            values,
        )
        h.publish(150, 50, silent={5})
        assert h.wait(lambda: len(h.events) >= 1, 5.0), proc.output()[-3000:]
        assert _set_values_become(h, 5.0, event_log_failures='1'), _set_status(h)
        assert _set_status(h)[1]['event_log'].startswith('write failed: ')
        assert _reset(h).success  # the gyros are re-admitted; its record cannot be written
        assert _set_values_become(
            h, 5.0, event_log_failures='2', persist_isolations='broken'
        ), _set_status(h)
    finally:
        _make_writable(log)
    assert _reset(h).success
    assert _set_values_become(
        h, 5.0, event_log='ok', persist_isolations='on', event_log_failures='2'
    ), _set_status(h)
    assert _set_status(h)[0].level != DiagnosticStatus.ERROR
    # the isolation is not on disk: reported above
    assert [r['type'] for r in read_events(log)] == ['reset']
    assert isolated_since_reset(log) == []


def test_dropped_sets_counted_in_the_diagnostics(harness, ros_processes, tmp_path) -> None:
    """
    Gyro_4 sends nothing for sets 150-159 and no gyro sends sets 200-204.

    What an input queue overflow does. Outcome: incomplete_sets >= 10 and missing_sets >= 5
    in the set status (more only if the transport lost samples too: those are counted as well).
    """
    h = harness
    proc = ros_processes(_node_args(h, tmp_path / 'events.jsonl'))
    h.wait_node(proc)
    h.publish(0, 150)
    h.publish(150, 10, silent={3})
    h.publish(160, 40)
    h.publish(205, 45)
    ok = h.wait(lambda: int(_set_status(h)[1].get('incomplete_sets', 0)) >= 10
                and int(_set_status(h)[1].get('missing_sets', 0)) >= 5, 5.0)
    values = _set_status(h)[1]
    assert ok, values
    # slack for samples the transport itself lost on a loaded machine (each is counted)
    assert (
        int(values['incomplete_sets']) <= 10 + 20 and int(values['missing_sets']) <= 5 + 20
    ), values
    assert h.events == []  # 0.2 s and 0.1 s are under sensor_timeout
