"""
The data checked against the parameters (core/data_check.py), in the core.

Rates measured from stamps (a sample rate 4x or 1/4 the configured one refuses monitoring, 15 %
off warns, 5 % off is quiet), the mounting fitted over calibration (a gyro tilted 10 deg warns,
30 deg is an error, Table 1 errors are quiet, a calibration at rest measures nothing), and a
calibration that measured nothing gives no noise estimate and no noise warning.

Simulated dodecahedron, 1 deg/h noise, seeded; SmoothRandom motion of 10 deg/s std.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from redundant_imu_fdi.core import data_check as dc
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.monitor import Monitor, MonitorConfig
from redundant_imu_fdi.core.pipeline import FdiPipeline, PipelineConfig
from redundant_imu_fdi.sim import ConstantRate, simulate, SmoothRandom

SIGMA = 4.8481e-6  # rad/s (1 deg/h)
STAMP0 = 1_700_000_000.0
GEOMETRY = Geometry.dodecahedron()


def _pipeline(rate: float, axes=None, calibration_time: float = 10.0,
              noise=0.0) -> FdiPipeline:
    g = GEOMETRY if axes is None else Geometry.from_axes(axes)
    mon = MonitorConfig.for_geometry(g, noise, rate, calibration_time=calibration_time)
    return FdiPipeline(PipelineConfig(g, mon, sync_tolerance=0.5, sync_wait=0.05,
                                      time_jump_threshold=1.0, saturation_limit=0.0,
                                      clock_isolation_time=0.25))


def _feed(p: FdiPipeline, sim) -> list:
    out = []
    for k, t in enumerate(sim.t):
        for i in range(sim.measurements.shape[1]):
            out += p.push(i, STAMP0 + t, float(sim.measurements[k, i]))
    return out + p.flush()


def _sim(rate=50.0, duration=20.0, trajectory=None, geometry=GEOMETRY, seed=3):
    return simulate(geometry, duration, rate,
                    trajectory=trajectory or SmoothRandom(std=math.radians(10.0), seed=seed),
                    noise_std=SIGMA, seed=seed)


# ------------------------------------------------------------------ rates
def test_rate_meter_takes_the_median_step_despite_a_gap_and_a_duplicate():
    meter = dc.RateMeter(2, samples=32)
    t = STAMP0 + np.arange(32) / 200.0
    t[10] = t[9]  # a duplicate stamp
    t[20:] += 0.5  # a gap of 0.5 s
    for s in t:
        meter.add(0, s)
    assert not meter.full  # channel 1 has not spoken
    meter.add_block(np.ones(32, dtype=int), STAMP0 + np.arange(32) / 50.0)
    assert meter.full
    # stamps near 1.7e9 s are doubles to 2.4e-7 s: one step of 5 ms to 5e-5
    assert meter.rates() == pytest.approx([200.0, 50.0], rel=1e-4)


@pytest.mark.parametrize('data_rate, level', [(200.0, 'error'), (12.5, 'error'),
                                              (57.5, 'warn'), (52.5, None)])
def test_rate_findings_name_sample_rate_configured_and_measured(data_rate, level):
    names = tuple(f'gyro_{i}' for i in range(1, 7))
    findings, refused = dc.rate_findings(names, 50.0, np.full(6, data_rate))
    if level is None:  # 5 % off: within the 10 % tolerance
        assert findings == [] and refused == ''
        return
    (f,) = findings  # one finding for six channels at one rate
    assert f.level == level and f.parameter == 'sample_rate' and f.sensors == names
    assert f.configured == 50.0 and f.measured == pytest.approx(data_rate)
    assert 'sample_rate: 50 Hz configured' in f.message and f'{data_rate:.4g} Hz' in f.message
    assert bool(refused) == (level == 'error')


def test_one_channel_at_4x_while_the_others_fit_is_an_error_not_a_refusal():
    names = tuple(f'gyro_{i}' for i in range(1, 7))
    findings, refused = dc.rate_findings(names, 50.0, [50.0, 50.0, 50.0, 50.0, 200.0, 50.0])
    (f,) = findings
    assert refused == '' and f.level == 'error' and f.sensors == ('gyro_5',)
    assert 'the others fit; its extra samples are rejected (rate)' in f.message


def test_a_200_hz_stream_at_sample_rate_50_is_refused_early_and_no_epoch_follows():
    sim = _sim(rate=200.0, duration=12.0)
    p = _pipeline(50.0)
    out = _feed(p, sim)
    assert 'arrive at 200 Hz' in p.refused and 'set sample_rate: 200' in p.refused
    # the verdict after 32 samples of each gyro (0.16 s of data): at most those epochs
    assert len(out) <= 32 and not any(r.events for r in out)
    assert p.monitor.mode.value == 'calibrating'


def test_a_50_hz_stream_at_sample_rate_200_is_refused():
    p = _pipeline(200.0)
    out = _feed(p, _sim(rate=50.0, duration=12.0))
    assert 'arrive at 50 Hz' in p.refused and len(out) <= 32
    assert [f.level for f in p.data_findings] == ['error']


def test_the_right_rate_is_quiet_and_monitors():
    p = _pipeline(50.0)
    out = _feed(p, _sim(duration=12.0))
    assert p.refused == '' and p.rate_findings == []
    assert p.measured_rates == pytest.approx(np.full(6, 50.0), rel=1e-6)
    assert out[-1].mode.value == 'monitoring'


# ------------------------------------------------------------------ mounting
def _tilted(i: int, deg: float) -> np.ndarray:
    """Return the dodecahedron with gyro i's true axis turned ``deg`` about a perpendicular."""
    axes = GEOMETRY.axes.copy()
    a = axes[i]
    perp = np.cross(a, [0.0, 0.0, 1.0] if abs(a[2]) < 0.9 else [1.0, 0.0, 0.0])
    perp /= np.linalg.norm(perp)
    r = math.radians(deg)
    axes[i] = math.cos(r) * a + math.sin(r) * perp
    return axes


