"""
The mounting as a parameter (import --mounting FILE), for a log that does not hold it.

FILE (YAML) maps IMU names (as the import names them: imu_0, imu_1, ...) to their
rotation, rows = the IMU's x, y, z axes in the body frame (REP-103, FLU), in the axes of
the imported data (after any FRD -> FLU conversion)::

    imu_1: [[0, -1, 0], [1, 0, 0], [0, 0, 1]]

IMUs the file does not name keep the mounting the format gave them.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from .recording import ImuRecording


def read_mounting(path: str | Path) -> dict[str, np.ndarray]:
    import yaml

    p = Path(path)
    try:
        doc = yaml.safe_load(p.read_text())
    except OSError as e:
        raise ValueError(f'{p}: cannot read the mounting ({e.strerror or e})') from None
    except yaml.YAMLError as e:
        raise ValueError(f"{p}: bad YAML ({' '.join(str(e).split())})") from None
    if not isinstance(doc, dict) or not doc:
        raise ValueError(f'{p}: expected a map of IMU name -> 3 rows of 3 numbers')
    out = {}
    for name, rows in doc.items():
        try:
            r = np.asarray(rows, float).reshape(3, 3)
        except (ValueError, TypeError):
            raise ValueError(f'{p}: {name}: expected 3 rows of 3 numbers, got {rows!r}') from None
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
            raise ValueError(
                f'{p}: {name}: not a rotation (orthonormal, determinant +1): {r.tolist()}'
            )
        out[str(name)] = r
    return out


def apply_mounting(
    rec: ImuRecording, mounting: dict[str, np.ndarray], source: str = ''
) -> ImuRecording:
    names = [s.name for s in rec.imus]
    unknown = sorted(set(mounting) - set(names))
    if unknown:
        raise ValueError(
            f"{source or 'mounting'}: {unknown[0]}: no such IMU (the recording has "
            f"{', '.join(names)})"
        )
    imus = tuple(
        dataclasses.replace(s, rotation=mounting[s.name]) if s.name in mounting else s
        for s in rec.imus
    )
    text = f"{', '.join(sorted(mounting))} from {Path(source).name or 'the mounting file'}"
    info = {**rec.info, 'mounting': f"{text}; others: {rec.info.get('mounting', 'as read')}"}
    return dataclasses.replace(rec, imus=imus, info=info)
