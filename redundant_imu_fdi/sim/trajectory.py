"""
Body angular-rate trajectories omega(t) for the simulator (rad/s, body frame).

Each trajectory is a small frozen dataclass with ``rate(t) -> (..., 3)``, evaluated on
any array of times at once, so the simulator never loops over samples. Every one is a
function of time only (no hidden state), so a run does not depend on the sample rate
or on where it starts.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable, Protocol, Sequence

import numpy as np

DEG = math.pi / 180.0  # rad per degree

#: Default rotation axis of Table 2. The paper does not give one; (1, 1, 1)/sqrt(3) is a
#: generic fixed axis that excites all three body axes. Its projections on the
#: dodecahedron axes are 0.81, 0.59, -0.02, -0.46, -0.10, 0.88: every sensor sees the
#: rate (sensor 3 only weakly, 2 %), and every sensor's axis is oblique to it, so the
#: misalignment of every sensor shows in the parity (the effect of the misalignment
#: depends on the rate component perpendicular to the axis, 0.9998 for sensor 3).
TABLE2_AXIS = (1.0 / math.sqrt(3.0),) * 3


def _unit(axis: Sequence[float], name: str) -> tuple[float, float, float]:
    a = np.asarray(axis, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f'{name}: expected 3 finite numbers, got {axis!r}')
    n = float(np.linalg.norm(a))
    if n == 0.0:
        raise ValueError(f'{name}: zero vector has no direction')
    return tuple(float(x) for x in a / n)  # type: ignore[return-value]


def _finite(value: float, name: str, positive: bool = False, nonneg: bool = False) -> float:
    v = float(value)
    if not math.isfinite(v) or (positive and v <= 0.0) or (nonneg and v < 0.0):
        need = '> 0' if positive else '>= 0' if nonneg else 'finite'
        raise ValueError(f'{name}: must be {need}, got {value!r}')
    return v


@dataclass(frozen=True)
class Table2:
    """
    The paper's Table 2, about a fixed unit ``axis`` (the paper gives none).

    0-80 s: 10 deg/s * sin(2 pi t / 20); 80-130 s: 0; from 130 s: 30 deg/s. Beyond the
    table's 180 s the 30 deg/s is held; before t = 0 the body is at rest.
    """

    axis: tuple[float, float, float] = TABLE2_AXIS

    def __post_init__(self) -> None:
        object.__setattr__(self, 'axis', _unit(self.axis, 'Table2.axis'))

    def magnitude(self, t: np.ndarray) -> np.ndarray:
        """Signed rate about the axis, rad/s."""
        t = np.asarray(t, dtype=float)
        w = np.where(t < 80.0, 10.0 * DEG * np.sin(2.0 * np.pi * t / 20.0), 0.0)
        w = np.where(t >= 130.0, 30.0 * DEG, w)
        return np.where(t < 0.0, 0.0, w)

    def rate(self, t: np.ndarray) -> np.ndarray:
        return self.magnitude(t)[..., None] * np.asarray(self.axis)


@dataclass(frozen=True)
class ConstantRate:
    """A constant body rate (rad/s); the default is a vehicle at rest."""

    rate_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __init__(self, rate: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        r = np.asarray(rate, dtype=float)
        if r.shape != (3,) or not np.all(np.isfinite(r)):
            raise ValueError(f'ConstantRate.rate: expected 3 finite numbers (rad/s), got {rate!r}')
        object.__setattr__(self, 'rate_xyz', tuple(float(x) for x in r))

    def rate(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.broadcast_to(np.asarray(self.rate_xyz), t.shape + (3,)).copy()


@dataclass(frozen=True)
class Sinusoid:
    """amplitude * sin(2 pi t / period + phase) about a fixed unit axis (rad/s, s, rad)."""

    amplitude: float = 10.0 * DEG
    period: float = 20.0
    axis: tuple[float, float, float] = TABLE2_AXIS
    phase: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, 'amplitude', _finite(self.amplitude, 'Sinusoid.amplitude'))
        object.__setattr__(self, 'period', _finite(self.period, 'Sinusoid.period', positive=True))
        object.__setattr__(self, 'axis', _unit(self.axis, 'Sinusoid.axis'))
        object.__setattr__(self, 'phase', _finite(self.phase, 'Sinusoid.phase'))

    def rate(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        w = self.amplitude * np.sin(2.0 * np.pi * t / self.period + self.phase)
        return w[..., None] * np.asarray(self.axis)


@dataclass(frozen=True)
class SmoothRandom:
    """
    Smooth random motion about all three axes, a stationary Gaussian process.

    Each axis is a random-phase sum of ``n_terms`` cosines whose angular frequencies
    are drawn from N(0, 1/correlation_time^2): the ensemble autocorrelation is
    std^2 exp(-tau^2 / (2 correlation_time^2)), so the motion is infinitely smooth (all
    derivatives exist), every axis has standard deviation ``std`` (rad/s), and omega(t)
    is a closed-form function of t fixed by ``seed`` alone: the same seed gives the
    same motion at any sample rate and start time.
    """

    std: float = 10.0 * DEG
    correlation_time: float = 2.0
    seed: int = 0
    n_terms: int = 64

    def __post_init__(self) -> None:
        object.__setattr__(self, 'std', _finite(self.std, 'SmoothRandom.std', nonneg=True))
        object.__setattr__(
            self,
            'correlation_time',
            _finite(self.correlation_time, 'SmoothRandom.correlation_time', positive=True),
        )
        if int(self.n_terms) < 1:
            raise ValueError(f'SmoothRandom.n_terms: must be >= 1, got {self.n_terms!r}')

    def _terms(self) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng(self.seed)
        omega = rng.standard_normal((3, self.n_terms)) / self.correlation_time
        phase = rng.uniform(0.0, 2.0 * np.pi, (3, self.n_terms))
        return omega, phase

    def rate(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        omega, phase = self._terms()
        flat = t.reshape(-1)
        out = np.empty((flat.size, 3))
        gain = self.std * math.sqrt(2.0 / self.n_terms)
        chunk = 1 << 15  # bounds the (chunk, 3, n_terms) temporary to ~50 MB
        for s in range(0, flat.size, chunk):
            arg = flat[s:s + chunk, None, None] * omega + phase
            out[s:s + chunk] = gain * np.cos(arg).sum(axis=-1)
        return out.reshape(t.shape + (3,))


class Trajectory(Protocol):
    """Anything with ``rate(t) -> (..., 3)`` in rad/s (the simulator needs nothing else)."""

    def rate(self, t: np.ndarray) -> np.ndarray: ...


#: Name -> factory (keyword arguments as the dataclass) for the CLI.
@dataclass(frozen=True)
class RestThen:
    """
    At rest until ``rest`` s, then ``then`` (a vehicle that boots on the ground, then moves).

    The rate jumps at ``rest`` from 0 to then.rate(rest) (a step, as a take-off is to the KF).
    """

    rest: float
    then: Trajectory

    def __post_init__(self) -> None:
        object.__setattr__(self, 'rest', _finite(self.rest, 'RestThen.rest', nonneg=True))

    def rate(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.where((t < self.rest)[..., None], 0.0, self.then.rate(t))


TRAJECTORIES: dict[str, Callable[..., Trajectory]] = {
    'table2': Table2,
    'constant': ConstantRate,
    'sinusoid': Sinusoid,
    'random': SmoothRandom,
}
