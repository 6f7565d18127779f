"""
Threshold roots kept across processes.

core.threshold.threshold_for_arl(alpha, target) is deterministic and costs ~0.05-0.6 s per (alpha,
target) (Brook & Evans chains), which a replay of a short log or each fleet worker would otherwise
pay for every new geometry.

The roots the core found (core.threshold.KNOWN_ROOTS) are written to
$XDG_CACHE_HOME/redundant_imu_fdi/threshold_roots.json (~/.cache if unset), keyed by
alpha and target as exact float reprs, under a tag of the numpy and scipy versions and
the BLAS threads the root-finds run on (the chain's LAPACK solve: redundant_imu_fdi/blas.py;
one wherever blas.pin_designs is in force), and loaded back before a run: the same B, not
recomputed. Roots of other tags in
the file are kept and not used. REDUNDANT_IMU_FDI_NO_THRESHOLD_CACHE=1 turns it off.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from redundant_imu_fdi.core import threshold

DISABLE_ENV = 'REDUNDANT_IMU_FDI_NO_THRESHOLD_CACHE'
_loaded: set[str] = set()


def path() -> Path:
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    return Path(base) / 'redundant_imu_fdi' / 'threshold_roots.json'


def tag() -> str:
    """
    Return the roots' tag: numpy, scipy, the BLAS threads a root-find runs on (the chain's solve).

    One wherever blas.pin_designs is in force; without the pin (the core alone, or threadpoolctl
    missing) the process's threads. The core count is kept in the tag though one thread makes
    it irrelevant: the tags of existing caches stay valid (a root is never recomputed for it).
    """
    import numpy
    import scipy

    from redundant_imu_fdi.blas import design_threads_text

    return (f'numpy {numpy.__version__}, scipy {scipy.__version__}, {design_threads_text()}, '
            f'cpus {os.cpu_count()}, chain 1')


def _enabled() -> bool:
    return os.environ.get(DISABLE_ENV, '') in ('', '0')


def _doc(p: Path) -> dict[str, dict[str, float]]:
    """Tag -> roots of the file (empty if absent or unreadable)."""
    try:
        doc = json.loads(p.read_text())
        return {str(t): {str(k): float(v) for k, v in r.items()} for t, r in doc['by_tag'].items()}
    except (OSError, ValueError, KeyError, AttributeError, TypeError):
        return {}


def _read(p: Path) -> dict[str, float]:
    return _doc(p).get(tag(), {})


def load() -> int:
    """Known roots from the cache file into the core (once per process); how many."""
    if not _enabled():
        return 0
    p = path()
    if str(p) in _loaded:
        return 0
    _loaded.add(str(p))
    n = 0
    for key, b in _read(p).items():
        try:
            alpha, target = (float(x) for x in key.split(':'))
        except ValueError:
            continue
        threshold.KNOWN_ROOTS.setdefault((alpha, target), b)
        n += 1
    return n


def save() -> None:
    """Merge the core's roots into the cache file (atomic replace; best effort)."""
    if not _enabled() or not threshold.KNOWN_ROOTS:
        return
    p = path()
    doc = _doc(p)
    roots = doc.setdefault(tag(), {})
    new = {f'{a!r}:{t!r}': float(b) for (a, t), b in threshold.KNOWN_ROOTS.items()}
    if all(k in roots for k in new):
        return
    roots.update(new)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_name(f'{p.name}.{os.getpid()}.tmp')
        tmp.write_text(json.dumps({'by_tag': doc}, indent=0, sort_keys=True) + '\n')
        os.replace(tmp, p)
    except OSError:
        pass
