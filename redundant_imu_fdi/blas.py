"""
The BLAS thread count, which sets the last bits of the threshold design.

core/threshold.py's Markov chain solves a 200- and a 400-state linear system (LAPACK, numpy's
OpenBLAS) inside a root-find: with 2 threads its ARL differs from 1 thread's by ~1e-9 and the
root B by 1e-8 to 1e-7 (brentq's path moves), so the same bag gives another B on a Dask worker
(its nanny starts workers with OPENBLAS_NUM_THREADS=1) than on this machine. fleet runs every bag
with one BLAS thread (:func:`one_thread`; a fleet scales by workers, and threads would only
compete with them), wherever it runs, so its results are the same bits locally and on any
cluster. :func:`threads_text` is the count in force, for threshold_cache's tag.
"""
from __future__ import annotations

import contextlib
import os
from typing import Iterator

#: environment variables that set the thread count when BLAS loads (before threadpoolctl)
THREAD_ENV = ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')


@contextlib.contextmanager
def one_thread() -> Iterator[None]:
    """Every loaded BLAS on one thread inside the block (threadpoolctl), then as before."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # without it the environment decides, as before
        yield
        return
    with threadpool_limits(limits=1, user_api='blas'):
        yield


def threads_text() -> str:
    """
    Return the thread count numpy's BLAS uses now, e.g. 'blas threads 2'.

    numpy's own (numpy.libs), the one np.linalg.solve calls: the others (scipy's) load later in a
    run and would change the text between a cache's load and its save. Without threadpoolctl:
    the environment variables.
    """
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return ', '.join(f"{k}={os.environ.get(k, '')}" for k in THREAD_ENV)
    import numpy  # noqa: F401 - loads the library whose threads are read

    counts = sorted({int(i['num_threads']) for i in threadpool_info()
                     if i.get('user_api') == 'blas' and 'numpy' in str(i.get('filepath', ''))})
    return 'blas threads ' + ('/'.join(map(str, counts)) or '?')
