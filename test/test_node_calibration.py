"""
fdi_node with a stored calibration over loopback DDS.

Node A starts without a file (calibration_file in tmp), calibrates for 4 s on a 6 s
simulated bag whose noise is a third of the configured noise_std: the calibration is
stored, ~/calibration (latched) carries the estimates with the 2x warnings, each channel
WARNs with both values, every device has its status, and ~/calibrate starts a
calibration again. Node B is the restart with that file: monitoring from its first
sample. A corrupt or mismatching file is checked in-process (configure only): a WARN on
the set status and a fresh calibration, configure still succeeds.

Each process gets its own node name (a service client can match a stopped node's stale
server) and an explicit threshold (24, what the design gives for the default geometry:
B depends on the noise only through a1 / sigma_p), which spares each start the ~4 s
design. Bag played at 2x, reliable (see test_node.py).
"""
from __future__ import annotations

import os
import time

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from rclpy.parameter import Parameter
from redundant_imu_fdi import calibration_file as cf
from redundant_imu_fdi.bag.synth import write_sim_bag
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.ros.conversions import stamp_to_sec
from redundant_imu_fdi.ros.publishers import CALIBRATION_QOS
from redundant_imu_fdi.sim import simulate, SmoothRandom, table1_errors
from redundant_imu_fdi_msgs.msg import FdiCalibration
from ros_helpers import ensure_rclpy, script, spin_until, start_process
from std_srvs.srv import Trigger
from test_node import Dashboard, play_into, TEST_PARAMS, write_params

SIGMA = 4.8481e-6  # rad/s, the bag's white noise (1 deg/h)
FIRST_STAMP = 1_700_000_000.0  # the bag's first epoch
LAST_STAMP = FIRST_STAMP + 299 / 50.0
PARAMS = dict(TEST_PARAMS, calibration_time=4.0, noise_std=3 * SIGMA, threshold=24.0)
NAMES = [f'gyro_{i}' for i in range(1, 7)]


@pytest.fixture(scope='module')
def setup(tmp_path_factory):
    ensure_rclpy()
    import rclpy

    tmp = tmp_path_factory.mktemp('fdi_calibration')
    g = Geometry.dodecahedron()
    sim = simulate(
        g,
        6.0,
        trajectory=SmoothRandom(seed=8),
        errors=table1_errors(g, np.random.default_rng(8)),
        seed=8,
    )
    bag = write_sim_bag(tmp / 'moving.mcap', sim)
    cal = tmp / 'store' / 'calibration.yaml'
    params = write_params(
        tmp / 'p.yaml', calibration_file=str(cal), event_log=str(tmp / 'events.jsonl'), **PARAMS
    )
    node = rclpy.create_node('test_calibration_dashboard')
    yield {'tmp': tmp, 'bag': bag, 'cal': cal, 'params': params, 'node': node}
    node.destroy_node()


def _start(setup, name: str):
    proc = start_process(
        [
            script('fdi_node'),
            '--ros-args',
            '-r',
            f'__node:={name}',
            '--params-file',
            str(setup['params']),
        ],
        log_path=setup['tmp'] / f'{name}.log',
    )
    node = setup['node']
    dash = Dashboard(node, f'/{name}')
    cal = []
    node.create_subscription(FdiCalibration, f'/{name}/calibration', cal.append, CALIBRATION_QOS)
    assert spin_until(
        node, lambda: node.count_publishers(f'/{name}/health') >= 1, 30.0
    ), proc.output()
    # The bag plays once the node's writers know the dashboard's readers, not only this process
    # the node's writers (count_publishers): the node's /diagnostics (every second, active:
    # the set's status) reaching the dashboard says its participant has the dashboard's
    # subscriptions, announced in order, ~/health's before /diagnostics'. Else, on a loaded
    # machine, the first seconds of ~/health can go to no reader (volatile: lost).
    assert spin_until(
        node, lambda: f'{name}: gyro set' in dash.last_status(), 30.0
    ), proc.output()
    assert play_into(node, setup['bag'], 2.0, dash, LAST_STAMP), proc.output()
    assert spin_until(node, lambda: bool(cal), 5.0), proc.output()
    return proc, dash, cal


def _call(node, service: str) -> Trigger.Response:
    client = node.create_client(Trigger, service)
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(Trigger.Request())
    assert spin_until(node, future.done, 10.0)
    node.destroy_client(client)
    return future.result()


