"""
Accelerometers with lever arms, through the same Monitor as the gyros.

Synthetic sets: the MIMU4444 layout (8 IMUs, 1.3 cm lever arms, 62.5 Hz) or four rotated
IMUs at 50 Hz; gyro noise 0.2 deg/s, accelerometer noise 0.06 m/s^2 per sample (what the
real array shows at rest), only geometry, positions, rate and saturation configured.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from redundant_imu_fdi.config import ConfigError, FdiConfig
from redundant_imu_fdi.core.events import IsolationEvent
from redundant_imu_fdi.core.lever_arm import LeverArm, LeverEnvelope, specific_force
from redundant_imu_fdi.core.pipeline import FdiPipeline
from redundant_imu_fdi.fast.swap import use_fast
from redundant_imu_fdi.formats import mimu4444 as M
from redundant_imu_fdi.sim import ConstantRate, Fault, simulate, SmoothRandom
from redundant_imu_fdi.sim.specific_force import simulate_accel

GYRO_SIG = np.radians(0.2)
ACC_SIG = 0.06


def _rot(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _params(rotations, positions, rate, **extra) -> dict:
    """One Imu topic per IMU: gyros imuK_g{x,y,z} and accelerometers imuK_a{x,y,z}."""
    n = len(rotations)
    axes = np.vstack(rotations).ravel().tolist()
    names = [f'imu{k + 1}_g{a}' for k in range(n) for a in 'xyz']
    topics = [f'/imu_{k + 1}/data' for k in range(n) for _ in range(3)]
    return {
        'sensor_names': names,
        'sensor_topics': topics,
        'sensor_fields': ['x', 'y', 'z'] * n,
        'sensor_axes': axes,
        'sample_rate': rate,
        'accel_names': [s.replace('_g', '_a') for s in names],
        'accel_topics': topics,
        'accel_fields': ['x', 'y', 'z'] * n,
        'accel_axes': axes,
        'accel_positions': np.repeat(np.asarray(positions, float), 3, axis=0).ravel().tolist(),
        **extra,
    }


FOUR = [np.eye(3), _rot([1, 0, 0], 0.5), _rot([0, 1, 0], 0.5), _rot([0, 0, 1], 0.5)]
FOUR_POS = [[0.02, 0.01, 0.0], [-0.02, 0.01, 0.0], [0.02, -0.01, 0.005], [-0.02, -0.01, -0.005]]


# ------------------------------------------------------------------ parameters
def _base() -> dict:
    return _params(FOUR, FOUR_POS, 50.0)


def test_accelerometer_parameters_parsed_and_defaulted():
    cfg = FdiConfig.from_mapping(_base())
    assert (
        cfg.n_accel == 12
        and cfg.accel_types == ('imu',) * 12
        and cfg.accel_noise_std == (0.0,) * 12
    )
    assert cfg.accel_positions[3] == (-0.02, 0.01, 0.0)
    # on the gyros' topics: the same devices, named by topic in order of first appearance
    assert cfg.accel_devices() == cfg.devices()[0]
    p = dict(_base())
    del p['accel_topics']
    cfg = FdiConfig.from_mapping(p)  # missing topics default as the gyros' do: /accels/<name>
    assert cfg.accel_topics[0] == '/accels/imu1_ax'
    assert cfg.devices()[1][:4] == ('/imu_1/data', '/imu_2/data', '/imu_3/data', '/imu_4/data')
    assert len(cfg.devices()[1]) == 4 + 12 and cfg.accel_devices()[0] == 4
    # gyros only, the default: no accelerometer anywhere
    d = FdiConfig.defaults()
    assert (
        d.n_accel == 0
        and d.accel_monitor_config() is None
        and FdiPipeline(d).accel_monitor is None
    )
    # the parameters round-trip as ROS values (rows flat, double[3n])
    back = FdiConfig.from_mapping(cfg.to_ros_parameters())
    assert back == cfg


BAD = [
    ('accel_axes', {'accel_axes': [1.0, 0.0, 0.0] * 11}),  # 11 axes for 12
    ('accel_axes', {'accel_axes': [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.02] * 4}),  # not unit
    ('accel_axes', {'accel_axes': [1.0, 0.0, 0.0] * 12}),  # rank 1
    ('accel_axes', {'accel_axes': None}),  # missing
    ('accel_positions', {'accel_positions': [0.0, 0.0, 0.0] * 13}),
    ('accel_positions', {'accel_positions': None}),
    ('accel_positions', {'accel_positions': [float('nan')] * 36}),
    ('accel_names', {'accel_names': ['imu1_gx'] + [f'a{i}' for i in range(11)]}),  # a gyro's name
    ('accel_names', {'accel_names': ['a'] * 12}),
    ('accel_topics', {'accel_fields': ['x'] * 12}),  # (topic, field) twice
    ('accel_types', {'accel_types': ['vector3_stamped'] * 12}),  # the gyros' Imu topics
    ('accel_types', {'accel_types': ['float64']}),  # no linear_acceleration in a Float64
    ('accel_fields', {'accel_fields': ['w']}),
    ('accel_noise_std', {'accel_noise_std': [-0.1]}),
    ('accel_noise_std', {'accel_noise_std': [0.1] * 5}),
    ('accel_quantization', {'accel_quantization': [float('inf')]}),
    ('accel_saturation_limit', {'accel_saturation_limit': float('nan')}),
    ('accel_block_time', {'accel_block_time': 0.02}),  # one period at 50 Hz
    ('accel_block_time', {'accel_block_time': 0.5, 'sample_rate': 3.0, 'sensor_timeout': 1.0,
                          'time_jump_threshold': 1.0}),  # 0.5 s at 3 Hz: under two periods
]


@pytest.mark.parametrize('name,change', BAD, ids=[f'{n}-{i}' for i, (n, _) in enumerate(BAD)])
def test_bad_accelerometer_parameters_refused_naming_them(name, change):
    p = {**_base(), **change}
    p = {k: v for k, v in p.items() if v is not None}
    with pytest.raises(ConfigError) as info:
        FdiConfig.from_mapping(p)
    assert info.value.parameter == name, str(info.value)


def test_vector3_stamped_accelerometer_topics_of_their_own():
    p = _base()
    p['accel_topics'] = [f'/imu_{k // 3 + 1}/accel' for k in range(12)]
    p['accel_types'] = ['vector3_stamped']
    cfg = FdiConfig.from_mapping(p)
    assert cfg.accel_devices()[0] == 4  # their own devices after the gyros'
    # a device_names list then names 8 devices
    with pytest.raises(ConfigError, match='device_names'):
        FdiConfig.from_mapping({**p, 'device_names': ['a', 'b', 'c', 'd']})


# ------------------------------------------------------------------ lever arm
def test_specific_force_of_a_rigid_body_point_matches_its_kinematics():
    """
    Check f_k = f_0 + w_dot x r_k + w x (w x r_k) against the kinematics.

    The second derivative of a body point's world position (rotation about a fixed axis,
    angle theta0 + w0 t + alpha t^2/2, origin at rest): exact up to the finite difference's
    error (~1e-6 relative).
    """
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    w0, alpha, t, h = 12.0, 150.0, 0.37, 1e-4
    r = np.array([0.0095, -0.0095, 0.001])

    def world(tt):
        return _rot(axis, 0.2 + w0 * tt + 0.5 * alpha * tt * tt) @ r

    acc_world = (world(t + h) - 2 * world(t) + world(t - h)) / h**2
    body = _rot(axis, 0.2 + w0 * t + 0.5 * alpha * t * t).T @ acc_world
    w, wd = (w0 + alpha * t) * axis, alpha * axis
    f = specific_force(np.zeros(3), w, wd, r[None])[0]
    np.testing.assert_allclose(f, body, rtol=1e-5, atol=1e-6)


def _envelope_rates(t: np.ndarray, turn_from: float, seed: int = 3) -> np.ndarray:
    """Return a calm hover's fused rate (2 deg/s, 0.7 deg/s noise, a burst a second), turns."""
    rng = np.random.default_rng(seed)
    hover = SmoothRandom(std=np.radians(2.0), correlation_time=0.5, seed=seed).rate(t)
    w = hover + rng.normal(0.0, np.radians(0.7), (t.size, 3))
    for k in rng.integers(0, t.size - 3, int(t[-1] - t[0])):  # one gyro's 25 deg/s of 4
        w[k:k + 3, rng.integers(3)] += np.radians(25.0 / 4.0) * rng.choice((-1.0, 1.0))
    ramp = np.clip((t - turn_from) / 0.5, 0.0, 1.0)[:, None]
    return w + ramp * SmoothRandom(std=1.0, correlation_time=1.0, seed=seed + 1).rate(t)


