"""
Seeded simulator of redundant accelerometers on a turning, accelerating body.

Accelerometer k, axis a_k (body frame), at r_k (m, body frame) reads

    m_k = (1 + sf_k)(a_k + da_k)^T f_k + b_k + fault_k + nu_k,   nu_k ~ N(0, sigma_k^2)
    f_k = f_0 + w_dot x r_k + w x (w x r_k),   f_0 = a_0 - g_b

the specific force at its place: f_0 at the body origin (a_0 the origin's acceleration in
body axes, ``acceleration``; g_b gravity in body axes), plus the lever-arm terms of the
rotation w(t) (the gyros' trajectory, so gyros and accelerometers see one motion).
w_dot is the trajectory's derivative by a central difference of 1e-5 s (exact to
~1e-10 relative for the smooth trajectories; a step in w, Table2 at 130 s, is a spike).
Gravity in body axes follows the attitude: dg_b/dt = -w x g_b, integrated sample to
sample by the exact rotation of the rate at the interval's midpoint, ``substeps`` per
sample (the error is O((|w| dt)^3) per step), from g_b(t0) = -gravity * ``up`` (the body's
``up`` axis against gravity: at rest f_0 = +gravity * up).

Errors and faults are the gyro simulator's (sim/sensors.py, sim/faults.py) in m/s^2:
a bias fault of size F is F * sigma of that accelerometer. Randomness as in
sim/simulator.py: one seed split into streams for errors, noise and each fault.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.lever_arm import specific_force
from redundant_imu_fdi.sim.faults import Fault
from redundant_imu_fdi.sim.sensors import SensorErrors
from redundant_imu_fdi.sim.simulator import checked_run, drawn_errors, faulty_output
from redundant_imu_fdi.sim.trajectory import Trajectory

GRAVITY = 9.80665  # m/s^2
_H = 1e-5  # s, step of the trajectory's derivative


@dataclass(frozen=True, eq=False)
class AccelSimResult:
    """One simulated run of n_acc accelerometers (``measurements`` NaN where missing)."""

    t: np.ndarray  # (n,) s
    true_rate: np.ndarray  # (n, 3) rad/s
    true_rate_dot: np.ndarray  # (n, 3) rad/s^2
    specific_force: np.ndarray  # (n, 3) m/s^2 at the body origin (f_0)
    gravity_body: np.ndarray  # (n, 3) m/s^2, gravity in body axes
    measurements: np.ndarray  # (n, n_acc) m/s^2
    missing: np.ndarray  # (n, n_acc) bool
    geometry: Geometry
    positions: np.ndarray  # (n_acc, 3) m
    noise_std: np.ndarray  # (n_acc,) m/s^2
    sample_rate: float
    faults: tuple[Fault, ...]
    errors: SensorErrors
    seed: int | None = 0

    @property
    def m(self) -> int:
        return int(self.measurements.shape[1])


def rate_derivative(trajectory: Trajectory, t: np.ndarray) -> np.ndarray:
    """(n, 3) rad/s^2: central difference of the trajectory's rate, step 1e-5 s."""
    return (np.asarray(trajectory.rate(t + _H)) - np.asarray(trajectory.rate(t - _H))) / (2.0 * _H)


def gravity_in_body(trajectory: Trajectory, t: np.ndarray, gravity: float = GRAVITY,
                    up: Sequence[float] = (0.0, 0.0, 1.0), substeps: int = 4) -> np.ndarray:
    """(n, 3) gravity in body axes along the attitude the rate turns (module docstring)."""
    u = np.asarray(up, float)
    u = u / np.linalg.norm(u)
    n = t.shape[0]
    out = np.empty((n, 3))
    g = -gravity * u
    out[0] = g
    if n == 1:
        return out
    # midpoints of every substep, rates at once
    frac = (np.arange(substeps) + 0.5) / substeps
    tm = t[:-1, None] + np.diff(t)[:, None] * frac[None, :]
    wm = np.asarray(trajectory.rate(tm.ravel())).reshape(n - 1, substeps, 3)
    h = (np.diff(t) / substeps)[:, None, None]
    # body-frame vector of a fixed world vector: g <- R(-w h) g, Rodrigues; on Python floats
    # (a 3-vector per step: numpy's per-call cost was ~0.1 ms a step, 1 s per 2500 samples)
    theta = (wm * h).tolist()
    gx, gy, gz = (float(v) for v in g)
    for k in range(n - 1):
        for tx, ty, tz in theta[k]:
            a = math.sqrt(tx * tx + ty * ty + tz * tz)
            if a > 0.0:
                kx, ky, kz = tx / a, ty / a, tz / a
                c, s = math.cos(a), math.sin(a)
                d = (kx * gx + ky * gy + kz * gz) * (1.0 - c)  # (k . g)(1 - cos a)
                gx, gy, gz = (gx * c - (ky * gz - kz * gy) * s + kx * d,
                              gy * c - (kz * gx - kx * gz) * s + ky * d,
                              gz * c - (kx * gy - ky * gx) * s + kz * d)
        out[k + 1] = gx, gy, gz
    return out


