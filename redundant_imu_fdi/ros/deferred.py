"""
Work the data path hands to the executor thread: the node's log lines and /diagnostics arrays.

Why: on the input thread each costs more than an epoch. Measured on this machine (CPU of the
thread): an rclpy log line ~1 ms (stdout and /rosout), a DiagnosticArray of 13 statuses built
and published ~1.2 ms, against ~0.12 ms for a whole 1 kHz sample-set. An isolation brings
both: the WARN flip of the epoch before the deciding one publishes /diagnostics at once, so the
deciding sample waited behind them, and the isolation's own line and array held up the sets
after it. What the data path decides stays there (the statuses are computed in its epoch, so
an array shows the flags of that epoch); only the building, publishing and logging move.

:class:`DeferredWork` is a FIFO of calls, ROS-free: :meth:`defer` from any thread (one
``deque.append`` and the wake-up), :meth:`run` on the one thread that owns the work (the
node's executor, woken by a guard condition). The calls run in the order they were deferred;
whoever publishes /diagnostics itself runs the queue first, so an older array never follows a
newer one.
"""
from __future__ import annotations

from collections import deque
from typing import Any, Callable

#: Calls held at most (an executor that does not spin); beyond, the oldest are dropped, counted.
MAX_PENDING = 10_000


class DeferredWork:
    """
    Calls deferred from the data path, run in order by their owner thread.

    ``wake()`` is called after each :meth:`defer` (the node: its guard condition's trigger);
    ``on_error(text)`` gets a call that raised (it never stops the queue).
    """

    def __init__(self, wake: Callable[[], None] | None = None,
                 on_error: Callable[[str], None] | None = None,
                 max_pending: int = MAX_PENDING) -> None:
        self._queue: deque = deque()
        self._wake = wake
        self._on_error = on_error
        self._max = int(max_pending)
        #: calls dropped because MAX_PENDING were already waiting
        self.dropped = 0

    def defer(self, fn: Callable[..., Any], *args: Any) -> None:
        """Queue ``fn(*args)`` for the owner thread and wake it."""
        q = self._queue
        if len(q) >= self._max:
            q.popleft()
            self.dropped += 1
        q.append((fn, args))
        if self._wake is not None:
            self._wake()

    def run(self) -> int:
        """Run every queued call, oldest first (the owner thread); returns how many ran."""
        q, n = self._queue, 0
        while True:
            try:
                fn, args = q.popleft()
            except IndexError:
                return n
            n += 1
            try:
                fn(*args)
            except Exception as e:  # noqa: BLE001 - one bad call never stops the others
                if self._on_error is not None:
                    self._on_error(f'{getattr(fn, "__name__", fn)}: {type(e).__name__}: {e}')

    def __len__(self) -> int:
        return len(self._queue)
