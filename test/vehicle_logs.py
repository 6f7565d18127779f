"""
Small vehicle logs for the import tests, written to each format's specification.

DataFlash (ArduPilot .bin): pymavlink reads but does not write logs; the messages are
packed here with pymavlink's own DFFormat (the struct of each format string), framed as
ArduPilot frames them: 0xA3 0x95 <type> <payload>, the FMT message (type 0x80,
"BBnNZ": Type, Length, Name, Format, Columns) first, then FMTU (the instance field
marked '#'), PARM, IMU.

ULog (PX4 .ulg): pyulog can write a ULog it has parsed but has no API to build one, so the
file is written from the ULog specification (docs.px4.io, "ULog File Format"): the
16-byte header (magic, version 1, start timestamp), the flag-bits message, formats (F),
info (I), parameters (P), then subscriptions (A) and data (D), each message
``uint16 size, uint8 type, payload``.
"""
from __future__ import annotations

from pathlib import Path
import struct

import numpy as np

# ------------------------------------------------------------------ DataFlash
FMT_TYPE = 0x80
IMU_FORMAT = ('QBffffffIIfBBHH', 'TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz')
OLD_IMU_FORMAT = ('Qffffff', 'TimeUS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ')


class DataFlashWriter:
    """Messages of declared formats, packed with pymavlink's DFFormat."""

    def __init__(self) -> None:
        from pymavlink.DFReader import DFFormat

        self._DFFormat = DFFormat
        self.formats: dict[str, object] = {}
        self.chunks: list[bytes] = []
        self.declare(FMT_TYPE, 'FMT', 'BBnNZ', 'Type,Length,Name,Format,Columns')

    def declare(self, mtype: int, name: str, fmt: str, columns: str) -> None:
        f = self._DFFormat(mtype, name, 0, fmt, columns)
        f.len = 3 + struct.calcsize(f.msg_struct)
        self.formats[name] = f
        self.write('FMT', mtype, f.len, name.encode(), fmt.encode(), columns.encode())

    def write(self, name: str, *values) -> None:
        f = self.formats[name]
        self.chunks.append(bytes([0xA3, 0x95, f.type]) + struct.pack(f.msg_struct, *values))

    def bytes(self) -> bytes:  # noqa: A003
        return b''.join(self.chunks)


def write_dataflash(path: Path, t_us: np.ndarray, gyro: np.ndarray, accel: np.ndarray,
                    params: dict[str, float] | None = None, old_style: bool = False,
                    declared_only: int = 0) -> Path:
    """
    IMU messages of k instances.

    t_us (n,), gyro / accel (k, n, 3) in FRD (rad/s, m/s^2), interleaved in time as ArduPilot
    writes them. ``old_style``: IMU, IMU2, IMU3 types; ``declared_only`` more of those types
    declared (FMT) with no message, as a firmware that declares every type it could write.
    """
    w = DataFlashWriter()
    w.declare(0x81, 'PARM', 'QNf', 'TimeUS,Name,Value')
    w.declare(0x82, 'FMTU', 'QBNN', 'TimeUS,FmtType,UnitIds,MultIds')
    k = gyro.shape[0]
    if old_style:
        for i in range(k + declared_only):
            w.declare(0x83 + i, 'IMU' if i == 0 else f'IMU{i + 1}', *OLD_IMU_FORMAT)
    else:
        w.declare(0x83, 'IMU', *IMU_FORMAT)
        w.write('FMTU', 0, 0x83, b's#EEEooo--O--zz', b'F-------------')
    for name, value in (params or {}).items():
        w.write('PARM', 0, name.encode(), float(value))
    for j, t in enumerate(t_us):
        for i in range(k):
            g, a = gyro[i, j], accel[i, j]
            if old_style:
                w.write('IMU' if i == 0 else f'IMU{i + 1}', int(t), *g, *a)
            else:
                w.write('IMU', int(t), i, *g, *a, 0, 0, 25.0, 1, 1, 400, 400)
    path.write_bytes(w.bytes())
    return path


# ------------------------------------------------------------------ ULog
ULOG_MAGIC = b'ULog\x01\x12\x35'
_CODES = {'uint64_t': 'Q', 'uint32_t': 'I', 'int32_t': 'i', 'float': 'f', 'uint8_t': 'B'}


def _msg(kind: str, payload: bytes) -> bytes:
    return struct.pack('<HB', len(payload), ord(kind)) + payload


def _key_value(type_name: str, name: str, value: bytes) -> bytes:
    key = f'{type_name} {name}'.encode()
    return struct.pack('<B', len(key)) + key + value


def _fields(fields: list[tuple[str, str]]) -> tuple[str, str]:
    """(format text, struct) of (type, name) fields; 'float[3] x' arrays allowed."""
    text, code = '', '<'
    for t, n in fields:
        text += f'{t} {n};'
        base, _, count = t.partition('[')
        code += (count.rstrip(']') if count else '') + _CODES[base]
    return text, code


