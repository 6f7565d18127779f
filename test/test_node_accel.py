"""
fdi_node with accelerometers over loopback DDS.

A synthetic bag of four IMUs (gyros and accelerometers on one Imu topic each) with a bias on one
accelerometer.

The bag is made here (bag/synth.py) from the simulator's rates and specific force
(sim/specific_force.py): four rotated IMUs at 50 Hz on 1-2 cm lever arms, turning
(SmoothRandom, 30 deg/s) and accelerating (2 m/s^2), gyro noise 0.2 deg/s, accelerometer
noise 0.06 m/s^2, a bias of 10 sigma (0.6 m/s^2) on imu3_ay (accelerometer 7) from
t = 20 s. The node calibrates 10 s, learning both noises. It is replayed at 2x (reliable,
the TEST_PARAMS of test_node.py). One node process serves the module's tests.
"""
from __future__ import annotations

import json
import threading

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from redundant_imu_fdi.bag.player import BagPlayer
from redundant_imu_fdi.bag.synth import DEFAULT_STAMP0, write_sim_bag
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.event_log import read_events
from redundant_imu_fdi.ros.conversions import stamp_to_sec
from redundant_imu_fdi.sim import Fault, simulate, SmoothRandom
from redundant_imu_fdi.sim.specific_force import simulate_accel
from redundant_imu_fdi_msgs.msg import FdiCalibration, FdiHealth, IsolationEvent
from ros_helpers import ensure_rclpy, script, spin_until, start_process
from test_node import Dashboard, DECISION_BOUND, EVENTS_QOS, NODE, RELIABLE, TEST_PARAMS

RATE = 50.0
DURATION = 30.0
T0 = 1.0  # sim time of the first sample (stamp DEFAULT_STAMP0 + 1 s)
ONSET = DEFAULT_STAMP0 + 20.0
LAST_STAMP = DEFAULT_STAMP0 + T0 + (DURATION * RATE - 1) / RATE
GYRO_SIG = np.radians(0.2)
ACC_SIG = 0.06
PREFIX = 'redundant_imu_fdi'


