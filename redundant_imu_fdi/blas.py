"""
The BLAS thread count, which sets the last bits of the threshold design.

core/threshold.py's Markov chain solves a 200- and a 400-state linear system (LAPACK, numpy's
OpenBLAS) inside a root-find: with 2 threads its ARL differs from 1 thread's by ~1e-9 and the
root B by 1e-8 to 1e-7 (brentq's path moves), so the same bag would give another B on a Dask
worker (its nanny starts workers with OPENBLAS_NUM_THREADS=1) than on this machine, and another
on a machine with more cores. Every design therefore runs on one BLAS thread, wherever it runs:
:func:`pin_designs` puts each root-find in this process under :func:`one_thread` (FdiSession,
the compiled swap and the Monte Carlo call it before they design; fleet runs every bag under
:func:`one_thread` too), and the design worker process starts with :data:`THREAD_ENV` at 1
(core/designer.py). Why one and not "as many as the process has": threads raised by
threadpoolctl do not give the bits of a process started on that many, one is the only count
every process can be put on. :func:`threads_text` is the count in force;
:func:`design_threads_text` the count designs run on, for threshold_cache's tag.
"""
from __future__ import annotations

import contextlib
import os
from typing import Iterator

from redundant_imu_fdi.core.design_worker import ONE_BLAS_THREAD

#: environment variables that set the thread count when BLAS loads (before threadpoolctl)
THREAD_ENV = tuple(ONE_BLAS_THREAD)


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


def pin_designs() -> None:
    """Run every threshold root-find of this process on one BLAS thread (core/threshold.py)."""
    from redundant_imu_fdi.core import threshold

    threshold.ROOT_CONTEXT = one_thread


#: design_threads_text under the pin, once found: the count threadpoolctl's limit of 1 gives
#: numpy's BLAS is a property of the library numpy loaded, fixed for the process (each reading
#: costs two scans of every loaded library, ~25 ms, and threshold_cache.save takes one per save)
_PINNED_TEXT: list[str] = []


def design_threads_text() -> str:
    """Return :func:`threads_text` as a root-find of this process sees it (its tag's count)."""
    from redundant_imu_fdi.core import threshold

    pinned = threshold.ROOT_CONTEXT is one_thread
    if pinned and _PINNED_TEXT:
        return _PINNED_TEXT[0]
    with threshold.ROOT_CONTEXT():
        text = threads_text()
    if pinned:
        _PINNED_TEXT[:] = [text]
    return text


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
