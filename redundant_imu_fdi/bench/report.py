"""
`make bench`.

Every benchmark figure in one table, written as docs/bench.json and docs/bench.md, each figure
with the command that produced it.

    python -m redundant_imu_fdi.bench.report --out docs [--quick] [--skip-dds]

--quick runs every section at small sizes (seconds; what test_bench.py exercises);
--skip-dds leaves out the node-over-DDS sections (dds_load: the 1000 and 200 Hz runs
again with a one-core busy loop beside the node, started and stopped by the bench);
--only core,fleet re-runs those sections and keeps the other figures of OUT/bench.json
(the report then lists every run, and each figure its command and date).
Figures that are compared (two-stage vs augmented KF, FDI node vs relay) are measured in
the same run, interleaved or back to back, so their ratio holds on a noisy machine.
Targets are reported, never asserted.
"""
from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import sys
import time
import traceback
from typing import Any, Callable

from redundant_imu_fdi import dds_loopback
from redundant_imu_fdi.bench.machine import machine

SIZES = {
    'full': {
        'monitor_epochs': 20_000,
        'kf_steps': 5_000,
        'replay_s': 600.0,
        'soak_h': 6.0,
        'dds_s': 60.0,
        'dds_warmup': 5.0,
        'dds_cal': 3.0,
        'faults_s': 20.0,
        'transition_s': 17.0,
        'memory_s': 600.0,
        'fleet_bags': 8,
        'fleet_s': 600.0,
        'fleet_rate': 200.0,
        'fleet_small': (8, 120.0),
        'fleet_order': (1, 2, 2, 1),
        'warm_up': True,
        'fleet_plots': True,
        'fresh_cache': True,
        'control_n': 2_000_000,
        'rss_s': (2_000.0, 20_000.0),
        'long_log': (3600.0, 1000.0),
        'in_process': False,
    },
    # Each section's code path once, not its figures (the test suite's run, test_bench.py):
    # replay_s 40 s is the default 30 s calibration, then monitoring with make_bag's bias at
    # 35 s (both modes, an isolation); the fleet runs 1 and 2 workers once each over two logs,
    # without the small-bag fleet (the same fleet_scaling code over make_bag's bags, which the
    # replay and fleet sections run) and without the warm-up runs that only fill the threshold
    # cache before a timed run (the timed run is the same command; its first run designs);
    # the fleet runs with --no-plots (the report's figures are test_fleet's: the section's path
    # is the scaling runs and their timing, the same with or without the figures); the layout
    # and fleet runs use this environment's threshold cache (the test suite's seeded one, where
    # the warm-up's roots are), not an empty one: the summary-only section's cold run still
    # designs in a fresh process, the path those runs would repeat. in_process: the runs whose
    # figures are a command's own epochs/s after set-up run in the report's process (the layout
    # runs, summary-only's warm and reference runs: a process start, ~4-5 s of CPU of imports
    # and kernel load each, is no part of those figures), and the peak-RSS runs of one mode
    # share one child process (peak reset before each run). Fresh processes remain where the
    # figure is a process's: summary-only's cold run (a first run's designs in a new process),
    # the fleet commands (they fork their workers; the whole command's wall is a figure), the
    # long log's peak RSS and one child per replay mode (a peak is a process image's).
    'quick': {
        'monitor_epochs': 1_000,
        'kf_steps': 300,
        'replay_s': 40.0,
        'soak_h': 0.02,
        'dds_s': 2.0,
        'dds_warmup': 2.0,
        'dds_cal': 1.0,
        'faults_s': 4.0,
        'transition_s': 6.0,
        'memory_s': 3.0,
        'fleet_bags': 2,
        'fleet_s': 40.0,
        'fleet_rate': 200.0,
        'fleet_small': None,
        'fleet_order': (1, 2),
        'warm_up': False,
        'fleet_plots': False,
        'fresh_cache': False,
        'control_n': 200_000,
        'rss_s': (40.0, 80.0),
        'long_log': (40.0, 1000.0),
        'in_process': True,
    },
}
DDS_RATES = (50.0, 200.0, 1000.0)
#: Rates of the runs under a competing load of LOAD_CORES busy-loop cores.
LOADED_RATES = (1000.0, 200.0)
LOAD_CORES = 1


class Report:
    def __init__(self, argv: list[str]) -> None:
        self.command = 'python -m redundant_imu_fdi.bench.report ' + ' '.join(argv)
        self.date = time.strftime('%Y-%m-%d %H:%M:%S %Z')
        self.figures: list[dict[str, Any]] = []
        self.details: dict[str, Any] = {}
        self.errors: dict[str, str] = {}

    def add(self, section: str, name: str, value: float, unit: str, command: str,
            target: str = '', ok: bool | None = None) -> None:
        self.figures.append({'section': section, 'name': name, 'value': float(value), 'unit': unit,
                             'target': target, 'ok': ok, 'command': command, 'date': self.date})

    def section(self, name: str, fn: Callable[[], None]) -> None:
        t0, c0 = time.perf_counter(), _cpu_with_children()
        print(f'== {name} ...', file=sys.stderr, flush=True)
        try:
            fn()
        except Exception as e:  # reported in the JSON, exit non-zero at the end
            self.errors[name] = f'{type(e).__name__}: {e}'
            traceback.print_exc()
        print(f'   {name}: {time.perf_counter() - t0:.1f} s, CPU {_cpu_with_children() - c0:.1f} s'
              ' (this process and the children it waited for)', file=sys.stderr, flush=True)


