"""
scripts/realdata_at.py's ``--learning-off``: it must reach the Monitor the pipeline builds.

The figures comparison (docs/figures_compared.md) reads "main with the learning off" from that
switch. If the Compensator's argument were renamed or the Monitor stopped passing it by keyword,
the script would run the learning anyway (its old-tree rule: no such argument, run as it is) and
those figures would silently be main's own. A calibration at rest leaves X unseen, so the gyro
Monitor starts the learning KF at its end; with the switch it must not.
"""
from __future__ import annotations

from pathlib import Path

from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.compensator import Compensator
from redundant_imu_fdi.core.monitor import Monitor
from redundant_imu_fdi.sim import RestThen, simulate, SmoothRandom
from script_loader import load_script

SCRIPT = Path(__file__).resolve().parents[1] / 'scripts' / 'realdata_at.py'


def _script():
    return load_script(SCRIPT, 'realdata_at')


def _learning_after_rest_calibration(off: bool, monkeypatch) -> bool:
    """Run the switch's code, calibrate 2 s at rest, return whether the learning KF runs."""
    monkeypatch.setattr(Compensator, '__init__', Compensator.__init__)  # restored after the test
    exec(_script().LEARNING_OFF, {'off': off})
    cfg = FdiConfig.defaults().replace(calibration_time=2.0)
    g = cfg.geometry()
    # at rest to 10 s: the run ends at 2.5 s, 0.5 s after calibration, before any motion
    sim = simulate(g, 2.5, cfg.sample_rate, RestThen(10.0, SmoothRandom(seed=1)), errors=None,
                   seed=1)
    mon = Monitor(g, cfg.monitor_config())
    for t, row in zip(sim.t, sim.measurements):
        mon.update(float(t), row)
    assert mon.mode.value != 'calibrating'
    return mon.compensator.learning


def test_learning_off_switch_keeps_the_learning_kf_from_starting(monkeypatch):
    assert _learning_after_rest_calibration(False, monkeypatch), \
        'a calibration at rest must start the learning (else the switch proves nothing)'
    assert not _learning_after_rest_calibration(True, monkeypatch)
