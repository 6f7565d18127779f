"""
PX4 ULog (.ulg), read with pyulog.

IMUs: every instance of sensor_gyro (rad/s; stamp: timestamp_sample where logged, else
timestamp, us since boot), with the sensor_accel instance of the same number
interpolated onto its stamps when there is one. A log without sensor_gyro falls back to
sensor_combined (the sensors module's one selected IMU, already calibrated and rotated
to the body frame): one IMU, no redundancy, said in the warnings.

Frame and mounting (PX4 v1.11 and later): sensor_gyro is the driver's output in the
board frame; the sensors module rotates it to the body frame (FRD) with
Dcm(SENS_BOARD_X/Y/Z_OFF) * rot, where rot is CAL_GYROn_ROT for an external sensor
(the n whose CAL_GYROn_ID is the instance's device_id, ROT >= 0) and SENS_BOARD_ROT for an
internal one (ROT = -1) (lib/sensor_calibration/Gyroscope.cpp). That rotation from the
log's parameters is each IMU's mounting, then FRD -> FLU (frames.py). Older logs
(sensor_gyro with x_raw: the driver rotated to the body frame itself) and sensor_combined
are identity in the body frame. Logged rates below LOW_RATE_HZ, or log dropouts, are
warned about: the logger's decimation (no averaging) aliases the sensor and a short
fault can fall between samples.

Time: s from the first IMU sample; its UTC, when a GPS topic (vehicle_gps_position or
sensor_gps) carries time_utc_usec, is info['start_utc'].
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .frames import euler_dcm, flu_mounting, frd_to_flu, px4_rotation
from .recording import ImuRecording, ImuStream

LOW_RATE_HZ = 50.0
TOPICS = ('sensor_gyro', 'sensor_accel', 'sensor_combined', 'vehicle_gps_position', 'sensor_gps')


def _stamps(d) -> np.ndarray:
    t = d.data.get('timestamp_sample')
    if t is None or not np.any(t):
        t = d.data['timestamp']
    return np.asarray(t, dtype=np.float64)


def _mounting(params: dict, device_id: int) -> tuple[np.ndarray, str]:
    """(sensor-to-body FRD DCM, where it came from) for a sensor_gyro device id."""
    n = next((k for k in range(8) if int(params.get(f'CAL_GYRO{k}_ID', -1)) == device_id), None)
    rot = int(params.get(f'CAL_GYRO{n}_ROT', -1)) if n is not None else -1
    if rot >= 0:
        what, r = f'CAL_GYRO{n}_ROT = {rot} (external)', px4_rotation(rot)
    else:
        board = int(params.get('SENS_BOARD_ROT', 0))
        what, r = f'SENS_BOARD_ROT = {board}', px4_rotation(board)
    off = [float(params.get(f'SENS_BOARD_{a}_OFF', 0.0)) for a in 'XYZ']
    if any(off):
        r = euler_dcm(*np.radians(off)) @ r
        what += f', SENS_BOARD_X/Y/Z_OFF = {off[0]:g}/{off[1]:g}/{off[2]:g} deg'
    return r, what


def _start_utc(ulog, t0_us: float) -> float | None:
    for d in ulog.data_list:
        if d.name in ('vehicle_gps_position', 'sensor_gps') and 'time_utc_usec' in d.data:
            utc = np.asarray(d.data['time_utc_usec'], np.float64)
            k = np.flatnonzero(utc > 0)
            if k.size:
                offset = utc[k[0]] - float(d.data['timestamp'][k[0]])
                return float((t0_us + offset) * 1e-6)
    return None


def _vec(d, names: tuple[str, str, str]) -> np.ndarray:
    return np.stack([np.asarray(d.data[n], np.float64) for n in names], axis=1)


#: one IMU as logged: name, stamps (us), gyro (FRD), mounting, accelerometer (FRD, or None)
_Raw = tuple[str, np.ndarray, np.ndarray, np.ndarray, 'np.ndarray | None']


def _open(path: Path):
    """Return the parsed ULog (the IMU topics only); a ValueError says why it cannot be read."""
    from pyulog import ULog

    try:
        return ULog(str(path), list(TOPICS), disable_str_exceptions=True)
    except OSError as e:  # pyulog's resync seeks before the start of a short, corrupt file
        size = path.stat().st_size if path.exists() else 0
        raise ValueError(f'{path}: not a readable ULog ({size} bytes: cut short or corrupt; '
                         f'{e.strerror or type(e).__name__})') from None
    except Exception as e:  # noqa: BLE001 - pyulog raises what it meets
        raise ValueError(f'{path}: not a readable ULog ({type(e).__name__}: {e})') from None


def _gyro_instances(ulog, gyros: list) -> tuple[list[_Raw], list[str]]:
    """Return every sensor_gyro instance with its mounting, its accelerometer on its stamps."""
    params = ulog.initial_parameters
    accels = {d.multi_id: d for d in ulog.data_list if d.name == 'sensor_accel'}
    raw: list[_Raw] = []
    mountings: list[str] = []
    for d in gyros:
        t = _stamps(d)
        gyro = _vec(d, ('x', 'y', 'z'))
        if 'x_raw' in d.data:  # before v1.11: rotated to the body frame by the driver
            r, what = np.eye(3), 'identity (sensor_gyro with x_raw: rotated by the driver)'
        else:
            dev = int(d.data['device_id'][0]) if 'device_id' in d.data else -1
            r, what = _mounting(params, dev)
        accel = None
        a = accels.get(d.multi_id)
        if a is not None and a.data['timestamp'].size > 1:
            ta, va = _stamps(a), _vec(a, ('x', 'y', 'z'))
            accel = np.stack([np.interp(t, ta, va[:, k]) for k in range(3)], axis=1)
        raw.append((f'imu_{d.multi_id}', t, gyro, r, accel))
        mountings.append(f'imu_{d.multi_id}: {what}')
    return raw, mountings


def _combined(ulog, path: Path) -> _Raw:
    """Return sensor_combined's one IMU (no sensor_gyro logged); a ValueError if neither is."""
    comb = next((d for d in ulog.data_list if d.name == 'sensor_combined'), None)
    if comb is None:
        names = ', '.join(sorted({d.name for d in ulog.data_list})) or 'none'
        raise ValueError(
            f'{path}: no sensor_gyro and no sensor_combined in the log (read topics: {names})'
        )
    t = np.asarray(comb.data['timestamp'], np.float64)
    gyro = _vec(comb, ('gyro_rad[0]', 'gyro_rad[1]', 'gyro_rad[2]'))
    accel = (
        _vec(comb, ('accelerometer_m_s2[0]', 'accelerometer_m_s2[1]', 'accelerometer_m_s2[2]'))
        if 'accelerometer_m_s2[0]' in comb.data
        else None
    )
    return ('imu_0', t, gyro, np.eye(3), accel)


