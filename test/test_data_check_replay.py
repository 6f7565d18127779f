"""
The data checked against the parameters, through `replay` and on real data.

The README's own example (a 200 Hz `simulate` replayed with the default sample_rate 50) and
sample_rate 200 on a 50 Hz bag: an error naming sample_rate, the configured and the measured
rate, on stderr, in summary.json and as the set status in /diagnostics; no epoch monitored,
exit 2. Identity sensor_axes on the dodecahedron bag: errors naming sensor_axes and the axes
the data show. Healthy data stay quiet: the demo bag, the committed MIMU4444 excerpt and every
ansfl_quad flight in ../shared (Xsens DOTs co-aligned to 1-2 deg), where a sign flip of one
DOT's x axis in the parameters is found.
"""
from __future__ import annotations

import glob
import json
from pathlib import Path
import re

import numpy as np
import pytest
from redundant_imu_fdi.cli.main import main
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.methods import DetectorParams
from redundant_imu_fdi.core.monitor import Monitor, MonitorConfig
from rosbags.highlevel import AnyReader
import yaml

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / 'bags'
ANSFL = REPO.parent / 'shared' / 'realdata' / 'ansfl_quad'
ERROR = 2


def _params(path: Path, **params) -> Path:
    text = yaml.safe_dump({'/**': {'ros__parameters': params}})
    path.write_text(re.sub(r'(?m)^(\s*- )y$', r'\1"y"', text))
    return path


def _set_statuses(mcap: Path) -> list:
    out = []
    with AnyReader([mcap]) as r:
        conns = [c for c in r.connections if c.topic == '/diagnostics']
        for c, _, raw in r.messages(connections=conns):
            msg = r.deserialize(raw, c.msgtype)
            out += [s for s in msg.status if s.name.endswith('gyro set')]
    return out


def test_readme_example_200_hz_replayed_at_the_default_50_says_so_and_refuses(tmp_path, capsys):
    """
    The README's `simulate --rate 200 --fault gyro_2:bias:...`, 5 s long (the README's: 60 s).

    The refusal is made on each gyro's first 32 stamps (0.16 s at 200 Hz); the bag's length
    does not enter it, and the fault at 3 s (the README's at 30 s) is in the bag, never decided.
    """
    bag = tmp_path / 'OUT.mcap'
    assert main(['simulate', str(bag), '--duration', '5', '--rate', '200',
                 '--fault', 'gyro_2:bias:3:8']) == 0
    capsys.readouterr()
    out = tmp_path / 'r'
    assert main(['replay', str(bag), '--out', str(out), '--no-plots']) == 2
    err = capsys.readouterr().err
    assert 'sample_rate: 50 Hz configured' in err and 'arrive at 200 Hz' in err
    s = json.loads((out / 'summary.json').read_text())
    dc = s['data_check']
    assert 'set sample_rate: 200' in dc['refused']
    assert dc['measured_rates'] == {f'gyro_{i}': pytest.approx(200.0, rel=1e-3)
                                    for i in range(1, 7)}
    assert [f['parameter'] for f in dc['findings']] == ['sample_rate']
    assert dc['findings'][0]['configured'] == 50.0
    # refused after 32 samples per gyro: at most that many epochs, never a decision
    assert s['epochs'] <= 32 and s['isolations'] == [] and s['noise_warnings'] == []
    last = _set_statuses(out / 'fdi.mcap')[-1]
    assert last.level == ERROR and 'arrive at 200 Hz' in last.message


def test_sample_rate_200_on_a_50_hz_bag_is_refused(tmp_path, capsys):
    params = _params(tmp_path / 'p.yaml', sample_rate=200.0)
    out = tmp_path / 'r'
    assert main(['replay', str(BAGS / 'nominal.mcap'), '--params', str(params), '--out',
                 str(out), '--summary-only']) == 2
    err = capsys.readouterr().err
    assert 'sample_rate: 200 Hz configured' in err and 'arrive at 50 Hz' in err
    s = json.loads((out / 'summary.json').read_text())
    assert s['data_check']['refused'] and s['epochs'] <= 32


def test_identity_sensor_axes_on_the_dodecahedron_bag_names_sensor_axes(tmp_path, capsys):
    axes = [float(v) for v in np.tile(np.eye(3), (2, 1)).ravel()]
    params = _params(tmp_path / 'p.yaml', sensor_axes=axes)
    out = tmp_path / 'r'
    assert main(['replay', str(BAGS / 'bias_fault.mcap'), '--params', str(params), '--out',
                 str(out), '--summary-only']) == 0
    err = capsys.readouterr().err
    s = json.loads((out / 'summary.json').read_text())
    found = s['data_check']['findings']
    assert {f['parameter'] for f in found} == {'sensor_axes'}
    assert [f['sensors'][0] for f in found] == [f'gyro_{i}' for i in range(1, 7)]
    truth = Geometry.dodecahedron().axes
    for f in found:
        assert f['level'] == 'error'
        i = int(f['sensors'][0].split('_')[1]) - 1
        assert f['configured'] == pytest.approx(np.tile(np.eye(3), (2, 1))[i].tolist())
        assert len(f['measured']) == 3
        assert f['measured'] != pytest.approx(f['configured'], abs=0.05)
        assert f['message'] in err and f'sensor_axes: gyro_{i + 1} configured' in f['message']
    assert truth.shape == (6, 3)