def simulate_accel(
    geometry: Geometry | Sequence[Sequence[float]] | np.ndarray,
    positions: Sequence[Sequence[float]] | np.ndarray,
    duration: float,
    sample_rate: float = 50.0,
    trajectory: Trajectory | None = None,
    acceleration: Trajectory | None = None,
    noise_std: float | Sequence[float] | np.ndarray = 0.02,
    errors: str | SensorErrors | None = None,
    faults: Sequence[Fault] = (),
    seed: int = 0,
    t0: float = 0.0,
    gravity: float = GRAVITY,
    up: Sequence[float] = (0.0, 0.0, 1.0),
    substeps: int = 4,
) -> AccelSimResult:
    """
    Simulate ``round(duration * sample_rate)`` samples at t0 + k / sample_rate.

    ``trajectory``: the rotation (rate(t), rad/s; default at rest), shared with the gyros'
    :func:`simulate`; ``acceleration``: the origin's acceleration in body axes (anything
    with ``rate(t) -> (..., 3)`` in m/s^2, e.g. SmoothRandom; default none). ``errors``:
    None (ideal), "table1" (the gyros' Table 1 factors, bias 0: use SensorErrors for
    accelerometer-sized ones) or a SensorErrors in m/s^2. Faults compose as in
    :func:`simulate` (scale, noise, bias/ramp/spikes, stuck, nan, dropout).
    """
    from redundant_imu_fdi.sim.trajectory import ConstantRate

    if not isinstance(geometry, Geometry):
        geometry = Geometry.from_axes(geometry, name='accel_axes')
    m = geometry.m
    pos = np.asarray(positions, float)
    if pos.shape != (m, 3) or not np.all(np.isfinite(pos)):
        raise ValueError(f'positions: expected ({m}, 3) finite values (m), got shape {pos.shape}')
    if not (math.isfinite(gravity) and gravity >= 0.0):
        raise ValueError(f'gravity: must be finite and >= 0, got {gravity!r}')
    n, sigma, faults = checked_run(m, duration, sample_rate, t0, noise_std, faults,
                                   what='accelerometer')
    trajectory = ConstantRate() if trajectory is None else trajectory

    err_rng, noise_rng, fault_root = np.random.default_rng(seed).spawn(3)
    fault_rngs = fault_root.spawn(len(faults))
    errors = drawn_errors(errors, geometry, err_rng, bias=0.0)

    t = t0 + np.arange(n) / sample_rate
    w = np.asarray(trajectory.rate(t), float)
    wd = rate_derivative(trajectory, t)
    g_b = gravity_in_body(trajectory, t, gravity, up, substeps)
    a0 = np.zeros((n, 3)) if acceleration is None else np.asarray(acceleration.rate(t), float)
    f0 = a0 - g_b
    f = specific_force(f0, w, wd, pos)  # (n, m, 3)
    hm = errors.measurement_matrix(geometry)  # (m, 3)
    true = np.einsum('nkj,kj->nk', f, hm)
    noise = noise_rng.standard_normal((n, m)) * sigma

    y, missing = faulty_output(true, errors.bias, noise, sigma, t, faults, fault_rngs, t0,
                               sample_rate)
    return AccelSimResult(
        t=t,
        true_rate=w,
        true_rate_dot=wd,
        specific_force=f0,
        gravity_body=g_b,
        measurements=y,
        missing=missing,
        geometry=geometry,
        positions=pos,
        noise_std=sigma,
        sample_rate=float(sample_rate),
        faults=faults,
        errors=errors,
        seed=seed,
    )
