"""
ArduPilot DataFlash logs (.bin), read with pymavlink's DFReader.

IMU messages: one "IMU" type with an instance field ``I`` (ArduPilot 4.x), or IMU, IMU2,
IMU3 (older logs: instances 0, 1, 2). Fields TimeUS (us since boot; TimeMS in the oldest
logs), GyrX/Y/Z (rad/s), AccX/Y/Z (m/s^2). DFReader indexes the file (the offsets of
every message, by type) and holds the formats; the columns are then gathered from the
mapped file with numpy (a 400 Hz x 3 IMU hour is 4 M messages: too many for one Python
object each).

Frame: ArduPilot logs IMU after its own rotations, the sensor's orientation on the
board and the board's AHRS_ORIENTATION (AP_InertialSensor_Backend::_rotate_and_correct_gyro,
then Write_IMU_instance logs get_gyro()), so the logged rates are already in the
vehicle's body frame, FRD. They are converted to FLU (y, z negated) and every IMU is
mounted as identity in the body frame; AHRS_ORIENTATION, when the log has it, is
reported (it is applied already: applying it again would rotate twice). A different
mounting is a parameter: import --mounting.

Time: s from the first IMU sample of the log. The UTC of that sample, when a GPS fix gave
DFReader a time base, is info['start_utc'] (import uses it as --stamp0).
"""
from __future__ import annotations

from pathlib import Path
import re
import struct

import numpy as np

from .recording import ImuRecording, ImuStream

LOW_RATE_HZ = 50.0
_NP = {
    'b': 'i1',
    'B': 'u1',
    'h': '<i2',
    'H': '<u2',
    'i': '<i4',
    'I': '<u4',
    'q': '<i8',
    'Q': '<u8',
    'f': '<f4',
    'd': '<f8',
    'e': '<f2',
}


def _fields(fmt) -> list[tuple[str, int, str, float | None]]:
    """(column, byte offset in the body, numpy dtype, multiplier) of a DFFormat."""
    out, offset = [], 0
    tokens = re.findall(r'(\d*)([a-zA-Z?])', fmt.msg_struct.lstrip('<'))
    for (count, code), name, mult in zip(tokens, fmt.columns, fmt.msg_mults):
        size = struct.calcsize('<' + count + code)
        out.append((name, offset, f'S{size}' if code == 's' else _NP[code], mult))
        offset += size
    return out


