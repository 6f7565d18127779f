"""
The ament linters over the package's Python, as ``make lint`` runs them.

ament_flake8 and ament_pep257 with their own ament configuration (the ``linter`` tests of a
ROS 2 Python package), over the files they have not passed as they are now (test/lint_runner.py:
a run after a clean one reads only the files changed since; make lint reads every file); that
this still fails on a real lint error, per tool; and scripts/lint_fix.py, the mechanical fixer,
on a dirty sample.
"""
import ast
from pathlib import Path
import subprocess
import sys

import lint_runner
import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The same paths as the Makefile's LINT_PATHS.
PATHS = ['redundant_imu_fdi', 'test', 'launch', 'scripts', 'setup.py']
BIN = Path(sys.executable).parent


def _run(tool: str, *args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / tool), *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


@pytest.mark.linter
@pytest.mark.parametrize('tool', ['ament_flake8', 'ament_pep257'])
def test_tree_is_lint_clean(tool):
    """
    The tool passes every file; those it passed before as they are now are not read again.

    test/lint_runner.py: the tools judge each file alone, and a file's key holds its bytes, the
    tools' versions and configuration (make lint: every file, every time).
    """
    res, checked = lint_runner.lint(tool, PATHS)
    assert res is None or res.returncode == 0, res.stdout[:6000] + res.stderr[-2000:]


CLEAN = '"""A module."""\n\n\ndef f(x):\n    """Return x."""\n    return x\n'
#: tool -> (the clean module with one error of that tool's, its code)
ERRORS = {
    'ament_flake8': (CLEAN.replace('\n\n\ndef', '\nimport os\n\n\ndef'), 'F401'),
    'ament_pep257': (CLEAN.replace('"""Return x."""', '"""returns x"""'), 'D403'),
}


@pytest.mark.linter
@pytest.mark.parametrize('tool', sorted(ERRORS))
def test_the_cached_run_fails_on_a_real_lint_error_and_rechecks_a_changed_file(tmp_path, tool):
    """A file passed once and then changed is checked again, and the tool finds its error."""
    tree, cache = tmp_path / 'tree', tmp_path / 'cache'
    (tree / 'pkg' / '_skipped').mkdir(parents=True)  # a directory the ament tools do not read
    (tree / 'pkg' / '_skipped' / 'any.py').write_text('x=1\n')
    module = tree / 'pkg' / 'mod.py'
    module.write_text(CLEAN)
    assert lint_runner.python_files(['pkg'], tree) == ['pkg/mod.py']
    res, checked = lint_runner.lint(tool, ['pkg'], tree, cache)
    assert res.returncode == 0 and checked == ['pkg/mod.py'], res.stdout
    assert lint_runner.lint(tool, ['pkg'], tree, cache) == (None, [])  # passed as it is: kept
    dirty, code = ERRORS[tool]
    module.write_text(dirty)
    res, checked = lint_runner.lint(tool, ['pkg'], tree, cache)
    out = res.stdout + res.stderr
    assert checked == ['pkg/mod.py'] and res.returncode != 0 and code in out, out
    # a failure is not kept: the next run checks the file again
    assert lint_runner.stale(tool, ['pkg'], tree, cache) == ['pkg/mod.py']


