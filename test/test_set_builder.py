"""
The sets an isolation reaches are built after its epoch, in pieces, never inside it.

Monitor._prepare_reachable queues, in the epoch that reconfigures, the build of every set one
more isolation reaches (core/designer.py ``prepare_later``). The builder is a thread of the
data path's process: work it runs shares the GIL with the samples. So the job is held until
the next epoch starts (``start_builds``): the isolation's event, its new configuration and the
rest of its epoch come first. Then it runs in pieces with a pause after each (``_pause``:
the GIL and the CPU back to the data path), never two of the costly steps in one go.
No timing here: the order of what ran, recorded on each thread.
"""
from __future__ import annotations

import threading

import numpy as np
import pytest

from redundant_imu_fdi.core import designer as designer_mod
from redundant_imu_fdi.core import monitor as monitor_mod
from redundant_imu_fdi.core.designer import ThresholdDesigner
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.kalman import KalmanConfig
from redundant_imu_fdi.core.methods import DetectorParams
from redundant_imu_fdi.core.monitor import Mode, Monitor, MonitorConfig
from redundant_imu_fdi.sim import Fault, simulate

SIG = 4.8481e-6  # 1 deg/h in rad/s
RATE = 50.0


class _BoundOnly(ThresholdDesigner):
    """A background designer that designs nothing (no worker): B is the bound, deterministic."""

    def __init__(self) -> None:
        super().__init__(background=True)

    def _submit(self, key) -> None:
        pass

    def ready(self, key):
        return self._exact.get(key)  # not the roots other tests left in this process


def _monitor(cls, designer) -> Monitor:
    g = Geometry.dodecahedron()
    cfg = MonitorConfig.for_geometry(g, SIG, RATE, kalman=KalmanConfig(), calibration_time=2.0,
                                     detector=DetectorParams(sample_rate=RATE))
    return cls(g, cfg, designer)


def _classes():
    from compiled_path import require_numba

    def fast():
        require_numba()
        from redundant_imu_fdi.fast.monitor import FastMonitor
        return FastMonitor
    return [pytest.param(lambda: Monitor, id='core'), pytest.param(fast, id='compiled')]


def _record(monkeypatch, log: list, builder: set, compiled: bool) -> None:
    """Log the set builder's job starts, its pauses and its costly steps (on its thread)."""
    real_run = designer_mod._run_into

    def run_into(job, future):
        builder.add(threading.get_ident())
        log.append('job')
        real_run(job, future)
    monkeypatch.setattr(designer_mod, '_run_into', run_into)
    monkeypatch.setattr(designer_mod, '_pause', lambda: log.append('pause'))

    def step(owner, name, static=False):
        real = getattr(owner, name)

        def run(*a, **k):
            if threading.get_ident() in builder:
                log.append(name)
            return real(*a, **k)
        monkeypatch.setattr(owner, name, staticmethod(run) if static else run)

    step(Geometry, 'subset')
    step(monitor_mod.TwoStageKalmanFilter, 'transfer')
    step(monitor_mod.Compensator, 'plan', static=True)
    step(monitor_mod.MotionVariance, 'plan')
    step(monitor_mod.CascadeGuard, 'plan', static=True)
    step(monitor_mod, '_detector')
    if compiled:
        from redundant_imu_fdi.fast import monitor as fast_mod
        step(fast_mod, 'MonitorState')


@pytest.mark.parametrize('make', _classes())
def test_an_isolation_publishes_and_ends_its_epoch_before_any_set_is_built(monkeypatch, make):
    cls = make()
    log: list[str] = []
    builder: set[int] = set()
    _record(monkeypatch, log, builder, cls is not Monitor)
    designer = _BoundOnly()
    mon = _monitor(cls, designer)
    mon.on_isolated = lambda events: log.append('event')
    sim = simulate(Geometry.dodecahedron(), 6.0, RATE, noise_std=SIG, seed=4,
                   faults=[Fault(2, 'bias', 3.0, 10.0)])
    decided = None
    try:
        waited = False
        for k, (t, row) in enumerate(zip(sim.t, sim.measurements)):
            r = mon.update(float(t), row)
            if not waited and mon.mode is not Mode.CALIBRATING:
                assert designer.wait(60)  # the full set's reachable sets, built
                waited = True
            if r.events:
                decided = k
                log.append('epoch returned')
                # the deciding epoch queued the builds of the sets from the five left and
                # started none of them: held until the next epoch
                assert designer.pending == 1
                assert log[-2:] == ['event', 'epoch returned']
                at_return = len(log)
                mon.update(float(sim.t[k + 1]), sim.measurements[k + 1])
                assert designer.wait(60)
                break
    finally:
        designer.close()
    assert decided is not None and r.events[0].sensor_index == 2
    after = log[at_return:]
    assert after[0] == 'job'  # the build started in the next epoch, not before
    # it built the five sets of four (their geometry, KF transfer, projections, detector)
    assert after.count('subset') == 5 and after.count('transfer') == 5
    assert after.count('_detector') == 5
    if cls is not Monitor:
        assert after.count('MonitorState') == 5  # the compiled state buffers, built ahead
    # in pieces: a pause after each costly step, never two steps in one go
    steps = [x for x in after if x != 'job']
    for a, b in zip(steps, steps[1:]):
        assert not (a != 'pause' and b != 'pause'), (a, b)
    assert len(mon._prepared) == 5  # noqa: SLF001 - what the next isolation adopts
    # the results of a set built this way: test_prepared_reconfiguration (prepared = inline)

