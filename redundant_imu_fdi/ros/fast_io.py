"""
The performance paths of fdi_node, the relay and the replay, in one place.

Everything here is behind the ``fast_io`` parameter (default true, read at configure);
with ``fast_io: false`` the node uses plain rclpy subscriptions on its executor and
publishes message objects, the replay serializes message objects with rclpy, and
nothing below runs. Each path gives the same numbers as the plain one (tests:
test_node_raw_inputs, test_replay_fast_paths, test_fast_io).

- :class:`InputLoop`: the input subscriptions taken on a thread of their own, with a wait
  set over them alone (rclpy internals: ``_rclpy.WaitSet``, ``handle.take_message``), as
  raw CDR. Why: rclpy's executor rebuilds its wait set over every entity of the
  node (lifecycle and parameter services, timers, QoS event handlers) at each wake-up; at
  1000 Hz on six topics that rebuild was three quarters of the node's samples under
  py-spy, and the node's CPU share 0.86 of a core. The executor keeps timers, services
  and parameters, and never sees the input subscriptions (InputGroup). Both threads
  change the node's state under one lock, so a reset or a parameter change never lands
  in the middle of an epoch. Taken messages are handed on in arrival order across the
  topics (DDS received_timestamp, input_order.ArrivalOrder), so a node that fell behind
  does not see a short queue's fresh samples beside long backlogs' old ones. With
  ``fast_io: false`` the executor's round robin (one message per ready subscription per
  wait) stays: not reordered.
- :func:`raw_input_callback`: stamp and value read at their CDR offsets, no message
  object per sample (``raw_stamped_vector``, ``raw_float64``).
- :class:`FusedImuSerializer`, :class:`HealthSerializer`: the per-epoch outputs as
  rclpy's bytes, from a template patched at fixed offsets (hand CDR).
- :func:`tune_interpreter`: the process-wide settings (GIL switch interval, gc.freeze),
  made by the executables (fdi_node and relay main(), the load bench), never by a class.
"""
from __future__ import annotations

from contextlib import ExitStack
import gc
import math
import struct
import sys
import threading
from typing import Any, Callable, Sequence

import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription

from .conversions import accel_fields, enum_text, fused_imu_msg, health_msg, NO_DATA
from .input_order import ArrivalOrder
from .inputs import ACCEL_MEMBER, member, message_callback

#: Messages taken per subscription per pass (round robin), then dispatched in arrival order
#: under one lock hold: the executor thread (a reset, a timer) waits at most that long.
ROUNDS_PER_LOCK = 16
#: The loop's wait timeout, s: how soon it notices a shut-down context.
WAIT_TIMEOUT = 0.5
#: CPython's GIL switch interval of a process that runs an InputLoop, s. A thread that
#: wants the GIL waits up to this long for the holder to let go; at the default 5 ms, a
#: sample that arrived during an executor callback (a timer's wait-set rebuild) waited
#: up to 5 ms: the p99 latency at 1000 Hz.
SWITCH_INTERVAL = 0.0002


def tune_interpreter() -> None:
    """
    Process-wide settings for the input thread, for an executable to call once its node is set up.

    The GIL switch interval down to SWITCH_INTERVAL, and every object alive now (modules, node,
    pipeline) moved out of the cyclic garbage collector's reach (gc.freeze): a full collection then
    walks only what the epochs allocate, instead of pausing the samples for ms (the p99 latency at
    1000 Hz went from 0.7 ms to 2-3 ms in some runs without it).
    """
    if sys.getswitchinterval() > SWITCH_INTERVAL:
        sys.setswitchinterval(SWITCH_INTERVAL)
    gc.freeze()


# --- raw (CDR) inputs -----------------------------------------------------------------
# A raw subscription hands over the CDR bytes; the stamp and the value sit at fixed
# offsets once frame_id's length is known (bag.typestore.value_offset), so no message
# object is built per sample. Anything that does not have the expected layout returns
# None and the caller falls back to deserialize_message (a bad message is counted there).

