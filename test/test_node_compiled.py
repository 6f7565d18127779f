"""
The node's ``compiled`` parameter (the compiled Monitor on the per-sample path).

With ``compiled`` true (the default) the node's gyro Monitor is a FastMonitor and its common
epochs run compiled; with false it is the core's Monitor, the reference. The same bag through
both (the node built in this process, fed by calling its plain input callbacks with the bag's
messages in bag order, as test_node_vs_replay does) must give the same epochs: the same
isolation events (sensor, reason, stamp) and the same fused rates and statistics to 1e-12 of
each quantity's scale over the run (the tolerance of test_fast_equivalence: the kernel does the
core's arithmetic, so the two differ by rounding at most).

The bag (bag/synth.py): 24 s at 50 Hz, calibration 10 s, a 10-sigma bias on gyro_3 from 15 s
(an sprt isolation) and gyro_5 silent from 20 s (a timeout isolation: the core runs those
epochs, the kernel the others).
"""
from __future__ import annotations

import os
from pathlib import Path

from compiled_path import require_numba
import numpy as np
import pytest
from ros_helpers import ensure_rclpy, two_fault_bag

SEED = 2003
PARAMS = {'event_log': '', 'calibration_file': '', 'stale_timeout': 10.0, 'health_decimation': 50,
          'calibration_time': 10.0, 'threshold': 24.0, 'fast_io': False, 'autostart': False}
RTOL = 1e-12


@pytest.fixture(scope='module')
def bag(tmp_path_factory) -> Path:
    return two_fault_bag(tmp_path_factory.mktemp('compiled') / 'two_faults.mcap', SEED)


def _run_node(bag: Path, compiled: bool) -> tuple[list, object]:
    """Return the node's epoch results (what its output policy got) and its gyro Monitor."""
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter
    from rclpy.serialization import deserialize_message
    from rosbags.rosbag2 import Reader
    from sensor_msgs.msg import Imu

    from redundant_imu_fdi.ros.fdi_node import FdiNode

    ensure_rclpy()
    params = [Parameter(k, value=v) for k, v in {**PARAMS, 'compiled': compiled}.items()]
    name = f'fdi_compiled_{int(compiled)}_{os.getpid()}'
    node = FdiNode(parameter_overrides=params, cli_args=['--ros-args', '-r', f'__node:={name}'])
    results: list = []
    try:
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS, node.config_error
        node.session.on_results = results.extend  # every epoch, before it is published
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        topics = set(node.config.sensor_topics)
        subs = {s.topic_name: s for s in node.subscriptions if s.topic_name in topics}
        with Reader(bag) as reader:
            conns = [c for c in reader.connections if c.topic in topics]
            for conn, _, data in reader.messages(connections=conns):
                subs[conn.topic].callback(deserialize_message(bytes(data), Imu))
        assert node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS  # the flush
        return results, node._pipeline.monitor
    finally:
        node.destroy_node()


def _events(results) -> list[tuple]:
    return [(e.sensor_name, e.reason.value, round(e.stamp, 9)) for r in results for e in r.events]


def test_compiled_node_gives_the_core_nodes_epochs(bag):
    from redundant_imu_fdi.core.monitor import Monitor

    require_numba()
    from redundant_imu_fdi.fast.monitor import FastMonitor

    ref, core = _run_node(bag, compiled=False)
    got, quick = _run_node(bag, compiled=True)
    assert type(core) is Monitor and isinstance(quick, FastMonitor)
    # the bag's epochs after calibration mostly ran compiled: 24 s at 50 Hz, 10 s calibrating
    assert quick.fast_epochs > 500 and core.epochs == quick.epochs
    assert len(ref) == len(got) > 1000
    events = _events(ref)
    assert [(n, why) for n, why, _ in events] == [('gyro_3', 'sprt'), ('gyro_5', 'timeout')]
    assert _events(got) == events
    for field in ('fused_rate', 'llr', 'parity', 'modified_parity'):
        a = np.array([getattr(r, field) for r in ref], float)
        b = np.array([getattr(r, field) for r in got], float)
        assert np.array_equal(np.isnan(a), np.isnan(b)), field
        scale = max(float(np.nanmax(np.abs(a))), 1e-300)
        assert float(np.nanmax(np.abs(a - b), initial=0.0)) <= RTOL * scale, field
    assert [r.threshold for r in ref] == [r.threshold for r in got]
    assert all(np.array_equal(x.active, y.active) for x, y in zip(ref, got))


def test_node_at_rest_after_a_calibration_at_rest_runs_every_epoch_compiled(tmp_path):
    """
    A node that calibrates at rest and stays there: its monitoring epochs all run compiled.

    The calibration at rest leaves the misalignment unseen, so the KF goes on learning it
    (core/compensator.py ``learning``); it steps only on epochs whose rate shows it, and at rest
    none does, so the compiled Monitor keeps every epoch after the calibration's end. 24 s at
    50 Hz, calibration 10 s: about 700 monitoring epochs; the core runs the warm-up (2 s) and
    the end of calibration only. Without the rule every monitoring epoch ran in the core.
    """
    from redundant_imu_fdi.bag.synth import write_sim_bag
    from redundant_imu_fdi.core.geometry import Geometry
    from redundant_imu_fdi.sim import ConstantRate, DEG_PER_HOUR, simulate

    require_numba()
    res = simulate(Geometry.dodecahedron(), 24.0, sample_rate=50.0, trajectory=ConstantRate(),
                   noise_std=DEG_PER_HOUR, errors='table1', seed=SEED)
    results, quick = _run_node(write_sim_bag(tmp_path / 'rest.mcap', res), compiled=True)
    monitoring = sum(r.mode.value == 'monitoring' for r in results)
    assert monitoring >= 650
    assert quick.compensator.learning and quick.compensator.revision == 0
    assert quick.core_epochs <= 2 * 50 + 2, (quick.core_epochs, quick.fast_epochs)
    assert quick.fast_epochs >= monitoring
    assert _events(results) == []