def _cpu_with_children() -> float:
    """Return the CPU seconds of this process and its waited-for children (os.times)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


#: the baselines the figures are reported against: the core alone, before the compiled paths
BASE_REPLAY = 6216.0  # epochs/s, replay before the compiled paths
BASE_MONITOR_US = 30.6  # us per Monitor.update before the compiled paths


def _core(rep: Report, s: dict, cmd: str) -> None:
    from redundant_imu_fdi.bench.core_timing import kalman_step_cost, monitor_epoch_cost_pair

    pair = monitor_epoch_cost_pair(s['monitor_epochs'])
    m = pair['core']
    rep.details['monitor'] = m
    c = (
        f"{cmd}  (bench.core_timing.monitor_epoch_cost_pair({s['monitor_epochs']}): core Monitor "
        'and FastMonitor interleaved call by call)'
    )
    rep.add(
        'core',
        'Monitor.update (core, pure Python), MONITORING, 6 gyros, median',
        m['median_us'],
        'us',
        c,
        '<= 100 us',
        m['median_us'] <= 100.0,
    )
    rep.add(
        'core',
        'Monitor.update (core, pure Python), MONITORING, 6 gyros, p90',
        m['p90_us'],
        'us',
        c,
    )
    f = pair['fast']
    rep.details['monitor_fast'] = pair
    if f is not None:
        rep.add(
            'core',
            'FastMonitor.update (compiled, per sample), MONITORING, 6 gyros, median',
            f['median_us'],
            'us',
            c,
            '<= 10 us',
            f['median_us'] <= 10.0,
        )
        rep.add(
            'core',
            'FastMonitor.update (compiled, per sample), MONITORING, 6 gyros, p90',
            f['p90_us'],
            'us',
            c,
        )
        rep.add(
            'core', 'core / FastMonitor per-sample time (same run)', pair['ratio_median'], 'x', c
        )
        rep.add(
            'core',
            f'{BASE_MONITOR_US:g} us (Monitor before the compiled paths) / FastMonitor median',
            BASE_MONITOR_US / f['median_us'],
            'x',
            f'{cmd}  ({BASE_MONITOR_US:g} / the FastMonitor median)',
        )
    _transitions(rep, s, cmd)
    _window(rep, cmd)
    k = kalman_step_cost(s['kf_steps'])
    rep.details['kalman'] = k
    c = f"{cmd}  (bench.core_timing.kalman_step_cost({s['kf_steps']}), interleaved)"
    rep.add('core', 'TwoStageKalmanFilter.step, median', k['two_stage']['median_us'], 'us', c)
    rep.add('core', 'AugmentedKalmanFilter.step, median', k['augmented']['median_us'], 'us', c)
    rep.add('core', 'augmented / two-stage step time', k['ratio_median'], 'x', c,
            '> 1 (paper: two-stage cheaper)', k['ratio_median'] > 1.0)


def _transitions(rep: Report, s: dict, cmd: str) -> None:
    """Time the node's session at 1 kHz: the sets that end calibration and that isolate."""
    from redundant_imu_fdi.bench.core_timing import transition_epoch_cost

    seconds = s['transition_s']
    faults = ((1, seconds * 10.0 / 17.0), (4, seconds * 15.0 / 17.0))
    t = transition_epoch_cost(1000.0, seconds, s['dds_cal'], faults)
    rep.details['transitions'] = t
    cal = s['dds_cal']
    c = (f'{cmd}  (bench.core_timing.transition_epoch_cost(1000 Hz, {seconds:g} s, calibration '
         f'{cal:g} s, 10 sigma faults (gyro, s) '
         f"{tuple((g, round(at, 3)) for g, at in faults)}): FdiSession as the node's, "
         f"{'compiled' if t['compiled'] else 'pure-Python'} Monitor, designs in the background, "
         'cold threshold cache, no transport; CPU = this thread (time.thread_time))')
    normal = t['normal']['cpu_median_us']
    rep.add('core', 'session set (six pushes), 1 kHz, MONITORING, nothing decided: CPU median',
            normal, 'us', c)
    n_iso = 0
    for e in t['epochs']:
        if e['what'] == 'isolation':
            n_iso += 1
            what = f"isolation set {n_iso} (B {e['threshold_source']})"
        else:
            what = e['what'].replace('_', ' ') + ' set'
        rep.add('core', f'session {what}: CPU', e['cpu_us'], 'us', c)
        rep.add('core', f'session {what}: CPU / a set that decided nothing',
                e['cpu_us'] / normal, 'x', c)
        if e['event_after_us'] is not None:
            rep.add('core', f'session {what}: event published after the set began',
                    e['event_after_us'] / 1e3, 'ms', c, '<= 5 ms',
                    e['event_after_us'] <= 5000.0)
    for j, f in enumerate(t['faults_to_isolation']):
        # the sets while a fault's evidence builds up: a 10 sigma bias at rest moves the fused
        # rate, which the compiled Monitor once handed to the core for every one of them
        what = f"session sets from fault {j + 1}'s onset to its isolation ({f['sets']} sets)"
        rep.add('core', f'{what}: CPU median', f['cpu_median_us'], 'us', c)
        rep.add('core', f'{what}: CPU median / a set that decided nothing',
                f['cpu_median_us'] / normal, 'x', c)
        if f['core_epochs'] is not None:
            rep.add('core', f'{what}: epochs the core Monitor ran', f['core_epochs'], 'count', c)


