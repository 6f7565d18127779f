"""
The sets an isolation reaches are built after its epoch, in pieces, on the data path's thread.

Monitor._prepare_reachable queues, in the epoch that reconfigures, the build of every set one
more isolation reaches (core/designer.py ``prepare_later``). Nothing runs it then: the session
runs pieces of it after each later sample-set's outputs (``ThresholdDesigner.build_for``, one
``build_step`` at least), on the thread that pushes the samples, so no other thread of the
process holds the GIL while the samples wait (a thread holding it is preempted with it on a
loaded machine). The pieces change when the work runs, not what it computes:
test_prepared_reconfiguration compares the epochs of prepared and inline reconfigurations.
No timing here: the order of what ran, and on which thread.
"""
from __future__ import annotations

import threading

from bound_designer import BoundOnlyDesigner
import numpy as np
import pytest

from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core import designer as designer_mod
from redundant_imu_fdi.core import monitor as monitor_mod
from redundant_imu_fdi.core.designer import ThresholdDesigner
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.kalman import KalmanConfig
from redundant_imu_fdi.core.methods import DetectorParams
from redundant_imu_fdi.core.monitor import Mode, Monitor, MonitorConfig
from redundant_imu_fdi.session import FdiSession
from redundant_imu_fdi.sim import Fault, simulate

SIG = 4.8481e-6  # 1 deg/h in rad/s
RATE = 50.0
#: the costly steps of a set's build (what a piece holds one of at most)
STEPS = ('subset', 'transfer', 'plan', '_detector', 'MonitorState')


def _classes():
    from compiled_path import require_numba

    def fast():
        require_numba()
        from redundant_imu_fdi.fast.monitor import FastMonitor
        return FastMonitor
    return [pytest.param(lambda: Monitor, id='core'), pytest.param(fast, id='compiled')]


def _record(monkeypatch, log: list, compiled: bool) -> None:
    """Log each costly build step with the thread it ran on."""
    def step(owner, name, static=False):
        real = getattr(owner, name)

        def run(*a, **k):
            log.append((name, threading.get_ident()))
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
def test_an_isolation_queues_its_builds_and_each_step_runs_one_piece(monkeypatch, make):
    cls = make()
    log: list = []
    _record(monkeypatch, log, cls is not Monitor)
    designer = BoundOnlyDesigner()
    g = Geometry.dodecahedron()
    cfg = MonitorConfig.for_geometry(g, SIG, RATE, kalman=KalmanConfig(), calibration_time=2.0,
                                     detector=DetectorParams(sample_rate=RATE))
    mon = cls(g, cfg, designer)
    mon.on_isolated = lambda events: log.append(('event', None))
    sim = simulate(g, 6.0, RATE, noise_std=SIG, seed=4, faults=[Fault(2, 'bias', 3.0, 10.0)])
    try:
        calibrated = False
        for t, row in zip(sim.t, sim.measurements):
            r = mon.update(float(t), row)
            if not calibrated and mon.mode is not Mode.CALIBRATING:
                # queued only: the sets of the configure's and of calibration's end
                assert designer.pending == 2
                assert designer.wait(60)
                calibrated = True
            if r.events:
                break
        assert [e.sensor_index for e in r.events] == [2]
        # the epoch queued the five sets of four and ran none of their steps: the adoption
        # of the prepared five-set needs none either
        assert designer.pending == 1
        assert log[-1] == ('event', None)
        log.clear()
        pieces = []
        while designer.build_step():
            pieces.append([name for name, _ in log])
            log.clear()
        pieces.append([name for name, _ in log])
    finally:
        designer.close()
    assert designer.pending == 0
    done = [name for piece in pieces for name in piece]
    assert done.count('subset') == 5 and done.count('transfer') == 5
    assert done.count('_detector') == 5 and done.count('plan') == 15  # comp, motion, guard
    if cls is not Monitor:
        assert done.count('MonitorState') == 5  # the compiled state buffers, built ahead
    assert all(len(piece) <= 1 for piece in pieces), pieces  # one costly step per piece
    assert len(mon._prepared) == 5  # noqa: SLF001 - what the next isolation adopts