def test_first_start_stores_its_calibration_and_warns_of_the_noise(setup):
    name = f'fdi_cal_a_{os.getpid()}'
    node = setup['node']
    proc, dash, cal = _start(setup, name)
    try:
        # calibrating for the bag's first 4 s of stamps, then monitoring: by stamp, which the
        # node sets from the data, not by the order the messages happen to arrive in
        modes = [(stamp_to_sec(h.header.stamp) - FIRST_STAMP, h.mode) for h in dash.health]
        assert 'calibrating' in [m for _, m in modes], modes[:3]
        early = {m for t, m in modes if t < PARAMS['calibration_time'] - 0.05}
        late = {m for t, m in modes if t > PARAMS['calibration_time'] + 0.05}
        assert early == {'calibrating'} and late == {'monitoring'}, (early, late)
        msg = cal[-1]
        assert (
            msg.source == 'calibrated'
            and msg.file == str(setup['cal'])
            and list(msg.names) == NAMES
        )
        assert list(msg.noise_warning) == [True] * 6
        assert list(msg.noise_configured) == pytest.approx([3 * SIGMA] * 6)
        # estimates of the bag's sigma from the 100 quieter epochs of 200: within about
        # +-30 % (core/noise.py), so [0.4, 1.5] sigma, all below the 1.5 sigma a 2x warning needs
        assert all(0.4 * SIGMA < e < 1.5 * SIGMA for e in msg.noise_estimate), list(
            msg.noise_estimate
        )
        deadline = time.monotonic() + 5.0  # stored from a thread
        while not setup['cal'].exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        stored = cf.read(setup['cal'], 50.0)
        assert stored['names'] == NAMES and stored['digest'] == msg.digest
        assert stored['noise_estimate'] == pytest.approx(list(msg.noise_estimate))

        by = dash.last_status()
        for i, n in enumerate(NAMES):
            st = by[f'{name}: {n}']
            assert st.level == DiagnosticStatus.WARN, st
            assert (
                f'noise {msg.noise_estimate[i]:.3g} rad/s measured, {3 * SIGMA:.3g} rad/s '
                'configured'
                in st.message
            )
            dev = by[f'{name}: device /gyros/{n}']
            assert (
                dev.hardware_id == st.hardware_id == f'/gyros/{n}'
                and dev.level == DiagnosticStatus.WARN
            )
        # the file is written from a thread: the status says so from the next /diagnostics
        # on (1 Hz), which may come after the file appeared

        def set_values() -> dict[str, str]:
            return {kv.key: kv.value for kv in dash.last_status()[f'{name}: gyro set'].values}

        spin_until(node, lambda: set_values()['calibration'].startswith('stored '), 5.0)
        values = set_values()
        assert values['mode'] == 'monitoring' and values['calibration'].startswith(
            'stored '
        ), values

        res = _call(node, f'/{name}/calibrate')
        assert res.success and 'calibrating for 4 s with the 6 active gyros' in res.message
        # the service publishes /diagnostics before it answers; a periodic one published before
        # the call may still arrive after the answer, so wait for the new mode, not for the
        # next message
        assert spin_until(node, lambda: set_values()['mode'] == 'calibrating', 3.0), set_values()
        assert set_values()['active'] == '6', set_values()
    finally:
        proc.stop()


def test_a_restart_with_the_file_monitors_from_its_first_sample(setup):
    assert setup['cal'].exists(), "needs the previous test's file"
    name = f'fdi_cal_b_{os.getpid()}'
    proc, dash, cal = _start(setup, name)
    try:
        assert dash.health[0].mode == 'monitoring', [h.mode for h in dash.health[:3]]
        assert abs(dash.health[0].header.stamp.sec - 1_700_000_000) <= 1  # the bag's first epoch
        assert [m.source for m in cal] == ['loaded'] and cal[0].file == str(setup['cal'])
        assert not dash.events
        values = {kv.key: kv.value for kv in dash.last_status()[f'{name}: gyro set'].values}
        assert values['calibration'].startswith(f"loaded {setup['cal']}")
        # the visible INFO at configure: from where, of what date
        written = cf.read(setup['cal'])['written_at']
        line = f"stored calibration {setup['cal']} loaded (written {written})"
        assert any('[INFO]' in ln and line in ln for ln in proc.output().splitlines()), \
            proc.output()[-3000:]
    finally:
        proc.stop()


@pytest.mark.parametrize('content, kind', [('names: [gyro_1\n', 'corrupt'), (None, 'mismatch')])
def test_a_bad_file_is_a_warn_and_a_fresh_calibration(setup, tmp_path, content, kind):
    from redundant_imu_fdi.ros.fdi_node import FdiNode
    from rclpy.lifecycle import TransitionCallbackReturn

    path = tmp_path / 'calibration.yaml'
    if content is None:  # the stored file of the other tests, for other sensor names
        assert setup['cal'].exists(), "needs the first test's file"
        path.write_text(setup['cal'].read_text().replace('gyro_1', 'imu_left_x'))
    else:
        path.write_text(content)
    params = [Parameter(k, value=v) for k, v in PARAMS.items()]
    params += [Parameter('calibration_file', value=str(path)), Parameter('event_log', value=''),
               Parameter('autostart', value=False)]
    node = FdiNode(
        parameter_overrides=params,
        cli_args=['--ros-args', '-r', f'__node:=fdi_cal_c_{os.getpid()}'],
    )
    try:
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        state = node.gyro_set_state()
        assert state.mode == 'calibrating'
        assert (
            f'({kind}: ' in state.calibration_warning
            and 'calibrating afresh' in state.calibration_warning
        )
    finally:
        node.destroy_node()
