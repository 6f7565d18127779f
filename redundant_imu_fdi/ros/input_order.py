"""
Input messages of several topics, taken from their queues, handed on in arrival order.

Why: the input thread (fast_io.InputLoop) used to take one message per subscription per
round. When the node was behind, a topic with a long backlog served old samples while a
topic with a short queue (a gyro just back from a silence) served fresh ones; judged against
the others' old stamps the fresh gyro was more than the sync window ahead for longer than
clock_isolation_time, and the assembler isolated a healthy gyro, reason "clock"
(core/assembly.py rule 2). The clock rule is right; the order was wrong.

The key is the DDS arrival time at this node (message info ``received_timestamp``, ns), not
the header stamp: it restores the order the samples had with the node not behind (what the
offline pipeline replays from a bag's log times), whatever the sensors' clocks say. Sorting
by header stamp moved a gyro with a bad clock against the others (ahead: after them, behind:
before them) and changed when the clock rule isolated it (test_node_clock). Messages with no
arrival time (key 0 or None: an rmw that gives none) keep take order, never held.

:class:`ArrivalOrder` is the drain-and-order step, plain Python: the loop takes up to a bound
of messages per topic per pass, ``add``s them, and ``release`` gives back those safe to
dispatch, sorted by key (stable: equal keys keep take order). Rules:

- Horizon: a topic that gave the bound this pass may have earlier arrivals still queued;
  items later than the last key of such a topic are held to the next pass (the loop then
  takes again without waiting). A topic whose queue ran empty holds nothing back.
- A topic's own order is never changed. Its keys going back (the system clock stepped
  back) are a barrier: that item and the topic's later ones wait until every other topic
  has run empty or reached a barrier too, then a new segment starts.
"""
from __future__ import annotations

import math
from typing import Any


class ArrivalOrder:
    """
    The drain-and-order state of ``n`` topics (indices 0..n-1).

    Per pass: ``begin()``, ``add(j, key, item)`` for each taken item (False: stop taking
    from topic j this pass, it reached a barrier), ``empty(j)`` when topic j's queue ran out,
    then ``release()`` -> (items in dispatch order as (j, item), more: take again now).
    """

    def __init__(self, n: int) -> None:
        self._n = n
        self._last = [-math.inf] * n  # last key of the topic in the current segment
        self._blocked: list[tuple | None] = [None] * n  # the item past a topic's barrier
        self._open = [False] * n  # gave the bound this pass: more may be queued
        self._pending: list[tuple[float, int, int, Any]] = []  # (key, seq, j, item)
        self._first: list[tuple[int, Any]] = []  # no key, this pass
        self._seq = 0

    def blocked(self, j: int) -> bool:
        """Topic j is past a barrier: take nothing from it until a release unblocks it."""
        return self._blocked[j] is not None

    def begin(self) -> None:
        """Start a pass: every topic not blocked may give the bound."""
        blocked = self._blocked
        self._open = [b is None for b in blocked]

    def empty(self, j: int) -> None:
        """Topic j's queue ran out this pass: it holds nothing back."""
        self._open[j] = False

    def add(self, j: int, key: float | int | None, item: Any) -> bool:
        """Take one item of topic j; False when it is past a barrier (take no more of j)."""
        if not key:  # None or 0: no arrival time, never held
            self._first.append((j, item))
            return True
        self._seq += 1
        if key < self._last[j]:  # back in its own time: a barrier
            self._blocked[j] = (key, self._seq, j, item)
            self._open[j] = False
            return False
        self._last[j] = key
        self._pending.append((key, self._seq, j, item))
        return True

    def release(self) -> tuple[list[tuple[int, Any]], bool]:
        """
        Return (the items safe to hand on, in order; whether to take again before waiting).

        Safe: key <= the horizon, min over open topics of their last key (inf if none).
        With no open topic left, the barriers fall: their items start the next segment.
        """
        out, self._first = self._first, []
        horizon = math.inf
        for j in range(self._n):
            if self._open[j] and self._last[j] < horizon:
                horizon = self._last[j]
        pending = self._pending
        if len(pending) > 1:
            pending.sort()  # (key, seq): seq is unique, items are never compared
        if horizon == math.inf:
            out.extend((e[2], e[3]) for e in pending)
            self._pending = []
            more = False
            for j, b in enumerate(self._blocked):
                if b is not None:  # a new segment for topic j
                    self._blocked[j] = None
                    self._last[j] = b[0]
                    self._pending.append(b)
                    more = True
            return out, more
        k = 0
        while k < len(pending) and pending[k][0] <= horizon:
            k += 1
        out.extend((e[2], e[3]) for e in pending[:k])
        del pending[:k]
        return out, True