def _window(rep: Report, cmd: str) -> None:
    """Time the node's session in the block test's re-measure window after an isolation."""
    from redundant_imu_fdi.bench.core_timing import window_set_cost

    w = window_set_cost(1000.0, 10.0, 0.5)
    rep.details['block_window'] = w
    c = (f'{cmd}  (bench.core_timing.window_set_cost(1000 Hz, calibration 10 s, block_time '
         f"0.5): FdiSession, {'compiled' if w['compiled'] else 'pure-Python'} Monitor, smooth "
         'random motion, 10 sigma on gyro 2 at 20 s; CPU = this thread)')
    what = 'session, block_time 0.5: sets in the re-measure window after an isolation'
    rep.add('core', f'{what}: CPU median', w['window_cpu_median_us'], 'us', c)
    rep.add('core', f'{what}: CPU median / the 8 s before the fault',
            w['window_cpu_median_us'] / w['before_cpu_median_us'], 'x', c)
    rep.add('core', f'{what}: epochs the core Monitor ran', w['window_core_epochs'], 'count', c)
    rep.add('core', 'session, block_time 0.5: the isolating set: CPU', w['isolating_cpu_us'],
            'us', c)


def _replay(rep: Report, s: dict, cmd: str) -> None:
    from redundant_imu_fdi.bench.replay import replay_throughput

    r = replay_throughput(s['replay_s'])
    rep.details['replay'] = r
    rep.add('replay', 'replay throughput (bag reading included)', r['epochs_per_s'], 'epochs/s',
            f"{cmd}  ({r['command']})", '>= 5000', r['epochs_per_s'] >= 5000)
    from redundant_imu_fdi.bench.fleet import layout_throughput

    here = s['in_process']
    lay = layout_throughput(s['replay_s'], warm_up=s['warm_up'], fresh_cache=s['fresh_cache'],
                            in_process=here)
    rep.details['replay_layout'] = lay
    where = "the report's process" if here else 'a fresh process per run'
    c = f"{cmd}  (bench.fleet.layout_throughput: {lay['command']}, {where})"
    rep.add('replay', 'replay --summary-only on a .mcap file', lay['file_epochs_per_s'],
            'epochs/s', c)
    rep.add('replay', 'replay --summary-only on the same bag as a rosbag2 directory '
            "(metadata.yaml beside the .mcap: ros2 bag record's layout)",
            lay['directory_epochs_per_s'], 'epochs/s', c, '>= 50000',
            lay['directory_epochs_per_s'] >= 50_000)
    ratio = lay['directory_epochs_per_s'] / lay['file_epochs_per_s']
    rep.add('replay', 'replay --summary-only, rosbag2 directory / .mcap file (same run)', ratio,
            'x', c, '>= 0.8 (the same compiled reader)', ratio >= 0.8)


def _fleet(rep: Report, s: dict, cmd: str) -> None:
    from redundant_imu_fdi.bench import fleet as fb

    r = fb.summary_only_throughput(s['replay_s'], in_process=s['in_process'])
    rep.details['replay_summary_only'] = r
    c = f"{cmd}  (bench.fleet.summary_only_throughput: {r['command']})"
    rep.add(
        'fleet',
        'replay --summary-only throughput (bag reading included; threshold roots of an earlier '
        'run)',
        r['epochs_per_s'],
        'epochs/s',
        c,
        '>= 50000',
        r['epochs_per_s'] >= 50_000,
    )
    rep.add(
        'fleet',
        'replay --summary-only throughput, first run of the configuration (threshold designs in '
        'it)',
        r['cold_epochs_per_s'],
        'epochs/s',
        c,
    )
    rep.add('fleet', "replay --summary-only set-up (numba's cache, typestore; before the epochs)",
            r['runs']['warm']['setup_s'], 's', c)
    rep.add('fleet', 'replay --summary-only, pure-Python reference path (numba off), same bag',
            r['reference_epochs_per_s'], 'epochs/s', c)
    rep.add('fleet', 'replay --summary-only compiled / pure-Python reference (same run)',
            r['epochs_per_s'] / r['reference_epochs_per_s'], 'x', c)
    rep.add(
        'fleet',
        f'replay --summary-only / {BASE_REPLAY:,.0f} epochs/s (replay before the compiled paths)',
        r['epochs_per_s'] / BASE_REPLAY,
        'x',
        f'{cmd}  (the throughput above / {BASE_REPLAY:g})',
    )
    small = tuple(s['fleet_small']) if s['fleet_small'] else None
    r = fb.fleet_scaling(s['fleet_bags'], s['fleet_s'], order=tuple(s['fleet_order']),
                         rate=s['fleet_rate'], small=small, control_n=s['control_n'],
                         warm_up=s['warm_up'], plots=s['fleet_plots'],
                         fresh_cache=s['fresh_cache'])
    rep.details['fleet_scaling'] = r
    load = (f"1-min load average {r['load_average_1min'][0]:.1f} -> "
            f"{r['load_average_1min'][1]:.1f}")
    c = f"{cmd}  ({r['command']}; {load})"
    what = f"{r['bags']} logs of {r['bag_duration_s']:g} s at {r['rate_hz']:g} Hz"
    rep.add('fleet', f'fleet --workers 2 / --workers 1 speed-up, bag phase ({what})',
            r['speedup'], 'x', c, '>= 1.7', r['speedup'] >= 1.7)
    rep.add('fleet', f'fleet --workers 2 / --workers 1 speed-up, whole command ({what})',
            r['speedup_command'], 'x', c)
    rep.add('fleet', f'fleet --workers 1 throughput, bag phase ({what})', r['epochs_per_s_1'],
            'epochs/s', c)
    rep.add('fleet', 'fleet fixed cost per command (imports, set-up, report; wall - bag phase)',
            r['fixed_per_command_s'], 's', c)
    rep.add('fleet', "fleet fixed cost per bag (its time outside the replay's epochs)",
            r['fixed_per_bag_s'], 's', c)
    sm = r.get('small')
    if sm:
        c2 = f"{cmd}  ({sm['command']}; {load})"
        what2 = f"{sm['bags']} bags of {sm['bag_duration_s']:g} s at {sm['rate_hz']:g} Hz"
        rep.add('fleet', f'fleet --workers 2 / --workers 1 speed-up, bag phase ({what2})',
                sm['speedup'], 'x', c2)
        rep.add('fleet', f'fleet --workers 2 / --workers 1 speed-up, whole command ({what2})',
                sm['speedup_command'], 'x', c2)
    rep.add(
        'fleet',
        'control: 2 processes / 1 on a CPU-bound loop, the same minutes (what the machine gives)',
        r['machine_speedup'],
        'x',
        f'{cmd}  (bench.fleet.machine_parallelism, before and after the fleet runs; {load})',
    )
    rep.add(
        'fleet',
        f"fleet bag-phase speed-up ({what}) / the control's",
        r['speedup'] / r['machine_speedup'],
        'x',
        f'{cmd}  (the figures above)',
    )


