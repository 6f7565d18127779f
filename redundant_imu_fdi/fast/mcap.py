"""
Gyro samples of a chunked MCAP bag, decoded in blocks (bag/reader.py read_samples).

The reference reader goes message by message through rosbags and struct; here each
chunk is decompressed once (rosbags' own ``decompress``: the same checks) and a numba
kernel walks its records and picks stamp and value out of the fixed CDR layout of the
configured messages (sensor_msgs/Imu, geometry_msgs/Vector3Stamped, std_msgs/Float64:
typestore.value_offset), either byte order. The order is rosbags': chunks merged by log
time (then chunk offset), each chunk's messages stably sorted by log time.

Covered: one .mcap file with a chunk index whose chunks (those holding a configured
channel) do not overlap in time, and a rosbag2 directory (metadata.yaml beside one or several
such .mcap files, the layout ``ros2 bag record`` writes) whose files are all covered: rosbags
reads a directory's files one after the other in the order metadata.yaml lists them (not merged
by time), and so do the blocks here, each file with its own channel ids. Anything else (a .db3,
an unindexed file, overlapping chunks, per-message compression) returns None from
:func:`sample_blocks` and the caller takes the reference reader. A chunk the kernel cannot
decode (a truncated message) ends the blocks with ``Stop``: the caller continues with the
reference reader past the samples it already has, so that reader raises its own error at the
same sample.
"""
from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from numba import njit
import numpy as np
from redundant_imu_fdi.bag.typestore import FLOAT64, IMU

KIND = {IMU: 0, 'geometry_msgs/msg/Vector3Stamped': 1, FLOAT64: 2}


class Stop(Exception):
    """
    The kernel met what only the reference reader reports (``samples``.

    How many samples the blocks before held).
    """

    def __init__(self, samples: int) -> None:
        super().__init__(samples)
        self.samples = samples


@njit(cache=True)
def _u32(b, p, le):
    if le:
        return b[p] | (b[p + 1] << 8) | (b[p + 2] << 16) | (np.uint32(b[p + 3]) << 24)
    return (np.uint32(b[p]) << 24) | (b[p + 1] << 16) | (b[p + 2] << 8) | b[p + 3]


@njit(cache=True)
def _f64(b, p, le, tmp):
    for j in range(8):
        tmp[j] = b[p + j] if le else b[p + 7 - j]
    return tmp.view(np.float64)[0]


@njit(cache=True)
def decode_chunk(
    buf, start, stop, kind, nslot, slot_sensor, slot_off, o_sensor, o_stamp, o_value, o_time
):
    """
    Decode the Message records of one decompressed chunk into samples.

    Samples (sensor, stamp, value) and each sample's log time, in record order; returns
    (samples, status): status 0 ok, 1 a malformed record or truncated message (the
    reference reader's to report).
    """
    n = buf.shape[0]
    pos = 0
    k = 0
    tmp = np.empty(8, np.uint8)
    nchan = kind.shape[0]
    while pos < n:
        if pos + 9 > n:
            return k, 1
        op = buf[pos]
        size = 0
        for j in range(8):
            size |= np.int64(buf[pos + 1 + j]) << (8 * j)
        body = pos + 9
        if size < 0 or body + size > n:
            return k, 1
        pos = body + size
        if op != 5:
            continue
        if size < 22:
            return k, 1
        cid = np.int64(buf[body]) | (np.int64(buf[body + 1]) << 8)
        if cid >= nchan or kind[cid] < 0:
            continue
        t = np.int64(0)
        for j in range(8):
            t |= np.int64(buf[body + 6 + j]) << (8 * j)
        if t < start or t >= stop:
            continue
        d = body + 22
        dlen = size - 22
        if dlen < 2:
            return k, 1
        le = (buf[d + 1] & 1) != 0
        kd = kind[cid]
        if kd == 2:
            stamp = t * 1e-9
            base = 4
        else:
            if dlen < 16:
                return k, 1
            sec = np.int32(_u32(buf, d + 4, le))
            nsec = _u32(buf, d + 8, le)
            stamp = np.float64(sec) + np.float64(nsec) * 1e-9
            strlen = np.int64(_u32(buf, d + 12, le))
            base = 4 + ((12 + strlen + 7) & ~7)
            if kd == 0:
                base += 104
        for r in range(nslot[cid]):
            off = base + slot_off[cid, r]
            if off + 8 > dlen:
                return k, 1
            o_sensor[k] = slot_sensor[cid, r]
            o_stamp[k] = stamp
            o_value[k] = _f64(buf, d + off, le, tmp)
            o_time[k] = t
            k += 1
    return k, 0


def _tables(storage, wanted) -> tuple | None:
    """Per channel id: message kind (-1 = not read), slots (sensor, byte offset)."""
    conns = [
        c for c in storage.connections if c.topic in wanted and c.msgtype == wanted[c.topic][0]
    ]
    if not conns:
        return None
    top = max(c.id for c in storage.connections) + 1
    kind = np.full(top, -1, dtype=np.int64)
    nslot = np.zeros(top, dtype=np.int64)
    width = max(len(wanted[c.topic][1]) for c in conns)
    sensor = np.zeros((top, width), dtype=np.int64)
    off = np.zeros((top, width), dtype=np.int64)
    for c in conns:
        mt, slots = wanted[c.topic]
        kind[c.id] = KIND[mt]
        nslot[c.id] = len(slots)
        for r, (i, o) in enumerate(slots):
            sensor[c.id, r], off[c.id, r] = i, o
    return kind, nslot, sensor, off, {c.id for c in conns}


