"""
The figures the README prints are what the commands print.

``make demo`` plays bags/bias_fault.mcap into fdi_node with config/redundant_imu_fdi.yaml
and prints one line per isolation event (cli/demo.event_line). The same pipeline, run
offline by ``replay`` on the same bag with the same parameter file (the node and the replay
share it: test_node_vs_replay), gives the event; formatted by the demo's own function, that
line must be in the README word for word (LLR, threshold, times, the sensors still active).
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
                        e['llr'], e['threshold'], e['active_sensors'], e['capability'])
             for e in summary['isolations']]
    assert len(lines) == 1, lines  # the bag's one fault, on gyro_3 at 45 s
    readme = (ROOT / 'README.md').read_text()
    assert f'Isolation events ({len(lines)}):\n{lines[0]}\n' in readme, lines[0]
