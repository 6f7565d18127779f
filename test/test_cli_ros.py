"""
`redundant-imu-fdi lifecycle` and `param` against a running fdi_node, over loopback DDS.

Some commands run as their own process (the console script, this test run's domain), as a
user types them where ros2cli is not installed; the others through cli.main.main in this
process (the same code, its own rclpy context; a process start costs seconds). One node
process, ``autostart: false``, serves the module; before each test that uses it, it is brought
back to its start (unconfigured, sample_rate 50.0) through its own lifecycle and parameter
services, so either test runs alone or after the other:

- ``lifecycle get`` prints the state, ``set configure`` moves it and says so, a second
  ``set configure`` is refused (exit 1, one line naming the state and the transitions it
  has) and the node lives on, ``list`` prints the current state's transitions;
- ``param get`` prints a value as YAML, ``set`` sets one (read as YAML: ``100`` for a
  double), ``set`` of a value the node refuses exits 1 with the node's reason, ``list``
  names the node's parameters;
- no such parameter, no such node: exit 2 and one line.
"""
from __future__ import annotations

import contextlib
import io
import os
import subprocess

import pytest
from ros_helpers import ros_env, script, start_process
import yaml

NAME = f'fdi_cli_{os.getpid()}'


def cli_process(*args: str, timeout: float = 10.0) -> subprocess.CompletedProcess:
    """Run the console script as its own process."""
    return subprocess.run([script('redundant-imu-fdi'), *args, '--timeout', f'{timeout:g}'],
                          env=ros_env(), capture_output=True, text=True, timeout=120)


def cli_in_process(*args: str, timeout: float = 10.0) -> subprocess.CompletedProcess:
    """Run ``redundant-imu-fdi ARGS`` through cli.main.main here: exit code, stdout, stderr."""
    from redundant_imu_fdi.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([*args, '--timeout', f'{timeout:g}'])
    return subprocess.CompletedProcess(list(args), rc, out.getvalue(), err.getvalue())


@pytest.fixture
def cli():
    """Run ``redundant-imu-fdi ARGS`` in this process: (exit code, stdout, stderr)."""
    return cli_in_process


def one_line(res: subprocess.CompletedProcess) -> str:
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr
    return lines[0]


@pytest.fixture(scope='module')
def node_process(tmp_path_factory):
    """Start the module's node; return it once its lifecycle service answers."""
    tmp = tmp_path_factory.mktemp('fdi_cli')
    params = tmp / 'p.yaml'
    params.write_text(yaml.safe_dump({'/**': {'ros__parameters': {
        'autostart': False, 'event_log': '', 'calibration_file': ''}}}))
    proc = start_process([script('fdi_node'), '--ros-args', '-r', f'__node:={NAME}',
                          '--params-file', str(params)], log_path=tmp / 'fdi_node.log')
    try:
        res = cli_in_process('lifecycle', 'get', NAME, timeout=60.0)  # waits for it to come up
        assert res.returncode == 0, (res.stderr, proc.output()[-3000:])
        assert res.stdout.strip() == 'unconfigured [1]'
        yield proc
    finally:
        proc.stop()


#: the way back to unconfigured from each state a test leaves the node in
BACK = {'unconfigured [1]': [], 'inactive [2]': ['cleanup'],
        'active [3]': ['deactivate', 'cleanup']}


@pytest.fixture
def node(node_process):
    """Return the module's node, alive, back at unconfigured with sample_rate 50.0 (its start)."""
    assert node_process.poll() is None, node_process.output()[-3000:]
    state = cli_in_process('lifecycle', 'get', NAME).stdout.strip()
    for transition in BACK[state]:
        assert cli_in_process('lifecycle', 'set', NAME, transition).returncode == 0
    res = cli_in_process('param', 'set', NAME, 'sample_rate', '50.0')
    assert res.returncode == 0, res
    assert cli_in_process('lifecycle', 'get', NAME).stdout.strip() == 'unconfigured [1]'
    return node_process


