"""
MIMU4444 inertial-sensor array (8 MPU-9150-class IMUs on one board).

The ``data.bin`` packet stream of the Carlsson et al. calibration recordings (pure numpy, no ROS).

Packet (106 bytes, every integer big-endian)::

    0       0xAA                      header
    1-2     uint16 packet counter     (+1 per packet; a gap = packets lost on the link)
    3       0x64                      header
    4-7     uint32 timestamp          64 MHz ticks, wraps every 2**32 / 64e6 = 67.1 s
    8-103   8 IMUs x (acc x, y, z, gyro x, y, z), int16
    104-105 uint16 checksum           sum of bytes 0-103 mod 65536

Reading: every offset i with b[i] = 0xAA and b[i+3] = 0x64 is a candidate; the checksums
of all candidates come from one cumulative sum of the bytes (sum b[i:i+104] =
C[i+104] - C[i]); valid candidates are taken greedily from the start, skipping any that
overlaps the packet taken before it (a header pattern inside a packet's payload). So the
stream resynchronises after stray or corrupt bytes. A candidate with a bad checksum that
overlaps no accepted packet is a bad packet (dropped, counted).

Time: the tick differences are taken modulo 2**32 as signed 32-bit values (a wrap is a
small positive step, a small backward step stays negative), summed, and divided by
64 MHz: t[0] = 0 s.

Scales (shared README): gyro 1/16.4 deg/s per LSB (+-2000 deg/s), accelerometer
9.80665/2048 m/s^2 per LSB (+-16 g). Saturated: raw +-32767 or -32768 (the clip values).
Values are in each IMU's own axes; :data:`ROTATIONS` maps them to the board frame.
"""
from __future__ import annotations

import csv
import dataclasses
from dataclasses import dataclass, field
import math
from pathlib import Path

import numpy as np

from .recording import ImuRecording, ImuStream

PACKET = 106
N_IMU = 8
HEADER0, HEADER3 = 0xAA, 0x64
TICK_HZ = 64e6
GYRO_LSB = math.radians(1.0 / 16.4)  # rad/s per LSB
ACCEL_LSB = 9.80665 / 2048.0  # m/s^2 per LSB
RAW_MAX = 32767
#: |value| at or above this is saturated: half an LSB under the largest raw value, so
#: raw +-32767 and -32768 are caught and raw 32766 is not (rad/s).
GYRO_SATURATION_LIMIT = (RAW_MAX - 0.5) * GYRO_LSB
ACCEL_SATURATION_LIMIT = (RAW_MAX - 0.5) * ACCEL_LSB
NAMES = tuple(f'imu_{k + 1}' for k in range(N_IMU))

_TOP = np.eye(3)
_BOTTOM = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
#: (8, 3, 3): rows of ROTATIONS[k] = IMU k+1's x, y, z axes in the board frame (shared
#: README): IMUs 1, 3, 5, 7 on the top face, identity; 2, 4, 6, 8 on the bottom face.
#: A board-frame rate w reads as ROTATIONS[k] @ w in the IMU's axes.
ROTATIONS = np.stack([_TOP if k % 2 == 0 else _BOTTOM for k in range(N_IMU)])
ROTATIONS.flags.writeable = False

#: IMU positions (m, board frame) of the shared IMU_positions.csv, for when it is absent.
POSITIONS = np.array([
    [-0.00945, 0.00945, 0.001], [-0.00945, 0.00945, -0.001],
    [-0.00945, -0.00945, 0.001], [-0.00945, -0.00945, -0.001],
    [0.00945, 0.00945, 0.001], [0.00945, 0.00945, -0.001],
    [0.00945, -0.00945, 0.001], [0.00945, -0.00945, -0.001],
])
POSITIONS.flags.writeable = False


class Mimu4444Error(ValueError):
    """A file that holds no valid MIMU4444 packet (one-line reason)."""


@dataclass(frozen=True, eq=False)
class ReadStats:
    """What the reader found in the byte stream."""

    packets: int  # accepted (valid checksum)
    bad_checksum: int  # header candidates with a bad checksum, outside accepted packets
    skipped_bytes: int  # bytes not in an accepted packet (stray, corrupt, truncated tail)
    lost_packets: int  # counter gaps between accepted packets (link losses)
    backward_steps: int  # timestamp steps < 0 (after unwrapping)
    first_offset: int  # byte offset of the first accepted packet