def test_lever_envelope_holds_in_a_hover_like_its_calibration_and_not_in_a_turn():
    """
    LeverEnvelope: the hover calibration saw goes on within it; a turn of 1 rad/s leaves it.

    120 Hz, blocks of 60 epochs: 10 s of calibration in a calm hover (a smooth random 2 deg/s,
    white noise and a 3-sample burst a second, as a fused rate shows them), then 110 s more of
    the same hover: never beyond (the rms of the lever-arm regressor's deviation over 4 blocks
    against twice calibration's, upper-bounded); from 120 s turns of 1 rad/s rms faded in over
    0.5 s: beyond within a block (their centripetal and tangential terms are many times the
    hover's). A gap restarts the window (nothing before a block's worth of epochs after it).
    """
    rate = 120.0
    t = np.arange(int(130 * rate)) / rate
    w = _envelope_rates(t, turn_from=120.0)
    env = LeverEnvelope(60, 1.0 / rate, 2.5 / rate)
    cal = t < 10.0
    for k in np.flatnonzero(cal):
        env.calibration_epoch(float(t[k]), w[k])
    assert env.close_calibration() and env.limit > 0
    beyond = [float(t[k]) for k in np.flatnonzero(~cal) if env.exceeded(float(t[k]), w[k])]
    assert beyond and beyond[0] >= 120.0, beyond[:3]
    assert beyond[0] <= 120.5
    # a gap: no window across it, so nothing is judged for a block's worth of epochs
    env.reset()
    assert not any(env.exceeded(130.0 + k / rate, w[-1] * 50.0) for k in range(59))
    assert env.exceeded(130.0 + 59 / rate, w[-1] * 50.0)


