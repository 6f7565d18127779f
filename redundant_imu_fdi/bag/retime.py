"""
Copy a rosbag2 with one topic's header stamps altered: a sensor with a bad clock.

``python -m redundant_imu_fdi.bag.retime SRC DST --topic /gyros/gyro_2 --offset 0.7 --start 4``
adds 0.7 s to ``header.stamp`` of every /gyros/gyro_2 message whose stamp is >= SRC's first
stamp + 4 s (``--count 1``: only the first such message). Log times stay as they were
(the samples still arrive when they did: only the driver's stamp is wrong), every other
message is copied byte for byte. Stamped types only (Imu, Vector3Stamped: the stamp is
the first field after the CDR encapsulation header); the sum is clamped to the int32
seconds of builtin_interfaces/Time.
"""
from __future__ import annotations

import argparse
from pathlib import Path
import struct
import sys

from rosbags.rosbag2 import Reader

from .typestore import IMU, open_writer, typestore, VECTOR3_STAMPED

_STAMP = (struct.Struct('>iI'), struct.Struct('<iI'))
_SEC_MAX = 2**31 - 1


def _shift(data: bytes, offset_ns: int) -> bytes:
    fmt = _STAMP[data[1] & 1]
    sec, nsec = fmt.unpack_from(data, 4)
    ns = min(max(sec * 1_000_000_000 + nsec + offset_ns, 0), _SEC_MAX * 1_000_000_000)
    buf = bytearray(data)
    fmt.pack_into(buf, 4, *divmod(ns, 1_000_000_000))
    return bytes(buf)


def retime(src: str | Path, dst: str | Path, topic: str, offset: float, start: float = 0.0,
           count: int | None = None, overwrite: bool = False) -> int:
    """
    Write ``dst``.

    ``src`` with ``offset`` s added to the header stamps of ``topic`` from ``start`` s after the
    bag's first stamp (``count`` messages, None = all). Returns the number of messages altered.
    """
    offset_ns = int(round(offset * 1e9))
    store = typestore()
    altered = 0
    with Reader(Path(src)) as reader, open_writer(dst, overwrite=overwrite) as writer:
        conns = {}
        for c in reader.connections:
            if c.topic == topic and c.msgtype not in (IMU, VECTOR3_STAMPED):
                raise ValueError(f'topic: {topic} is {c.msgtype}, which has no header stamp')
            conns[c.id] = writer.add_connection(c.topic, c.msgtype, typestore=store)
        if topic not in {c.topic for c in reader.connections}:
            raise ValueError(f'topic: {topic} is not in {src}')
        t_first = None
        for conn, log_ns, data in reader.messages():
            if conn.topic == topic:
                sec, nsec = _STAMP[data[1] & 1].unpack_from(data, 4)
                stamp = sec + nsec * 1e-9
                t_first = stamp if t_first is None else t_first
                if stamp >= t_first + start - 1e-9 and (count is None or altered < count):
                    data = _shift(data, offset_ns)
                    altered += 1
            writer.write(conns[conn.id], log_ns, bytes(data))
    return altered


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog='python -m redundant_imu_fdi.bag.retime', description=__doc__.strip().splitlines()[0]
    )
    p.add_argument('src', type=Path)
    p.add_argument('dst', type=Path)
    p.add_argument('--topic', required=True)
    p.add_argument(
        '--offset', type=float, required=True, metavar='S', help='s added to the header stamp'
    )
    p.add_argument(
        '--start',
        type=float,
        default=0.0,
        metavar='S',
        help='from this many s after the first stamp',
    )
    p.add_argument('--count', type=int, default=None, help='alter only this many messages')
    p.add_argument('--overwrite', action='store_true')
    args = p.parse_args(argv)
    try:
        n = retime(
            args.src, args.dst, args.topic, args.offset, args.start, args.count, args.overwrite
        )
    except (OSError, ValueError) as e:
        print(f'retime: {e}', file=sys.stderr)
        return 1
    print(f'wrote {args.dst}: {n} stamps of {args.topic} moved by {args.offset:+g} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
