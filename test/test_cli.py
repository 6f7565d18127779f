"""`redundant-imu-fdi` subcommands: simulate, replay, montecarlo, threshold, results --quick."""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path
import re
import subprocess
import sys

import numpy as np
import pytest
from redundant_imu_fdi.bag.reader import bag_topics, read_samples, read_truth
from redundant_imu_fdi.bag.typestore import typestore
from redundant_imu_fdi.cli.main import main
from rosbags.rosbag2 import Reader, Writer

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / 'bags'
TOPICS = [f'/gyros/gyro_{i}' for i in range(1, 7)]
OUTPUTS = ('/redundant_imu_fdi/fused_imu', '/redundant_imu_fdi/health', '/diagnostics',
           '/redundant_imu_fdi/isolation_events')
STAMP0 = 1700000000.0


def _console_script() -> list[str]:
    exe = Path(sys.executable).parent / 'redundant-imu-fdi'
    return [str(exe)] if exe.exists() else [sys.executable, '-m', 'redundant_imu_fdi.cli.main']


def _samples(bag: Path) -> list[tuple[int, float, float]]:
    return list(read_samples(bag, TOPICS, ['imu'], ['x']))


# ------------------------------------------------------------------ simulate
@pytest.mark.parametrize('rate', [50, 200, 1000])
def test_simulate_writes_the_input_convention_at_any_rate(tmp_path, rate):
    out = tmp_path / f'r{rate}.mcap'
    rc = main(['simulate', str(out), '--rate', str(rate), '--duration', '2', '--seed', '4',
               '--fault', 'gyro_2:bias:1.0:10', '--fault', '4:stuck:1.5'])
    assert rc == 0
    topics = bag_topics(out)
    assert all(topics[t] == 'sensor_msgs/msg/Imu' for t in TOPICS)
    samples = _samples(out)
    assert len(samples) == 2 * rate * 6
    stamps = sorted({s for _, s, _ in samples})
    assert stamps[0] == pytest.approx(STAMP0)
    assert np.diff(stamps) == pytest.approx(1.0 / rate, abs=1e-6)
    truth = read_truth(out)
    assert truth is not None and truth.true_rate.shape == (2 * rate, 3)
    assert {(f['sensor'], f['kind']) for f in truth.faults} >= {(1, 'bias'), (4, 'stuck')} or \
        len(truth.faults) == 2


def test_simulate_sqlite3_and_bad_fault_spec(tmp_path):
    out = tmp_path / 'run.db3'
    assert (
        main(['simulate', str(out), '--storage', 'sqlite3', '--duration', '1', '--errors', 'none'])
        == 0
    )
    assert len(_samples(out)) == 50 * 6
    assert main(['simulate', str(tmp_path / 'x.mcap'), '--fault', 'gyro_9:bias:1']) == 2
    assert main(['simulate', str(tmp_path / 'x.mcap'), '--fault', '1:warp:1']) == 2


# ------------------------------------------------------------------ replay
@pytest.fixture(scope='module')
def bias_replay(tmp_path_factory):
    out = tmp_path_factory.mktemp('bias')
    assert main(['replay', str(BAGS / 'bias_fault.mcap'), '--out', str(out)]) == 0
    return out


def test_replay_isolates_gyro_3_and_writes_the_summary_schema(bias_replay):
    s = json.loads((bias_replay / 'summary.json').read_text())
    assert isinstance(s['epochs'], int) and s['epochs'] == 60 * 50  # one epoch per sample-set
    assert s['rejected_samples'] == 0 and isinstance(s['rejected_by_reason'], dict)
    assert s['method'] == 'advanced' and s['threshold'] > 0 and len(s['config_digest']) == 64
    assert s['bag'].endswith('bias_fault.mcap')
    assert len(s['isolations']) == 1 and s['detections_not_isolable'] == []
    ev = s['isolations'][0]
    assert ev['sensor'] == 'gyro_3' and ev['index'] == 2 and ev['reason'] == 'sprt'
    # A 10 sigma bias (F/N = 10, I = 25 per sample): isolation within a second of the
    # onset at 1700000045.0, the onset estimate at most a second before it.
    assert 1700000045.0 <= ev['stamp'] < 1700000046.0
    assert ev['llr'] >= ev['threshold'] == pytest.approx(s['threshold'])
    assert 1700000044.0 <= ev['onset_stamp'] <= ev['stamp']
    assert s['active_sensors_final'] == ['gyro_1', 'gyro_2', 'gyro_4', 'gyro_5', 'gyro_6']


