"""
Every ``~/change_state`` request from every primary state, from another process.

Three fdi_node processes (``autostart: false``), driven by this test process over DDS as a
lifecycle manager (or ``ros2 lifecycle set``) would. From each primary state (unconfigured,
inactive, active, finalized) every request the state has not got is sent, by label
(configure, cleanup, activate, deactivate, shutdown and one that does not exist) and by id
(every lifecycle_msgs/Transition id, rcl's internal ones, ids that do not exist). Each
must answer ``success: false``, leave ``~/get_state`` where it was, keep the process alive,
and log a WARN naming the state and the transition. The valid transitions move the node on
(shutdown from each of the three states, one process each, as it is final).
"""
from __future__ import annotations

import os
import threading

import pytest
from ros_helpers import ensure_rclpy, script, wait_until
import yaml

PID = os.getpid()
LABELS = ['configure', 'cleanup', 'activate', 'deactivate', 'shutdown', 'no_such_transition']
IDS = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 30, 31, 41, 52, 60, 62, 99, 255]
#: what rcl offers from each primary state: label -> id
VALID = {
    'unconfigured': {'configure': 1, 'shutdown': 5},
    'inactive': {'cleanup': 2, 'activate': 3, 'shutdown': 6},
    'active': {'deactivate': 4, 'shutdown': 7},
    'finalized': {},
}


class Manager:
    """change_state / get_state clients for several nodes, spun on a thread of their own."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        ensure_rclpy()
        self.node = rclpy.create_node(f'lifecycle_manager_{PID}')
        self.clients: dict[str, tuple] = {}
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.node)
        self.thread = threading.Thread(target=self.ex.spin, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()

    def add(self, name: str) -> None:
        from lifecycle_msgs.srv import ChangeState, GetState

        self.clients[name] = (self.node.create_client(ChangeState, f'/{name}/change_state'),
                              self.node.create_client(GetState, f'/{name}/get_state'))

    def _call(self, client, request):
        fut = client.call_async(request)
        assert wait_until(fut.done, 15.0), f'no answer from {client.srv_name}'
        return fut.result()

    def change(self, name: str, label: str = '', transition_id: int = 0) -> bool:
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        request = ChangeState.Request(transition=Transition(id=transition_id, label=label))
        return self._call(self.clients[name][0], request).success

    def state(self, name: str) -> str:
        from lifecycle_msgs.srv import GetState

        return self._call(self.clients[name][1], GetState.Request()).current_state.label

    def answers(self, name: str, tries: int = 4) -> bool:
        """
        Return whether ``~/get_state`` answers one of ``tries`` requests (15 s each).

        A service found by wait_for_service may still drop the first request, or its response,
        while discovery of the other direction is under way (a loaded machine: seconds); a
        get_state changes nothing, so asking again is safe.
        """
        from lifecycle_msgs.srv import GetState

        client = self.clients[name][1]
        return any(wait_until(client.call_async(GetState.Request()).done, 15.0)
                   for _ in range(tries))


@pytest.fixture
def manager():
    m = Manager()
    yield m
    m.close()


def _start(ros_processes, tmp_path, name: str):
    params = tmp_path / f'{name}.yaml'
    params.write_text(yaml.safe_dump({'/**': {'ros__parameters': {
        'autostart': False, 'event_log': '', 'calibration_file': ''}}}))
    return ros_processes([script('fdi_node'), '--ros-args', '-r', f'__node:={name}',
                          '--params-file', str(params)])


def _warned(output: str, state: str, token: str) -> bool:
    """Return whether a WARN line of the guard names ``token`` (the transition) and ``state``."""
    return any('[WARN]' in line and 'change_state: transition ' in line and token in line
               and f"is not valid from state '{state}'" in line
               for line in output.splitlines())


def _refuse_all_invalid(m: Manager, proc, name: str, state: str) -> None:
    """Send every request ``state`` has not got; each refused, nothing changed, WARNs logged."""
    valid = VALID[state]
    tokens = []
    for label in LABELS:
        if label in valid:
            continue
        assert not m.change(name, label=label), (state, label)
        assert m.state(name) == state, (state, label)
        tokens.append(f"transition '{label}' is not valid")
    for tid in IDS:
        if tid in valid.values():
            continue
        assert not m.change(name, transition_id=tid), (state, tid)
        assert m.state(name) == state, (state, tid)
        tokens.append(f'(id {tid})' if tid not in (9, 99, 255) else f'id {tid} (no such')
    assert proc.poll() is None, proc.output()[-3000:]
    assert wait_until(lambda: all(_warned(proc.output(), state, t) for t in tokens), 5.0), \
        ([t for t in tokens if not _warned(proc.output(), state, t)], proc.output()[-3000:])


def test_every_transition_from_every_primary_state(manager, ros_processes, tmp_path):
    m = manager
    names = {k: f'fdi_lc_{k}_{PID}' for k in ('main', 'from_unconfigured', 'from_inactive')}
    procs = {k: _start(ros_processes, tmp_path, n) for k, n in names.items()}
    for n in names.values():
        m.add(n)
    # both services of each node, then one get_state answered: a request sent before its
    # server (or the response's reader) is discovered is lost
    for k, n in names.items():
        for client in m.clients[n]:
            assert client.wait_for_service(timeout_sec=60.0), procs[k].output()[-3000:]
        assert m.answers(n), procs[k].output()[-3000:]
    main, proc = names['main'], procs['main']

    assert m.state(main) == 'unconfigured'
    _refuse_all_invalid(m, proc, main, 'unconfigured')
    assert m.change(main, label='configure') and m.state(main) == 'inactive'
    # the second configure (it once raised inside rclpy and ended the process)
    assert not m.change(main, label='configure')
    assert not m.change(main, transition_id=1)
    assert m.state(main) == 'inactive' and proc.poll() is None

    _refuse_all_invalid(m, proc, main, 'inactive')
    assert m.change(main, transition_id=2) and m.state(main) == 'unconfigured'  # cleanup by id
    assert m.change(main, transition_id=1) and m.state(main) == 'inactive'  # configure by id
    assert m.change(main, label='activate') and m.state(main) == 'active'

    _refuse_all_invalid(m, proc, main, 'active')
    assert m.change(main, label='deactivate') and m.state(main) == 'inactive'
    assert m.change(main, transition_id=3) and m.state(main) == 'active'  # activate by id
    assert m.change(main, label='shutdown') and m.state(main) == 'finalized'

    _refuse_all_invalid(m, proc, main, 'finalized')

    # shutdown from the two other states, by id
    n = names['from_unconfigured']
    assert m.change(n, transition_id=5) and m.state(n) == 'finalized'
    n = names['from_inactive']
    assert m.change(n, label='configure') and m.change(n, transition_id=6)
    assert m.state(n) == 'finalized'
    for k, proc in procs.items():
        assert proc.poll() is None, (k, proc.output()[-3000:])
        assert 'Traceback' not in proc.output(), (k, proc.output()[-3000:])
