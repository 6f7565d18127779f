"""
`redundant-imu-fdi fleet PATH... --params FILE --out DIR [--workers N | --scheduler ADDRESS]`.

Every bag of a fleet through the replay pipeline; one report of the health of all IMUs.

PATH is a bag (.mcap, .db3 or a bag directory), a directory searched recursively for
bags (a directory holding metadata.yaml is one bag), or a glob ('logs/**/*.mcap',
quoted). Each bag runs through the replay's code path (cli/replay.run_replay, the same
FdiPipeline, the same summary) with the one --params; its outputs go to DIR/<name>/:
summary.json and fleet_entry.json (plus fdi.mcap, llr.png, parity.png with --full).
<name> is the bag's name without .mcap/.db3; bags of the same name get their parent
directories prefixed (vehicle_a__flight1). By default only the summary is computed
(replay --summary-only): streamed, memory does not grow with the log.

DIR/fleet.json: one entry per bag, in the order the bags were found: bag, name,
vehicle, status (ok | error), error (one line), epochs, first_stamp, last_stamp,
isolations and detections_not_isolable (the replay's schema), max_llr_fraction_of_threshold,
and per sensor (the gyros, then the accelerometers of accel_names; "kind" gyro
or accel) noise_estimate (rad/s, m/s^2 for an accelerometer: the Monitor's estimate from
the calibration; null when not estimated), noise_std (the value in use) and
max_llr_fraction_of_threshold (largest LLR / B of that sensor over the epochs, each epoch
with its own B; an accelerometer against the accelerometers' B).
DIR/fleet.md: the report, with fleet_isolations.png (isolations per vehicle and sensor),
fleet_statistic.png (largest statistic / B per sensor, log by log) and fleet_noise.png
(noise estimate per sensor against the bags' start stamps; fleet_accel_noise.png the
accelerometers'), and a watch list; --no-plots: the same report without the figures.

Vehicle: the name of the directory that holds the bag; --vehicle-from REGEX takes it
from the bag's absolute path instead (group 'vehicle' if the pattern names one, else
group 1, else the whole match; no match: the directory name).

Resumable: DIR/<name>/fleet_entry.json records the configuration digest (replay's
config_digest), the bag's fingerprint (size and mtime of each of its files: a copied or
rewritten bag is redone, an untouched one is not re-read to be hashed) and the outputs
(summary or full). A bag whose record is ok with the same three is skipped; errors are
retried. --force redoes every bag. An interrupted run (Ctrl-C, a lost cluster) writes
fleet.json (complete: false) and fleet.md with the bags done so far; the same command
then continues.

--workers N: N local processes. --scheduler ADDRESS: an existing Dask cluster
(dask.distributed); its workers must reach the bags and DIR by the same paths. Every
bag runs with one BLAS thread (redundant_imu_fdi/blas.py), so the results are the same
bits on 1 or N workers and on any cluster. A worker process that dies (a crash, killed
out of memory) is the error entry of the bag it ran; the other bags still run.

Exit status: 0 every bag ok and nothing detected; 1 every bag ok and at least one
isolated a sensor or detected a fault it could not isolate; 2 at least one bag failed
(error entry), or a bad argument / no bag found (nothing run). 2 wins over 1. 130
interrupted (what was done is kept).
"""
from __future__ import annotations

import argparse
import glob
import hashlib
import json
import os
from pathlib import Path
import re
import sys
import time
from typing import Any, Callable, Iterable

from .common import CliError, one_line, progress_bar

EXIT_OK, EXIT_DETECTED, EXIT_FAILED = 0, 1, 2
BAG_SUFFIXES = ('.mcap', '.db3')
ENTRY_FILE = 'fleet_entry.json'
RUNNING_FILE = '.fleet_running'  # in DIR/<name>/ while its bag runs (run_bag)
# a replay's full outputs, removed before a summary-only run
STALE = ('fdi.mcap', 'llr.png', 'parity.png', 'accel_llr.png')
#: what a bag's summary-only replay imports at its first use (its messages' conversions, the
#: calibration store, the node's output policy, the compiled Monitor): imported before the fork
PRELOAD = ('redundant_imu_fdi.ros.conversions', 'redundant_imu_fdi.calibration_file',
           'redundant_imu_fdi.output_policy', 'redundant_imu_fdi.fast.assembly',
           'redundant_imu_fdi.fast.monitor')
