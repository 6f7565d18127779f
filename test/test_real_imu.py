"""
Real MEMS IMUs (the MIMU4444 array) through the Monitor.

Ordinary MEMS use with the defaults (noise learned from data, bias tracking, motion-aware test,
devices, cascade guard).

MEMS set: the paper's dodecahedron of single-axis gyros at 0.01 deg/s noise per sample
(1.745e-4 rad/s) unless a test says otherwise; only geometry and rate are configured.

The Monitor is the FastMonitor, the one the node runs by default (parameter ``compiled``): its
monitoring epochs run compiled and equal the core's per element (test_fast_equivalence.py,
test_kernel_contract.py); every other epoch is the core's own code. Hours of epochs cost 7x less
CPU that way.
"""
from __future__ import annotations

import numpy as np
import pytest
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.geometry import Capability
from redundant_imu_fdi.core.monitor import Monitor
from redundant_imu_fdi.fast.monitor import FastMonitor
from redundant_imu_fdi.sim import ConstantRate, Fault, simulate, SmoothRandom

SIG = np.radians(0.01)  # rad/s per sample
RATE = 20.0  # Hz: hours of data stay cheap (the statistics are per sample)


def _monitor(cfg: FdiConfig) -> Monitor:
    """Return the node's default gyro Monitor for ``cfg`` (compiled common epoch)."""
    return FastMonitor(cfg.geometry(), cfg.monitor_config())


def _feed(mon: Monitor, t: np.ndarray, rates: np.ndarray, until_first_event: bool = False):
    """Return the events and the peak statistic over B (until_first_event: up to one event)."""
    events, peak = [], 0.0
    for k in range(t.size):
        r = mon.update(float(t[k]), rates[k])
        events += r.events
        if r.mode.value != 'calibrating' and np.isfinite(r.threshold):
            peak = max(peak, float(r.llr.max() / r.threshold))
        if events and until_first_event:
            break
    return events, peak


def _drift(t: np.ndarray, m: int, seed: int) -> np.ndarray:
    """
    Bias random walk of 1 sigma per 20 min and a thermal warm-up, different per gyro.

    The warm-up is +-3 sigma with a 15 min time constant, then 1 sigma/h.
    """
    rng = np.random.default_rng(seed)
    dt = t[1] - t[0]
    walk = np.cumsum(rng.normal(0.0, SIG / np.sqrt(1200.0) * np.sqrt(dt), (t.size, m)), axis=0)
    amp = rng.choice([-3.0, 3.0], m) * SIG
    thermal = (
        amp * (1.0 - np.exp(-t[:, None] / 900.0))
        + rng.choice([-1.0, 1.0], m) * SIG * t[:, None] / 3600.0
    )
    return walk + thermal


def _mems(duration: float, seed: int, faults=(), trajectory=None):
    cfg = FdiConfig.from_mapping({'sample_rate': RATE})
    traj = SmoothRandom(seed=seed, std=np.radians(2.0)) if trajectory is None else trajectory
    sim = simulate(
        cfg.geometry(), duration, RATE, traj, noise_std=SIG, errors=None, faults=faults, seed=seed
    )
    return cfg, sim


def test_drifting_healthy_set_stays_quiet_for_two_hours_and_frozen_calibration_does_not():
    cfg, sim = _mems(7200.0, seed=3, trajectory=ConstantRate((0.0, 0.0, 0.0)))
    rates = sim.measurements + _drift(sim.t, cfg.m, seed=3)
    events, peak = _feed(_monitor(cfg), sim.t, rates)
    assert events == [], events
    # the CUSUM's stationary law puts it above B/2 about once in 1e6 epochs per sensor
    # without drift; with the drift tracked it stays there (measured 0.3-0.4 B)
    assert peak < 0.8
    frozen, _ = _feed(_monitor(cfg.replace(tracking_time=0.0)), sim.t, rates,
                      until_first_event=True)
    assert frozen, 'the drift must provoke false isolations with a frozen calibration'


@pytest.mark.parametrize('kind,size,window', [('bias', 6.0, 5.0), ('ramp', 0.1, 120.0)])
def test_design_bias_and_slow_ramp_still_isolated_while_tracking(kind, size, window):
    # size: F/N for the bias (the design fault), F/N per second for the ramp (6 sigma in
    # 60 s: far faster than the 600 s tracking, far slower than a step)
    onset = 900.0
    cfg, sim = _mems(onset + window + 10.0, seed=5, trajectory=ConstantRate((0.0, 0.0, 0.0)),
                     faults=[Fault(2, kind, onset, size=size)])
    rates = sim.measurements + _drift(sim.t, cfg.m, seed=5)
    events, _ = _feed(_monitor(cfg), sim.t, rates)
    assert [e.sensor_index for e in events] == [2], events
    assert onset < events[0].stamp <= onset + window


