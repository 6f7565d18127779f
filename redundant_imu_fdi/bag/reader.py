"""
Read gyro (and accelerometer) samples, and the simulator's truth, from a rosbag2.

The bag is a .mcap, a .db3 or a dir.

Only the configured topics are read, and each sample is picked out of the CDR bytes at
its known offset instead of deserializing the message (typestore.value_offset): this is
the replay's input path. rosbags' rosbag2 Reader is used rather than AnyReader: it opens
the same storages (.mcap, .db3, a rosbag2 directory) without parsing every message
definition in the bag, which costs more than reading a 30 s bag.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
import json
from pathlib import Path
import struct
from typing import Any, NamedTuple

import numpy as np
from rosbags.rosbag2 import Reader

from .typestore import (
    FIELD_INDEX, FLOAT64, IMU, STRING, TYPE_ALIASES, typestore, value_offset, VECTOR3_STAMPED,
)

TRUTH_RATE_TOPIC = '/truth/angular_velocity'
TRUTH_FAULTS_TOPIC = '/truth/faults'
TRUTH_INFO_TOPIC = '/truth/info'
INPUT_TYPES = (IMU, VECTOR3_STAMPED, FLOAT64)

_STAMP = (struct.Struct('>iI'), struct.Struct('<iI'))
_DOUBLE = (struct.Struct('>d'), struct.Struct('<d'))


#: ``tee(connection, log_ns, data)``: sees every raw message of the bag (read_samples).
Tee = Callable[[Any, int, bytes], None]


class BagError(RuntimeError):
    """An unreadable bag, or one without any of the configured topics (one-line reason)."""


class Truth(NamedTuple):
    t: np.ndarray  # (n,) stamps, s
    true_rate: np.ndarray  # (n, 3) rad/s, body frame
    faults: list[dict[str, Any]]  # /truth/faults JSON (sensor, kind, onset, onset_stamp, ...)


def one_line(err: BaseException) -> str:
    text = ' '.join(str(err).split()) or type(err).__name__
    return text if len(text) <= 200 else text[:197] + '...'


def _open(bag_path: str | Path) -> Reader:
    path = Path(bag_path)
    if not path.exists():
        raise BagError(f'{path}: no such file or directory')
    if path.is_dir() and not (path / 'metadata.yaml').exists():
        inside = sorted(p.name for p in path.iterdir() if p.suffix in ('.mcap', '.db3'))
        if not inside:
            raise BagError(f'{path}: no bag in it (a directory without metadata.yaml or any '
                           '.mcap / .db3 file)')
        raise BagError(f'{path}: a directory without metadata.yaml, not a rosbag2 directory; '
                       f"give the bag file itself ({', '.join(inside[:3])})")
    try:
        reader = Reader(path)
        reader.open()
    except Exception as err:  # noqa: BLE001 - rosbags raises many kinds on a bad file
        raise BagError(f'{path}: not a readable rosbag2 ({one_line(err)})') from None
    return reader


def open_bag(bag_path: str | Path) -> Reader:
    """Open the bag with rosbags' Reader (BagError if it cannot be): the caller closes it."""
    return _open(bag_path)


def sample_plan(bag_path: str | Path, topics: Sequence[str], types: Sequence[str],
                fields: Sequence[str]) -> dict[str, tuple[str, list[tuple[int, int]]]]:
    """
    Plan what read_samples reads of the bag.

    Topic -> (message type, [(sensor, byte offset of the value in the vector)]); its checks and
    errors.
    """
    types, fields = _resolve(topics, types, fields)
    reader = _open(bag_path)
    try:
        return _plan(reader, topics, types, fields, bag_path)
    finally:
        reader.close()


def bag_topics(bag_path: str | Path) -> dict[str, str]:
    """Topic -> message type of every connection in the bag."""
    reader = _open(bag_path)
    try:
        return {c.topic: c.msgtype for c in reader.connections}
    finally:
        reader.close()


def _resolve(
    topics: Sequence[str], types: Sequence[str], fields: Sequence[str]
) -> tuple[list[str], list[str]]:
    m = len(topics)
    types = list(types) * m if len(types) == 1 else list(types)
    fields = list(fields) * m if len(fields) == 1 else list(fields)
    if len(types) != m or len(fields) != m:
        raise ValueError(f'types/fields: need 1 or {m} entries, got {len(types)}/{len(fields)}')
    types = [TYPE_ALIASES.get(t, t) for t in types]
    for i, (t, f) in enumerate(zip(types, fields)):
        if t not in INPUT_TYPES:
            raise ValueError(f'types: {t!r} (sensor {i}) is not imu, vector3_stamped or float64')
        if t != FLOAT64 and f not in FIELD_INDEX:
            raise ValueError(f'fields: {f!r} (sensor {i}) is not x, y or z')
    return types, fields