def _fleet_memory(rep: Report, s: dict, cmd: str) -> None:
    from redundant_imu_fdi.bench import fleet as fb

    d, hz = s['long_log']
    r = fb.long_log_peak_rss(d, hz)
    rep.details['long_log_rss'] = r
    c = f"{cmd}  (bench.fleet.long_log_peak_rss: {r['command']})"
    rep.add(
        'fleet_memory',
        f"replay --summary-only peak RSS, {r['epochs']} epochs ({d:g} s at {hz:g} Hz, 6 gyros)",
        r['peak_rss_mb'],
        'MB',
        c,
        '< 500 MB',
        r['peak_rss_mb'] < 500,
    )
    rep.add(
        'fleet_memory',
        f"replay --summary-only throughput, {r['epochs']} epochs at {hz:g} Hz",
        r['epochs_per_s'],
        'epochs/s',
        c,
    )
    for summary_only in (True, False):
        r = fb.replay_peak_rss(tuple(s['rss_s']), summary_only=summary_only,
                               one_child=s['in_process'])
        rep.details['replay_rss' + ('_summary_only' if summary_only else '_full')] = r
        tag = '--summary-only' if summary_only else 'full (--no-plots)'
        for row in r['rows']:
            rep.add(
                'fleet_memory',
                f"replay {tag} peak RSS, {row['epochs']} epochs",
                row['peak_rss_mb'],
                'MB',
                f"{cmd}  ({r['command']})",
            )
        rep.add(
            'fleet_memory',
            f'replay {tag} RSS growth',
            r['growth_mb_per_million_epochs'],
            'MB per 1M epochs',
            f"{cmd}  ({r['command']})",
        )
        if not summary_only:  # --no-plots folds the series as --summary-only (no target)
            last = r['rows'][-1]
            at = last['peak_rss_mb'] + r['growth_mb_per_million_epochs'] * (
                3.6 - last['epochs'] / 1e6
            )
            rep.add(
                'fleet_memory',
                f'replay {tag} peak RSS extrapolated to 3.6 M epochs (1 h, 1 kHz)',
                at,
                'MB',
                f'{cmd}  (the last row + growth x the epochs left)',
            )


def _soak(rep: Report, s: dict, cmd: str) -> None:
    from redundant_imu_fdi.bench.soak import soak

    r = soak(s['soak_h'])
    rep.details['soak'] = r
    c = f"{cmd}  (bench.soak.soak({s['soak_h']:g} h): {r['trajectory']}, Table 1 errors, 50 Hz)"
    rep.add('soak', f"isolations in {s['soak_h']:g} h nominal", r['isolations'], 'count', c, '0',
            r['isolations'] == 0)
    rep.add(
        'soak',
        f"max LLR / B in {s['soak_h']:g} h nominal",
        r['max_llr_fraction_of_B'],
        'fraction',
        c,
        '< 1',
        r['max_llr_fraction_of_B'] < 1.0,
    )


