"""
No module of the package uses another module's private (``_name``) functions.

A private name is free to change inside its module; a helper two modules need is public
(e.g. conversions.enum_text, conversions.parameter_value, bag.reader.one_line).
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = 'redundant_imu_fdi'
SOURCES = sorted((ROOT / PKG).rglob('*.py')) + sorted((ROOT / 'scripts').glob('*.py'))


def _private(name: str) -> bool:
    return name.startswith('_') and not name.startswith('__')


def _absolute(node: ast.ImportFrom, package: str) -> str:
    if not node.level:
        return node.module or ''
    parts = package.split('.')
    base = '.'.join(parts[: len(parts) - node.level + 1])
    return f'{base}.{node.module}' if node.module else base


def private_uses(source: str, package: str) -> list[str]:
    """
    Return the ``module._name`` uses of the package's own modules in ``source``.

    ``source`` is a module of ``package``; a use is ``from m import _f``, or ``m._f``
    where ``m`` was imported from the package.
    """
    uses: list[str] = []
    modules: set[str] = set()  # local names bound to a module of the package
    attributes: list[ast.Attribute] = []  # every name._private, kept for after the walk
    for node in ast.walk(ast.parse(source)):  # one walk: the tree's nodes are most of the CPU
        if isinstance(node, ast.Attribute):
            if _private(node.attr) and isinstance(node.value, ast.Name):
                attributes.append(node)
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(node, package)
            if base == PKG or base.startswith(PKG + '.'):
                for a in node.names:
                    if _private(a.name):
                        uses.append(f'{base}.{a.name}')
                    else:
                        modules.add(a.asname or a.name)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith(PKG + '.') and a.asname:
                    modules.add(a.asname)
    # modules is complete only after the walk (an import may follow a use in walk order)
    uses += [f'{a.value.id}.{a.attr}' for a in attributes if a.value.id in modules]
    return uses


def _package_of(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix('')
    parts = rel.parts[:-1] if rel.name != '__init__' else rel.parts
    return '.'.join(parts) if parts and parts[0] == PKG else PKG


@pytest.mark.parametrize('text, found', [
    ('from .fdi_node import DESCRIPTIONS, _plain', ['redundant_imu_fdi.ros.fdi_node._plain']),
    ('from . import conversions as conv\nx = conv._text(1)', ['conv._text']),
    ('def f():\n    from redundant_imu_fdi.ros.conversions import _text\n',
     ['redundant_imu_fdi.ros.conversions._text']),
    ('import redundant_imu_fdi.ros.conversions as c\nc._text', ['c._text']),
    ('from . import conversions as conv\nconv.enum_text(1)\nx = self._y\n', []),
    ('from rclpy.impl import _rclpy\nfrom .x import __version__\n', []),  # not ours / dunder
])
def test_the_scan_finds_private_uses(text, found):
    assert private_uses(text, 'redundant_imu_fdi.ros') == found


@pytest.mark.parametrize('path', SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_module_uses_another_modules_private_names(path):
    assert private_uses(path.read_text(encoding='utf-8'), _package_of(path)) == []
