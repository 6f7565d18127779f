"""
Importers never change data silently, and the small errors a new user meets are one clear line.

CSV (formats/csv_table.py): a non-numeric cell, time going backwards, two different samples at
one time and times in ms declared as s are errors naming the row (the file's line) and the
column; rows repeated exactly and rows with only some gyro cells are dropped with a count, on
stderr and in OUT.params.yaml. A header-only ULog, an empty directory given as a bag and a
non-unit axis of gyro_1 are one-line errors that say what is wrong.
"""
from __future__ import annotations

from pathlib import Path

import pytest
from redundant_imu_fdi.cli.main import main
from redundant_imu_fdi.formats import load
import yaml

MAPPING = {'time': {'column': 't', 'unit': 's'},
           'imus': {'a': {'gyro': ['ax', 'ay', 'az']}, 'b': {'gyro': ['bx', 'by', 'bz']}}}


def _table(tmp_path: Path, rows: list[str], mapping: dict = MAPPING) -> Path:
    path = tmp_path / 'log.csv'
    path.write_text('t,ax,ay,az,bx,by,bz\n' + '\n'.join(rows) + '\n')
    (tmp_path / 'log.yaml').write_text(yaml.safe_dump(mapping))
    return path


def _rows(n: int = 200, dt: float = 0.01) -> list[str]:
    return [f'{k * dt:.6f},{k},{k + 1},{k + 2},{-k},{-k - 1},{-k - 2}' for k in range(n)]


def _import_error(path: Path, tmp_path: Path, capsys) -> str:
    assert main(['import', str(path), '--out', str(tmp_path / 'o.mcap')]) == 2
    return capsys.readouterr().err


def test_a_non_numeric_cell_is_an_error_naming_row_and_column(tmp_path, capsys):
    rows = _rows()
    rows[41] = rows[41].replace(',42,', ',ERR,', 1)  # file line 43 (header = line 1)
    err = _import_error(_table(tmp_path, rows), tmp_path, capsys)
    assert "row 43, column 'ay': 'ERR' is not a number" in err
    assert len(err.strip().splitlines()) == 1


def test_empty_and_nan_cells_are_missing_values_not_errors(tmp_path):
    rows = _rows()
    rows[10] = rows[10].split(',', 1)[0] + ',,,,' + ','.join(rows[10].split(',')[4:])
    rows[11] = rows[11].split(',', 1)[0] + ',nan,nan,nan,' + ','.join(rows[11].split(',')[4:])
    rec = load(_table(tmp_path, rows))
    a, b = rec.imus
    assert a.n == 198 and b.n == 200  # a has no sample at those two rows; b has all
    assert rec.info['warnings'] == []


def test_time_going_backwards_is_an_error_naming_both_rows(tmp_path, capsys):
    rows = _rows()
    t, rest = rows[100].split(',', 1)
    rows[100] = '0.500000,' + rest  # 1.00 s -> 0.50 s at file line 102
    err = _import_error(_table(tmp_path, rows), tmp_path, capsys)
    assert "row 102, column 't': time 0.5 s goes back from 0.99 s (row 101)" in err


def test_duplicated_rows_are_dropped_with_a_count_in_params_and_stderr(tmp_path, capsys):
    rows = _rows()
    rows = rows[:50] + rows[50:60] + rows[50:60] + rows[60:]  # 10 rows written twice
    rows.sort(key=lambda r: float(r.split(',')[0]))  # time never goes back
    path = _table(tmp_path, rows)
    out = tmp_path / 'o.mcap'
    assert main(['import', str(path), '--out', str(out)]) == 0
    err = capsys.readouterr().err
    assert 'a: 10 rows repeated exactly' in err and 'b: 10 rows repeated exactly' in err
    params = (tmp_path / 'o.params.yaml').read_text()
    assert '# Warning: a: 10 rows repeated exactly' in params
    rec = load(path)
    assert [imu.n for imu in rec.imus] == [200, 200]  # the repeats dropped, nothing else
    assert rec.info['a_duplicate_rows_dropped'] == 10


