"""
The reconfiguration after an isolation adopts a set built off the data path, with the same results.

Monitor._prepare_reachable builds, on the designer's thread, every constant of each set one
isolation of the monitored set reaches (KF transfer, test constants, variance and guard
projections, fused covariance, detector; a compiled Monitor's state buffers too). The epoch that
isolates adopts it (``reconfiguration_source`` "prepared") instead of building it; when nothing
valid is ready it builds it itself ("inline"). Both must give the same epochs, bit for bit in
the arrays the tests compare (to 1e-12 relative: compiled_path.compare_runs).

The runs calibrate for CAL (10 s, not the default 30 s): what is tested comes after the
calibration's end (the sets prepared then, the isolations' reconfigurations), whatever its length.
"""
from __future__ import annotations

import inspect
import threading

from bound_designer import BoundOnlyDesigner
from compiled_path import require_numba
import numpy as np
import pytest

require_numba()

from redundant_imu_fdi.config import FdiConfig  # noqa: E402
from redundant_imu_fdi.core import monitor as monitor_mod  # noqa: E402
from redundant_imu_fdi.core.monitor import Mode, Monitor  # noqa: E402
from redundant_imu_fdi.fast.monitor import FastMonitor  # noqa: E402
from redundant_imu_fdi.output_policy import (  # noqa: E402
    diagnostic_statuses, SensorState, set_state_of)
from redundant_imu_fdi.sim import Fault, simulate, SmoothRandom  # noqa: E402

from test_fast_equivalence import compare_runs  # noqa: E402,I100

CAL = 10.0  # s, the runs' calibration (module docstring)


def _config(**changes) -> FdiConfig:
    return FdiConfig.defaults().replace(calibration_time=CAL, **changes)


def _run(cls, prepared: bool):
    """Two faults 8 s apart after the calibration; the sets prepared are waited for."""
    cfg = _config()
    sim = simulate(cfg.geometry(), CAL + 24.0, cfg.sample_rate, SmoothRandom(seed=5), seed=5,
                   faults=[Fault(1, 'bias', CAL + 8.0, size=10.0),
                           Fault(4, 'bias', CAL + 16.0, size=10.0)])
    designer = BoundOnlyDesigner()
    mon = cls(cfg.geometry(), cfg.monitor_config(), designer)
    if not prepared:
        mon._adoptable = lambda idx, old_idx: None  # noqa: SLF001 - the inline path
    results, mode, active = [], mon.mode, mon.active
    try:
        for t, row in zip(sim.t, sim.measurements):
            results.append(mon.update(float(t), row))
            if mon.mode is not mode or not np.array_equal(mon.active, active):
                mode, active = mon.mode, mon.active
                assert designer.wait(60)  # the sets this configuration reaches are built
    finally:
        designer.close()
    return mon, results


@pytest.mark.parametrize('cls', [Monitor, FastMonitor])
def test_an_isolation_adopts_the_prepared_set_with_the_inline_results(cls):
    ref_mon, ref = _run(cls, prepared=False)
    got_mon, got = _run(cls, prepared=True)
    events = [(e.sensor_index, e.stamp) for r in got for e in r.events]
    assert [i for i, _ in events] == [1, 4]
    assert events == [(e.sensor_index, e.stamp) for r in ref for e in r.events]
    assert (got_mon.reconfigurations_prepared, got_mon.reconfigurations_inline) == (2, 0)
    assert (ref_mon.reconfigurations_prepared, ref_mon.reconfigurations_inline) == (0, 2)
    assert got_mon.reconfiguration_source == 'prepared'
    assert ref_mon.reconfiguration_source == 'inline'
    # and the set's /diagnostics say which
    for mon, said in ((got_mon, 'prepared'), (ref_mon, 'inline')):
        sensors = [SensorState(active=bool(a)) for a in mon.active]
        statuses = diagnostic_statuses(mon.names, mon.names, sensors,
                                       set_state_of(mon, 'advanced', len(got)), 0.5, 1.0)
        assert dict(statuses[-1].values)['reconfiguration'] == said
    compare_runs(ref, got)
    assert got_mon.mode is ref_mon.mode is Mode.DETECTION_ONLY  # four gyros left


def test_the_isolating_epoch_builds_no_kalman_transfer_or_projection(monkeypatch):
    """
    What the reconfiguration would compute comes from the designer's thread, not the data path.

    The KF's transfer and the guard's and the variance model's projections (pinv per device) are
    counted on the thread that feeds the Monitor, from the end of calibration's preparation on.
    """
    me = threading.current_thread()
    here: list[str] = []

    def counted(cls, name):
        real = getattr(cls, name)

        def run(*a, **k):
            if threading.current_thread() is me:
                here.append(name)
            return real(*a, **k)
        static = isinstance(inspect.getattr_static(cls, name), staticmethod)
        monkeypatch.setattr(cls, name, staticmethod(run) if static else run)

    counted(monitor_mod.TwoStageKalmanFilter, 'transfer')
    counted(monitor_mod.CascadeGuard, 'plan')
    counted(monitor_mod.MotionVariance, 'plan')
    counted(monitor_mod.Compensator, 'plan')
    cfg = _config()
    sim = simulate(cfg.geometry(), CAL + 14.0, cfg.sample_rate, SmoothRandom(seed=5), seed=5,
                   faults=[Fault(1, 'bias', CAL + 8.0, size=10.0)])
    designer = BoundOnlyDesigner()
    mon = Monitor(cfg.geometry(), cfg.monitor_config(), designer)
    at_isolation: list[tuple[int, list[str]]] = []
    mon.on_isolated = lambda events: here.clear()
    try:
        waited = False
        for t, row in zip(sim.t, sim.measurements):
            r = mon.update(float(t), row)
            for e in r.events:
                at_isolation.append((e.sensor_index, list(here)))
            if not waited and mon.mode is not Mode.CALIBRATING:
                assert designer.wait(60)
                waited = True
    finally:
        designer.close()
    assert at_isolation == [(1, [])]
    assert mon.reconfiguration_source == 'prepared'


def test_with_a_kalman_filter_that_keeps_running_the_isolation_builds_its_set_inline():
    """Compensation "compensated": the KF steps every epoch, so no set is built ahead of it."""
    cfg = _config(compensation='compensated')
    sim = simulate(cfg.geometry(), CAL + 14.0, cfg.sample_rate, SmoothRandom(seed=5), seed=5,
                   faults=[Fault(1, 'bias', CAL + 8.0, size=10.0)])
    designer = BoundOnlyDesigner()
    mon = Monitor(cfg.geometry(), cfg.monitor_config(), designer)
    events, waited = [], False
    try:
        for t, row in zip(sim.t, sim.measurements):
            events += mon.update(float(t), row).events
            if not waited and mon.mode is not Mode.CALIBRATING:
                assert designer.wait(60)
                waited = True
    finally:
        designer.close()
    assert [e.sensor_index for e in events] == [1]
    assert (mon.reconfigurations_prepared, mon.reconfigurations_inline) == (0, 1)
    assert mon.reconfiguration_source == 'inline'
