"""
One parameter reading for node and replay.

A parameter file means the same to ``replay --params`` (FdiConfig.from_yaml, param_yaml) as to
fdi_node (rcl's parser), and both refuse what they cannot take, with the name.

The node rows build FdiNode in this process on a context of their own (a DDS participant
on loopback, no traffic needed): its configure transition is the one the console script
runs at start.
"""
from __future__ import annotations

import math

import pytest

from redundant_imu_fdi import param_yaml
from redundant_imu_fdi.cli.main import main
from redundant_imu_fdi.config import ConfigError, FdiConfig
from ros_helpers import ROOT, script, start_process

BAG = ROOT / 'bags' / 'nominal.mcap'

#: Plain scalars where YAML 1.1 (PyYAML) and rcl disagree, or that are easy to get wrong.
SCALARS = [
    '1e-6',
    '1.0e9',
    '-2.5E+3',
    '.inf',
    '-.inf',
    '.nan',
    'inf',
    'NaN',
    'Infinity',
    '5.',
    '.5',
    '+5',
    '010',
    '0x1A',
    '0x1p3',
    '08',
    '1_000',
    '1:30',
    '2001-12-14',
    'y',
    'n',
    'Yes',
    'off',
    '~',
    'null',
    '1e400',
    '1e-310',
    '99999999999999999999',
    '-0',
    "'1e-6'",
    '!!str 5',
    '!!float 5',
]


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


@pytest.fixture
def ros_context():
    import rclpy

    contexts = []

    def make(args):
        ctx = rclpy.Context()
        rclpy.init(context=ctx, args=args)
        contexts.append(ctx)
        return ctx

    yield make
    for ctx in contexts:
        if ctx.ok():
            rclpy.shutdown(context=ctx)


def test_scalars_read_as_rcl_reads_them(tmp_path, ros_context) -> None:
    """
    Each scalar through rcl_yaml_param_parser itself against param_yaml.load.

    The node has automatically_declare_parameters_from_overrides.
    """
    from rclpy.node import Node

    text = '/**:\n  ros__parameters:\n' + ''.join(
        f'    p{i}: {v}\n' for i, v in enumerate(SCALARS)
    )
    f = tmp_path / 'scalars.yaml'
    f.write_text(text)
    ctx = ros_context(['--ros-args', '--params-file', str(f)])
    node = Node('scalars', context=ctx, automatically_declare_parameters_from_overrides=True)
    try:
        ours = param_yaml.load(text)['/**']['ros__parameters']
        for i, v in enumerate(SCALARS):
            theirs = node.get_parameter(f'p{i}').value
            assert _same(ours[f'p{i}'], theirs), (v, ours[f'p{i}'], theirs)
    finally:
        node.destroy_node()
    # the rows the issue names, spelled out
    assert ours['p0'] == 1e-6 and ours['p1'] == 1e9 and ours['p3'] == math.inf
    assert ours['p16'] == '1_000' and ours['p19'] is True


@pytest.mark.parametrize('text, error', [
    ('a: [1, 0.5]', 'mixed types'),
    ('a: [[1.0, 0.0], [0.0, 1.0]]', 'nested'),
    ('a:', 'no value'),
])
def test_what_rcl_refuses_is_refused(tmp_path, text, error) -> None:
    f = tmp_path / 'p.yaml'
    f.write_text('/**:\n  ros__parameters:\n    ' + text + '\n')
    with pytest.raises(ConfigError, match=error):
        FdiConfig.from_yaml(f)


TUNING = """/**:
  ros__parameters:
    noise_std: 1e-5
    false_alarm_mtbf: 1.0e9
    kf_tau: 1e9
    sample_rate: 2e2
    saturation_limit: 0x1p3
    persist_isolations: y
    body_frame_id: '1e-6'
    sensor_axes: [0.6071, 0.0, 0.7947, -0.3035, 0.5257, 0.7947, -0.3035, -0.5257, 0.7947,
                  -0.9822, 0.0, 0.1876, 0.4911, -0.8507, 0.1876, 0.4911, 0.8507, 0.1876]
"""


def test_node_and_replay_read_one_file_to_one_config(tmp_path, ros_context) -> None:
    from redundant_imu_fdi.ros.fdi_node import FdiNode

    f = tmp_path / 'tuning.yaml'
    f.write_text(TUNING)
    replay_cfg = FdiConfig.from_yaml(f)
    assert replay_cfg.noise_std == (1e-5,) * 6 and replay_cfg.false_alarm_mtbf == 1e9
    assert replay_cfg.saturation_limit == 8.0 and replay_cfg.persist_isolations is True
    assert replay_cfg.body_frame_id == '1e-6' and replay_cfg.sample_rate == 200.0
    node = FdiNode(
        context=ros_context(['--ros-args', '--params-file', str(f), '-p', 'autostart:=false'])
    )
    try:
        node_cfg = FdiConfig.from_mapping(node._parameter_mapping())
    finally:
        node.destroy_node()
    assert node_cfg == replay_cfg.replace(autostart=False)