def test_two_different_samples_at_one_time_are_an_error(tmp_path, capsys):
    rows = _rows()
    t = rows[30].split(',')[0]
    rows.insert(31, f'{t},9,9,9,9,9,9')  # same time as file line 32, other values
    err = _import_error(_table(tmp_path, rows), tmp_path, capsys)
    assert 'rows 32 and 33: IMU a has two samples at time 0.3 s with different values' in err


def test_rows_with_some_gyro_cells_missing_are_dropped_with_a_count(tmp_path):
    rows = _rows()
    cells = rows[5].split(',')
    cells[2] = ''  # a's y missing, x and z there
    rows[5] = ','.join(cells)
    rec = load(_table(tmp_path, rows))
    assert rec.imus[0].n == 199 and rec.info['a_partial_rows_dropped'] == 1
    assert 'a: 1 rows with some but not all of its three gyro cells, dropped' in (
        rec.info['warnings'])


def test_times_in_ms_declared_as_s_are_an_error_naming_the_unit_that_fits(tmp_path, capsys):
    rows = _rows(dt=10.0)  # 100 Hz in ms, declared s
    err = _import_error(_table(tmp_path, rows), tmp_path, capsys)
    assert 'mapping time.unit: s gives IMU a a rate of 0.1 Hz' in err
    assert 'with time.unit ms it is 100 Hz' in err


# ------------------------------------------------------------------ small errors
def test_a_header_only_ulog_is_a_one_line_error(tmp_path, capsys):
    path = tmp_path / 'empty.ulg'
    path.write_bytes(b'ULog\x01\x12\x35\x01' + (1_000_000).to_bytes(8, 'little'))
    err = _import_error(path, tmp_path, capsys)
    assert 'no sensor_gyro and no sensor_combined in the log' in err
    assert 'Errno' not in err and len(err.strip().splitlines()) == 1


def test_an_empty_directory_as_a_bag_says_there_is_no_bag_in_it(tmp_path, capsys):
    empty = tmp_path / 'emptydir'
    empty.mkdir()
    assert main(['replay', str(empty), '--out', str(tmp_path / 'o')]) == 2
    err = capsys.readouterr().err
    assert 'emptydir: no bag in it' in err and 'metadata file' not in err


def test_a_non_unit_axis_names_the_sensor(tmp_path, capsys):
    params = tmp_path / 'p.yaml'
    axes = [2.0, 0.0, 0.0] + [0.0, 1.0, 0.0, 0.0, 0.0, 1.0] * 2 + [1.0, 0.0, 0.0]
    params.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'sensor_axes': axes}}}))
    bag = Path(__file__).resolve().parents[1] / 'bags' / 'nominal.mcap'
    assert main(['replay', str(bag), '--params', str(params), '--out', str(tmp_path / 'o')]) == 2
    err = capsys.readouterr().err
    assert 'gyro_1 (row 0) has norm 2.000000' in err


@pytest.mark.parametrize('fallback', [False, True])
def test_replay_with_an_unusable_calibration_file(tmp_path, capsys, fallback):
    cal = tmp_path / 'calibration.yaml'
    cal.write_text('format: 1\nnames: [gyro_1\n')
    bag = Path(__file__).resolve().parents[1] / 'bags' / 'nominal.mcap'
    args = ['replay', str(bag), '--out', str(tmp_path / 'o'), '--summary-only',
            '--calibration', str(cal), '--calibration-out', str(tmp_path / 'new.yaml')]
    rc = main(args + (['--calibration-fallback'] if fallback else []))
    err = capsys.readouterr().err
    assert '(corrupt: ' in err
    if fallback:
        assert rc == 0 and 'replay: warning:' in err
    else:
        assert rc == 2 and '--calibration-fallback calibrates afresh instead' in err
        assert not (tmp_path / 'o' / 'summary.json').exists()
