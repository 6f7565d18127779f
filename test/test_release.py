"""
What a released ROS package carries.

One version everywhere, a bloom changelog, the license package.xml names, and a
package.xml that declares what the code imports.
"""
from __future__ import annotations

import ast
import hashlib
from pathlib import Path
import re
import shutil
import sys

from catkin_pkg.changelog import get_changelog_from_path
from catkin_pkg.package import parse_package
from catkin_pkg.package_version import get_forthcoming_label, update_versions
import pytest
import redundant_imu_fdi
from redundant_imu_fdi.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {'redundant_imu_fdi': ROOT, 'redundant_imu_fdi_msgs': ROOT / 'msg_defs'}
#: sha256 of the Apache License 2.0 text (apache.org/licenses/LICENSE-2.0.txt) with its
#: whitespace collapsed: the full canonical text, appendix included.
APACHE_2_SHA256 = '0ffddef9e48f8a09aed5caf2d44f7ba1c1be2d9b8e0a6f693b1635b2d5566645'
#: Imported modules without a rosdep key: installed from PyPI (requirements.lock).
PIP_ONLY = {'rosbags', 'dask', 'distributed', 'pymavlink', 'pyulog', 'threadpoolctl'}
#: Module name -> rosdep key, where they differ.
ROSDEP_KEY = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
              'matplotlib': 'python3-matplotlib', 'psutil': 'python3-psutil',
              'tqdm': 'python3-tqdm', 'pytest': 'python3-pytest',
              'catkin_pkg': 'python3-catkin-pkg', 'numba': 'python3-numba',
              'hypothesis': 'python3-hypothesis'}


def _setup_py_version() -> str:
    tree = ast.parse((ROOT / 'setup.py').read_text())
    calls = [n for n in ast.walk(tree)
             if isinstance(n, ast.Call) and getattr(n.func, 'id', '') == 'setup']
    (version,) = [k.value for k in calls[0].keywords if k.arg == 'version']
    return ast.literal_eval(version)


def test_one_version_everywhere(capsys):
    version = parse_package(ROOT / 'package.xml').version
    assert re.fullmatch(r'\d+\.\d+\.\d+', version)
    assert parse_package(ROOT / 'msg_defs' / 'package.xml').version == version
    assert _setup_py_version() == version
    assert redundant_imu_fdi.__version__ == version  # the installed metadata (make setup)
    assert main(['--version']) == 0
    assert capsys.readouterr().out.strip() == f'redundant-imu-fdi {version}'


def test_catkin_prepare_release_can_bump_every_version(tmp_path):
    """Check that bloom's release tool rewrites package.xml and setup.py's literal version."""
    for name, src in PACKAGES.items():
        dst = tmp_path / name
        dst.mkdir()
        for f in ('package.xml', 'setup.py'):
            if (src / f).is_file():
                shutil.copy2(src / f, dst / f)
    packages = {str(tmp_path / n): parse_package(tmp_path / n / 'package.xml') for n in PACKAGES}
    update_versions(packages, '9.8.7')
    assert {parse_package(tmp_path / n / 'package.xml').version for n in PACKAGES} == {'9.8.7'}
    setup_py = (tmp_path / 'redundant_imu_fdi' / 'setup.py').read_text()
    assert re.search(r'version=([\'"])9\.8\.7\1', setup_py)  # catkin keeps the quote style


@pytest.mark.parametrize('name', PACKAGES)
def test_changelog_is_bloom_format_and_tops_at_the_package_version(name):
    path = PACKAGES[name] / 'CHANGELOG.rst'
    rst = path.read_text(encoding='utf-8')
    title = f'Changelog for package {name}'
    assert rst.splitlines()[:3] == ['^' * len(title), title, '^' * len(title)]
    changelog = get_changelog_from_path(str(path))  # catkin_pkg's parser, as bloom reads it
    versions = [v for v, _, _ in changelog.foreach_version()]
    assert versions, 'no version sections'
    newest = max(versions, key=lambda v: tuple(int(x) for x in v.split('.')))
    assert newest == parse_package(PACKAGES[name] / 'package.xml').version
    assert get_forthcoming_label(rst) == 'Forthcoming'
    dates = [d for _, d, _ in changelog.foreach_version()]
    assert all(d is not None for d in dates), 'every released version carries its date'


def test_license_file_is_the_apache_2_text_package_xml_names():
    assert parse_package(ROOT / 'package.xml').licenses == ['Apache-2.0']
    assert parse_package(ROOT / 'msg_defs' / 'package.xml').licenses == ['Apache-2.0']
    text = (ROOT / 'LICENSE').read_text(encoding='utf-8')
    assert hashlib.sha256(' '.join(text.split()).encode()).hexdigest() == APACHE_2_SHA256


#: the nodes that hold statements (an import is a statement: at module level, or in a function,
#: class, if, try, with, loop or match body); expressions hold none
_BODIES = (ast.stmt, ast.excepthandler, ast.match_case)


def _statements(tree: ast.AST):
    """Yield every statement of ``tree``, nested ones included, not descending into expressions."""
    todo = [tree]
    while todo:
        node = todo.pop()
        yield node
        for value in ast.iter_fields(node):
            if isinstance(value[1], list):
                todo.extend(v for v in value[1] if isinstance(v, _BODIES))


def _top_level_imports(paths) -> set[str]:
    found: set[str] = set()
    for path in paths:
        for node in _statements(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, ast.Import):
                found.update(a.name.split('.')[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
                found.add(node.module.split('.')[0])
    return {m for m in found if m not in sys.stdlib_module_names and m != 'redundant_imu_fdi'}


def _keys(modules: set[str]) -> set[str]:
    return {ROSDEP_KEY.get(m, m) for m in modules - PIP_ONLY}


def test_package_xml_declares_what_the_code_imports_and_nothing_unused():
    pkg = parse_package(ROOT / 'package.xml')
    run_deps = {d.name for d in pkg.exec_depends}  # <depend> counts as exec_depend too
    test_deps = {d.name for d in pkg.test_depends}
    runtime = _keys(_top_level_imports(list((ROOT / 'redundant_imu_fdi').rglob('*.py'))
                                       + list((ROOT / 'launch').glob('*.py'))))
    tests = _keys(_top_level_imports(list((ROOT / 'test').glob('*.py'))))
    # the test directory's own modules (helpers, conftest, one test module imported by another)
    tests -= {p.stem for p in (ROOT / 'test').glob('*.py')} | {'make_bags'}  # make_bags: scripts/
    assert runtime - run_deps == set(), 'imported at run time but not an exec_depend'
    assert tests - run_deps - test_deps == set(), 'imported by the tests but not a (test_)depend'
    assert run_deps - runtime == set(), 'declared but never imported'
