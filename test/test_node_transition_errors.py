"""
A transition that raises: the node's state and /diagnostics tell the truth afterwards.

rclpy turns an exception in a transition callback into ERROR, runs on_error and, when that
succeeds, puts the node in unconfigured; it drops the exception. Here fdi_node (in this
process, its rclpy calls failing once where rmw could fail: creating or destroying a
subscription) is driven over ``~/change_state`` by a second node, which also reads
/diagnostics. After the failed transition: ``success: false``, ``~/get_state`` and the
node's own state unconfigured, nothing of the pipeline left (no input subscription, no
pipeline), /diagnostics ERROR with the transition, the exception and the state; and a
configure + activate afterwards runs normally.
"""
from __future__ import annotations

import os
import threading

import pytest
from ros_helpers import ensure_rclpy, wait_until

NAME = f'fdi_transition_errors_{os.getpid()}'


class FailOnce:
    """Wrap a callable: the first call raises ``error``, the later ones go through."""

    def __init__(self, fn, error: Exception) -> None:
        self.fn, self.error, self.calls = fn, error, 0

    def __call__(self, *args, **kwargs):
        self.calls += 1
        if self.calls == 1:
            raise self.error
        return self.fn(*args, **kwargs)


@pytest.fixture
def rig(ros_node):
    from diagnostic_msgs.msg import DiagnosticArray
    from lifecycle_msgs.srv import ChangeState, GetState
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from redundant_imu_fdi.ros.fdi_node import FdiNode

    ensure_rclpy()
    # an explicit threshold (what the design gives the default geometry) spares each
    # configure the design; the pure-Python Monitor spares the numba compile
    overrides = [Parameter('autostart', value=False), Parameter('event_log', value=''),
                 Parameter('calibration_file', value=''), Parameter('fast_io', value=False),
                 Parameter('compiled', value=False), Parameter('threshold', value=24.0)]
    node = FdiNode(parameter_overrides=overrides,
                   cli_args=['--ros-args', '-r', f'__node:={NAME}'])
    driver = ros_node  # the manager and the dashboard
    diag: list = []
    driver.create_subscription(DiagnosticArray, '/diagnostics', diag.append, 100)
    change = driver.create_client(ChangeState, f'/{NAME}/change_state')
    get = driver.create_client(GetState, f'/{NAME}/get_state')
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    ex.add_node(driver)
    thread = threading.Thread(target=ex.spin, daemon=True)
    thread.start()
    assert change.wait_for_service(timeout_sec=20.0) and get.wait_for_service(timeout_sec=20.0)

    def call(client, request):
        fut = client.call_async(request)
        assert wait_until(fut.done, 60.0), f'no answer from {client.srv_name}'
        return fut.result()

    def transition(label: str) -> bool:
        from lifecycle_msgs.msg import Transition
        return call(change, ChangeState.Request(transition=Transition(label=label))).success

    def state() -> str:
        return call(get, GetState.Request()).current_state.label

    def set_status(since: int):
        for arr in reversed(diag[since:]):
            for st in arr.status:
                if st.name == f'{NAME}: gyro set':
                    return st
        return None

    yield node, transition, state, diag, set_status
    ex.shutdown()
    node.destroy_node()


@pytest.mark.parametrize('transition, method, before', [
    ('activate', 'create_subscription', 'inactive'),
    ('deactivate', 'destroy_subscription', 'active'),
])
def test_failed_transition_leaves_the_truth(rig, monkeypatch, transition, method, before):
    from diagnostic_msgs.msg import DiagnosticStatus

    node, change, state, diag, set_status = rig
    assert change('configure')
    if before == 'active':
        assert change('activate')
    assert state() == before
    failing = FailOnce(getattr(node, method), RuntimeError('rmw refused the subscription'))
    monkeypatch.setattr(node, method, failing)
    n = len(diag)

    assert not change(transition)
    assert failing.calls >= 1
    assert state() == 'unconfigured'
    assert node.lifecycle_state == 'unconfigured'
    assert node._pipeline is None and node._policy is None
    assert not [s.topic_name for s in node.subscriptions if s.topic_name.startswith('/gyros/')]
    assert wait_until(lambda: (st := set_status(n)) is not None
                      and st.level == DiagnosticStatus.ERROR, 10.0), set_status(n)
    st = set_status(n)
    values = {kv.key: kv.value for kv in st.values}
    assert values['lifecycle_state'] == 'unconfigured', values
    assert f'{transition} failed: RuntimeError: rmw refused the subscription' in st.message, \
        st.message
    assert 'on_error' in st.message and st.message.startswith('unconfigured: '), st.message

    # and up again, as after any cleanup
    monkeypatch.undo()
    assert change('configure') and change('activate') and state() == 'active'
    assert node.lifecycle_state == 'active' and node._pipeline is not None
    assert [s for s in node.subscriptions if s.topic_name.startswith('/gyros/')]
