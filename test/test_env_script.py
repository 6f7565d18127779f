"""
``source scripts/env.sh`` gives a fresh shell what the README's commands need.

A login-less shell (``env -i``: no venv, no ROS variables, a PATH without the venv) that
sources the script finds the console scripts (``redundant-imu-fdi``, ``fdi_node``,
``bag_play``, ``bag_record``) and has the ROS / DDS environment of dds_loopback.py (the
one copy of the variables): the loopback profile, rmw_fastrtps_cpp, the venv as
AMENT_PREFIX_PATH; the variables that add peers past the profile are gone even if the shell
had them; a ROS_DOMAIN_ID given before is kept. The Makefile sources the same script and
sets none of those variables itself.
"""
from __future__ import annotations

from pathlib import Path
import subprocess
import sys

from redundant_imu_fdi import dds_loopback

ROOT = Path(__file__).resolve().parents[1]
VENV = Path(sys.prefix)


def _fresh_shell(script: str, **env: str) -> subprocess.CompletedProcess:
    base = {'HOME': '/tmp', 'PATH': '/usr/bin:/bin', **env}
    return subprocess.run(['env', '-i', *(f'{k}={v}' for k, v in base.items()), 'bash', '-c',
                           script], cwd='/', capture_output=True, text=True, timeout=120)


def test_a_fresh_shell_gets_the_tools_and_the_loopback_environment():
    res = _fresh_shell(
        f'source {ROOT}/scripts/env.sh && for c in redundant-imu-fdi fdi_node bag_play '
        'bag_record; do command -v $c; done && redundant-imu-fdi --version && env',
        ROS_LOCALHOST_ONLY='1', ROS_STATIC_PEERS='10.0.0.1', ROS_DOMAIN_ID='42')
    assert res.returncode == 0, res.stderr
    out = res.stdout.splitlines()
    assert out[:4] == [str(VENV / 'bin' / c) for c in
                       ('redundant-imu-fdi', 'fdi_node', 'bag_play', 'bag_record')], out
    assert out[4].startswith('redundant-imu-fdi '), out[4]
    env = dict(line.split('=', 1) for line in out[5:] if '=' in line)
    for name, value in dds_loopback.FORCED.items():
        assert env[name] == value, name
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(ROOT / 'config' / 'fastdds_loopback.xml')
    assert env['AMENT_PREFIX_PATH'] == str(VENV)
    assert env['PATH'].split(':')[0] == str(VENV / 'bin')
    assert env['ROS_DOMAIN_ID'] == '42'
    assert not set(dds_loopback.REMOVED) & set(env), set(dds_loopback.REMOVED) & set(env)


def test_without_a_domain_the_shell_gets_one_of_its_own():
    res = _fresh_shell(f'source {ROOT}/scripts/env.sh && echo $ROS_DOMAIN_ID')
    assert res.returncode == 0, res.stderr
    assert 100 <= int(res.stdout.strip()) < 200


def test_the_makefile_sources_the_script_and_sets_no_copy_of_its_variables():
    text = (ROOT / 'Makefile').read_text()
    assert 'ENV := source $(CURDIR)/scripts/env.sh &&' in text
    for name in (*dds_loopback.FORCED, *dds_loopback.REMOVED, 'AMENT_PREFIX_PATH'):
        assert name not in text, name
    for target in ('test', 'demo', 'bench', 'shell'):
        recipe = text.split(f'\n{target}:', 1)[1].split('\n\n', 1)[0]
        assert '$(ENV)' in recipe, target
