"""
Flight-like data of co-aligned consumer IMUs, for tests that run without the shared flights.

What the quadrotor recordings show (../shared/realdata/ansfl_quad/README.md) and the paper's
model lacks:

- motion from the first sample (a segment starts in the air: calibration happens moving),
  a sum of sinusoids per axis with rates of 100-300 deg/s; or, with ``static_time``, a
  vehicle that boots at rest on the ground and takes off after it (a calibration at rest);
- heavy-tailed vibration: each IMU's error is Student-t (``tail_dof``) white noise, plus
  rare bursts (``burst_rate`` per s, ``burst_samples`` long) many times the noise;
- unsynchronised IMUs: IMU k samples the body rate ``offsets[k]`` s late (its own clock
  and filter), so the deviations grow with the angular acceleration;
- a small scale-factor and misalignment error per IMU, constant;
- a calm hover instead of the ground (``static_rate``): before the take-off the body turns by
  a smooth random rate of a few deg/s (the attitude loop's corrections), small enough that a
  calibration there counts as at rest by the gyros' rule;
- accelerometers: gravity plus white noise (``accel_noise_std``), with ``accel_positions``
  the lever-arm terms w_dot x r_k + w x (w x r_k) of each IMU's place, and, optionally, the
  flights' vibration (``accel_vibration_std``, per body axis): the first difference of
  Student-t noise, e_k = s (u_k - u_{k-1}) / sqrt(2). Its rms is s per sample, but a mean of
  n samples telescopes to s (u_n - u_0) / (n sqrt(2)), of std s / n rather than s / sqrt(n):
  the DOTs' deviations in flight are of that kind (rms 0.7-4 m/s^2 per sample, 0.5 s means
  0.2-0.5 of what white noise of that rms would give, docs/results.md "Real flights").

:func:`flight` returns the stamps, the rates (n, imus, 3) rad/s and the specific forces
(n, imus, 3) m/s^2; :func:`write_csv` writes them in the recordings' layout (IMU_k.csv,
deg/s), so formats/ansfl_quad.py reads them as it reads a real segment.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path

import numpy as np
from redundant_imu_fdi.core.lever_arm import specific_force
from redundant_imu_fdi.sim.trajectory import SmoothRandom

DEG = math.pi / 180.0
G = 9.80665


@dataclass(frozen=True)
class FlightSpec:
    duration: float = 30.0  # s
    rate: float = 120.0  # Hz
    imus: int = 4
    noise_std: float = 1.5 * DEG  # rad/s, the Student-t's scale
    tail_dof: float = 3.0  # Student-t degrees of freedom (3: heavy tails, finite variance)
    burst_rate: float = 0.5  # bursts per s over all IMUs
    burst_samples: int = 3  # samples per burst
    burst_size: float = 25.0 * DEG  # rad/s: peak of a burst
    #: s: each IMU's sampling delay (unsynchronised clocks); None: 0, +4, -3, +6 ms ...
    offsets: tuple[float, ...] | None = None
    max_rate: float = 200.0 * DEG  # rad/s: amplitude of the largest sinusoid
    scale_std: float = 3e-3  # 1, per-axis scale-factor error
    misalignment_std: float = 2e-3  # rad
    accel_noise_std: float = 0.5  # m/s^2
    #: m/s^2 per sample, per body axis (x, y, z): the differenced vibration; 0 = none. The
    #: flights' level is about (2.0, 0.9, 3.3)
    accel_vibration_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: rad/s per body axis: more Student-t vibration on each IMU's gyro axis, its std this times
    #: |w_dot|^2 / mean |w_dot|^2 (the rough flights' deviations follow the angular
    #: acceleration, x and y 3-4 times more than z: docs/results.md "The rough sessions");
    #: 0 = none
    gyro_vibration_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    seed: int = 0
    #: s at rest before the motion (a boot on the ground); the motion's amplitude then rises
    #: linearly over TAKE_OFF s (a take-off, not a step of 200 deg/s). 0: moving from t = 0.
    #: The noise and bursts are the same at rest (the motors' vibration is the gyro_vibration
    #: term, which follows the motion and so is 0 at rest)
    static_time: float = 0.0
    #: rad/s per axis: the std of a smooth random rate (correlation time HOVER_CORRELATION)
    #: added to the motion from t = 0, a calm hover's before the take-off; 0: none (the ground)
    static_rate: float = 0.0
    #: m, body frame, one (x, y, z) per IMU: where each IMU's accelerometers sit; None: all
    #: at the origin (no lever-arm term)
    accel_positions: tuple[tuple[float, float, float], ...] | None = None


#: s: the rise of the motion's amplitude after ``static_time``
TAKE_OFF = 1.0
#: s: the correlation time of the hover's rate (``static_rate``)
HOVER_CORRELATION = 0.5


def _body_rate(t: np.ndarray, spec: FlightSpec, rng: np.random.Generator) -> np.ndarray:
    """(n, 3) rad/s: three sinusoids per axis, random phase, from t = 0 (already moving)."""
    w = np.zeros((t.size, 3))
    for axis in range(3):
        for k, (amp, period) in enumerate(((1.0, 4.0), (0.4, 1.3), (0.15, 0.45))):
            w[:, axis] += amp * spec.max_rate * (0.5 + 0.5 * axis / 2) * np.sin(
                2 * math.pi * t / (period * (1 + 0.2 * axis)) + rng.uniform(0, 2 * math.pi)
            )
    return w


def _motion(t: np.ndarray, spec: FlightSpec) -> np.ndarray:
    """
    (n, 3) rad/s: the body rate, at rest until ``static_time``, then the sinusoids.

    After a static start they run from their t = 0 phase at the take-off, w(t) = r(t)
    w_s(t - static_time), r rising from 0 to 1 over TAKE_OFF s.
    """
    rng = np.random.default_rng(spec.seed + 1)  # one phase draw: the same motion for every IMU
    hover = 0.0
    if spec.static_rate > 0.0:
        hover = SmoothRandom(std=spec.static_rate, correlation_time=HOVER_CORRELATION,
                             seed=spec.seed + 3).rate(t)
    if spec.static_time == 0.0:
        return _body_rate(t, spec, rng) + hover
    since = t - spec.static_time
    ramp = np.clip(since / TAKE_OFF, 0.0, 1.0)
    return ramp[:, None] * _body_rate(since, spec, rng) + hover


def flight(spec: FlightSpec = FlightSpec()) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (t (n,), gyro (n, imus, 3) rad/s, accel (n, imus, 3) m/s^2), seeded."""
    if not (math.isfinite(spec.static_time) and 0.0 <= spec.static_time):
        raise ValueError(f'static_time: a finite time >= 0 s, got {spec.static_time}')
    rng = np.random.default_rng(spec.seed)
    n = int(round(spec.duration * spec.rate))
    t = np.arange(n) / spec.rate
    offsets = spec.offsets
    if offsets is None:
        offsets = tuple((0.0, 4e-3, -3e-3, 6e-3, -5e-3, 2e-3)[k % 6] for k in range(spec.imus))
    if len(offsets) != spec.imus:
        raise ValueError(f'offsets: {len(offsets)} values for {spec.imus} IMUs')
    positions = None
    if spec.accel_positions is not None:
        positions = np.asarray(spec.accel_positions, float)
        if positions.shape != (spec.imus, 3) or not np.all(np.isfinite(positions)):
            raise ValueError(f'accel_positions: {spec.imus} finite (x, y, z), got '
                             f'shape {positions.shape}')
    gyro = np.empty((n, spec.imus, 3))
    accel = np.empty((n, spec.imus, 3))
    for k in range(spec.imus):
        # the same motion for every IMU, seen offsets[k] s late
        true = _motion(t - offsets[k], spec)
        m = np.eye(3) + np.diag(rng.normal(0, spec.scale_std, 3)) + rng.normal(
            0, spec.misalignment_std, (3, 3)) * (1 - np.eye(3))
        e = rng.standard_t(spec.tail_dof, (n, 3)) * spec.noise_std
        gyro[:, k] = true @ m.T + e
        accel[:, k] = np.array([0.0, 0.0, G]) + rng.normal(0, spec.accel_noise_std, (n, 3))
        if positions is not None:  # f_k = f_0 + w_dot x r_k + w x (w x r_k)
            wd = np.gradient(true, 1.0 / spec.rate, axis=0)
            accel[:, k] += specific_force(np.zeros(3), true, wd, positions[k:k + 1])[:, 0]
    vib = np.asarray(spec.accel_vibration_std, float)
    if vib.shape != (3,) or not np.all(np.isfinite(vib) & (vib >= 0)):
        raise ValueError(f'accel_vibration_std: three finite values >= 0, got {vib}')
    if vib.any():
        # its own generator: the gyros and the white accelerometer noise stay as without it
        vrng = np.random.default_rng([spec.seed, 7])
        u = vrng.standard_t(spec.tail_dof, (n + 1, spec.imus, 3))
        u /= math.sqrt(spec.tail_dof / (spec.tail_dof - 2.0))  # unit variance
        accel += vib * np.diff(u, axis=0) / math.sqrt(2.0)
    gyro += _gyro_vibration(spec, t)
    bursts = rng.poisson(spec.burst_rate * spec.duration)
    for _ in range(bursts):
        k, axis = rng.integers(spec.imus), rng.integers(3)
        at = rng.integers(0, max(1, n - spec.burst_samples))
        gyro[at:at + spec.burst_samples, k, axis] += spec.burst_size * rng.choice((-1.0, 1.0))
    return t, gyro, accel