class ULogWriter:
    def __init__(self, start_us: int = 1_000_000) -> None:
        self.definitions = [ULOG_MAGIC + struct.pack('<BQ', 1, start_us), _msg('B', bytes(40))]
        self.data: list[tuple[int, bytes]] = []
        self.structs: dict[str, str] = {}
        self.ids: dict[tuple[str, int], int] = {}
        self.subscriptions: list[bytes] = []

    def format(self, name: str, fields: list[tuple[str, str]]) -> None:  # noqa: A003
        text, code = _fields(fields)
        self.structs[name] = code
        self.definitions.append(_msg('F', f'{name}:{text}'.encode()))

    def info(self, name: str, text: str) -> None:
        self.definitions.append(_msg('I', _key_value(f'char[{len(text)}]', name, text.encode())))

    def param(self, name: str, value: float | int) -> None:
        if isinstance(value, int):
            self.definitions.append(
                _msg('P', _key_value('int32_t', name, struct.pack('<i', value)))
            )
        else:
            self.definitions.append(_msg('P', _key_value('float', name, struct.pack('<f', value))))

    def subscribe(self, name: str, multi_id: int = 0) -> int:
        msg_id = len(self.ids)
        self.ids[(name, multi_id)] = msg_id
        self.subscriptions.append(_msg('A', struct.pack('<BH', multi_id, msg_id) + name.encode()))
        return msg_id

    def add(self, name: str, multi_id: int, *values) -> None:
        """One sample; the first value is its timestamp (us)."""
        msg_id = self.ids[(name, multi_id)]
        self.data.append((int(values[0]), _msg('D', struct.pack('<H', msg_id)
                                               + struct.pack(self.structs[name], *values))))

    def bytes(self) -> bytes:  # noqa: A003
        # data in time order, as the logger writes them
        body = sorted(self.data, key=lambda x: x[0])
        return b''.join(self.definitions + self.subscriptions + [b for _, b in body])


SENSOR_GYRO = [
    ('uint64_t', 'timestamp'),
    ('uint64_t', 'timestamp_sample'),
    ('uint32_t', 'device_id'),
    ('float', 'x'),
    ('float', 'y'),
    ('float', 'z'),
    ('float', 'temperature'),
    ('uint32_t', 'error_count'),
]
SENSOR_COMBINED = [
    ('uint64_t', 'timestamp'),
    ('float[3]', 'gyro_rad'),
    ('uint32_t', 'gyro_integral_dt'),
    ('int32_t', 'accelerometer_timestamp_relative'),
    ('float[3]', 'accelerometer_m_s2'),
    ('uint32_t', 'accelerometer_integral_dt'),
]
GPS = [('uint64_t', 'timestamp'), ('uint64_t', 'time_utc_usec')]


def write_ulog(
    path: Path,
    t_us: np.ndarray,
    gyro: np.ndarray,
    accel: np.ndarray,
    device_ids: list[int],
    params: dict[str, float | int] | None = None,
    combined_only: bool = False,
    utc_offset_us: int | None = None,
) -> Path:
    """
    sensor_gyro / sensor_accel instances (or sensor_combined alone).

    t_us (n,), gyro / accel (k, n, 3) FRD in the sensor (board) frame, rad/s and m/s^2.
    """
    w = ULogWriter(int(t_us[0]) - 1000)
    w.format('sensor_gyro', SENSOR_GYRO)
    w.format('sensor_accel', SENSOR_GYRO)  # the same fields, x y z in m/s^2
    w.format('sensor_combined', SENSOR_COMBINED)
    w.format('vehicle_gps_position', GPS)
    w.info('sys_name', 'PX4')
    for name, value in (params or {}).items():
        w.param(name, value)
    if combined_only:
        w.subscribe('sensor_combined')
        for j, t in enumerate(t_us):
            w.add('sensor_combined', 0, int(t), *gyro[0, j], 4000, 0, *accel[0, j], 4000)
    else:
        for i, dev in enumerate(device_ids):
            w.subscribe('sensor_gyro', i)
            w.subscribe('sensor_accel', i)
            for j, t in enumerate(t_us):
                w.add('sensor_gyro', i, int(t) + 50, int(t), dev, *gyro[i, j], 40.0, 0)
                w.add('sensor_accel', i, int(t) + 60, int(t) + 10, dev + 1, *accel[i, j], 40.0, 0)
    if utc_offset_us is not None:
        w.subscribe('vehicle_gps_position')
        for t in t_us[:: max(1, len(t_us) // 4)]:
            w.add('vehicle_gps_position', 0, int(t) + 5, int(t) + 5 + utc_offset_us)
    path.write_bytes(w.bytes())
    return path
