"""
Test fdi_node's parameters (declared from the spec): typed, checked, then applied.

Declarations from the spec, validation in the on-set callback, effects in the post-set
callback. Live parameters apply at once; structural ones are refused while active and staged while
inactive, applied at the next configure: ``node.config`` always describes the running
pipeline. The node runs in this process on a context of its own (DDS on loopback, no
traffic needed): the transitions are called directly, as the console script does. A
destroyed node leaves nothing in DDS: its participant goes with it.
"""
from __future__ import annotations

import gc
import math
import os

import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter

from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.params_spec import LIVE, PARAMS, READ_ONLY
from ros_helpers import ROOT, spin_until

SUCCESS = TransitionCallbackReturn.SUCCESS
#: no files under ~/.ros from these nodes
QUIET = ['-p', "event_log:=''", '-p', "calibration_file:=''", '-p', 'autostart:=false']


@pytest.fixture
def make_node(tmp_path):
    import rclpy

    from redundant_imu_fdi.ros.fdi_node import FdiNode

    made = []

    def make(*args: str, file_text: str | None = None):
        argv = ['--ros-args', *QUIET, *args]
        if file_text is not None:
            f = tmp_path / f'p{len(made)}.yaml'
            f.write_text('/**:\n  ros__parameters:\n' + file_text)
            argv += ['--params-file', str(f)]
        ctx = rclpy.Context()
        rclpy.init(context=ctx, args=argv)
        node = FdiNode(context=ctx)
        made.append((node, ctx))
        return node

    yield make
    for node, ctx in made:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def _set(node, name: str, value) -> tuple[bool, str]:
    (r,) = node.set_parameters([Parameter(name, value=value)])
    return r.successful, r.reason


def test_declared_typed_with_ranges_from_the_spec(make_node):
    node = make_node()
    types = {'bool': ParameterType.PARAMETER_BOOL, 'int': ParameterType.PARAMETER_INTEGER,
             'double': ParameterType.PARAMETER_DOUBLE, 'string': ParameterType.PARAMETER_STRING,
             'double[]': ParameterType.PARAMETER_DOUBLE_ARRAY,
             'string[]': ParameterType.PARAMETER_STRING_ARRAY}
    for p in PARAMS:
        d = node.describe_parameter(p.name)
        assert d.type == types[p.type] and not d.dynamic_typing, p.name
        assert d.read_only == (p.change == READ_ONLY), p.name
        assert p.description in d.description and (not p.unit or f'[{p.unit}]' in d.description)
        lo, hi, _, _ = p.bounds
        if p.type == 'double' and p.range:
            (r,) = d.floating_point_range
            assert r.from_value == lo and (r.to_value == hi or math.isinf(hi)), p.name
        if p.type == 'int' and p.range:
            (r,) = d.integer_range
            assert r.from_value == lo, p.name
    assert node.get_parameter('device_names').value == []  # a typed empty string[]
    assert list(node.get_parameter('noise_std').value) == [0.0]  # 1|m: one for all


def test_live_parameter_applies_at_once_while_active(make_node):
    node = make_node()
    assert node.trigger_configure() == SUCCESS and node.trigger_activate() == SUCCESS
    assert _set(node, 'warn_fraction', 0.8) == (True, '')
    assert node.config.warn_fraction == 0.8
    assert _set(node, 'diagnostics_period', 2) == (True, '')  # an integer for a double
    assert node.config.diagnostics_period == 2.0
    assert node.get_parameter('diagnostics_period').type_ == Parameter.Type.DOUBLE


def test_structural_parameter_refused_while_active_with_the_reason(make_node):
    node = make_node()
    assert node.trigger_configure() == SUCCESS and node.trigger_activate() == SUCCESS
    ok, reason = _set(node, 'sample_rate', 100.0)
    assert not ok and reason.startswith('sample_rate: structural parameter')
    assert 'inactive' in reason
    assert node.get_parameter('sample_rate').value == 50.0 and node.config.sample_rate == 50.0


