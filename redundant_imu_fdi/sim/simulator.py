"""
Seeded simulator of m single-axis gyros, eq. (8), vectorized over samples.

    m = (I + E_SF)(H_n + H_m) omega + b_s + f + nu,   nu ~ N(0, diag(noise_std^2))

Randomness: one ``np.random.default_rng(seed)`` is split (``Generator.spawn``) into
independent streams for the sensor errors, the noise and each fault (by its position
in ``faults``). So a run repeats exactly for a seed, and the noise and errors do not
depend on which faults are present (or on ``errors``): a faulty and a nominal run with
the same seed differ by the fault only.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.sim.faults import Fault, FaultError
from redundant_imu_fdi.sim.sensors import DEG_PER_HOUR, no_errors, SensorErrors, table1_errors
from redundant_imu_fdi.sim.trajectory import Table2, Trajectory

#: Sample-index tolerance: an onset within 1e-6 of a period before a stamp starts there.
_INDEX_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class SimResult:
    """
    One simulated run.

    ``measurements`` is NaN where ``missing`` (dropout: no message at all) and where a NaN fault
    made the sensor send NaN (a message with NaN inside, ``missing`` False).
    """

    t: np.ndarray  # (n,) s, t0 + k / sample_rate
    true_rate: np.ndarray  # (n, 3) rad/s, body frame
    measurements: np.ndarray  # (n, m) rad/s
    missing: np.ndarray  # (n, m) bool
    geometry: Geometry
    noise_std: np.ndarray  # (m,) rad/s, nominal (before noise faults)
    sample_rate: float
    faults: tuple[Fault, ...]
    errors: SensorErrors
    seed: int | None = 0

    @property
    def n(self) -> int:
        return int(self.t.shape[0])

    @property
    def m(self) -> int:
        return int(self.measurements.shape[1])

    def active(self, fault: Fault) -> np.ndarray:
        """(n,) bool: the samples where ``fault`` is active."""
        k0, k1 = _span(fault, float(self.t[0]), self.sample_rate, self.n)
        mask = np.zeros(self.n, dtype=bool)
        mask[k0:k1] = True
        return mask

    def faulty(self) -> np.ndarray:
        """(n, m) bool: the samples where at least one fault acts on the sensor."""
        out = np.zeros((self.n, self.m), dtype=bool)
        for f in self.faults:
            out[:, f.sensor] |= self.active(f)
        return out


def fault_onset_index(result: SimResult, fault: Fault) -> int:
    """Index of the first sample with stamp >= fault.onset (n if after the run)."""
    return _span(fault, float(result.t[0]), result.sample_rate, result.n)[0]


def faulty_output(true: np.ndarray, bias: np.ndarray, noise: np.ndarray, sigma: np.ndarray,
                  t: np.ndarray, faults: tuple[Fault, ...], fault_rngs: list, t0: float,
                  rate: float) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the outputs (n, m) with the faults applied, and the missing mask.

    The composition of eq. (8) for gyros and accelerometers alike: scale and noise change
    their terms, bias/ramp/spikes add (in units of ``sigma``), then stuck freezes the
    result, then nan, then dropout override it. ``noise`` is changed in place.
    """
    n, m = true.shape
    gain = np.ones((n, m))
    spans = [_span(f, t0, rate, n) for f in faults]
    additive = np.zeros((n, m))
    for f, (k0, k1), rng in zip(faults, spans, fault_rngs):
        i, s = f.sensor, slice(k0, k1)
        if f.kind == 'scale':
            gain[s, i] *= 1.0 + f.size
        elif f.kind == 'noise':
            noise[s, i] *= f.size
        elif f.kind == 'bias':
            additive[s, i] += f.size * sigma[i]
        elif f.kind == 'ramp':
            additive[s, i] += f.size * sigma[i] * (t[s] - f.onset)
        elif f.kind == 'spikes':
            # drawn over the whole run so the pattern does not depend on the span
            hit = rng.random(n) < f.probability
            sign = np.where(rng.random(n) < 0.5, -1.0, 1.0)
            additive[s, i] += (hit * sign * f.size * sigma[i])[s]
    y = true * gain + bias + additive + noise
    missing = np.zeros((n, m), dtype=bool)
    for kind in ('stuck', 'nan', 'dropout'):
        for f, (k0, k1), rng in zip(faults, spans, fault_rngs):
            if f.kind != kind or k0 >= k1:
                continue
            i = f.sensor
            if kind == 'stuck':
                y[k0:k1, i] = y[k0, i]
            elif kind == 'nan':
                y[k0:k1, i] = np.where((rng.random(n) < f.probability)[k0:k1], np.nan, y[k0:k1, i])
            else:
                missing[k0:k1, i] = True
    y[missing] = np.nan
    return y, missing


