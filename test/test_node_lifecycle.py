"""
fdi_node's lifecycle driven the ros2 way: ``~/change_state`` from another node.

One node process, started with ``autostart: false`` (as the launch file's LifecycleNode
is) and a parameter file whose ``sensor_axes`` has 5 values. Outcomes, in order:

- unconfigured at start: /diagnostics (a plain publisher) says so, WARN;
- configure fails: the node stays unconfigured and /diagnostics is ERROR with the reason
  naming sensor_axes;
- sensor_axes set right (allowed while unconfigured), configure succeeds: inactive, WARN,
  and gyro samples published to it give no ~/fused_imu;
- activate: the samples give ~/fused_imu, and /diagnostics carries the gyro statuses;
- deactivate: samples give nothing; cleanup: unconfigured again;
- configure, activate: ~/fused_imu again, from the rebuilt pipeline (calibrating afresh);
- deactivate, activate, deactivate: the last flush has nothing pending, and succeeds.

The test process publishes the six gyro topics itself (reliable, as the node's
``input_qos: reliable``), stamps going on from phase to phase.
"""
from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest
from redundant_imu_fdi.config import FdiConfig
from ros_helpers import ensure_rclpy, script, wait_until
import yaml

NAME = f'fdi_lifecycle_{os.getpid()}'
FDI = '/' + NAME
RATE = 50.0
STAMP0 = 1_700_000_000.0
GOOD_AXES = [float(v) for row in FdiConfig.defaults().sensor_axes for v in row]


class Driver:
    """
    What a lifecycle manager and a dashboard do.

    change_state / get_state / set_parameters clients, the gyro publishers, ~/fused_imu and
    /diagnostics kept.
    """

    def __init__(self) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from lifecycle_msgs.srv import ChangeState, GetState
        from rcl_interfaces.srv import SetParameters
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import Imu

        ensure_rclpy()
        self.node = rclpy.create_node(f'lifecycle_driver_{os.getpid()}')
        reliable = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                              reliability=ReliabilityPolicy.RELIABLE)
        self.Imu = Imu
        self.pubs = [self.node.create_publisher(Imu, f'/gyros/gyro_{i + 1}', reliable)
                     for i in range(6)]
        self.fused: list = []
        self.diag: list = []
        self.node.create_subscription(Imu, f'{FDI}/fused_imu', self.fused.append, reliable)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)
        self.change = self.node.create_client(ChangeState, f'{FDI}/change_state')
        self.get = self.node.create_client(GetState, f'{FDI}/get_state')
        self.setp = self.node.create_client(SetParameters, f'{FDI}/set_parameters')
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.node)
        self.thread = threading.Thread(target=self.ex.spin, daemon=True)
        self.thread.start()
        self.k = 0  # next sample-set index
        self.rng = np.random.default_rng(12)

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()

    def _on_diag(self, msg) -> None:
        if any(s.name.startswith(NAME + ': ') for s in msg.status):
            self.diag.append(msg)

    wait = staticmethod(wait_until)

    def call(self, client, request, timeout: float = 15.0):
        fut = client.call_async(request)
        assert self.wait(fut.done, timeout), f'no answer from {client.srv_name}'
        return fut.result()

    def transition(self, label: str) -> bool:
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        request = ChangeState.Request(transition=Transition(label=label))
        return self.call(self.change, request).success

    def state(self) -> str:
        from lifecycle_msgs.srv import GetState

        return self.call(self.get, GetState.Request()).current_state.label

    def set_axes(self, axes: list[float]):
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters

        value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=axes)
        p = Parameter(name='sensor_axes', value=value)
        return self.call(self.setp, SetParameters.Request(parameters=[p])).results[0]

    def publish(self, n: int, pace: float = 0.004) -> None:
        msg = self.Imu()
        for _ in range(n):
            sec, nsec = divmod(int(round((STAMP0 + self.k / RATE) * 1e9)), 1_000_000_000)
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
            for pub in self.pubs:
                msg.angular_velocity.x = float(self.rng.normal(0.0, 4.8481e-6))
                pub.publish(msg)
            self.k += 1
            time.sleep(pace)

    def set_status(self, since: int = 0):
        """Return the node's last 'gyro set' status after diag[since:] (None if none)."""
        for arr in reversed(self.diag[since:]):
            for st in arr.status:
                if st.name == f'{NAME}: gyro set':
                    return st
        return None

    def set_status_becomes(self, pred, since: int = 0, timeout: float = 5.0):
        ok = self.wait(lambda: (st := self.set_status(since)) is not None and pred(st), timeout)
        return ok, self.set_status(since)


@pytest.fixture
def driver():
    d = Driver()
    yield d
    d.close()


