"""
fdi_node over loopback DDS, listened to like a dashboard: the bias-fault bag.

One node process (console entry point) serves every test of this module (module-scoped fixture);
bags/bias_fault.mcap (60 s) is replayed into it at 2x the recorded rate. For the test run the
inputs are reliable (``input_qos: reliable``, player reliable depth 1000): faster than real time a
best-effort path could drop samples under load, and the test asserts that every sample arrived
(samples == 3000 per gyro), so a drop would be a test artefact, not a node fault. The tests read
what the module's fixtures kept, in any order: ``run`` the outputs of the bag and the diagnostics
right after it, ``stale`` the statuses once the inputs fell silent, ``reset`` the node after its
reset service (which needs ``stale`` first, since a reset changes what the node reports).
"""
from __future__ import annotations

from pathlib import Path
import threading

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from redundant_imu_fdi.bag.player import BagPlayer
from redundant_imu_fdi.bag.reader import read_truth
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.event_log import read_events
from redundant_imu_fdi.ros.conversions import stamp_to_sec
from redundant_imu_fdi_msgs.msg import FdiHealth, IsolationEvent
from ros_helpers import ensure_rclpy, ROOT, script, spin_until, start_process
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger
import yaml

BAG = ROOT / 'bags' / 'bias_fault.mcap'
ONSET = 1700000045.0  # bias on gyro_3 (index 2) from t = 45 s (default calibration: 0-30 s)
FIRST_STAMP = 1700000000.0
EPOCHS = 3000  # 60 s at 50 Hz
LAST_STAMP = FIRST_STAMP + (EPOCHS - 1) / 50.0
RATE = 2.0
#: s after the onset by which a 10 sigma bias is isolated under the node's defaults. The
#: bias moves the faulty sensor's normalised parity by 10 * sqrt(V_ii) sigma_p (~7 on the
#: dodecahedron; at most 10, V_ii <= 1): in the paper's unbounded SPRT each sample adds ~20
#: against B ~20-30, an alarm within a few samples. The defaults bound the step
#: (evidence_time: at most B / (evidence_time * sample_rate) per sample; under GROSS_Z = 20
#: sigma_p every sample is capped), so from a statistic at 0 the alarm takes evidence_time *
#: sample_rate samples, evidence_time less one sample after the onset (0.48 s at 50 Hz); 0.5 s
#: more leaves room for the compensation filter absorbing part of the step (samples under
#: the cap), and is still far below any false-alarm explanation (none in the 15 s of
#: monitoring before it).
DECISION_BOUND = FdiConfig.defaults().evidence_time + 0.5
#: Parameters of the test runs. Replaying six topics faster than recorded turns any
#: wall-clock skew between topics (a loaded 2-core machine running other tests) into
#: RATE x that skew of stamp time: sync_wait 1.0 s / sensor_timeout 3.0 s of stamp time
#: tolerate 0.5 s / 1.5 s of wall skew at rate 2 (the defaults, 0.1 s / 0.5 s, are for
#: live sensors; at rate 4 with 0.6 s / 2 s a CI run once timed out four gyros on the
#: nominal bag). Reliable inputs: see the module docstring. calibration_time keeps its
#: default (30 s, config/redundant_imu_fdi.yaml): the bags are made for it.
TEST_PARAMS = {
    'input_qos': 'reliable',
    'stale_timeout': 3.0,
    'sync_wait': 1.0,
    'sensor_timeout': 3.0,
}
NODE = '/redundant_imu_fdi'
EVENTS_QOS = QoSProfile(
    depth=1000,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
RELIABLE = QoSProfile(
    depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
)


def write_params(path: Path, **params) -> Path:
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': params}}))
    return path


class Dashboard:
    """What a dashboard keeps of the node's outputs."""

    def __init__(self, node, fdi: str | None = None):
        fdi = fdi or NODE
        self.node = node
        self.fused, self.health, self.events, self.diagnostics = [], [], [], []
        node.create_subscription(Imu, f'{fdi}/fused_imu', self.fused.append, RELIABLE)
        node.create_subscription(FdiHealth, f'{fdi}/health', self.health.append, RELIABLE)
        node.create_subscription(
            IsolationEvent, f'{fdi}/isolation_events', self.events.append, EVENTS_QOS
        )
        node.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append, 100)

    def last_status(self) -> dict[str, DiagnosticStatus]:
        return {s.name: s for s in self.diagnostics[-1].status} if self.diagnostics else {}