def test_lever_arm_compensation_is_exact_on_a_synthetic_rigid_body():
    """
    Lever-arm compensation is exact on a synthetic rigid body.

    m_k = a_k . f_k with f_k from f_0, w, w_dot, r_k; w linear in time (constant w_dot: the
    backward difference is exact): m_k - c_k = a_k . f_0 to rounding (1e-9 m/s^2).
    """
    rng = np.random.default_rng(4)
    axes = np.vstack(FOUR)
    pos = np.repeat(np.asarray(FOUR_POS), 3, axis=0)
    lever = LeverArm(axes, pos, 50.0)
    w0, wd = rng.normal(0, 10, 3), rng.normal(0, 300, 3)
    zero = np.zeros((3, 3))
    assert lever.step(0.0, w0, zero) is None  # no w_dot yet: the epoch is held
    for k in range(1, 6):
        t = k / 50.0
        w = w0 + wd * t
        f0 = rng.normal(0, 20, 3)
        m = np.einsum('kj,kj->k', axes, specific_force(f0, w, wd, pos))
        c, var = lever.step(t, w, zero)
        np.testing.assert_allclose(m - c, axes @ f0, atol=1e-9)
        assert np.all(var >= 0)  # noise-free fused rate: only the change of w_dot (0 after k=2)
        if k > 2:
            np.testing.assert_allclose(var, 0.0, atol=1e-18)
    # the variance grows with the fused rate's noise: d c / d w_dot = r x a over dt
    _, var = lever.step(6 / 50.0, w0 + wd * 6 / 50.0, np.eye(3) * 1e-6)
    assert np.all(var > 0)
    assert lever.step(1.0, w0, zero) is None  # a gap: w_dot is not formed across it


# ------------------------------------------------------------------ the pipeline
def _mimu_params(lever: bool = True, **extra) -> dict:
    p = _params(
        list(M.ROTATIONS),
        M.POSITIONS if lever else np.zeros((8, 3)),
        62.5,
        saturation_limit=M.GYRO_SATURATION_LIMIT,
        accel_saturation_limit=M.ACCEL_SATURATION_LIMIT,
    )
    p.update(extra)
    return p


class _AfterRest:
    """A trajectory at rest until ``start``, then ``inner`` faded in over ``ramp`` s."""

    def __init__(self, inner, start: float, ramp: float = 2.0) -> None:
        self.inner, self.start, self.ramp = inner, start, ramp

    def rate(self, t):
        t = np.asarray(t, float)
        x = np.clip((t - self.start) / self.ramp, 0.0, 1.0)
        return self.inner.rate(t) * (x * x * (3.0 - 2.0 * x))[..., None]


def _run(cfg: FdiConfig, gyro, acc, until=None):
    """
    Every sample through FdiPipeline.push in stamp order.

    Gyros 0..m-1, accelerometers m..m+n-1; returns the pipeline and its gyro results (each with
    .accel). The Monitors are the node's (both compiled when ``cfg.compiled``, its default:
    equal to the core's per element, test_fast_equivalence.py). ``until``: a predicate of one
    result; the run stops (no flush) after the sample set that gave the first result it holds for.
    """
    pipe = FdiPipeline(cfg)
    assert not cfg.compiled or use_fast(pipe, 'test_accel')
    m, n = cfg.m, cfg.n_accel
    out = []
    for k in range(gyro.t.size):
        st = float(gyro.t[k])
        start = len(out)
        for i in range(m):
            out += pipe.push(i, st, float(gyro.measurements[k, i]))
        for i in range(n):
            out += pipe.push(m + i, st, float(acc.measurements[k, i]))
        if until is not None and any(until(r) for r in out[start:]):
            return pipe, out
    out += pipe.flush()
    return pipe, out


def _turning(faults=(), gyro_faults=(), duration=100.0, seed=3, rest=35.0):
    """
    Return the MIMU4444 layout at rest for ``rest`` s (calibration), then turning by hand.

    Smooth random rotation of std 8.5 rad/s per axis, peaks at 34 rad/s (under the gyros' +-2000
    deg/s), 15.7 m/s^2 of centripetal term at the IMUs; the origin accelerates by 3 m/s^2 rms.
    """
    axes = np.vstack(M.ROTATIONS)
    traj = _AfterRest(SmoothRandom(seed=seed, std=8.5, correlation_time=1.0), rest)
    g = simulate(axes, duration, 62.5, traj, noise_std=GYRO_SIG, errors=None, seed=seed, t0=1.0,
                 faults=gyro_faults)
    a = simulate_accel(axes, np.repeat(M.POSITIONS, 3, axis=0), duration, 62.5, traj,
                       acceleration=SmoothRandom(seed=seed + 1, std=3.0, correlation_time=1.0),
                       noise_std=ACC_SIG, errors=None, seed=seed, t0=1.0, faults=faults)
    return g, a