def test_replay_mcap_holds_inputs_and_outputs(bias_replay):
    store = typestore()
    with Reader(bias_replay / 'fdi.mcap') as reader:
        conns = {c.topic: c for c in reader.connections}
        assert set(TOPICS) | set(OUTPUTS) <= set(conns)
        counts = {t: sum(c.msgcount for c in reader.connections if c.topic == t) for t in conns}
        assert counts['/gyros/gyro_1'] == 3000 and counts['/redundant_imu_fdi/fused_imu'] == 3000
        # 1 Hz of stamp time + on the event / mode changes
        assert 60 <= counts['/diagnostics'] <= 70
        events = [store.deserialize_cdr(d, c.msgtype) for c, _, d in
                  reader.messages(connections=[conns['/redundant_imu_fdi/isolation_events']])]
        assert [e.sensor_name for e in events] == ['gyro_3']
        # definitions for Foxglove / PlotJuggler
        assert all(c.msgdef.data for c in reader.connections)
    for png in ('llr.png', 'parity.png'):
        assert (bias_replay / png).stat().st_size > 5000


def test_replay_nominal_isolates_nothing(tmp_path):
    # summary.json alone (--summary-only: the same summary as the full pass, test_fleet.py's
    # test_summary_only_gives_the_full_replays_summary; the full pass is bias_replay's)
    assert main(['replay', str(BAGS / 'nominal.mcap'), '--out', str(tmp_path),
                 '--summary-only']) == 0
    s = json.loads((tmp_path / 'summary.json').read_text())
    assert s['isolations'] == [] and s['detections_not_isolable'] == []
    assert len(s['active_sensors_final']) == 6


def test_replay_a_simulated_200_hz_bag_with_another_fault(tmp_path):
    bag = tmp_path / 'sim.mcap'
    # the default calibration (30 s) first, then the fault 4 s into monitoring
    assert main(['simulate', str(bag), '--rate', '200', '--duration', '38', '--seed', '77',
                 '--fault', 'gyro_5:bias:34:10']) == 0
    params = tmp_path / 'p.yaml'
    params.write_text('/**:\n  ros__parameters:\n    sample_rate: 200.0\n')
    # what is asked of the rate and the fault is in summary.json: --summary-only gives the full
    # pass's summary (test_fleet.py), at a fifteenth of its CPU (no fdi.mcap written)
    assert main(['replay', str(bag), '--params', str(params), '--out', str(tmp_path / 'o'),
                 '--summary-only']) == 0
    s = json.loads((tmp_path / 'o' / 'summary.json').read_text())
    assert [e['sensor'] for e in s['isolations']] == ['gyro_5']
    assert STAMP0 + 34.0 <= s['isolations'][0]['stamp'] < STAMP0 + 35.0


def _rewrite_damaged(src: Path, dst: Path) -> int:
    """Copy src with gyro_2 NaNs, a gyro_4 gap and swapped (out-of-order) gyro_1 messages."""
    store = typestore()
    damaged = 0
    with Reader(src) as reader, Writer(dst, version=9) as writer:
        conns = {
            c.id: writer.add_connection(c.topic, c.msgtype, typestore=store)
            for c in reader.connections
        }
        held = None
        for k, (c, ts, data) in enumerate(reader.messages()):
            if c.topic == '/gyros/gyro_2' and k % 37 == 0:
                msg = store.deserialize_cdr(data, c.msgtype)
                msg.angular_velocity.x = math.nan
                data = store.serialize_cdr(msg, c.msgtype)
                damaged += 1
            if c.topic == '/gyros/gyro_4' and STAMP0 + 40.0 <= ts * 1e-9 < STAMP0 + 40.2:
                continue  # a 0.2 s gap, while monitoring
            if c.topic == '/gyros/gyro_1' and k % 101 == 0 and held is None:
                held = (conns[c.id], ts, data)  # written after the next one: out of order
                continue
            writer.write(conns[c.id], ts, data)
            if held is not None and c.topic == '/gyros/gyro_1':
                writer.write(*held)
                held = None
    return damaged


