"""
Record ROS 2 topics to a rosbag2 (MCAP by default): `bag_record OUT.mcap --topics ...`.

Subscriptions are raw (the CDR bytes go to the bag unchanged); log time = receive time
on the node's clock (sim time if use_sim_time). The bag is finished (index, metadata)
by stop(), which main() calls on SIGINT, SIGTERM or after --duration, so a bag stopped
by a signal is complete; a SIGKILLed recorder leaves no bag at OUT (only a hidden temp
directory beside it), never a truncated one.
"""
from __future__ import annotations

import argparse
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
import signal
import sys
import threading
import time
from typing import Any

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from .player import msg_class, QOS_CHOICES, qos_profile
from .reader import bag_topics, BagError, one_line
from .typestore import BagFile, typestore

EVENTS_SUFFIX = 'isolation_events'


def auto_qos(node: Node, topic: str, depth: int = 0) -> QoSProfile:
    """
    Return the subscription QoS that matches every publisher seen on `topic`, as rosbag2 does.

    Reliable only if all of them are reliable, transient local only if all of them are. With no
    publisher known yet: reliable + transient local for */isolation_events (so the events published
    before the recorder started arrive), sensor_data (best effort, which matches any publisher)
    otherwise.
    """
    infos = node.get_publishers_info_by_topic(topic)
    if infos:
        reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
        latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
        name = (
            'transient_local'
            if reliable and latched
            else 'reliable' if reliable else 'sensor_data'
        )
    else:
        name = 'transient_local' if topic.rstrip('/').endswith(EVENTS_SUFFIX) else 'sensor_data'
    profile = qos_profile(name, depth)
    if name == 'sensor_data':
        profile = QoSProfile(history=profile.history, depth=max(profile.depth, 100),
                             reliability=profile.reliability, durability=profile.durability)
    return profile


class BagRecorder:
    """
    Records `topics` to `out_path` through `node` (created if None.

    Then spun by record() / main(), otherwise the caller spins it).

    types: {topic: 'pkg/msg/Type'} (or one per topic, in order); a topic without one is
    subscribed as soon as the graph shows its type (poll every 0.2 s). qos: 'auto'
    (auto_qos) or one of QOS_CHOICES for every topic.
    """

    def __init__(self, out_path: str | Path, topics: Sequence[str],
                 types: dict[str, str] | Sequence[str] | None = None, node: Node | None = None,
                 qos: str = 'auto', storage: str | None = None, overwrite: bool = False,
                 depth: int = 0) -> None:
        if qos != 'auto' and qos not in QOS_CHOICES:
            raise ValueError(f"qos: {qos!r} is not auto or one of {', '.join(QOS_CHOICES)}")
        topics = list(dict.fromkeys(topics))
        if not topics:
            raise ValueError('topics: at least one topic is needed')
        if types is not None and not isinstance(types, dict):
            types = list(types)
            if len(types) != len(topics):
                raise ValueError(f'types: {len(types)} entries for {len(topics)} topics')
            types = dict(zip(topics, types))
        self.types: dict[str, str] = dict(types or {})
        self.topics, self.qos, self.depth = topics, qos, depth
        self._own_node = node is None
        self.node = node or rclpy.create_node('bag_recorder')
        self.counts: Counter = Counter()
        self.started = time.monotonic()
        self._lock = threading.Lock()
        self._subs: dict[str, Any] = {}
        self._conns: dict[str, Any] = {}
        self._bag: BagFile | None = BagFile(out_path, storage, overwrite=overwrite)
        self.out_path = self._bag.path
        self._store = typestore()
        self._timer = None

    def start(self) -> None:
        """Subscribe every topic whose type is known; poll the graph for the rest."""
        self.poll()
        if len(self._subs) < len(self.topics):
            self._timer = self.node.create_timer(0.2, self.poll)

    @property
    def pending(self) -> list[str]:
        return [t for t in self.topics if t not in self._subs]

    def poll(self) -> None:
        graph = None
        for topic in self.pending:
            msgtype = self.types.get(topic)
            if msgtype is None:
                graph = graph if graph is not None else dict(self.node.get_topic_names_and_types())
                found = graph.get(topic)
                if not found:
                    continue
                msgtype = found[0]
            self._subscribe(topic, msgtype)
        if not self.pending and self._timer is not None:
            self._timer.cancel()

    def _subscribe(self, topic: str, msgtype: str) -> None:
        try:
            cls = msg_class(msgtype)
        except (ImportError, AttributeError, ValueError) as err:
            raise ValueError(
                f'types: {topic}: {msgtype} is not an importable message type ({one_line(err)})'
            ) from None
        if msgtype not in self._store.types:
            raise ValueError(f'types: {topic}: {msgtype} is not known to the bag typestore')
        with self._lock:
            if self._bag is None:
                return
            self._conns[topic] = self._bag.writer.add_connection(
                topic, msgtype, typestore=self._store
            )
        qos = (
            auto_qos(self.node, topic, self.depth)
            if self.qos == 'auto'
            else qos_profile(self.qos, self.depth)
        )
        clock = self.node.get_clock()

        def on_message(data: bytes, conn=self._conns[topic]) -> None:
            stamp = clock.now().nanoseconds
            with self._lock:
                if self._bag is not None:
                    self._bag.writer.write(conn, stamp, data)
                    self.counts[topic] += 1

        self._subs[topic] = self.node.create_subscription(cls, topic, on_message, qos, raw=True)
        self.types[topic] = msgtype

    def stop(self) -> Path:
        """Unsubscribe and finish the bag; returns its path. Idempotent."""
        if self._timer is not None:
            self._timer.cancel()
            self.node.destroy_timer(self._timer)
            self._timer = None
        for sub in self._subs.values():
            self.node.destroy_subscription(sub)
        self._subs = {}
        with self._lock:
            bag, self._bag = self._bag, None
        if bag is not None:
            bag.close()
        if self._own_node:
            self.node.destroy_node()
            self._own_node = False
        return self.out_path

    def summary(self) -> str:
        return (
            f'recorded {sum(self.counts.values())} messages on {len(self.counts)} of '
            f'{len(self.topics)} topics in {time.monotonic() - self.started:.2f} s -> '
            f'{self.out_path}'
        )


