"""
Play a rosbag2 into ROS 2 (rclpy + rosbags): `bag_play BAG [--rate R] ...`.

The bag's CDR bytes are published unchanged (Publisher.publish(bytes)), so nothing is
deserialized and the stamps inside are the recorded ones. Timing: message k goes out at
start + (log_time_k - log_time_0) / rate; rate 0 publishes as fast as possible. A loop
replays the same stamps again, i.e. time jumps back (the node's time-jump handling).
"""
from __future__ import annotations

import argparse
from collections import Counter
from dataclasses import dataclass, field
import importlib
from pathlib import Path
import signal
import sys
import threading
import time
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy, HistoryPolicy, qos_profile_sensor_data, QoSProfile, ReliabilityPolicy,
)
from rclpy.signals import SignalHandlerOptions
from rosbags.rosbag2 import Reader

from .reader import BagError, one_line

QOS_CHOICES = ('sensor_data', 'reliable', 'transient_local')


def qos_profile(name: str, depth: int = 0) -> QoSProfile:
    """
    sensor_data.

    rclpy's (best effort, keep last 5, volatile); reliable: volatile; transient_local: reliable +
    transient local (what ~/isolation_events offers).

    The reliable ones keep all samples (depth 0) so that playing or recording as fast as
    possible loses nothing: a full writer history blocks publish() until the readers
    acknowledge, instead of overwriting unsent samples as keep-last would. depth > 0
    gives keep-last `depth`.
    """
    if name == 'sensor_data':
        return qos_profile_sensor_data
    if name not in QOS_CHOICES:
        raise ValueError(f"qos: {name!r} is not one of {', '.join(QOS_CHOICES)}")
    durability = (
        DurabilityPolicy.TRANSIENT_LOCAL
        if name == 'transient_local'
        else DurabilityPolicy.VOLATILE
    )
    history = HistoryPolicy.KEEP_LAST if depth > 0 else HistoryPolicy.KEEP_ALL
    return QoSProfile(history=history, depth=max(depth, 1),
                      reliability=ReliabilityPolicy.RELIABLE, durability=durability)


def msg_class(msgtype: str) -> Any:
    """Return the rclpy message class of 'pkg/msg/Type' (ImportError/AttributeError if absent)."""
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def parse_remaps(remaps: list[str] | None) -> dict[str, str]:
    out = {}
    for item in remaps or ():
        old, sep, new = item.partition(':=')
        if not sep or not old or not new:
            raise ValueError(f'remap: {item!r} is not old:=new')
        out[old] = new
    return out


@dataclass
class PlayStats:
    messages: int = 0
    wall_time: float = 0.0  # s spent publishing (after the start delay)
    bag_duration: float = 0.0  # s of log time in one pass
    per_topic: Counter = field(default_factory=Counter)
    skipped_topics: dict[str, str] = field(default_factory=dict)  # topic -> reason

    def summary(self) -> str:
        skipped = f', skipped {len(self.skipped_topics)} topic(s)' if self.skipped_topics else ''
        return (f'published {self.messages} messages on {len(self.per_topic)} topics in '
                f'{self.wall_time:.2f} s (bag duration {self.bag_duration:.2f} s){skipped}')


class BagPlayer:
    """
    Publishes a bag's messages on their topics through `node` (a node is created if None).

    topics: play only these (bag names, before remapping); remap: {bag topic: topic};
    qos: one profile for every publisher (QOS_CHOICES; depth 0 = keep all, see qos_profile);
    start_delay: s to sleep after creating the publishers (discovery);
    ack_timeout: s play() waits at the end for reliable readers to acknowledge;
    wait_subscribers: before playing, wait until every publisher has that many matched
    subscriptions, at most `wait_timeout` s (then play anyway).
    Topics whose type has no Python message package installed are skipped, not fatal.
    """

    def __init__(self, bag_path: str | Path, node: Node | None = None, rate: float = 1.0,
                 topics: list[str] | None = None, remap: dict[str, str] | None = None,
                 qos: str = 'reliable', depth: int = 0, start_delay: float = 0.0,
                 loop: int = 1, wait_subscribers: int = 0, wait_timeout: float = 10.0,
                 ack_timeout: float = 5.0) -> None:
        if not rate >= 0.0:
            raise ValueError(f'rate: must be >= 0, got {rate}')
        if loop < 1:
            raise ValueError(f'loop: must be >= 1, got {loop}')
        self.bag_path = Path(bag_path)
        self.rate, self.loop, self.start_delay = rate, loop, start_delay
        self.wait_subscribers, self.wait_timeout = wait_subscribers, wait_timeout
        self.ack_timeout = ack_timeout
        self.remap = remap or {}
        self._own_node = node is None
        self.node = node or rclpy.create_node('bag_player')
        self.stats = PlayStats()
        self._stop = threading.Event()
        profile = qos_profile(qos, depth)
        self.reader = _open_reader(self.bag_path)
        self.publishers: dict[int, Any] = {}
        by_topic: dict[str, Any] = {}
        for conn in self.reader.connections:
            if topics is not None and conn.topic not in topics:
                continue
            try:
                cls = msg_class(conn.msgtype)
            except (ImportError, AttributeError, ValueError) as err:
                self.stats.skipped_topics[conn.topic] = (
                    f'type {conn.msgtype} not available ({one_line(err)})'
                )
                continue
            name = self.remap.get(conn.topic, conn.topic)
            if name not in by_topic:
                by_topic[name] = self.node.create_publisher(cls, name, profile)
            self.publishers[conn.id] = by_topic[name]
        if topics is not None:
            missing = sorted(set(topics) - {c.topic for c in self.reader.connections})
            if missing:
                self.close()
                raise BagError(f"{self.bag_path}: topics not in the bag: {', '.join(missing)}")
        self.connections = [c for c in self.reader.connections if c.id in self.publishers]
        if not self.connections:
            self.close()
            raise BagError(f'{self.bag_path}: no playable topic')
        self.stats.bag_duration = max(0, self.reader.end_time - self.reader.start_time) * 1e-9

    def stop(self) -> None:
        """Ask play() to return after the current message (thread- and signal-safe)."""
        self._stop.set()

    def wait_for_subscribers(self) -> bool:
        deadline = time.monotonic() + self.wait_timeout
        pubs = set(self.publishers.values())
        while time.monotonic() < deadline and not self._stop.is_set():
            if all(p.get_subscription_count() >= self.wait_subscribers for p in pubs):
                return True
            time.sleep(0.01)
        return False

    def play(self) -> PlayStats:
        """Publish every selected message `loop` times; returns the statistics."""
        if self.wait_subscribers > 0:
            self.wait_for_subscribers()
        if self.start_delay > 0:
            self._stop.wait(self.start_delay)
        started = time.monotonic()
        publishers = self.publishers
        for _ in range(self.loop):
            t_wall0 = time.monotonic()
            t_log0 = None
            for conn, log_ns, data in self.reader.messages(connections=self.connections):
                if self._stop.is_set():
                    break
                if self.rate > 0:
                    if t_log0 is None:
                        t_log0 = log_ns
                    delay = t_wall0 + (log_ns - t_log0) * 1e-9 / self.rate - time.monotonic()
                    if delay > 0 and self._stop.wait(delay):
                        break
                publishers[conn.id].publish(bytes(data))
                self.stats.messages += 1
                self.stats.per_topic[conn.topic] += 1
            if self._stop.is_set():
                break
        self.wait_for_acks(self.ack_timeout)
        self.stats.wall_time = time.monotonic() - started
        return self.stats

    def wait_for_acks(self, timeout: float) -> bool:
        """
        Block until every reliable publisher's data is acknowledged (or `timeout` s).

        A publisher destroyed right after a fast burst would drop what is still unsent.
        """
        deadline = time.monotonic() + timeout
        done = True
        for pub in set(self.publishers.values()):
            left = max(0.0, deadline - time.monotonic())
            done &= pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
        return done

    def close(self) -> None:
        self.reader.close()
        if self._own_node:
            self.node.destroy_node()
        else:
            for pub in set(self.publishers.values()):
                self.node.destroy_publisher(pub)
        self.publishers = {}