def test_replay_processes_nans_gaps_and_out_of_order(tmp_path):
    bag = tmp_path / 'damaged'
    n_nan = _rewrite_damaged(BAGS / 'nominal.mcap', bag)
    assert main(['replay', str(bag), '--out', str(tmp_path / 'o'), '--no-plots']) == 0
    s = json.loads((tmp_path / 'o' / 'summary.json').read_text())
    assert s['rejected_samples'] >= n_nan > 0  # every NaN rejected and counted
    assert (
        s['rejected_by_reason'] and sum(s['rejected_by_reason'].values()) == s['rejected_samples']
    )
    assert s['epochs'] >= 2900  # nearly every sample-set still processed
    assert s['isolations'] == []


@pytest.mark.parametrize('key', ['/**', 'redundant_imu_fdi'])
def test_replay_params_file_with_either_key_and_method_override(tmp_path, key):
    """
    A parameter file under either key applies; --method overrides the file's.

    What is checked is in summary.json, so --summary-only (the same summary as the full pass,
    test_fleet.py's test_summary_only_gives_the_full_replays_summary; the same load_config).
    """
    params = tmp_path / 'p.yaml'
    params.write_text(
        f'{key}:\n  ros__parameters:\n    method: modified\n    calibration_time: 5.0\n'
    )
    out = tmp_path / 'o'
    bag = str(BAGS / 'bias_fault.mcap')
    assert main(['replay', bag, '--params', str(params), '--out', str(out),
                 '--summary-only']) == 0
    s = json.loads((out / 'summary.json').read_text())
    assert s['method'] == 'modified' and s['isolations'][0]['sensor'] == 'gyro_3'
    assert s['threshold'] > 0 and s['epochs'] == 3000
    assert main(['replay', bag, '--params', str(params), '--method', 'glt', '--out', str(out),
                 '--summary-only']) == 0
    s2 = json.loads((out / 'summary.json').read_text())
    assert s2['method'] == 'glt' and s2['config_digest'] != s['config_digest']


