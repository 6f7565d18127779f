"""
A ``~/change_state`` that refuses a transition the current state does not have, and lives.

rclpy's lifecycle service looks a request's label up among the current state's transitions
(an unknown label: ``success: false``), but hands a request by id straight to rcl, which
raises ``RCLError: Transition is not registered`` inside the service callback for an id the
state has not got (a second CONFIGURE, an id that does not exist): the executor re-raises
it and the process dies. :func:`guard_change_state` puts a check in front of rclpy's
handler: a transition the state machine does not offer from the current state is answered
``success: false`` with a WARN naming the state and the transition, and nothing changes.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

#: lifecycle_msgs/Transition ids -> their names (the primary ones and rcl's internal ones)
TRANSITION_NAMES = {
    0: 'create', 1: 'configure', 2: 'cleanup', 3: 'activate', 4: 'deactivate',
    5: 'unconfigured_shutdown', 6: 'inactive_shutdown', 7: 'active_shutdown', 8: 'destroy',
    10: 'on_configure_success', 11: 'on_configure_failure', 12: 'on_configure_error',
    20: 'on_cleanup_success', 21: 'on_cleanup_failure', 22: 'on_cleanup_error',
    30: 'on_activate_success', 31: 'on_activate_failure', 32: 'on_activate_error',
    40: 'on_deactivate_success', 41: 'on_deactivate_failure', 42: 'on_deactivate_error',
    50: 'on_shutdown_success', 51: 'on_shutdown_failure', 52: 'on_shutdown_error',
    60: 'on_error_success', 61: 'on_error_failure', 62: 'on_error_error',
}

#: one of the state machine's available_transitions: (id, label, start id, start label,
#: goal id, goal label)
Transition = tuple[int, str, int, str, int, str]


def resolve(available: Sequence[Transition], state: str, transition_id: int,
            label: str) -> tuple[int | None, str]:
    """
    Return ``(id, '')`` of the requested transition if ``state`` offers it, else ``(None, why)``.

    As rclpy reads a ChangeState request: the label when one is given, else the id.
    """
    offered = {t[0]: t[1] for t in available}
    if label:
        for tid, name in offered.items():
            if name == label:
                return tid, ''
        what = f'{label!r}'
    elif transition_id in offered:
        return transition_id, ''
    elif transition_id in TRANSITION_NAMES:
        what = f'{TRANSITION_NAMES[transition_id]!r} (id {transition_id})'
    else:
        what = f'id {transition_id} (no such transition)'
    valid = ', '.join(f'{name} (id {tid})' for tid, name in offered.items()) or 'none'
    return None, (f'change_state: transition {what} is not valid from state {state!r} '
                  f'(valid there: {valid}); state unchanged')


def guard_change_state(node: Any, warn: Callable[[str], None]) -> None:
    """
    Put :func:`resolve` in front of rclpy's ``~/change_state`` handler of ``node``.

    ``warn`` gets the refusal. A transition that rcl still refuses (RCLError; the check makes
    that a race at most) is answered the same way, never raised into the executor.
    """
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

    service = getattr(node, '_service_change_state', None)
    if service is None:  # enable_communication_interface=False: no service to guard
        return
    handler = service.callback  # rclpy's LifecycleNodeMixin.__on_change_state
    machine = node._state_machine

    def change_state(request, response):
        state = machine.current_state[1]
        tid, why = resolve(machine.available_transitions, state, request.transition.id,
                           request.transition.label)
        if tid is None:
            warn(why)
            response.success = False
            return response
        request.transition.id, request.transition.label = tid, ''
        try:
            return handler(request, response)
        except _rclpy.RCLError as e:
            warn(f'change_state: transition id {tid} refused by rcl from state {state!r} '
                 f"({' '.join(str(e).split())}); state {machine.current_state[1]!r}")
            response.success = False
            return response

    service.callback = change_state
