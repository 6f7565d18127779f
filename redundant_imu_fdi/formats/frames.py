"""
Frames and mountings of the vehicle formats, to REP-103 (body x forward, y left, z up).

Autopilots (PX4, ArduPilot) log in FRD (x forward, y right, z down). FLU = F @ FRD with
F = diag(1, -1, -1): a logged vector has y and z negated. A sensor whose axes are
R_bs (v_body_frd = R_bs @ v_sensor) is, after its data are negated the same way,
mounted as F R_bs^T F in the FLU body frame (rows = its axes in FLU: the
ImuStream.rotation convention).

PX4's rotation enum (src/lib/conversion/rotation.h, values 0 to 41): the sensor-to-body
DCM of Euler angles (roll, pitch, yaw in degrees, z-y-x order), R = Rz(yaw) Ry(pitch) Rx(roll).
"""
from __future__ import annotations

import math

import numpy as np

FRD_TO_FLU = np.diag([1.0, -1.0, -1.0])

#: PX4 Rotation enum value -> (roll, pitch, yaw) in degrees (rotation.h, rot_lookup)
PX4_ROTATIONS: tuple[tuple[int, int, int], ...] = (
    (0, 0, 0),
    (0, 0, 45),
    (0, 0, 90),
    (0, 0, 135),
    (0, 0, 180),
    (0, 0, 225),
    (0, 0, 270),
    (0, 0, 315),
    (180, 0, 0),
    (180, 0, 45),
    (180, 0, 90),
    (180, 0, 135),
    (0, 180, 0),
    (180, 0, 225),
    (180, 0, 270),
    (180, 0, 315),
    (90, 0, 0),
    (90, 0, 45),
    (90, 0, 90),
    (90, 0, 135),
    (270, 0, 0),
    (270, 0, 45),
    (270, 0, 90),
    (270, 0, 135),
    (0, 90, 0),
    (0, 270, 0),
    (0, 180, 90),
    (0, 180, 270),
    (90, 90, 0),
    (180, 90, 0),
    (270, 90, 0),
    (90, 180, 0),
    (270, 180, 0),
    (90, 270, 0),
    (180, 270, 0),
    (270, 270, 0),
    (90, 180, 90),
    (90, 0, 270),
    (90, 68, 293),
    (0, 315, 0),
    (90, 315, 0),
    (270, 0, 180),
)


def euler_dcm(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rz(yaw) Ry(pitch) Rx(roll), angles in radians (child-to-parent DCM)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([
        [cp * cy, -cr * sy + sr * sp * cy, sr * sy + cr * sp * cy],
        [cp * sy, cr * cy + sr * sp * sy, -sr * cy + cr * sp * sy],
        [-sp, sr * cp, cr * cp],
    ])


def px4_rotation(value: int) -> np.ndarray:
    """Sensor-to-body DCM of a PX4 Rotation enum value (ValueError if unknown)."""
    v = int(value)
    if not 0 <= v < len(PX4_ROTATIONS):
        raise ValueError(f'rotation {value}: not a PX4 rotation (0 to {len(PX4_ROTATIONS) - 1})')
    r, p, y = (math.radians(a) for a in PX4_ROTATIONS[v])
    return _clean(euler_dcm(r, p, y))


def _clean(r: np.ndarray) -> np.ndarray:
    """Entries within 1e-12 of -1, 0, 1 set to them (a 90 degree rotation's cos is 6e-17)."""
    out = np.asarray(r, float).copy()
    for v in (-1.0, 0.0, 1.0):
        out[np.abs(out - v) < 1e-12] = v
    return out + 0.0


def flu_mounting(r_body_from_sensor_frd: np.ndarray) -> np.ndarray:
    """
    Return ImuStream.rotation (rows = sensor axes in FLU): F R^T F.

    For a sensor with v_frd = R @ v_sensor, once its data are in FLU axes (y, z negated).
    """
    r = np.asarray(r_body_from_sensor_frd, float)
    return _clean(FRD_TO_FLU @ r.T @ FRD_TO_FLU)


def frd_to_flu(v: np.ndarray) -> np.ndarray:
    """(n, 3) FRD vectors in FLU: y and z negated (a copy, float64)."""
    out = np.array(v, dtype=float, copy=True)
    out[:, 1:] *= -1.0
    return out