def _dds(rep: Report, s: dict, cmd: str) -> None:
    from redundant_imu_fdi.bench.load import run_abba, run_load

    rows = []
    for rate in DDS_RATES:
        pair = run_abba(rate, s['dds_s'], warmup=s['dds_warmup'], calibration_time=s['dds_cal'])
        for kind in ('fdi', 'relay'):
            r = pair[kind]
            rows.append(r.as_dict())
            c = (
                f"{cmd}  (bench.load.run_abba({rate:g} Hz, {s['dds_s']:g} s): {r.segments} runs "
                f'of {r.duration_s / r.segments:g} s pooled, order fdi relay relay fdi: '
                f'{r.command})'
            )
            tag = f'{kind} {rate:g} Hz'
            at1k = rate == 1000.0 and kind == 'fdi'
            rep.add(
                'dds',
                f'{tag}: dropped sets of {r.published_sets}',
                r.dropped_sets,
                'count',
                c,
                '0' if at1k else '',
                (r.dropped_sets == 0) if at1k else None,
            )
            rep.add('dds', f'{tag}: latency p50', r.latency_p50_ms, 'ms', c)
            rep.add('dds', f'{tag}: latency p99', r.latency_p99_ms, 'ms', c,
                    '< 2 ms' if at1k else '', (r.latency_p99_ms < 2.0) if at1k else None)
            rep.add('dds', f'{tag}: latency max', r.latency_max_ms, 'ms', c)
            rep.add('dds', f'{tag}: CPU share (1 = one core)', r.cpu_share, 'cores', c)
        ratio = pair['fdi'].latency_p99_ms / pair['relay'].latency_p99_ms
        rep.add(
            'dds',
            f'FDI / relay p99 latency at {rate:g} Hz',
            ratio,
            'x',
            f'{cmd}  (same run, interleaved fdi relay relay fdi)',
            '<= 1.5' if rate == 1000.0 else '',
            (ratio <= 1.5) if rate == 1000.0 else None,
        )
    rep.details['dds_load'] = rows
    r = run_load(
        'fdi', 200.0, s['memory_s'], warmup=s['dds_warmup'], calibration_time=s['dds_cal']
    )
    rep.details['memory'] = r.as_dict()
    c = f"{cmd}  (bench.load.run_load('fdi', 200 Hz, {s['memory_s']:g} s): {r.command})"
    rep.add(
        'memory', f"fdi RSS at start of {s['memory_s']:g} s at 200 Hz", r.rss_start_mb, 'MB', c
    )
    rep.add('memory', f"fdi RSS at end of {s['memory_s']:g} s at 200 Hz", r.rss_end_mb, 'MB', c,
            'no growth (< +1 MB)', r.rss_end_mb - r.rss_start_mb < 1.0)


def _dds_loaded(rep: Report, s: dict, cmd: str) -> None:
    """
    Run FDI and relay, ABBA, under load.

    LOAD_CORES busy-loop processes are started by the bench beside each node run. Target: the FDI
    drops no more sets than the relay; the sets it does drop are counted in its own diagnostics
    (incomplete_sets + missing_sets).
    """
    from redundant_imu_fdi.bench.load import run_abba

    rows = []
    for rate in LOADED_RATES:
        pair = run_abba(rate, s['dds_s'], warmup=s['dds_warmup'], calibration_time=s['dds_cal'],
                        competing_load=LOAD_CORES)
        fdi, relay = pair['fdi'], pair['relay']
        for kind, r in pair.items():
            rows.append(r.as_dict())
            c = (
                f"{cmd}  (bench.load.run_abba({rate:g} Hz, {s['dds_s']:g} s, "
                f'competing_load={LOAD_CORES}): {r.segments} runs of '
                f'{r.duration_s / r.segments:g} s pooled, order fdi relay relay fdi, {LOAD_CORES} '
                f'busy-loop core(s) at {r.competing_load_share:.2f} core beside the node: '
                f'{r.command})'
            )
            tag = f'{kind} {rate:g} Hz, {LOAD_CORES}-core load'
            rep.add(
                'dds_load',
                f'{tag}: dropped sets of {r.published_sets}',
                r.dropped_sets,
                'count',
                c,
                "<= relay's" if kind == 'fdi' else '',
                (fdi.dropped_sets <= relay.dropped_sets) if kind == 'fdi' else None,
            )
            rep.add('dds_load', f'{tag}: latency p99', r.latency_p99_ms, 'ms', c)
            rep.add('dds_load', f'{tag}: latency max', r.latency_max_ms, 'ms', c)
            rep.add('dds_load', f'{tag}: CPU share (1 = one core)', r.cpu_share, 'cores', c)
            if kind == 'fdi' and r.node_incomplete_sets is not None:
                rep.add('dds_load', f'{tag}: sets the node counted dropped (incomplete + missing)',
                        r.node_incomplete_sets + r.node_missing_sets, 'count', c)
        rep.add(
            'dds_load',
            f'FDI / relay p99 latency at {rate:g} Hz, {LOAD_CORES}-core load',
            fdi.latency_p99_ms / relay.latency_p99_ms,
            'x',
            f'{cmd}  (same run, interleaved fdi relay relay fdi)',
        )
    rep.details['dds_load_competing'] = rows


def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return str(v)
    if v == int(v) and abs(v) < 1e9:
        return str(int(v))
    return f'{v:.4g}'


#: where the figures of two commits are compared (scripts/compare_figures.py)
COMPARED = ('The figures of this report made by the commit before the session redesign '
            '(6acd452) and by the current tree in one run, side by side: '
            '[figures_compared.md](figures_compared.md) (`scripts/compare_figures.py`).')