#: bytes from an Imu's angular_velocity to its linear_acceleration (the vector and its
#: 9-double covariance)
ACCEL_AFTER_GYRO = 96


def read_samples(bag_path: str | Path, topics: Sequence[str], types: Sequence[str],
                 fields: Sequence[str], tee: Tee | None = None,
                 accel: tuple[Sequence[str], Sequence[str], Sequence[str]] | None = None,
                 ) -> Iterator[tuple[int, float, float]]:
    """
    (channel, stamp_s, value) of every configured gyro and accelerometer, in bag (log-time) order.

    topics/types/fields: one per sensor (types and fields may be one for all; types are
    the node's aliases imu / vector3_stamped / float64 or full names). Sensors may share
    a topic (two 3-axis IMUs as six channels): a message then yields one sample per
    sensor on it, in sensor order. The stamp is header.stamp; Float64 has none and is
    stamped by its log time (the node stamps it on arrival). Values are returned as
    written, NaN and inf included: rejecting them is the consumer's job.

    ``tee``: called with (connection, log_ns, data) for *every* message of the bag, in
    the same order, before that message's samples are yielded: the replay copies the
    bag in the pass that reads it. An exception it raises propagates unchanged.

    A configured topic recorded with another type is not read (its samples would be
    misread). The bag is opened and checked here, before the first sample, so BagError
    (unreadable bag, or none of the configured topics with its configured type) is
    raised by this call rather than by the first next().

    ``accel`` (topics, types, fields) of accelerometer channels: they yield
    index len(topics) + j, from ``linear_acceleration`` (Imu) or the vector
    (Vector3Stamped); Float64 is refused.
    """
    source = BagSource(bag_path, topics, types, fields, accel)
    return source.samples(tee, close=True)


class BagSource:
    """
    One bag, opened once: its connections, the plan of the configured channels, its samples.

    What a replay needs of the bag comes from this one open reader: the connections (the copy,
    topics_not_read, the progress bar), :attr:`wanted` (the plan read_samples follows), the
    samples (:meth:`samples`) and the reader itself for the compiled block reader
    (fast/mcap.sample_blocks). Opened and checked at construction (BagError, ValueError as
    read_samples raises them); the caller closes it (or a context manager does).
    """

    def __init__(self, bag_path: str | Path, topics: Sequence[str], types: Sequence[str],
                 fields: Sequence[str],
                 accel: tuple[Sequence[str], Sequence[str], Sequence[str]] | None = None) -> None:
        types, fields = _resolve(topics, types, fields)
        extra: list[tuple[str, str, str, int]] = []
        if accel is not None and len(accel[0]):
            a_types, a_fields = _resolve(accel[0], accel[1], accel[2])
            if FLOAT64 in a_types:
                raise ValueError('accel types: float64 has no linear_acceleration')
            extra = [
                (t, mt, f, ACCEL_AFTER_GYRO if mt == IMU else 0)
                for t, mt, f in zip(accel[0], a_types, a_fields)
            ]
        self.path = bag_path
        self.reader = _open(bag_path)
        try:
            #: topic -> (message type, [(channel, byte offset of the value in its vector)])
            self.wanted = _plan(self.reader, topics, types, fields, bag_path, extra)
        except BaseException:
            self.reader.close()
            raise
        #: every connection of the bag, read once at the open
        self.connections = list(self.reader.connections)

    def samples(self, tee: Tee | None = None,
                close: bool = False) -> Iterator[tuple[int, float, float]]:
        """read_samples' (channel, stamp, value) from this reader; ``close``: close it after."""
        return _samples(self.reader, self.path, self.wanted, tee, close)

    def close(self) -> None:
        """Close the reader (a second call does nothing)."""
        if self.reader is not None:
            self.reader.close()
            self.reader = None

    def __enter__(self) -> 'BagSource':
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _plan(reader: Reader, topics, types, fields, bag_path,
          extra=()) -> dict[str, tuple[str, list[tuple[int, int]]]]:
    present = {c.topic: c.msgtype for c in reader.connections}
    wanted: dict[str, tuple[str, list[tuple[int, int]]]] = {}
    for i, (topic, mt, f) in enumerate(zip(topics, types, fields)):
        if present.get(topic) == mt:
            wanted.setdefault(topic, (mt, []))[1].append(
                (i, 0 if mt == FLOAT64 else 8 * FIELD_INDEX[f])
            )
    for j, (topic, mt, f, shift) in enumerate(extra):
        if present.get(topic) == mt:
            wanted.setdefault(topic, (mt, []))[1].append(
                (len(topics) + j, shift + 8 * FIELD_INDEX[f])
            )
    if not wanted:
        found = ', '.join(f'{t} [{present[t]}]' for t in topics if t in present) or 'none of them'
        raise BagError(f'{bag_path}: none of the configured topics with their configured types '
                       f"({', '.join(dict.fromkeys(topics))}); present: {found}")
    return wanted