def record(
    out_path: str | Path,
    topics: Sequence[str],
    duration: float,
    types: dict[str, str] | Sequence[str] | None = None,
    stop_event: threading.Event | None = None,
    drain: float = 1.0,
    **kwargs: Any,
) -> BagRecorder:
    """
    Record for `duration` s (or until `stop_event` is set) on a node of its own, spun here.

    Rclpy must be initialised. Returns the stopped recorder (counts, out_path).

    On stop, messages DDS already delivered but not yet taken are still written: the
    node is spun until 50 ms pass without a new message (at most `drain` s), so a
    publisher that saw its data acknowledged finds it in the bag.
    """
    stop_event = stop_event or threading.Event()
    recorder = BagRecorder(out_path, topics, types=types, **kwargs)
    executor = SingleThreadedExecutor()
    executor.add_node(recorder.node)
    try:
        recorder.start()
        end = time.monotonic() + duration
        while not stop_event.is_set() and time.monotonic() < end and rclpy.ok():
            executor.spin_once(timeout_sec=min(0.1, max(0.0, end - time.monotonic())))
        drain_end = time.monotonic() + drain
        while rclpy.ok() and time.monotonic() < drain_end:
            before = sum(recorder.counts.values())
            quiet_end = time.monotonic() + 0.05
            while time.monotonic() < quiet_end:
                executor.spin_once(timeout_sec=0.01)
            if sum(recorder.counts.values()) == before:
                break
    finally:
        executor.remove_node(recorder.node)
        executor.shutdown()
        recorder.stop()
    return recorder


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='bag_record', description='Record ROS 2 topics to a rosbag2 (MCAP).'
    )
    parser.add_argument('out', type=Path, help='OUT.mcap (or .db3, or a directory name)')
    parser.add_argument('--topics', nargs='+', default=[])
    parser.add_argument('--types', nargs='+', metavar='PKG/msg/TYPE',
                        help='one per topic; default: discovered from the graph')
    parser.add_argument(
        '--all-from', type=Path, metavar='BAG', help='also record every topic (and type) of BAG'
    )
    parser.add_argument('--duration', type=float, default=float('inf'), metavar='S')
    parser.add_argument('--qos', choices=('auto',) + QOS_CHOICES, default='auto')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'))
    parser.add_argument('--overwrite', action='store_true')
    args = parser.parse_args(argv)
    topics, types = list(args.topics), {}
    if args.types:
        if len(args.types) != len(topics):
            parser.error(f'--types: {len(args.types)} entries for {len(topics)} --topics')
        types = dict(zip(topics, args.types))
    try:
        if args.all_from:
            for topic, msgtype in bag_topics(args.all_from).items():
                types.setdefault(topic, msgtype)
                topics.append(topic)
    except BagError as err:
        print(f'bag_record: {err}', file=sys.stderr)
        return 2
    if not topics:
        parser.error('no topic: give --topics or --all-from')
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        recorder = record(
            args.out,
            topics,
            args.duration,
            types=types,
            stop_event=stop,
            qos=args.qos,
            storage=args.storage,
            overwrite=args.overwrite,
        )
    except (ValueError, FileExistsError) as err:
        print(f'bag_record: {err}', file=sys.stderr)
        return 2
    finally:
        rclpy.shutdown()
    print(f'bag_record: {recorder.summary()}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
