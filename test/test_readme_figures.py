"""
The figures the README prints are what the commands print.

``make demo`` plays bags/bias_fault.mcap into fdi_node with config/redundant_imu_fdi.yaml
and prints one line per isolation event (cli/demo.event_line). The same pipeline, run
offline by ``replay`` on the same bag with the same parameter file (the node and the replay
share it: test_node_vs_replay), gives the event; formatted by the demo's own function, that
line must be in the README word for word (LLR, threshold, times, the sensors still active).
The README's CSV mapping example, as printed, imports a CSV with its columns.
"""
from __future__ import annotations

from pathlib import Path

from redundant_imu_fdi.bag.reader import read_info
from redundant_imu_fdi.cli.demo import event_line
from redundant_imu_fdi.cli.replay import load_config, replay

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / 'bags' / 'bias_fault.mcap'


def test_readme_quotes_the_demo_event_line(tmp_path):
    cfg = load_config(str(ROOT / 'config' / 'redundant_imu_fdi.yaml'), None)
    summary = replay(BAG, cfg, tmp_path / 'out', plots=False, summary_only=True)
    t0 = float(read_info(BAG)['stamp0'])  # the demo's time origin
    lines = [event_line(e['sensor'], e['stamp'] - t0, e['onset_stamp'] - t0, e['reason'],
                        e['llr'], e['threshold'], e['active_sensors'], e['capability'],
                        e['test'])
             for e in summary['isolations']]
    assert len(lines) == 1, lines  # the bag's one fault, on gyro_3 at 45 s
    readme = (ROOT / 'README.md').read_text()
    assert f'Isolation events ({len(lines)}):\n{lines[0]}\n' in readme, lines[0]


def test_the_readme_csv_mapping_example_imports(tmp_path):
    """The README's mapping, as printed, reads a CSV with those columns."""
    import numpy as np
    from redundant_imu_fdi.formats.csv_table import load_recording

    readme = (ROOT / 'README.md').read_text()
    section = readme.split('#### The CSV mapping', 1)[1]
    mapping = section.split('```\n', 2)[1]
    (tmp_path / 'data.yaml').write_text(mapping)
    cols = ['t', 'gx_a', 'gy_a', 'gz_a', 'ax_a', 'ay_a', 'az_a', 'gx_b', 'gy_b', 'gz_b']
    rng = np.random.default_rng(3)
    rows = [[k * 0.01, *rng.normal(0.0, 0.01, 9)] for k in range(200)]
    (tmp_path / 'data.csv').write_text(
        ','.join(cols) + '\n' + '\n'.join(','.join(f'{v:.6f}' for v in r) for r in rows) + '\n')
    rec = load_recording(tmp_path / 'data.csv')
    assert [s.name for s in rec.imus] == ['imu_a', 'imu_b']
    a, b = rec.imus
    assert a.accel is not None and b.accel is None
    assert a.n == b.n == 200 and abs(a.sample_rate() - 100.0) < 1e-6
    assert a.gyro_saturation_limit == 34.9 and a.topic == '/imu_a/data'
    assert a.channel_names == ('imua_gx', 'imua_gy', 'imua_gz')
    # every key the README's table lists is in the example
    for key in ('time', 'unit', 'gyro_unit', 'accel_unit', 'frame', 'delimiter', 'imus', 'gyro',
                'accel', 'rotation', 'saturation_limit'):
        assert f'{key}:' in mapping, key