def _rot(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


ROTATIONS = [np.eye(3), _rot([1, 0, 0], 0.5), _rot([0, 1, 0], 0.5), _rot([0, 0, 1], 0.5)]
POSITIONS = [[0.02, 0.01, 0.0], [-0.02, 0.01, 0.0], [0.02, -0.01, 0.005], [-0.02, -0.01, -0.005]]
TOPICS = [f'/imu_{k + 1}/data' for k in range(4) for _ in range(3)]
GYROS = [f'imu{k + 1}_g{a}' for k in range(4) for a in 'xyz']
ACCELS = [g.replace('_g', '_a') for g in GYROS]
AXES = np.vstack(ROTATIONS)


def parameters(**extra) -> dict:
    return {
        'sensor_names': GYROS,
        'sensor_topics': TOPICS,
        'sensor_types': ['imu'],
        'noise_std': [0.0],
        'quantization': [0.0],
        'sensor_fields': ['x', 'y', 'z'] * 4,
        'sensor_axes': AXES.ravel().tolist(),
        'sample_rate': RATE,
        'calibration_time': 10.0,
        'accel_names': ACCELS,
        'accel_topics': TOPICS,
        'accel_fields': ['x', 'y', 'z'] * 4,
        'accel_axes': AXES.ravel().tolist(),
        'accel_positions': np.repeat(POSITIONS, 3, axis=0).ravel().tolist(),
        **TEST_PARAMS,
        **extra,
    }


def write_params(path, **params):
    """Write a ROS parameter file; JSON is YAML whose strings are quoted (bare y: bool to rcl)."""
    path.write_text(json.dumps({'/**': {'ros__parameters': params}}, indent=1))
    return path


def make_bag(path):
    traj = SmoothRandom(seed=6, std=np.radians(30.0))
    g = simulate(AXES, DURATION, RATE, traj, noise_std=GYRO_SIG, errors=None, seed=6, t0=T0)
    a = simulate_accel(
        AXES,
        np.repeat(POSITIONS, 3, axis=0),
        DURATION,
        RATE,
        traj,
        noise_std=ACC_SIG,
        acceleration=SmoothRandom(seed=7, std=2.0, correlation_time=1.0),
        errors=None,
        seed=6,
        t0=T0,
        faults=[Fault(7, 'bias', ONSET - DEFAULT_STAMP0, size=10.0)],
    )
    write_sim_bag(
        path,
        g,
        names=GYROS,
        topics=TOPICS,
        fields=['x', 'y', 'z'] * 4,
        accel=a,
        accel_names=ACCELS,
        accel_topics=TOPICS,
        accel_fields=['x', 'y', 'z'] * 4,
        overwrite=True,
    )
    return a


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    """Run the node over the whole bag; return it with everything the dashboard received."""
    ensure_rclpy()
    import rclpy

    tmp = tmp_path_factory.mktemp('fdi_node_accel')
    bag = tmp / 'accel_fault.mcap'
    accel = make_bag(bag)
    log = tmp / 'events.jsonl'
    params = write_params(
        tmp / 'accel.json', **parameters(event_log=str(log), calibration_file='')
    )
    proc = start_process([script('fdi_node'), '--ros-args', '--params-file', str(params)],
                         log_path=tmp / 'fdi_node.log')
    node = rclpy.create_node('test_accel_dashboard')
    dash = Dashboard(node)
    dash.accel_health, dash.accel_calibration, dash.calibration = [], [], []
    node.create_subscription(FdiHealth, f'{NODE}/accel_health', dash.accel_health.append, RELIABLE)
    node.create_subscription(
        FdiCalibration, f'{NODE}/accel_calibration', dash.accel_calibration.append, EVENTS_QOS
    )
    node.create_subscription(
        FdiCalibration, f'{NODE}/calibration', dash.calibration.append, EVENTS_QOS
    )
    assert spin_until(
        node, lambda: node.count_publishers(f'{NODE}/health') >= 1, 30.0
    ), proc.output()
    player = BagPlayer(
        bag,
        node=node,
        rate=2.0,
        qos='reliable',
        depth=1000,
        topics=sorted(set(TOPICS)),
        wait_subscribers=1,
        wait_timeout=20.0,
        start_delay=1.0,
    )
    thread = threading.Thread(target=player.play, daemon=True)
    thread.start()
    done = spin_until(node, lambda: all(h and stamp_to_sec(h[-1].header.stamp) >= LAST_STAMP - 1e-3
                                        for h in (dash.health, dash.accel_health)), 60.0)
    thread.join(5.0)
    player.close()
    assert done, f'node did not fuse the whole bag; node output:\n{proc.output()}'
    spin_until(node, lambda: _after_the_bag(dash) is not None, 5.0)  # within the 1 s period
    yield {
        'proc': proc,
        'node': node,
        'dash': dash,
        # the statuses right after the bag: later arrays, past stale_timeout (3 s), show the
        # silent channels STALE
        'final': _after_the_bag(dash),
        'log': log,
        'tmp': tmp,
        'accel': accel,
        'params': params,
    }
    node.destroy_node()
    proc.stop()


def _after_the_bag(dash) -> dict[str, DiagnosticStatus] | None:
    """
    Return the statuses of the first array published after the bag's last epoch, or None.

    Not the last array received: on a loaded machine this process can reach the bag's end late,
    behind arrays the node published after stale_timeout of silence (seen: 'no message for 7.8
    s', STALE).
    """
    for d in dash.diagnostics:
        status = {s.name: s for s in d.status}
        if f'{PREFIX}: gyro set' in status:
            values = {kv.key: kv.value for kv in status[f'{PREFIX}: gyro set'].values}
            if int(values.get('epochs', -1)) >= int(DURATION * RATE):
                return status
    return None


def test_accelerometer_isolated_by_name_with_kind_and_its_device_gyros_follow(run):
    events = run['dash'].events
    got = [(e.sensor_kind, e.sensor_index, e.sensor_name, e.reason_text, e.device) for e in events]
    # the accelerometers' events name accel_names (index into them), then the gyros of
    # imu_3 follow under isolation_scope device (same epoch, same reason)
    accel = [g for g in got if g[0] == 'accel']
    gyro = [g for g in got if g[0] == 'gyro']
    assert accel[0] == ('accel', 7, 'imu3_ay', 'sprt', '/imu_3/data'), got
    assert sorted(a[2] for a in accel) == ['imu3_ax', 'imu3_ay', 'imu3_az']
    assert [a[1] for a in accel] == [ACCELS.index(a[2]) for a in accel]
    assert sorted(g[2] for g in gyro) == ['imu3_gx', 'imu3_gy', 'imu3_gz'] and len(got) == 6
    assert [g[1] for g in gyro] == [GYROS.index(g[2]) for g in gyro]
    first = next(e for e in events if e.sensor_name == 'imu3_ay')
    t = stamp_to_sec(first.header.stamp)
    # 10 sigma: the bounded SPRT step's cost, as for the gyros' test (test_node.DECISION_BOUND)
    assert ONSET <= t <= ONSET + DECISION_BOUND, t - ONSET
    assert first.llr >= first.threshold > 0 and first.reason == IsolationEvent.REASON_SPRT
    assert {stamp_to_sec(e.header.stamp) for e in events} == {t}
    # active_sensors: the accelerometers left after the event (its own kind's set)
    assert 'imu3_ay' not in first.active_sensors and set(first.active_sensors) <= set(ACCELS)


def test_fused_specific_force_close_to_the_truth(run):
    """~/fused_imu linear_acceleration against the simulator's f_0 at the same stamp."""
    truth = run['accel']
    by_stamp = {round(DEFAULT_STAMP0 + t, 3): f for t, f in zip(truth.t, truth.specific_force)}
    z, n_calibrating = [], 0
    for msg in run['dash'].fused:
        f = by_stamp.get(round(stamp_to_sec(msg.header.stamp), 3))
        cov = np.reshape(msg.linear_acceleration_covariance, (3, 3))
        if f is None:
            continue
        if cov[0, 0] == -1.0:  # not provided: the accelerometers held (first epoch)
            n_calibrating += 1
            continue
        est = np.array(
            [msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z]
        )
        z.append((est - f) / np.sqrt(np.diag(cov)))
    z = np.abs(np.array(z))
    assert n_calibrating <= 2 and len(z) >= 1490  # every epoch fused but the first
    # sigma from the published covariance (noise + the accelerometers' error budget).
    # Gaussian: P(|z| > 3) = 0.27 % per axis; seen here 0.1 % (the samples between the
    # onset and the isolation carry the bias). Allowed 1 % as for the rate (test_node):
    # 45 of 4500 axis-samples. A fused value that skipped the lever-arm compensation, or
    # kept the faulty channel, would be off by its 0.2 m/s^2 share: z ~ 5 for the rest.
    assert np.mean(z > 3.0) <= 0.01, f'max |z| {z.max():.2f}, fraction {np.mean(z > 3):.4f}'


def test_diagnostics_show_the_accelerometer_channel_error(run):
    status = run['final']
    ay = status[f'{PREFIX}: imu3_ay']
    assert (
        ay.level == DiagnosticStatus.ERROR
        and ay.message == 'isolated (sprt)'
        and ay.hardware_id == '/imu_3/data'
    )
    values = {kv.key: kv.value for kv in ay.values}
    assert values['active'] == 'false' and values['samples'] == str(int(DURATION * RATE))
    for name in ACCELS[:6] + ACCELS[9:]:
        assert status[f'{PREFIX}: {name}'].level == DiagnosticStatus.OK, status[
            f'{PREFIX}: {name}'
        ]
    # the device: its gyros and accelerometers
    dev = status[f'{PREFIX}: device /imu_3/data']
    values = {kv.key: kv.value for kv in dev.values}
    assert dev.level == DiagnosticStatus.ERROR and values['isolated'] == '6'
    assert values['channels'] == ', '.join(GYROS[6:9] + ACCELS[6:9])
    assert status[f'{PREFIX}: device /imu_1/data'].level == DiagnosticStatus.OK
    acc_set = status[f'{PREFIX}: accel set']
    values = {kv.key: kv.value for kv in acc_set.values}
    assert (
        acc_set.level == DiagnosticStatus.WARN
        and values['active'] == '9'
        and values['mode'] == 'monitoring'
    )
    values = {kv.key: kv.value for kv in status[f'{PREFIX}: gyro set'].values}
    assert values['active'] == '9'


def test_accel_health_carries_the_accelerometer_statistics_with_the_gyros_stamps(run):
    dash = run['dash']
    h = dash.accel_health[-1]
    assert list(h.names) == ACCELS and h.mode == 'monitoring' and h.threshold > 0
    assert list(h.active) == [not (6 <= j < 9) for j in range(12)]
    assert len(h.llr) == 12 and all(h.present)
    assert list(dash.health[-1].active) == [not (6 <= j < 9) for j in range(12)]
    assert dash.accel_health[0].mode == 'calibrating'
    # one per ~/health, at the same stamps (every epoch at health_decimation 1)
    stamps = [stamp_to_sec(x.header.stamp) for x in dash.accel_health]
    assert stamps == [stamp_to_sec(x.header.stamp) for x in dash.health]
    # imu3_ay's statistic: under B in the monitoring before the onset (0.17 B seen), over
    # it in the epoch that isolated it
    at = next(x for x in dash.accel_health if not x.active[7])
    before = [
        x
        for x in dash.accel_health
        if x.mode == 'monitoring' and stamp_to_sec(x.header.stamp) < ONSET
    ]
    assert before and max(max(x.llr) / x.threshold for x in before) < 0.5
    assert stamp_to_sec(at.header.stamp) >= ONSET and at.llr[7] >= at.threshold


def test_accel_calibration_published_with_the_gyros(run):
    dash = run['dash']
    assert len(dash.calibration) == len(dash.accel_calibration) == 1
    cal = dash.accel_calibration[0]
    assert cal.header.stamp == dash.calibration[0].header.stamp and cal.source == 'calibrated'
    assert list(cal.names) == ACCELS and list(cal.noise_configured) == [0.0] * 12
    # learned in calibration, m/s^2 (0.06 simulated, up to 20 % high in turns: 0.067-0.070 seen)
    assert all(0.05 <= v <= 0.08 for v in cal.noise_estimate) and cal.threshold > 0


def test_event_log_holds_the_accelerometer_events_and_persists_them(run, tmp_path):
    records = [r for r in read_events(run['log']) if r.get('type') == 'isolation']
    assert sorted((r['kind'], r['sensor_name']) for r in records) == sorted(
        [('accel', a) for a in ACCELS[6:9]] + [('gyro', g) for g in GYROS[6:9]])
    # restarted with persist_isolations: the logged accelerometers (and gyros) stay isolated
    import rclpy
    from rclpy.lifecycle import TransitionCallbackReturn

    from redundant_imu_fdi.ros.fdi_node import FdiNode

    params = write_params(tmp_path / 'persist.json', **parameters(
        event_log=str(run['log']), persist_isolations=True, calibration_file='', autostart=False))
    ctx = rclpy.Context()
    rclpy.init(
        context=ctx,
        args=['--ros-args', '--params-file', str(params), '-r', '__node:=fdi_accel_check'],
    )
    node = FdiNode(context=ctx)
    try:
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS, node.config_error
        pipe = node._pipeline
        assert list(pipe.accel_monitor.active) == [not (6 <= j < 9) for j in range(12)]
        assert list(pipe.monitor.active) == [not (6 <= j < 9) for j in range(12)]
        held = sorted((e.kind, e.sensor_name, str(e.reason)) for e in node._policy.held_events)
        assert held == sorted([('accel', a, 'persisted') for a in ACCELS[6:9]]
                              + [('gyro', g, 'persisted') for g in GYROS[6:9]])
        # the reasons by channel (gyros, then accelerometers), for the diagnostics
        reasons = node._policy.isolation_reason
        assert len(reasons) == 24 and reasons[6:9] == reasons[18:21] == ['persisted'] * 3
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def test_bad_accelerometer_parameters_refused_at_configure_naming_them(tmp_path):
    """
    The node's configure refuses what FdiConfig refuses, with the parameter named.

    Axes or positions of the wrong count, a non-unit axis, and an accelerometer on a topic without
    linear_acceleration (a gyro's Vector3Stamped or Float64 topic).
    """
    import rclpy
    from rclpy.lifecycle import TransitionCallbackReturn

    from redundant_imu_fdi.ros.fdi_node import FdiNode

    unit_off = AXES.copy()
    unit_off[4] *= 1.01
    cases = [
        ('accel_axes', {'accel_axes': AXES.ravel().tolist()[:-3]}),
        ('accel_positions', {'accel_positions': [0.0] * 33}),
        ('accel_axes', {'accel_axes': unit_off.ravel().tolist()}),
        ('accel_types', {'sensor_types': ['vector3_stamped']}),  # an Imu accelerometer on it
        (
            'accel_topics',
            {'sensor_types': ['vector3_stamped'], 'accel_types': ['vector3_stamped']},
        ),
        (
            'accel_types',
            {
                'sensor_types': ['float64'],
                'sensor_topics': [f'/g{i}' for i in range(12)],
                'accel_topics': [f'/g{i}' for i in range(12)],
            },
        ),
        ('accel_types', {'accel_types': ['float64']}),
        ('accel_topics', {'accel_topics': TOPICS[:11] + ['bad topic']}),
    ]
    for name, change in cases:
        params = write_params(
            tmp_path / 'bad.json', **{**parameters(calibration_file='', autostart=False), **change}
        )
        ctx = rclpy.Context()
        rclpy.init(
            context=ctx,
            args=['--ros-args', '--params-file', str(params), '-r', '__node:=fdi_accel_check'],
        )
        node = FdiNode(context=ctx)
        try:
            assert node.trigger_configure() == TransitionCallbackReturn.FAILURE, change
            assert node.config_error.parameter == name, (change, str(node.config_error))
        finally:
            node.destroy_node()
            rclpy.shutdown(context=ctx)
    # and the good set configures, with the accelerometers on the gyros' subscriptions
    assert FdiConfig.from_mapping(parameters()).n_accel == 12