_RAW_STAMP = (struct.Struct('>iI'), struct.Struct('<iI'))
_RAW_U32 = (struct.Struct('>I'), struct.Struct('<I'))
_RAW_D3 = (struct.Struct('>3d'), struct.Struct('<3d'))
_RAW_D = (struct.Struct('>d'), struct.Struct('<d'))
#: payload bytes after the header's frame_id (aligned to 8) up to the vector, and the
#: minimum payload that must follow it: Imu = orientation + its covariance, then
#: angular_velocity, its covariance, linear_acceleration, its covariance (296 bytes).
_RAW_LAYOUT = {'imu': (104, 296), 'vector3_stamped': (0, 24)}


#: payload bytes from an Imu's angular_velocity to its linear_acceleration (the vector
#: and its covariance)
_RAW_ACCEL_AFTER_RATE = 96


def raw_stamped_vector(kind: str,
                       accel: bool = False) -> Callable[[bytes], tuple[float, tuple] | None]:
    """
    Return ``fn(cdr) -> (stamp_s, (x, y, z))``, read at its offset.

    Of an Imu's angular_velocity or a Vector3Stamped's vector; None if the bytes are not that
    layout. ``accel`` (Imu only): (x, y, z, ax, ay, az), the angular velocity then the
    linear acceleration.
    """
    skip, size = _RAW_LAYOUT[kind]
    if accel:
        if kind != 'imu':
            raise ValueError(f'{kind}: only an Imu carries linear_acceleration')
        read_rate = raw_stamped_vector(kind)
        after = skip + _RAW_ACCEL_AFTER_RATE

        def read_both(data: bytes):
            sample = read_rate(data)
            if sample is None:
                return None
            le = data[1]
            base = 4 + ((12 + _RAW_U32[le].unpack_from(data, 12)[0] + 7) & ~7)
            return sample[0], sample[1] + _RAW_D3[le].unpack_from(data, base + after)
        return read_both

    def read(data: bytes):
        n = len(data)
        if n < 16 or data[0] != 0 or data[1] > 1:  # encapsulation: CDR_BE 0x0000 / CDR_LE 0x0001
            return None
        le = data[1]
        (strlen,) = _RAW_U32[le].unpack_from(data, 12)
        if strlen < 1 or 16 + strlen > n or data[15 + strlen] != 0:  # frame_id incl. its NUL
            return None
        base = 4 + ((12 + strlen + 7) & ~7)
        if base + size > n:
            return None
        sec, nsec = _RAW_STAMP[le].unpack_from(data, 4)
        return sec + nsec * 1e-9, _RAW_D3[le].unpack_from(data, base + skip)
    return read


def raw_float64(data: bytes) -> float | None:
    """std_msgs/Float64 ``data`` from CDR bytes; None if the bytes are not that layout."""
    if len(data) < 12 or data[0] != 0 or data[1] > 1:
        return None
    return _RAW_D[data[1]].unpack_from(data, 4)[0]


def raw_input_callback(kind: str, channels: list[tuple[int, str]], process, decode, clock):
    """
    inputs.message_callback for a raw subscription.

    ``cb(cdr)`` reads stamp and value at their offsets and calls ``process(sensor, stamp, value)``
    per channel; bytes of another layout go through ``decode`` (the message, or None when
    undecodable) and the message path. Float64 is stamped on arrival by ``clock``.
    """
    on_message = message_callback(kind, channels, process, clock)
    if kind == 'float64':
        ((i, _),) = channels  # a Float64 carries one channel
        read_data = raw_float64

        def raw_float_cb(data):
            v = read_data(data)
            if v is None:
                msg = decode(data)
                if msg is not None:
                    on_message(msg)
                return
            process(i, clock.now().nanoseconds * 1e-9, v)
        return raw_float_cb
    members = [(i, *member(kind, field)) for i, field in channels]
    accel = any(name == ACCEL_MEMBER for _, name, _ in members)
    read = raw_stamped_vector(kind, accel=accel)
    # the raw reader's values: the rate (or vector) x, y, z, then linear_acceleration's
    slots = [(i, 'xyz'.index(comp) + (3 if name == ACCEL_MEMBER else 0))
             for i, name, comp in members]

    def raw_cb(data):
        sample = read(data)
        if sample is None:
            msg = decode(data)
            if msg is not None:
                on_message(msg)
            return
        t, v = sample
        for i, j in slots:
            process(i, t, v[j])
    return raw_cb


