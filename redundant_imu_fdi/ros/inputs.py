"""The input side of fdi_node and of the relay, written once: QoS, one subscription per
topic, the raw readers' callback, and InputLoop, the thread that takes the inputs.

Why a thread of its own (issue 5): rclpy's executor rebuilds its wait set over every
entity of the node (lifecycle and parameter services, timers, QoS event handlers) at each
wake-up. At 1000 Hz on six topics that rebuild was three quarters of the node's samples
under py-spy, and the node's CPU share 0.86 of a core. InputLoop waits on the input
subscriptions alone; the executor keeps timers, services and parameters, and never sees
the input subscriptions (InputGroup). Both threads change the node's state under one
lock, so a reset or a parameter change never lands in the middle of an epoch.
"""
from __future__ import annotations

import gc
import math
import os
import sys
import threading
from contextlib import ExitStack
from typing import Callable

from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

from ..config import FdiConfig
from . import conversions as conv

#: sensor_data (best effort, volatile) with a queue of at least 100 (input_qos makes it
#: QUEUE_SECONDS of samples). The node can be descheduled on a loaded machine, and
#: sensor_data's keep-last 5 then lost samples at 1000 Hz (make bench). Depth is the
#: subscriber's alone: no QoS mismatch.
SENSOR_INPUT_QOS = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                              reliability=ReliabilityPolicy.BEST_EFFORT,
                              durability=DurabilityPolicy.VOLATILE)
RELIABLE_INPUT_QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE)
#: Raw (CDR) input subscriptions read at fixed offsets; FDI_NODE_RAW_INPUTS=0 restores
#: message objects (for comparison).
RAW_INPUTS = os.environ.get("FDI_NODE_RAW_INPUTS", "1") != "0"
#: Rounds over the subscriptions per lock hold: the executor thread (a reset, a timer)
#: waits at most this many rounds, then the loop takes the lock again.
ROUNDS_PER_LOCK = 16
#: The loop's wait timeout, s: how soon it notices a shut-down context.
WAIT_TIMEOUT = 0.5
#: CPython's GIL switch interval while an InputLoop runs, s. A thread that wants the GIL
#: waits up to this long for the holder to let go; at the default 5 ms, a sample that
#: arrived during an executor callback (a timer's wait-set rebuild) waited up to 5 ms:
#: the p99 latency at 1000 Hz. Process-wide, set by start().
SWITCH_INTERVAL = 0.0002


#: s of samples the input queues hold at the sample rate (issue 11): a node descheduled
#: on a busy machine falls behind and catches up by taking what is queued; a queue of
#: 0.1 s at 1000 Hz overflowed (dropped sets) whenever the node lagged 0.1 s.
QUEUE_SECONDS = 1.0


def input_qos(name: str, sample_rate: float = 0.0) -> QoSProfile:
    """sensor_data: best effort, volatile (also matches reliable publishers), keep last
    max(100, QUEUE_SECONDS of samples); reliable: keep last max(1000, the same) (bag
    replay faster than real time)."""
    base = SENSOR_INPUT_QOS if name == "sensor_data" else RELIABLE_INPUT_QOS
    depth = max(base.depth, int(math.ceil(QUEUE_SECONDS * sample_rate)))
    if depth == base.depth:
        return base
    return QoSProfile(depth=depth, history=base.history, reliability=base.reliability, durability=base.durability)


#: An Imu's member holding an accelerometer channel (its field is "linear_acceleration.x")
ACCEL_MEMBER = "linear_acceleration"


