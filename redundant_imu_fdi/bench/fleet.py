"""
Fleet and summary-only figures.

`replay --summary-only` throughput, `fleet` scaling from 1 to 2 local workers, and the peak
resident memory of a replay against the log's length (summary-only and the full replay with
--no-plots stream; only the plots need the per-epoch series kept).

Bags are the replay bench's (bench/replay.make_bag: 50 Hz, six gyros, one bias fault),
and for the fleet's flight logs (600 s at 200 Hz) and the one-hour 1 kHz log
bench/bigbag.py's. Throughput is epochs / the replay's own elapsed time (bag reading
included, after set-up), as replay's summary reports it, each run a fresh process; fleet
scaling is the phase that runs the bags and the whole command, 1 and 2 workers in the
order 1 2 2 1; memory is the peak RSS (VmHWM) of a child process running the CLI.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time

from redundant_imu_fdi.bench.replay import make_bag


def _cli(
    args: list[str], env: dict | None = None, timeout: float = 3600
) -> tuple[float, subprocess.CompletedProcess]:
    """
    Run `redundant-imu-fdi ARGS` in a fresh process; return its wall time.

    Imports, numba's cache and threshold roots are loaded as a user's command loads them.
    """
    t0 = time.perf_counter()
    p = subprocess.run(
        [sys.executable, '-m', 'redundant_imu_fdi.cli.main', *args],
        capture_output=True,
        text=True,
        env={**os.environ, **(env or {})},
        timeout=timeout,
    )
    return time.perf_counter() - t0, p


def _cli_here(
    args: list[str], env: dict | None = None
) -> tuple[float, subprocess.CompletedProcess]:
    """
    Run `redundant-imu-fdi ARGS` in this process, as :func:`_cli` in a fresh one.

    The quick bench's runs whose figure is the command's own (epochs/s after set-up), not a
    fresh process's start: the same code path without the ~4-5 s of CPU of a process's imports
    and numba's kernel load. ``env`` is set for the run (the compiled path's switch read again:
    fast.reset), its stderr captured.
    """
    import contextlib
    import io

    from redundant_imu_fdi import fast
    from redundant_imu_fdi.cli.main import main

    saved = {k: os.environ.get(k) for k in env or {}}
    os.environ.update(env or {})
    fast.reset()
    err = io.StringIO()
    t0 = time.perf_counter()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = main(list(args))
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        fast.reset()
    return time.perf_counter() - t0, subprocess.CompletedProcess(args, rc or 0, '', err.getvalue())


def summary_only_throughput(duration: float = 600.0, workdir: str | None = None,
                            in_process: bool = False) -> dict:
    """
    Measure epochs/s of `replay BAG --summary-only` on a ``duration`` s bag.

    Each run is a fresh process with its own threshold-root cache (threshold_cache):
    "cold" is the first run of this configuration (its threshold designs computed, ~1-3
    s), "warm" the next (the designs read back), "reference" the pure-Python path (numba
    off) after them. epochs/s is the replay's own (after set-up, bag reading included);
    set-up (imports not counted, numba's cache, the typestore) and the wall are reported.
    ``in_process``: the warm and reference runs in this process (:func:`_cli_here`; the quick
    bench: the warm set-up figure is then without the kernels' load); the cold run is a fresh
    process's first run of the configuration either way.
    """
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        bag = make_bag(Path(tmp) / 'bench.mcap', duration)
        env = {'XDG_CACHE_HOME': str(Path(tmp) / 'cache')}
        runs = {}
        for name in ('cold', 'warm', 'reference'):
            out = Path(tmp) / name
            extra = {'REDUNDANT_IMU_FDI_NO_NUMBA': '1'} if name == 'reference' else {}
            run = _cli_here if in_process and name != 'cold' else _cli
            wall, p = run(
                ['replay', str(bag), '--out', str(out), '--summary-only'], {**env, **extra}
            )
            if p.returncode != 0:
                raise RuntimeError(
                    f'replay --summary-only exited {p.returncode}: {p.stderr[-500:]}'
                )
            s = json.loads((out / 'summary.json').read_text())
            runs[name] = {
                'epochs': s['epochs'],
                'elapsed_s': s['elapsed_s'],
                'setup_s': s['setup_s'],
                'wall_s': wall,
                'epochs_per_s': s['epochs_per_second'],
                'compiled': 'pure-Python reference path' not in p.stderr,
            }
    w = runs['warm']
    return {
        'bag_duration_s': duration,
        'epochs': w['epochs'],
        'elapsed_s': w['elapsed_s'],
        'wall_s': w['wall_s'],
        'epochs_per_s': w['epochs_per_s'],
        'cold_epochs_per_s': runs['cold']['epochs_per_s'],
        'reference_epochs_per_s': runs['reference']['epochs_per_s'],
        'runs': runs,
        'command': f'redundant-imu-fdi replay BAG({duration:g} s, 50 Hz, 6 gyros) --out DIR '
                   '--summary-only, ' + ('the cold run a fresh process, the others in this one'
                                         if in_process else 'a fresh process per run'),
    }


def layout_throughput(duration: float = 600.0, workdir: str | None = None,
                      warm_up: bool = True, fresh_cache: bool = True,
                      in_process: bool = False) -> dict:
    """
    Measure `replay BAG --summary-only` on one bag as a .mcap file and as a rosbag2 directory.

    The directory (metadata.yaml beside its .mcap) is the layout ``ros2 bag record`` writes; the
    same samples (make_bag is seeded). Each a fresh process, the threshold roots of a first run
    (not timed; ``warm_up`` False: none, the file's run designs them) read back; epochs/s is the
    replay's own. ``fresh_cache`` False: the runs read and add to this environment's threshold
    cache (XDG_CACHE_HOME, as any command run here does) instead of an empty one of their own.
    ``in_process``: the runs in this process (:func:`_cli_here`; the quick bench: the figures
    are epochs/s after set-up, which a fresh process's start does not enter).
    """
    run = _cli_here if in_process else _cli
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        bags = {'file': make_bag(Path(tmp) / 'bench.mcap', duration),
                'directory': make_bag(Path(tmp) / 'bench_dir', duration)}
        env = {'XDG_CACHE_HOME': str(Path(tmp) / 'cache')} if fresh_cache else {}
        runs = {}
        for name in ('warm-up', 'file', 'directory')[0 if warm_up else 1:]:
            bag = bags['file' if name == 'warm-up' else name]
            out = Path(tmp) / name
            _, p = run(['replay', str(bag), '--out', str(out), '--summary-only'], env)
            if p.returncode != 0:
                raise RuntimeError(
                    f'replay --summary-only exited {p.returncode}: {p.stderr[-500:]}'
                )
            s = json.loads((out / 'summary.json').read_text())
            runs[name] = {'epochs': s['epochs'], 'epochs_per_s': s['epochs_per_second']}
    return {
        'bag_duration_s': duration,
        'file_epochs_per_s': runs['file']['epochs_per_s'],
        'directory_epochs_per_s': runs['directory']['epochs_per_s'],
        'runs': runs,
        'command': f'redundant-imu-fdi replay BAG({duration:g} s, 50 Hz, 6 gyros; a .mcap file, '
                   'then a rosbag2 directory) --out DIR --summary-only',
    }


def fleet_scaling(n_bags: int = 8, duration: float = 600.0, workdir: str | None = None,
                  order: tuple[int, ...] = (1, 2, 2, 1), rate: float = 200.0,
                  small: tuple[int, float] | None = (8, 120.0),
                  control_n: int = 2_000_000, warm_up: bool = True, plots: bool = True,
                  fresh_cache: bool = True) -> dict:
    """
    Time `fleet` over ``n_bags`` flight logs with --workers 1 and --workers 2.

    The fleet: ``n_bags`` copies of one nominal six-gyro log of ``duration`` s at ``rate`` Hz
    (bench/bigbag.py, written once), half under each of two vehicles; ``small`` (bags, s) adds the
    earlier row, copies of bench/replay.make_bag's 50 Hz bag with its bias fault, where the fixed
    costs weigh more. Each run is a fresh process, in the order ``order``, 1 2 2 1 by default (the
    machine is shared: its load moves between runs, so the ratio is taken within the one
    sequence, pooled). "bags" is the phase that runs the bags (fleet.json wall_s), "command" the
    whole command (imports, set-up, the report and its plots: the same serial work for 1 and 2
    workers). The threshold roots are designed once beforehand (a fleet run over one bag, on one
    BLAS thread as every fleet run), as after any earlier run (``warm_up`` False: not, the first
    timed run designs them). The control (machine_parallelism,
    before and after, the same minutes, ``control_n`` loop steps per job) says what speed-up the
    machine gave a second process then.
    Fixed costs (1 worker, the mean over its runs): per command, the wall minus the bag phase;
    per bag, its fleet time outside the replay's epochs (set-up, fingerprint, outputs).
    ``plots`` False: the fleet runs with --no-plots (fleet.md without its figures; the bag phase
    is the same, the whole command and its fixed cost lose the plots and matplotlib's import).
    ``fresh_cache`` False: the runs read and add to this environment's threshold cache
    (XDG_CACHE_HOME) instead of an empty one of their own.
    """
    from redundant_imu_fdi.bench.bigbag import params_file, write_imu_log

    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        tmp = Path(tmp)
        env = {'XDG_CACHE_HOME': str(tmp / 'cache')} if fresh_cache else {}
        t0 = time.perf_counter()
        first = write_imu_log(tmp / 'log.mcap', duration, rate)
        write_s = time.perf_counter() - t0
        fleets = [('flight', _copies(first, tmp / 'flights', n_bags),
                   str(params_file(tmp / 'flights.yaml', rate)))]
        if small:
            bag = make_bag(tmp / 'small.mcap', small[1], seed=11)
            fleets.append(('small', _copies(bag, tmp / 'small', small[0]), _params(tmp)))
        for name, root, params in fleets if warm_up else ():  # the roots, as a run left them
            _cli(['fleet', str(next(root.rglob('*.mcap'))), '--params', params, '--out',
                  str(tmp / f'warm_{name}')], env)
        load0 = os.getloadavg()[0]
        control = machine_parallelism(control_n)
        extra = [] if plots else ['--no-plots']
        rows = {name: _scaling(root, params, order, env, tmp / name, extra)
                for name, root, params in fleets}
        control2 = machine_parallelism(control_n)
        load1 = os.getloadavg()[0]
    machine = (control['speedup'] + control2['speedup']) / 2
    extra_text = ''.join(' ' + a for a in extra)
    r = rows['flight']
    out = {
        **r,
        'bags': n_bags,
        'bag_duration_s': duration,
        'rate_hz': rate,
        'bag_write_s': write_s,
        'order': list(order),
        'machine_speedup': machine,
        'machine_control': [control, control2],
        'load_average_1min': [load0, load1],
        'plots': plots,
        'command': f'redundant-imu-fdi fleet DIR({n_bags} logs of {duration:g} s at {rate:g} Hz, '
                   f'6 gyros) --params P --out OUT --workers 1 | 2{extra_text} (order '
                   f"{' '.join(map(str, order))}, fresh processes)",
    }
    if small:
        out['small'] = {
            **rows['small'], 'bags': small[0], 'bag_duration_s': small[1], 'rate_hz': 50.0,
            'command': f'redundant-imu-fdi fleet DIR({small[0]} bags of {small[1]:g} s at 50 '
                       f'Hz, 6 gyros) --params P --out OUT --workers 1 | 2{extra_text} (order '
                       f"{' '.join(map(str, order))}, fresh processes)",
        }
    return out


def _copies(bag: Path, root: Path, n: int) -> Path:
    """``n`` copies of ``bag`` under root/veh_0 and root/veh_1 (a fleet of two vehicles)."""
    for k in range(n):
        dst = root / f'veh_{k % 2}' / f'log_{k}.mcap'
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(bag, dst)
    return root


def _scaling(root: Path, params: str, order: tuple[int, ...], env: dict, tmp: Path,
             extra: list[str]) -> dict:
    """Fleet runs over ``root`` in ``order``: walls, bag phases, their ratios, fixed costs."""
    walls: dict[int, list[float]] = {1: [], 2: []}
    phases: dict[int, list[float]] = {1: [], 2: []}
    per_bag: list[float] = []
    epochs = 0
    for k, workers in enumerate(order):
        out = tmp / f'out{k}'
        wall, p = _cli(['fleet', str(root), '--params', params, '--out', str(out), '--workers',
                        str(workers), *extra], env)
        if p.returncode not in (0, 1):
            raise RuntimeError(
                f'fleet --workers {workers} exited {p.returncode}: {p.stderr[-500:]}'
            )
        doc = json.loads((out / 'fleet.json').read_text())
        walls[workers].append(wall)
        phases[workers].append(doc['wall_s'])
        epochs = sum(e['epochs'] for e in doc['bags'])
        if workers == 1:
            for e in doc['bags']:
                s = json.loads((out / e['name'] / 'summary.json').read_text())
                per_bag.append(e['elapsed_s'] - s['elapsed_s'])
    one = [w - b for w, b in zip(walls[1], phases[1])]
    return {
        'epochs': epochs,
        'wall_1_s': walls[1],
        'wall_2_s': walls[2],
        'bags_1_s': phases[1],
        'bags_2_s': phases[2],
        'speedup': sum(phases[1]) / sum(phases[2]),
        'speedup_command': sum(walls[1]) / sum(walls[2]),
        'epochs_per_s_1': epochs * len(phases[1]) / sum(phases[1]),
        'fixed_per_command_s': sum(one) / len(one),
        'fixed_per_bag_s': sum(per_bag) / len(per_bag),
    }


def _burn(n: int) -> int:
    s = 0
    for i in range(n):
        s += i * i
    return s


def machine_parallelism(n: int = 2_000_000, jobs: int = 4) -> dict:
    """
    Return the control of the fleet figure.

    A CPU-bound job (a Python loop) run ``jobs`` times in one process and in a pool of 2, in the
    order 1 2 2 1: the speed-up the machine gives a second process right now (2 on an idle 2-core
    machine; less when other tenants take the second core).
    """
    from concurrent.futures import ProcessPoolExecutor

    times: dict[int, list[float]] = {1: [], 2: []}
    with ProcessPoolExecutor(max_workers=2) as pool:
        list(pool.map(_burn, [1, 1]))  # workers started
        for workers in (1, 2, 2, 1):
            t0 = time.perf_counter()
            if workers == 1:
                for _ in range(jobs):
                    _burn(n)
            else:
                list(pool.map(_burn, [n] * jobs))
            times[workers].append(time.perf_counter() - t0)
    return {'serial_s': times[1], 'pool2_s': times[2], 'speedup': sum(times[1]) / sum(times[2])}


def _params(tmp: Path) -> str:
    p = tmp / 'defaults.yaml'
    if not p.exists():
        p.write_text('/**:\n  ros__parameters:\n    method: advanced\n')
    return str(p)


def replay_peak_rss(durations: tuple[float, ...] = (600.0, 1800.0), summary_only: bool = True,
                    workdir: str | None = None, one_child: bool = False) -> dict:
    """
    Peak RSS (MB) of `replay BAG [--summary-only]` in a child process, per bag length.

    ``one_child``: one child replays the bags in turn, its peak reset to its resident size
    before each (the quick bench: one process start instead of one per bag; each peak then
    includes what the earlier replays left resident, so it is an upper bound, not the figure).
    """
    rows = []
    mode = '--summary-only' if summary_only else '--no-plots'
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        jobs = [[str(make_bag(Path(tmp) / f'b{d:g}.mcap', d)), str(Path(tmp) / f'o{d:g}'), mode]
                for d in durations]
        for group in [jobs] if one_child else [[j] for j in jobs]:
            argv = [sys.executable, '-c', _CHILD, json.dumps(group)]
            p = subprocess.run(argv, capture_output=True, text=True, timeout=3600)
            if p.returncode != 0:
                raise RuntimeError(f'replay child exited {p.returncode}: {p.stderr[-500:]}')
            for line in _child_rows(p.stdout):
                r = json.loads(line)
                rows.append({'bag_duration_s': durations[len(rows)], 'epochs': r['epochs'],
                             'peak_rss_mb': r['peak_rss_mb']})
            for j in group:
                Path(j[0]).unlink()
    where = 'one child process' if one_child and len(jobs) > 1 else 'child process'
    return {'rows': rows, 'summary_only': summary_only,
            'growth_mb_per_million_epochs': _slope(rows),
            'command': f'redundant-imu-fdi replay BAG --out DIR {mode} ({where}, peak RSS)'}


def long_log_peak_rss(
    duration: float = 3600.0, rate: float = 1000.0, workdir: str | None = None
) -> dict:
    """
    Measure the peak RSS (MB) and epochs/s of `replay BAG --summary-only`.

    In a child process, on a nominal six-gyro log of ``duration`` s at ``rate`` Hz
    (bench/bigbag.py).
    """
    from redundant_imu_fdi.bench.bigbag import params_file, write_imu_log

    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        t0 = time.perf_counter()
        bag = write_imu_log(Path(tmp) / 'long.mcap', duration, rate)
        write_s = time.perf_counter() - t0
        size = bag.stat().st_size
        params = params_file(Path(tmp) / 'params.yaml', rate)
        argv = [
            sys.executable,
            '-c',
            _CHILD,
            json.dumps([[str(bag), str(Path(tmp) / 'out'), '--summary-only', '--params',
                         str(params)]]),
        ]
        t0 = time.perf_counter()
        p = subprocess.run(argv, capture_output=True, text=True, timeout=7200)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            raise RuntimeError(f'replay child exited {p.returncode}: {p.stderr[-500:]}')
        (r,) = map(json.loads, _child_rows(p.stdout))
        s = json.loads((Path(tmp) / 'out' / 'summary.json').read_text())
    return {
        'duration_s': duration,
        'rate_hz': rate,
        'epochs': r['epochs'],
        'peak_rss_mb': r['peak_rss_mb'],
        'bag_mb': size / 1e6,
        'bag_write_s': write_s,
        'wall_s': wall,
        'epochs_per_s': s['epochs_per_second'],
        'isolations': len(s['isolations']),
        'command': f'redundant-imu-fdi replay BAG({duration:g} s, {rate:g} Hz, 6 gyros, '
                   'bench.bigbag) --out DIR '
        f'--summary-only --params P (child process, peak RSS)',
    }


def _slope(rows: list[dict]) -> float:
    if len(rows) < 2 or rows[-1]['epochs'] == rows[0]['epochs']:
        return float('nan')
    return (
        (rows[-1]['peak_rss_mb'] - rows[0]['peak_rss_mb'])
        / (rows[-1]['epochs'] - rows[0]['epochs'])
        * 1e6
    )


def _child_rows(stdout: str) -> list[str]:
    """Return the child's rows (one JSON object per run), among what the replays printed."""
    return [ln[len(_ROW):] for ln in stdout.splitlines() if ln.startswith(_ROW)]


#: the prefix of the child's rows
_ROW = 'peak-rss-row '
# The child: run the CLI's replay of each [bag, out, *opts] of its JSON list, print per run the
# epochs and its own peak RSS. VmHWM (Linux) is the peak of this process image (ru_maxrss would
# carry the forking parent's RSS across exec); before each run after the first it is reset to
# the resident size (clear_refs 5, Linux 4.0).
_CHILD = """
import json, resource, sys
from pathlib import Path
from redundant_imu_fdi.cli.main import main
for k, (bag, out, *opts) in enumerate(json.loads(sys.argv[1])):
    if k:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    rc = main(["replay", bag, "--out", out, *opts])
    s = json.loads((Path(out) / "summary.json").read_text())
    try:
        hwm = next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM:"))
    except OSError:
        hwm = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    row = {"rc": rc, "epochs": s["epochs"], "peak_rss_mb": hwm / 1024.0}
    print("%s" + json.dumps(row), flush=True)
""" % _ROW
