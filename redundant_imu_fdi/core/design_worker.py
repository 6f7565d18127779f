"""
The threshold designer's worker process: ``python -m redundant_imu_fdi.core.design_worker``.

One JSON object a line on stdin: {"id", "key", "known"}, the design key of core/designer.py
(axes as hex) and the roots already known to the caller ([[alpha, target, B], ...]); one line
back on stdout per job: {"id", "b", "roots"} (the design's roots, the same form) or {"id",
"error"}. Floats cross as JSON (Python's repr: exact). A process of its own, started with a
plain command (no multiprocessing: a spawned child would import the caller's main module), so
the design's numpy never holds the data path's GIL. Ends at the end of stdin. Started with BLAS
on one thread (:data:`ONE_BLAS_THREAD`).

Its CPU priority (:func:`idle_priority`): SCHED_IDLE where the kernel has it, else nice 19. At
nice 19 the scheduler still lets a running worker finish its slice (a few ms) before the waking
data path gets the core: on a loaded 2-core machine that was the node's latency. A SCHED_IDLE
task is preempted at once by any ordinary one, so the worker runs on idle CPU only. It stays in
its caller's session: with the kernel's autogroups a session of its own would compete with the
node as an equal. With the argument ``--same-priority`` it keeps its caller's priority (a caller
that waits on its designs: ThresholdDesigner's ``idle_worker=False``). With
``--after-design=module:function`` it calls that function after each reply (the node's
threshold-cache save, which merges this process's roots into the file: ms of CPU that held the
node's GIL when the node saved; a failure is ignored, the save is best effort).
"""
from __future__ import annotations

import json
import os
import sys
import threading
import time

#: the argument that keeps the caller's priority instead of :func:`idle_priority`
SAME_PRIORITY = '--same-priority'
#: the worker's niceness (19: lowest priority) under SCHED_IDLE or where it is missing
WORKER_NICE = 19
#: the argument's prefix naming the function called after each reply ("module:function")
AFTER_DESIGN = '--after-design='
#: the worker's environment for BLAS: one thread, read when BLAS loads. The chain's LAPACK solve
#: gives other last bits of B on more threads; on one the worker's B is the same on any machine
#: (and is the B of a process whose root-finds are pinned to one: redundant_imu_fdi/blas.py)
ONE_BLAS_THREAD = {'OPENBLAS_NUM_THREADS': '1', 'OMP_NUM_THREADS': '1', 'MKL_NUM_THREADS': '1'}


def idle_priority() -> str:
    """Put this process on idle CPU only; return the policy it got ("idle", "nice 19", "")."""
    got = ''
    try:
        os.nice(WORKER_NICE)
        got = f'nice {WORKER_NICE}'
    except (AttributeError, OSError):
        pass
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
        got = 'idle'
    except (AttributeError, OSError):
        pass
    return got


def encode_key(key: tuple) -> list:
    """Return a design key (core/designer.design_key) as JSON values."""
    ratio, axes, m, noise, rate, mtbf = key
    return [ratio, axes.hex(), m, list(noise), rate, mtbf]


def decode_key(data: list) -> tuple:
    """Invert :func:`encode_key`."""
    ratio, axes, m, noise, rate, mtbf = data
    return (float(ratio), bytes.fromhex(axes), int(m), tuple(float(v) for v in noise),
            float(rate), float(mtbf))


def roots_list(roots: dict) -> list:
    """Return {(alpha, target): B} as [[alpha, target, B], ...]."""
    return [[a, t, b] for (a, t), b in roots.items()]


def roots_dict(data: list) -> dict:
    """Invert :func:`roots_list`."""
    return {(float(a), float(t)): float(b) for a, t, b in data}


def _watch(parent: int) -> None:
    """End the process within a second of its caller's end, even inside a design."""
    while True:
        time.sleep(1.0)
        if os.getppid() != parent:
            os._exit(0)


def main(argv: list[str] | None = None) -> int:
    """Serve design jobs until stdin ends."""
    # the idle CPU only: a design never takes a core from the data path; before numpy's import,
    # so the threads its BLAS starts inherit the policy (Linux: per thread)
    args = sys.argv[1:] if argv is None else argv
    if SAME_PRIORITY not in args:
        idle_priority()
    from .designer import design_job

    after = _after_design(args)

    out = sys.stdout
    parent = os.getppid()
    threading.Thread(target=_watch, args=(parent,), daemon=True).start()
    for line in sys.stdin:
        if os.getppid() != parent:
            return 0  # the caller is gone: the jobs still in the pipe are nobody's
        if not line.strip():
            continue
        job = json.loads(line)
        try:
            b, roots = design_job(decode_key(job['key']), roots_dict(job['known']))
            reply = {'id': job['id'], 'b': b, 'roots': roots_list(roots)}
        except Exception as e:  # noqa: BLE001 - the caller's Monitor meets the error itself
            reply = {'id': job['id'], 'error': f'{type(e).__name__}: {e}'}
        out.write(json.dumps(reply) + '\n')
        out.flush()
        if after is not None and 'b' in reply:
            try:
                after()
            except Exception:  # noqa: BLE001 - best effort (the caller's cache save)
                pass
    return 0


def _after_design(args: list[str]):
    """Return the function ``--after-design=module:function`` names, or None."""
    import importlib

    for a in args:
        if a.startswith(AFTER_DESIGN):
            module, _, name = a[len(AFTER_DESIGN):].partition(':')
            return getattr(importlib.import_module(module), name)
    return None


if __name__ == '__main__':
    sys.exit(main())