@dataclass(frozen=True, eq=False)
class Mimu4444Data:
    """One recording: N packets of 8 IMUs, values in each IMU's own axes (SI units)."""

    t: np.ndarray  # (N,) s, t[0] = 0
    gyro: np.ndarray  # (N, 8, 3) rad/s
    accel: np.ndarray  # (N, 8, 3) m/s^2
    gyro_saturated: np.ndarray  # (N, 8, 3) bool
    accel_saturated: np.ndarray  # (N, 8, 3) bool
    counter: np.ndarray  # (N,) uint16 packet counter
    ticks: np.ndarray  # (N,) int64 unwrapped 64 MHz ticks, from the first packet's raw value
    stats: ReadStats
    rotations: np.ndarray = field(default_factory=lambda: ROTATIONS)
    positions: np.ndarray = field(default_factory=lambda: POSITIONS)

    @property
    def n(self) -> int:
        return int(self.t.shape[0])

    def sample_rate(self) -> float:
        """Median packet rate (Hz); 0 with fewer than 2 packets."""
        d = np.diff(self.t)
        d = d[d > 0]
        return float(1.0 / np.median(d)) if d.size else 0.0

    def board_gyro(self) -> np.ndarray:
        """(N, 8, 3) rates in the board frame: R_k^T w_k (rows of R_k = IMU axes)."""
        return np.einsum('kij,nki->nkj', self.rotations, self.gyro)


def _find_packets(b: np.ndarray) -> tuple[np.ndarray, int]:
    """Offsets of the accepted packets and the number of bad-checksum candidates."""
    n = b.shape[0]
    if n < PACKET:
        return np.zeros(0, np.int64), 0
    last = n - PACKET  # last offset that holds a whole packet
    cand = np.flatnonzero((b[: last + 1] == HEADER0) & (b[3: last + 4] == HEADER3))
    csum = np.zeros(n + 1, np.int64)
    np.cumsum(b, out=csum[1:])
    total = (csum[cand + 104] - csum[cand]) & 0xFFFF
    stored = (b[cand + 104].astype(np.int64) << 8) | b[cand + 105]
    ok = total == stored
    good = cand[ok]
    # greedy: take a valid candidate unless it overlaps the one taken before it
    if good.size > 1 and np.any(np.diff(good) < PACKET):
        keep, nxt = [], -1
        for off in good.tolist():
            if off >= nxt:
                keep.append(off)
                nxt = off + PACKET
        good = np.asarray(keep, np.int64)
    bad = cand[~ok]
    if bad.size and good.size:
        # a bad candidate inside an accepted packet is a header pattern in its payload
        j = np.searchsorted(good, bad, side='right') - 1
        inside = (j >= 0) & (bad < good[np.maximum(j, 0)] + PACKET)
        bad = bad[~inside]
    return good.astype(np.int64), int(bad.size)


def _unwrap(raw: np.ndarray) -> tuple[np.ndarray, int]:
    """uint32 ticks -> int64 ticks from raw[0]: signed 32-bit differences, summed."""
    d = np.diff(raw.astype(np.int64)) & 0xFFFFFFFF
    d = np.where(d >= 1 << 31, d - (1 << 32), d)
    ticks = np.concatenate([[0], np.cumsum(d)])
    return ticks, int(np.count_nonzero(d < 0))


def parse(data: bytes | bytearray | memoryview | np.ndarray) -> Mimu4444Data:
    """
    Decode a MIMU4444 byte stream (module docstring).

    Raises Mimu4444Error if it holds no valid packet.
    """
    b = (
        np.frombuffer(data, dtype=np.uint8)
        if not isinstance(data, np.ndarray)
        else data.astype(np.uint8, copy=False)
    )
    offsets, bad = _find_packets(b)
    if offsets.size == 0:
        raise Mimu4444Error(f'no valid MIMU4444 packet in {b.shape[0]} bytes '
                            f'({bad} header(s) with a bad checksum)')
    rows = b[offsets[:, None] + np.arange(PACKET)]  # (N, 106)
    n = rows.shape[0]
    raw_ts = rows[:, 4:8].copy().view('>u4').reshape(n)
    counter = rows[:, 1:3].copy().view('>u2').reshape(n)
    values = rows[:, 8:104].copy().view('>i2').reshape(n, N_IMU, 6).astype(np.int32)
    acc_raw, gyro_raw = values[:, :, :3], values[:, :, 3:]
    ticks, backward = _unwrap(raw_ts)
    steps = np.diff(counter.astype(np.int64)) & 0xFFFF
    lost = int(np.sum(np.maximum(steps - 1, 0)))
    stats = ReadStats(packets=n, bad_checksum=bad, skipped_bytes=int(b.shape[0] - n * PACKET),
                      lost_packets=lost, backward_steps=backward, first_offset=int(offsets[0]))
    return Mimu4444Data(
        t=ticks / TICK_HZ,
        gyro=gyro_raw * GYRO_LSB,
        accel=acc_raw * ACCEL_LSB,
        gyro_saturated=np.abs(gyro_raw) >= RAW_MAX,
        accel_saturated=np.abs(acc_raw) >= RAW_MAX,
        counter=counter.astype(np.uint16),
        ticks=ticks,
        stats=stats,
    )


