"""
The node's input subscriptions while active: one per topic, each sample to FdiSession.push.

A topic may carry several channels (two 3-axis IMUs as six gyros; an IMU's accelerometers in
``linear_acceleration``): one subscription, one call per channel, in channel order
(inputs.channel_groups). With ``fast_io`` the input thread (fast_io.InputLoop) takes raw CDR and
the callback reads stamp and value at their offsets (fast_io.raw_input_callback): at 1000 Hz on
six topics, building a message object per sample is most of the node's time. Bytes of another
layout are deserialized and go the message path; bytes that do not deserialize are counted
(bad_messages) and dropped. Without it, plain rclpy subscriptions on the executor, under the
state lock, an exception counted (``internal_errors``), never raised into the executor.
"""
from __future__ import annotations

import threading
from typing import Any

from rclpy.serialization import deserialize_message

from . import conversions as conv
from . import fast_io
from .inputs import channel_groups, input_qos, message_callback
from ..session import FdiSession


class NodeInputs:
    """The input thread (fast_io) and the plain subscriptions of ``node``."""

    def __init__(self, node: Any, lock: threading.Lock) -> None:
        self._node = node
        self._lock = lock
        #: the inputs with fast_io, taken on an input thread of their own
        self.loop = fast_io.InputLoop(node, lock)
        self._subs: list = []  # the inputs without fast_io (plain subscriptions)
        self._session: FdiSession | None = None  # whose builds the input thread runs

    @property
    def errors(self) -> int:
        """Exceptions the input thread caught (internal_errors)."""
        return self.loop.errors

    def is_current(self) -> bool:
        """Tell whether the caller runs on the input thread."""
        return self.loop.is_current()

    def subscribe(self, cfg, session: FdiSession) -> None:
        """Subscribe to every input topic of ``cfg`` and start the input thread (activate)."""
        node = self._node
        qos = input_qos(cfg.input_qos, cfg.sample_rate)
        clock = node.get_clock()
        process = session.push
        for topic, kind, channels in channel_groups(cfg):
            msgtype = conv.INPUT_TYPES[kind]
            if cfg.fast_io:  # raw CDR, taken by the input thread
                def decode(data, k=kind):
                    return self._decode(session, data, k)
                cb = fast_io.raw_input_callback(kind, channels, process, decode, clock)
                self.loop.subscribe(msgtype, topic, cb, qos)
            else:  # plain rclpy: the executor takes them
                cb = self._guarded(session, message_callback(kind, channels, process, clock))
                self._subs.append(node.create_subscription(msgtype, topic, cb, qos))
        if cfg.fast_io:
            # the sets built ahead run when the input thread has nothing waiting
            session.idle_builds = True
            self.loop.idle = session.idle_step
            self._session = session
        self.loop.start()  # nothing to start without fast_io

    def unsubscribe(self) -> None:
        """Stop the input thread and destroy every input subscription (deactivate)."""
        for sub in self.loop.clear() + self._subs:  # the input thread has ended
            self._node.destroy_subscription(sub)
        self._subs = []
        self.loop.idle = None
        if self._session is not None:  # builds after the sets again (the session may go on)
            self._session.idle_builds = False
            self._session = None

    def stop(self) -> None:
        """Stop the input thread (the node is destroyed)."""
        self.loop.stop()

    @staticmethod
    def _decode(session: FdiSession, data: bytes, kind: str):
        """Return the message of bytes the raw reader did not take, or None (counted, logged)."""
        try:
            return deserialize_message(data, conv.INPUT_TYPES[kind])
        except Exception as e:  # noqa: BLE001 - a bad message never reaches the executor
            session.bad_message(f'undecodable {kind} message ({len(data)} bytes) dropped: '
                                f'{type(e).__name__}: {e}')
            return None

    def _guarded(self, session: FdiSession, callback):
        """Return ``callback`` under the state lock, an exception counted, never raised."""
        lock = self._lock

        def run(msg):
            with lock:
                try:
                    callback(msg)
                except Exception as e:  # noqa: BLE001
                    session.input_error(f'input callback: {type(e).__name__}: {e}')
        return run