TIMING_KEYS = ('elapsed_s', 'reused')  # what differs between two runs of the same work


def add_parser(sub) -> None:
    from redundant_imu_fdi.core.methods import METHODS

    p = sub.add_parser(
        'fleet',
        help='every bag of a fleet through the replay pipeline; fleet.json + fleet.md',
        description=__doc__.strip().splitlines()[0],
        epilog=__doc__.split('\n\n', 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        'paths', nargs='+', metavar='PATH', help='a bag, a directory of bags (recursive) or a glob'
    )
    p.add_argument(
        '--params',
        required=True,
        metavar='FILE',
        help="the node's ROS 2 parameter YAML, for every bag",
    )
    p.add_argument('--out', required=True, metavar='DIR', help='output directory')
    p.add_argument('--method', choices=METHODS, help="override the parameter file's method")
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        '--workers', type=int, default=1, metavar='N', help='local worker processes (default 1)'
    )
    g.add_argument('--scheduler', default=None, metavar='ADDRESS',
                   help='address of an existing Dask scheduler (tcp://host:port)')
    p.add_argument(
        '--vehicle-from',
        default=None,
        metavar='REGEX',
        help="vehicle name from the bag's path (default: the directory holding the bag)",
    )
    p.add_argument(
        '--full', action='store_true', help="also write each bag's fdi.mcap, llr.png, parity.png"
    )
    p.add_argument(
        '--force', action='store_true', help='redo bags already done with this configuration'
    )
    p.add_argument(
        '--no-plots',
        action='store_true',
        help="fleet.md without its figures (fleet_*.png not drawn); each bag's outputs unchanged",
    )
    p.set_defaults(func=run)


# ------------------------------------------------------------------ finding the bags
def _is_bag_dir(p: Path) -> bool:
    return p.is_dir() and (p / 'metadata.yaml').is_file()


def _walk(root: Path) -> list[Path]:
    """Bags under ``root``: bag directories (not descended into) and .mcap/.db3 files."""
    found: list[Path] = []
    for dirpath, dirnames, filenames in os.walk(root):
        d = Path(dirpath)
        if _is_bag_dir(d):
            found.append(d)
            dirnames[:] = []
            continue
        dirnames.sort()
        found += [d / f for f in sorted(filenames) if Path(f).suffix.lower() in BAG_SUFFIXES]
    return found


def find_bags(paths: Iterable[str]) -> list[Path]:
    """
    Return every bag the PATHs name, absolute, each once, in the order found.

    CliError if a PATH names nothing.
    """
    out: dict[Path, None] = {}
    for text in paths:
        p = Path(text)
        if p.exists():
            matches = [p]
        elif glob.has_magic(text):
            matches = [Path(m) for m in sorted(glob.glob(text, recursive=True))]
            if not matches:
                raise CliError(f'{text}: the pattern matches nothing')
        else:
            raise CliError(f'{text}: no such file or directory')
        bags: list[Path] = []
        for m in matches:
            if m.is_dir() and not _is_bag_dir(m):
                bags += _walk(m)
            else:
                # a file named explicitly is taken as a bag (an error entry if it is not)
                bags.append(m)
        if not bags:
            raise CliError(f'{text}: no bag (.mcap, .db3 or a directory with metadata.yaml) found')
        for b in bags:
            out.setdefault(b.resolve(), None)
    return list(out)


def _stem(bag: Path) -> str:
    return bag.name[: -len(bag.suffix)] if bag.suffix.lower() in BAG_SUFFIXES else bag.name


def bag_names(bags: list[Path]) -> list[str]:
    """
    One output-directory name per bag.

    Its stem, with as many parent directory names prefixed (joined by '__') as it takes to tell
    apart bags of the same stem.
    """
    depth = [1] * len(bags)

    def name(i: int) -> str:
        parts = [*bags[i].parent.parts[1:], _stem(bags[i])]
        return '__'.join(parts[-depth[i]:])

    for _ in range(max((len(b.parts) for b in bags), default=1)):
        names = [name(i) for i in range(len(bags))]
        dup = {n for n in names if names.count(n) > 1}
        if not dup:
            return names
        for i, n in enumerate(names):
            if n in dup:
                depth[i] += 1
    names = [name(i) for i in range(len(bags))]
    return [f'{n}__{i}' if names.count(n) > 1 else n for i, n in enumerate(names)]