def render(data: dict) -> str:
    mc = data['machine']
    runs = data.get('runs') or [
        {
            'command': data['command'],
            'mode': data['mode'],
            'date': data['date'],
            'sections': sorted({f['section'] for f in data['figures']}),
        }
    ]
    lines = ['# Benchmark report', '']
    if len(runs) == 1:
        lines += [
            f"Generated by `{runs[0]['command']}` ({runs[0]['mode']} sizes) on {runs[0]['date']}.",
            '',
        ]
    else:
        lines += [
            'Generated by these runs, the later ones re-running some sections (`--only`) and '
            "keeping the other figures; each figure's command and date say which run it is from:",
            '',
        ]
        lines += [
            f"- `{r['command']}` ({r['mode']} sizes, sections {', '.join(r['sections'])}) on "
            f"{r['date']}"
            for r in runs
        ]
        lines.append('')
    lines += [
        f"Machine: {mc['cpu']}, {mc['cores']} cores, {mc['memory_gb']} GB; {mc['os']}; "
        f"Python {mc['python']}, numpy {mc['numpy']}, {mc['rmw'] or 'rmw default'}.", '',
        COMPARED, '',
        '| section | figure | value | unit | target | met | command | date |',
        '|---|---|---|---|---|---|---|---|',
    ]
    for f in data['figures']:
        met = '' if f['ok'] is None else ('yes' if f['ok'] else '**no**')
        lines.append(f"| {f['section']} | {f['name']} | {_fmt(f['value'])} | {f['unit']} | "
                     f"{f['target']} | {met} | `{f['command']}` | {f.get('date', data['date'])} |")
    lines += ['', 'Notes', '', *NOTES]
    if data['errors']:
        lines += ['', 'Sections that failed:', '']
        lines += [f'- {k}: {v}' for k, v in data['errors'].items()]
    return '\n'.join(lines) + '\n'


def table(data: dict) -> str:
    rows = [(f['section'], f['name'], _fmt(f['value']), f['unit'], f['target'],
             '' if f['ok'] is None else ('yes' if f['ok'] else 'NO')) for f in data['figures']]
    head = ('section', 'figure', 'value', 'unit', 'target', 'met')
    w = [max(len(str(r[i])) for r in rows + [head]) for i in range(6)]
    out = ['  '.join(h.ljust(w[i]) for i, h in enumerate(head))]
    out += ['  '.join(str(c).ljust(w[i]) for i, c in enumerate(r)) for r in rows]
    return '\n'.join(out)


SECTIONS = ('core', 'replay', 'soak', 'fleet', 'fleet_memory', 'dds', 'dds_load', 'dds_faults')
#: the figure sections a run section writes where they are not its own name alone (dds ends with
#: the node's 600 s RSS run, its 'memory' rows)
WRITES = {'dds': ('dds', 'memory')}

#: What the figures mean where the table cannot say it (rendered under the table).
NOTES = [
    '- The core rows are the run of 2026-12-24 02:54 UTC, at a 1-min load average of 6-12 on '
    "the 2 cores (other developers' test suites): only their CPU of the thread and interleaved "
    "pairs carry over; the core row 'event published after the set began' is the node's own "
    'path. The soak, dds, memory, dds_load and dds_faults rows are the runs of 2026-12-25 '
    '05:15-06:10 UTC (each its command; the same runs as figures_compared.md, against 6acd452) '
    'at a load of 4.2-6.3: their latencies measure the machine as much as the node, their '
    'same-run ratios (FDI / relay, fault / no fault) carry over; the 1 kHz dds pair was one '
    'queue there (FDI p99 0.5 s, no set dropped; the same pair again at once: p99 12 ms, '
    '1.37x the relay).',
    "- The machine is shared (2 cores, other engineers' tests and benches beside these runs): "
    'compared figures are measured in one run, interleaved (core Monitor and FastMonitor call by '
    'call; fleet 1 2 2 1 workers), and the fleet rows give the 1-min load average.',
    '- Compiled paths (redundant_imu_fdi/fast, numba): replay --summary-only and fleet run the '
    'MCAP block reader, the assembler kernel and the Monitor kernel; FastMonitor is the '
    'per-sample Monitor on the same kernel. The pure-Python core is the tested reference '
    '(test/test_fast_equivalence.py, 1e-12).',
    "- Summary-only throughput is the replay's own epochs / elapsed (bag reading included, after "
    'set-up). The first run of a configuration designs its thresholds (Brook & Evans chains, '
    '~1-3 s per new geometry, also after an isolation); their roots are kept across runs '
    '(redundant_imu_fdi/threshold_cache.py, the same B), so the next run reads them.',
    '- Fleet: flight logs of 600 s at 200 Hz (bench/bigbag.py, nominal), and the earlier '
    'small bags (120 s at 50 Hz, a bias fault) where the fixed costs weigh more. The bag phase '
    'is what the workers share; the whole command adds the serial imports (scipy, numba, rosbags; '
    'matplotlib), set-up and the report with its plots (the same for 1 and 2 workers): '
    "the fixed-cost rows. Each worker's fixed costs (numba's kernels, the typestore, the "
    "threshold roots, the modules a bag's replay imports, the configuration's threshold "
    'design) are done once in the parent before the workers fork. On a loaded machine a second '
    'worker gets the share of a core that the other tenants leave: the control row measures '
    'that share in the same minutes (a CPU-bound loop in 1 and 2 processes), and the last fleet '
    "row compares the fleet's speed-up with it.",
    '- Per-sample Monitor: the core Monitor and FastMonitor are timed call by call on the same '
    'epochs; their ratio carries across machine loads better than either time (the 30.6 us '
    'baseline was the core Monitor on a quieter machine).',
    '- dds_faults, before the background designer (the node designing B inside the epoch '
    'that reconfigures, '
    'under the node lock; 1 kHz, six gyros, two 10 sigma bias faults 7 s apart):\n\n'
    '  | | dropped sets | fused-rate latency p99 | max | sets later than 100 ms | isolation '
    'announced after the deciding sample |\n'
    '  |---|---|---|---|---|---|\n'
    '  | no fault, quiet machine | 0 | 1.1-1.6 ms | 6 ms | 0 | - |\n'
    '  | two faults, quiet machine | 0 | 166 ms | 314 ms | 431 | 0.17 s and 0.31 s |\n'
    '  | same, `REDUNDANT_IMU_FDI_NO_THRESHOLD_CACHE=1` | 0 | 230 ms | 365 ms | 701 | 0.26 s '
    'and 0.36 s |\n'
    '  | two faults, machine busy with two other processes | 1,898 | 996 ms | 1,959 ms | 5,222 '
    '| 1.96 s and 1.77 s |\n\n'
    '  Now B comes from core/designer.py: the exact design when it is ready (designed at '
    'configure and at the end of calibration for every set one isolation reaches, in a worker '
    'process on idle CPU only (SCHED_IDLE), kept in the threshold cache), else at once the '
    'conservative bound ln(target)/theta (never below the exact B), switched to the exact B when '
    'it is ready; the event and /diagnostics say which (threshold_source). The isolation event '
    'is published when the Monitor decides it, before the reconfiguration that follows (the '
    "core rows 'session isolation set': its CPU, and the event's time from the set's start), "
    'and its event-log record (on in these runs) is written to the file first, its fsync on the '
    "log's own thread. A B 'bound' in a fault row: the worker had no idle CPU for the exact "
    'design before that isolation (a busy machine).',
    '- core, session rows: FdiSession as the node runs it (compiled Monitor, background designs, '
    'output policy), without a transport, at 1 kHz from a cold threshold cache; CPU is the '
    "feeding thread's (time.thread_time), so a busy machine's waits are not in it. The dds rows "
    'of the same run add the transport (six raw takes, the fused and health messages): compare '
    "'session set' with the dds CPU share / rate.",
    '- Memory: the one-hour 1 kHz six-gyro log (3.6 M epochs, bench/bigbag.py) is measured, not '
    "extrapolated: peak RSS (VmHWM) of the replay's child process.",
]


