"""
What the node checks before and at start, without DDS.

- ros/lifecycle_guard.resolve: a request the current state offers resolves to its id (by
  label first, as rclpy reads a request), any other is refused with the state and the
  transition named;
- ros/param_files: the ``--params-file`` arguments, the one-line problems of a parameter
  file rcl would refuse (missing, not YAML, a bare y in a list of strings), which sections
  apply to a node by rcl's wildcard rule;
- the ``fdi_node`` executable: those problems end it with exit code 2 and one line on
  stderr naming the file, before rclpy.init (no 13-line traceback); a file rcl refuses for
  a reason of its own is one line too.
"""
from __future__ import annotations

import subprocess

import pytest
from redundant_imu_fdi.ros import param_files as pf
from redundant_imu_fdi.ros.lifecycle_guard import resolve
from ros_helpers import ros_env, script

#: rcl's available_transitions of the inactive state
INACTIVE = [(2, 'cleanup', 2, 'inactive', 11, 'cleaningup'),
            (3, 'activate', 2, 'inactive', 13, 'activating'),
            (6, 'shutdown', 2, 'inactive', 12, 'shuttingdown')]


def test_resolve_takes_what_the_state_offers_by_label_or_id():
    assert resolve(INACTIVE, 'inactive', 0, 'activate') == (3, '')
    assert resolve(INACTIVE, 'inactive', 6, '') == (6, '')
    # the label wins over the id, as in rclpy
    assert resolve(INACTIVE, 'inactive', 1, 'cleanup') == (2, '')


@pytest.mark.parametrize('tid, label, named', [
    (1, '', "'configure' (id 1)"),
    (0, 'configure', "'configure'"),
    (5, '', "'unconfigured_shutdown' (id 5)"),
    (99, '', 'id 99 (no such transition)'),
    (0, '', "'create' (id 0)"),
    (0, 'bogus', "'bogus'"),
])
def test_resolve_refuses_the_rest_naming_state_and_transition(tid, label, named):
    tid_out, why = resolve(INACTIVE, 'inactive', tid, label)
    assert tid_out is None
    assert f"transition {named} is not valid from state 'inactive'" in why, why
    assert 'cleanup (id 2), activate (id 3), shutdown (id 6)' in why and 'unchanged' in why
    assert resolve([], 'finalized', 3, '')[1].count('valid there: none') == 1


def test_params_files_and_cli_parameters_read_only_ros_arguments():
    argv = ['fdi_node', '--params-file', 'not_ros.yaml', '--ros-args', '--params-file', 'a.yaml',
            '-p', 'sample_rate:=200', '-r', '__node:=x', '--', '--params-file', 'app.yaml',
            '--ros-args', '--params-file', 'b.yaml']
    assert pf.params_files(argv) == ['a.yaml', 'b.yaml']
    assert pf.cli_parameters(argv) == ['sample_rate']


@pytest.mark.parametrize('section, fqn, expected', [
    ('/**', '/redundant_imu_fdi', True),
    ('/**', '/ns/deep/redundant_imu_fdi', True),
    ('redundant_imu_fdi', '/redundant_imu_fdi', True),
    ('/redundant_imu_fdi', '/redundant_imu_fdi', True),
    ('/*', '/redundant_imu_fdi', True),
    ('/*/redundant_imu_fdi', '/ns/redundant_imu_fdi', True),
    ('/**/redundant_imu_fdi', '/a/b/redundant_imu_fdi', True),
    ('/**/redundant_imu_fdi', '/redundant_imu_fdi', True),
    ('fdi_node', '/redundant_imu_fdi', False),
    ('/ns/redundant_imu_fdi', '/redundant_imu_fdi', False),
    ('redundant_imu', '/redundant_imu_fdi', False),
])
def test_sections_match_by_rcl_rule(section, fqn, expected):
    assert pf.matches(section, fqn) is expected