def channel_groups(cfg: FdiConfig, accel: bool = True) -> list[tuple[str, str, list[tuple[int, str]]]]:
    """[(topic, type, [(channel index, field), ...])]: one subscription per topic and type.
    Float64 topics are never grouped (one channel per message). Channels: the gyros
    0..m-1, then (``accel``) the accelerometers m..m+n-1 (FdiPipeline.push's index, issue
    10), on the same subscription as the gyros of their topic; an accelerometer's field on
    an Imu is ``linear_acceleration.<x|y|z>``, on a Vector3Stamped the vector's."""
    groups: dict[tuple[str, str, int], list[tuple[int, str]]] = {}
    for i, (topic, kind, field) in enumerate(zip(cfg.sensor_topics, cfg.sensor_types, cfg.sensor_fields)):
        groups.setdefault((topic, kind, i if kind == "float64" else -1), []).append((i, field))
    if accel:
        m = cfg.m
        for j, (topic, kind, field) in enumerate(zip(cfg.accel_topics, cfg.accel_types, cfg.accel_fields)):
            groups.setdefault((topic, kind, -1), []).append((m + j, f"{ACCEL_MEMBER}.{field}" if kind == "imu"
                                                             else field))
    return [(topic, kind, channels) for (topic, kind, _), channels in groups.items()]


def _member(kind: str, field: str) -> tuple[str, str]:
    """(message member, component) of a channel's field (channel_groups)."""
    if "." in field:
        member, comp = field.split(".", 1)
        return member, comp
    return ("angular_velocity" if kind == "imu" else "vector"), field


def input_callback(kind: str, channels: list[tuple[int, str]], process, decode, clock):
    """The callback of one input topic: ``process(channel, stamp, value)`` per channel
    (``channels`` as channel_groups gives them).

    With RAW_INPUTS it takes the CDR bytes and reads stamp and value at their offsets
    (conversions.raw_*); bytes of another layout go through ``decode`` (the message, or
    None when undecodable) and the message path. Float64 is stamped on arrival by ``clock``.
    """
    if kind == "float64":
        ((i, _),) = channels  # a Float64 carries one channel

        def cb(msg):
            process(i, clock.now().nanoseconds * 1e-9, msg.data)

        if not RAW_INPUTS:
            return cb
        read_data = conv.raw_float64

        def raw_float_cb(data):
            v = read_data(data)
            if v is None:
                msg = decode(data)
                if msg is not None:
                    cb(msg)
                return
            process(i, clock.now().nanoseconds * 1e-9, v)
        return raw_float_cb

    members = [(i, *_member(kind, field)) for i, field in channels]

    def cb(msg):
        st = msg.header.stamp
        t = st.sec + st.nanosec * 1e-9
        for i, member, comp in members:
            process(i, t, getattr(getattr(msg, member), comp))
    if not RAW_INPUTS:
        return cb
    accel = any(member == ACCEL_MEMBER for _, member, _ in members)
    read = conv.raw_stamped_vector(kind, accel=accel)
    # the raw reader's values: the rate (or vector) x, y, z, then linear_acceleration's
    slots = [(i, "xyz".index(comp) + (3 if member == ACCEL_MEMBER else 0)) for i, member, comp in members]

    def raw_cb(data):
        sample = read(data)
        if sample is None:
            msg = decode(data)
            if msg is not None:
                cb(msg)
            return
        t, v = sample
        for i, j in slots:
            process(i, t, v[j])
    return raw_cb


class InputGroup(ReentrantCallbackGroup):
    """Callback group of the input subscriptions and their QoS event handlers: the
    executor never waits on them (InputLoop takes the subscriptions). With the event
    handlers left to the executor, its wait returned at once on every input sample (the
    events share the subscription's status condition in rmw_fastrtps) and it spun at
    100 % CPU; an input that never arrives still shows, as STALE in the diagnostics."""

    def can_execute(self, entity) -> bool:
        return False