def _streams(raw: list[_Raw], warnings: list[str]) -> tuple[list[ImuStream], float]:
    """Return the IMUs in FLU, s from the first stamp (and that stamp, us); low rates warned."""
    t0 = min(float(t[0]) for _, t, *_ in raw if t.size)
    imus = []
    for name, t, gyro, r, accel in raw:
        order = np.argsort(t, kind='stable')
        stream = ImuStream(name=name, t=(t[order] - t0) * 1e-6, gyro=frd_to_flu(gyro[order]),
                           rotation=flu_mounting(r),
                           accel=None if accel is None else frd_to_flu(accel[order]))
        imus.append(stream)
        rate = stream.sample_rate()
        if stream.n > 1 and rate < LOW_RATE_HZ:
            warnings.append(
                f'{name}: logged at {rate:.3g} Hz (< {LOW_RATE_HZ:g} Hz): the logger decimates '
                f'without averaging, so the data alias and a short fault can fall between samples'
            )
    return imus, t0


def load_recording(path: Path) -> ImuRecording:
    """Return a PX4 ULog's IMUs: every sensor_gyro instance, else sensor_combined's one."""
    path = Path(path)
    ulog = _open(path)
    gyros = sorted(
        (d for d in ulog.data_list if d.name == 'sensor_gyro'), key=lambda d: d.multi_id
    )
    warnings: list[str] = []
    if gyros:
        raw, mountings = _gyro_instances(ulog, gyros)
    else:
        raw = [_combined(ulog, path)]
        mountings = ['imu_0: identity (sensor_combined: already in the body frame)']
        warnings.append(
            'only sensor_combined was logged: one IMU (the one PX4 selected), no redundancy to '
            'check; log sensor_gyro for every IMU (logger profile, SDLOG_PROFILE)'
        )
    imus, t0 = _streams(raw, warnings)
    if ulog.dropouts:
        lost = sum(int(x.duration) for x in ulog.dropouts)
        warnings.append(f'{len(ulog.dropouts)} logger dropouts ({lost} ms lost)')
    info = {
        'imu_messages': sum(s.n for s in imus),
        'instances': len(imus),
        'mounting': '; '.join(mountings),
        'warnings': warnings,
        'frame': 'FRD logged, converted to FLU (y, z negated)',
        'topic': 'sensor_gyro' if gyros else 'sensor_combined',
    }
    utc = _start_utc(ulog, t0)
    if utc is not None:
        info['start_utc'] = utc
    return ImuRecording(str(path), 'ulog', tuple(imus), info)