def test_channel_index_space_and_results_carry_the_accelerometers():
    """
    48 channels in one index space; gyro results as without the accelerometers.

    A 10 s calibration at rest, then 5 s of turns (the last 3 at full rate) as the default 30 s
    calibration before the same 5 s would give: what is checked is the layout of the results,
    the fused specific force in the turns and the gyros' independence, none of which needs the
    longer calibration (its noise estimate is then within ~6 % instead of ~3 %, inside the
    5 sigma bound below). 17 s instead of 40: the two per-sample runs cost 2.4 x less.
    """
    g, a = _turning(duration=17.0, rest=12.0)
    cfg = FdiConfig.from_mapping(_mimu_params(calibration_time=10.0))
    pipe, out = _run(cfg, g, a)
    assert pipe.received.shape == (48,) and np.all(pipe.received == g.t.size)
    assert pipe.rejected.shape == (48,)
    assert len(out) == g.t.size and all(r.accel is not None for r in out)
    last = out[-1]
    assert last.accel.llr.shape == (24,) and last.accel.fused_covariance.shape == (3, 3)
    assert pipe.accel_monitor.mode.value == 'monitoring'
    # the fused specific force at the origin, against the truth (5 sigma of its covariance)
    err = last.accel.fused_rate - a.specific_force[-1]
    assert np.all(np.abs(err) < 5 * np.sqrt(np.diag(last.accel.fused_covariance)) + 0.05)
    assert out[0].accel.processed is False  # no w_dot at the first epoch: held
    # the gyros' results do not depend on the accelerometers (no isolation here): those of
    # the gyros alone, which carry no accelerometer result, up to the rounding of the set
    # stamp (the mean of 48 member stamps instead of 24: 1e-15 s)
    gyro_only = FdiPipeline(FdiConfig.from_mapping({
        k: v for k, v in _mimu_params(calibration_time=10.0).items() if not k.startswith('accel_')
    }))
    r = []
    for k in range(g.t.size):
        for i in range(24):
            r += gyro_only.push(i, float(g.t[k]), float(g.measurements[k, i]))
    r += gyro_only.flush()
    assert len(r) == len(out) and all(x.accel is None for x in r)
    np.testing.assert_allclose([x.stamp for x in r], [y.stamp for y in out], rtol=0, atol=1e-12)
    assert [(x.mode, x.events) for x in r] == [(y.mode, y.events) for y in out]
    for name in ('fused_rate', 'fused_covariance', 'llr', 'modified_parity'):
        # every epoch's every element (stacked: one comparison, the same per-element bound)
        np.testing.assert_allclose(np.stack([getattr(x, name) for x in r]),
                                   np.stack([getattr(y, name) for y in out]),
                                   rtol=1e-9, atol=1e-12, err_msg=name)


def test_turning_body_quiet_with_lever_arm_compensation_and_not_without():
    """
    35 rad/s on 1.3 cm lever arms, 1 m/s^2 bias on imu5_ax 35 s into the turns.

    With the compensation: no false alarm, the bias isolated at once (with imu5's gyros, device
    scope). Without (positions configured as 0): the motion-aware per-sample test takes the lever
    arms for model error and loses the fault (sensitivity ~0.02); without it too, the same turns
    give alarms on every device (inconsistent events). The low-frequency test (opt-in,
    accel_block_time 0.5): the unmodelled 15.7 m/s^2 centripetal term is a low-frequency
    inconsistency its block noise of rest (the gyros' calibration at rest) does not cover;
    it holds no evidence from the calibration's end, measures its block noise again over the
    first 30 s of turns and runs quiet after them until the fault (with the noise of rest
    alone a healthy IMU was isolated in these turns, at 53.8 s).
    """
    fault = [Fault(12, 'bias', 70.0, size=1.0 / ACC_SIG)]
    g, a = _turning(faults=fault)
    pipe, out = _run(FdiConfig.from_mapping(_mimu_params()), g, a)
    acc_ev = [e for r in out for e in r.accel.events]
    assert [e.sensor_name for e in acc_ev] == ['imu5_ax', 'imu5_ay', 'imu5_az'], acc_ev
    assert all(e.kind == 'accel' and e.device == '/imu_5/data' for e in acc_ev)
    assert 70.0 <= acc_ev[0].stamp <= 72.0
    gyro_ev = [e for r in out for e in r.events]
    assert sorted(e.sensor_name for e in gyro_ev) == ['imu5_gx', 'imu5_gy', 'imu5_gz']
    assert {e.stamp for e in gyro_ev} == {acc_ev[0].stamp} and all(
        e.kind == 'gyro' for e in gyro_ev
    )
    peak_before = max(float(np.max(r.accel.llr) / r.accel.threshold) for r in out
                      if r.accel.mode.value == 'monitoring' and r.stamp < 70.0)
    assert peak_before < 0.8  # the healthy turns before the fault (measured 0.24)

    pipe0, out0 = _run(FdiConfig.from_mapping(_mimu_params(lever=False)), g, a)
    assert not [e for r in out0 for e in r.accel.events]  # the fault is lost
    assert pipe0.accel_monitor.sensitivity < 0.1
    pipe2, out2 = _run(FdiConfig.from_mapping(_mimu_params(lever=False, accel_block_time=0.5)),
                       g, a, until=lambda r: bool(r.accel.events) or r.stamp >= 70.0)
    assert out2[-1].stamp >= 70.0 and not [e for r in out2 for e in r.accel.events]
    acc2 = pipe2.accel_monitor  # the block test runs (after its window), below B_b
    assert acc2.block_statistic is not None
    assert float(acc2.block_statistic.max()) < acc2.block_threshold
    # the claim is the turns before the fault: the run stops at the fault's onset (what
    # follows, ~30 % of a run's CPU, is the fault lost as without the option)
    _, out1 = _run(FdiConfig.from_mapping(_mimu_params(lever=False, motion_model=False)), g, a,
                   until=lambda r: bool(r.accel.events))
    reasons = {str(e.reason) for r in out1 if r.stamp < 70.0 for e in r.accel.events}
    assert 'inconsistent' in reasons or 'sprt' in reasons


