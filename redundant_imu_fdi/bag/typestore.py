"""
The rosbags typestore (Jazzy + redundant_imu_fdi_msgs) and the shared bag plumbing.

Shared by the synthesizer, the reader, the player and the recorder (no rclpy here).
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path
import shutil
import struct
import sys
import tempfile

from rosbags.interfaces import Connection
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
from rosbags.typesys.store import Typestore

MSG_PACKAGE = 'redundant_imu_fdi_msgs'
MSG_NAMES = ('IsolationEvent', 'FdiHealth', 'FdiCalibration')
_SOURCE_MSG_DIR = Path(__file__).resolve().parents[2] / 'msg_defs' / 'msg'

IMU = 'sensor_msgs/msg/Imu'
VECTOR3_STAMPED = 'geometry_msgs/msg/Vector3Stamped'
FLOAT64 = 'std_msgs/msg/Float64'
STRING = 'std_msgs/msg/String'
TYPE_ALIASES = {'imu': IMU, 'vector3_stamped': VECTOR3_STAMPED, 'float64': FLOAT64}
FIELD_INDEX = {'x': 0, 'y': 1, 'z': 2}
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
_SUFFIX = {'mcap': '.mcap', 'sqlite3': '.db3'}


def msg_dir() -> Path:
    """
    Directory holding the project's .msg files.

    The installed share dir (ament index) wins, so bags carry the definitions the running
    nodes were built from; then the venv's own prefix (AMENT_PREFIX_PATH may be unset);
    then the source tree.
    """
    candidates: list[Path] = []
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory(MSG_PACKAGE)) / 'msg')
    except Exception:  # noqa: BLE001 - no ament index, or the package is not installed
        pass
    candidates += [Path(sys.prefix) / 'share' / MSG_PACKAGE / 'msg', _SOURCE_MSG_DIR]
    for directory in candidates:
        if all((directory / f'{name}.msg').is_file() for name in MSG_NAMES):
            return directory
    raise FileNotFoundError(
        f'{MSG_PACKAGE} .msg files not found in {[str(c) for c in candidates]}'
    )


@lru_cache(maxsize=1)
def typestore() -> Typestore:
    """Jazzy typestore with the MSG_NAMES messages registered (cached)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    directory = msg_dir()
    types = {}
    for name in MSG_NAMES:
        text = (directory / f'{name}.msg').read_text(encoding='utf-8')
        types.update(get_types_from_msg(text, f'{MSG_PACKAGE}/msg/{name}'))
    store.register(types)
    return store


def storage_of(path: Path, storage: str | None) -> str:
    """Storage plugin name: explicit, else from the suffix (.db3 -> sqlite3, else mcap)."""
    if storage is None:
        storage = 'sqlite3' if path.suffix == '.db3' else 'mcap'
    if storage not in STORAGES:
        raise ValueError(f'storage: {storage!r} is not one of {sorted(STORAGES)}')
    return storage


class BagFile:
    """
    A rosbags Writer (rosbag2 version 9) whose bag ends up at `path` on close().

    A path ending in .mcap / .db3 becomes that single storage file (rosbags and ros2 bag
    both read those without metadata.yaml; the MCAP file embeds the rosbag2 metadata);
    any other path becomes a rosbag2 directory. The bag is assembled in a temporary
    directory beside `path` and moved into place only by close(), so `path` never holds
    a half-written bag. MCAP chunks are zstd-compressed (storage compression) when
    `compress`; readers (rosbags, ros2 bag, Foxglove) decompress transparently.
    """

    def __init__(self, path: str | Path, storage: str | None = None, overwrite: bool = False,
                 compress: bool = True) -> None:
        self.path = Path(path)
        self.storage = storage_of(self.path, storage)
        self.single = self.path.suffix in ('.mcap', '.db3')
        if self.single and self.path.suffix != _SUFFIX[self.storage]:
            raise ValueError(
                f'path: suffix {self.path.suffix!r} does not match storage {self.storage!r}'
            )
        if self.path.exists() and not overwrite:
            raise FileExistsError(f'{self.path} exists already')
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = Path(tempfile.mkdtemp(prefix=f'.{self.path.name}.', dir=self.path.parent))
        self._inner = self._tmp / (self.path.stem if self.single else self.path.name)
        self.writer = Writer(self._inner, version=9, storage_plugin=STORAGES[self.storage])
        if compress and self.storage == 'mcap':
            self.writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        try:
            self.writer.open()
        except Exception:
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise

    def close(self) -> Path:
        """Finish the bag (index, metadata) and move it to `path`."""
        try:
            self.writer.close()
            if self.path.is_dir():
                shutil.rmtree(self.path)
            elif self.path.exists():
                self.path.unlink()
            if self.single:
                (self._inner / f'{self._inner.name}{_SUFFIX[self.storage]}').replace(self.path)
            else:
                self._inner.replace(self.path)
        finally:
            self.abort()
        return self.path

    def abort(self) -> None:
        """Drop an unfinished bag (no-op after close)."""
        if self.writer.storage is not None:
            self.writer.abort()
        shutil.rmtree(self._tmp, ignore_errors=True)


