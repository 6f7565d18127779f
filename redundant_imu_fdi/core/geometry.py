"""
Sensor geometry and parity space, eqs. (1)-(2).

A geometry is the nominal measurement matrix H_n (m x 3): row i is the sensitive axis of
single-axis sensor i in the body frame. The parity projector V = I - H (H^T H)^-1 H^T is
symmetric, idempotent, of rank m - 3 and satisfies V H = 0, so p = V m depends on
faults and noise only, with one component per sensor as the paper requires.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property
from typing import Sequence

import numpy as np

#: H_n of the paper's Fig. 3: six single-degree-of-freedom gyros on a dodecahedron.
DODECAHEDRON_AXES = np.array(
    [
        [0.6071, 0.0, 0.7947],
        [-0.3035, 0.5257, 0.7947],
        [-0.3035, -0.5257, 0.7947],
        [-0.9822, 0.0, 0.1876],
        [0.4911, -0.8507, 0.1876],
        [0.4911, 0.8507, 0.1876],
    ]
)

#: Two sensors whose parity directions have |cos| above this cannot be told apart.
PARALLEL_COS = 1.0 - 1e-6
#: A sensor whose parity column is this short (V_ii = |V e_i|^2) has no redundancy: no other
#: sensor measures its axis, a fault on it is invisible to the parity (0 / 0 in its test)
NO_REDUNDANCY = 1e-9


class Capability(str, Enum):
    """What a set of sensors can still do."""

    ISOLATION = 'isolation'  # m >= 5, no two parity directions parallel
    DETECTION_ONLY = 'detection_only'  # m = 4 (or parallel parity directions)
    NONE = 'none'  # m <= 3, or a sensor without redundancy: a rate solution only


class GeometryError(ValueError):
    """An invalid set of sensor axes."""


@dataclass(frozen=True, eq=False)
class Geometry:
    """Nominal geometry of m single-axis sensors (validated by :meth:`from_axes`)."""

    axes: np.ndarray
    indices: tuple[int, ...] = field(default=())  # positions in the original set

    @classmethod
    def from_axes(
        cls,
        axes: Sequence[Sequence[float]] | np.ndarray,
        unit_tol: float = 1e-3,
        min_sensors: int = 4,
        name: str = 'sensor_axes',
        labels: Sequence[str] | None = None,
    ) -> 'Geometry':
        """
        Validate axes: shape (m, 3), unit rows within ``unit_tol``, rank 3, m >= min_sensors.

        ``labels`` (the sensors' names) name a bad row in the error.

        Axes are normalised after the check, so a row given to 4 decimals (Fig. 3) is
        used as an exact unit vector.
        """
        a = np.asarray(axes, dtype=float)
        if a.ndim != 2 or a.shape[1] != 3:
            raise GeometryError(f'{name}: expected shape (m, 3), got {a.shape}')
        if not np.all(np.isfinite(a)):
            raise GeometryError(f'{name}: non-finite entries')
        m = a.shape[0]
        if m < min_sensors:
            raise GeometryError(
                f'{name}: {m} sensors given, at least {min_sensors} needed for FDI'
            )
        norms = np.linalg.norm(a, axis=1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > unit_tol)
        if bad.size:
            k = int(bad[0])
            who = f'row {k}'
            if labels is not None and k < len(labels):
                who = f'{labels[k]} (row {k})'
            raise GeometryError(
                f'{name}: {who} has norm {norms[k]:.6f}, not a unit vector (tolerance {unit_tol})'
            )
        a = a / norms[:, None]
        if np.linalg.matrix_rank(a, tol=1e-6) < 3:
            raise GeometryError(f'{name}: axes have rank < 3, the body rate is not observable')
        return cls(axes=a, indices=tuple(range(m)))

    @classmethod
    def dodecahedron(cls) -> 'Geometry':
        """Return the paper's six-gyro dodecahedron, Fig. 3."""
        return cls.from_axes(DODECAHEDRON_AXES)

    def __post_init__(self) -> None:
        if not self.indices:
            object.__setattr__(self, 'indices', tuple(range(self.axes.shape[0])))

    @property
    def m(self) -> int:
        return int(self.axes.shape[0])

    @cached_property
    def pinv(self) -> np.ndarray:
        """(H^T H)^-1 H^T (3 x m): the LS rate estimate (15)."""
        h = self.axes
        return np.linalg.solve(h.T @ h, h.T)

    @cached_property
    def projector(self) -> np.ndarray:
        """V = I - H (H^T H)^-1 H^T (m x m), the parity projector of (2)."""
        v = np.eye(self.m) - self.axes @ self.pinv
        return 0.5 * (v + v.T)

    @cached_property
    def basis(self) -> np.ndarray:
        """Orthonormal parity basis U ((m-3) x m): U H = 0, U U^T = I, U^T U = V."""
        _, _, vt = np.linalg.svd(self.axes.T)
        return vt[3:].copy()

    @cached_property
    def parity_directions(self) -> np.ndarray:
        """Return the unit columns of V: the parity signature of a fault on each sensor (m x m)."""
        v = self.projector
        return v / np.linalg.norm(v, axis=0, keepdims=True)

    @cached_property
    def unmonitored(self) -> tuple[int, ...]:
        """Local positions of the sensors without redundancy (V_ii below NO_REDUNDANCY)."""
        if self.m <= 3:
            return tuple(range(self.m))
        return tuple(int(i) for i in np.flatnonzero(np.diag(self.projector) < NO_REDUNDANCY))

    @cached_property
    def capability(self) -> Capability:
        """
        Return what the set can do.

        A set with a sensor that no other measures (two co-aligned IMUs less one channel) gives
        the rate only: a fault on that sensor does not reach the parity (its column of V is 0),
        so its test has nothing to run on (sigma_p = a1 = 0) and no threshold can be designed
        for the set; the detectors test every active sensor.
        """
        if self.m <= 3 or self.unmonitored:
            return Capability.NONE
        if self.m == 4:
            return Capability.DETECTION_ONLY
        cos = np.abs(self.parity_directions.T @ self.parity_directions)
        np.fill_diagonal(cos, 0.0)
        return Capability.DETECTION_ONLY if cos.max() > PARALLEL_COS else Capability.ISOLATION

    @property
    def can_detect(self) -> bool:
        return self.capability is not Capability.NONE

    @property
    def can_isolate(self) -> bool:
        return self.capability is Capability.ISOLATION

    def subset(self, keep: Sequence[int]) -> 'Geometry':
        """
        Geometry of the sensors at local positions ``keep`` (after isolations).

        No m >= 4 check: reconfiguring down to 3 sensors is allowed (no FDI), below 3
        the rate is lost, which is an error.
        """
        keep = list(keep)
        a = self.axes[keep]
        if a.shape[0] < 3 or np.linalg.matrix_rank(a, tol=1e-6) < 3:
            raise GeometryError(f'sensors {keep}: rank < 3, the body rate is not observable')
        return Geometry(axes=a, indices=tuple(self.indices[i] for i in keep))

    def parity_std(self, noise_std: np.ndarray) -> np.ndarray:
        """Return each parity component's std: sqrt(diag(V R V)), R = diag(sigma^2)."""
        v = self.projector
        return np.sqrt(np.einsum('ij,j,ji->i', v, np.asarray(noise_std, float) ** 2, v))

    def fused(self, rates: np.ndarray) -> np.ndarray:
        """LS body rate (15) for rates of shape (..., m)."""
        return rates @ self.pinv.T

    def fused_covariance(self, noise_std: np.ndarray) -> np.ndarray:
        """Covariance of the LS rate: pinv R pinv^T (3 x 3)."""
        p = self.pinv
        return (p * np.asarray(noise_std, float) ** 2) @ p.T