def vehicle_of(bag: Path, pattern: re.Pattern | None) -> str:
    """Return the vehicle a bag belongs to (see the module docstring)."""
    if pattern is not None:
        m = pattern.search(bag.as_posix())
        if m:
            if 'vehicle' in pattern.groupindex and m.group('vehicle'):
                return m.group('vehicle')
            if pattern.groups >= 1 and m.group(1):
                return m.group(1)
            return m.group(0)
    return bag.parent.name or '/'


def fingerprint(bag: Path) -> str:
    """sha256 of (relative path, size, mtime_ns) of every file of the bag."""
    p = Path(bag)
    if p.is_dir():
        files = sorted(f for f in p.rglob('*') if f.is_file())
        rows = [
            (f.relative_to(p).as_posix(), f.stat().st_size, f.stat().st_mtime_ns) for f in files
        ]
    else:
        st = p.stat()
        rows = [(p.name, st.st_size, st.st_mtime_ns)]
    return hashlib.sha256(json.dumps(rows).encode()).hexdigest()


# ------------------------------------------------------------------ one bag (runs on a worker)
def _float_or_none(x) -> float | None:
    import math

    x = float(x)
    return x if math.isfinite(x) else None


def _sensor_stats(run) -> dict[str, dict[str, Any]]:
    """Per sensor, gyros then accelerometers (noise in m/s^2 for them)."""
    import numpy as np

    pipe = run.pipeline
    out: dict[str, dict[str, Any]] = {}
    for mon, frac, kind in ((pipe.monitor, run.series.fraction_max(), 'gyro'),
                            (pipe.accel_monitor, run.series.accel_fraction_max(), 'accel')):
        if mon is None:
            continue
        names = list(mon.names)
        m = len(names)
        est = np.asarray(getattr(mon, 'noise_estimate', np.full(m, np.nan)), float).reshape(m)
        std = np.asarray(getattr(mon, 'noise_std', np.full(m, np.nan)), float).reshape(m)
        out.update({n: {'kind': kind, 'noise_estimate': _float_or_none(est[i]),
                        'noise_std': _float_or_none(std[i]),
                        'max_llr_fraction_of_threshold': _float_or_none(frac[i])}
                    for i, n in enumerate(names)})
    return out


def _write_json(path: Path, doc: Any) -> None:
    """Write then rename: a record is whole or absent (an interrupted run leaves no half)."""
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_text(json.dumps(doc, indent=1) + '\n')
    os.replace(tmp, path)


def run_bag(task: dict[str, Any]) -> dict[str, Any]:
    """
    Replay one bag into task['out']; its fleet entry (also DIR/<name>/fleet_entry.json).

    Never raises for a bad bag: the reason is the entry's error. One BLAS thread (blas.py: the
    same bits on any worker). DIR/<name>/RUNNING_FILE marks the bag while it runs: a worker
    process that dies leaves it, which tells the bag that killed it (run_tasks).
    """
    from redundant_imu_fdi.blas import one_thread

    out = Path(task['out'])
    marker = out / RUNNING_FILE
    try:
        out.mkdir(parents=True, exist_ok=True)
        marker.touch()
    except OSError:
        pass  # the entry's write says it
    try:
        with one_thread():
            return _run_bag(task)
    finally:
        marker.unlink(missing_ok=True)