@pytest.mark.parametrize('deg, level', [(10.0, 'warn'), (30.0, 'error')])
def test_a_tilted_gyro_is_found_with_its_measured_axis(deg, level):
    truth = Geometry.from_axes(_tilted(2, deg))
    p = _pipeline(50.0, calibration_time=10.0)  # configured: the nominal dodecahedron
    _feed(p, _sim(duration=12.0, geometry=truth))
    found = p.monitor.mounting_findings
    assert [f.sensors for f in found] == [('gyro_3',)]
    (f,) = found
    assert f.level == level and f.parameter == 'sensor_axes'
    assert f.configured == pytest.approx(GEOMETRY.axes[2], abs=1e-4)
    # the attribution is exact for one channel's error (Sherman-Morrison, data_check's
    # docstring); the noise (1 deg/h against 10 deg/s of motion) adds far less than 0.1 deg
    angle = float(f.message.split(' deg off')[0].split()[-1])
    assert angle == pytest.approx(deg, abs=0.2)
    assert 'sensor_axes: gyro_3 configured [' in f.message


def test_table1_errors_and_noise_are_quiet():
    p = _pipeline(50.0)
    _feed(p, _sim(duration=12.0))
    assert p.monitor.mounting_findings == ()


def test_a_calibration_at_rest_measures_no_axis():
    truth = Geometry.from_axes(_tilted(2, 30.0))
    p = _pipeline(50.0)
    _feed(p, _sim(duration=12.0, geometry=truth, trajectory=ConstantRate([0.0, 0.0, 0.0])))
    assert p.monitor.mounting_findings == ()
    fit = dc.mounting_fit(np.zeros((100, 6)), np.zeros((100, 3)), GEOMETRY.axes)
    assert fit.directions == 0 and np.allclose(fit.measured, GEOMETRY.axes)


def test_motion_about_one_axis_fits_that_direction_only():
    """Rotation about z alone: only z's column of each axis is measured (a lower bound)."""
    axes = GEOMETRY.axes.copy()
    elevation = math.asin(axes[0, 2]) - math.radians(30.0)  # gyro_1 tilted 30 deg down
    axes[0] = [math.cos(elevation), 0.0, math.sin(elevation)]  # (its y is 0)
    truth = Geometry.from_axes(axes)
    t = np.arange(600) / 50.0
    w = np.zeros((600, 3))
    w[:, 2] = 0.2 * np.sin(2 * np.pi * 0.3 * t)
    m = w @ truth.axes.T + SIGMA * np.random.default_rng(1).standard_normal((600, 6))
    fit = dc.mounting_fit(m @ GEOMETRY.projector.T, m @ GEOMETRY.pinv.T, GEOMETRY.axes)
    assert fit.directions == 1
    # every axis moves along the one excited direction only; the others stay as configured
    assert np.linalg.matrix_rank(fit.measured - GEOMETRY.axes, tol=1e-9) == 1
    assert fit.angle_deg[0] > dc.AXIS_WARN_DEG
    found = dc.mounting_findings(tuple(f'g{i}' for i in range(6)), 'gyro', GEOMETRY.axes, fit)
    assert found and all('(motion in 1 of 3 directions: a lower bound)' in f.message
                         for f in found)


# ------------------------------------------------------------------ noise
def test_calibration_time_0_gives_no_noise_estimate_and_no_warning():
    noise = np.full(6, 3 * SIGMA)  # configured: 3x the data's, a warning if anything measured
    p = _pipeline(50.0, calibration_time=0.0, noise=noise)
    out = _feed(p, _sim(duration=4.0))
    assert out[-1].mode.value == 'monitoring'
    assert p.monitor.noise_warnings == ()
    assert np.all(np.isnan(p.monitor.noise_estimate))
    assert p.monitor.noise_std == pytest.approx(noise)


def test_a_full_calibration_still_warns_of_a_noise_3x_off():
    noise = np.full(6, 3 * SIGMA)
    p = _pipeline(50.0, calibration_time=10.0, noise=noise)
    _feed(p, _sim(duration=12.0))
    assert len(p.monitor.noise_warnings) == 6
    assert np.all(np.isfinite(p.monitor.noise_estimate))


def test_a_monitor_without_calibration_data_keeps_no_estimate():
    cfg = MonitorConfig.for_geometry(GEOMETRY, SIGMA, 50.0, calibration_time=1.0)
    mon = Monitor(GEOMETRY, cfg)
    rates = np.full(6, np.nan)
    for k in range(100):  # every epoch incomplete: nothing reaches calibration
        mon.update(STAMP0 + k / 50.0, rates)
    assert mon.noise_warnings == () and np.all(np.isnan(mon.noise_estimate))