def _raw(reader: Reader, conns, bag_path) -> Iterator[tuple[Any, int, bytes]]:
    """reader.messages, its failures (corrupt chunk, index, ...) as BagError."""
    try:
        yield from reader.messages(connections=conns)
    except Exception as err:  # noqa: BLE001
        raise BagError(f'{bag_path}: unreadable ({one_line(err)})') from None


def _samples(reader: Reader, bag_path, wanted, tee: Tee | None = None,
             close: bool = False) -> Iterator[tuple[int, float, float]]:
    try:
        conns = [
            c for c in reader.connections if c.topic in wanted and c.msgtype == wanted[c.topic][0]
        ]
        plans = {c.id: wanted[c.topic] for c in conns}
        read = reader.connections if tee is not None else conns
        stamp_le, stamp_be = _STAMP[1].unpack_from, _STAMP[0].unpack_from
        double = (_DOUBLE[0].unpack_from, _DOUBLE[1].unpack_from)
        for conn, log_ns, data in _raw(reader, read, bag_path):
            if tee is not None:
                tee(conn, log_ns, data)
            plan = plans.get(conn.id)
            if plan is None:
                continue
            mt, slots = plan
            try:
                le = data[1] & 1
                if mt == FLOAT64:
                    stamp = log_ns * 1e-9
                    base = 4
                else:
                    sec, nsec = (stamp_le if le else stamp_be)(data, 4)
                    stamp = sec + nsec * 1e-9
                    base = value_offset(data, mt)
                unpack = double[le]
                values = [unpack(data, base + off)[0] for _, off in slots]
            except (struct.error, IndexError) as err:
                raise BagError(f'{bag_path}: truncated message ({one_line(err)})') from None
            for (i, _), value in zip(slots, values):
                yield i, stamp, value
    finally:
        if close:
            reader.close()


def _read_strings(reader: Reader, topic: str) -> list[str]:
    conns = [c for c in reader.connections if c.topic == topic and c.msgtype == STRING]
    return [
        typestore().deserialize_cdr(d, STRING).data
        for _, _, d in reader.messages(connections=conns)
    ]


def read_truth(bag_path: str | Path) -> Truth | None:
    """Return the simulator's truth (synth.write_sim_bag topics); None if the bag has none."""
    reader = _open(bag_path)
    try:
        conns = [
            c
            for c in reader.connections
            if c.topic == TRUTH_RATE_TOPIC and c.msgtype == VECTOR3_STAMPED
        ]
        if not conns:
            return None
        t, w = [], []
        for _, _, data in reader.messages(connections=conns):
            le = data[1] & 1
            sec, nsec = _STAMP[le].unpack_from(data, 4)
            t.append(sec + nsec * 1e-9)
            w.append(
                struct.unpack_from(
                    '<3d' if le else '>3d', data, value_offset(data, VECTOR3_STAMPED)
                )
            )
        texts = _read_strings(reader, TRUTH_FAULTS_TOPIC)
        faults = json.loads(texts[0]) if texts else []
        return Truth(np.asarray(t), np.asarray(w, dtype=float).reshape(-1, 3), faults)
    except BagError:
        raise
    except Exception as err:  # noqa: BLE001
        raise BagError(f'{bag_path}: unreadable truth ({one_line(err)})') from None
    finally:
        reader.close()


def read_info(bag_path: str | Path) -> dict[str, Any] | None:
    """/truth/info JSON (seed, sample_rate, noise_std, axes, trajectory, ...) or None."""
    reader = _open(bag_path)
    try:
        texts = _read_strings(reader, TRUTH_INFO_TOPIC)
        return json.loads(texts[0]) if texts else None
    finally:
        reader.close()