def _merge(path: Path, data: dict, sections: list[str]) -> dict:
    """
    Put this run's figures of ``sections`` in place of those of the earlier report at ``path``.

    Those of the figure sections each writes (WRITES: dds also 'memory'), so that a re-run leaves
    no earlier run's rows of the same figures beside its own. Its other figures (and details)
    kept, each with its run's command and date.
    """
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        return data
    # a section's figures replace every earlier figure of the sections it writes
    sections = [x for name in sections for x in WRITES.get(name, (name,))]
    keep = [{**f, 'date': f.get('date', old.get('date', ''))} for f in old.get('figures', [])
            if f['section'] not in sections]
    order = {name: i for i, name in enumerate(SECTIONS)}
    figures = sorted(keep + data['figures'], key=lambda f: order.get(f['section'], len(order)))
    runs = old.get('runs') or [
        {
            'command': old.get('command', ''),
            'mode': old.get('mode', ''),
            'date': old.get('date', ''),
            'sections': sorted({f['section'] for f in old.get('figures', [])}),
        }
    ]
    runs = [{**r, 'sections': [x for x in r['sections'] if x not in sections]} for r in runs
            if set(r['sections']) - set(sections)]
    return {**data, 'figures': figures, 'details': {**old.get('details', {}), **data['details']},
            'runs': runs + data['runs']}


#: two 10 sigma bias faults, 7 s apart (gyro, s into the measured window, sigmas)
FAULTS = ((1, 5.0, 10.0), (4, 12.0, 10.0))
FAULTS_RATE = 1000.0