def _block_phases(cfg: FdiConfig, gyro, acc) -> tuple[list, FdiPipeline]:
    """
    Every sample through the pipeline, no accelerometer event allowed.

    Returns the accelerometers' block test's phase changes, rows (stamp, waiting, measuring,
    running, block noise), and the pipeline (compiled Monitors where ``cfg.compiled``).
    """
    pipe = FdiPipeline(cfg)
    assert not cfg.compiled or use_fast(pipe, 'test_accel')  # the node's Monitors
    m, n, mon = cfg.m, cfg.n_accel, pipe.accel_monitor
    rows, last = [], None
    for k in range(gyro.t.size):
        st, out = float(gyro.t[k]), []
        for i in range(m):
            out += pipe.push(i, st, float(gyro.measurements[k, i]))
        for i in range(n):
            out += pipe.push(m + i, st, float(acc.measurements[k, i]))
        assert not [e for r in out for e in r.accel.events], st
        now = (mon.block_waiting, mon.block_measuring, mon.block_statistic is not None)
        if now != last:
            rows.append((st, *now, mon.block_noise))
            last = now
    return rows, pipe


def test_accel_block_test_runs_after_the_gyros_rest_then_measures_its_noise_in_the_turns():
    """
    accel_block_time 0.5, positions 0: after the gyros' rest, run, measure in the turns, run.

    After the gyros' calibration at rest the block test runs on rest's block noise while the
    rotation stays as calibration's (core/lever_arm.py LeverEnvelope), and from the first turn
    holds no evidence, measures its block noise there, then runs quiet. The turning MIMU4444
    set (8.5 rad/s rms from 14 s, a 10 s calibration from 1 s): the body's rate is at rest in
    calibration, its specific force not (the origin accelerates by 3 m/s^2 rms throughout),
    so the rule is the gyros' (core/pipeline.py). The window starts within 0.2 s of the turns'
    start (the first window of a block's length beyond calibration's rotation), lasts the
    calibration's blocks (16 of 0.5 s), and raises the block noise above rest's (the
    centripetal term of the unconfigured 1.3 cm arms); the test then runs to the end with no
    event. The compiled Monitors hand over at the same epochs and end in the core's state.
    """
    g, a = _turning(duration=40.0, rest=14.0)
    params = _mimu_params(lever=False, accel_block_time=0.5, calibration_time=10.0)
    rows, pipe = _block_phases(FdiConfig.from_mapping(params), g, a)
    acc = pipe.accel_monitor
    assert pipe.monitor.calibrated_at_rest and not acc.calibrated_at_rest
    assert [r[1:4] for r in rows] == [(False, False, False), (False, False, True),
                                      (False, True, False), (False, False, True)], rows
    running0, window, running = rows[1][0], rows[2][0], rows[3][0]
    assert 11.0 <= running0 <= 11.1  # the calibration's end
    assert 14.0 < window <= 14.2  # the turns fade in from 14 s (measured: 14.10 s)
    # the calibration's blocks: its 8 s after the 2 s warm-up, 16 of round(0.5 x 62.5) = 31
    # epochs (7.94 s)
    assert abs(running - window - 16 * 31 / 62.5) < 0.02
    assert float(acc.block_statistic.max()) < acc.block_threshold
    rest = rows[1][4]
    assert np.all(acc.block_noise > 2.0 * rest) and np.array_equal(rows[2][4], rest)
    if FdiConfig.from_mapping(params).compiled:
        core_rows, core = _block_phases(FdiConfig.from_mapping({**params, 'compiled': False}),
                                        g, a)
        assert [r[:4] for r in core_rows] == [r[:4] for r in rows]
        assert acc.fast_epochs > 0 and acc.core_epochs > 0
        np.testing.assert_allclose(acc.block_statistic, core.accel_monitor.block_statistic,
                                   rtol=1e-9, atol=1e-9 * acc.block_threshold)