def test_lifecycle_commands(node, cli):
    res = cli('lifecycle', 'set', NAME, 'configure')
    assert res.returncode == 0 and res.stdout.strip() == f'configure: done, /{NAME} is inactive'
    res = cli_process('lifecycle', 'set', NAME, 'configure')
    assert res.returncode == 1, res
    line = one_line(res)
    assert f'configure: refused by /{NAME}, which is inactive' in line, line
    assert 'cleanup [2], activate [3], shutdown [6]' in line, line
    assert node.poll() is None
    res = cli('lifecycle', 'list', NAME)
    assert res.returncode == 0
    assert res.stdout.splitlines() == ['cleanup [2]', 'activate [3]', 'shutdown [6]']
    res = cli('lifecycle', 'set', NAME, '3')  # by id
    assert res.returncode == 0 and res.stdout.strip() == f'3: done, /{NAME} is active'
    assert cli('lifecycle', 'get', '/' + NAME).stdout.strip() == 'active [3]'


def test_param_commands(node, cli):
    res = cli('param', 'get', NAME, 'sample_rate')
    assert res.returncode == 0 and res.stdout.strip() == 'sample_rate: 50.0', res
    res = cli('param', 'set', NAME, 'sample_rate', '100')  # an int for a double, staged
    assert res.returncode == 0 and res.stdout.strip() == 'sample_rate: 100.0 (set)', res
    assert cli('param', 'get', NAME, 'sample_rate').stdout.strip() == 'sample_rate: 100.0'
    res = cli('param', 'get', NAME, 'sensor_fields')
    assert res.stdout.strip() == 'sensor_fields: [x]', res  # a string array, as YAML
    res = cli('param', 'set', NAME, 'sample_rate', '-5')
    assert res.returncode == 1, res
    line = one_line(res)
    assert line.startswith(f'redundant-imu-fdi param: sample_rate: refused by /{NAME}: '), line
    assert 'sample_rate' in line.split('refused by', 1)[1], line
    assert cli('param', 'get', NAME, 'sample_rate').stdout.strip() == 'sample_rate: 100.0'
    res = cli('param', 'list', NAME)
    names = res.stdout.split()
    assert res.returncode == 0 and {'sample_rate', 'sensor_axes', 'autostart'} <= set(names)
    assert names == sorted(names)
    res = cli('param', 'get', NAME, 'no_such_parameter')
    assert res.returncode == 2 and "has no parameter 'no_such_parameter'" in one_line(res)


def test_no_such_node_is_one_line_exit_2():
    res = cli_process('lifecycle', 'get', f'no_such_node_{os.getpid()}', timeout=2.0)
    assert res.returncode == 2, res
    line = one_line(res)
    assert line.startswith('redundant-imu-fdi lifecycle: error: no node /no_such_node_'), line
    assert 'ROS_DOMAIN_ID' in line and 'did not appear within 2 s' in line, line


@pytest.mark.parametrize('value, text', [
    (['x', 'y', 'z'], "[x, 'y', z]"),  # a bare y would be a bool to rcl: quoted
    (4.8481e-06, '4.8481e-06'), (True, 'true'), ('', "''"), ([1.0, 0.0], '[1.0, 0.0]'),
])
def test_values_print_as_a_parameter_file_takes_them(value, text):
    from redundant_imu_fdi.cli.ros_cmd import yaml_text

    assert yaml_text(value) == text


def test_set_values_read_as_yaml():
    from rcl_interfaces.msg import ParameterType
    from redundant_imu_fdi.cli.common import CliError
    from redundant_imu_fdi.cli.ros_cmd import parameter_from_text

    assert parameter_from_text('p', '100').value.integer_value == 100
    msg = parameter_from_text('p', '[1, 2.5]').value  # ints among floats: a double array
    assert msg.type == ParameterType.PARAMETER_DOUBLE_ARRAY and list(msg.double_array_value) == [
        1.0, 2.5]
    assert parameter_from_text('p', "['x', 'y']").value.string_array_value == ['x', 'y']
    with pytest.raises(CliError, match='empty or null'):
        parameter_from_text('p', '')
    with pytest.raises(CliError, match="quote it, 'y'"):
        parameter_from_text('p', '[x, true]')
