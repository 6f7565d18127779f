"""
`redundant-imu-fdi fleet`.

Bags found, each through the replay pipeline, fleet.json / fleet.md, error entries, exit codes,
resume, local workers and a loopback Dask cluster; and `replay --summary-only` (the path fleet
uses) against the full replay.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
import shutil

import pytest

from redundant_imu_fdi.cli import fleet, fleet_report, replay
from redundant_imu_fdi.cli.common import CliError
from redundant_imu_fdi.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / 'bags'
PARAMS = str(ROOT / 'config' / 'redundant_imu_fdi.yaml')
TIMING = ('elapsed_s', 'setup_s', 'epochs_per_second', 'reused')


def _strip(d):
    """Return a summary or an entry without what differs from run to run (timings, reuse flag)."""
    return {k: v for k, v in d.items() if k not in TIMING}


#: summary-only runs the compiled paths (redundant_imu_fdi/fast), the full replay the
#: pure-Python core: the same results to 1e-12 (test_fast_equivalence.py says why), not
#: bit for bit; the summary-only reference path (numba off) is compared bit for bit
RTOL = 1e-12


def _close(a, b) -> bool:
    """JSON-like a == b with floats equal to RTOL (relative); NaN/None alike."""
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (a != a and b != b) or abs(a - b) <= RTOL * max(abs(a), abs(b))
    if isinstance(a, dict) and isinstance(b, dict):
        return set(a) == set(b) and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b))
    return a == b


@pytest.fixture(params=[True, False], ids=['compiled', 'reference'])
def compiled(request, monkeypatch):
    """summary-only on the compiled paths, or with them off (the pure-Python reference)."""
    from redundant_imu_fdi import fast

    if not request.param:
        monkeypatch.setenv(fast.DISABLE_ENV, '1')
    elif not fast.available():
        pytest.skip(fast.reason())
    fast.reset()
    yield request.param
    fast.reset()


@pytest.fixture
def fleet_dir(tmp_path):
    """
    Two vehicles.

    veh_a flies the 10-sigma bias bag and a nominal one, veh_b a nominal one and a truncated
    (corrupt) MCAP.
    """
    root = tmp_path / 'logs'
    (root / 'veh_a').mkdir(parents=True)
    (root / 'veh_b').mkdir()
    shutil.copy(BAGS / 'bias_fault.mcap', root / 'veh_a' / 'flight1.mcap')
    shutil.copy(BAGS / 'nominal.mcap', root / 'veh_a' / 'flight2.mcap')
    shutil.copy(BAGS / 'nominal.mcap', root / 'veh_b' / 'flight1.mcap')
    (root / 'veh_b' / 'corrupt.mcap').write_bytes((BAGS / 'nominal.mcap').read_bytes()[:5000])
    return root


_FULL: dict[str, replay.ReplayRun] = {}


def _full_replay(src: str, out: Path) -> replay.ReplayRun:
    """
    Return the full replay (no plots) of bags/``src``.mcap under the project parameters.

    Its series kept (keep_series): every epoch's row, the reference the folded maxima match.

    The pure-Python reference (the compiled paths off), kept for the module per bag: the same
    inputs give the same run (2.5 s of CPU), which both paths and both block sizes of the
    summary-only test compare against, read only (the block is summary-only's alone). ``out``
    holds the first call's outputs.
    """
    from redundant_imu_fdi import fast

    if src not in _FULL:
        before = os.environ.get(fast.DISABLE_ENV)
        os.environ[fast.DISABLE_ENV] = '1'
        fast.reset()
        try:
            _FULL[src] = replay.run_replay(BAGS / f'{src}.mcap', replay.load_config(PARAMS, None),
                                           out, plots=False, keep_series=True)
        finally:
            if before is None:
                os.environ.pop(fast.DISABLE_ENV)
            else:
                os.environ[fast.DISABLE_ENV] = before
            fast.reset()
    return _FULL[src]


def _fleet(paths, out, *extra, plots: bool = False) -> tuple[int, dict]:
    """
    Run ``fleet`` in-process; its exit code and fleet.json.

    Without ``plots``, --no-plots: the report's three figures cost more CPU than the replays of
    the bags, and only test_fleet_entries_match_replay_and_a_corrupt_bag_is_an_error_entry
    looks at them (it also shows --no-plots changes no bag's entry and no table of the report).
    """
    args = ['fleet', *map(str, paths), '--params', PARAMS, '--out', str(out), *extra]
    rc = main(args if plots else [*args, '--no-plots'])
    return rc, json.loads((out / 'fleet.json').read_text())


# ------------------------------------------------------------------ finding bags, names
def test_find_bags_walks_directories_globs_and_bag_directories(tmp_path):
    (tmp_path / 'a' / 'deep').mkdir(parents=True)
    (tmp_path / 'a' / 'x.mcap').write_bytes(b'')
    (tmp_path / 'a' / 'deep' / 'y.db3').write_bytes(b'')
    (tmp_path / 'a' / 'notes.txt').write_text('not a bag')
    bagdir = tmp_path / 'a' / 'dirbag'
    bagdir.mkdir()
    (bagdir / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    (bagdir / 'dirbag_0.mcap').write_bytes(b'')  # inside the bag directory: not a bag of its own
    found = fleet.find_bags([str(tmp_path / 'a')])
    assert found == [(tmp_path / 'a' / p).resolve() for p in ('x.mcap', 'deep/y.db3', 'dirbag')]
    # a glob, and the same bag named twice: once
    assert fleet.find_bags([str(tmp_path / 'a' / '*.mcap'), str(tmp_path / 'a' / 'x.mcap')]) == \
        [(tmp_path / 'a' / 'x.mcap').resolve()]
    with pytest.raises(CliError, match='no such file'):
        fleet.find_bags([str(tmp_path / 'missing.mcap')])
    with pytest.raises(CliError, match='matches nothing'):
        fleet.find_bags([str(tmp_path / '*.nothing')])
    (tmp_path / 'empty').mkdir()
    with pytest.raises(CliError, match='no bag'):
        fleet.find_bags([str(tmp_path / 'empty')])


def test_bag_names_are_stems_told_apart_by_their_directories():
    bags = [
        Path('/l/veh_a/flight1.mcap'),
        Path('/l/veh_b/flight1.mcap'),
        Path('/l/veh_b/flight2.db3'),
        Path('/l/veh_c/run'),
    ]
    assert fleet.bag_names(bags) == ['veh_a__flight1', 'veh_b__flight1', 'flight2', 'run']


def test_vehicle_from_the_directory_or_a_pattern():
    import re

    bag = Path('/data/fleet/drone-07/2026-05-01/log3.mcap')
    assert fleet.vehicle_of(bag, None) == '2026-05-01'
    assert fleet.vehicle_of(bag, re.compile(r'/(?P<vehicle>drone-\d+)/')) == 'drone-07'
    assert fleet.vehicle_of(bag, re.compile(r'fleet/([^/]+)')) == 'drone-07'
    assert fleet.vehicle_of(bag, re.compile(r'nomatch')) == '2026-05-01'


# ------------------------------------------------------------------ the run
def test_fleet_entries_match_replay_and_a_corrupt_bag_is_an_error_entry(fleet_dir, tmp_path):
    out = tmp_path / 'out'
    rc, doc = _fleet([fleet_dir], out, plots=True)
    assert rc == fleet.EXIT_FAILED == 2  # a bag failed; that wins over the isolation
    by_name = {e['name']: e for e in doc['bags']}
    assert set(by_name) == {'veh_a__flight1', 'flight2', 'veh_b__flight1', 'corrupt'}
    bad = by_name['corrupt']
    assert bad['status'] == 'error' and 'corrupt.mcap' in bad['error'] and '\n' not in bad['error']
    assert bad['epochs'] == 0 and bad['vehicle'] == 'veh_b'
    assert doc['counts'] == {'bags': 4, 'ok': 3, 'error': 1, 'with_detections': 1, 'reused': 0}

    # every ok entry is the replay's own result for that bag (the same code path: the
    # summary-only replay, whose summary is the full replay's, test_summary_only_gives_...)
    for name, src in (('veh_a__flight1', 'bias_fault'), ('flight2', 'nominal')):
        e = by_name[name]
        assert e['status'] == 'ok' and e['error'] == '' and e['vehicle'] == 'veh_a'
        run = replay.run_replay(BAGS / f'{src}.mcap', replay.load_config(PARAMS, None),
                                tmp_path / src, summary_only=True)
        s = run.summary
        for key in (
            'epochs',
            'isolations',
            'detections_not_isolable',
            'max_llr_fraction_of_threshold',
            'first_stamp',
            'last_stamp',
        ):
            assert _close(e[key], s[key]), key
        mon = run.pipeline.monitor
        frac = run.series.fraction_max()
        for i, sensor in enumerate(doc['sensors']):
            st = e['sensors'][sensor]
            assert _close(st['noise_estimate'], float(mon.noise_estimate[i]))
            assert _close(st['noise_std'], float(mon.noise_std[i]))
            assert _close(st['max_llr_fraction_of_threshold'], float(frac[i]))
        assert _close(
            _strip(json.loads((out / name / 'summary.json').read_text())),
            {**_strip(s), 'bag': e['bag']},
        )
    iso = by_name['veh_a__flight1']['isolations']
    assert [(v['sensor'], v['reason']) for v in iso] == [('gyro_3', 'sprt')]
    assert by_name['veh_a__flight1']['sensors']['gyro_3']['max_llr_fraction_of_threshold'] >= 1.0
    assert all(
        by_name['flight2']['sensors'][s]['max_llr_fraction_of_threshold'] < 1.0
        for s in doc['sensors']
    )
    assert not (out / 'flight2' / 'fdi.mcap').exists()  # summary only by default

    md = (out / 'fleet.md').read_text()
    assert (
        '| veh_a | 0 | 0 | 1 | 0 | 0 | 0 | 0 |' in md
        and '| veh_b | 0 | 0 | 0 | 0 | 0 | 0 | 0 |' in md
    )
    assert '## Failed bags' in md and 'corrupt.mcap' in md
    for png in ('fleet_isolations.png', 'fleet_statistic.png', 'fleet_noise.png'):
        assert f'({png})' in md and (out / png).stat().st_size > 5000

    # --no-plots: the same report without its figures (the earlier run's removed, none stale);
    # the bags are reused (it is not part of their outputs), so this costs only the report
    rc, again = _fleet([fleet_dir], out)
    assert rc == 2 and again['counts']['reused'] == 3 and again['command'].endswith(' --no-plots')
    assert [_strip(e) for e in again['bags']] == [_strip(e) for e in doc['bags']]
    bare = (out / 'fleet.md').read_text()
    assert not list(out.glob('fleet_*.png')) and '.png)' not in bare
    assert bare.count(fleet_report.NOT_DRAWN) == 3
    tables = [ln for ln in bare.splitlines() if ln.startswith('|')]
    assert tables and tables == [ln for ln in md.splitlines() if ln.startswith('|')]


def test_exit_codes_say_whether_anything_was_detected(tmp_path):
    rc, doc = _fleet([BAGS / 'nominal.mcap'], tmp_path / 'n')
    assert rc == fleet.EXIT_OK == 0 and doc['exit_code'] == 0
    rc, _ = _fleet([BAGS / 'nominal.mcap', BAGS / 'bias_fault.mcap'], tmp_path / 'b')
    assert rc == fleet.EXIT_DETECTED == 1
    # bad arguments: 2 with nothing run
    assert (
        main(
            [
                'fleet',
                str(tmp_path / 'none.mcap'),
                '--params',
                PARAMS,
                '--out',
                str(tmp_path / 'x'),
            ]
        )
        == 2
    )
    assert (
        main(
            [
                'fleet',
                str(BAGS / 'nominal.mcap'),
                '--params',
                PARAMS,
                '--out',
                str(tmp_path / 'x'),
                '--workers',
                '0',
            ]
        )
        == 2
    )
    assert not (tmp_path / 'x' / 'fleet.json').exists()


def test_resume_skips_what_is_done_with_the_same_config_and_content(fleet_dir, tmp_path):
    out = tmp_path / 'out'
    _fleet([fleet_dir], out)
    summary = out / 'flight2' / 'summary.json'
    mtime = summary.stat().st_mtime_ns
    first = json.loads((out / 'fleet.json').read_text())
    rc, doc = _fleet([fleet_dir], out)
    assert rc == 2 and doc['counts']['reused'] == 3  # the corrupt bag is retried, the others not
    assert summary.stat().st_mtime_ns == mtime
    assert [_strip(e) for e in doc['bags']] == [_strip(e) for e in first['bags']]
    # a bag rewritten (new mtime) is redone; so is every bag under another configuration
    bag = fleet_dir / 'veh_a' / 'flight2.mcap'
    os.utime(bag, ns=(bag.stat().st_atime_ns, bag.stat().st_mtime_ns + 10**9))
    _, doc = _fleet([fleet_dir], out)
    assert {e['name'] for e in doc['bags'] if not e['reused']} == {'flight2', 'corrupt'}
    _, doc = _fleet([fleet_dir], out, '--method', 'modified')
    assert doc['counts']['reused'] == 0 and doc['method'] == 'modified'
    _, doc = _fleet([fleet_dir], out, '--method', 'modified', '--force')
    assert doc['counts']['reused'] == 0


class _Bar:
    """progress_bar's stand-in: what the fleet told its bar."""

    def __init__(self, bars: list, total: int) -> None:
        self.total, self.n, self.closed = total, 0, False
        bars.append(self)

    def update(self, k: int = 1) -> None:
        self.n += k

    def close(self) -> None:
        self.closed = True


@pytest.fixture
def bars(monkeypatch):
    """Every progress bar fleet opens, recorded."""
    made: list[_Bar] = []
    monkeypatch.setattr(fleet, 'progress_bar', lambda total, desc, unit='it': _Bar(made, total))
    return made


def test_two_local_workers_and_a_loopback_dask_cluster_give_the_local_results(
    fleet_dir, tmp_path, bars
):
    """
    The same bits on 1 and 2 local workers and on a default loopback Dask cluster.

    Its nanny starts workers with OPENBLAS/OMP/MKL_NUM_THREADS=1; this process has 2 BLAS threads,
    which move the threshold design's root by ~1e-7 (blas.py): fleet runs every bag on one, so
    the results match without configuring the cluster. The progress bar counts every bag, each
    way.
    """
    distributed = pytest.importorskip('distributed')

    _, local = _fleet([fleet_dir], tmp_path / 'one')
    _, two = _fleet([fleet_dir], tmp_path / 'two', '--workers', '2')
    assert [_strip(e) for e in two['bags']] == [_strip(e) for e in local['bags']]
    with distributed.LocalCluster(
        host='127.0.0.1',
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
    ) as cluster:
        rc, remote = _fleet(
            [fleet_dir], tmp_path / 'dask', '--scheduler', cluster.scheduler_address
        )
    assert rc == 2
    assert [_strip(e) for e in remote['bags']] == [_strip(e) for e in local['bags']]
    assert [(b.total, b.n, b.closed) for b in bars] == [(4, 4, True)] * 3
    # a second run: the three ok bags counted at once as done, the corrupt one run again
    _fleet([fleet_dir], tmp_path / 'two', '--workers', '2')
    assert (bars[-1].total, bars[-1].n) == (4, 4)


def test_a_scheduler_that_cannot_be_reached_is_a_one_line_error(fleet_dir, tmp_path, capsys):
    pytest.importorskip('distributed')
    import dask

    with dask.config.set({'distributed.comm.timeouts.connect': '0.2s'}):
        rc = main(['fleet', str(fleet_dir), '--params', PARAMS, '--out', str(tmp_path / 'o'),
                   '--scheduler', 'tcp://127.0.0.1:9'])
    assert rc == 2
    assert '--scheduler tcp://127.0.0.1:9: cannot connect' in capsys.readouterr().err


def _stops_at(name: str, action):
    """Return run_replay doing ``action`` for the bag file ``name``, the real replay otherwise."""
    real = replay.run_replay

    def run(bag, *a, **k):
        if Path(bag).name == name and Path(bag).parent.name == 'veh_b':
            action()
        return real(bag, *a, **k)

    return run


def test_an_interrupted_run_keeps_what_it_did_and_the_next_continues(
    fleet_dir, tmp_path, monkeypatch, capsys
):
    out = tmp_path / 'out'

    def interrupt():
        raise KeyboardInterrupt

    monkeypatch.setattr(replay, 'run_replay', _stops_at('flight1.mcap', interrupt))
    assert main(['fleet', str(fleet_dir), '--params', PARAMS, '--out', str(out),
                 '--no-plots']) == 130
    assert '3 of 4 bags done' in capsys.readouterr().err
    doc = json.loads((out / 'fleet.json').read_text())
    assert doc['complete'] is False and 'Interrupted' in (out / 'fleet.md').read_text()
    assert [(e['name'], e['status']) for e in doc['bags']] == [
        ('veh_a__flight1', 'ok'), ('flight2', 'ok'), ('corrupt', 'error')]
    monkeypatch.undo()
    rc, doc = _fleet([fleet_dir], out)
    assert rc == 2 and doc['complete'] is True
    assert [(e['name'], e['reused']) for e in doc['bags']] == [
        ('veh_a__flight1', True), ('flight2', True), ('corrupt', False),
        ('veh_b__flight1', False)]


def test_a_worker_that_dies_is_its_bags_error_and_the_others_still_run(
    fleet_dir, tmp_path, monkeypatch
):
    """veh_b/flight1 kills its worker process (os._exit, as a crash or the OOM killer would)."""
    _, ref = _fleet([fleet_dir], tmp_path / 'ref')
    monkeypatch.setattr(replay, 'run_replay', _stops_at('flight1.mcap', lambda: os._exit(9)))
    rc, doc = _fleet([fleet_dir], tmp_path / 'out', '--workers', '2')
    assert rc == 2 and doc['complete'] is True
    by_name = {e['name']: e for e in doc['bags']}
    dead = by_name.pop('veh_b__flight1')
    assert dead['status'] == 'error' and dead['error'] == fleet.DIED and dead['vehicle'] == 'veh_b'
    assert not (tmp_path / 'out' / 'veh_b__flight1' / fleet.RUNNING_FILE).exists()
    # every other bag as in a run without the crash (the corrupt one still its own error)
    assert {n: _strip(e) for n, e in by_name.items()} == {
        e['name']: _strip(e) for e in ref['bags'] if e['name'] != 'veh_b__flight1'}
    # the next run, without the crash, does that bag and reuses the others
    monkeypatch.undo()
    _, doc = _fleet([fleet_dir], tmp_path / 'out', '--workers', '2')
    assert {e['name'] for e in doc['bags'] if not e['reused']} == {'veh_b__flight1', 'corrupt'}
    assert _strip(doc['bags'][3]) == _strip(ref['bags'][3])
    assert doc['bags'][3]['name'] == 'veh_b__flight1' and doc['bags'][3]['status'] == 'ok'


# ------------------------------------------------------------------ the report
def test_a_gyro_getting_noisier_log_by_log_is_on_the_watch_list(tmp_path):
    """
    One vehicle: three nominal flights, then one where gyro_2's noise is 3 x (from the start).

    Its calibrated noise estimate rises (measured 2.2 x the earlier logs' median), which puts it,
    and only it, on the watch list for its noise, though nothing reaches B; the report's noise
    figure plots it. A nominal log's estimate moves +-15 % between seeds (1.13, 1.06, 0.98 x
    the configured noise in three seeds), far from the list's 1.5 x.
    """
    logs = tmp_path / 'logs' / 'drone_7'
    logs.mkdir(parents=True)
    for k, extra in enumerate([[], [], [], ['--fault', 'gyro_2:noise:0:3']]):
        assert main(['simulate', str(logs / f'flight{k + 1}.mcap'), '--duration', '40',
                     '--seed', str(k + 1), *extra]) == 0
    rc, doc = _fleet([tmp_path / 'logs'], tmp_path / 'out')
    assert rc == 0  # nothing detected: the watch list is a reading aid, not a detection
    noise = {e['name']: e['sensors']['gyro_2']['noise_estimate'] for e in doc['bags']}
    earlier = sorted(noise[f'flight{k}'] for k in (1, 2, 3))
    assert noise['flight4'] >= fleet_report.WATCH_NOISE_RATIO * earlier[1]
    assert fleet_report.watch_list(doc['bags'], doc['sensors']) == [
        ('drone_7', 'gyro_2',
         f"noise estimate {noise['flight4'] / earlier[1]:.2f} x its median over 3 earlier "
         'logs (latest: flight4)')]
    md = (tmp_path / 'out' / 'fleet.md').read_text()
    assert '| drone_7 | gyro_2 | noise estimate' in md and md.count('| drone_7 | gyro_') == 1


def test_logs_are_placed_at_their_start_time_where_the_stamps_allow():
    import datetime as dt

    day = 86400.0
    logs = [{'first_stamp': 1.75e9 + k * day, 'name': f'l{k}'} for k in range(3)]
    x, label = fleet_report._x(logs)
    assert label == 'log start (UTC)' and x[2] - x[0] == dt.timedelta(days=2)
    # stamps from boot (no date), or two logs starting at the same stamp: one after the other
    for stamps in ([12.0, 30.0, 55.0], [1.75e9, 1.75e9, 1.75e9 + day]):
        x, label = fleet_report._x([{'first_stamp': s} for s in stamps])
        assert x == [1, 2, 3] and label.startswith('log (by start stamp')
    # the watch list takes the logs in time order, whatever order the bags were found in
    entry = {'status': 'ok', 'vehicle': 'v', 'isolations': [], 'detections_not_isolable': []}
    rows = [{**entry, 'name': n, 'first_stamp': 1.75e9 + t * day,
             'sensors': {'g': {'noise_estimate': v, 'max_llr_fraction_of_threshold': 0.1}}}
            for n, t, v in (('late', 3, 3.0), ('a', 0, 1.0), ('b', 1, 1.1), ('c', 2, 0.9))]
    assert [r[:2] for r in fleet_report.watch_list(rows, ['g'])] == [('v', 'g')]
    rows[0]['first_stamp'] = 1.75e9 - day  # now the earliest: nothing rises
    assert fleet_report.watch_list(rows, ['g']) == []


# ------------------------------------------------------------------ replay --summary-only
@pytest.mark.parametrize('block', [4096, 257])  # one block, and maxima folded over 12 blocks
def test_summary_only_gives_the_full_replays_summary(tmp_path, monkeypatch, block, compiled):
    monkeypatch.setattr(replay._Peaks, 'BLOCK', block)
    cfg = replay.load_config(PARAMS, None)
    full = _full_replay('bias_fault', tmp_path / 'full')
    only = replay.run_replay(BAGS / 'bias_fault.mcap', cfg, tmp_path / 'only', summary_only=True)
    if compiled:
        assert (
            type(only.pipeline.monitor).__name__ == 'FastMonitor'
            and only.pipeline.monitor.fast_epochs > 1000
        )
        assert _close(_strip(only.summary), _strip(full.summary))
        assert _close(list(only.series.fraction_max()), list(full.series.fraction_max()))
        assert _close(list(only.series.llr_max()), list(full.series.llr_max()))
    else:
        assert _strip(only.summary) == _strip(full.summary)
        assert list(only.series.fraction_max()) == list(full.series.fraction_max())
        assert list(only.series.llr_max()) == list(full.series.llr_max())
    assert sorted(p.name for p in (tmp_path / 'only').iterdir()) == ['summary.json']


def test_replay_cli_summary_only(tmp_path, capsys):
    assert (
        main(['replay', str(BAGS / 'nominal.mcap'), '--out', str(tmp_path), '--summary-only']) == 0
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ['summary.json']
    assert 'fdi.mcap' not in capsys.readouterr().out