def _open_reader(path: Path) -> Reader:
    if not path.exists():
        raise BagError(f'{path}: no such file or directory')
    try:
        reader = Reader(path)
        reader.open()
    except Exception as err:  # noqa: BLE001
        raise BagError(f'{path}: not a readable rosbag2 ({one_line(err)})') from None
    return reader


def play(bag_path: str | Path, rate: float = 1.0, topics: list[str] | None = None,
         node: Node | None = None, start_delay: float = 0.0, **kwargs: Any) -> PlayStats:
    """
    Play a bag and return PlayStats.

    rclpy is initialised (and shut down) here if it is not already; otherwise `node` (or a fresh
    one) on the current context is used.
    """
    own_init = not rclpy.ok()
    if own_init:
        rclpy.init()
    try:
        player = BagPlayer(
            bag_path, node=node, rate=rate, topics=topics, start_delay=start_delay, **kwargs
        )
        try:
            return player.play()
        finally:
            player.close()
    finally:
        if own_init:
            rclpy.shutdown()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='bag_play', description='Play a rosbag2 (.mcap, .db3 or dir) into ROS 2.'
    )
    parser.add_argument('bag', type=Path)
    parser.add_argument(
        '--rate', type=float, default=1.0, help='1 = recorded timing, 0 = as fast as possible'
    )
    parser.add_argument('--topics', nargs='+', help='play only these topics (bag names)')
    parser.add_argument(
        '--remap', nargs='+', metavar='OLD:=NEW', help='publish a bag topic under another name'
    )
    parser.add_argument(
        '--qos',
        choices=QOS_CHOICES,
        default='reliable',
        help='publisher QoS (reliable is also received by sensor_data subscribers)',
    )
    parser.add_argument(
        '--depth', type=int, default=0, help='history depth of reliable publishers (0 = keep all)'
    )
    parser.add_argument(
        '--start-delay', type=float, default=0.0, metavar='S', help='s to wait before playing'
    )
    parser.add_argument('--wait-subscribers', type=int, default=0, metavar='N',
                        help='wait until every topic has N subscribers (at most --wait-timeout s)')
    parser.add_argument('--wait-timeout', type=float, default=10.0, metavar='S')
    parser.add_argument('--loop', type=int, default=1, metavar='N', help='play N times')
    args = parser.parse_args(argv)
    try:
        remap = parse_remaps(args.remap)
    except ValueError as err:
        parser.error(str(err))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    player = None
    try:
        player = BagPlayer(args.bag, rate=args.rate, topics=args.topics, remap=remap, qos=args.qos,
                           depth=args.depth, start_delay=args.start_delay, loop=args.loop,
                           wait_subscribers=args.wait_subscribers, wait_timeout=args.wait_timeout)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: player.stop())
        for topic, reason in player.stats.skipped_topics.items():
            print(f'bag_play: skipping {topic}: {reason}', file=sys.stderr)
        stats = player.play()
        print(f'bag_play: {stats.summary()}', flush=True)
        return 0
    except (BagError, ValueError) as err:
        print(f'bag_play: {err}', file=sys.stderr)
        return 2
    finally:
        if player is not None:
            player.close()
        rclpy.shutdown()


if __name__ == '__main__':
    sys.exit(main())
