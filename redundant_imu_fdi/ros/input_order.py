"""
Input messages of several topics, taken from their queues, handed on in header stamp order.

Why: the input thread (fast_io.InputLoop) used to take one message per subscription per
round. When the node was behind, a topic with a long backlog served old samples while a
topic with a short queue (a gyro just back from a silence) served fresh ones; judged against
the others' old stamps the fresh gyro was more than the sync window ahead for longer than
clock_isolation_time, and the assembler isolated a healthy gyro, reason "clock"
(core/assembly.py rule 2). The clock rule is right; the order was wrong.

:class:`StampOrder` is the drain-and-order step, plain Python: the loop takes up to a bound
of messages per topic per pass, ``add``s them, and ``release`` gives back those safe to
dispatch, sorted by stamp (stable: equal stamps keep take order). Rules:

- Horizon: a topic that gave the bound this pass may have older samples still queued; items
  newer than the last stamp of such a topic are held to the next pass (the loop then takes
  again without waiting). A topic whose queue ran empty does not hold anything back.
- A topic's own order is never changed. Its stamps going back (a looped bag, a reset sim
  clock, an out-of-order sample) are a barrier: that item and the topic's later ones wait
  until every other topic has run empty or reached a barrier too, then a new segment
  starts. A whole-set jump back is thus handed on as all old samples, then all new ones,
  and the assembler sees one time jump, as it would with no backlog.
- Unstamped items (std_msgs/Float64, stamped on arrival by the callback; stamp 0, an unset
  header; bytes whose stamp cannot be read) are never held: they go first in each release,
  in take order, so the arrival stamp they get is as close to their arrival as possible.
"""
from __future__ import annotations

import math
from typing import Any


class StampOrder:
    """
    The drain-and-order state of ``n`` topics (indices 0..n-1).

    Per pass: ``begin()``, ``add(j, stamp, item)`` for each taken item (False: stop taking
    from topic j this pass, it reached a barrier), ``empty(j)`` when topic j's queue ran out,
    then ``release()`` -> (items in dispatch order as (j, item), more: take again now).
    """

    def __init__(self, n: int) -> None:
        self._n = n
        self._last = [-math.inf] * n  # last stamp of the topic in the current segment
        self._blocked: list[tuple | None] = [None] * n  # the item past a topic's barrier
        self._open = [False] * n  # gave the bound this pass: more may be queued
        self._pending: list[tuple[float, int, int, Any]] = []  # (stamp, seq, j, item)
        self._first: list[tuple[int, Any]] = []  # unstamped, this pass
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

    def add(self, j: int, stamp: float | None, item: Any) -> bool:
        """Take one item of topic j; False when it is past a barrier (take no more of j)."""
        if not stamp:  # None (no header, unreadable) or 0 (unset): never held
            self._first.append((j, item))
            return True
        self._seq += 1
        if stamp < self._last[j]:  # back in its own time: a barrier
            self._blocked[j] = (stamp, self._seq, j, item)
            self._open[j] = False
            return False
        self._last[j] = stamp
        self._pending.append((stamp, self._seq, j, item))
        return True

    def release(self) -> tuple[list[tuple[int, Any]], bool]:
        """
        Return (the items safe to hand on, in order; whether to take again before waiting).

        Safe: stamp <= the horizon, min over open topics of their last stamp (inf if none).
        With no open topic left, the barriers fall: their items start the next segment.
        """
        out, self._first = self._first, []
        horizon = math.inf
        for j in range(self._n):
            if self._open[j] and self._last[j] < horizon:
                horizon = self._last[j]
        pending = self._pending
        if len(pending) > 1:
            pending.sort()  # (stamp, seq): seq is unique, items are never compared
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
