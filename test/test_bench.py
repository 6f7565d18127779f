"""
`make bench` at small sizes.

The report runs, its JSON has the promised schema and every figure is a finite number with its
command. Values are not asserted (no timed assertions in tests; the targets are reported by the
benchmark itself).

--quick runs each section's code path once at the smallest sizes that reach it (SIZES['quick']
in bench/report.py says why each holds): its figures are not the bench's, only its schema and
finiteness are checked here. Most of its CPU is the fresh processes each figure is defined by
(imports, numba's cache, the report's plots; ~3-7 s each), so quick runs the fewest of them: one
fleet run per worker count, no warm-up runs, no second (small-bag) fleet; the runs whose figure is
a command's own epochs/s after set-up in the report's process, and one peak-RSS child per replay
mode (SIZES['quick']['in_process'] says which remain fresh processes and why). The schema and
figures checked are the full bench's: the same sections, names and commands.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys

from redundant_imu_fdi.bench.load import cpu_load, run_load

FIGURE_KEYS = {'section', 'name', 'value', 'unit', 'target', 'ok', 'command', 'date'}


def test_quick_report_schema(tmp_path) -> None:
    out = tmp_path / 'docs'
    p = subprocess.run(
        [
            sys.executable,
            '-m',
            'redundant_imu_fdi.bench.report',
            '--quick',
            '--skip-dds',
            '--out',
            str(out),
        ],
        capture_output=True,
        text=True,
        # a hang guard, not a speed check: 64 s of CPU took 302 s beside another xdist worker
        # and four other test runs on 2 cores
        timeout=900,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    data = json.loads((out / 'bench.json').read_text())
    assert {'command', 'mode', 'machine', 'figures', 'details', 'errors'} <= set(data)
    assert data['mode'] == 'quick' and data['errors'] == {}
    assert {'cpu', 'cores', 'python', 'numpy'} <= set(data['machine'])
    sections = {f['section'] for f in data['figures']}
    assert sections == {'core', 'replay', 'soak', 'fleet', 'fleet_memory'}
    for f in data['figures']:
        assert set(f) == FIGURE_KEYS
        assert math.isfinite(f['value']), f
        assert f['command'].startswith('python -m redundant_imu_fdi.bench.report')
    names = ' '.join(f['name'] for f in data['figures'])
    for needle in (
        'Monitor.update',
        'TwoStageKalmanFilter',
        'AugmentedKalmanFilter',
        'replay throughput',
        'isolations in',
        'max LLR / B',
        '--summary-only throughput',
        'speed-up',
        'peak RSS',
    ):
        assert needle in names
    md = (out / 'bench.md').read_text()
    assert md.count('\n|') >= len(data['figures']) + 1
    assert 'figure' in p.stdout  # the printed table


def test_competing_load_runs_and_is_stopped() -> None:
    """cpu_load: busy-loop processes that burn CPU while held and are gone after."""
    import time

    with cpu_load(1, max_s=30.0) as procs:
        time.sleep(0.5)
        assert len(procs) == 1 and procs[0].is_running()
        assert sum(procs[0].cpu_times()[:2]) > 0.0
    assert not procs[0].is_running() or procs[0].status() == 'zombie'


def test_dds_load_figures_are_finite() -> None:
    """
    Run the load generator once, briefly, against the FDI node over loopback DDS.

    With the competing load of the loaded bench rows (one busy-loop core).
    """
    from ros_helpers import ensure_rclpy

    ensure_rclpy()  # the test process's context (run_load then leaves it alone)
    r = run_load('fdi', 100.0, 1.5, warmup=2.0, calibration_time=1.0, competing_load=1)
    d = r.as_dict()
    assert r.published_sets == 150
    assert 0 < r.received_sets <= r.published_sets
    assert r.dropped_sets == r.published_sets - r.received_sets
    for k in (
        'latency_p50_ms',
        'latency_p99_ms',
        'latency_max_ms',
        'cpu_share',
        'rss_start_mb',
        'rss_end_mb',
        'competing_load_share',
    ):
        assert math.isfinite(d[k]) and d[k] >= 0, k
    assert r.latency_p50_ms <= r.latency_p99_ms <= r.latency_max_ms
    assert r.competing_load == 1 and r.competing_load_share > 0.0
    # the node's own counts of dropped sets over the window, read from its /diagnostics
    assert r.node_incomplete_sets is not None and r.node_incomplete_sets >= 0
    assert r.node_missing_sets is not None and r.node_missing_sets >= 0


def test_dds_fault_run_reports_its_isolation(tmp_path) -> None:
    """
    A bias fault offered to the node: its isolation event comes back, timed from the deciding set.

    A cold threshold cache (an empty XDG_CACHE_HOME for the node); figures finite, not asserted.
    """
    from ros_helpers import ensure_rclpy

    ensure_rclpy()
    r = run_load('fdi', 100.0, 3.0, warmup=2.0, calibration_time=1.0,
                 faults=((1, 1.0, 30.0),), cache_dir=str(tmp_path))
    (iso,) = r.isolations
    assert (iso['sensor_index'], iso['reason']) == (1, 'sprt')
    assert iso['threshold_source'] in ('exact', 'bound')
    assert 1.0 <= iso['at_s'] <= 1.5  # the deciding set: at or after the onset, in the window
    for k in ('event_latency_ms', 'fused_latency_max_ms', 'deciding_set_latency_ms'):
        assert math.isfinite(iso[k]) and iso[k] >= 0, k


def test_rerun_of_dds_replaces_its_memory_rows(tmp_path) -> None:
    """`--only dds` writes 'memory' rows too: an earlier run's are replaced, not kept beside."""
    from redundant_imu_fdi.bench import report

    def fig(section: str, value: float, date: str) -> dict:
        return {'section': section, 'name': f'{section} figure', 'value': value, 'unit': 'MB',
                'target': '', 'ok': None, 'command': 'c', 'date': date}

    earlier = {'figures': [fig('soak', 0.0, 'a'), fig('dds', 1.0, 'a'), fig('memory', 141.0, 'a')],
               'runs': [{'command': 'c', 'mode': 'full', 'date': 'a',
                         'sections': ['dds', 'memory', 'soak']}], 'details': {}}
    path = tmp_path / 'bench.json'
    path.write_text(json.dumps(earlier))
    rerun = {'figures': [fig('dds', 2.0, 'b'), fig('memory', 235.0, 'b')], 'details': {},
             'runs': [{'command': 'c --only dds', 'mode': 'full', 'date': 'b',
                       'sections': ['dds']}]}
    merged = report._merge(path, rerun, ['dds'])
    assert [(f['section'], f['value'], f['date']) for f in merged['figures']] == [
        ('soak', 0.0, 'a'), ('dds', 2.0, 'b'), ('memory', 235.0, 'b')]
    assert [r['sections'] for r in merged['runs']] == [['soak'], ['dds']]
