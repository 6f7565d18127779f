"""
Both packages build with colcon in a normal Jazzy workspace (the README's recipe).

The repository root is the ament_python package and msg_defs/ the ament_cmake interface
package; colcon stops descending at a package, so the README passes both base paths.

The workspace is kept under .build/colcon_ws (gitignored) between runs, as a developer keeps
one: its source is copied afresh from the tree each run (file times kept, files gone from the
tree gone from it) and its install space removed, so colcon configures, builds and installs
both packages from the present tree, and make rebuilds only what changed since the last run.
The interface package's C/C++ type supports (~60 s of CPU on 2 cores) are therefore compiled
again only when msg_defs/ changes (make's dependency on each .msg, as in any workspace); a .msg
or CMakeLists.txt that does not build still fails here, and the install space is checked file
by file. A fresh workspace: ``rm -rf .build/colcon_ws``; a fresh checkout (CI) has none.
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
def test_colcon_builds_both_packages():
    ws = ROOT / '.build' / 'colcon_ws'
    src = ws / 'src' / 'redundant_imu_fdi'
    for old in (src, ws / 'install', ws / 'log'):
        shutil.rmtree(old, ignore_errors=True)
    shutil.copytree(ROOT, src, ignore=IGNORE)  # copy2: file times kept, make sees what changed
    env = dict(os.environ)
    env['PATH'] = f"{VENV_BIN}{os.pathsep}{env['PATH']}"
    env['VIRTUAL_ENV'] = str(VENV_BIN.parent)
    env['AMENT_PREFIX_PATH'] = str(VENV_BIN.parent)
    proc = subprocess.run(
        [str(VENV_BIN / 'colcon'), 'build', '--base-paths', str(src), str(src / 'msg_defs'),
         '--cmake-args', '-DBUILD_TESTING=OFF', f'-DPython3_EXECUTABLE={sys.executable}'],
        cwd=ws, env=env, capture_output=True, text=True,
        timeout=900,  # a hang guard: the build took 244 s on a loaded 2-core machine
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert '2 packages finished' in proc.stdout
    install = ws / 'install'
    exe = install / 'redundant_imu_fdi' / 'lib' / 'redundant_imu_fdi' / 'fdi_node'
    assert exe.is_file() and os.access(exe, os.X_OK)
    marker = (
        install / 'redundant_imu_fdi/share/ament_index/resource_index/packages/redundant_imu_fdi'
    )
    assert marker.is_file()
    msgs = list((install / 'redundant_imu_fdi_msgs').rglob('_isolation_event.py'))
    assert msgs, 'IsolationEvent Python module not generated'
