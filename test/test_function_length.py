"""
Every function in redundant_imu_fdi/ is at most 80 lines, so each keeps one job.

A function's length is its ``def`` line to its last line (docstring and nested functions
included, decorators not), read from the source with ast: what a reader scrolls through.
The exceptions are named below, each with its reason; an exception that is no longer over
the limit (or no longer exists) fails too, so the list shrinks with the code.
"""
from __future__ import annotations

import ast
from functools import lru_cache
from pathlib import Path


PACKAGE = Path(__file__).resolve().parents[1] / 'redundant_imu_fdi'
MAX_LINES = 80

#: (path under the package, qualified name) -> why it may be longer; none now (the numba kernels
#: were split into inlined steps), kept so a future exception states its reason here
EXCEPTIONS: dict[tuple[str, str], str] = {}


def _functions(path: Path) -> list[tuple[str, int]]:
    """Return (qualified name, lines) of every function and method in ``path``, nested too."""
    found: list[tuple[str, int]] = []

    def walk(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                name = prefix + child.name
                found.append((name, child.end_lineno - child.lineno + 1))
                walk(child, name + '.')
            elif isinstance(child, ast.ClassDef):
                walk(child, prefix + child.name + '.')
            else:
                walk(child, prefix)

    walk(ast.parse(path.read_text(encoding='utf-8'), filename=str(path)), '')
    return found


@lru_cache(maxsize=1)
def _lengths() -> dict[tuple[str, str], int]:
    """Return the length of every function in the package, by (path, qualified name)."""
    return {
        (path.relative_to(PACKAGE).as_posix(), name): n
        for path in sorted(PACKAGE.rglob('*.py'))
        for name, n in _functions(path)
    }


def test_the_measure_counts_def_to_last_line(tmp_path):
    src = tmp_path / 'm.py'
    src.write_text('@staticmethod\ndef f():\n    """Doc."""\n\n    return 1\n\n\n'
                   'class C:\n    def g(self):\n        def h():\n            pass\n'
                   '        return h\n')
    assert _functions(src) == [('f', 4), ('C.g', 4), ('C.g.h', 2)]


def test_no_function_in_the_package_is_over_80_lines():
    long = {key: n for key, n in _lengths().items() if n > MAX_LINES and key not in EXCEPTIONS}
    assert not long, (
        f'over {MAX_LINES} lines (split into functions with one job each): '
        + ', '.join(f'{p} {name} ({n})' for (p, name), n in sorted(long.items()))
    )


def test_each_exception_is_still_needed():
    """Every exception still exists and is still over the limit (none listed: nothing to drop)."""
    lengths = _lengths()
    gone = [f'{p} {name}' for p, name in sorted(EXCEPTIONS) if (p, name) not in lengths]
    assert not gone, 'no longer exist (drop them from EXCEPTIONS): ' + ', '.join(gone)
    short = [f'{p} {name} ({lengths[(p, name)]})' for p, name in sorted(EXCEPTIONS)
             if lengths[(p, name)] <= MAX_LINES]
    assert not short, f'{MAX_LINES} lines or fewer now (drop them from EXCEPTIONS): ' + ', '.join(
        short)
