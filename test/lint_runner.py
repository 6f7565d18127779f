"""
The ament linters over a tree, skipping the files an earlier run found clean as they are now.

``make lint`` runs ament_flake8 and ament_pep257 over every file, ~55 s of CPU on this tree (the
plugins' work per file: pydocstyle, quotes, builtins, pycodestyle, pyflakes). Both tools judge
each file alone (no finding of either depends on another file), so a file they passed keeps
passing while it, the tools and their configuration stay the same. :func:`lint` runs ``tool``
over the files whose key is not among those it passed before and adds the keys of those it
passed, also when it failed on another (a run after one failing file checks that file alone);
the key of a file (:func:`file_key`) is a hash of its bytes and of everything the
verdict depends on (:func:`tool_fingerprint`): the tool, the versions of the linter packages,
the tool's configuration file, Python's version and the project's own configuration files. A
file changed in any way is checked again, so the test fails on a real lint error exactly as
``make lint`` does (test_lint.py proves it on a dirty file). The keys are kept in
``.build/lint_clean/`` (gitignored, like the threshold seed): a fresh checkout, CI's, checks
every file.

The files: ``*.py`` under the paths, in directories not starting with ``.`` or ``_``, as both
ament tools choose them (ament_pep257's ``--match-dir``, ament_flake8's excludes).
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
import functools
import hashlib
import importlib.metadata
import importlib.util
import json
import os
from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
CACHE = ROOT / '.build' / 'lint_clean'
#: the distributions whose versions decide a verdict (the ament tools, flake8, its plugins)
LINTER_PACKAGES = ('ament', 'flake8', 'pep257', 'pydocstyle', 'pycodestyle', 'pyflakes')
#: project files a linter could read its options from
PROJECT_CONFIG = ('setup.cfg', 'tox.ini', '.flake8', '.pydocstyle', 'pyproject.toml')


def python_files(paths: Iterable[str], root: Path = ROOT) -> list[str]:
    """Return the ``*.py`` the ament tools check under ``paths`` (relative to ``root``)."""
    out: list[str] = []
    for p in paths:
        path = root / p
        if path.is_file():
            out.append(p)
            continue
        for dirpath, dirnames, filenames in os.walk(path):
            dirnames[:] = sorted(d for d in dirnames if d[0] not in '._')
            rel = Path(dirpath).relative_to(root)
            out += [str(rel / f) for f in sorted(filenames) if f.endswith('.py')]
    return out


@functools.lru_cache(maxsize=None)
def tool_fingerprint(tool: str, root: Path = ROOT) -> str:
    """Return a hash of what ``tool``'s verdict on a file depends on besides the file (kept)."""
    h = hashlib.sha256(tool.encode())
    h.update(sys.version.encode())
    for dist in sorted({(d.metadata['Name'] or '').lower(): d.version
                        for d in importlib.metadata.distributions()}.items()):
        if any(k in dist[0] for k in LINTER_PACKAGES):
            h.update(repr(dist).encode())
    module = tool.replace('-', '_')
    spec = importlib.util.find_spec(module)
    config = Path(spec.origin).parent / 'configuration' if spec and spec.origin else None
    if config is not None and config.is_dir():
        for f in sorted(config.iterdir()):
            h.update(f.name.encode() + f.read_bytes())
    for name in PROJECT_CONFIG:
        f = root / name
        if f.is_file():
            h.update(name.encode() + f.read_bytes())
    return h.hexdigest()


def file_key(fingerprint: str, path: Path) -> str:
    """Return the key of ``path`` under a tool's fingerprint."""
    return hashlib.sha256(fingerprint.encode() + b'\0' + path.read_bytes()).hexdigest()


def _load(cache: Path) -> set[str]:
    try:
        return set(json.loads(cache.read_text()))
    except (OSError, ValueError, TypeError):
        return set()


def _store(cache: Path, keys: set[str]) -> None:
    """Write ``keys`` with the ones already stored (atomic replace; best effort)."""
    try:
        cache.parent.mkdir(parents=True, exist_ok=True)
        tmp = cache.with_name(f'{cache.name}.{os.getpid()}.tmp')
        tmp.write_text(json.dumps(sorted(keys | _load(cache))))
        os.replace(tmp, cache)
    except OSError:
        pass


def _keys(tool: str, paths: Sequence[str], root: Path) -> dict[str, str]:
    fingerprint = tool_fingerprint(tool, root)
    return {f: file_key(fingerprint, root / f) for f in python_files(paths, root)}


def _stale(keys: dict[str, str], cache: Path) -> list[str]:
    known = _load(cache)
    return [f for f, k in keys.items() if k not in known]


def stale(tool: str, paths: Sequence[str], root: Path = ROOT,
          cache_dir: Path = CACHE) -> list[str]:
    """Return the files of ``paths`` that ``tool`` has not passed as they are now."""
    return _stale(_keys(tool, paths, root), cache_dir / f'{tool}.json')


def lint(tool: str, paths: Sequence[str], root: Path = ROOT,
         cache_dir: Path = CACHE) -> tuple[subprocess.CompletedProcess | None, list[str]]:
    """
    Run ``tool`` (ament_flake8, ament_pep257) over the files of ``paths`` it has not passed.

    Return its result (None when every file was passed before: nothing to run) and the files
    it checked. The keys of the files it passed are kept, also when it failed on others (a
    file it names in a finding, :func:`failed_files`, is not passed; a failure that names none
    of the files keeps no key).
    """
    keys = _keys(tool, paths, root)
    todo = _stale(keys, cache_dir / f'{tool}.json')
    if not todo:
        return None, []
    res = subprocess.run([str(BIN / tool), *todo], cwd=root, capture_output=True, text=True,
                         timeout=300)
    passed = todo
    if res.returncode != 0:
        failed = failed_files(res.stdout + '\n' + res.stderr, todo)
        passed = [f for f in todo if f not in failed] if failed else []
    if passed:
        _store(cache_dir / f'{tool}.json', {keys[f] for f in passed})
    return res, todo


def failed_files(output: str, files: Sequence[str]) -> set[str]:
    """
    Return the files of ``files`` that a tool's output names in a finding.

    Both tools start a finding's line with the file as it was given and a colon (flake8
    ``FILE:LINE:COL: CODE``, pep257 ``FILE:LINE in ...``, ``FILE: Cannot parse file.``).
    """
    given = set(files)
    out: set[str] = set()
    for line in output.splitlines():
        head, colon, _ = line.partition(':')
        if colon and head in given:
            out.add(head)
    return out
