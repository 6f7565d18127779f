"""
The replay's bulk paths give what the plain paths give.

patched-template serializers vs rclpy, the one-struct MCAP write vs rosbags' Writer.write, the
tee'd single pass vs two reads, and the Monitor's / assembler's common-epoch shortcuts vs the
general path.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from redundant_imu_fdi.bag.reader import read_samples
from redundant_imu_fdi.bag.typestore import message_writer, open_writer, typestore
from redundant_imu_fdi.cli.main import main
from redundant_imu_fdi.core.assembly import SampleSetAssembler
from redundant_imu_fdi.core.error_budget import ErrorBudget, sensor_error_variance
from redundant_imu_fdi.core.monitor import Mode
from redundant_imu_fdi.core.sequential import isolation_alarm
from redundant_imu_fdi.ros import conversions as conv
from redundant_imu_fdi.ros import fast_io
from redundant_imu_fdi_msgs.msg import FdiHealth
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import Imu

TOPICS = [f'/gyros/gyro_{i}' for i in range(1, 7)]


class _Result:
    """The EpochResult fields the serializers read."""


def _random_result(rng, m: int, k: int) -> _Result:
    r = _Result()
    r.stamp = [0.0, -1.0, float('nan'), 1.7e9 + rng.random(), 100 * rng.random()][k % 5]
    r.mode = list(Mode)[k % 4]
    r.threshold = 30 * rng.random()
    r.fused_rate = rng.normal(size=3) if k % 3 else np.full(3, np.nan)
    r.fused_covariance = rng.normal(size=(3, 3)) if k % 4 else np.full((3, 3), np.nan)
    for name in ('llr', 'parity', 'modified_parity', 'controlled_parity'):
        v = rng.normal(size=m)
        v[rng.random(m) < 0.2] = np.nan
        setattr(r, name, v)
    r.active = rng.random(m) < 0.5
    r.present = rng.random(m) < 0.5
    return r


def _same(a: bytes, b: bytes, cls) -> bool:
    # rclpy leaves CDR padding bytes uninitialised, so equal messages are compared decoded
    return len(a) == len(b) and _equal(deserialize_message(a, cls), deserialize_message(b, cls))


def _equal(x, y) -> bool:
    """
    Tell whether two decoded values are equal, field by field: what their reprs would tell.

    Floats equal with their signs, NaN equal to NaN (both print "nan"); a field walk, not the
    reprs themselves (numpy's array printing was 90 % of this module's CPU).
    """
    if hasattr(x, 'get_fields_and_field_types'):
        return type(x) is type(y) and all(
            _equal(getattr(x, f), getattr(y, f)) for f in x.get_fields_and_field_types())
    if isinstance(x, (str, bytes, bool, int)) or x is None:
        return type(x) is type(y) and x == y
    if isinstance(x, float):
        return type(y) is float and (x != x and y != y or (
            x == y and math.copysign(1.0, x) == math.copysign(1.0, y)))
    if isinstance(x, list) and x and hasattr(x[0], 'get_fields_and_field_types'):
        return isinstance(y, list) and len(x) == len(y) and all(map(_equal, x, y))
    a, b = np.asarray(x), np.asarray(y)
    if a.shape != b.shape or a.dtype.kind != b.dtype.kind:
        return False
    if a.dtype.kind != 'f':
        return bool(np.array_equal(a, b))
    nan = np.isnan(a)
    return bool(np.array_equal(nan, np.isnan(b)) and np.array_equal(a[~nan], b[~nan])
                and np.array_equal(np.signbit(a[~nan]), np.signbit(b[~nan])))


@pytest.mark.parametrize('frame', ['', 'b', 'base_link', 'abcdefg'])
@pytest.mark.parametrize('m', [0, 1, 4, 6, 7])
def test_serializers_give_rclpys_messages(frame, m):
    rng = np.random.default_rng(m)
    names = [f"g{'x' * i}" for i in range(m)]  # names of every length: every alignment
    fused, health = fast_io.FusedImuSerializer(frame), fast_io.HealthSerializer(
        names, 'advanced', frame
    )
    for k in range(40):
        r = _random_result(rng, m, k)
        assert _same(fused(r), serialize_message(conv.fused_imu_msg(r, frame)), Imu)
        assert _same(
            health(r), serialize_message(conv.health_msg(r, names, 'advanced', frame)), FdiHealth
        )


def _write_both(tmp_path, use_fast: bool):
    store = typestore()
    path = tmp_path / ('fast' if use_fast else 'plain') / 'out.mcap'  # the name is in the metadata
    rng = np.random.default_rng(3)
    with open_writer(path, 'mcap') as w:
        conns = [
            w.add_connection(f'/t{i}', 'std_msgs/msg/String', typestore=store) for i in range(3)
        ]
        write = message_writer(w) if use_fast else w.write
        for k in range(6000):  # > 1 MiB: chunks are closed on the way
            data = rng.bytes(int(rng.integers(0, 600)))
            write(conns[k % 3], int(1e9 + 1e7 * k + rng.integers(-5e6, 5e6)), data)
    return path


def test_message_writer_writes_what_writer_write_writes(tmp_path):
    plain, fast = _write_both(tmp_path, False), _write_both(tmp_path, True)
    assert fast.read_bytes() == plain.read_bytes()


def test_tee_sees_every_message_of_the_one_pass(tmp_path):
    bag = tmp_path / 'b.mcap'
    assert main(['simulate', str(bag), '--duration', '2', '--seed', '1']) == 0
    seen = []
    tee_samples = list(read_samples(bag, TOPICS, ['imu'], ['x'],
                                    tee=lambda c, t, d: seen.append((c.topic, t, bytes(d)))))
    assert tee_samples == list(read_samples(bag, TOPICS, ['imu'], ['x']))
    with Reader(bag) as r:
        assert seen == [(c.topic, t, bytes(d)) for c, t, d in r.messages()]


def test_error_budget_is_sensor_error_variance_to_the_bit():
    rng = np.random.default_rng(2)
    axes = rng.normal(size=(6, 3))
    budget = ErrorBudget(axes, 5e-4, 5e-6, 4.8e-6)
    for _ in range(200):
        w = rng.normal(size=3) * 10 ** rng.uniform(-6, 0)
        assert np.array_equal(budget(w), sensor_error_variance(axes, w, 5e-4, 5e-6, 4.8e-6))


def test_isolation_alarm_one_epoch_matches_the_batched_form():
    rng = np.random.default_rng(4)
    for _ in range(300):
        stat = rng.uniform(0, 30, size=6)
        stat[rng.random(6) < 0.1] = np.nan
        alarm, which = isolation_alarm(stat, 24.0, True)
        ab, wb = isolation_alarm(stat[None, :], 24.0, True)  # general path
        assert bool(alarm) == bool(ab[0]) and int(which) == int(wb[0])


def test_assembler_shortcut_matches_a_scan_per_sample():
    """Jittered, shuffled, missing and late samples: the early exit never changes a set."""
    rng = np.random.default_rng(5)
    fast = SampleSetAssembler(6, 50.0, wait=0.1)
    slow = SampleSetAssembler(6, 50.0, wait=0.1)
    got, ref = [], []
    for k in range(400):
        order = rng.permutation(6)
        for i in order:
            if rng.random() < 0.05:
                continue  # missing
            stamp = (
                1.0 + k * 0.02 + rng.uniform(-0.004, 0.004) - (0.05 if rng.random() < 0.02 else 0)
            )
            got += fast.push(int(i), stamp, float(rng.normal()))
            ref_sets = slow.push(int(i), stamp, 0.0)
            slow._emit(ref_sets, force=False)  # the full scan after every sample
            ref += ref_sets
    got += fast.flush()
    ref += slow.flush()
    assert [s.stamp for s in got] == [s.stamp for s in ref]
    assert [np.isnan(s.rates).tolist() for s in got] == [np.isnan(s.rates).tolist() for s in ref]


def test_full_replay_runs_the_compiled_monitor_and_gives_the_cores_results(tmp_path):
    """
    `compiled` true (default): the full replay's gyro Monitor is a FastMonitor, as the node's.

    compiled false: the core's Monitor, the reference. On the committed bias-fault bag the two
    give the same isolation and the same statistics to 1e-12 of their scale over the run (the
    kernel does the core's arithmetic: rounding at most; test_fast_equivalence's tolerance).
    """
    from pathlib import Path

    from redundant_imu_fdi import fast
    from redundant_imu_fdi.cli.replay import run_replay
    from redundant_imu_fdi.config import FdiConfig
    from redundant_imu_fdi.core.monitor import Monitor

    if not fast.available():
        pytest.skip(f'numba: {fast.reason()}')
    from redundant_imu_fdi.fast.monitor import FastMonitor

    bag = Path(__file__).resolve().parents[1] / 'bags' / 'bias_fault.mcap'
    cfg = FdiConfig.defaults().replace(event_log='', calibration_file='')
    ref = run_replay(bag, cfg.replace(compiled=False), tmp_path / 'core', plots=False,
                     keep_series=True)
    got = run_replay(bag, cfg, tmp_path / 'compiled', plots=False, keep_series=True)
    assert type(ref.pipeline.monitor) is Monitor
    quick = got.pipeline.monitor
    assert isinstance(quick, FastMonitor) and quick.fast_epochs > 1000
    assert [(e['sensor'], e['reason']) for e in ref.summary['isolations']] == [('gyro_3', 'sprt')]
    for e, f in zip(ref.summary['isolations'], got.summary['isolations'], strict=True):
        e, f = dict(e), dict(f)
        assert abs(e.pop('llr') - f.pop('llr')) <= 1e-12 * abs(f.get('threshold', 1.0)), (e, f)
        assert e == f
    a, b = ref.series.llr[:ref.series.n], got.series.llr[:got.series.n]
    assert a.shape == b.shape
    assert float(np.max(np.abs(a - b))) <= 1e-12 * float(np.max(np.abs(a)))


@pytest.mark.parametrize('layout', ['file', 'directory'])
@pytest.mark.parametrize('path', ['summary-only compiled', 'summary-only reference', 'full'])
def test_a_replay_opens_its_bag_once(tmp_path, monkeypatch, layout, path):
    """
    One replay, one open of the bag: its plan, connections, samples and blocks from one reader.

    rosbags' Reader.open is counted: a .mcap file and the rosbag2 directory `ros2 bag record`
    writes (metadata.yaml beside the .mcap), on the compiled summary-only path (the MCAP block
    reader), the reference one and the full replay (the raw copy and topics_not_read too).
    """
    from redundant_imu_fdi import fast
    from redundant_imu_fdi.bag.synth import write_sim_bag
    from redundant_imu_fdi.cli.replay import run_replay
    from redundant_imu_fdi.config import FdiConfig
    from redundant_imu_fdi.sim import simulate, SmoothRandom

    compiled = path != 'summary-only reference'
    if compiled and path.startswith('summary') and not fast.available():
        pytest.fail(f'numba: {fast.reason()}')  # the compiled path is the one under test
    cfg = FdiConfig.defaults().replace(event_log='', calibration_file='', compiled=compiled)
    sim = simulate(cfg.geometry(), 2.0, cfg.sample_rate, SmoothRandom(seed=5), seed=5)
    rec = write_sim_bag(tmp_path / 'recorded', sim)
    bag = rec if layout == 'directory' else rec / f'{rec.name}.mcap'
    assert bag.exists() and (layout == 'file') == bag.is_file()
    opens = []
    real = Reader.open

    def counted(self):
        opens.append(str(self.path))
        return real(self)

    monkeypatch.setattr(Reader, 'open', counted)
    run = run_replay(bag, cfg, tmp_path / 'out', plots=False,
                     summary_only=path.startswith('summary'))
    assert run.summary['epochs'] == len(sim.t)  # the bag was read to its end
    assert len(opens) == 1, opens