def _run_bag(task: dict[str, Any]) -> dict[str, Any]:
    from .replay import config_digest, run_replay

    t0 = time.perf_counter()
    bag, out, cfg, full = Path(task['bag']), Path(task['out']), task['config'], bool(task['full'])
    entry = _entry(task, config_digest(cfg))
    try:
        entry['bag_fingerprint'] = fingerprint(bag)
        out.mkdir(parents=True, exist_ok=True)
        if not full:
            for f in STALE:
                (out / f).unlink(missing_ok=True)
        run = run_replay(bag, cfg, out, plots=full, progress=False, summary_only=not full)
        s = run.summary
        if s['data_check']['refused']:  # the data do not fit the parameters: nothing monitored
            raise CliError(s['data_check']['refused'])
        entry.update(
            status='ok',
            epochs=int(s['epochs']),
            first_stamp=s['first_stamp'],
            last_stamp=s['last_stamp'],
            isolations=s['isolations'],
            detections_not_isolable=s['detections_not_isolable'],
            max_llr_fraction_of_threshold=s['max_llr_fraction_of_threshold'],
            threshold=s['threshold'],
            rejected_samples=s['rejected_samples'],
            active_sensors_final=s['active_sensors_final'],
            accel_active_sensors_final=s['accel_active_sensors_final'],
            sensors=_sensor_stats(run),
        )
    except CliError as e:
        entry['error'] = one_line(e)
    except Exception as e:  # noqa: BLE001 - any failure of one bag is that bag's error entry
        entry['error'] = f'{type(e).__name__}: {one_line(e)}'
    entry['elapsed_s'] = time.perf_counter() - t0
    try:
        out.mkdir(parents=True, exist_ok=True)
        _write_json(out / ENTRY_FILE, entry)
    except OSError as e:
        if entry['status'] == 'ok':
            entry.update(status='error', error=f'{out / ENTRY_FILE}: cannot write ({one_line(e)})')
    return entry


def _entry(task: dict[str, Any], digest: str) -> dict[str, Any]:
    """Return a bag's entry before its run: an error with no reason yet."""
    return {
        'bag': str(task['bag']),
        'name': task['name'],
        'vehicle': task['vehicle'],
        'status': 'error',
        'error': '',
        'epochs': 0,
        'first_stamp': None,
        'last_stamp': None,
        'isolations': [],
        'detections_not_isolable': [],
        'max_llr_fraction_of_threshold': None,
        'sensors': {},
        'config_digest': digest,
        'bag_fingerprint': None,
        'outputs': 'full' if task['full'] else 'summary',
    }


def failed_entry(task: dict[str, Any], reason: str) -> dict[str, Any]:
    """Return the error entry of a bag whose worker failed outside run_bag (it died)."""
    from .replay import config_digest

    entry = _entry(task, config_digest(task['config']))
    entry.update(error=reason, elapsed_s=0.0)
    try:
        _write_json(Path(task['out']) / ENTRY_FILE, entry)
    except OSError:
        pass
    return entry


def done_entry(task: dict[str, Any]) -> dict[str, Any] | None:
    """Return the bag's record if it was done with this configuration, content and outputs."""
    from .replay import config_digest

    path = Path(task['out']) / ENTRY_FILE
    try:
        entry = json.loads(path.read_text())
        same = (entry.get('status') == 'ok' and entry.get('bag') == task['bag']
                and entry.get('config_digest') == config_digest(task['config'])
                and entry.get('outputs') == ('full' if task['full'] else 'summary')
                and entry.get('bag_fingerprint') == fingerprint(Path(task['bag'])))
    except (OSError, ValueError, AttributeError):
        return None
    if not same:
        return None
    entry.update(name=task['name'], vehicle=task['vehicle'])  # the names of this run
    return entry


# ------------------------------------------------------------------ scheduling
DIED = ('the worker process running this bag died (a crash, or killed by the OS: out of '
        'memory?)')


def run_tasks(tasks: list[dict], workers: int = 1, scheduler: str | None = None,
              on_done: Callable[[int, dict], None] | None = None) -> list[dict]:
    """
    Return the entries of ``tasks``, in task order, whatever the order they finish in.

    ``on_done(i, entry)`` as each finishes (the progress bar; what an interrupted run keeps).
    A worker that dies is that bag's error entry, and the other bags still run: with Dask the
    scheduler retries the task on other workers first (distributed.scheduler.allowed-failures);
    locally the bags that were running when the pool broke (their RUNNING_FILE left) are run
    again one at a time, and the one whose pool breaks alone gets the entry.
    """
    results: dict[int, dict] = {}

    def done(i: int, entry: dict) -> None:
        results[i] = entry
        if on_done is not None:
            on_done(i, entry)

    if scheduler is not None:
        _run_dask(tasks, scheduler, done)
    elif workers > 1:
        _run_pool(tasks, workers, done)
    else:
        for i, t in enumerate(tasks):
            done(i, run_bag(t))
    return [results[i] for i in range(len(tasks))]