def test_the_session_builds_one_piece_after_each_set_on_its_own_thread(monkeypatch):
    """Through FdiSession: the event and the set's outputs first, then the builds it queued."""
    monkeypatch.setattr(ThresholdDesigner, '_submit', lambda self, key: None)  # no worker
    monkeypatch.setattr(ThresholdDesigner, 'ready', lambda self, key: self._exact.get(key))
    monkeypatch.setattr(ThresholdDesigner, 'start', lambda self: None)
    log: list = []
    _record(monkeypatch, log, compiled=False)
    real_for = designer_mod.ThresholdDesigner.build_for
    monkeypatch.setattr(designer_mod.ThresholdDesigner, 'build_for',
                        lambda self, s: (log.append(('step', None)), real_for(self, s))[1])

    class Out:
        def fused(self, r):
            log.append(('fused', r.stamp))

        def health(self, r):
            pass

        def event(self, ev):
            log.append(('event', ev.sensor_index))

        def calibration(self, *a):
            pass

        def diagnostics(self, *a):
            pass

        def log(self, *a):
            pass

    cfg = FdiConfig.defaults().replace(calibration_time=2.0, event_log='', calibration_file='')
    session = FdiSession(cfg, Out(), background_designs=True)
    sim = simulate(cfg.geometry(), 6.0, cfg.sample_rate, noise_std=SIG, seed=4,
                   faults=[Fault(2, 'bias', 4.5, 10.0)])
    me = threading.get_ident()
    try:
        for t, row in zip(sim.t, sim.measurements):
            for i, value in enumerate(row):
                session.push(i, float(t), float(value))
    finally:
        session.close()
    names = [name for name, _ in log]
    k = names.index('event')
    assert log[k] == ('event', 2)
    # the deciding set: its event, its fused rate; the builds it queued start after the next
    # set's outputs (none in the set that queued them)
    assert names[k + 1:k + 4] == ['fused', 'fused', 'step'], names[k:k + 6]
    # the sets of the full set were built ahead (2.5 s of sets since calibration's end, one
    # piece at least after each: the 50-odd pieces done), so the deciding epoch ran no step
    assert session.pipeline.monitor.reconfiguration_source == 'prepared'
    # every costly step of a build ran on the pushing thread, inside a build_for after a set
    assert {who for name, who in log if name in STEPS} == {me}
    inside, outside = 0, 0
    for name in names[k:]:
        if name == 'step':
            inside = 1
        elif name == 'fused':
            inside = 0
        elif name in STEPS:
            outside += not inside
    assert outside == 0
    assert names[k:].count('subset') == 5  # the five sets of four, built after the isolation
    np.testing.assert_array_equal(session.pipeline.monitor.active,
                                  [True, True, False, True, True, True])


def _session_no_worker(monkeypatch):
    """Return a background-design FdiSession at 50 Hz with no worker (every B the bound)."""
    monkeypatch.setattr(ThresholdDesigner, '_submit', lambda self, key: None)  # no worker
    monkeypatch.setattr(ThresholdDesigner, 'ready', lambda self, key: self._exact.get(key))
    monkeypatch.setattr(ThresholdDesigner, 'start', lambda self: None)
    cfg = FdiConfig.defaults().replace(calibration_time=2.0, event_log='', calibration_file='')
    return FdiSession(cfg, None, background_designs=True)


def _epochs(session, sim, on_set=None) -> list:
    """Push every sample; the epochs' stamp, fused rate, LLRs, events (and on_set after a set)."""
    out = []
    for t, row in zip(sim.t, sim.measurements):
        for i, value in enumerate(row):
            for r in session.push(i, float(t), float(value)):
                out.append((r.stamp, tuple(r.fused_rate), tuple(r.llr),
                            tuple(e.sensor_index for e in r.events)))
        if on_set is not None:
            on_set()
    return out


