"""
The threshold designer's worker process: ``python -m redundant_imu_fdi.core.design_worker``.

One JSON object a line on stdin: {"id", "key", "known"}, the design key of core/designer.py
(axes as hex) and the roots already known to the caller ([[alpha, target, B], ...]); one line
back on stdout per job: {"id", "b", "roots"} (the design's roots, the same form) or {"id",
"error"}. Floats cross as JSON (Python's repr: exact). A process of its own, started with a
plain command (no multiprocessing: a spawned child would import the caller's main module), so
the design's numpy never holds the data path's GIL; it runs at the lowest CPU priority. Ends at
the end of stdin.
"""
from __future__ import annotations

import json
import os
import sys
import threading
import time

#: the worker's niceness (19: lowest priority); it holds no lock the data path waits on
WORKER_NICE = 19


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


def main() -> int:
    """Serve design jobs until stdin ends."""
    from .designer import design_job

    try:  # the idle CPU only: a design never takes a core from the data path
        os.nice(WORKER_NICE)
    except (AttributeError, OSError):
        pass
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
    return 0


if __name__ == '__main__':
    sys.exit(main())