# --- the input thread -------------------------------------------------------------------
class InputGroup(ReentrantCallbackGroup):
    """
    Callback group of the input subscriptions and their QoS event handlers.

    The executor never waits on them (InputLoop takes the subscriptions). With the event handlers
    left to the executor, its wait returned at once on every input sample (the events share the
    subscription's status condition in rmw_fastrtps) and it spun at 100 % CPU; an input that never
    arrives still shows, as STALE in the diagnostics.
    """

    def can_execute(self, entity) -> bool:
        return False


class InputLoop:
    """
    Waits on the input subscriptions and takes every queued message.

    Up to ROUNDS_PER_LOCK per subscription per pass, round robin, then their callbacks under
    ``lock`` in arrival order across the topics (DDS received_timestamp,
    input_order.ArrivalOrder; a topic's own order kept): the order they would have had with
    the node not behind. Round robin alone served a short queue's fresh samples beside long
    backlogs' old ones when the node was behind: a healthy gyro back from a silence looked
    ahead and was isolated "clock". Subscriptions are added while stopped;
    stop() before destroying them.
    """

    def __init__(self, node, lock: threading.Lock) -> None:
        self._node = node
        self._lock = lock
        self._group = InputGroup()
        self._subs: list[Subscription] = []
        self._thread: threading.Thread | None = None
        self._stop = False
        self._wake: GuardCondition | None = None
        # exceptions out of a callback: counted (fdi_node's internal_errors), the loop goes on
        self.errors = 0
        #: called under ``lock`` when a pass found every input empty: one piece of idle work
        #: (FdiSession.idle_step), True if more is left (the loop then polls the inputs instead
        #: of waiting, and calls it again when they are still empty). Set while stopped.
        self.idle: Callable[[], bool] | None = None

    def subscribe(self, msgtype: type, topic: str, callback: Callable, qos: QoSProfile | int,
                  raw: bool = True) -> Subscription:
        """
        Return a subscription taken by this loop.

        ``callback`` gets CDR bytes if ``raw``, else the message.
        """
        if self._thread is not None:
            raise RuntimeError('InputLoop.subscribe while running: stop() first')
        sub = self._node.create_subscription(msgtype, topic, callback, qos,
                                             callback_group=self._group, raw=raw)
        self._subs.append(sub)
        return sub

    def start(self) -> None:
        """
        Start the thread.

        The process-wide settings are the executable's: :func:`tune_interpreter`.
        """
        if self._thread is not None or not self._subs:
            return
        self._stop = False
        self._wake = GuardCondition(None, None, self._node.context)
        self._thread = threading.Thread(target=self._run, name=f'{self._node.get_name()}_inputs',
                                        daemon=True)
        self._thread.start()

    def is_current(self) -> bool:
        """Tell whether the caller runs on this loop's thread (inside an input callback)."""
        thread = self._thread
        return thread is not None and thread is threading.current_thread()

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
        takes = [(s.handle.take_message, s.msg_type, s.raw) for s in self._subs]
        callbacks = [s.callback for s in self._subs]
        lock, rounds = self._lock, ROUNDS_PER_LOCK
        timeout_ns = int(WAIT_TIMEOUT * 1e9)
        idle, idle_left = self.idle, False
        try:
            with ExitStack() as held:  # the handles stay valid while the loop runs
                for s in self._subs:
                    held.enter_context(s.handle)
                held.enter_context(self._wake.handle)
                held.enter_context(context.handle)
                handles = [s.handle for s in self._subs]
                n = len(handles)
                order = ArrivalOrder(n)
                while not self._stop and context.ok():
                    # a new wait set per wait, as the executor makes: one reused across
                    # waits (clear_entities + add) missed wake-ups under rmw_fastrtps,
                    # 5-7 ms waits with a sample due every 1 ms, and lost ~8 % of them
                    wait_set = _rclpy.WaitSet(n, 1, 0, 0, 0, 0, context.handle)
                    for h in handles:
                        wait_set.add_subscription(h)
                    wait_set.add_guard_condition(self._wake.handle)
                    wait_set.wait(0 if idle_left else timeout_ns)  # idle work left: a poll
                    more = True
                    while more and not self._stop:
                        # take (no node state: outside the lock), dispatch in arrival order
                        ready, more = take_pass(takes, order, rounds)
                        if ready:
                            with lock:
                                for j, data in ready:
                                    try:
                                        callbacks[j](data)
                                    except Exception:  # noqa: BLE001 - counted
                                        self.errors += 1  # and the loop goes on
                    if idle is not None and not more and not self._stop:
                        # every input found empty: nothing waits behind the idle work
                        with lock:
                            try:
                                idle_left = idle()
                            except Exception:  # noqa: BLE001 - counted
                                self.errors += 1
                                idle_left = False
        except Exception as e:  # noqa: BLE001
            if context.ok() and not self._stop:  # else: shut down under the wait
                # the stale timer then flags every input (diagnostics STALE): loud, not silent
                self._node.get_logger().error(f'input loop ended: {type(e).__name__}: {e}')