def test_with_idle_builds_the_pieces_run_only_in_idle_steps_and_change_no_epoch(monkeypatch):
    """
    FdiSession.idle_builds: push builds nothing; each idle_step runs one piece of the queue.

    The transport (the node's input thread) calls idle_step when its inputs are empty; here once
    after each set, so the input never goes IDLE_FALLBACK s without one and push never builds.
    The epochs are those of a session that builds after each set, and the isolation still
    adopts the set built ahead.
    """
    reference = _session_no_worker(monkeypatch)
    cfg = reference.config
    sim = simulate(cfg.geometry(), 6.0, cfg.sample_rate, noise_std=SIG, seed=4,
                   faults=[Fault(2, 'bias', 4.5, 10.0)])
    try:
        expected = _epochs(reference, sim)
    finally:
        reference.close()
    assert reference.pipeline.monitor.reconfiguration_source == 'prepared'
    session = _session_no_worker(monkeypatch)
    designer = session.designer
    session.idle_builds = True
    where: list[str] = []  # what ran each build_step: 'idle' or 'push'
    step, in_idle = designer.build_step, [False]

    def logged_step():
        if designer.pending:
            where.append('idle' if in_idle[0] else 'push')
        return step()
    designer.build_step = logged_step
    pieces_per_call: list[int] = []

    def idle():
        in_idle[0] = True
        before = len(where)
        session.idle_step()
        in_idle[0] = False
        pieces_per_call.append(len(where) - before)
    try:
        got = _epochs(session, sim, idle)
    finally:
        session.close()
    assert got == expected  # when the pieces run changes no result
    assert where and set(where) == {'idle'}  # none after a set: the input idled in time
    assert max(pieces_per_call) == 1  # one piece per idle moment: the input is looked at again
    assert session.pipeline.monitor.reconfiguration_source == 'prepared'
    assert designer.pending == 0


def test_with_idle_builds_and_an_input_that_never_idles_push_builds_after_the_fallback(
        monkeypatch):
    """
    An input thread that never finds its inputs empty (a saturated machine) still gets the builds.

    No idle_step at all: push holds the pieces for IDLE_FALLBACK s of sets after the calibration
    queued them, then runs them after each set as without idle builds; every build finishes and
    the isolation adopts the set built ahead.
    """
    from redundant_imu_fdi import session as session_mod

    session = _session_no_worker(monkeypatch)
    cfg = session.config
    sim = simulate(cfg.geometry(), 6.0, cfg.sample_rate, noise_std=SIG, seed=4,
                   faults=[Fault(2, 'bias', 4.5, 10.0)])
    designer = session.designer
    session.idle_builds = True
    sets: list[int] = []  # the set count at each build_for that ran a piece
    count = [0]
    real_for = designer.build_for

    def logged_for(seconds):
        if designer.pending:
            sets.append(count[0])
        return real_for(seconds)
    designer.build_for = logged_for
    queued_at: list[int] = []  # the set count at which builds were queued
    queued = [designer.builds_queued]

    def on_set():
        count[0] += 1
        if designer.builds_queued != queued[0]:
            queued[0] = designer.builds_queued
            if not queued_at:  # the input idles once, right after the first builds are queued
                session.idle_step()
            queued_at.append(count[0])
    try:
        _epochs(session, sim, on_set)
    finally:
        session.close()
    fallback = int(np.ceil(session_mod.IDLE_FALLBACK * cfg.sample_rate))
    assert fallback > 1 and queued_at and sets
    # the sets after that idle moment hold the pieces until IDLE_FALLBACK s of them went by
    # without another (push of set queued_at + fallback: count is one less there), then build
    assert sets[0] == queued_at[0] + fallback - 1, (queued_at, sets[:3])
    assert sets[1] == sets[0] + 1  # then after each set, as without idle builds
    assert session.pipeline.monitor.reconfiguration_source == 'prepared'
    assert designer.pending == 0
