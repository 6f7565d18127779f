"""
`redundant-imu-fdi lifecycle get|set|list NODE` and `param list|get|set NODE`: a running node's.

What ``ros2 lifecycle`` and ``ros2 param`` do, for a venv without ros2cli (it is not on PyPI):
rclpy service clients of the node's ~/get_state, ~/change_state, ~/get_available_transitions,
~/list_parameters, ~/get_parameters and ~/set_parameters, on the loopback-only DDS set-up of
redundant_imu_fdi/dds_loopback.py and this shell's ROS_DOMAIN_ID (``source scripts/env.sh``).

Exit codes: 0 done; 1 the node refused (a transition its state has not got, a parameter
value it does not take: its reason on stderr); 2 a bad argument or no answer (no such node
in this domain, no such parameter), one line on stderr.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

from .common import CliError, PROG

#: s to wait for a node's service to appear, then for its answer
DEFAULT_TIMEOUT = 10.0


def add_parsers(sub) -> None:
    lc = sub.add_parser('lifecycle', help="a running node's lifecycle state (ros2 lifecycle)",
                        description='Get or change the lifecycle state of a running node.')
    lc_sub = lc.add_subparsers(dest='action', required=True, metavar='ACTION')
    p = lc_sub.add_parser('get', help='print the state')
    p.add_argument('node')
    p = lc_sub.add_parser('list', help='print the transitions of the current state')
    p.add_argument('node')
    p = lc_sub.add_parser('set', help='request a transition (a label or an id)')
    p.add_argument('node')
    p.add_argument('transition',
                   help='configure, activate, deactivate, cleanup, shutdown or an id')
    for p in lc_sub.choices.values():
        _timeout(p)
    lc.set_defaults(func=run_lifecycle)

    pa = sub.add_parser('param', help="a running node's parameters (ros2 param)",
                        description='List, get or set the parameters of a running node.')
    pa_sub = pa.add_subparsers(dest='action', required=True, metavar='ACTION')
    p = pa_sub.add_parser('list', help='print the parameter names')
    p.add_argument('node')
    p = pa_sub.add_parser('get', help='print a value (YAML, as a parameter file takes it)')
    p.add_argument('node')
    p.add_argument('name')
    p = pa_sub.add_parser('set', help='set a value, read as YAML (as ros2 param set does)')
    p.add_argument('node')
    p.add_argument('name')
    p.add_argument('value', help="e.g. 100.0, true, reliable, '[1.0, 0.0, 0.0]'")
    for p in pa_sub.choices.values():
        _timeout(p)
    pa.set_defaults(func=run_param)


def _timeout(p: argparse.ArgumentParser) -> None:
    p.add_argument('--timeout', type=float, default=DEFAULT_TIMEOUT, metavar='S',
                   help=f'wait this long for the node (default {DEFAULT_TIMEOUT:g} s)')


def node_name(text: str) -> str:
    """Return the node's fully qualified name (a leading / added)."""
    name = text.strip()
    if not name or name == '/':
        raise CliError('NODE: empty node name')
    return name if name.startswith('/') else '/' + name


class ServiceCaller:
    """One rclpy node on a context of its own, calling services of ``node`` and waiting."""

    def __init__(self, node: str, timeout: float) -> None:
        from .. import dds_loopback

        dds_loopback.apply(os.environ)  # before rclpy loads
        import rclpy

        self.target = node
        self.timeout = timeout
        self._rclpy = rclpy
        self._ctx = rclpy.Context()
        rclpy.init(context=self._ctx, args=[])
        self._node = rclpy.create_node(f'redundant_imu_fdi_cli_{os.getpid()}', context=self._ctx,
                                       start_parameter_services=False)
        from rclpy.executors import SingleThreadedExecutor

        self._executor = SingleThreadedExecutor(context=self._ctx)
        self._executor.add_node(self._node)

    def close(self) -> None:
        """Executor, node, context: in this order (an executor left to gc outlives its context)."""
        self._executor.shutdown()
        self._node.destroy_node()
        self._rclpy.shutdown(context=self._ctx)

    def call(self, srv_type, service: str, request):
        """Return the response of ``<node>/<service>``; CliError if it does not answer."""
        name = f'{self.target}/{service}'
        client = self._node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=self.timeout):
                domain = os.environ.get('ROS_DOMAIN_ID', '0')
                raise CliError(
                    f'no node {self.target}: {name} did not appear within {self.timeout:g} s '
                    f'(this shell has ROS_DOMAIN_ID {domain}; the node needs the same: '
                    f'export ROS_DOMAIN_ID={domain} in its shell before it starts)')
            future = client.call_async(request)
            deadline = time.monotonic() + self.timeout
            while not future.done() and time.monotonic() < deadline:
                self._executor.spin_once(timeout_sec=0.05)
            if not future.done():
                raise CliError(f'{name}: no answer within {self.timeout:g} s')
            return future.result()
        finally:
            self._node.destroy_client(client)


def _with_caller(args: argparse.Namespace, work) -> int:
    caller = ServiceCaller(node_name(args.node), args.timeout)
    try:
        return work(caller)
    finally:
        caller.close()