def _one_line_error(capsys, argv) -> str:
    """Run argv in-process: exit 2 and one line on stderr (a traceback would raise here)."""
    assert main(argv) == 2, argv
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def test_exit_2_with_one_line_reason(tmp_path, capsys):
    """
    A bag or parameter file replay cannot use: exit 2, one stderr line naming it.

    The first case through the installed console script (its exit status and stderr as a shell
    sees them: the argv path, nothing printed at import); the others call the same entry point,
    main(argv), in-process (each process would cost ~1.5 s of imports and prove nothing more).
    """
    garbage = tmp_path / 'garbage.mcap'
    garbage.write_bytes(b'not a bag at all' * 10)
    other = tmp_path / 'other.yaml'
    other.write_text('/**:\n  ros__parameters:\n    sensor_topics: [/a, /b, /c, /d, /e, /f]\n')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    noise_std: -1.0\n')
    out = ['--out', str(tmp_path / 'o')]
    p = subprocess.run(
        _console_script() + ['replay', str(garbage), *out],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and 'garbage.mcap' in lines[0], p.stderr
    cases = [
        (['replay', str(garbage)], 'garbage.mcap'),
        (['replay', str(tmp_path / 'missing.mcap')], 'missing.mcap'),
        (['replay', str(BAGS / 'nominal.mcap'), '--params', str(other)], 'topics'),
        (['replay', str(BAGS / 'nominal.mcap'), '--params', str(bad)], 'noise_std'),
    ]
    for argv, word in cases:
        line = _one_line_error(capsys, argv + out)
        assert word in line, (argv, line)


def test_bad_inputs_get_one_line_never_a_traceback(tmp_path, capsys):
    """Each bad input once, with the word its one line must hold."""
    afile = tmp_path / 'afile'
    afile.write_text('x')
    nominal = str(BAGS / 'nominal.mcap')
    cases = [
        (['replay', nominal, '--out', str(afile)], 'not a directory'),
        (['replay', nominal, '--out', str(afile / 'sub')], 'cannot write there'),
        (['replay', nominal, '--out', '/proc/redundant_imu_fdi_test/out'], 'cannot write there'),
        (['simulate', str(tmp_path / 'big.mcap'), '--duration', '1e9'], 'of memory'),
        (
            [
                'simulate',
                str(tmp_path / 'late.mcap'),
                '--duration',
                '10',
                '--fault',
                'gyro_3:bias:45:10',
            ],
            'after the last sample',
        ),
        (['threshold', '--mtbf', '1e300', '--a1-ratio', '6'], 'false_alarm_mtbf'),
        (['threshold', '--mtbf', '1e7', '--a1-ratio', '1e6'], '--a1-ratio'),
        (['montecarlo', '--fn', '5..2', '--runs', '10', '--out', str(tmp_path / 'mc')], '--fn'),
    ]
    for argv, word in cases:
        line = _one_line_error(capsys, argv)
        assert word in line, (argv, line)
    assert not (tmp_path / 'big.mcap').exists() and not (tmp_path / 'late.mcap').exists()
    assert '1e+09 s at 50 Hz: 5e+10 sample-sets' in _one_line_error(
        # the size, with the reason
        capsys, ['simulate', str(tmp_path / 'big.mcap'), '--duration', '1e9'])


def test_threshold_at_the_a1_ratio_bound_prints_an_unbounded_mtbf(capsys):
    """F/N = 100: the chain's ARL is beyond double precision (inf), printed, not divided by."""
    assert main(['threshold', '--mtbf', '1e7', '--a1-ratio', '100']) == 0
    rows = [
        line.split()
        for line in capsys.readouterr().out.splitlines()
        if line.split()[:1] == ['arl']
    ]
    assert rows and rows[0][-1] == 'inf'


def _rewrite(src: Path, dst: Path, retype: str | None = None, drop=None) -> None:
    """
    Copy src.

    ``retype``: that topic written as std_msgs/Float64; ``drop(topic, k)``: skip the k-th message
    of a topic.
    """
    store = typestore()
    seen: dict[str, int] = {}
    with Reader(src) as reader, Writer(dst, version=9) as writer:
        conns = {
            c.id: writer.add_connection(
                c.topic,
                'std_msgs/msg/Float64' if c.topic == retype else c.msgtype,
                typestore=store,
            )
            for c in reader.connections
        }
        for c, ts, data in reader.messages():
            k = seen[c.topic] = seen.get(c.topic, -1) + 1
            if drop is not None and drop(c.topic, k):
                continue
            if c.topic == retype:
                data = store.serialize_cdr(
                    store.types['std_msgs/msg/Float64'](data=1.0), 'std_msgs/msg/Float64'
                )
            writer.write(conns[c.id], ts, data)


def test_replay_warns_about_a_wrong_typed_topic_and_names_it(tmp_path, capsys):
    bag = tmp_path / 'wrong'
    _rewrite(BAGS / 'nominal.mcap', bag, retype='/gyros/gyro_4')
    # --summary-only: the warning and topics_not_read come from the same code in both passes
    # (cli/replay.py, topics_not_read and _warn_not_read after the bag's overview), and the
    # timeout the summary reports is the full pass's (test_fleet.py's test_summary_only_gives_
    # the_full_replays_summary; a timeout in both Monitors: test_fast_equivalence.py)
    assert main(['replay', str(bag), '--out', str(tmp_path / 'o'), '--summary-only']) == 0
    err = capsys.readouterr().err
    assert 'warning: /gyros/gyro_4 (gyro_4) is recorded as std_msgs/msg/Float64' in err
    s = json.loads((tmp_path / 'o' / 'summary.json').read_text())
    assert s['topics_not_read'] == [
        {
            'sensor': 'gyro_4',
            'topic': '/gyros/gyro_4',
            'configured': 'sensor_msgs/msg/Imu',
            'found': ['std_msgs/msg/Float64'],
        }
    ]
    # and what that means: gyro_4 never came, so it is isolated by timeout (as in the node)
    assert [(e['sensor'], e['reason']) for e in s['isolations']] == [('gyro_4', 'timeout')]


def test_replay_counts_dropped_sets(tmp_path):
    """
    gyro_4 loses messages 1500-1509 and every gyro loses 2000-2004.

    10 incomplete and 5 missing sets in summary.json (dropped sets are counted, never silent).
    """
    bag = tmp_path / 'dropped'
    _rewrite(BAGS / 'nominal.mcap', bag, drop=lambda topic, k: topic.startswith('/gyros/') and (
        (topic == '/gyros/gyro_4' and 1500 <= k < 1510) or 2000 <= k < 2005))
    assert main(['replay', str(bag), '--out', str(tmp_path / 'o'), '--no-plots']) == 0
    s = json.loads((tmp_path / 'o' / 'summary.json').read_text())
    assert (s['incomplete_sets'], s['missing_sets']) == (10, 5)
    assert s['epochs'] == 3000 - 5 and s['isolations'] == [] and s['topics_not_read'] == []


# ------------------------------------------------------------------ threshold
def test_threshold_prints_both_designs_and_refuses_small_alpha(capsys):
    assert (
        main(['threshold', '--a1-ratio', '6', '--noise', '4.8481e-6', '--mtbf', '9.4608e7']) == 0
    )
    out = capsys.readouterr().out
    rows = {
        line.split()[0]: line.split()
        for line in out.splitlines()
        if line.split()[:1] in (['arl'], ['eq7'])
    }
    b_arl, b_eq7 = float(rows['arl'][1]), float(rows['eq7'][1])
    # eq. (7): ln(a1^2/(2 sigma_p^2) T), a1 = 3 sigma, sigma_p^2 = sigma^2/2, T = 3 y at 50 Hz
    assert b_eq7 == pytest.approx(math.log(9.0 * 9.4608e7 * 50.0), abs=1e-3)
    # the ARL design meets the target: the system MTBF it prints is >= the 26280 h asked
    assert float(rows['arl'][4]) >= 26280 * 0.99 and 15 < b_arl < 40
    assert main(['threshold', '--a1-ratio', '2', '--mtbf', '3600']) == 2  # alpha = 1.41 <= 1.596
    assert '<= 1.59' in capsys.readouterr().err  # the reason: alpha below 2 sqrt(2/pi)


# ------------------------------------------------------------------ montecarlo, results
def test_montecarlo_small_run_writes_csv_json_png(tmp_path, capsys):
    out = tmp_path / 'mc'
    assert (
        main(
            [
                'montecarlo',
                '--runs',
                '400',
                '--fn',
                '0,10',
                '--methods',
                'advanced',
                '--seed',
                '2',
                '--chunk',
                '200',
                '--out',
                str(out),
            ]
        )
        == 0
    )
    with (out / 'montecarlo.csv').open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r['method'] for r in rows] == ['advanced', 'advanced']
    p10 = rows[1]
    # see test_montecarlo: ~100 % correct at F/N = 10, a false alarm within 400 x 15 s ~ 1e-4
    assert float(p10['correct_pct']) > 95.0 and float(p10['false_pct']) <= 1.0
    assert float(p10['delay_mean_s']) >= float(p10['lorden_bound_s']) * 0.5
    assert json.loads((out / 'montecarlo.json').read_text())['runs'] == 400
    assert (out / 'montecarlo_isolation.png').exists() and (out / 'montecarlo_delay.png').exists()
    assert main(['montecarlo', '--methods', 'nope', '--runs', '10', '--out', str(out)]) == 2


