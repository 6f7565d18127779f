"""
fdi_node says at configure which node name's parameters applied, and from which files.

Two node processes (their own names, autostart), each reporting in its log:

- a ``--params-file`` whose only section names another node: the INFO says the node runs
  on its defaults, a WARN names the file, its sections and the node name looked for, and the
  file's value (sample_rate 100) is indeed not applied (the configured line says 50 Hz);
- a file with ``/**`` and one with the node's own name, plus ``-p``: the INFO names both
  files with the sections that applied and the ``-p`` names, no WARN; the values applied;
- with the noise estimated from the data (noise_std 0) the configured line says the
  threshold is designed after calibration, never "threshold nan".
"""
from __future__ import annotations

import os

from ros_helpers import script, wait_until
import yaml

PID = os.getpid()
COMMON = {'event_log': '', 'calibration_file': ''}


def _lines(proc, level: str) -> list[str]:
    return [ln for ln in proc.output().splitlines() if f'[{level}]' in ln]


def _configured(proc) -> str:
    assert wait_until(lambda: any('configured:' in ln for ln in _lines(proc, 'INFO')), 60.0), \
        proc.output()[-3000:]
    return next(ln for ln in _lines(proc, 'INFO') if 'configured:' in ln)


def test_a_file_for_another_node_is_named_and_applies_nothing(ros_processes, tmp_path):
    name = f'fdi_sources_a_{PID}'
    other = tmp_path / 'other.yaml'
    other.write_text(yaml.safe_dump({'fdi_node': {'ros__parameters': {'sample_rate': 100.0}}}))
    mine = tmp_path / 'mine.yaml'
    mine.write_text(yaml.safe_dump({f'/{name}': {'ros__parameters': COMMON}}))
    proc = ros_processes([script('fdi_node'), '--ros-args', '-r', f'__node:={name}',
                          '--params-file', str(mine), '--params-file', str(other)])
    configured = _configured(proc)
    assert '50 Hz' in configured, configured  # the other node's 100 Hz did not apply
    info = [ln for ln in _lines(proc, 'INFO') if f'parameters for /{name}:' in ln]
    assert len(info) == 1 and f'from {mine} (/{name})' in info[0], info
    assert str(other) not in info[0], info
    warn = [ln for ln in _lines(proc, 'WARN') if '--params-file' in ln]
    assert len(warn) == 1, warn
    assert (f'--params-file {other} has no section for /{name} (its sections: fdi_node; '
            'none is /**): none of its parameters apply to this node') in warn[0], warn
    assert 'nan' not in configured
    assert 'threshold designed after calibration (noise estimated from the data)' in configured


def test_the_files_and_sections_that_applied_are_named(ros_processes, tmp_path):
    name = f'fdi_sources_b_{PID}'
    every = tmp_path / 'every.yaml'
    every.write_text(yaml.safe_dump({'/**': {'ros__parameters': dict(COMMON, sample_rate=100.0)}}))
    mine = tmp_path / 'mine.yaml'
    mine.write_text(yaml.safe_dump({name: {'ros__parameters': {'sample_rate': 200.0}}}))
    proc = ros_processes([script('fdi_node'), '--ros-args', '-r', f'__node:={name}',
                          '--params-file', str(every), '--params-file', str(mine),
                          '-p', 'health_decimation:=2'])
    configured = _configured(proc)
    assert '200 Hz' in configured, configured  # the later file wins, as in rcl
    info = [ln for ln in _lines(proc, 'INFO') if f'parameters for /{name}:' in ln]
    assert len(info) == 1, info
    assert f'from {every} (/**); {mine} ({name}), -p health_decimation' in info[0], info
    assert not [ln for ln in _lines(proc, 'WARN') if '--params-file' in ln]
