"""
The threshold seed of a test run (scripts/threshold_seed.py, test/conftest.py).

The seed only saves time if it holds the same B a test would design itself (on one BLAS thread,
as every design of the package), under the tag of one-thread root-finds, and only while
core/threshold.py is the code that made it.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys

import conftest
import pytest
from redundant_imu_fdi import blas, threshold_cache
from redundant_imu_fdi.core import threshold
from script_loader import load_script

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / 'scripts' / 'threshold_seed.py'
#: two chain roots (0.2-0.7 s of CPU each) and one the chain never runs for (B_MIN: alpha 20
#: alarms at the first sample)
ENTRIES = [('1', 3.0, 10000.0), ('1', 6.0, 1000.0), ('1', 20.0, 100.0)]


def _script():
    return load_script(SCRIPT, 'threshold_seed')


def _designs(path: Path, entries) -> Path:
    path.write_text('# test\n' + ''.join(f'{th} {a!r} {t!r}\n' for th, a, t in entries))
    return path


def _in_process(monkeypatch, *argv: str) -> int:
    """
    Run the script's main(argv) in this process, its side effects undone afterwards.

    ``build`` points XDG_CACHE_HOME at the seed and refills threshold.KNOWN_ROOTS when it
    computes: both are restored at the test's end. The script's own process (argv, exit
    code, spawned workers) is the first build's subprocess.
    """
    monkeypatch.setenv('XDG_CACHE_HOME', os.environ.get('XDG_CACHE_HOME', ''))
    monkeypatch.setattr(threshold, 'KNOWN_ROOTS', dict(threshold.KNOWN_ROOTS))
    return _script().main(list(argv))


def test_build_holds_the_roots_the_chain_gives_under_the_one_thread_tag(
        tmp_path, monkeypatch, capsys):
    designs = _designs(tmp_path / 'designs.txt', ENTRIES)
    out = subprocess.run([sys.executable, str(SCRIPT), 'build', str(tmp_path / 'seed'),
                          '--designs', str(designs), '--jobs', '2'],
                         capture_output=True, text=True, check=True, timeout=120)
    seed = Path(out.stdout.strip())
    assert seed.parent.parent == _script().seed_dir(tmp_path / 'seed')
    assert '3 roots' in out.stderr
    by_tag = json.loads(seed.read_text())['by_tag']
    with blas.one_thread():
        assert 'blas threads 1' in threshold_cache.tag()
        for _, a, t in ENTRIES:  # the same bits as this process's one-thread root-find
            b = threshold.threshold_for_arl(a, t)
            assert by_tag[threshold_cache.tag()][f'{a!r}:{t!r}'] == b
    # a second build finds them all and computes nothing
    capsys.readouterr()
    assert _in_process(monkeypatch, 'build', str(tmp_path / 'seed'), '--designs',
                       str(designs)) == 0
    again = capsys.readouterr()
    assert again.out.strip() == str(seed) and 'roots' not in again.err
    # record lists what the seed holds
    listed = tmp_path / 'listed.txt'
    assert _in_process(monkeypatch, 'record', str(seed), '--designs', str(listed)) == 0
    assert sorted(_script().read_designs(listed)) == sorted(ENTRIES)


def test_the_seed_is_keyed_by_the_chain_code(tmp_path, monkeypatch):
    mod = _script()
    base = tmp_path / 'seed'
    first = mod.seed_dir(base)
    copy = tmp_path / 'threshold.py'
    copy.write_bytes(mod.THRESHOLD_PY.read_bytes())
    monkeypatch.setattr(mod, 'THRESHOLD_PY', copy)
    assert mod.seed_dir(base) == first
    copy.write_bytes(copy.read_bytes() + b'\n# changed\n')
    assert mod.seed_dir(base) != first  # a changed chain never reads the old roots


def test_a_malformed_designs_line_is_named(tmp_path, monkeypatch):
    bad = tmp_path / 'd.txt'
    bad.write_text('# ok\n1 3.0 10000.0\nall 3.0 10000.0\n')  # 'all': no count now
    # SystemExit with a message: the interpreter prints it to stderr and exits 1
    with pytest.raises(SystemExit) as info:
        _in_process(monkeypatch, 'build', str(tmp_path / 's'), '--designs', str(bad))
    message = info.value.code
    assert isinstance(message, str) and 'd.txt:3:' in message and "'all 3.0 10000.0'" in message


def test_a_run_gives_its_roots_back_to_the_seed(tmp_path):
    seed = tmp_path / 'seed.json'
    seed.write_text(json.dumps({'by_tag': {'a': {'1.0:2.0': 3.0}, 'b': {'4.0:5.0': 6.0}}}))
    run = tmp_path / 'run'
    (run / conftest.ROOTS_FILE).parent.mkdir(parents=True)
    (run / conftest.ROOTS_FILE).write_text(
        json.dumps({'by_tag': {'a': {'1.0:2.0': 3.0, '7.0:8.0': 9.0}, 'c': {'1.5:2.5': 0.5}}}))
    conftest._give_back(run, seed)
    assert json.loads(seed.read_text())['by_tag'] == {
        'a': {'1.0:2.0': 3.0, '7.0:8.0': 9.0}, 'b': {'4.0:5.0': 6.0}, 'c': {'1.5:2.5': 0.5}}
    conftest._give_back(tmp_path / 'no_run', seed)  # a run that designed nothing: unchanged
    assert json.loads(seed.read_text())['by_tag']['c'] == {'1.5:2.5': 0.5}


PROBE = """
import pytest


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(items):
    for item in items:
        layer = [m for m in ('unit', 'dds', 'slow', 'linter') if item.get_closest_marker(m)]
        serial = 'serial' if item.get_closest_marker('serial') else ''
        print('PROBE', item.nodeid, ','.join(layer), serial, sep='\\t')