@pytest.mark.parametrize('path', ['config/redundant_imu_fdi.yaml', 'bags/two_imus.yaml'])
def test_committed_parameter_files_mean_the_same_to_node_and_replay(ros_context, path) -> None:
    """
    The files users are pointed to.

    Rcl takes them (a bare ``y`` in a list of fields is a bool to rcl, and the mixed list made it
    refuse bags/two_imus.yaml) and the node and replay get one config from them.
    """
    from redundant_imu_fdi.ros.fdi_node import FdiNode

    f = ROOT / path
    node = FdiNode(context=ros_context(['--ros-args', '--params-file', str(f)]))
    try:
        assert node._unknown_overrides() == []
        node_cfg = FdiConfig.from_mapping(node._parameter_mapping())
    finally:
        node.destroy_node()
    assert node_cfg == FdiConfig.from_yaml(f)


def test_a_bare_y_gets_a_hint(tmp_path) -> None:
    f = tmp_path / 'p.yaml'
    f.write_text('/**:\n  ros__parameters:\n    sensor_fields: [x, y, z, x, y, z]\n')
    with pytest.raises(
        ConfigError,
        match=r'^sensor_fields: a list of mixed types \(bool, str\).*quote the strings',
    ):
        FdiConfig.from_yaml(f)
    f.write_text('/**:\n  ros__parameters:\n    sensor_fields: y\n')
    with pytest.raises(
        ConfigError, match='^sensor_fields: expected a string, got True .*quote it'
    ):
        FdiConfig.from_yaml(f)


BAD_FILES = [
    ('sampel_rate: 100.0', 'sampel_rate', 'did you mean sample_rate'),
    ('diagnostics_period: 1e-6', 'diagnostics_period', '[0.05, 60]'),
    (
        'sensor_topics: [/gyros/gyro 1, /b, /c, /d, /e, /f]',
        'sensor_topics',
        'not a valid topic name',
    ),
    ('sensor_topics: [/a//b, /b, /c, /d, /e, /f]', 'sensor_topics', "repeated '/'"),
]


@pytest.mark.parametrize(
    'line, name, reason', BAD_FILES, ids=[b[1] + str(i) for i, b in enumerate(BAD_FILES)]
)
def test_node_refuses_at_configure_naming_it(tmp_path, ros_context, line, name, reason) -> None:
    from lifecycle_msgs.msg import State
    from rclpy.lifecycle import TransitionCallbackReturn

    from redundant_imu_fdi.ros.fdi_node import FdiNode

    f = tmp_path / 'bad.yaml'
    f.write_text(f'/**:\n  ros__parameters:\n    {line}\n')
    node = FdiNode(context=ros_context(['--ros-args', '--params-file', str(f)]))
    try:
        assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
        assert node.config_error.parameter == name and reason in str(node.config_error)
        assert node._state_machine.current_state[0] == State.PRIMARY_STATE_UNCONFIGURED
    finally:
        node.destroy_node()


@pytest.mark.parametrize(
    'line, name, reason', BAD_FILES, ids=[b[1] + str(i) for i, b in enumerate(BAD_FILES)]
)
def test_replay_refuses_the_same_file_naming_it(tmp_path, capsys, line, name, reason) -> None:
    f = tmp_path / 'bad.yaml'
    f.write_text(f'/**:\n  ros__parameters:\n    {line}\n')
    assert (
        main(['replay', str(BAG), '--params', str(f), '--out', str(tmp_path / 'o'), '--no-plots'])
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f'{name}:' in err[0] and reason in err[0], err


def test_console_script_exits_1_on_a_typo(tmp_path) -> None:
    """The node as launched: configure fails at start, exit code 1, the name on stderr."""
    f = tmp_path / 'typo.yaml'
    f.write_text('/**:\n  ros__parameters:\n    sampel_rate: 100.0\n')
    proc = start_process(
        [script('fdi_node'), '--ros-args', '--params-file', str(f)], log_path=tmp_path / 'n.log'
    )
    assert proc.wait(60) == 1
    assert (
        'configure failed: sampel_rate: unknown parameter(s): sampel_rate (did you mean '
        'sample_rate?)'
        in proc.output()
    )