def _columns(reader, buf: np.ndarray, mtype: int, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Return the named columns of every complete message of type ``mtype``."""
    fmt = reader.formats[mtype]
    offs = np.asarray(reader.offsets[mtype], dtype=np.int64)
    offs = offs[offs + fmt.len <= buf.shape[0]]  # a message cut by the end of the file is dropped
    fields = {f[0]: f for f in _fields(fmt)}
    out = {}
    for name in names:
        if name not in fields:
            continue
        _, k, dt, mult = fields[name]
        size = np.dtype(dt).itemsize
        raw = np.empty((offs.shape[0], size), np.uint8)
        for j in range(size):
            raw[:, j] = buf[offs + (3 + k + j)]
        col = raw.view(dt).reshape(-1)
        out[name] = col * mult if mult is not None else col
    return out


def _params(reader, buf: np.ndarray) -> dict[str, float]:
    mtype = reader.name_to_id.get('PARM')
    if mtype is None:
        return {}
    cols = _columns(reader, buf, mtype, ('Name', 'Value'))
    if 'Name' not in cols:
        return {}
    return {
        n.split(b'\0', 1)[0].decode('ascii', 'replace'): float(v)
        for n, v in zip(cols['Name'], cols['Value'])
    }


def _start_utc(reader, t0_us: float) -> float | None:
    from pymavlink.DFReader import DFReaderClock_usec

    clock = getattr(reader, 'clock', None)
    if isinstance(clock, DFReaderClock_usec) and clock.timebase > 1e9:
        return float(clock.timebase + t0_us * 1e-6)
    return None


def _instances(reader, buf) -> tuple[dict[int, dict[str, np.ndarray]], list[str]]:
    """
    Instance -> columns (time in us, gyro, accel); the message types declared without a message.

    A log may hold the format of IMU3 (the firmware declares every type it could write) and no
    IMU3 message: an instance without a sample is not an IMU (it would time out at once).
    """
    want = ('TimeUS', 'TimeMS', 'I', 'GyrX', 'GyrY', 'GyrZ', 'AccX', 'AccY', 'AccZ')
    found: dict[int, dict[str, np.ndarray]] = {}
    names = reader.name_to_id
    imu = names.get('IMU')
    if imu is not None and 'I' in reader.formats[imu].columns:
        cols = _columns(reader, buf, imu, want)
        inst = cols['I'].astype(int)
        for i in np.unique(inst):
            k = inst == i
            found[int(i)] = {c: v[k] for c, v in cols.items()}
        return found, []
    empty = []
    for i, name in enumerate(('IMU', 'IMU2', 'IMU3', 'IMU4')):
        if name in names:
            cols = _columns(reader, buf, names[name], want)
            if any(v.size for v in cols.values()):
                found[i] = cols
            else:
                empty.append(name)
    return found, empty


def _time_us(path: Path, found: dict) -> dict[int, np.ndarray]:
    """Return each IMU instance's stamps in us (TimeUS, or TimeMS in older logs), checked."""
    time_us = {}
    for i, c in found.items():
        if 'GyrX' not in c:
            raise ValueError(f'{path}: IMU instance {i} has no GyrX/GyrY/GyrZ columns')
        if 'TimeUS' in c:
            time_us[i] = c['TimeUS'].astype(np.float64)
        elif 'TimeMS' in c:
            time_us[i] = c['TimeMS'].astype(np.float64) * 1e3
        else:
            raise ValueError(f'{path}: IMU instance {i} has no TimeUS or TimeMS column')
    return time_us


def _streams(found: dict, time_us: dict, t0: float, warnings: list[str]) -> list[ImuStream]:
    """Return the IMUs in FLU, s from ``t0`` (us), in instance order; low rates warned."""
    imus = []
    for i in sorted(found):
        c = found[i]
        order = np.argsort(time_us[i], kind='stable')
        t = (time_us[i][order] - t0) * 1e-6
        gyro = np.stack([c['GyrX'], c['GyrY'], c['GyrZ']], axis=1)[order].astype(np.float64)
        accel = (np.stack([c['AccX'], c['AccY'], c['AccZ']], axis=1)[order].astype(np.float64)
                 if 'AccX' in c else None)
        gyro[:, 1:] *= -1.0  # FRD -> FLU
        if accel is not None:
            accel[:, 1:] *= -1.0
        stream = ImuStream(name=f'imu_{i}', t=t, gyro=gyro, rotation=np.eye(3), accel=accel)
        imus.append(stream)
        rate = stream.sample_rate()
        if stream.n > 1 and rate < LOW_RATE_HZ:
            warnings.append(
                f'imu_{i}: logged at {rate:.3g} Hz (< {LOW_RATE_HZ:g} Hz): a short fault '
                f'can fall between samples; raise the IMU logging rate (LOG_BITMASK)'
            )
    return imus


def _info(imus: list[ImuStream], empty: list, warnings: list[str], params: dict) -> dict:
    """Return the recording's info: counts, the mounting (as logged) and the warnings."""
    orient = params.get('AHRS_ORIENTATION')
    mounting = (
        'identity in the body frame: ArduPilot logs IMU already rotated to the body frame'
        + (
            f' (AHRS_ORIENTATION = {orient:g}, applied by the autopilot)'
            if orient is not None
            else '; the log has no AHRS_ORIENTATION'
        )
    )
    info = {
        'imu_messages': sum(s.n for s in imus),
        'instances': len(imus),
        'instances_without_samples': len(empty),
        'mounting': mounting,
        'warnings': warnings,
        'frame': 'FRD logged, converted to FLU (y, z negated)',
    }
    if orient is not None:
        info['AHRS_ORIENTATION'] = orient
    return info


def load_recording(path: Path) -> ImuRecording:
    """Return an ArduPilot DataFlash log's IMUs (IMU, IMU2, IMU3 or the instance field)."""
    from pymavlink.DFReader import DFReader_binary

    path = Path(path)
    try:
        reader = DFReader_binary(str(path), zero_time_base=False)
    except Exception as e:  # noqa: BLE001 - pymavlink raises what it meets
        raise ValueError(
            f'{path}: not a readable DataFlash log ({type(e).__name__}: {e})'
        ) from None
    buf = np.frombuffer(reader.data_map, np.uint8)
    try:
        found, empty = _instances(reader, buf)
        params = _params(reader, buf)
        if not found:
            types = ', '.join(sorted(reader.name_to_id)) or 'none'
            raise ValueError(
                f'{path}: no IMU message (IMU, IMU2, IMU3) in the log; message types: {types}'
            )
        left_out = [
            f'{name}: a format in the log but not one message: not an IMU, left out'
            for name in empty
        ]
        time_us = _time_us(path, found)
        t0 = min(float(t[0]) for t in time_us.values() if t.size)
        warnings = list(left_out)
        imus = _streams(found, time_us, t0, warnings)
        if len(imus) < 2:
            warnings.append(f'{len(imus)} IMU in the log: no redundancy to check')
        info = _info(imus, empty, warnings, params)
        utc = _start_utc(reader, t0)
        if utc is not None:
            info['start_utc'] = utc
        return ImuRecording(str(path), 'ardupilot', tuple(imus), info)
    finally:
        del buf  # the file's mapping cannot close while numpy holds a view of it
        try:
            reader.close()
        except BufferError:
            pass  # a view still alive (an exception's frame): closed when it goes