"""


def test_every_test_gets_its_one_layer(tmp_path):
    """
    Layers by what a test reaches: a node module is dds, a configuration module unit.

    make test's one-process pass (marker serial) holds the dds layer and the bench's node runs
    (slow, started by the bench's own runner: conftest.SERIAL), and nothing of a unit module nor
    the bench's report (slow, no node).
    """
    (tmp_path / 'layer_probe.py').write_text(PROBE)
    env = {**os.environ, 'PYTHONPATH': str(tmp_path)}
    out = subprocess.run(
        [sys.executable, '-m', 'pytest', '--collect-only', '-q', '-p', 'layer_probe',
         '-p', 'no:cacheprovider', 'test/test_node.py', 'test/test_config.py',
         'test/test_bench.py'],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    rows = [line.split('\t')[1:] for line in out.stdout.splitlines()
            if line.startswith('PROBE\t')]
    assert rows, out.stdout + out.stderr
    layers = {(r[0].split('::')[0], r[1], r[2]) for r in rows
              if not r[0].startswith('test/test_bench.py')}
    assert layers == {('test/test_node.py', 'dds', 'serial'), ('test/test_config.py', 'unit', '')}
    bench = {r[0].split('::')[1].split('[')[0]: (r[1], r[2]) for r in rows
             if r[0].startswith('test/test_bench.py')}
    node_runs = {k.split('::')[1] for k in conftest.SERIAL if k.startswith('test_bench.py::')}
    assert node_runs and {k for k, v in bench.items() if v == ('slow', 'serial')} == node_runs
    assert {v for k, v in bench.items() if k not in node_runs} == {('slow', '')}, bench


def test_each_xdist_worker_has_a_domain_of_its_own():
    """Workers of one run never share a ROS_DOMAIN_ID, and every one is a valid Fast DDS domain."""
    assert conftest.worker_domain(150, None) == 150  # one process: the run's domain
    for base in (0, 100, 199, 231, conftest.MAX_DOMAIN):
        domains = [conftest.worker_domain(base, f'gw{k}') for k in range(4)]
        assert len(set(domains)) == 4, (base, domains)
        assert all(0 <= d <= conftest.MAX_DOMAIN for d in domains), (base, domains)
    assert os.environ['ROS_DOMAIN_ID'] == str(conftest.worker_domain(
        int(os.environ[conftest.RUN_DOMAIN_ENV]), os.environ.get('PYTEST_XDIST_WORKER')))


def test_each_test_process_starts_with_the_seeds_roots():
    """
    Check that conftest loads the run's roots into every test process (each xdist worker).

    Not only the processes FdiSession starts: a Monitor built in a test designs from them too.
    The roots checked are those the designs file lists: the seed held them before the run began,
    while a run beside this one (``make test``'s serial pass) may give others back to it later.
    """
    seed = os.environ.get(conftest.SEED_ENV)
    if not seed or not Path(seed).is_file():
        pytest.skip('no threshold seed for this run (make test / make test-fast give one)')
    listed = {f'{a!r}:{t!r}' for _, a, t in _script().read_designs(_script().DESIGNS)}
    roots = {k: b for k, b in
             json.loads(Path(seed).read_text())['by_tag'].get(threshold_cache.tag(), {}).items()
             if k in listed}
    if not roots:
        pytest.skip('the seed holds no root of this process tag')
    for key, b in roots.items():
        a, t = (float(x) for x in key.split(':'))
        assert threshold.KNOWN_ROOTS.get((a, t)) == b, key


def test_the_run_cache_is_written_after_a_test_only_when_a_root_is_new(monkeypatch, tmp_path):
    """
    After a test, conftest saves the roots only if one is new to what this process wrote.

    The others skip threshold_cache.save (its file read and threadpoolctl tag, ~4.5 ms a test).
    """
    calls = []
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path))
    monkeypatch.setattr(threshold_cache, 'save', lambda: calls.append(dict(threshold.KNOWN_ROOTS)))
    monkeypatch.setattr(conftest, '_SAVED', {})
    monkeypatch.setattr(threshold, 'KNOWN_ROOTS', {(3.0, 10000.0): 1.5})
    conftest.pytest_runtest_logfinish('a', None)
    conftest.pytest_runtest_logfinish('b', None)  # nothing new: no save
    assert calls == [{(3.0, 10000.0): 1.5}]
    threshold.KNOWN_ROOTS[(6.0, 1000.0)] = 2.5
    conftest.pytest_runtest_logfinish('c', None)
    assert len(calls) == 2 and calls[1] == {(3.0, 10000.0): 1.5, (6.0, 1000.0): 2.5}
    # another cache file (a test that pointed XDG_CACHE_HOME elsewhere) is written anew
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path / 'other'))
    conftest.pytest_runtest_logfinish('d', None)
    assert len(calls) == 3