def _dds_faults(rep: Report, s: dict, cmd: str) -> None:
    """
    Run the node at 1 kHz at two faults, cold threshold cache, beside a no-fault run.

    Quiet machine: fdi without fault, then with the two faults (a fresh, empty threshold cache for
    each run: every design of that run is computed in it). Busy machine (LOAD_CORES busy-loop
    cores): the relay, fdi without fault, fdi with the faults. Targets: 0 dropped sets; the
    fused-rate latency maximum over the isolations at most 3x the no-fault maximum; each isolation
    event within 5 ms of its deciding sample; under load the same, as ratios to the relay.
    """
    import tempfile

    from redundant_imu_fdi.bench.load import ISOLATION_WINDOW, run_load

    dur = s['faults_s']
    faults = tuple((g, t * dur / 20.0, size) for g, t, size in FAULTS)  # 5 s and 12 s of 20
    rows = []
    for load in (0, LOAD_CORES):
        tag = f'{FAULTS_RATE:g} Hz' + (f', {load}-core load' if load else ', quiet')
        runs = {}
        for name, kind, fl in (('relay', 'relay', ()), ('no fault', 'fdi', ()),
                               ('two faults', 'fdi', faults)):
            if name == 'relay' and not load:
                continue
            with tempfile.TemporaryDirectory(prefix='bench_cold_cache_') as cache:
                log = os.path.join(cache, 'events.jsonl') if kind == 'fdi' else ''
                runs[name] = r = run_load(kind, FAULTS_RATE, dur, warmup=s['dds_warmup'],
                                          calibration_time=s['dds_cal'], competing_load=load,
                                          faults=fl, cache_dir=cache if kind == 'fdi' else None,
                                          event_log=log)
            rows.append({'run': name, **r.as_dict()})
        base, two = runs['no fault'], runs['two faults']
        warm, cal = s['dds_warmup'], s['dds_cal']
        c = (f'{cmd}  (bench.load.run_load at {FAULTS_RATE:g} Hz, {dur:g} s after '
             f'{warm:g} s warm-up, calibration {cal:g} s, empty '
             f'XDG_CACHE_HOME and an event log in it per fdi run; faults (gyro index, s into the '
             f'window, sigmas) '
             f'{faults}; competing_load={load}: {two.command})')
        for name, r in runs.items():
            rep.add('dds_faults', f'{tag}, {name}: dropped sets of {r.published_sets}',
                    r.dropped_sets, 'count', c, '0' if not load else '',
                    (r.dropped_sets == 0) if not load else None)
            rep.add('dds_faults', f'{tag}, {name}: latency p99', r.latency_p99_ms, 'ms', c)
            rep.add('dds_faults', f'{tag}, {name}: latency max', r.latency_max_ms, 'ms', c)
        isos = [i for i in two.isolations if i['reason'] == 'sprt']
        rep.add('dds_faults', f'{tag}: SPRT isolations of the {len(faults)} faults', len(isos),
                'count', c, str(len(faults)), len(isos) == len(faults))
        ref = runs['relay'] if load else base
        ref_name = 'relay' if load else 'no-fault'
        for k, i in enumerate(isos):
            what = (f"{tag}, isolation {k + 1} (gyro index {i['sensor_index']}, "
                    f"B {i['threshold_source']})")
            rep.add('dds_faults', f'{what}: event after the deciding sample',
                    i['event_latency_ms'], 'ms', c, '<= 5 ms', i['event_latency_ms'] <= 5.0)
            # the deciding set's own fused rate, the same moment: a wait both show is the
            # machine's queueing before the node took the sample, not the event's path
            rep.add('dds_faults', f"{what}: the deciding set's fused-rate latency",
                    i.get('deciding_set_latency_ms', math.nan), 'ms', c)
            if load:  # the busy machine: the event's latency against the relay's, same run
                ratio = i['event_latency_ms'] / ref.latency_p99_ms
                rep.add('dds_faults', f'{what}: event after the deciding sample / relay p99 '
                        f'({i["event_latency_ms"]:.3g} / {ref.latency_p99_ms:.3g} ms)', ratio,
                        'x', c, '<= 3', ratio <= 3.0)
            ratio = i['fused_latency_max_ms'] / ref.latency_max_ms
            rep.add('dds_faults',
                    f'{what}: fused latency max over {ISOLATION_WINDOW:g} s / {ref_name} max '
                    f'({i["fused_latency_max_ms"]:.3g} / {ref.latency_max_ms:.3g} ms)',
                    ratio, 'x', c, '<= 3', ratio <= 3.0)
    rep.details['dds_faults'] = rows


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = argparse.ArgumentParser(
        prog='python -m redundant_imu_fdi.bench.report', description=__doc__.split('\n\n')[0]
    )
    ap.add_argument('--out', default='docs', help='directory for bench.json and bench.md')
    ap.add_argument('--quick', action='store_true', help='small sizes (seconds)')
    ap.add_argument('--skip-dds', action='store_true', help='leave out the node-over-DDS sections')
    ap.add_argument('--render', action='store_true',
                    help='only write OUT/bench.md again from OUT/bench.json (no section runs)')
    ap.add_argument(
        '--only',
        default='',
        metavar='SECTIONS',
        help=f"comma-separated sections to run ({', '.join(SECTIONS)}); the other figures are "
             'kept '
        'from OUT/bench.json, each with the command and date of its own run',
    )
    args = ap.parse_args(argv)
    if args.render:
        out = Path(args.out)
        (out / 'bench.md').write_text(render(json.loads((out / 'bench.json').read_text())))
        print(f"written: {out / 'bench.md'}")
        return 0
    mode = 'quick' if args.quick else 'full'
    s = SIZES[mode]
    only = [x for x in args.only.split(',') if x]
    bad = [x for x in only if x not in SECTIONS]
    if bad:
        ap.error(f"--only: unknown section(s) {', '.join(bad)} (one of {', '.join(SECTIONS)})")
    rep = Report(argv)
    cmd = rep.command
    runs = {'core': lambda: _core(rep, s, cmd), 'replay': lambda: _replay(rep, s, cmd),
            'soak': lambda: _soak(rep, s, cmd), 'fleet': lambda: _fleet(rep, s, cmd),
            'fleet_memory': lambda: _fleet_memory(rep, s, cmd),
            'dds': lambda: _dds(rep, s, cmd), 'dds_load': lambda: _dds_loaded(rep, s, cmd),
            'dds_faults': lambda: _dds_faults(rep, s, cmd)}
    chosen = only or [x for x in SECTIONS if not (args.skip_dds and x.startswith('dds'))]
    for name in SECTIONS:
        if name in chosen:
            if name.startswith('dds'):
                dds_loopback.apply(os.environ)  # before rclpy loads (ground rule: 127.0.0.1 only)
            rep.section(name, runs[name])
    out = Path(args.out)
    this = {'command': cmd, 'mode': mode, 'date': rep.date, 'sections': chosen}
    data = {'command': cmd, 'mode': mode, 'date': rep.date,
            'machine': machine(), 'sizes': s, 'skip_dds': bool(args.skip_dds),
            'figures': rep.figures, 'details': rep.details, 'errors': rep.errors, 'runs': [this]}
    if only:
        data = _merge(out / 'bench.json', data, chosen)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'bench.json').write_text(json.dumps(data, indent=2, default=str) + '\n')
    (out / 'bench.md').write_text(render(data))
    print(table(data))
    print(f"\nwritten: {out / 'bench.json'}, {out / 'bench.md'}")
    if rep.errors:
        print(f"failed sections: {', '.join(rep.errors)}", file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