def test_results_quick(tmp_path):
    from redundant_imu_fdi.cli import results

    assert results.main(['--quick', '--out', str(tmp_path)]) == 0
    page = (tmp_path / 'results.md').read_text()
    assert 'make results' in page and 'differs from the paper' in page
    figs = sorted(p.name for p in (tmp_path / 'figures').glob('*.png'))
    assert len(figs) >= 8
    for name in figs:
        assert name in page
    # the real-recordings section on the committed excerpt (--quick's source), so the page
    # has its real-IMU figures without the full recordings
    assert (
        '## Real recordings' in page and 'realdata_mimu4444_exp1_excerpt_stat_vs_rate.png' in figs
    )
    after = next(ln for ln in page.splitlines() if ln.startswith('| after (defaults)'))
    assert '| 0 of 24 / 0 / 0.' in after, after  # no isolation, no event, peak below B
    inj = re.search(
        r'from ([\d.]+) s: ([\d.]+) s; with it imu5_gy, imu5_gz; other isolations none', page
    )
    assert inj and 30.0 <= float(inj.group(1)) and float(inj.group(2)) <= 20.0, inj
    # --quick leaves out the accelerometer injection run (test_realdata_excerpt.py isolates the
    # same 1 m/s^2 bias at rest on the excerpt) and says so in the accelerometers' row
    arow = [ln for ln in page.splitlines() if ln.startswith('| mimu4444_exp1_excerpt | ')
            and ln.endswith('| not run with --quick |')]
    assert len(arow) == 1 and arow[0].count('|') == 10, arow  # the 9 columns of ACCEL_HEAD