def take_pass(takes: Sequence[tuple], order: ArrivalOrder,
              rounds: int) -> tuple[list[tuple[int, Any]], bool]:
    """
    Take up to ``rounds`` messages per subscription, round robin, and order them (one pass).

    ``takes[j]`` = (take(msg_type, raw) -> (data, message_info) | None, msg_type, raw); the key
    is the message info's ``received_timestamp`` (ns, DDS arrival at this node; 0 where the rmw
    gives none: take order). Returns order.release(): [(j, data)] in dispatch order, and
    whether to take again before waiting.
    """
    order.begin()
    live = [j for j in range(len(takes)) if not order.blocked(j)]
    for _ in range(rounds):
        if not live:
            break
        still = []
        for j in live:
            take, mtype, raw = takes[j]
            got = take(mtype, raw)
            if got is None:
                order.empty(j)
            elif order.add(j, got[1].get('received_timestamp'), got[0]):
                still.append(j)
        live = still
    return order.release()


# --- serialized outputs ---------------------------------------------------------------
# The node publishes and the replay writes one fused_imu and one health message per
# epoch. Building the message objects and serializing them with rclpy is most of the
# replay's time, so each is serialized once
# as a template with the layout-defining strings fixed (frame id, mode, method, names)
# and then patched at its fixed byte offsets (CDR, XCDR1: alignment relative to the
# payload after the 4-byte encapsulation header). The bytes are rclpy's bytes: test
# test_replay_fast_paths compares them with serialize_message of the message objects.

def _align(pos: int, n: int) -> int:
    return (pos + n - 1) & ~(n - 1)


def _cdr_string_end(buf: bytes, pos: int) -> int:
    """Payload offset just past the CDR string at payload offset ``pos`` (aligned)."""
    pos = _align(pos, 4)
    return pos + 4 + _U32.unpack_from(buf, 4 + pos)[0]


def _stamp_fields(t: float) -> tuple[int, int]:
    """sec_to_stamp's (sec, nanosec) without the message."""
    if not math.isfinite(t) or t <= 0.0:
        return 0, 0
    ns = round(t * 1e9)
    return ns // 1_000_000_000, ns % 1_000_000_000


_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')
_D = struct.Struct('<d')
_D3 = struct.Struct('<3d')


