"""
The node's services ``~/reset`` and ``~/calibrate`` (std_srvs/Trigger), configured only.

``~/reset`` re-admits every sensor, calibrates again and appends a reset record to the event
log; ``~/calibrate`` calibrates again with the sensors active now and re-admits none. Both cover
gyros and accelerometers (FdiSession.reset / recalibrate), run under the node's state lock (the
input thread pushes under it) and publish /diagnostics at once.
"""
from __future__ import annotations

from collections.abc import Callable
import threading
from typing import Any

from std_srvs.srv import Trigger

from ..session import FdiSession


class NodeServices:
    """The two Trigger services of one configuration, on ``node``."""

    def __init__(self, node: Any, session: Callable[[], FdiSession | None],
                 lock: threading.Lock, publish_diagnostics: Callable[[], None]) -> None:
        """``session()``: the running session, None once it is dropped."""
        self._node = node
        self._session = session
        self._lock = lock
        self._publish_diagnostics = publish_diagnostics
        self._services = [
            node.create_service(Trigger, '~/reset', self._answer(lambda s: s.reset())),
            node.create_service(Trigger, '~/calibrate', self._answer(lambda s: s.recalibrate())),
        ]

    def _answer(self, action: Callable[[FdiSession], str]):
        """Return the service callback that runs ``action`` (its text is the response's)."""
        def callback(request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
            with self._lock:
                session = self._session()
                if session is None:
                    response.success, response.message = False, 'not configured'
                    return response
                response.message = action(session)
                self._publish_diagnostics()
                response.success = True
                return response
        return callback

    def destroy(self) -> None:
        """Destroy both services (cleanup, a failed transition)."""
        for srv in self._services:
            self._node.destroy_service(srv)
        self._services = []