def _span(fault: Fault, t0: float, rate: float, n: int) -> tuple[int, int]:
    def index(stamp: float) -> int:
        return int(min(max(math.ceil((stamp - t0) * rate - _INDEX_TOL), 0), n))

    return index(fault.onset), (n if fault.end is None else index(fault.end))


def checked_run(m: int, duration: float, sample_rate: float, t0: float, noise_std,
                faults: Sequence[Fault], what: str = 'sensor') -> tuple[int, np.ndarray, tuple]:
    """
    Check a simulation's inputs; return the sample count, the noise per sensor and the faults.

    Shared by :func:`simulate` and sim.specific_force (``what`` names the sensors).
    """
    for name, v in (('duration', duration), ('sample_rate', sample_rate)):
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f'{name}: must be finite and > 0, got {v!r}')
    if not math.isfinite(t0):
        raise ValueError(f't0: must be finite, got {t0!r}')
    n = int(round(duration * sample_rate))
    if n < 1:
        raise ValueError(f'duration: {duration} s at {sample_rate} Hz gives no sample')
    sigma = np.asarray(noise_std, dtype=float)
    if sigma.ndim == 0:
        sigma = np.full(m, float(sigma))
    if sigma.shape != (m,) or not np.all(np.isfinite(sigma)) or np.any(sigma < 0):
        raise ValueError(f'noise_std: expected one or {m} finite values >= 0, got {noise_std!r}')
    faults = tuple(faults)
    for j, f in enumerate(faults):
        if not isinstance(f, Fault):
            raise FaultError(f'faults: item {j} is not a Fault: {f!r}')
        if f.sensor >= m:
            raise FaultError(
                f'sensor: fault {j} names {what} {f.sensor}, only {m} {what}s (0..{m - 1})'
            )
    return n, sigma, faults


def drawn_errors(errors: str | SensorErrors | None, geometry: Geometry, rng,
                 **table1: float) -> SensorErrors:
    """
    Return the sensor errors: given, none (None) or Table 1's drawn with ``rng``.

    ``table1`` passes on to table1_errors (the accelerometers take bias=0).
    """
    if isinstance(errors, SensorErrors):
        if errors.m != geometry.m:
            raise ValueError(
                f'errors: SensorErrors for {errors.m} sensors, geometry has {geometry.m}'
            )
        return errors
    if errors is None:
        return no_errors(geometry.m)
    if errors == 'table1':
        return table1_errors(geometry, rng, **table1)
    raise ValueError(f"errors: expected 'table1', None or SensorErrors, got {errors!r}")


def simulate(
    geometry: Geometry | Sequence[Sequence[float]] | np.ndarray,
    duration: float,
    sample_rate: float = 50.0,
    trajectory: Trajectory | None = None,
    noise_std: float | Sequence[float] | np.ndarray = DEG_PER_HOUR,
    errors: str | SensorErrors | None = 'table1',
    faults: Sequence[Fault] = (),
    seed: int = 0,
    t0: float = 0.0,
) -> SimResult:
    """
    Simulate ``round(duration * sample_rate)`` sample-sets at t0 + k / sample_rate.

    ``errors``: "table1" draws Table 1 errors (seeded), None means ideal sensors, or a
    given SensorErrors. ``trajectory`` defaults to Table2(). Faults compose in this
    order: scale and noise change their terms of eq. (8), bias/ramp/spikes add to f,
    then stuck freezes the resulting output, then nan, then dropout override it. A
    fault with onset before t0 is already under way at t0 (a ramp has drifted, a stuck
    output holds the first sample).
    """
    if not isinstance(geometry, Geometry):
        geometry = Geometry.from_axes(geometry)
    m = geometry.m
    n, sigma, faults = checked_run(m, duration, sample_rate, t0, noise_std, faults)
    trajectory = Table2() if trajectory is None else trajectory

    err_rng, noise_rng, fault_root = np.random.default_rng(seed).spawn(3)
    fault_rngs = fault_root.spawn(len(faults))
    errors = drawn_errors(errors, geometry, err_rng)

    t = t0 + np.arange(n) / sample_rate
    w = np.asarray(trajectory.rate(t), dtype=float)
    if w.shape != (n, 3):
        raise ValueError(f'trajectory: rate(t) returned shape {w.shape}, expected ({n}, 3)')
    noise = noise_rng.standard_normal((n, m)) * sigma

    y, missing = faulty_output(w @ errors.measurement_matrix(geometry).T, errors.bias, noise,
                               sigma, t, faults, fault_rngs, t0, sample_rate)
    return SimResult(
        t=t,
        true_rate=w,
        measurements=y,
        missing=missing,
        geometry=geometry,
        noise_std=sigma,
        sample_rate=float(sample_rate),
        faults=faults,
        errors=errors,
        seed=seed,
    )