class InputLoop:
    """Waits on the input subscriptions and takes every queued message, one per
    subscription per round (round robin keeps the topics' samples in stamp order, as the
    executor's pass over ready subscriptions does), calling each one's callback under
    ``lock``. Subscriptions are added while stopped; stop() before destroying them."""

    def __init__(self, node, lock: threading.Lock) -> None:
        self._node = node
        self._lock = lock
        self._group = InputGroup()
        self._subs: list[Subscription] = []
        self._thread: threading.Thread | None = None
        self._stop = False
        self._wake: GuardCondition | None = None
        self.errors = 0  # exceptions out of a callback: counted (fdi_node's internal_errors), the loop goes on

    def subscribe(self, msgtype: type, topic: str, callback: Callable, qos: QoSProfile,
                  raw: bool | None = None) -> Subscription:
        """A subscription taken by this loop; ``callback`` gets CDR bytes if ``raw``
        (default RAW_INPUTS), else the message."""
        if self._thread is not None:
            raise RuntimeError("InputLoop.subscribe while running: stop() first")
        sub = self._node.create_subscription(msgtype, topic, callback, qos, callback_group=self._group,
                                             raw=RAW_INPUTS if raw is None else raw)
        self._subs.append(sub)
        return sub

    def start(self) -> None:
        """Start the thread. Also moves every object alive now (modules, node, pipeline)
        out of the cyclic garbage collector's reach (gc.freeze): a full collection then
        walks only what the epochs allocate, instead of pausing the samples for ms."""
        if self._thread is not None or not self._subs:
            return
        self._stop = False
        if sys.getswitchinterval() > SWITCH_INTERVAL:
            sys.setswitchinterval(SWITCH_INTERVAL)
        gc.freeze()
        self._wake = GuardCondition(None, None, self._node.context)
        self._thread = threading.Thread(target=self._run, name=f"{self._node.get_name()}_inputs", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """End the thread (at once: the guard condition wakes its wait)."""
        thread, self._thread = self._thread, None
        if thread is None:
            return
        self._stop = True
        try:
            self._wake.trigger()
        except Exception:  # noqa: BLE001 - context already shut down: the wait times out
            pass
        thread.join()
        self._wake.destroy()
        self._wake = None

    def clear(self) -> list[Subscription]:
        """Forget the subscriptions (stopped first); returns them for destruction."""
        self.stop()
        subs, self._subs = self._subs, []
        return subs

    def _run(self) -> None:
        context = self._node.context
        takes = [(s.handle.take_message, s.msg_type, s.raw, s.callback) for s in self._subs]
        lock, rounds = self._lock, range(ROUNDS_PER_LOCK)
        timeout_ns = int(WAIT_TIMEOUT * 1e9)
        try:
            with ExitStack() as held:  # the handles stay valid while the loop runs
                for s in self._subs:
                    held.enter_context(s.handle)
                held.enter_context(self._wake.handle)
                held.enter_context(context.handle)
                handles = [s.handle for s in self._subs]
                n = len(handles)
                while not self._stop and context.ok():
                    # a new wait set per wait, as the executor makes: one reused across
                    # waits (clear_entities + add) missed wake-ups under rmw_fastrtps,
                    # 5-7 ms waits with a sample due every 1 ms, and lost ~8 % of them
                    wait_set = _rclpy.WaitSet(n, 1, 0, 0, 0, 0, context.handle)
                    for h in handles:
                        wait_set.add_subscription(h)
                    wait_set.add_guard_condition(self._wake.handle)
                    wait_set.wait(timeout_ns)
                    more = True
                    while more and not self._stop:
                        more = False
                        with lock:
                            for _ in rounds:
                                taken = False
                                for take, mtype, raw, cb in takes:
                                    got = take(mtype, raw)
                                    if got is not None:
                                        taken = True
                                        try:
                                            cb(got[0])
                                        except Exception:  # noqa: BLE001 - counted, never ends the loop
                                            self.errors += 1
                                if not taken:
                                    break
                            else:
                                more = True  # still data after ROUNDS_PER_LOCK: let the lock go once
        except Exception as e:  # noqa: BLE001
            if context.ok() and not self._stop:  # else: shut down under the wait, nothing left to take
                # the stale timer then flags every input (diagnostics STALE): loud, not silent
                self._node.get_logger().error(f"input loop ended: {type(e).__name__}: {e}")