def _gyro_vibration(spec: FlightSpec, t: np.ndarray) -> np.ndarray | float:
    """(n, imus, 3) Student-t vibration of std gyro_vibration_std |w_dot|^2 / mean |w_dot|^2."""
    n = t.size
    vib = np.asarray(spec.gyro_vibration_std, float)
    if vib.shape != (3,) or not np.all(np.isfinite(vib) & (vib >= 0)):
        raise ValueError(f'gyro_vibration_std: three finite values >= 0, got {vib}')
    if not vib.any():
        return 0.0
    # its own generator: everything else stays as without it
    u = np.random.default_rng([spec.seed, 11]).standard_t(spec.tail_dof, (n, spec.imus, 3))
    moving = t >= spec.static_time
    if not moving.any():
        return 0.0
    acc = np.linalg.norm(np.gradient(_motion(t, spec), t, axis=0), axis=1)
    # the mean over the motion (after a static start: the rest would raise the flight's level)
    level = acc**2 / float(np.mean(acc[moving]**2))
    return vib * level[:, None, None] * u / math.sqrt(spec.tail_dof / (spec.tail_dof - 2.0))


def write_csv(folder: str | Path, t: np.ndarray, gyro: np.ndarray, accel: np.ndarray) -> Path:
    """Write IMU_1.csv ... in the flight recordings' columns; returns IMU_1.csv."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    header = 'time,Euler_X,Euler_Y,Euler_Z,Acc_X,Acc_Y,Acc_Z,Gyr_X,Gyr_Y,Gyr_Z'
    for k in range(gyro.shape[1]):
        rows = np.column_stack([t, np.zeros((t.size, 3)), accel[:, k], gyro[:, k] / DEG])
        np.savetxt(folder / f'IMU_{k + 1}.csv', rows, delimiter=',', header=header,
                   comments='', fmt='%.9g')
    return folder / 'IMU_1.csv'