def read(path: str | Path, positions: str | Path | None = None) -> Mimu4444Data:
    """
    Read a ``data.bin``.

    Positions from ``positions`` (an IMU_positions.csv), else from an IMU_positions.csv in the
    file's directory or its parent, else :data:`POSITIONS`.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as e:
        raise Mimu4444Error(f'{p}: cannot read ({e.strerror or e})') from None
    try:
        rec = parse(raw)
    except Mimu4444Error as e:
        raise Mimu4444Error(f'{p}: {e}') from None
    csv_path = Path(positions) if positions is not None else _find_positions(p)
    if csv_path is not None:
        rec = dataclasses.replace(rec, positions=read_positions(csv_path))
    return rec


def _find_positions(p: Path) -> Path | None:
    for d in (p.parent, p.parent.parent):
        c = d / 'IMU_positions.csv'
        if c.is_file():
            return c
    return None


def read_positions(path: str | Path) -> np.ndarray:
    """(8, 3) positions (m) from IMU_positions.csv: rows x, y, z; columns IMU 1..8."""
    with open(path, newline='', encoding='utf-8') as f:
        rows = [r for r in csv.reader(f) if r and r[0].strip()]
    table = {r[0].strip().lower(): r[1:] for r in rows[1:]}
    try:
        out = np.array([[float(v) for v in table[a]] for a in ('x', 'y', 'z')]).T
    except (KeyError, ValueError) as e:
        raise Mimu4444Error(f'{path}: expected rows x, y, z of {N_IMU} numbers ({e})') from None
    if out.shape != (N_IMU, 3):
        raise Mimu4444Error(f'{path}: expected {N_IMU} IMU columns, got {out.shape[0]}')
    return out


def looks_like(head: bytes) -> bool:
    """Return True if ``head`` (the first bytes of a file) holds a valid packet near its start."""
    b = np.frombuffer(head, np.uint8)
    offsets, _ = _find_packets(b[: 4 * PACKET])
    return offsets.size > 0


def encode(t_ticks: np.ndarray, gyro_raw: np.ndarray, accel_raw: np.ndarray,
           counter: np.ndarray | None = None) -> bytes:
    """
    Packets from raw values (tests, synthetic files).

    Ticks (N,) taken mod 2**32, gyro_raw / accel_raw (N, 8, 3) int16 LSB. The inverse of
    :func:`parse`.
    """
    ticks = np.asarray(t_ticks, np.int64)
    n = ticks.shape[0]
    rows = np.zeros((n, PACKET), np.uint8)
    rows[:, 0], rows[:, 3] = HEADER0, HEADER3
    cnt = np.arange(n) if counter is None else np.asarray(counter)
    rows[:, 1:3] = (cnt.astype(np.int64) & 0xFFFF).astype('>u2').view(np.uint8).reshape(n, 2)
    rows[:, 4:8] = (ticks & 0xFFFFFFFF).astype('>u4').view(np.uint8).reshape(n, 4)
    vals = np.concatenate([np.asarray(accel_raw), np.asarray(gyro_raw)], axis=2).reshape(n, 48)
    rows[:, 8:104] = vals.astype('>i2').view(np.uint8).reshape(n, 96)
    s = rows[:, :104].sum(axis=1, dtype=np.int64) & 0xFFFF
    rows[:, 104:106] = s.astype('>u2').view(np.uint8).reshape(n, 2)
    return rows.tobytes()


def to_recording(data: Mimu4444Data, source: str = '') -> ImuRecording:
    """
    Return the generic form (formats.ImuRecording).

    One ImuStream per IMU, imu_1..imu_8, all on the packets' stamps.
    """
    imus = tuple(
        ImuStream(
            name=NAMES[k],
            t=data.t,
            gyro=data.gyro[:, k],
            rotation=data.rotations[k],
            accel=data.accel[:, k],
            gyro_saturated=data.gyro_saturated[:, k],
            accel_saturated=data.accel_saturated[:, k],
            position=data.positions[k],
            gyro_saturation_limit=GYRO_SATURATION_LIMIT,
            gyro_quantization=GYRO_LSB,
            accel_saturation_limit=ACCEL_SATURATION_LIMIT,
            accel_quantization=ACCEL_LSB,
        )
        for k in range(N_IMU)
    )
    return ImuRecording(
        source=source, format='mimu4444', imus=imus, info=dataclasses.asdict(data.stats)
    )


def load_recording(path: str | Path) -> ImuRecording:
    """:func:`read` + :func:`to_recording` (the importer registered in formats)."""
    return to_recording(read(path), str(path))