def play_into(
    node, bag: Path, rate: float, dashboard: Dashboard, until_stamp: float, timeout: float = 60.0
):
    """Play `bag` from a thread while spinning the dashboard until `until_stamp` is fused."""
    player = BagPlayer(
        bag,
        node=node,
        rate=rate,
        qos='reliable',
        depth=1000,
        topics=[f'/gyros/gyro_{i}' for i in range(1, 7)],
        wait_subscribers=1,
        wait_timeout=20.0,
        # the publisher sees the node before the node's reader matches it
        start_delay=1.0,
    )
    thread = threading.Thread(target=player.play, daemon=True)
    thread.start()
    done = spin_until(
        dashboard.node,
        lambda: bool(dashboard.health)
        and stamp_to_sec(dashboard.health[-1].header.stamp) >= until_stamp - 1e-3,
        timeout,
    )
    thread.join(5.0)
    player.close()
    return done


def _epochs(status: dict[str, DiagnosticStatus]) -> int:
    values = {kv.key: kv.value for kv in status['redundant_imu_fdi: gyro set'].values}
    return int(values.get('epochs', -1))


def _final(dash: Dashboard) -> dict[str, DiagnosticStatus] | None:
    """Return the statuses of the first array published after the bag's last epoch, or None."""
    for d in dash.diagnostics:
        status = {s.name: s for s in d.status}
        if 'redundant_imu_fdi: gyro set' in status and _epochs(status) >= EPOCHS:
            return status
    return None


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    """Return the node after the whole fault bag, with everything the dashboard received."""
    ensure_rclpy()
    import rclpy

    tmp = tmp_path_factory.mktemp('fdi_node')
    log = tmp / 'events.jsonl'
    params = write_params(tmp / 'test.yaml', event_log=str(log), **TEST_PARAMS)
    proc = start_process(
        [
            script('fdi_node'),
            '--ros-args',
            '--params-file',
            str(ROOT / 'config' / 'redundant_imu_fdi.yaml'),
            '--params-file',
            str(params),
        ],
        log_path=tmp / 'fdi_node.log',
    )
    node = rclpy.create_node('test_dashboard')
    dash = Dashboard(node)
    assert spin_until(
        node, lambda: node.count_publishers(f'{NODE}/health') >= 1, 30.0
    ), proc.output()
    ok = play_into(node, BAG, RATE, dash, LAST_STAMP)
    assert ok, f'node did not fuse the whole bag; node output:\n{proc.output()}'
    # the first array of the whole bag (within the 1 s period, long before anything goes stale)
    spin_until(node, lambda: _final(dash) is not None, 5.0)
    yield {'proc': proc, 'node': node, 'dash': dash, 'log': log, 'tmp': tmp,
           'final': _final(dash)}
    node.destroy_node()
    proc.stop()


def test_faulty_gyro_isolated_once_near_onset(run):
    events = run['dash'].events
    assert [(e.sensor_index, e.sensor_name, e.reason_text) for e in events] == [
        (2, 'gyro_3', 'sprt')
    ]
    ev = events[0]
    t = stamp_to_sec(ev.header.stamp)
    # the bounded SPRT step's cost, derived at DECISION_BOUND
    assert ONSET <= t <= ONSET + DECISION_BOUND, t - ONSET
    assert ev.llr >= ev.threshold > 0
    onset = stamp_to_sec(ev.onset)
    assert ONSET - 0.5 <= onset <= t  # CUSUM's last reset: at or just before the true onset
    assert ev.reason == IsolationEvent.REASON_SPRT
    assert 'gyro_3' not in ev.active_sensors and len(ev.active_sensors) == 5
    assert ev.capability == IsolationEvent.CAPABILITY_ISOLATION


def test_every_sample_arrived_and_no_reject(run):
    status = run['final']
    for i in range(1, 7):
        values = {kv.key: kv.value for kv in status[f'redundant_imu_fdi: gyro_{i}'].values}
        assert values['samples'] == str(EPOCHS), values
        assert values['rejected'] == '0', values


def test_diagnostics_levels_per_gyro(run):
    status = run['final']
    g3 = status['redundant_imu_fdi: gyro_3']
    assert g3.level == DiagnosticStatus.ERROR and 'sprt' in g3.message
    assert g3.hardware_id == '/gyros/gyro_3'
    for i in (1, 2, 4, 5, 6):
        assert status[f'redundant_imu_fdi: gyro_{i}'].level == DiagnosticStatus.OK, status[
            f'redundant_imu_fdi: gyro_{i}'
        ]
    values = {kv.key: kv.value for kv in status['redundant_imu_fdi: gyro set'].values}
    assert (
        values['mode'] == 'monitoring'
        and values['active'] == '5'
        and values['capability'] == 'isolation'
    )


def test_diagnostics_published_at_once_on_isolation(run):
    """
    The first array with gyro_3 in ERROR is the node's state at the isolating epoch itself.

    Every set of the bag is one epoch (3000, stamps 20 ms apart), so the event's stamp gives its
    epoch count. A periodic array (1 Hz against 100 epochs/s of stamp time at rate 2) would show
    that count only if its timer fell between the isolating epoch and the next, ~1 % of runs.
    """
    dash = run['dash']
    assert _epochs(run['final']) == EPOCHS
    first_error = next(d for d in dash.diagnostics if any(
        s.name.endswith('gyro_3') and s.level == DiagnosticStatus.ERROR for s in d.status))
    status = {s.name: s for s in first_error.status}
    event_epoch = round((stamp_to_sec(dash.events[0].header.stamp) - FIRST_STAMP) * 50.0) + 1
    assert _epochs(status) == event_epoch