def test_structural_parameter_staged_while_inactive_applied_at_configure(make_node):
    node = make_node()
    assert node.trigger_configure() == SUCCESS  # inactive
    assert _set(node, 'sample_rate', 100.0) == (True, '')
    assert _set(node, 'noise_std', 1.0e-5) == (True, '')  # one value for a 1|m array
    assert _set(node, 'warn_fraction', 0.6) == (True, '')  # live: at once, inactive too
    running = node.config
    assert running.sample_rate == 50.0 and running.noise_std == (0.0,) * 6
    assert running.warn_fraction == 0.6
    assert node.trigger_activate() == SUCCESS  # activate runs what was configured
    assert node.config.sample_rate == 50.0 and node._pipeline.monitor.config.sample_rate == 50.0
    assert node.trigger_deactivate() == SUCCESS and node.trigger_cleanup() == SUCCESS
    assert node.trigger_configure() == SUCCESS
    assert node.config.sample_rate == 100.0 and node.config.noise_std == (1e-5,) * 6
    assert node.config.warn_fraction == 0.6
    assert node._pipeline.monitor.config.sample_rate == 100.0


@pytest.mark.parametrize('name, value, reason', [
    ('sample_rate', 'fast', "sample_rate: expected a double, got 'fast'"),
    ('sample_rate', 20000.0, 'sample_rate: must be in [1, 10000] Hz, got 2e+04'),
    ('warn_fraction', 1.0, 'warn_fraction: must be in (0, 1), got 1'),
    ('health_decimation', 0, 'health_decimation: must be >= 1, got 0'),
    ('method', 'kalman', "method: unknown value 'kalman'"),
    ('noise_std', [1e-5, -1e-5], 'noise_std: entry 1: must be >= 0 rad/s'),
    ('sensor_fields', True, 'sensor_fields: expected a string, got True'),
    ('sync_wait', 0.9, 'sync_wait: must be in [0, 0.5] s, got 0.9'),  # > sensor_timeout
    ('sensor_topics', ['/a b'] * 6, 'sensor_topics: '),  # not a ROS name
    ('autostart', False, 'Trying to set a read-only parameter: autostart'),
])
def test_bad_value_refused_naming_the_parameter(make_node, name, value, reason):
    node = make_node()
    assert node.trigger_configure() == SUCCESS
    before = node.get_parameter(name).value
    ok, why = _set(node, name, value)
    assert not ok and why.startswith(reason), why
    after = node.get_parameter(name).value
    assert list(after) == list(before) if hasattr(before, '__len__') else after == before


def test_an_invalid_set_can_be_fixed_one_parameter_at_a_time(make_node):
    """
    Fix a set that failed configure on two cross-field errors, one parameter at a time.

    Each fix alone is accepted (the set was invalid before it); configure then succeeds.
    """
    node = make_node(file_text='    sensor_timeout: 0.01\n    sync_wait: 0.005\n'
                               '    time_jump_threshold: 0.02\n')
    assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
    assert node.config_error.parameter == 'sensor_timeout'
    assert _set(node, 'sensor_timeout', 0.5) == (True, '')
    assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
    assert node.config_error.parameter == 'time_jump_threshold'
    assert _set(node, 'time_jump_threshold', 1.0) == (True, '')
    assert node.trigger_configure() == SUCCESS
    ok, why = _set(node, 'sync_wait', 0.9)  # valid set now: a change breaking it is refused
    assert not ok and why.startswith('sync_wait')


@pytest.mark.parametrize('line, name, reason', [
    ('sample_rate: fast', 'sample_rate', "expected a double, got 'fast'"),
    ('warn_fraction: 2.0', 'warn_fraction', 'must be in (0, 1), got 2'),
    ('noise_std: [1.0e-5, nan]', 'noise_std', 'entry 1: must be finite'),
])
def test_a_bad_override_fails_configure_naming_it(make_node, line, name, reason):
    """
    Fail configure on an override the spec refuses, naming it.

    rclpy would raise at construction; the node starts, and configure fails as for any
    other bad parameter (a typo must not pass silently).
    """
    node = make_node(file_text=f'    {line}\n')
    assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
    assert node.config_error.parameter == name and reason in node.config_error.reason