# ------------------------------------------------------------------- lifecycle
def _state(caller: ServiceCaller) -> tuple[int, str]:
    from lifecycle_msgs.srv import GetState

    s = caller.call(GetState, 'get_state', GetState.Request()).current_state
    return s.id, s.label


def _transitions(caller: ServiceCaller) -> list[tuple[int, str]]:
    from lifecycle_msgs.srv import GetAvailableTransitions

    res = caller.call(GetAvailableTransitions, 'get_available_transitions',
                      GetAvailableTransitions.Request())
    return [(t.transition.id, t.transition.label) for t in res.available_transitions]


def run_lifecycle(args: argparse.Namespace) -> int:
    def work(caller: ServiceCaller) -> int:
        if args.action == 'get':
            sid, label = _state(caller)
            print(f'{label} [{sid}]')
            return 0
        if args.action == 'list':
            for tid, label in _transitions(caller):
                print(f'{label} [{tid}]')
            return 0
        return _set_state(caller, args.transition.strip())
    return _with_caller(args, work)


def _set_state(caller: ServiceCaller, transition: str) -> int:
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    if not transition:
        raise CliError('TRANSITION: empty')
    request = ChangeState.Request()
    if transition.isdigit():
        tid = int(transition)
        if tid > 255:
            raise CliError(f'TRANSITION: id {tid} out of range (0..255)')
        request.transition = Transition(id=tid)
    else:
        request.transition = Transition(label=transition)
    ok = caller.call(ChangeState, 'change_state', request).success
    _, label = _state(caller)
    if ok:
        print(f'{transition}: done, {caller.target} is {label}')
        return 0
    valid = ', '.join(f'{name} [{tid}]' for tid, name in _transitions(caller)) or 'none'
    print(f'{PROG} lifecycle: {transition}: refused by {caller.target}, which is {label} '
          f'(transitions from {label}: {valid})', file=sys.stderr)
    return 1


# ------------------------------------------------------------------- parameters
def yaml_text(value: Any) -> str:
    """
    Return ``value`` as one line of YAML flow style (what a parameter file or set takes).

    A string rcl would read as a bool (a bare y, on, ...) is quoted.
    """
    import yaml

    from ..ros.param_files import RCL_BOOLS

    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(yaml_text(v) for v in value) + ']'
    if isinstance(value, str) and value in RCL_BOOLS:
        return f"'{value}'"
    return yaml.safe_dump([value], default_flow_style=True, width=1 << 30).strip()[1:-1]


def parameter_from_text(name: str, text: str):
    """Return the rcl_interfaces Parameter of ``text`` read as YAML (ints among floats: floats)."""
    import yaml
    from rclpy.parameter import Parameter

    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise CliError(f"VALUE: not YAML ({getattr(e, 'problem', None) or e})") from None
    if isinstance(value, list) and value and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value) and any(
            isinstance(v, float) for v in value):
        value = [float(v) for v in value]
    if value is None:
        raise CliError('VALUE: empty or null (quote an empty string: \'""\')')
    try:
        return Parameter(name, value=value).to_parameter_msg()
    except (TypeError, ValueError) as e:
        hint = ''
        if isinstance(value, list) and {bool, str} <= {type(v) for v in value}:
            hint = "; a bare y, n, yes, no, on or off is a bool in YAML: quote it, 'y'"
        raise CliError(f'VALUE: {text!r} is not a ROS parameter value ({e}{hint})') from None


def _get(caller: ServiceCaller, names: list[str]) -> list:
    from rcl_interfaces.srv import GetParameters

    return list(caller.call(GetParameters, 'get_parameters',
                            GetParameters.Request(names=names)).values)


def run_param(args: argparse.Namespace) -> int:
    from rcl_interfaces.msg import ParameterType
    from rcl_interfaces.srv import ListParameters, SetParameters
    from rclpy.parameter import parameter_value_to_python

    def work(caller: ServiceCaller) -> int:
        if args.action == 'list':
            res = caller.call(ListParameters, 'list_parameters', ListParameters.Request())
            for name in sorted(res.result.names):
                print(name)
            return 0
        if args.action == 'get':
            values = _get(caller, [args.name])
            if not values or values[0].type == ParameterType.PARAMETER_NOT_SET:
                raise CliError(f'{caller.target} has no parameter {args.name!r} '
                               f'(param list {caller.target} names them)')
            print(f'{args.name}: {yaml_text(parameter_value_to_python(values[0]))}')
            return 0
        msg = parameter_from_text(args.name, args.value)
        res = caller.call(SetParameters, 'set_parameters', SetParameters.Request(parameters=[msg]))
        result = res.results[0]
        if result.successful:
            now = _get(caller, [args.name])
            shown = yaml_text(parameter_value_to_python(now[0])) if now else args.value
            print(f'{args.name}: {shown} (set)')
            return 0
        reason = ' '.join(result.reason.split()) or 'no reason given'
        print(f'{PROG} param: {args.name}: refused by {caller.target}: {reason}', file=sys.stderr)
        return 1
    return _with_caller(args, work)
