#!/usr/bin/env python3
"""
The CPU one fdi_node start costs, and its parts (run after ``source scripts/env.sh``).

    python scripts/node_start_cpu.py [--runs N] [--params FILE]

Each part is a fresh process, measured by the CPU (user + sys) of the children it adds
(getrusage RUSAGE_CHILDREN: a process and the children it waited for, so a node's design worker
is in its figure): the interpreter alone, the node's imports, the imports plus the compiled
kernels' load (numba's cache), the design worker's start (imports, its first line read), and a
whole node start: configure and activate (config/redundant_imu_fdi.yaml, autostart), one second
of idle spinning (discovery; ``--hold`` s), SIGINT, exit. The node's design worker runs on idle
CPU only: on a loaded machine it may not have run its imports within a short hold, so hold long
enough (10 s) to see its cost. CPU, not wall: the figure holds on a loaded machine. The median
of ``--runs`` runs each; ``--node-only`` skips the parts.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import resource
import signal
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
PARTS = {
    'interpreter': [PY, '-c', 'pass'],
    'node imports': [PY, '-c', 'import redundant_imu_fdi.ros.fdi_node'],
    'node imports + kernels': [PY, '-c', 'import redundant_imu_fdi.ros.fdi_node\n'
                               'from redundant_imu_fdi.fast.swap import prepare_kernels\n'
                               'prepare_kernels()'],
    'design worker': [PY, '-m', 'redundant_imu_fdi.core.design_worker', '--same-priority'],
}


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _part(argv: list[str], env: dict[str, str]) -> float:
    before = _children_cpu()
    subprocess.run(argv, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                   check=True, timeout=120)
    return _children_cpu() - before


def _proc_cpu(pid: int) -> float:
    """CPU (user + sys, s) process ``pid`` used so far (/proc/PID/stat; 0 once it is gone)."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _node(params: Path, env: dict[str, str], log: Path, hold: float) -> tuple[float, float]:
    """
    One node start to active, ``hold`` s of spinning, SIGINT; (node CPU, design worker CPU).

    The worker's read from /proc before the SIGINT (-1: no worker): a worker that outlives its
    node (it ends within a second, design_worker._watch) is reaped by init, not counted in the
    node's children.
    """
    before = _children_cpu()
    with log.open('wb') as out:
        proc = subprocess.Popen([str(Path(PY).parent / 'fdi_node'), '--ros-args',
                                 '--params-file', str(params)], env=env, stdout=out,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        end = time.monotonic() + 60.0
        while 'configured:' not in log.read_text(errors='replace'):
            if proc.poll() is not None or time.monotonic() > end:
                proc.kill()
                raise SystemExit(f'fdi_node did not configure:\n{log.read_text()}')
            time.sleep(0.05)
        time.sleep(hold)
        found = subprocess.run(['pgrep', '-P', str(proc.pid), '-f', 'design_worker'],
                               capture_output=True, text=True).stdout.split()
        worker = sum(_proc_cpu(int(pid)) for pid in found) if found else -1.0
        proc.send_signal(signal.SIGINT)
        proc.wait(30)
    return _children_cpu() - before, worker


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--runs', type=int, default=3)
    p.add_argument('--hold', type=float, default=10.0, help='s the node runs once configured')
    p.add_argument('--node-only', action='store_true', help='only the whole node start')
    p.add_argument('--params', type=Path, default=ROOT / 'config' / 'redundant_imu_fdi.yaml')
    a = p.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix='node_start_cpu_'))
    env = dict(os.environ, HOME=str(tmp), XDG_CACHE_HOME=str(tmp / 'cache'),
               PYTHONUNBUFFERED='1')
    for name, cmd in ({} if a.node_only else PARTS).items():
        cpu = statistics.median(_part(cmd, env) for _ in range(a.runs))
        print(f'{name:<24} {cpu:6.3f} s CPU')
    runs = [_node(a.params, env, tmp / f'node{k}.log', a.hold) for k in range(a.runs)]
    print(f"{'node start (whole)':<24} {statistics.median(c for c, _ in runs):6.3f} s CPU "
          f'(runs: {", ".join(f"{c:.3f}" for c, _ in runs)}), its design worker: '
          + ', '.join('none' if w < 0 else f'{w:.3f} s' for _, w in runs))
    return 0


if __name__ == '__main__':
    sys.exit(main())