class FusedImuSerializer:
    """``serialize_message(fused_imu_msg(result, frame_id))``, by patching a template."""

    def __init__(self, frame_id: str) -> None:
        from rclpy.serialization import serialize_message

        self._fallback = lambda r: serialize_message(fused_imu_msg(r, frame_id))
        tpl = serialize_message(fused_imu_msg(_NAN_RESULT, frame_id))
        self._tpl = tpl if tpl[1] & 1 else None  # little-endian host (the template's layout)
        if self._tpl is not None:
            base = 4 + _align(_cdr_string_end(tpl, 8), 8)  # orientation
            self._w, self._cov = base + 104, base + 128  # angular_velocity, its covariance
            self._f, self._fcov = base + 200, base + 224  # linear_acceleration, its covariance
            if len(tpl) != base + 296:
                self._tpl = None

    def __call__(self, result) -> bytes:
        if self._tpl is None:
            return self._fallback(result)
        buf = bytearray(self._tpl)
        _STAMP.pack_into(buf, 4, *_stamp_fields(result.stamp))
        w = result.fused_rate
        _D3.pack_into(buf, self._w, float(w[0]), float(w[1]), float(w[2]))
        cov = np.asarray(result.fused_covariance, dtype=float).reshape(9)
        if not np.isfinite(cov).all():
            cov = NO_DATA
        buf[self._cov:self._cov + 72] = cov.astype('<f8', copy=False).tobytes()
        if getattr(result, 'accel', None) is not None:  # else the template's: 0, cov[0] -1
            f, fcov = accel_fields(result)
            _D3.pack_into(buf, self._f, *f)
            buf[self._fcov:self._fcov + 72] = fcov.astype('<f8', copy=False).tobytes()
        return bytes(buf)


class HealthSerializer:
    """
    Gives ``serialize_message(health_msg(result, names, method, frame_id))`` fast.

    By patching a template per mode (the mode string is the one layout field that changes).
    """

    def __init__(self, names: Sequence[str], method: str, frame_id: str = '') -> None:
        from rclpy.serialization import serialize_message

        self._serialize = serialize_message
        self.names, self.method, self.frame_id = list(names), method, frame_id
        self._m = len(self.names)
        self._templates: dict[str, tuple | None] = {}

    def _template(self, mode: str) -> tuple | None:
        """(template, threshold offset, [4 float64 array offsets], [2 bool array offsets])."""
        m = self._m
        r = _NanResult(m, mode)
        tpl = self._serialize(health_msg(r, self.names, self.method, self.frame_id))
        if not tpl[1] & 1:
            return None
        pos = _cdr_string_end(tpl, 8)  # frame_id
        pos = _cdr_string_end(tpl, pos)  # mode
        pos = _cdr_string_end(tpl, pos)  # method
        thr = _align(pos, 8)
        pos = _align(thr + 8, 4) + 4  # names: count
        for _ in range(m):
            pos = _cdr_string_end(tpl, pos)
        doubles = []
        for _ in range(4):
            pos = _align(pos, 4) + 4  # count
            pos = _align(pos, 8) if m else pos
            doubles.append(4 + pos)
            pos += 8 * m
        bools = []
        for _ in range(2):
            pos = _align(pos, 4) + 4
            bools.append(4 + pos)
            pos += m
        if len(tpl) != 4 + pos:
            return None
        return tpl, 4 + thr, doubles, bools

    def __call__(self, result) -> bytes:
        mode = enum_text(result.mode)
        entry = self._templates.get(mode, False)
        if entry is False:
            entry = self._templates[mode] = self._template(mode)
        m = self._m
        arrays = (result.llr, result.parity, result.modified_parity, result.controlled_parity)
        flags = (result.active, result.present)
        if entry is None or any(len(a) != m for a in arrays + flags):
            return self._serialize(health_msg(result, self.names, self.method, self.frame_id))
        tpl, thr, doubles, bools = entry
        buf = bytearray(tpl)
        _STAMP.pack_into(buf, 4, *_stamp_fields(result.stamp))
        _D.pack_into(buf, thr, float(result.threshold))
        n = 8 * m
        for off, a in zip(doubles, arrays):
            buf[off:off + n] = np.asarray(a, dtype='<f8').tobytes()
        for off, a in zip(bools, flags):
            buf[off:off + m] = np.asarray(a, dtype=bool).tobytes()
        return bytes(buf)


class _NanResult:
    """The fields health_msg / fused_imu_msg read, for a template."""

    def __init__(self, m: int, mode: str = 'calibrating') -> None:
        self.stamp = 0.0
        self.mode = mode
        self.threshold = 0.0
        self.fused_rate = np.zeros(3)
        self.fused_covariance = np.zeros((3, 3))
        self.llr = self.parity = self.modified_parity = self.controlled_parity = np.zeros(m)
        self.active = self.present = np.zeros(m, dtype=bool)


_NAN_RESULT = _NanResult(0)
