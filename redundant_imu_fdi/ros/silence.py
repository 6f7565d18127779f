"""
Node-clock silence per channel, for the STALE status of /diagnostics (ROS-free).

A channel with a message since the last tick is not silent, whatever the time since the tick
before: silence is judged by the count of messages at each tick, not by stamps (a channel's
stamps may be another time base than the node clock).
"""
from __future__ import annotations

from collections.abc import Sequence
import math


class SilenceWatch:
    """The message counts at the last tick, and the node-clock time of the tick that saw one."""

    def __init__(self) -> None:
        self._seen: list[int] = []  # messages per channel at the last tick
        self._seen_at: list[float] = []  # node clock of the tick that saw a new message
        self._ever: list[bool] = []  # a message ever seen
        self._stale = b''  # the stale flags of the last tick

    def start(self, received: Sequence[int], now: float) -> None:
        """Start watching (activate): every channel counts as heard ``now``."""
        self._seen = list(received)
        self._seen_at = [now] * len(received)
        self._ever = [n > 0 for n in received]
        self._stale = b''

    def tick(self, received: Sequence[int], now: float, timeout: float) -> bool:
        """
        Take the counts at a tick; True when the stale flags changed.

        A channel is stale when it never had a message, or none for more than ``timeout`` s.
        """
        stale = bytearray()
        for i, n in enumerate(received):
            if n != self._seen[i]:
                self._seen[i] = n
                self._seen_at[i] = now
                self._ever[i] = True
            stale.append(not self._ever[i] or now - self._seen_at[i] > timeout)
        changed = bytes(stale) != self._stale
        self._stale = bytes(stale)
        return changed

    def silent_for(self, received: Sequence[int], now: float) -> list[float]:
        """
        Node-clock s since each channel's last message.

        0 if one came since the last tick, inf if none ever did.
        """
        return [0.0 if n != self._seen[i] else now - self._seen_at[i] if self._ever[i]
                else math.inf for i, n in enumerate(received)]