def test_fused_rate_within_3_sigma_of_truth(run):
    truth = read_truth(BAG)
    by_stamp = {round(t, 3): w for t, w in zip(truth.t, truth.true_rate)}
    z = []
    for msg in run['dash'].fused:
        w = by_stamp.get(round(stamp_to_sec(msg.header.stamp), 3))
        if w is None:
            continue
        sd = np.sqrt(np.diag(np.reshape(msg.angular_velocity_covariance, (3, 3))))
        est = np.array([msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z])
        z.append((est - w) / sd)
    z = np.abs(np.array(z))
    assert len(z) >= 2990  # every epoch fused (a few may be lost by the test's own reception)
    # sigma from the published covariance: noise plus the Table 1 error budget
    # (core/error_budget.py), whose rate-space part no redundancy removes. Gaussian:
    # P(|z| > 3) = 0.27 % per axis. Allowed 1 %: the few samples between the fault onset
    # and its isolation carry gyro_3's bias into the fused rate; 1 % of 9000 axis-samples
    # = 90, against ~24 expected.
    assert np.mean(z > 3.0) <= 0.01, f'max |z| {z.max():.2f}, fraction {np.mean(z > 3):.4f}'


def test_health_stream(run):
    health = run['dash'].health
    modes = [h.mode for h in health]
    assert modes[0] == 'calibrating' and modes[-1] == 'monitoring'
    assert list(health[-1].active) == [True, True, False, True, True, True]
    assert list(health[-1].names) == [f'gyro_{i}' for i in range(1, 7)]


def test_event_log_holds_the_published_event(run):
    records = [r for r in read_events(run['log']) if r.get('type') == 'isolation']
    assert (
        len(records) == 1
        and records[0]['sensor_name'] == 'gyro_3'
        and records[0]['reason'] == 'sprt'
    )
    assert records[0]['stamp'] == pytest.approx(
        stamp_to_sec(run['dash'].events[0].header.stamp), abs=1e-6
    )


def test_late_joiner_gets_the_event(run):
    import rclpy

    late = rclpy.create_node('test_late_dashboard')
    got = []
    late.create_subscription(IsolationEvent, f'{NODE}/isolation_events', got.append, EVENTS_QOS)
    try:
        assert spin_until(late, lambda: bool(got), 10.0)
        assert [e.sensor_name for e in got] == ['gyro_3']
    finally:
        late.destroy_node()


@pytest.fixture(scope='module')
def stale(run):
    """Wait for the five silent gyros to go STALE: whether they did in time, the statuses then."""
    dash = run['dash']
    went = lambda: dash.diagnostics and all(  # noqa: E731
        dash.last_status()[f'redundant_imu_fdi: gyro_{i}'].level == DiagnosticStatus.STALE
        for i in (1, 2, 4, 5, 6)
    )
    ok = spin_until(run['node'], went, 8.0)  # stale_timeout 3 s + 1 s period + tick
    return {'ok': ok, 'status': dash.last_status()}


@pytest.fixture(scope='module')
def reset(run, stale):
    """Call the reset service (once ``stale`` is kept): its answer and the statuses after it."""
    node, dash = run['node'], run['dash']
    client = node.create_client(Trigger, f'{NODE}/reset')
    try:
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(Trigger.Request())
        assert spin_until(node, future.done, 10.0)
        # the reset's own array goes out before the answer; at most one older array can still be
        # in flight ahead of it (one writer keeps its order): two arrivals after the answer end
        # with the reset's array or a periodic one after it (no input since: the same state)
        n = len(dash.diagnostics)
        arrived = spin_until(node, lambda: len(dash.diagnostics) >= n + 2, 5.0)
        return {'response': future.result(), 'arrived': arrived, 'status': dash.last_status(),
                'records': read_events(run['log'])}
    finally:
        node.destroy_client(client)


def test_silent_gyros_go_stale_isolated_stays_error(stale):
    assert stale['ok'], stale['status']
    assert stale['status']['redundant_imu_fdi: gyro_3'].level == DiagnosticStatus.ERROR


def test_reset_readmits_all_and_calibrates(reset):
    assert reset['response'].success, reset['response'].message
    assert reset['arrived']
    status = reset['status']
    values = {kv.key: kv.value for kv in status['redundant_imu_fdi: gyro set'].values}
    assert values['mode'] == 'calibrating' and values['active'] == '6'
    assert status['redundant_imu_fdi: gyro_3'].level != DiagnosticStatus.ERROR
    assert reset['records'][-1]['type'] == 'reset'
