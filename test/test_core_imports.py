"""
core/ is a leaf: it imports nothing outside core/.

Plain Python, numpy and scipy only: no other module of the package (config, ros, cli,
...), no ROS, no YAML. Checked on the source (every import statement, those inside
functions too) and on a fresh interpreter that imports every core module.
"""
from __future__ import annotations

import ast
from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / 'redundant_imu_fdi' / 'core'
#: what core/ may import besides itself and the standard library
THIRD_PARTY = {'numpy', 'scipy'}


def outside_imports(source: str) -> list[str]:
    """Return the modules ``source`` (a module of core/) imports from outside core/."""
    bad = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.level:
            if node.level > 1:  # from .. or above: out of core/
                bad.append('.' * node.level + (node.module or ''))
            continue
        names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                 [node.module or ''] if isinstance(node, ast.ImportFrom) else [])
        for name in names:
            top = name.split('.')[0]
            if name.startswith('redundant_imu_fdi.core.') or name == 'redundant_imu_fdi.core':
                continue
            if top in THIRD_PARTY or top in sys.stdlib_module_names:
                continue
            bad.append(name)
    return bad


@pytest.mark.parametrize('source, bad', [
    ('from ..config import FdiConfig', ['..config']),
    ('from .geometry import Geometry', []),
    ('def f():\n    from redundant_imu_fdi.ros import names', ['redundant_imu_fdi.ros']),
    ('import rclpy.node', ['rclpy.node']),
    ('import yaml', ['yaml']),
    ('import numpy as np\nfrom scipy.stats import chi2\nimport math', []),
    ('from redundant_imu_fdi.core.monitor import Monitor', []),
])
def test_the_check_finds_imports_from_outside(source, bad):
    assert outside_imports(source) == bad


@pytest.mark.parametrize('path', sorted(CORE.glob('*.py')), ids=lambda p: p.name)
def test_core_module_imports_only_core_and_numerics(path):
    assert outside_imports(path.read_text(encoding='utf-8')) == []


def test_importing_core_loads_nothing_else_of_the_package():
    modules = [f'redundant_imu_fdi.core.{p.stem}' for p in sorted(CORE.glob('*.py'))
               if p.stem != '__init__']
    code = ('import sys\n' + ''.join(f'import {m}\n' for m in modules) +
            "print('\\n'.join(sorted(m for m in sys.modules if m.startswith("
            "('redundant_imu_fdi', 'rclpy', 'yaml')))))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120, check=True).stdout.split()
    outside = [m for m in out if not (m == 'redundant_imu_fdi' or m.startswith(
        'redundant_imu_fdi.core'))]
    assert outside == [], outside