def sample_blocks(
    bag_path: str | Path, wanted: dict, reader=None
) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]] | None:
    """
    Yield blocks (sensor, stamp, value) in the reference reader's order.

    None when the bag is not covered (module docstring). ``wanted``: bag/reader._plan's
    topic -> (type, slots). ``reader``: the bag's open rosbags Reader (bag/reader.BagSource:
    the bag opened once), left open for its owner; None: the bag is opened here and closed
    after the last block.
    """
    from rosbags.rosbag2.storage_mcap import McapReader

    from redundant_imu_fdi.bag.reader import open_bag

    owned = reader is None
    if owned:
        reader = open_bag(bag_path)
    try:
        plans = _plans(reader, wanted, McapReader)
    except Exception:  # noqa: BLE001 - anything unexpected: the reference reader
        plans = None
    if not plans:
        if owned:
            reader.close()
        return None
    return _blocks(reader, plans, owned)


def _plans(reader, wanted: dict, mcap_reader: type) -> list[tuple] | None:
    """
    Plan the blocks of each storage file, in the reference reader's order.

    (storage, chunks, tables) per file; None if the bag is not covered.
    """
    storage = getattr(reader, 'storage', None)
    files = getattr(storage, 'storages', None)  # a rosbag2 directory: its files, in order
    if files is None:
        files = [storage]
    elif getattr(storage.metadata, 'compression_mode', '') == 'message':
        return None  # each message compressed on its own: the reference reader's
    plans = []
    for st in files:
        if not isinstance(st, mcap_reader) or not st.chunks or st.bio is None:
            return None
        tables = _tables(st, wanted)
        if tables is None:
            continue  # none of the configured topics in this file: nothing to read there
        ids = tables[4]
        chunks = [c for c in st.chunks if any(c.channel_count.get(i, 0) for i in ids)]
        chunks.sort(key=lambda c: c.chunk_start_offset)
        for a, b in zip(chunks, chunks[1:]):
            if a.message_end_time > b.message_start_time:
                return None  # overlapping chunks: rosbags' merge interleaves them
        plans.append((st, chunks, tables))
    return plans


def _blocks(reader, plans, close: bool = True):
    done = 0
    try:
        for storage, chunks, tables in plans:
            for block in _file_blocks(storage, chunks, tables, done):
                done += block[0].shape[0]
                yield block
    finally:
        if close:
            reader.close()


def _file_blocks(storage, chunks, tables, done: int):
    """One file's blocks; ``done``: the samples of the files before (for Stop)."""
    from rosbags.rosbag2.storage_mcap import decompress

    kind, nslot, sensor, off, _ = tables
    width = sensor.shape[1]
    bio = storage.bio
    for c in chunks:
        try:
            bio.seek(c.chunk_start_offset + 9 + 24)
            crc = int.from_bytes(bio.read(4), 'little')
            bio.seek(c.chunk_start_offset + 9 + 40 + len(c.compression))
            data = bio.read(c.compressed_size)
            if len(data) != c.compressed_size:
                raise Stop(done)
            raw = decompress(data, c.compression, c.uncompressed_size, crc)
        except Stop:
            raise
        except Exception:  # noqa: BLE001 - the reference reader reports it
            raise Stop(done) from None
        buf = np.frombuffer(raw, dtype=np.uint8)
        cap = (buf.size // 31 + 1) * width
        o_sensor, o_stamp = np.empty(cap, np.int64), np.empty(cap)
        o_value, o_time = np.empty(cap), np.empty(cap, np.int64)
        k, status = decode_chunk(
            buf,
            c.message_start_time,
            c.message_end_time + 1,
            kind,
            nslot,
            sensor,
            off,
            o_sensor,
            o_stamp,
            o_value,
            o_time,
        )
        if status:
            raise Stop(done)
        t = o_time[:k]
        if k > 1 and np.any(t[1:] < t[:-1]):
            order = np.argsort(t, kind='stable')
            o_sensor, o_stamp, o_value = (
                o_sensor[:k][order],
                o_stamp[:k][order],
                o_value[:k][order],
            )
        done += k
        yield o_sensor[:k], o_stamp[:k], o_value[:k]


def warm() -> None:
    """Load the kernel with the types of the real calls (monitor_kernel.warm)."""
    i8 = np.int64
    decode_chunk(
        np.frombuffer(b'', dtype=np.uint8),
        0,
        1,
        np.zeros(1, i8),
        np.zeros(1, i8),
        np.zeros((1, 1), i8),
        np.zeros((1, 1), i8),
        np.zeros(0, i8),
        np.zeros(0),
        np.zeros(0),
        np.zeros(0, i8),
    )
