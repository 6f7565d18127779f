"""
The in-memory form every importer produces.

IMUs, each with its own stamps, rates in its own axes and its mounting in the board frame (SI
units, no ROS).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

AXES = ('x', 'y', 'z')


@dataclass(frozen=True, eq=False)
class ImuStream:
    """
    One IMU (device): n samples at stamps ``t``.

    ``rotation``: rows = the IMU's x, y, z axes in the board frame, so its gyro channel
    c measures the board rate along ``rotation[c]``. Limits and quantization are 0 where
    the format does not say.
    """

    name: str  # device name: topic /<name>/data, frame_id <name>
    t: np.ndarray  # (n,) s from the recording's start
    gyro: np.ndarray  # (n, 3) rad/s, IMU axes (raw value kept when saturated)
    rotation: np.ndarray  # (3, 3)
    accel: np.ndarray | None = None  # (n, 3) m/s^2, IMU axes
    gyro_saturated: np.ndarray | None = None  # (n, 3) bool
    accel_saturated: np.ndarray | None = None  # (n, 3) bool
    position: np.ndarray | None = None  # (3,) m, board frame
    gyro_saturation_limit: float = 0.0  # rad/s: |value| >= limit is saturated
    gyro_quantization: float = 0.0  # rad/s per LSB
    accel_saturation_limit: float = 0.0  # m/s^2
    accel_quantization: float = 0.0  # m/s^2 per LSB

    def __post_init__(self) -> None:
        n = np.shape(self.t)[0] if np.ndim(self.t) == 1 else -1
        if n < 0:
            raise ValueError(f'{self.name}: t must be 1-D, got shape {np.shape(self.t)}')
        for what in ('gyro', 'accel', 'gyro_saturated', 'accel_saturated'):
            a = getattr(self, what)
            if a is not None and np.shape(a) != (n, 3):
                raise ValueError(f'{self.name}: {what} has shape {np.shape(a)}, expected ({n}, 3)')
        r = np.asarray(self.rotation, float)
        if r.shape != (3, 3) or not np.allclose(r @ r.T, np.eye(3), atol=1e-6):
            raise ValueError(
                f'{self.name}: rotation must be a 3x3 orthonormal matrix, got {r.tolist()}'
            )

    @property
    def n(self) -> int:
        return int(self.t.shape[0])

    @property
    def topic(self) -> str:
        """Return the IMU's sensor_msgs/Imu topic in an imported bag."""
        return f'/{self.name}/data'

    @property
    def channel_names(self) -> tuple[str, ...]:
        """imu_1 -> imu1_gx, imu1_gy, imu1_gz."""
        stem = self.name.replace('_', '')
        return tuple(f'{stem}_g{a}' for a in AXES)

    @property
    def accel_channel_names(self) -> tuple[str, ...]:
        """imu_1 -> imu1_ax, imu1_ay, imu1_az (its accelerometer channels)."""
        stem = self.name.replace('_', '')
        return tuple(f'{stem}_a{a}' for a in AXES)

    def sample_rate(self) -> float:
        """Median rate (Hz) of the positive stamp steps; 0 with fewer than 2 samples."""
        d = np.diff(self.t)
        d = d[d > 0]
        return float(1.0 / np.median(d)) if d.size else 0.0

    def saturated_count(self) -> int:
        return int(np.count_nonzero(self.gyro_saturated)) if self.gyro_saturated is not None else 0

    def window(self, start: float, end: float) -> 'ImuStream':
        """Return the samples with start <= t < end (stamps kept: recording time)."""
        k = (self.t >= start) & (self.t < end)
        cut = {w: (None if getattr(self, w) is None else getattr(self, w)[k])
               for w in ('t', 'gyro', 'accel', 'gyro_saturated', 'accel_saturated')}
        return ImuStream(**{**self.__dict__, **cut})


@dataclass(frozen=True, eq=False)
class ImuRecording:
    """A recording of one or more IMUs on one board."""

    source: str  # the file it was read from
    format: str  # noqa: A003 - the format's name (formats.FORMATS)
    imus: tuple[ImuStream, ...]
    info: dict[str, Any] = field(default_factory=dict)  # what the reader found (counts)
    attribution: str = ''  # licence / origin of the data, one paragraph

    def __post_init__(self) -> None:
        if not self.imus:
            raise ValueError(f'{self.source}: no IMU')
        names = [s.name for s in self.imus]
        if len(set(names)) != len(names):
            raise ValueError(f'{self.source}: duplicate IMU names {names}')
        object.__setattr__(self, 'imus', tuple(self.imus))

    @property
    def duration(self) -> float:
        return (
            max(float(s.t[-1]) for s in self.imus if s.n) if any(s.n for s in self.imus) else 0.0
        )

    def sample_rate(self) -> float:
        """Median of the IMUs' median rates (Hz)."""
        rates = [s.sample_rate() for s in self.imus if s.n > 1]
        return float(np.median(rates)) if rates else 0.0

    def window(self, start: float, end: float) -> 'ImuRecording':
        return ImuRecording(
            self.source,
            self.format,
            tuple(s.window(start, end) for s in self.imus),
            {**self.info, 'window': [float(start), float(end)]},
            self.attribution,
        )