def _run_dask(tasks: list[dict], scheduler: str, done: Callable[[int, dict], None]) -> None:
    from distributed import Client, as_completed

    try:
        client = Client(scheduler)
    except (OSError, ValueError) as e:  # refused, timed out, a bad address
        raise CliError(f'--scheduler {scheduler}: cannot connect ({one_line(e)})') from None
    with client:
        futures = client.map(run_bag, tasks, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in as_completed(futures):
            i = index[fut.key]
            try:
                entry = fut.result()
            except Exception as e:  # noqa: BLE001 - KilledWorker and the like: this bag's error
                entry = failed_entry(tasks[i], f'{DIED}: {type(e).__name__}: {one_line(e)}')
            done(i, entry)


def _run_pool(tasks: list[dict], workers: int, done: Callable[[int, dict], None]) -> None:
    from concurrent.futures import as_completed, ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    todo = list(range(len(tasks)))
    suspect: set[int] = set()  # running when a pool broke: run again alone
    while todo:
        alone = [i for i in todo if i in suspect]
        batch = alone[:1] or todo
        pool = ProcessPoolExecutor(max_workers=1 if alone else min(workers, len(batch)))
        broken: list[int] = []
        try:
            futures = {pool.submit(run_bag, tasks[i]): i for i in batch}
            for fut in as_completed(futures):
                i = futures[fut]
                try:
                    entry = fut.result()
                except BrokenProcessPool:
                    broken.append(i)
                    continue
                except Exception as e:  # noqa: BLE001 - e.g. an entry that cannot be pickled
                    entry = failed_entry(tasks[i], f'{type(e).__name__}: {one_line(e)}')
                todo.remove(i)
                done(i, entry)
        finally:
            pool.shutdown(wait=not broken, cancel_futures=True)
        markers = {i: Path(tasks[i]['out']) / RUNNING_FILE for i in broken}
        if alone:  # its pool broke with it alone
            for i in broken:
                todo.remove(i)
                done(i, failed_entry(tasks[i], DIED))
        else:  # no marker left (the pool broke before any bag started): every one of them
            suspect.update([i for i in broken if markers[i].exists()] or broken)
        for m in markers.values():
            m.unlink(missing_ok=True)


def exit_code(entries: list[dict]) -> int:
    if any(e['status'] != 'ok' for e in entries):
        return EXIT_FAILED
    if any(e['isolations'] or e['detections_not_isolable'] for e in entries):
        return EXIT_DETECTED
    return EXIT_OK


def fleet_document(
    entries: list[dict], cfg, args_text: str, complete: bool = True
) -> dict[str, Any]:
    from .replay import config_digest

    ok = [e for e in entries if e['status'] == 'ok']
    return {
        'command': args_text,
        'complete': complete,
        'config_digest': config_digest(cfg),
        'method': cfg.method,
        'sensors': list(cfg.sensor_names),
        'accel_sensors': list(cfg.accel_names),
        'units': {
            'noise_estimate': 'rad/s (accelerometers: m/s^2), 1 sigma per sample',
            'noise_std': 'rad/s (accelerometers: m/s^2), 1 sigma per sample',
            'stamps': 's (header stamp time)',
        },
        'exit_code': exit_code(entries),
        'counts': {
            'bags': len(entries),
            'ok': len(ok),
            'error': len(entries) - len(ok),
            'with_detections': sum(
                1 for e in ok if e['isolations'] or e['detections_not_isolable']
            ),
            'reused': sum(1 for e in entries if e.get('reused')),
        },
        'bags': entries,
    }


def _command_text(args: argparse.Namespace) -> str:
    parts = ['redundant-imu-fdi fleet', *args.paths, '--params', args.params, '--out', args.out]
    for opt in ('method', 'scheduler', 'vehicle_from'):
        if getattr(args, opt):
            parts += [f"--{opt.replace('_', '-')}", str(getattr(args, opt))]
    if args.workers != 1:
        parts += ['--workers', str(args.workers)]
    parts += [f"--{f.replace('_', '-')}" for f in ('full', 'force', 'no_plots')
              if getattr(args, f)]
    return ' '.join(parts)


def run(args: argparse.Namespace) -> int:
    from redundant_imu_fdi.blas import one_thread

    if args.workers < 1:
        raise CliError(f'--workers: must be >= 1, got {args.workers}')
    pattern = None
    if args.vehicle_from:
        try:
            pattern = re.compile(args.vehicle_from)
        except re.error as e:
            raise CliError(f'--vehicle-from: bad pattern ({one_line(e)})') from None
    with one_thread():  # every bag on one BLAS thread (blas.py), the designs here too
        return _run(args, pattern)


def _prepare(cfg, full: bool) -> None:
    """
    Do once, before the workers fork, what every bag would otherwise do again.

    The compiled kernels and the kept threshold roots loaded (fast.replay.prepare), the modules
    every bag's replay imports on its first use (PRELOAD: ~60 ms a worker), then the
    configuration's pipeline built: a bad configuration fails here, once, and its threshold design
    is known to every forked worker.
    """
    import importlib

    if not full:
        from redundant_imu_fdi.fast.replay import prepare

        prepare()
    for name in PRELOAD:
        importlib.import_module(name)
    try:
        from redundant_imu_fdi.core.pipeline import FdiPipeline

        FdiPipeline(cfg)
    except ValueError as e:
        raise CliError(f'parameters: {one_line(e)}') from None


def _run(args: argparse.Namespace, pattern: re.Pattern | None) -> int:
    from .fleet_report import write_report
    from .replay import load_config

    cfg = load_config(args.params, args.method)
    bags = find_bags(args.paths)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = bag_names(bags)
    tasks = [{'bag': str(b), 'name': n, 'vehicle': vehicle_of(b, pattern), 'out': str(out / n),
              'config': cfg, 'full': bool(args.full)} for b, n in zip(bags, names)]
    entries: list[dict | None] = [None] * len(tasks)
    if not args.force:
        for i, t in enumerate(tasks):
            e = done_entry(t)
            if e is not None:
                entries[i] = {**e, 'reused': True}
    todo = [i for i, e in enumerate(entries) if e is None]
    if todo:
        _prepare(cfg, args.full)
    bar = progress_bar(len(tasks), 'fleet', 'bag')
    bar.update(len(tasks) - len(todo))
    text = _command_text(args)

    def on_done(k: int, entry: dict) -> None:
        entries[todo[k]] = {**entry, 'reused': False}
        bar.update(1)

    t0 = time.perf_counter()
    try:
        run_tasks([tasks[i] for i in todo], args.workers, args.scheduler, on_done)
    except BaseException:  # interrupted, or the cluster lost: what is done is kept
        bar.close()
        finished = [e for e in entries if e is not None]
        doc = fleet_document(finished, cfg, text, complete=False)
        doc['wall_s'] = time.perf_counter() - t0
        _write_json(out / 'fleet.json', doc)
        write_report(out, doc, plots=not args.no_plots)
        print(f'{len(finished)} of {len(tasks)} bags done; wrote {out}/fleet.json, fleet.md '
              '(incomplete: run the same command again to continue)', file=sys.stderr)
        raise
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    doc = fleet_document(entries, cfg, text)
    doc['wall_s'] = wall
    _write_json(out / 'fleet.json', doc)
    write_report(out, doc, plots=not args.no_plots)
    c = doc['counts']
    epochs = sum(e['epochs'] for e in entries if not e.get('reused'))
    print(
        f"{c['bags']} bags: {c['ok']} ok, {c['error']} failed, {c['with_detections']} with "
        f"detections, {c['reused']} already done; {epochs} epochs in {wall:.1f} s; wrote "
        f'{out}/fleet.json, fleet.md'
    )
    for e in entries:
        if e['status'] != 'ok':
            print(f"  error {e['name']}: {e['error']}", file=sys.stderr)
    return doc['exit_code']
