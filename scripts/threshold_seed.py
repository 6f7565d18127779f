#!/usr/bin/env python3
"""
The threshold roots the tests design, computed once before a test run.

Each root B(alpha, target) of core.threshold.threshold_for_arl costs 0.05-0.2 s of CPU on one
BLAS thread (Brook & Evans chains; 0.2-0.6 s on two, which spin on a loaded machine). A test
run designs ~the same roots every time, in each of its processes (xdist workers, node and
replay processes). ``make test`` therefore computes the roots listed in
test/threshold_designs.txt beforehand, on all cores, into a seed cache that each run copies into
its own cache directory (test/conftest.py); a run adds the roots it found to the seed.

    threshold_seed.py build SEED_DIR [--designs FILE] [--jobs N]   # compute what is missing
    threshold_seed.py record CACHE_JSON... [--designs FILE]         # the list, from runs' caches

The seed is a redundant_imu_fdi/threshold_cache.py file (the same tag of numpy, scipy and BLAS
threads: one, as every design of the package runs, redundant_imu_fdi/blas.py), under a
directory named by the hash of core/threshold.py, so a changed chain never reads roots of the
old one. The list is written by ``record`` from the caches of test runs, not
by hand; a key it lacks is computed by the test that needs it, one it holds in excess costs
setup time only.
"""
from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
import hashlib
import json
import multiprocessing
import os
from pathlib import Path
import re
import sys

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = ROOT / 'test' / 'threshold_designs.txt'
THRESHOLD_PY = ROOT / 'redundant_imu_fdi' / 'core' / 'threshold.py'
HEADER = ('# The threshold roots the tests design: BLAS threads (1), alpha, target ARL\n'
          '# in samples (exact float reprs). Written by scripts/threshold_seed.py record;\n'
          '# do not edit.\n')


def seed_dir(base: Path) -> Path:
    """Return the seed's directory under ``base``: named by core/threshold.py's sha256."""
    return Path(base) / hashlib.sha256(THRESHOLD_PY.read_bytes()).hexdigest()[:16]


#: BLAS threads of a listed root: ``1``, the count every design of the package runs on
#: (redundant_imu_fdi/blas.py: the last bits of a root depend on it). Kept as a column so that a
#: list written for another count is refused, not read as one-thread roots.
THREADS = ('1',)


def read_designs(path: Path) -> list[tuple[str, float, float]]:
    """Return the (threads, alpha, target) entries of a designs file."""
    out = []
    for n, line in enumerate(Path(path).read_text().splitlines(), 1):
        line = line.strip()
        if not line or line.startswith('#'):
            continue
        try:
            threads, alpha, target = line.split()
            if threads not in THREADS:
                raise ValueError(threads)
            out.append((threads, float(alpha), float(target)))
        except ValueError:
            raise SystemExit(
                f'{path}:{n}: expected "threads alpha target" (threads 1), got {line!r}'
            ) from None
    return out


def _root(entry: tuple[str, float, float]) -> tuple[tuple[str, float, float], float | None]:
    from redundant_imu_fdi.blas import pin_designs
    from redundant_imu_fdi.core import threshold

    pin_designs()  # on one BLAS thread, as the tests' own designs
    _, alpha, target = entry
    try:
        return entry, threshold.threshold_for_arl(alpha, target)
    except (ValueError, ArithmeticError):
        return entry, None  # the test that asks for it gets the same error


def build(base: Path, designs: Path, jobs: int) -> Path:
    """Compute the roots of ``designs`` missing from the seed under ``base``; return the seed."""
    d = seed_dir(base)
    os.environ['XDG_CACHE_HOME'] = str(d)
    from redundant_imu_fdi import threshold_cache
    from redundant_imu_fdi.blas import pin_designs
    from redundant_imu_fdi.core import threshold

    pin_designs()  # the tag of one-thread root-finds
    listed = read_designs(designs) if designs.is_file() else []
    try:
        by_tag = json.loads(threshold_cache.path().read_text())['by_tag']
    except (OSError, ValueError, KeyError):
        by_tag = {}
    have = by_tag.get(threshold_cache.tag(), {})
    todo = [e for e in listed if f'{e[1]!r}:{e[2]!r}' not in have]
    if todo:
        print(f'== threshold seed: {len(todo)} roots on {jobs} processes into {d}',
              file=sys.stderr, flush=True)
        # spawned, not forked: a fork after OpenBLAS started its threads may hang
        with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context('spawn')) as pool:
            found = [(e, b) for e, b in pool.map(_root, todo) if b is not None]
        threshold.KNOWN_ROOTS.clear()
        threshold.KNOWN_ROOTS.update({(a, t): b for (_, a, t), b in found})
        threshold_cache.save()
    return threshold_cache.path()


def _threads_of(tag: str) -> str | None:
    """Return THREADS' name of a threshold_cache tag's BLAS threads (None: none of them)."""
    threads = re.search(r'blas threads (\d+)', tag)
    return threads.group(1) if threads is not None and threads.group(1) in THREADS else None


def record(caches: list[Path], designs: Path) -> int:
    """Write the entries of ``caches`` (roots of this numpy and scipy) to ``designs``."""
    import numpy
    import scipy

    versions = f'numpy {numpy.__version__}, scipy {scipy.__version__}, '
    entries: set[tuple[str, float, float]] = set()
    for c in caches:
        for tag, roots in json.loads(Path(c).read_text())['by_tag'].items():
            threads = _threads_of(tag)
            if not tag.startswith(versions) or threads is None:
                continue
            for k in roots:
                a, t = (float(x) for x in k.split(':'))
                entries.add((threads, a, t))
    designs.write_text(HEADER + ''.join(f'{th} {a!r} {t!r}\n' for th, a, t in sorted(entries)))
    return len(entries)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    sub = p.add_subparsers(dest='cmd', required=True)
    b = sub.add_parser('build', help='compute the listed roots missing from the seed')
    b.add_argument('base', type=Path)
    b.add_argument('--designs', type=Path, default=DESIGNS)
    b.add_argument('--jobs', type=int, default=os.cpu_count() or 1)
    r = sub.add_parser('record', help="write the list from test runs' cache files")
    r.add_argument('caches', type=Path, nargs='+')
    r.add_argument('--designs', type=Path, default=DESIGNS)
    a = p.parse_args(argv)
    if a.cmd == 'build':
        print(build(a.base, a.designs, a.jobs))
    else:
        print(f'{record(a.caches, a.designs)} designs -> {a.designs}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