def _values(st) -> dict[str, str]:
    return {kv.key: kv.value for kv in st.values}


def _state(st) -> str:
    """Return the lifecycle_state of a not-active node's status ("" while active)."""
    return _values(st).get('lifecycle_state', '')


def test_configure_activate_deactivate_cleanup_reconfigure_through_change_state(
        driver, ros_processes, tmp_path):
    from diagnostic_msgs.msg import DiagnosticStatus

    d = driver
    params = tmp_path / 'bad_axes.yaml'
    params.write_text(yaml.safe_dump({'/**': {'ros__parameters': {
        'autostart': False, 'sensor_axes': GOOD_AXES[:5], 'calibration_time': 1.0,
        'input_qos': 'reliable', 'event_log': '', 'calibration_file': '', 'sync_wait': 0.5,
        'sensor_timeout': 2.0, 'stale_timeout': 5.0}}}))
    proc = ros_processes([script('fdi_node'), '--ros-args', '-r', f'__node:={NAME}',
                          '--params-file', str(params)])
    # both services: a request sent before its server is discovered is lost
    assert d.change.wait_for_service(timeout_sec=30.0), proc.output()[-3000:]
    assert d.get.wait_for_service(timeout_sec=30.0), proc.output()[-3000:]

    # unconfigured, and /diagnostics says so (the periodic array of a plain publisher)
    ok, st = d.set_status_becomes(lambda s: _state(s) == 'unconfigured', timeout=10.0)
    assert ok, (st, proc.output()[-3000:])
    assert st.level == DiagnosticStatus.WARN and d.state() == 'unconfigured'

    # a configure failure leaves it unconfigured, the reason on /diagnostics
    n = len(d.diag)
    assert not d.transition('configure')
    assert d.state() == 'unconfigured'
    ok, st = d.set_status_becomes(lambda s: s.level == DiagnosticStatus.ERROR, since=n)
    assert ok, st
    assert 'configure failed: sensor_axes:' in st.message, st.message
    assert '3 per sensor' in st.message, st.message
    assert _values(st)['lifecycle_state'] == 'unconfigured'

    # fixed while unconfigured: configure -> inactive, nothing fused from samples
    assert d.set_axes(GOOD_AXES).successful
    n = len(d.diag)
    assert d.transition('configure') and d.state() == 'inactive'
    ok, st = d.set_status_becomes(lambda s: _state(s) == 'inactive', since=n)
    assert ok and st.level == DiagnosticStatus.WARN, st
    d.publish(25)
    time.sleep(1.0)
    assert d.fused == []

    # activate: samples in, fused out, gyro statuses on /diagnostics
    assert d.transition('activate') and d.state() == 'active'
    d.publish(50)
    assert d.wait(lambda: len(d.fused) >= 45, 10.0), (len(d.fused), proc.output()[-3000:])
    n = len(d.diag)
    gyro_1 = f'{NAME}: gyro_1'
    assert d.wait(lambda: any(s.name == gyro_1 for a in d.diag[n:] for s in a.status), 5.0)
    first_run = len(d.fused)

    # deactivate: nothing published from further samples
    assert d.transition('deactivate') and d.state() == 'inactive'
    time.sleep(0.3)
    n_fused = len(d.fused)
    assert n_fused >= first_run  # the flush at deactivate may add the sets still pending
    d.publish(25)
    time.sleep(1.0)
    assert len(d.fused) == n_fused
    ok, st = d.set_status_becomes(lambda s: _state(s) == 'inactive')
    assert ok, st

    # cleanup: unconfigured, no error
    assert d.transition('cleanup') and d.state() == 'unconfigured'
    ok, st = d.set_status_becomes(lambda s: _state(s) == 'unconfigured')
    assert ok and st.level == DiagnosticStatus.WARN and 'error' not in _values(st), st

    # and up again: a fresh pipeline (calibrating), fused output flowing
    assert d.transition('configure') and d.transition('activate') and d.state() == 'active'
    n = len(d.diag)
    d.publish(50)
    assert d.wait(lambda: len(d.fused) >= n_fused + 45, 10.0), \
        (len(d.fused) - n_fused, proc.output()[-3000:])
    ok, st = d.set_status_becomes(lambda s: 'mode' in _values(s), since=n)
    assert ok and _values(st)['mode'] in ('calibrating', 'monitoring'), st
    assert int(_values(st)['epochs']) <= 50  # counted from the new configure

    # deactivate twice over: the second flush has nothing pending (it once raised)
    assert d.transition('deactivate') and d.transition('activate') and d.transition('deactivate')
    assert d.state() == 'inactive'
    assert proc.poll() is None
    assert 'flush failed' not in proc.output()
