"""
Quadrotor flight segments with several IMUs: a folder of IMU_1.csv ... IMU_n.csv.

The file given (any IMU_k.csv of the folder, or the folder) stands for the whole segment.

The layout of the ANSFL quadrotor recordings (Hurwitz and Klein 2023): one CSV per IMU, all
resampled to a shared ``time`` column (s), gyros ``Gyr_X, Gyr_Y, Gyr_Z`` in deg/s,
accelerometers ``Acc_X, Acc_Y, Acc_Z`` in m/s^2, co-aligned mounting (identity). Each IMU
becomes a device ``imu_k``; positions are 0 (centimetres apart: below the vibration).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .recording import ImuRecording, ImuStream

GYRO_COLUMNS = ('Gyr_X', 'Gyr_Y', 'Gyr_Z')
ACCEL_COLUMNS = ('Acc_X', 'Acc_Y', 'Acc_Z')
DEG = math.pi / 180.0


def imu_files(folder: Path) -> list[Path]:
    """IMU_1.csv, IMU_2.csv, ... in numeric order."""
    files = [p for p in Path(folder).glob('IMU_*.csv') if p.stem[4:].isdigit()]
    return sorted(files, key=lambda p: int(p.stem[4:]))


def _read(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (t, gyro rad/s, accel m/s^2) of one IMU file."""
    with open(path, encoding='utf-8') as f:
        header = [h.strip() for h in f.readline().split(',')]
    for c in ('time', *GYRO_COLUMNS, *ACCEL_COLUMNS):
        if c not in header:
            raise ValueError(f'{path}: column {c!r} not in the header ({", ".join(header)})')
    data = np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)
    if data.shape[1] != len(header):
        raise ValueError(f'{path}: {data.shape[1]} columns, the header has {len(header)}')
    col = [header.index(c) for c in ('time', *GYRO_COLUMNS, *ACCEL_COLUMNS)]
    d = data[:, col]
    if not np.isfinite(d).all():
        raise ValueError(f'{path}: non-numeric or missing cells')
    return d[:, 0], d[:, 1:4] * DEG, d[:, 4:7]


def load_recording(folder: str | Path) -> ImuRecording:
    """
    Read a flight segment folder; each IMU keeps its own time column.

    The columns are meant to be one shared vector, but a file may repeat a stamp where the
    others advance (Horizontal/path_4, IMU_4): the stamps are kept as they are, for the
    assembler to judge as it would a live stream's.
    """
    folder = Path(folder)
    if folder.is_file():
        folder = folder.parent
    files = imu_files(folder)
    if len(files) < 2:
        raise ValueError(
            f'{folder}: expected IMU_1.csv ... IMU_n.csv (n >= 2), found {len(files)}'
        )
    imus = []
    tables = [_read(p) for p in files]
    t0 = min(float(t[0]) for t, _, _ in tables)
    for p, (t, gyro, accel) in zip(files, tables):
        imus.append(ImuStream(name=f'imu_{p.stem[4:]}', t=t - t0, gyro=gyro,
                              rotation=np.eye(3), accel=accel, position=np.zeros(3)))
    info = {'files': len(files), 'mounting': 'co-aligned (identity)', 'positions': '0 (unknown)'}
    return ImuRecording(str(folder), 'ansfl_quad', tuple(imus), info)
