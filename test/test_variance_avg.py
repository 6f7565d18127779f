"""
The averaged, per-group motion-aware variance (``motion_average_time``, core/variance_avg.py).

What it promises: the variance the test assumes follows what the healthy parity shows, per
axis of co-aligned IMUs (the envelope of one isotropic estimate overstates it several times in
rough flight); one group and one epoch of averaging is the envelope's own one-epoch estimate;
the sensitivity after a calibration in flight starts no higher than it runs later; no burst
carries a healthy channel over B; it runs in the core Monitor only.
"""
from __future__ import annotations

import math
from pathlib import Path

from four_dots import four_dots_config, OFFSETS, RATE, run_beside_the_core
import numpy as np
import pytest
from redundant_imu_fdi.cli import results_flight as rf
from redundant_imu_fdi.cli.realdata import evaluate
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.monitor import Monitor
from redundant_imu_fdi.core.variance import MotionVariance
from redundant_imu_fdi.core.variance_avg import AveragedMotionVariance, coupled_groups
from redundant_imu_fdi.fast.monitor import not_covered
from redundant_imu_fdi.sim.flight import flight, FlightSpec

DEG = math.pi / 180.0


def test_groups_are_the_axes_of_co_aligned_imus_and_one_for_a_skewed_set():
    """Four co-aligned IMUs: one group per axis (4 components each); six skewed gyros: one."""
    groups = coupled_groups(Geometry(np.tile(np.eye(3), (4, 1))).projector)
    assert sorted(tuple(g) for g in groups) == [(0, 3, 6, 9), (1, 4, 7, 10), (2, 5, 8, 11)]
    rng = np.random.default_rng(3)
    axes = rng.normal(size=(6, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    assert [g.tolist() for g in coupled_groups(Geometry(axes).projector)] == [list(range(6))]


def test_one_group_one_epoch_is_the_envelopes_own_estimate():
    """
    Skewed set (one group), average_time = dt: the value is the envelope's one-epoch estimate.

    Per component max(0, u), u the same one-epoch unbiased excess (E - E0_D) / dof_D that
    MotionVariance computes (``last_excess``), device removal included; exact to rounding (the
    same algebra per group).
    """
    rng = np.random.default_rng(5)
    axes = rng.normal(size=(6, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    geo = Geometry(axes)
    noise = np.full(6, 0.01)
    devices = np.array([0, 0, 1, 1, 2, 3])
    dt = 1.0 / RATE
    # a budget so large that the cap never binds (the cap is the same in both)
    env = MotionVariance(dt, budget=(1e3, 1e3))
    avg = AveragedMotionVariance(dt, dt, budget=(1e3, 1e3))
    env.configure(geo, noise, devices)
    avg.configure(geo, noise, devices)
    for _ in range(200):
        w = rng.normal(0.0, 1.0, 3)
        p = geo.projector @ rng.normal(0.0, rng.choice((0.01, 0.05)), 6)
        env.update(p, w, dt, fault_free=False, learn=False)
        avg.update(p, w, dt, fault_free=False, learn=False)
        np.testing.assert_allclose(avg.components, max(env.last_excess, 0.0), rtol=1e-9,
                                   atol=1e-15)


def _monitoring(rates: np.ndarray, t: np.ndarray, average_time: float):
    """(scaled parity p_s scale / sigma_p per monitoring epoch, its scales, events, max stat/B)."""
    cfg = four_dots_config()
    mon = Monitor(cfg.geometry(), cfg.monitor_config(motion_average_time=average_time))
    z, scales, events, top = [], [], [], 0.0
    for s, x in zip(t, rates):
        r = mon.update(float(s), x)
        events += r.events
        if r.mode.name == 'MONITORING':
            comp = mon.compensator
            z.append(r.modified_parity * comp.scale_last / np.sqrt(comp._sp2))
            scales.append(comp.scale_last.copy())
            top = max(top, float(np.max(r.llr)) / r.threshold)
    return np.array(z), np.array(scales), events, top


def test_rough_synthetic_flight_variance_follows_the_parity():
    """
    The averaged variance is what the parity has on a rough synthetic flight; the envelope's not.

    A rough flight-like case (sim/flight.py, seed 5, 20 s, calibrated moving): 0.5 deg/s
    Student-t noise, bursts, IMUs 0-25 ms apart, and x, y vibration that follows the angular
    acceleration (4 deg/s x |w_dot|^2 / mean), z none, the node's defaults otherwise.

    Past the 2 s ramp the scaled parity the test sees has an rms of 0.97 with the averaged
    variance (the variance it assumes is what the parity has; tolerance 0.85-1.15: seeds 4-6
    gave 0.97-1.02, and the rms of 2160 x 12 Student-t(3) samples moves by a few per cent)
    and 0.72 with the envelope (0.69-0.78 over seeds 4-6: its variance about twice the
    parity's; asserted below 0.8); the median sensitivity rises from 0.35 to 0.57 (seeds
    4-6: 0.32-0.38 -> 0.53-0.59; asserted x 1.3). Healthy: nothing isolated, no statistic over
    0.5 B (0.11 measured; the bounded SPRT holds the bursts).
    """
    spec = FlightSpec(duration=20.0, seed=5, offsets=OFFSETS, noise_std=0.5 * DEG,
                      gyro_vibration_std=(4 * DEG, 4 * DEG, 0.0))
    t, g, _ = flight(spec)
    rates = g.reshape(t.size, 12)
    settle = int(2.0 * RATE)
    z_env, s_env, ev_env, _ = _monitoring(rates, t, 0.0)
    z_avg, s_avg, ev_avg, top = _monitoring(rates, t, 0.5)
    rms_env = float(np.sqrt(np.mean(z_env[settle:] ** 2)))
    rms_avg = float(np.sqrt(np.mean(z_avg[settle:] ** 2)))
    assert 0.85 <= rms_avg <= 1.15, rms_avg
    assert rms_env < 0.8, rms_env
    assert np.median(s_avg[settle:]) >= 1.3 * np.median(s_env[settle:])
    assert ev_avg == [] and ev_env == []
    assert top < 0.5, top


def test_compiled_monitor_leaves_the_averaged_variance_to_the_core():
    """
    motion_average_time is outside the kernel: every epoch, calibration included, in the core.

    And a stored calibration of it loads.
    """
    cfg = four_dots_config()
    mc = cfg.monitor_config(motion_average_time=0.5)
    assert 'motion_average_time' in not_covered(mc)
    fast, core = run_beside_the_core(cfg, mc)
    assert fast.sensitivity == core.sensitivity
    # a stored calibration carries one learned model (the group of the largest c_w) into
    # every group of a Monitor that loads it
    again = Monitor(cfg.geometry(), mc)
    again.load_calibration(core.calibration_state())
    assert again.motion_coefficients[0] == core.motion_coefficients[0] > 0


def test_the_parameter_reaches_the_gyros_monitor_only():
    """The node parameter sets the gyros' Monitor; the accelerometers' keep the envelope."""
    cfg = four_dots_config(motion_average_time=0.5, accel_names=[f'a{i}' for i in range(12)],
                           accel_topics=[f'/imu{i // 3}' for i in range(12)],
                           accel_fields=['x', 'y', 'z'] * 4,
                           accel_axes=np.tile(np.eye(3), (4, 1)).ravel().tolist(),
                           accel_positions=[0.0] * 36)
    assert cfg.motion_average_time == 0.5
    assert cfg.monitor_config().motion_average_time == 0.5
    acc = cfg.accel_monitor_config()
    assert acc is not None and acc.motion_average_time == 0.0
    assert four_dots_config().monitor_config().motion_average_time == 0.0


SHARED = Path(__file__).resolve().parents[1] / '..' / 'shared' / 'realdata' / 'ansfl_quad'
H1 = SHARED / 'Horizontal' / 'path_1' / 'IMU_1.csv'


@pytest.mark.skipif(not H1.is_file(), reason='../shared/realdata/ansfl_quad not present '
                    '(the flights are not committed)')
def test_shared_flight_bias_the_envelope_hides_is_found_with_the_average():
    """
    Horizontal 1 (development): the envelope's variance hides 10 deg/s on imu3_gx; averaged, not.

    The study's parameters (gyros, the node's defaults) with the per-sample test alone
    (block_time 0, given, as the node's default: the subject is the variance that test is
    scaled by; the opt-in low-frequency test finds this bias under the envelope too, 3.51 s in
    docs/results.md), the bias from 12 s, each run to 17 s.
    Without motion_average_time: not isolated within 5 s (the test's scaled parity there has an
    rms of 0.48 on that channel: its variance about 4x the parity's). With 0.5 s: imu_3 alone
    within 5 s (0.93 s measured), and the healthy flight whole isolates nothing (largest
    statistic 0.25 B measured).
    """
    bias = [f'imu3_gx:bias:12.0:{10 * DEG}']
    params = {**rf._extra('default', False), 'block_time': 0.0}
    avg = {**params, 'motion_average_time': 0.5}
    before = rf.fault_outcome(evaluate(H1, params, bias, fmt='ansfl_quad', end=17.0),
                              'imu3_gx', 12.0)
    after = rf.fault_outcome(evaluate(H1, avg, bias, fmt='ansfl_quad', end=17.0),
                             'imu3_gx', 12.0)
    assert before['delay'] is None
    assert after['delay'] is not None and after['delay'] <= 5.0 and after['others'] == []
    healthy = evaluate(H1, avg, [], fmt='ansfl_quad')
    assert healthy['isolations'] == [] and healthy['other_events'] == []
