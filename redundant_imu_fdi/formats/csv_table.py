"""
CSV tables: a time column and named channels, described by a small YAML mapping.

The mapping is the --mapping file, else FILE.yaml beside FILE.csv (data.csv -> data.yaml)::

    time: {column: t, unit: s}         # s | ms | us | ns (default s)
    gyro_unit: rad/s                   # rad/s | deg/s (default rad/s)
    accel_unit: m/s^2                  # m/s^2 | g (default m/s^2)
    frame: flu                         # flu (REP-103) | frd (y and z negated on import)
    delimiter: ","                     # default ","
    imus:
      imu_a:
        gyro: [gx_a, gy_a, gz_a]       # column names, the IMU's x, y, z
        accel: [ax_a, ay_a, az_a]      # optional
        rotation: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]   # optional: rows = the IMU's axes
                                                      # in the body frame
        saturation_limit: 34.9         # optional, in gyro_unit
      imu_b: {gyro: [gx_b, gy_b, gz_b]}

The first line is the header. An empty cell (or "nan") is a missing value: an IMU keeps
the rows where its three gyro cells are numbers (IMUs at different rates can share one
table). With frame frd the data and the rotation are converted as frames.py says.

Nothing is changed silently. Errors, each naming the CSV row (file line) and column:

- a cell that is neither empty nor a number (``ERR``, ``1,5``);
- time going backwards (a row's time before the previous row's);
- two rows of one IMU at the same time with different values;
- a rate no IMU has (below MIN_RATE or above MAX_RATE Hz with the declared time unit, e.g.
  times in ms declared as s): the message names the unit that would fit.

Warnings, with their counts, in the recording's info (printed by ``import`` and written into
OUT.params.yaml): rows of an IMU repeated exactly (same time, same values; the repeats
dropped), and rows where an IMU has some but not all of its three gyro cells (dropped).
Every error names the mapping field or the CSV row at fault.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any

import numpy as np

from .frames import FRD_TO_FLU
from .recording import ImuRecording, ImuStream

TIME_UNITS = {'s': 1.0, 'ms': 1e-3, 'us': 1e-6, 'ns': 1e-9}
GYRO_UNITS = {'rad/s': 1.0, 'deg/s': math.pi / 180.0}
ACCEL_UNITS = {'m/s^2': 1.0, 'm/s2': 1.0, 'g': 9.80665}
FRAMES = ('flu', 'frd')
#: Hz: sample rates outside these, with the declared time unit, are a wrong unit (an IMU
#: samples at 1 Hz to 100 kHz; ms read as s gives 1000x too low a rate)
MIN_RATE = 1.0
MAX_RATE = 100e3
_MISSING = ('', 'nan', 'NaN', 'NAN')


def mapping_path(path: Path) -> Path:
    return path.with_suffix('.yaml')


def _choice(m: dict, key: str, table, default: str) -> Any:
    v = m.get(key, default)
    if v not in table:
        raise ValueError(f"mapping {key}: {v!r} is not one of {', '.join(table)}")
    return table[v] if isinstance(table, dict) else v


def _columns(v: Any, where: str, header: list[str]) -> list[int]:
    if not (isinstance(v, (list, tuple)) and len(v) == 3 and all(isinstance(c, str) for c in v)):
        raise ValueError(f'mapping {where}: expected three column names, got {v!r}')
    missing = [c for c in v if c not in header]
    if missing:
        raise ValueError(
            f"mapping {where}: column {missing[0]!r} not in the CSV header ({', '.join(header)})"
        )
    return [header.index(c) for c in v]


def _read_mapping(path: Path) -> dict:
    import yaml

    try:
        m = yaml.safe_load(path.read_text())
    except OSError as e:
        raise ValueError(f'{path}: cannot read the mapping ({e.strerror or e})') from None
    except yaml.YAMLError as e:
        raise ValueError(f"{path}: bad YAML ({' '.join(str(e).split())})") from None
    if not isinstance(m, dict) or not isinstance(m.get('imus'), dict) or not m['imus']:
        raise ValueError(
            f'{path}: mapping imus: expected a map of IMU name -> {{gyro: [x, y, z]}}'
        )
    return m


def _table(path: Path, delimiter: str) -> tuple[list[str], np.ndarray]:
    """
    Return the header and the cells as floats (NaN where empty).

    A cell that is not a number is an error naming its row (the file's line) and column.
    """
    try:
        with open(path, newline='') as f:
            rows = list(csv.reader(f, delimiter=delimiter))
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise ValueError(f'{path}: not a readable CSV ({e})') from None
    if not rows:
        raise ValueError(f'{path}: empty file')
    header = [h.strip() for h in rows[0]]
    data = np.full((len(rows) - 1, len(header)), np.nan)
    for r, row in enumerate(rows[1:]):
        if len(row) > len(header):
            raise ValueError(f'{path}: row {r + 2} has {len(row)} cells, the header {len(header)}')
        for c, cell in enumerate(row):
            try:
                data[r, c] = float(cell)
            except ValueError:
                if cell.strip() not in _MISSING:
                    raise ValueError(
                        f'{path}: row {r + 2}, column {header[c]!r}: {cell!r} is not a number '
                        '(an empty cell is a missing value)'
                    ) from None
    return header, data


def _check_time(path: Path, column: str, t: np.ndarray) -> None:
    """Time never goes backwards between rows that have one (the error names both rows)."""
    rows = np.flatnonzero(np.isfinite(t))
    back = np.flatnonzero(np.diff(t[rows]) < 0)
    if back.size:
        a, b = rows[back[0]], rows[back[0] + 1]
        raise ValueError(
            f'{path}: row {b + 2}, column {column!r}: time {t[b]:.9g} s goes back from '
            f'{t[a]:.9g} s (row {a + 2}); sort the table or cut it into pieces'
        )


def _check_rate(path: Path, where: str, t: np.ndarray, unit: str) -> None:
    """Check the rate is in MIN_RATE..MAX_RATE with the declared unit, else name one that fits."""
    d = np.diff(t)
    d = d[d > 0]
    if d.size < 1:
        return
    rate = 1.0 / float(np.median(d))
    if MIN_RATE <= rate <= MAX_RATE:
        return
    fits = [u for u, k in TIME_UNITS.items()
            if MIN_RATE <= rate * TIME_UNITS[unit] / k <= MAX_RATE]
    hint = ''
    if fits:
        fitted = rate * TIME_UNITS[unit] / TIME_UNITS[fits[0]]
        hint = f'; with time.unit {fits[0]} it is {fitted:.4g} Hz'
    raise ValueError(
        f'{path}: mapping time.unit: {unit} gives {where} a rate of {rate:.4g} Hz (median step '
        f'{1.0 / rate:.4g} {unit}), outside {MIN_RATE:g} to {MAX_RATE:g} Hz{hint}'
    )


def _duplicates(path: Path, where: str, t: np.ndarray, values: np.ndarray,
                rows: np.ndarray) -> np.ndarray:
    """
    Keep-mask of an IMU's rows (time-sorted): exact repeats are dropped (counted by the caller).

    Two rows at one time with different values are an error naming both.
    """
    same = np.flatnonzero(np.diff(t) == 0) + 1
    keep = np.ones(t.size, dtype=bool)
    for k in same:
        a, b = values[k - 1], values[k]
        if np.array_equal(a, b, equal_nan=True):
            keep[k] = False
        else:
            raise ValueError(
                f'{path}: rows {rows[k - 1] + 2} and {rows[k] + 2}: {where} has two samples at '
                f'time {t[k]:.9g} s with different values'
            )
    return keep


@dataclass
class _Table:
    """The CSV read against its mapping: values, the time column (s from the first) and units."""

    path: Path
    header: list[str]
    data: np.ndarray
    t_all: np.ndarray  # s, the mapping's unit converted
    good_t: np.ndarray  # rows with a numeric time
    t0: float
    t_unit: str
    g_scale: float
    a_scale: float
    frd: bool


def _read_table(path: Path, m: dict) -> _Table:
    """Return the CSV with its time column checked (numeric somewhere, never going back)."""
    header, data = _table(path, str(m.get('delimiter', ',')))
    time = m.get('time', {})
    if not isinstance(time, dict) or not isinstance(time.get('column'), str):
        raise ValueError('mapping time: expected {column: NAME, unit: s|ms|us|ns}')
    if time['column'] not in header:
        raise ValueError(
            f"mapping time.column: {time['column']!r} not in the CSV header ({', '.join(header)})"
        )
    t_scale = _choice(time, 'unit', TIME_UNITS, 's')
    t_unit = time.get('unit', 's')
    g_scale = _choice(m, 'gyro_unit', GYRO_UNITS, 'rad/s')
    a_scale = _choice(m, 'accel_unit', ACCEL_UNITS, 'm/s^2')
    frd = _choice(m, 'frame', FRAMES, 'flu') == 'frd'
    t_all = data[:, header.index(time['column'])] * t_scale
    good_t = np.isfinite(t_all)
    if not np.any(good_t):
        raise ValueError(f"{path}: no numeric time in column {time['column']!r}")
    t0 = float(np.min(t_all[good_t]))
    _check_time(path, time['column'], t_all)
    return _Table(path, header, data, t_all, good_t, t0, t_unit, g_scale, a_scale, frd)


def _rotation(spec: dict, where: str) -> np.ndarray:
    """Return the IMU's mounting rotation from the mapping (identity where it gives none)."""
    try:
        return np.asarray(spec.get('rotation', np.eye(3)), float).reshape(3, 3)
    except ValueError:
        raise ValueError(f'mapping {where}.rotation: expected 3 rows of 3 numbers') from None


def _saturation_limit(spec: dict, where: str) -> float:
    """Return the mapping's saturation_limit (in its gyro unit; 0 = none), checked."""
    limit = spec.get('saturation_limit', 0.0)
    if not isinstance(limit, (int, float)) or limit < 0:
        raise ValueError(
            f'mapping {where}.saturation_limit: expected a number >= 0, got {limit!r}'
        )
    return limit


def _imu_stream(tab: _Table, name, spec, counts: dict, warnings: list) -> ImuStream:
    """
    Return one IMU of the mapping: rows with all three gyro cells, exact repeats dropped.

    The dropped rows are counted into ``counts`` and said in ``warnings``; FRD is turned to FLU.
    """
    path, header, data, good_t = tab.path, tab.header, tab.data, tab.good_t
    where = f'imus.{name}'
    if not isinstance(spec, dict):
        raise ValueError(f'mapping {where}: expected {{gyro: [x, y, z], ...}}')
    g = _columns(spec.get('gyro'), f'{where}.gyro', header)
    gyro = data[:, g] * tab.g_scale
    finite = np.isfinite(gyro)
    keep = good_t & np.all(finite, axis=1)
    partial = int(np.count_nonzero(good_t & finite.any(axis=1) & ~finite.all(axis=1)))
    if partial:
        counts[f'{name}_partial_rows_dropped'] = partial
        warnings.append(f'{name}: {partial} rows with some but not all of its three gyro '
                        'cells, dropped')
    accel = None
    cols = list(g)
    if spec.get('accel') is not None:
        a_cols = _columns(spec['accel'], f'{where}.accel', header)
        cols += a_cols
        accel = data[:, a_cols][keep] * tab.a_scale
    rot = _rotation(spec, where)
    rows = np.flatnonzero(keep)
    gyro, t = gyro[keep], tab.t_all[keep] - tab.t0
    # time never goes back (checked above): the rows are in time order already
    unique = _duplicates(path, f'IMU {name}', t, data[rows][:, cols], rows)
    dup = int(np.count_nonzero(~unique))
    if dup:
        counts[f'{name}_duplicate_rows_dropped'] = dup
        warnings.append(f'{name}: {dup} rows repeated exactly (same time and values), '
                        'the repeats dropped')
        gyro, t = gyro[unique], t[unique]
        if accel is not None:
            accel = accel[unique]
    _check_rate(path, f'IMU {name}', t, tab.t_unit)
    if tab.frd:
        gyro[:, 1:] *= -1.0
        if accel is not None:
            accel[:, 1:] *= -1.0
        rot = FRD_TO_FLU @ rot @ FRD_TO_FLU
    limit = _saturation_limit(spec, where)
    sat = None if not limit else np.abs(gyro) >= limit * tab.g_scale
    try:
        stream = ImuStream(
            name=str(name),
            t=t,
            gyro=gyro,
            rotation=rot + 0.0,
            accel=accel,
            gyro_saturated=sat,
            gyro_saturation_limit=float(limit) * tab.g_scale,
        )
    except ValueError as e:
        raise ValueError(f'mapping {where}: {e}') from None
    if not t.size:
        raise ValueError(f'mapping {where}: no row with numbers in all three gyro columns')
    return stream


def load_recording(path: Path, mapping: str | Path | None = None) -> ImuRecording:
    """Return the CSV's IMUs as its mapping (``mapping``, else the file beside it) reads them."""
    path = Path(path)
    mpath = Path(mapping) if mapping is not None else mapping_path(path)
    if mapping is None and not mpath.exists():
        raise ValueError(f'{path}: no mapping ({mpath.name} beside it, or give --mapping FILE)')
    m = _read_mapping(mpath)
    tab = _read_table(path, m)
    imus, warnings, counts = [], [], {}
    for name, spec in m['imus'].items():
        imus.append(_imu_stream(tab, name, spec, counts, warnings))
    info = {
        'rows': int(tab.data.shape[0]),
        **counts,
        'warnings': warnings,
        'mapping': str(mpath),
        'frame': 'FRD, converted to FLU' if tab.frd else 'FLU',
        'mounting': 'from the mapping (identity where it gives none)',
    }
    return ImuRecording(str(path), 'csv', tuple(imus), info)