@pytest.mark.linter
@pytest.mark.parametrize('tool', sorted(ERRORS))
def test_a_failing_run_keeps_the_keys_of_the_files_it_passed(tmp_path, tool):
    """
    One file fails: the others' keys are kept, the failing file's is not.

    The next run checks the failing file alone and fails on it again; fixed, it is kept too.
    """
    tree, cache = tmp_path / 'tree', tmp_path / 'cache'
    (tree / 'pkg').mkdir(parents=True)
    dirty, code = ERRORS[tool]
    # a key is a file's bytes under the tool's fingerprint: each file its own bytes
    for name in ('a.py', 'c.py'):
        (tree / 'pkg' / name).write_text(f'{CLEAN}\n\nNAME = {name!r}\n')
    (tree / 'pkg' / 'b.py').write_text(dirty)
    res, checked = lint_runner.lint(tool, ['pkg'], tree, cache)
    assert res.returncode != 0 and code in res.stdout + res.stderr
    assert checked == ['pkg/a.py', 'pkg/b.py', 'pkg/c.py']
    assert lint_runner.stale(tool, ['pkg'], tree, cache) == ['pkg/b.py']
    res, checked = lint_runner.lint(tool, ['pkg'], tree, cache)
    assert checked == ['pkg/b.py'] and res.returncode != 0 and code in res.stdout + res.stderr
    (tree / 'pkg' / 'b.py').write_text(f"{CLEAN}\n\nNAME = 'b.py'\n")
    res, checked = lint_runner.lint(tool, ['pkg'], tree, cache)
    assert checked == ['pkg/b.py'] and res.returncode == 0, res.stdout + res.stderr
    assert lint_runner.stale(tool, ['pkg'], tree, cache) == []


@pytest.mark.linter
def test_a_failure_that_names_no_file_keeps_no_key(tmp_path, monkeypatch):
    """A tool that fails without naming a file (it crashed): no file is taken as passed."""
    tree, cache = tmp_path / 'tree', tmp_path / 'cache'
    (tree / 'pkg').mkdir(parents=True)
    (tree / 'pkg' / 'a.py').write_text(CLEAN)

    def crashed(cmd, **kw):
        return subprocess.CompletedProcess(cmd, 1, 'Traceback (most recent call last):\n', '')

    monkeypatch.setattr(lint_runner.subprocess, 'run', crashed)
    res, checked = lint_runner.lint('ament_flake8', ['pkg'], tree, cache)
    assert res.returncode == 1 and checked == ['pkg/a.py']
    assert lint_runner.stale('ament_flake8', ['pkg'], tree, cache) == ['pkg/a.py']
    out = 'pkg/a.py:2:1: F401 x\n./other.py:1:1: E1\nchecking pkg/a.py\n'
    assert lint_runner.failed_files(out, ['pkg/a.py', 'pkg/b.py']) == {'pkg/a.py'}


DIRTY = '''"""module docstring whose summary runs on past the end of its first line and so on. Then
more words."""
import sys
import os
from pathlib import Path


def f(x):
    """returns the value"""
    d = dict(a=1, b="two")
    s = "it's"  # keeps its double quotes
    return os.path.join(str(Path(x)), d["b"], s, sys.platform, "LONG", "b")
'''.replace('LONG', 'a' * 40)  # a line over 99 columns


@pytest.mark.linter
def test_lint_fix_makes_a_dirty_file_clean_keeps_its_meaning_and_is_idempotent(tmp_path):
    path = tmp_path / 'sample.py'
    path.write_text(DIRTY)
    fix = [sys.executable, str(ROOT / 'scripts' / 'lint_fix.py'), str(path)]
    first = subprocess.run(fix, capture_output=True, text=True, timeout=120)
    assert first.returncode == 0, first.stdout + first.stderr
    fixed = path.read_text()
    assert fixed != DIRTY
    # same behaviour: f gives the same value before and after
    before, after = {}, {}
    exec(compile(DIRTY, 'dirty', 'exec'), before)  # noqa: S102 - the sample above
    exec(compile(fixed, 'fixed', 'exec'), after)  # noqa: S102
    assert after['f']('p') == before['f']('p')
    words = [ast.get_docstring(ast.parse(src)).split() for src in (DIRTY, fixed)]
    assert words[0] == words[1]
    assert "'it's'" not in fixed and '"it\'s"' in fixed
    for tool in ('ament_flake8', 'ament_pep257'):
        res = _run(tool, str(path), cwd=tmp_path)
        assert res.returncode == 0, f'{tool}:\n{res.stdout}\n---\n{fixed}'
    second = subprocess.run(fix, capture_output=True, text=True, timeout=120)
    assert second.returncode == 0 and path.read_text() == fixed