def test_the_default_block_time_at_2_hz_configures_with_the_test_off_and_a_warning(make_node):
    """
    At 2 Hz the default block_time (0.5 s) is under two periods: configure succeeds, warns.

    The warning names block_time and sample_rate; the Monitor runs without the test.
    """
    node = make_node('-p', 'sample_rate:=2.0', '-p', 'sensor_timeout:=2.0',
                     '-p', 'time_jump_threshold:=2.0')
    warned = []
    logger = node.get_logger()

    class Recording:
        def warning(self, text, *a, **k):
            warned.append(text)
            return logger.warning(text, *a, **k)

        def __getattr__(self, name):
            return getattr(logger, name)

    recording = Recording()
    node.get_logger = lambda: recording
    assert node.trigger_configure() == SUCCESS
    assert node.config.block_time == 0.5 and node._pipeline.monitor.config.block_time == 0.0
    assert [t for t in warned if t.startswith('block_time 0.5 s is under two periods at '
                                              'sample_rate 2 Hz')], warned


def test_integers_and_one_value_lists_in_a_file_are_taken(make_node):
    node = make_node(file_text='    sample_rate: 100\n    noise_std: 1.0e-5\n'
                               '    quantization: [0, 0, 0, 0]\n'
                               '    sensor_axes: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0,'
                               ' 0.57735, 0.57735, 0.57735]\n')
    assert node.trigger_configure() == SUCCESS, node.config_error
    cfg = node.config
    assert cfg.sample_rate == 100.0 and cfg.m == 4 and cfg.noise_std == (1e-5,) * 4
    assert cfg.quantization == (0.0,) * 4 and isinstance(cfg.quantization[0], float)
    assert cfg.sensor_topics == tuple(f'/gyros/gyro_{i}' for i in range(1, 5))  # as replay


def test_a_file_for_another_sensor_count_reads_as_replay_reads_it(make_node):
    """
    Read the MIMU4444 excerpt's file (24 gyros, one sensor_types value) as replay does.

    The node's 1|m defaults are one value, so they fit any m.
    """
    f = ROOT / 'bags' / 'mimu4444_exp1_excerpt.params.yaml'
    node = make_node('--params-file', str(f))
    assert node.trigger_configure() == SUCCESS
    assert node.config.m == 24
    replay = FdiConfig.from_yaml(f)
    assert node.config == replay.replace(event_log='', calibration_file='', autostart=False)


def test_live_parameters_are_the_specs():
    live = {p.name for p in PARAMS if p.change == LIVE}
    assert live == {'warn_fraction', 'health_decimation', 'diagnostics_period', 'stale_timeout',
                    'body_frame_id'}


def test_a_destroyed_node_leaves_the_dds_graph_at_once(ros_node):
    """
    destroy_node() takes the node's DDS participant with it, not the garbage collector later.

    The cyclic collector is off meanwhile, so only destroy_node() can end it. A participant left
    alive keeps its participant id: after enough of them a later process's node and the test's
    participants all sit past the ids unicast discovery announces to, and never match (the
    reliability tests' node, run after this file). Timeout 10 s: the participant's removal is
    announced at once over loopback; the lease (20 s) would only end a lost announcement.
    """
    import rclpy

    from redundant_imu_fdi.ros.fdi_node import FdiNode

    name = f'fdi_destroyed_{os.getpid()}'

    def seen() -> bool:
        return any(n == name for n, _ in ros_node.get_node_names_and_namespaces())

    was_enabled = gc.isenabled()
    gc.disable()
    try:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, args=['--ros-args', *QUIET, '-r', f'__node:={name}'])
        node = FdiNode(context=ctx)
        assert node.trigger_configure() == SUCCESS and node.trigger_activate() == SUCCESS
        assert spin_until(ros_node, seen, 10.0), 'node never seen'
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        assert spin_until(ros_node, lambda: not seen(), 10.0), 'still in the graph'
    finally:
        if was_enabled:
            gc.enable()