def _four(faults=(), gyro_faults=(), seed=6):
    """
    Return the four-IMU gyro and accelerometer runs (50 s, 50 Hz, turning), read-only.

    Kept per arguments for the module (the accelerometers' attitude integration is ~2 s of CPU
    a run, and seven tests share three runs); a test that changes one copies it first.
    """
    key = (tuple(faults), tuple(gyro_faults), seed)
    if key not in _FOUR:
        g, a = _four_run(*key)
        for r in (g, a):
            for v in vars(r).values():
                if isinstance(v, np.ndarray):
                    v.setflags(write=False)
        _FOUR[key] = g, a
    return _FOUR[key]


_FOUR: dict[tuple, tuple] = {}


def _four_run(faults, gyro_faults, seed):
    axes = np.vstack(FOUR)
    traj = SmoothRandom(seed=seed, std=np.radians(30.0))
    g = simulate(
        axes,
        50.0,
        50.0,
        traj,
        noise_std=GYRO_SIG,
        errors=None,
        seed=seed,
        t0=1.0,
        faults=gyro_faults,
    )
    a = simulate_accel(axes, np.repeat(FOUR_POS, 3, axis=0), 50.0, 50.0, traj, noise_std=ACC_SIG,
                       errors=None, seed=seed, t0=1.0, faults=faults)
    return g, a


@pytest.mark.parametrize('scope', ['device', 'channel'])
def test_accelerometer_fault_isolates_its_device_gyros_and_the_reverse(scope):
    cfg = FdiConfig.from_mapping(_params(FOUR, FOUR_POS, 50.0, isolation_scope=scope))
    # 10 sigma on imu3's y accelerometer from 40 s
    g, a = _four(faults=[Fault(7, 'bias', 40.0, size=10.0)])
    pipe, out = _run(cfg, g, a)
    acc = [e for r in out for e in r.accel.events]
    gyr = [e for r in out for e in r.events]
    if scope == 'channel':
        assert [e.sensor_name for e in acc] == ['imu3_ay'] and gyr == []
    else:
        assert [e.sensor_name for e in acc] == ['imu3_ay', 'imu3_ax', 'imu3_az']
        assert [e.sensor_name for e in gyr] == ['imu3_gx', 'imu3_gy', 'imu3_gz']
        assert {(e.stamp, e.onset_stamp, str(e.reason)) for e in gyr} == {
            (acc[0].stamp, acc[0].onset_stamp, 'sprt')
        }
        assert (
            not pipe.monitor.active[6:9].any()
            and pipe.monitor.active[[0, 1, 2, 3, 4, 5, 9, 10, 11]].all()
        )
    assert 40.0 <= acc[0].stamp <= 42.0
    # the reverse: a gyro fault takes imu2's accelerometers with it (device scope)
    g, a = _four(gyro_faults=[Fault(4, 'bias', 40.0, size=10.0)])
    pipe, out = _run(cfg, g, a)
    acc = [e for r in out for e in r.accel.events]
    gyr = [e for r in out for e in r.events]
    assert gyr[0].sensor_name == 'imu2_gy' and 40.0 <= gyr[0].stamp <= 42.0
    if scope == 'device':
        assert sorted(e.sensor_name for e in acc) == ['imu2_ax', 'imu2_ay', 'imu2_az']
        assert all(e.stamp == gyr[0].stamp and e.kind == 'accel' for e in acc)
        # the accelerometers go on with w from the three IMUs left
        assert out[-1].accel.processed and pipe.accel_monitor.mode.value == 'monitoring'
    else:
        assert acc == []


def test_isolation_event_kind_defaults_to_gyro():
    fields = {f.name: f.default for f in dataclasses.fields(IsolationEvent)}
    assert fields['kind'] == 'gyro'


def test_no_fused_gyro_rate_holds_the_accelerometers_without_counting_them_missing():
    """
    Every gyro saturated for 0.4 s in the middle of monitoring holds the accelerometers.

    20 samples, under max_consecutive_invalid: no fused rate, so the accelerometer epochs are
    held (not processed, statistics kept); their samples count as valid (nothing missing,
    invalid or timed out).
    """
    g, a = _four()
    gm = g.measurements.copy()
    gm[(g.t >= 40.0) & (g.t < 40.4)] = 50.0  # rad/s, over the limit
    g = dataclasses.replace(g, measurements=gm)
    cfg = FdiConfig.from_mapping(_params(FOUR, FOUR_POS, 50.0, saturation_limit=34.0))
    pipe, out = _run(cfg, g, a)
    assert len(out) == g.t.size  # one result per epoch, in order
    held = [out[k].accel for k in np.flatnonzero((g.t >= 40.0) & (g.t < 40.4))]
    assert held and not any(r.processed for r in held)
    assert all(r.active.all() for r in held) and not [e for r in out for e in r.accel.events]
    assert pipe.accel_monitor.missing.sum() == 0 and pipe.accel_monitor.invalid.sum() == 0
    assert out[-1].accel.processed