def test_applied_sections_per_file(tmp_path):
    mine = tmp_path / 'mine.yaml'
    mine.write_text('redundant_imu_fdi:\n  ros__parameters:\n    sample_rate: 100.0\n'
                    'ns:\n  other:\n    ros__parameters:\n      x: 1\n')
    other = tmp_path / 'other.yaml'
    other.write_text('fdi_node:\n  ros__parameters:\n    sample_rate: 100.0\n')
    assert pf.sections(str(mine)) == ['redundant_imu_fdi', 'ns/other']
    assert pf.applied_sections('/redundant_imu_fdi', [str(mine), str(other)]) == [
        (str(mine), ['redundant_imu_fdi']), (str(other), [])]


@pytest.mark.parametrize('text, problem', [
    (None, 'no such file'),
    ('this: is: not yaml: [\n', 'not YAML (mapping values are not allowed here at line 1'),
    ('- a\n- b\n', 'not a parameter file'),
    ('/**:\n  sample_rate: 100.0\n', '/**/sample_rate: a value outside ros__parameters (line 2'),
    ('/**:\n  ros__parameters:\n    sensor_fields: [x, y, z, x, y, z]\n',
     'sensor_fields: a list of strings with a bare y at line 3, which ROS reads as a bool: '
     "quote it ('y')"),
])
def test_check_file_names_the_problem_on_one_line(tmp_path, text, problem):
    path = tmp_path / 'p.yaml'
    if text is not None:
        path.write_text(text)
    with pytest.raises(pf.ParamFileError) as e:
        pf.check_file(str(path))
    msg = str(e.value)
    assert msg.startswith(f'parameter file {path}: ') and problem in msg, msg
    assert '\n' not in msg


def test_check_file_takes_valid_files(tmp_path):
    path = tmp_path / 'ok.yaml'
    path.write_text("/**:\n  ros__parameters:\n    sensor_fields: ['x', 'y', z]\n"
                    '    sensor_axes: [1.0, 0.0, 0.0]\n    autostart: false\n'
                    'ns:\n  node:\n    ros__parameters:\n      flags: [true, false]\n')
    pf.check_file(str(path))  # quoted y, a bool list, nested namespaces: all fine


def test_rcl_one_line_drops_source_locations():
    err = RuntimeError("failed to initialize rcl: Couldn't parse params file: '--params-file "
                       "m.yaml'. Error: Sequence should be of same type. Value type 'double' do "
                       'not belong at line_num 3, at /project/src/parse.c:391, at '
                       '/project/src/rcl/arguments.c:415')
    assert pf.rcl_one_line(err) == (
        "Couldn't parse params file: '--params-file m.yaml'. Error: Sequence should be of "
        "same type. Value type 'double' do not belong at line_num 3")


def _run_node(tmp_path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([script('fdi_node'), '--ros-args', *args], env=ros_env(),
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize('name, text, problem', [
    ('missing.yaml', None, 'no such file'),
    ('notyaml.yaml', 'this: is: not yaml: [\n', 'not YAML'),
    ('unquoted.yaml', '/**:\n  ros__parameters:\n    sensor_fields: [x, y, z, x, y, z]\n',
     "bare y at line 3, which ROS reads as a bool: quote it ('y')"),
    # rcl's own refusal (ints among doubles), shortened to one line
    ('mixed.yaml', '/**:\n  ros__parameters:\n    noise_std: [1, 2.5, 1, 1, 1, 1]\n',
     'Sequence should be of same type'),
])
def test_fdi_node_exits_2_with_one_line_for_a_bad_params_file(tmp_path, name, text, problem):
    path = tmp_path / name
    if text is not None:
        path.write_text(text)
    res = _run_node(tmp_path, '--params-file', str(path))
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    lines = [ln for ln in (res.stderr + res.stdout).splitlines() if ln.strip()]
    ours = [ln for ln in lines if ln.startswith('fdi_node: error: ')]
    assert len(ours) == 1 and problem in ours[0] and name in ours[0], lines
    assert 'Traceback' not in res.stderr, res.stderr
    if name != 'mixed.yaml':  # found before rcl: nothing but the one line
        assert lines == ours, lines
