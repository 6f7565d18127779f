"""No module of cli/ imports cli/main.py (main imports the subcommands: a circle otherwise)."""
from __future__ import annotations

import ast
from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
CLI = ROOT / 'redundant_imu_fdi' / 'cli'
MAIN = 'redundant_imu_fdi.cli.main'


def imported_modules(source: str, package: str = 'redundant_imu_fdi.cli') -> set[str]:
    """
    Return the absolute names of every module ``source`` may import.

    ``source`` is a module of ``package``; ``from .a import b`` counts as both
    ``package.a`` and ``package.a.b`` (``b`` may be a module).
    """
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split('.')
                base = '.'.join(parts[: len(parts) - node.level + 1])
                base = f'{base}.{node.module}' if node.module else base
            else:
                base = node.module or ''
            found.add(base)
            found.update(f'{base}.{a.name}' for a in node.names)
    return found


@pytest.mark.parametrize('text', [
    'from .main import CliError',
    'from . import main',
    'from redundant_imu_fdi.cli.main import main',
    'import redundant_imu_fdi.cli.main',
    'from redundant_imu_fdi.cli import main as m',
    'def f():\n    from .main import progress_bar\n',
])
def test_the_scan_sees_every_spelling_of_an_import_of_main(text):
    assert MAIN in imported_modules(text)


def test_the_scan_does_not_flag_other_modules():
    text = ('from .common import CliError\nfrom . import plots\n'
            'import redundant_imu_fdi.cli.common\n')
    assert MAIN not in imported_modules(text)


@pytest.mark.parametrize('path', sorted(p for p in CLI.glob('*.py') if p.name != 'main.py'),
                         ids=lambda p: p.name)
def test_no_cli_module_imports_main(path):
    assert MAIN not in imported_modules(path.read_text(encoding='utf-8')), \
        f'{path.name} imports cli/main.py; take the shared helpers from cli/common.py'


def test_importing_the_subcommands_leaves_main_unloaded():
    code = ('import sys\n'
            'from redundant_imu_fdi.cli import (common, demo, plots, replay, results, simulate,\n'
            '                                   threshold_cmd)\n'
            "print('redundant_imu_fdi.cli.main' in sys.modules)")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    assert out.stdout.strip() == 'False'