def test_stored_calibration_covers_both_and_gyro_only_files_still_load(tmp_path):
    from redundant_imu_fdi.calibration_file import CalibrationStore

    g, a = _four()
    cfg = FdiConfig.from_mapping(_base())
    pipe, _ = _run(cfg, g, a)
    state = pipe.calibration_state()
    assert state is not None and 'accel' in state and state['accel']['positions'][0] == FOUR_POS[0]
    # one file, written and read by the store the node and replay use
    store = CalibrationStore(str(tmp_path / 'cal.yaml'), cfg.sample_rate)
    store.save(store.snapshot(pipe, float(g.t[-1])))
    fresh = FdiPipeline(cfg)
    res = store.load_into(fresh)
    assert res.loaded, res.message
    assert (
        fresh.monitor.mode.value == 'monitoring' and fresh.accel_monitor.mode.value == 'monitoring'
    )
    fresh = FdiPipeline(cfg)
    fresh.load_calibration(state)
    assert (
        fresh.monitor.mode.value == 'monitoring' and fresh.accel_monitor.mode.value == 'monitoring'
    )
    np.testing.assert_allclose(fresh.accel_monitor.noise_std, pipe.accel_monitor.noise_std)
    gyro_only = {k: v for k, v in state.items() if k != 'accel'}
    with pytest.raises(ValueError, match='no accelerometers'):
        FdiPipeline(cfg).load_calibration(gyro_only)
    moved = {
        **state,
        'accel': {**state['accel'], 'positions': (np.array(FOUR_POS).repeat(3, 0) * 2).tolist()},
    }
    with pytest.raises(ValueError, match='positions'):
        FdiPipeline(cfg).load_calibration(moved)
    plain = FdiConfig.from_mapping(
        {k: v for k, v in _base().items() if not k.startswith('accel_')}
    )
    p2 = FdiPipeline(plain)
    p2.load_calibration(gyro_only)  # the old (gyros-only) form, as before
    assert p2.monitor.mode.value == 'monitoring'
    with pytest.raises(ValueError, match='holds accelerometers'):
        FdiPipeline(plain).load_calibration(state)


def test_at_rest_static_accelerometer_set_quiet_and_bias_isolated():
    """At rest (gravity only, 1 g along z): no alarm, and a 1 m/s^2 bias found."""
    axes = np.vstack(FOUR)
    a = simulate_accel(
        axes,
        np.repeat(FOUR_POS, 3, axis=0),
        60.0,
        50.0,
        ConstantRate(),
        noise_std=ACC_SIG,
        seed=2,
        t0=1.0,
        faults=[Fault(1, 'bias', 45.0, size=1.0 / ACC_SIG)],
    )
    np.testing.assert_allclose(a.specific_force[0], [0.0, 0.0, 9.80665])
    g = simulate(axes, 60.0, 50.0, ConstantRate(), noise_std=GYRO_SIG, errors=None, seed=2, t0=1.0)
    pipe, out = _run(FdiConfig.from_mapping(_base()), g, a)
    acc = [e for r in out for e in r.accel.events]
    assert acc and acc[0].sensor_name == 'imu1_ay' and 45.0 <= acc[0].stamp <= 47.0


# ------------------------------------------------------------------ simulator, Monte Carlo
def test_simulated_specific_force_follows_attitude_lever_arms_and_faults():
    """
    Constant 1 rad/s about x from rest with z up.

    Gravity in body axes turns by -w t (exact rotation, 4 substeps: 1e-9 relative); an IMU at r
    sees the centripetal term w x (w x r); a bias fault adds F sigma from its onset; the noise and
    errors streams do not depend on the faults (same seed, same draws).
    """
    axes = np.vstack(FOUR)
    pos = np.repeat(FOUR_POS, 3, axis=0)
    w = np.array([1.0, 0.0, 0.0])
    kw = {'trajectory': ConstantRate(w), 'noise_std': 0.0, 'seed': 5}
    a = simulate_accel(axes, pos, 3.0, 50.0, **kw)
    t = a.t
    expect = np.stack([np.zeros_like(t), -9.80665 * np.sin(t), -9.80665 * np.cos(t)], axis=1)
    np.testing.assert_allclose(a.gravity_body, expect, atol=1e-8)
    f = specific_force(-expect, np.broadcast_to(w, (t.size, 3)), np.zeros((t.size, 3)), pos)
    np.testing.assert_allclose(a.measurements, np.einsum('nkj,kj->nk', f, axes), atol=1e-8)
    b = simulate_accel(axes, pos, 3.0, 50.0, faults=[Fault(2, 'bias', 1.0, size=5.0)],
                       **{**kw, 'noise_std': 0.1})
    c = simulate_accel(axes, pos, 3.0, 50.0, **{**kw, 'noise_std': 0.1})
    d = b.measurements - c.measurements
    np.testing.assert_allclose(d[t >= 1.0, 2], 0.5, atol=1e-12)
    assert np.all(d[t < 1.0] == 0) and np.all(np.delete(d, 2, axis=1) == 0)