# opcode 0x05, record length, channel, sequence, log, publish
_MCAP_MESSAGE = struct.Struct('<BQHIQQ')
_MCAP_CHUNK_LIMIT = 2**20  # rosbags closes a chunk once it holds more than this


def message_writer(writer: Writer) -> Callable[[Connection, int, bytes | memoryview], None]:
    """
    Write like ``writer.write``, for rosbags' MCAP storage in one struct call.

    The same Message record; the bytes, chunk index and counters are those of
    ``writer.write``.

    rosbags builds each record through a BytesIO and six small writes, which is a third
    of the replay's time for a 50 Hz bag of six gyros; this is the bulk path. The
    connection is not checked against the writer's (the caller got it from
    add_connection). Any other storage, or per-message compression, gets writer.write.
    """
    storage = writer.storage
    if (not isinstance(storage, McapWriter) or writer.compression_mode == CompressionMode.MESSAGE
            or not all(hasattr(storage, a) for a in ('chunk', 'channel_stats', 'close_chunk',
                                                     'message_start_time', 'message_end_time'))):
        return writer.write
    counts, stats, pack, limit = (
        writer.counts,
        storage.channel_stats,
        _MCAP_MESSAGE.pack,
        _MCAP_CHUNK_LIMIT,
    )

    def write(connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        if timestamp < writer.min_timestamp:
            writer.min_timestamp = storage.message_start_time = timestamp
        if timestamp > writer.max_timestamp:
            writer.max_timestamp = storage.message_end_time = timestamp
        chunk = storage.chunk
        if timestamp < chunk.message_start_time:
            chunk.message_start_time = timestamp
        if timestamp > chunk.message_end_time:
            chunk.message_end_time = timestamp
        cid = connection.id
        bio = chunk.bio
        pos = bio.tell()
        chunk.msgs[cid].append((timestamp, pos))
        n = len(data)
        bio.write(pack(5, 22 + n, cid, 0, timestamp, timestamp))
        bio.write(data)
        counts[cid] += 1
        stats[cid] += 1
        if pos + 31 + n > limit:
            storage.close_chunk()

    return write


@contextmanager
def open_writer(path: str | Path, storage: str | None = None, overwrite: bool = False,
                compress: bool = True) -> Iterator[Writer]:
    """``BagFile`` as a context: closed (moved into place) on success, aborted on error."""
    bag = BagFile(path, storage, overwrite, compress)
    try:
        yield bag.writer
    except BaseException:
        bag.abort()
        raise
    bag.close()


# --- CDR layout of the input messages (XCDR1: alignment relative to the payload) ----------
# The synthesizer patches template messages and the reader picks one double out of each
# message, both without (de)serializing: this is the per-message path.
_U32 = (struct.Struct('>I'), struct.Struct('<I'))


def value_offset(data: bytes | memoryview, msgtype: str) -> int:
    """
    Byte offset of the first double of the vector that carries a sensor's value.

    Imu: angular_velocity, after header, orientation (4 doubles) and orientation_covariance
    (9); Vector3Stamped: vector; Float64: data. frame_id has variable length, so the
    offset is 4 (encapsulation) + align8(12 + len(frame_id) incl. NUL) [+ 104 for Imu].
    """
    if msgtype == FLOAT64:
        return 4
    (strlen,) = _U32[data[1] & 1].unpack_from(data, 12)
    base = 4 + ((12 + strlen + 7) & ~7)
    return base + 104 if msgtype == IMU else base


def little_endian(data: bytes | memoryview) -> bool:
    """CDR encapsulation byte 1: 1 = little endian (CDR_LE), 0 = big endian."""
    return bool(data[1] & 1)