def test_noise_learned_when_not_configured_and_a_wrong_value_is_reported():
    cfg, sim = _mems(600.0, seed=7)
    mon = _monitor(cfg)
    events, _ = _feed(mon, sim.t, sim.measurements)
    assert events == []
    # 30 s of calibration at 20 Hz, the quieter half: the parity components' MAD has a
    # relative standard error of 1.166 / sqrt(300) = 7 %; equal noise stands, scaled to
    # cover the largest component (at most ~3 SE above the truth)
    np.testing.assert_allclose(mon.noise_std, SIG, rtol=0.25)
    assert np.all(mon.noise_std >= 0.95 * SIG)
    assert mon.noise_warnings == ()
    low = _monitor(cfg.replace(noise_std=[0.7 * SIG]))  # configured 30 % low
    events, _ = _feed(low, sim.t, sim.measurements)
    assert events == [] and np.all(low.noise_std >= 0.95 * SIG)  # the data overrule it
    high = _monitor(cfg.replace(noise_std=[3.0 * SIG]))
    _feed(high, sim.t[:1000], sim.measurements[:1000])
    assert len(high.noise_warnings) == cfg.m
    name, configured, estimate = high.noise_warnings[0]
    assert name == 'gyro_1' and configured == pytest.approx(3.0 * SIG) and estimate < 1.5 * SIG
    np.testing.assert_allclose(high.noise_std, 3.0 * SIG)  # above the data: kept


def _imus(rotations):
    """3-axis IMUs (rows = their axes in the body frame), one topic each: parameters."""
    axes = np.vstack(rotations)
    n = len(rotations)
    names = [f'imu{k + 1}_g{a}' for k in range(n) for a in 'xyz']
    topics = [f'/imu{k + 1}/data' for k in range(n) for _ in range(3)]
    return {'sensor_names': names, 'sensor_topics': topics, 'sensor_fields': ['x', 'y', 'z'] * n,
            'sensor_axes': axes.ravel().tolist(), 'sample_rate': RATE}