def test_the_demo_bag_with_its_parameters_is_quiet(tmp_path, capsys):
    out = tmp_path / 'r'
    assert main(['replay', str(BAGS / 'bias_fault.mcap'), '--out', str(out),
                 '--summary-only']) == 0
    s = json.loads((out / 'summary.json').read_text())
    assert s['data_check']['findings'] == [] and s['data_check']['refused'] is None
    assert s['data_check']['measured_rates']['gyro_1'] == pytest.approx(50.0, rel=1e-3)
    assert [e['sensor'] for e in s['isolations']] == ['gyro_3']
    assert 'sample_rate' not in capsys.readouterr().err


def test_the_committed_mimu4444_excerpt_is_quiet(tmp_path):
    out = tmp_path / 'r'
    assert main(['replay', str(BAGS / 'mimu4444_exp1_excerpt.mcap'), '--params',
                 str(BAGS / 'mimu4444_exp1_excerpt.params.yaml'), '--out', str(out),
                 '--summary-only']) == 0
    s = json.loads((out / 'summary.json').read_text())
    assert s['data_check']['findings'] == []
    rates = list(s['data_check']['measured_rates'].values())
    assert len(rates) == 48 and rates == pytest.approx([62.5] * 48, rel=1e-2)


# ------------------------------------------------------------------ ansfl_quad
CALIBRATED_BY = 11.0  # s: the 10 s calibration ends within the first 11 s
CO_ALIGNED = np.tile(np.eye(3), (4, 1))  # the DOTs, identity in their own axes


def _flights() -> list[str]:
    return sorted(glob.glob(str(ANSFL / '*' / 'path_*')))


def _first_seconds(flight: str) -> tuple[np.ndarray, np.ndarray]:
    """Return the flight's stamps (s) and 12 gyro rates (rad/s) up to CALIBRATED_BY."""
    rows = int(CALIBRATED_BY * 120.0) + 120  # 1 s past it at 120 Hz
    gyro = [np.loadtxt(f'{flight}/IMU_{k}.csv', delimiter=',', skiprows=1, usecols=(0, 7, 8, 9),
                       max_rows=rows) for k in range(1, 5)]
    n = min(len(g) for g in gyro)
    t = gyro[0][:n, 0]
    assert n < rows or t[-1] > CALIBRATED_BY, flight  # every sample up to it was read
    rates = np.radians(np.hstack([g[:n, 1:] for g in gyro]))  # deg/s -> rad/s
    keep = t <= CALIBRATED_BY
    return t[keep], rates[keep]


def _calibrate_on(data: tuple[np.ndarray, np.ndarray], axes: np.ndarray) -> Monitor:
    """Run the Monitor's calibration (10 s, noise from data) over a flight's first 11 s."""
    t, rates = data
    names = tuple(f'imu{i // 3 + 1}_g{"xyz"[i % 3]}' for i in range(12))
    g = Geometry.from_axes(axes)
    # B fixed: the mounting check needs no threshold design (seconds per flight's noise)
    mon = Monitor(g, MonitorConfig(names=names, noise_std=0.0, sample_rate=120.0,
                                   calibration_time=10.0,
                                   detector=DetectorParams(threshold=24.0, sample_rate=120.0)))
    for k in range(t.size):
        mon.update(1_700_000_000.0 + float(t[k]), rates[k])
        if mon.mode.value != 'calibrating':
            break  # the epoch that ended calibration made the mounting findings
    # calibration ended; what this preset decides afterwards with a fixed B is not this test's
    # subject (the epochs after it are not run)
    assert mon.mode.value != 'calibrating'
    return mon


needs_ansfl = pytest.mark.skipif(not _flights(),
                                 reason='../shared/realdata/ansfl_quad not present')


@needs_ansfl
def test_three_ansfl_quad_flights_are_quiet_and_a_flipped_x_is_found():
    """
    The first three flights: quiet as mounted; with imu2's x configured reversed, found.

    Their first 10 s roll (the one direction they excite, mostly x) shows the flip; the angle
    reported is a lower bound of the 180 deg, past 90 deg. All 27 flights: the slow layer's
    test_every_ansfl_quad_flight_is_quiet.
    """
    flipped = CO_ALIGNED.copy()
    flipped[3] = [-1.0, 0.0, 0.0]
    for flight in _flights()[:3]:
        data = _first_seconds(flight)
        assert _calibrate_on(data, CO_ALIGNED).mounting_findings == (), flight
        found = _calibrate_on(data, flipped).mounting_findings
        assert [f.sensors for f in found] == [('imu2_gx',)], flight
        assert found[0].level == 'error' and found[0].measured[0] > 0.0
        assert float(found[0].message.split(' deg off')[0].split()[-1]) > 90.0


@needs_ansfl
def test_every_ansfl_quad_flight_is_quiet():
    """All 27 flights' calibrations with the DOTs co-aligned (1-2 deg): no mounting finding."""
    for flight in _flights():
        assert _calibrate_on(_first_seconds(flight), CO_ALIGNED).mounting_findings == (), flight


def test_a_fleet_bag_whose_rate_does_not_fit_is_an_error_entry(tmp_path):
    params = _params(tmp_path / 'p.yaml', sample_rate=200.0)
    out = tmp_path / 'fleet'
    assert main(['fleet', str(BAGS / 'nominal.mcap'), '--params', str(params), '--out',
                 str(out), '--workers', '1']) == 2
    (entry,) = json.loads((out / 'fleet.json').read_text())['bags']
    assert entry['status'] == 'error' and 'arrive at 50 Hz' in entry['error']
