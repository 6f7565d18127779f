"""Uncertain factors of eq. (8): misalignment H_m, scale-factor error E_SF, bias b_s."""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.units import DEG_H

DEG = math.pi / 180.0  # rad per degree
DEG_PER_HOUR = DEG_H  # rad/s per deg/h

#: Table 1 of the paper (1-sigma values).
TABLE1_MISALIGNMENT = 5e-4  # rad
TABLE1_BIAS = 1.0 * DEG_PER_HOUR  # rad/s
TABLE1_SCALE_FACTOR = 5e-6  # 5 ppm


@dataclass(frozen=True, eq=False)
class SensorErrors:
    """Per-sensor errors: misalignment (m, 3) added to H_n, scale factor (m,), bias (m,) rad/s."""

    misalignment: np.ndarray
    scale_factor: np.ndarray
    bias: np.ndarray

    def __post_init__(self) -> None:
        hm = np.asarray(self.misalignment, dtype=float)
        m = hm.shape[0] if hm.ndim == 2 else -1
        if hm.ndim != 2 or hm.shape[1] != 3:
            raise ValueError(f'SensorErrors.misalignment: expected shape (m, 3), got {hm.shape}')
        for name in ('scale_factor', 'bias'):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (m,):
                raise ValueError(f'SensorErrors.{name}: expected shape ({m},), got {v.shape}')
            if not np.all(np.isfinite(v)):
                raise ValueError(f'SensorErrors.{name}: non-finite entries')
            object.__setattr__(self, name, v)
        if not np.all(np.isfinite(hm)):
            raise ValueError('SensorErrors.misalignment: non-finite entries')
        object.__setattr__(self, 'misalignment', hm)

    @property
    def m(self) -> int:
        return int(self.misalignment.shape[0])

    def measurement_matrix(self, geometry: Geometry) -> np.ndarray:
        """(I + E_SF)(H_n + H_m), the true-rate term of eq. (8) (m x 3)."""
        return (1.0 + self.scale_factor)[:, None] * (geometry.axes + self.misalignment)

    def h_star(self, geometry: Geometry) -> np.ndarray:
        """H*_m = (I + E_SF)(H_n + H_m) - H_n: what the parity sees of omega, eq. (9)."""
        return self.measurement_matrix(geometry) - geometry.axes

    @property
    def bias_star(self) -> np.ndarray:
        """
        b*_s: eq. (8) adds b_s outside the scale factor, so b*_s = b_s here.

        (The alternative (I + E_SF) b_s differs by 5 ppm of 1 deg/h, far below noise.)
        """
        return self.bias


def no_errors(m: int) -> SensorErrors:
    """Ideal sensors: H = H_n, no scale factor, no bias."""
    return SensorErrors(np.zeros((m, 3)), np.zeros(m), np.zeros(m))


def table1_errors(
    geometry: Geometry,
    rng: np.random.Generator,
    misalignment: float = TABLE1_MISALIGNMENT,
    bias: float = TABLE1_BIAS,
    scale_factor: float = TABLE1_SCALE_FACTOR,
) -> SensorErrors:
    """
    Draw one sensor set's errors with Table 1's values as standard deviations.

    Misalignment: each sensor's axis h_i is tilted by an angle theta_i ~ N(0, misalignment)
    towards a direction d_i uniform on the circle perpendicular to h_i, so the true axis
    cos(theta) h_i + sin(theta) d_i stays a unit vector and H_m,i = true axis - h_i
    (first order: theta_i d_i; the scale factor is kept separate). Scale factor and bias
    are N(0, value). Draw order (fixed): tilt angles, tilt directions, scale factors,
    biases.
    """
    for name, v in (
        ('misalignment', misalignment),
        ('bias', bias),
        ('scale_factor', scale_factor),
    ):
        if not (math.isfinite(v) and v >= 0.0):
            raise ValueError(f'{name}: must be a finite std >= 0, got {v!r}')
    h = geometry.axes
    m = geometry.m
    theta = rng.normal(0.0, 1.0, m) * misalignment
    psi = rng.uniform(0.0, 2.0 * np.pi, m)
    sf = rng.normal(0.0, 1.0, m) * scale_factor
    b = rng.normal(0.0, 1.0, m) * bias
    # orthonormal pair (e1, e2) perpendicular to each axis
    ref = np.where(np.abs(h[:, [0]]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(h, ref)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(h, e1)
    d = np.cos(psi)[:, None] * e1 + np.sin(psi)[:, None] * e2
    tilted = np.cos(theta)[:, None] * h + np.sin(theta)[:, None] * d
    return SensorErrors(misalignment=tilted - h, scale_factor=sf, bias=b)