def _rot(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def test_three_coaligned_imus_isolate_a_channel_fault_as_the_whole_imu():
    cfg = FdiConfig.from_mapping(_imus([np.eye(3)] * 3))
    assert cfg.geometry().capability is Capability.ISOLATION
    sim = simulate(
        cfg.geometry(),
        60.0,
        RATE,
        SmoothRandom(seed=2, std=np.radians(2.0)),
        noise_std=SIG,
        errors=None,
        faults=[Fault(4, 'bias', 40.0, size=10.0)],
        seed=2,
    )
    mon = _monitor(cfg)
    events, _ = _feed(mon, sim.t, sim.measurements)
    assert [e.sensor_name for e in events] == ['imu2_gy', 'imu2_gx', 'imu2_gz']
    assert {e.device for e in events} == {'/imu2/data'} and len({e.stamp for e in events}) == 1
    assert 40.0 <= events[0].stamp < 42.0
    # two co-aligned IMUs left: each axis has two gyros, a fault is seen, not placed
    assert mon.capability is Capability.DETECTION_ONLY


def test_two_rotated_imus_isolate_one_channel_fault_and_keep_the_rate():
    cfg = FdiConfig.from_mapping(_imus([np.eye(3), _rot([1, 1, 1], 0.6)]))
    assert cfg.geometry().capability is Capability.ISOLATION
    sim = simulate(
        cfg.geometry(),
        60.0,
        RATE,
        SmoothRandom(seed=4, std=np.radians(2.0)),
        noise_std=SIG,
        errors=None,
        faults=[Fault(1, 'bias', 40.0, size=10.0)],
        seed=4,
    )
    mon = _monitor(cfg)
    results = [mon.update(float(t), row) for t, row in zip(sim.t, sim.measurements)]
    events = [e for r in results for e in r.events]
    assert [e.sensor_name for e in events] == ['imu1_gy', 'imu1_gx', 'imu1_gz']
    assert mon.capability is Capability.NONE
    last = results[-1]
    err = last.fused_rate - sim.true_rate[-1]
    assert np.all(np.abs(err) < 5 * np.sqrt(np.diag(last.fused_covariance)))  # imu2 alone


def test_whole_imu_fault_isolated_once_without_cascade():
    # four IMUs, each turned differently: a bias on all three gyros of one of them
    rots = [np.eye(3), _rot([1, 0, 0], 0.5), _rot([0, 1, 0], 0.5), _rot([0, 0, 1], 0.5)]
    cfg = FdiConfig.from_mapping(_imus(rots))
    faults = [Fault(i, 'bias', 40.0, size=8.0) for i in (6, 7, 8)]
    sim = simulate(
        cfg.geometry(),
        60.0,
        RATE,
        SmoothRandom(seed=6, std=np.radians(2.0)),
        noise_std=SIG,
        errors=None,
        faults=faults,
        seed=6,
    )
    events, _ = _feed(_monitor(cfg), sim.t, sim.measurements)
    assert sorted(e.sensor_name for e in events) == ['imu3_gx', 'imu3_gy', 'imu3_gz']
    assert all(str(e.reason) == 'sprt' for e in events)


def test_two_devices_failing_at_once_give_one_inconsistent_event_not_a_cascade():
    rots = [np.eye(3), _rot([1, 0, 0], 0.5), _rot([0, 1, 0], 0.5), _rot([0, 0, 1], 0.5)]
    cfg = FdiConfig.from_mapping(_imus(rots))
    # one gyro of imu1 and one of imu4 at once: no single device explains the parity
    faults = [Fault(0, 'bias', 40.0, size=12.0), Fault(10, 'bias', 40.0, size=12.0)]
    # at rest: in motion the variance model may take part of a second fault for model
    # error (sensitivity is lowered there by design)
    sim = simulate(cfg.geometry(), 60.0, RATE, ConstantRate((0.0, 0.0, 0.0)), noise_std=SIG,
                   errors=None, faults=faults, seed=8)
    mon = _monitor(cfg)
    events, _ = _feed(mon, sim.t, sim.measurements)
    assert [str(e.reason) for e in events] == ['inconsistent'], events
    assert events[0].sensor_index == -1 and mon.inconsistent and mon.active.all()


def _unsync_data(skew: float, seed: int = 12):
    """
    Three IMUs at 200 Hz.

    imu2 samples ``skew`` s after the others and says so in its stamps (an unsynchronised device
    within sync_tolerance). Brisk motion: 30 deg/s rms, 0.5 s correlation, so w_dot * 1.5 ms is ~10
    noise sigmas.
    """
    rate = 200.0
    rots = [np.eye(3), _rot([1, 0, 0], 0.5), _rot([0, 1, 0], 0.5)]
    params = _imus(rots)
    params['sample_rate'] = rate
    cfg = FdiConfig.from_mapping(params)
    traj = SmoothRandom(seed=seed, std=np.radians(30.0), correlation_time=0.5)
    a = simulate(cfg.geometry(), 50.0, rate, traj, noise_std=SIG, errors=None, seed=seed, t0=1.0)
    b = simulate(cfg.geometry(), 50.0, rate, traj, noise_std=SIG, errors=None, seed=seed + 1,
                 t0=1.0 + skew)
    late = np.arange(cfg.m) // 3 == 1
    values = np.where(late, b.measurements, a.measurements)
    stamps = np.where(late, b.t[:, None], a.t[:, None])
    return cfg, stamps, values


@pytest.mark.parametrize('motion_model', [True, False])
def test_unsynchronised_imu_at_1_5_ms_gives_no_false_alarm_during_manoeuvres(motion_model):
    """
    The offsets of the members' stamps carry (h_j .

    w_dot dt_j)^2 into the test's variance; without them (one set stamp for all) the same data
    isolate imu2 when the motion model does not cover it (with it, the skew is learned as model
    error too, at the price of sensitivity in motion).
    """
    from redundant_imu_fdi.core.pipeline import FdiPipeline
    from redundant_imu_fdi.fast.swap import use_fast

    cfg, stamps, values = _unsync_data(1.5e-3)
    cfg = cfg.replace(motion_model=motion_model)
    pipe = FdiPipeline(cfg)
    assert use_fast(pipe, 'this test')  # the node's default Monitor, as _monitor's
    events = []
    order = np.argsort(stamps, axis=None, kind='stable')
    m = cfg.m
    for flat in order:
        k, i = divmod(int(flat), m)
        for r in pipe.push(i, float(stamps[k, i]), float(values[k, i])):
            events += r.events
    assert pipe.monitor.mode.value == 'monitoring'
    assert events == [], events
    if not motion_model:
        # the control without the offsets on the unbounded test: with evidence_time the
        # skew's short bursts no longer carry a channel over B even without the offsets
        mon = _monitor(cfg.replace(evidence_time=0.0, settle_time=0.0))
        control = []
        for k in range(stamps.shape[0]):
            control += mon.update(float(stamps[k].mean()), values[k]).events
        assert any(e.device == '/imu2/data' for e in control), control
