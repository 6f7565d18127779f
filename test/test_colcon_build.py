"""
Both packages build with colcon in a normal Jazzy workspace (the README's recipe).

The repository root is the ament_python package and msg_defs/ the ament_cmake interface
package; colcon stops descending at a package, so the README passes both base paths.
"""
import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent

IGNORE = shutil.ignore_patterns('.venv', '.build', '.git', 'out', '.ros_log', '__pycache__',
                                '*.egg-info', 'bags', 'docs', 'build', 'install', 'log')


@pytest.mark.skipif(
    shutil.which('colcon', path=str(VENV_BIN)) is None, reason='colcon not installed'
)
def test_colcon_builds_both_packages(tmp_path):
    src = tmp_path / 'src' / 'redundant_imu_fdi'
    shutil.copytree(ROOT, src, ignore=IGNORE)
    env = dict(os.environ)
    env['PATH'] = f"{VENV_BIN}{os.pathsep}{env['PATH']}"
    env['VIRTUAL_ENV'] = str(VENV_BIN.parent)
    env['AMENT_PREFIX_PATH'] = str(VENV_BIN.parent)
    proc = subprocess.run(
        [str(VENV_BIN / 'colcon'), 'build', '--base-paths', str(src), str(src / 'msg_defs'),
         '--cmake-args', '-DBUILD_TESTING=OFF', f'-DPython3_EXECUTABLE={sys.executable}'],
        cwd=tmp_path, env=env, capture_output=True, text=True,
        timeout=900,  # a hang guard: the build took 244 s on a loaded 2-core machine
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert '2 packages finished' in proc.stdout
    install = tmp_path / 'install'
    exe = install / 'redundant_imu_fdi' / 'lib' / 'redundant_imu_fdi' / 'fdi_node'
    assert exe.is_file() and os.access(exe, os.X_OK)
    marker = (
        install / 'redundant_imu_fdi/share/ament_index/resource_index/packages/redundant_imu_fdi'
    )
    assert marker.is_file()
    msgs = list((install / 'redundant_imu_fdi_msgs').rglob('_isolation_event.py'))
    assert msgs, 'IsolationEvent Python module not generated'