def test_accelerometer_monte_carlo_curves():
    """
    F/N curves on the accelerometers' geometries, small size.

    No isolation at F/N 0 (a false alarm within 200 runs x 15 s at a 3-year target is ~1e-5), ~all
    correct at F/N 10 (the Monte Carlo of the gyros gives 100 % there), delays above Lorden's
    bound.
    """
    from redundant_imu_fdi.mc import montecarlo as mc

    for name, m in (('three_imus', 9), ('mimu4444', 24)):
        pr = mc.accel_protocol(name, chunk=100)
        assert pr.geometry().m == m
        st = mc.run_study(['advanced'], [0.0, 10.0], runs=200, seed=2, protocol=pr)
        p0, p10 = st.point('advanced', 0.0), st.point('advanced', 10.0)
        assert p0.false_pct == 0.0 and p0.correct_pct == 0.0
        assert p10.correct_pct >= 98.0 and p10.false_pct <= 1.0
        assert p10.delay_mean_s >= p10.lorden_bound_s


def test_a_bad_clock_isolates_the_topics_gyros_and_accelerometers_together():
    """
    Isolate a topic's gyros and accelerometers together on a bad clock.

    imu2's topic (its gyros and accelerometers: one clock, one voter) is stamped 0.7 s
    ahead from 40 s: both Monitors isolate imu2 with reason clock at the same stamp, the
    rest goes on (the fused rate from the other three IMUs).
    """
    g, a = _four()
    # B given (about the designed value): no threshold design per reconfigured geometry
    cfg = FdiConfig.from_mapping({**_base(), 'threshold': 25.0})
    pipe = FdiPipeline(cfg)
    # the node's Monitors (compiled, as _run's): the clock check is the assembler's
    assert use_fast(pipe, 'test_accel')
    m, n = cfg.m, cfg.n_accel
    late = set(range(3, 6))
    out = []
    for k in range(g.t.size):
        st = float(g.t[k])
        for i in range(m + n):
            bad = (i % m if i >= m else i) in late and st >= 40.0
            v = g.measurements[k, i] if i < m else a.measurements[k, i - m]
            out += pipe.push(i, st + (0.7 if bad else 0.0), float(v))
    gyr = [e for r in out for e in r.events]
    acc = [e for r in out for e in r.accel.events]
    assert sorted(e.sensor_name for e in gyr) == ['imu2_gx', 'imu2_gy', 'imu2_gz']
    assert sorted(e.sensor_name for e in acc) == ['imu2_ax', 'imu2_ay', 'imu2_az']
    assert {str(e.reason) for e in gyr + acc} == {'clock'} and len(
        {e.stamp for e in gyr + acc}
    ) == 1
    assert out[-1].accel.processed and pipe.accel_monitor.mode.value == 'monitoring'


def test_accel_block_time_runs_the_low_frequency_test_on_the_accelerometers_only():
    """
    accel_block_time (opt-in) runs the block test in the accelerometers' Monitor only.

    The gyros' block_time (default 0.5 s) is independent of it both ways; pinned 0 here so
    the gyros' Monitor shows that it runs none of the accelerometers' test.

    Built as every face builds it (FdiSession over FdiConfig: the node, replay, realdata and
    the flight study): after calibration the accelerometers' block statistics run (compiled
    where the node's default compiles) on the healthy turning set, nothing isolated; the gyros'
    block_time stays theirs.
    """
    from redundant_imu_fdi.session import FdiSession

    assert FdiConfig.defaults().accel_block_time == 0.0  # the default: off
    assert FdiConfig.from_mapping(_base()).accel_monitor_config().block_time == 0.0
    gyros = FdiConfig.from_mapping(_params(FOUR, FOUR_POS, 50.0, block_time=0.5))
    assert gyros.accel_monitor_config().block_time == 0.0  # the gyros' block_time is theirs
    both = FdiConfig.from_mapping(_params(FOUR, FOUR_POS, 50.0, accel_block_time=0.5))
    assert both.monitor_config().block_time == 0.5  # the gyros' default, not accel_block_time's
    cfg = FdiConfig.from_mapping(_params(FOUR, FOUR_POS, 50.0, accel_block_time=0.5,
                                         block_time=0.0))
    assert cfg.monitor_config().block_time == 0.0
    session = FdiSession(cfg, None, event_log=False, calibration_file='', guard=False)
    acc = session.pipeline.accel_monitor
    assert acc.config.block_time == 0.5 and acc.config.kind == 'accel'
    g, a = _four()
    m = cfg.m
    samples = [(i, float(g.t[k]), float(g.measurements[k, i])) for k in range(g.t.size)
               for i in range(m)] + [(m + i, float(a.t[k]), float(a.measurements[k, i]))
                                     for k in range(a.t.size) for i in range(cfg.n_accel)]
    samples.sort(key=lambda s: (s[1], s[0]))
    session.feed(samples)
    assert acc.block_statistic is not None and np.isfinite(acc.block_threshold)
    assert float(acc.block_statistic.max()) < acc.block_threshold
    assert session.pipeline.monitor.block_statistic is None
    assert acc.active.all() and session.pipeline.monitor.active.all() and not acc.fault_detected
    if session.compiled:
        assert acc.fast_epochs > 0
