"""
No epoch waits on a threshold design (core/designer.py, core/threshold.py threshold_bound).

- the bound ln(target) / theta is never below the exact ARL design, over the configurations the
  project runs (its proof is in threshold_bound's docstring; here the Brook & Evans chain checks
  it root by root);
- a Monitor whose designer works in the background runs at once on the bound when no design is
  ready, says so (threshold_source, the event's field), switches to the exact B when it is
  ready, and has the designs of every set one isolation reaches ready before it is needed;
- a second fault 100 ms after the first, within the first second after calibration ends, is
  detected and isolated (seeded simulation at 1 kHz).
"""
from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest

from redundant_imu_fdi.core import threshold as th
from redundant_imu_fdi.core.designer import BOUND, design_key, EXACT, ThresholdDesigner
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.kalman import KalmanConfig
from redundant_imu_fdi.core.methods import DetectorParams
from redundant_imu_fdi.core.monitor import Mode, Monitor, MonitorConfig
from redundant_imu_fdi.output_policy import set_state_of
from redundant_imu_fdi.ros.conversions import isolation_event_msg
from redundant_imu_fdi.sim import Fault, simulate

SIG = 4.8481e-6  # 1 deg/h in rad/s
MTBF = 9.4608e7  # s, the default false_alarm_mtbf (3 years)


@pytest.fixture
def cold(monkeypatch):
    """No root known in this process (the threshold cache's loaded roots put aside)."""
    monkeypatch.setattr(th, 'KNOWN_ROOTS', {})
    th._cached_threshold.cache_clear()
    yield
    th._cached_threshold.cache_clear()


def _aligned(n_imu: int) -> Geometry:
    """Return n IMUs mounted alike, 3 channels each (mimu4444: 8, ansfl_quad: 4)."""
    return Geometry(axes=np.tile(np.eye(3), (n_imu, 1)))


def _configs():
    """(geometry, rate): the sets the project runs, and those one isolation leaves of them."""
    dodec = Geometry.dodecahedron()
    out = []
    for rate in (50.0, 1000.0):  # the paper's rate, the node's bench rate
        out += [(dodec, rate), (dodec.subset([1, 2, 3, 4, 5]), rate),
                (dodec.subset([0, 2, 3, 4, 5]), rate)]
    for n_imu, rate in ((4, 120.0), (8, 125.0)):  # ansfl_quad, mimu4444
        g = _aligned(n_imu)
        out += [(g, rate), (g.subset(list(range(3, 3 * n_imu))), rate)]
    return out


def test_bound_is_never_below_the_exact_design_on_the_projects_configurations():
    # each distinct (alpha, target) root once: the design is the max over them, and so is the
    # bound, so the ordering root by root gives it design by design. The exact roots are the
    # chain's, from the run's threshold seed where it holds them (computed by this
    # core/threshold.py before the run) or computed here
    roots = set()
    for g, rate in _configs():
        keys, target = th.design_keys(6.0, g, SIG, rate, MTBF)
        roots.update((k, target) for k in keys)
    assert len(roots) >= 6
    for alpha, target in sorted(roots):
        exact = th.known_b([alpha], target)
        if exact is None:
            exact = th.threshold_for_arl(alpha, target)
        bound = th.threshold_bound(alpha, target)
        # the proof gives ARL(bound) >= target; the chain resolves ln ARL to 1e-4
        assert bound >= exact, (alpha, target)
        assert th.arl(alpha, bound) >= target * (1 - 1e-3)
        # and it is a usable test, not a wall: a few units above the exact B
        assert bound - exact < 10.0, (alpha, target, bound, exact)
    for g, rate in _configs()[:3]:
        assert th.bound_design_b(6.0, g, SIG, rate, MTBF) >= th.design_b(6.0, g, SIG, rate, MTBF)


def test_bound_refuses_what_the_design_refuses():
    with pytest.raises(th.ThresholdDesignError, match='alpha'):
        th.threshold_bound(1.5, 1e9)
    with pytest.raises(ValueError, match='target_arl_samples'):
        th.threshold_bound(4.0, 0.5)


def _background(**kw) -> ThresholdDesigner:
    """
    Return a background designer whose worker runs at this process's priority.

    The tests wait on its designs; on the idle CPU only (the node's worker) it would not run
    while the other test workers keep both cores busy (minutes of wall for seconds of CPU).
    """
    return ThresholdDesigner(background=True, idle_worker=False, **kw)


class _HeldDesigner(ThresholdDesigner):
    """A background designer whose jobs reach the worker only at :meth:`release` (a slow one)."""

    def __init__(self) -> None:
        super().__init__(background=True, idle_worker=False)
        self.held: list = []
        self.released = False
        self._hold = threading.Lock()

    def _submit(self, key) -> None:
        with self._hold:
            if not self.released:
                self.held.append(key)
                return
        super()._submit(key)

    def release(self, keys=None) -> None:
        """Let the jobs of ``keys`` (None: all, and every later one) reach the worker."""
        with self._hold:
            if keys is None:
                self.released, go, self.held = True, self.held, []
            else:
                go = [k for k in self.held if k in keys]
                self.held = [k for k in self.held if k not in keys]
        for key in go:
            super()._submit(key)


def _monitor(designer, rate=50.0, **kw) -> Monitor:
    g = Geometry.dodecahedron()
    kw.setdefault('calibration_time', 2.0)
    kw.setdefault('detector', DetectorParams(sample_rate=rate))
    cfg = MonitorConfig.for_geometry(g, SIG, rate, kalman=KalmanConfig(), **kw)
    return Monitor(g, cfg, designer)


def test_monitor_runs_on_the_bound_then_switches_to_the_exact_b(cold):
    designer = _HeldDesigner()
    try:
        sim = simulate(Geometry.dodecahedron(), 6.0, 50.0, noise_std=SIG, seed=4,
                       faults=[Fault(2, 'bias', 3.0, 10.0)])
        mon = _monitor(designer)
        # configured noise: the full set's B is needed at once, and nothing is known
        assert mon.threshold_source == BOUND
        bound = mon.threshold
        results = [mon.update(t, row) for t, row in zip(sim.t, sim.measurements)]
        (ev,) = [e for r in results for e in r.events]
        assert ev.reason == 'sprt' and ev.sensor_index == 2
        # decided on the bound, and said so; B never below the exact one
        assert ev.threshold_source == BOUND and ev.threshold == bound
        assert {r.threshold for r in results if r.stamp < ev.stamp} == {bound}
        # what the node publishes says so too: the event message, the set's diagnostics
        assert isolation_event_msg(ev).threshold_source == BOUND
        assert set_state_of(mon, 'advanced', len(results)).threshold_source == BOUND
        assert all(r.mode is not Mode.CALIBRATING for r in results if r.stamp >= 2.1)
        full = design_key(mon.config.detector, Geometry.dodecahedron(), np.full(6, SIG))
        five = design_key(mon.config.detector, mon.geometry, np.full(5, SIG))
        # every set one more isolation reaches (4 sensors) was asked for, off the data path
        left = np.flatnonzero(mon.active)
        fours = {design_key(mon.config.detector,
                            Geometry.dodecahedron().subset([int(i) for i in left if i != drop]),
                            np.full(4, SIG)) for drop in left}
        assert designer.wait(60)  # the set builders (prepare_later) done: their jobs held
        assert {full, five} | fours <= set(designer.held)
        designer.release({full, five})
        assert designer.wait(300)
        exact = th.design_b(6.0, mon.geometry, SIG, 50.0, MTBF)
        r = mon.update(6.0, sim.measurements[-1])
        assert mon.threshold_source == EXACT and r.threshold == mon.threshold == exact
        assert set_state_of(mon, 'advanced', len(results) + 1).threshold_source == EXACT
        assert exact < th.bound_design_b(6.0, mon.geometry, SIG, 50.0, MTBF)
        # the full set's exact B was designed too (for a reset)
        assert designer.ready(full) == th.design_b(6.0, Geometry.dodecahedron(), SIG, 50.0, MTBF)
    finally:
        designer.close()


def test_reachable_designs_are_ready_before_the_isolation_needs_them(cold):
    designer = _background()
    try:
        mon = _monitor(designer)
        assert designer.wait(300)
        sim = simulate(Geometry.dodecahedron(), 6.0, 50.0, noise_std=SIG, seed=5,
                       faults=[Fault(4, 'bias', 3.0, 10.0)])
        results = [mon.update(t, row) for t, row in zip(sim.t, sim.measurements)]
        (ev,) = [e for r in results for e in r.events]
        assert ev.sensor_index == 4 and ev.threshold_source == EXACT
        # the reconfiguration found its design ready: no bound was ever used after the first
        assert mon.threshold_source == EXACT and designer.bounds_used == 1
        assert mon.threshold == th.design_b(6.0, mon.geometry, SIG, 50.0, MTBF)
        # the worker that designed them ran at this process's priority (idle_worker=False)
        assert _policy(designer.worker_pid) == _policy(0)
    finally:
        designer.close()


#: the node's design worker: SCHED_IDLE, nice 19
IDLE = (getattr(os, 'SCHED_IDLE', None), 19)


def _policy(pid: int) -> tuple[int, int]:
    """(scheduling policy, niceness) of process ``pid``."""
    return os.sched_getscheduler(pid), os.getpriority(os.PRIO_PROCESS, pid)


@pytest.mark.skipif(not hasattr(os, 'SCHED_IDLE'), reason='no SCHED_IDLE on this system')
def test_the_node_designers_worker_runs_on_idle_cpu_only():
    # the default (the node's): the worker puts itself on SCHED_IDLE at nice 19 as it starts
    # (design_worker.idle_priority); the tests' workers keep this process's priority (see
    # test_reachable_designs_are_ready_before_the_isolation_needs_them). Polled, not timed: the
    # policy is the worker's first act, 60 s is only how long a broken worker is waited for.
    designer = ThresholdDesigner(background=True)
    try:
        designer.start()
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and (
                designer.worker_pid is None or _policy(designer.worker_pid) != IDLE):
            time.sleep(0.01)
        assert designer.worker_pid is not None and _policy(designer.worker_pid) == IDLE
    finally:
        designer.close()
    assert designer.worker_pid is None


def test_waiting_designer_gives_the_exact_b_at_once():
    mon = _monitor(None)
    assert mon.threshold_source == EXACT
    assert mon.threshold == th.design_b(6.0, Geometry.dodecahedron(), SIG, 50.0, MTBF)


@pytest.mark.parametrize('background', [False, True], ids=['waiting', 'background'])
def test_second_fault_100_ms_after_the_first_right_after_calibration_is_isolated(background):
    # 1 kHz, six gyros, calibration 2 s; gyro_2 biased 0.3 s after calibration ends and gyro_5
    # 100 ms later: both within the first second of monitoring. A 10 sigma bias adds ~20 to
    # the LLR per sample: each is isolated within a few ms of its onset (50 ms allowed for the
    # tail of the noise), on the bound or the exact B (the background designer is not waited
    # for: the node's case with a cold cache).
    rate = 1000.0
    designer = _background() if background else ThresholdDesigner()
    try:
        faults = [Fault(1, 'bias', 2.3, 10.0), Fault(4, 'bias', 2.4, 10.0)]
        sim = simulate(Geometry.dodecahedron(), 2.8, rate, noise_std=SIG, seed=19,
                       faults=faults, errors=None)
        mon = _monitor(designer, rate=rate)
        results = [mon.update(t, row) for t, row in zip(sim.t, sim.measurements)]
        evs = [e for r in results for e in r.events]
        assert [(e.reason, e.sensor_index) for e in evs] == [('sprt', 1), ('sprt', 4)]
        for e, f in zip(evs, faults):
            assert f.onset <= e.stamp <= f.onset + 0.05
            assert e.llr >= e.threshold
        assert mon.mode is Mode.DETECTION_ONLY and not mon.inconsistent
    finally:
        designer.close()


def test_stored_calibration_reset_and_recalibrate_never_wait(cold):
    # a stored calibration loads onto the bound when nothing is designed; once the exact B is
    # there, a reset and a recalibration take it at once (the designer keeps it)
    g = Geometry.dodecahedron()
    sim = simulate(g, 3.0, 50.0, noise_std=SIG, seed=6)
    fixed = _monitor(None, detector=DetectorParams(threshold=24.0))
    for t, row in zip(sim.t, sim.measurements):
        fixed.update(t, row)
    state = fixed.calibration_state()
    assert state is not None
    designer = _HeldDesigner()
    try:
        mon = _monitor(designer)
        assert mon.threshold_source == BOUND
        mon.load_calibration(state)
        assert mon.mode is Mode.MONITORING and mon.threshold_source == BOUND
        full = design_key(mon.config.detector, g, mon.noise_std)
        designer.release({full})
        assert designer.wait(300)
        mon.poll_design()
        exact = mon.threshold
        assert mon.threshold_source == EXACT
        assert exact == th.design_b(6.0, g, mon.noise_std, 50.0, MTBF)
        for again in (mon.reset, mon.recalibrate):
            again()
            assert mon.threshold_source == EXACT and mon.threshold == exact
    finally:
        designer.close()


def test_eq7_design_runs_no_chain(cold):
    # eq. (7) is closed-form: its reconfigurations need no root and no bound
    g = Geometry.dodecahedron().subset([0, 1, 2, 3, 4])
    b = th.design_b(6.0, g, SIG, 1000.0, MTBF, method='eq7')
    assert th.KNOWN_ROOTS == {}
    mon = _monitor(_background(),
                   detector=DetectorParams(sample_rate=50.0, threshold_method='eq7'))
    assert mon.threshold_source == EXACT and th.KNOWN_ROOTS == {}
    # the B design_threshold reports (it computes the ARL design beside it)
    assert b == th.design_threshold(6.0, g, SIG, 1000.0, MTBF, method='eq7').threshold


def test_the_isolating_epoch_finds_its_sets_geometry_built_off_the_data_path(cold, monkeypatch):
    """
    The event's capability and active set come from a geometry the design preparation built.

    Monitor._prepare_reachable builds every set one isolation reaches on the designer's thread,
    with its capability; the epoch that isolates then builds no Geometry before the event is
    announced (Monitor.on_isolated), and the event says what the set computed inline says.
    """
    designer = _HeldDesigner()  # no design runs: the geometries alone are under test
    me = threading.current_thread()
    built_here: list[tuple] = []
    real = Geometry.subset

    def subset(self, keep):
        if threading.current_thread() is me:
            built_here.append(tuple(keep))
        return real(self, keep)

    monkeypatch.setattr(Geometry, 'subset', subset)
    try:
        sim = simulate(Geometry.dodecahedron(), 6.0, 50.0, noise_std=SIG, seed=4,
                       faults=[Fault(2, 'bias', 3.0, 10.0)])
        mon = _monitor(designer)
        at_announcement: list[list] = []
        mon.on_isolated = lambda events: at_announcement.append(list(built_here))
        results, prepared = [], False
        for t, row in zip(sim.t, sim.measurements):
            results.append(mon.update(t, row))
            if not prepared and mon.mode is not Mode.CALIBRATING:
                assert designer.wait(60)  # the reachable sets of the full set are built
                prepared = True
                built_here.clear()
        (ev,) = [e for r in results for e in r.events]
        assert ev.sensor_index == 2
        assert at_announcement == [[]]  # no geometry built on the data path before the event
        left = [i for i in range(6) if i != 2]
        inline = real(Geometry.dodecahedron(), left)
        assert ev.capability == inline.capability
        assert ev.active_sensors == tuple(mon.names[i] for i in left)
        np.testing.assert_array_equal(mon.geometry.axes, inline.axes)
    finally:
        designer.close()


class _Pool:
    """The worker's stand-in: each submitted design waits for the test to finish it."""

    def __init__(self) -> None:
        self.jobs: list = []

    def submit(self, key, known):
        from concurrent.futures import Future

        f: Future = Future()
        self.jobs.append((key, f))
        return f

    def close(self) -> None:
        pass


def test_the_roots_are_saved_once_per_batch_of_designs_not_per_design(cold):
    """
    on_designed (the node's threshold-cache save, ms of CPU in its process) runs once a batch.

    Three designs queued: none saved while any is out, one save when the last comes back, and
    close() saves what came back since (none here: nothing left unsaved).
    """
    saves: list[int] = []
    designer = _background(on_designed=lambda: saves.append(1))
    pool = designer._pool = _Pool()
    g = Geometry.dodecahedron()
    params = DetectorParams(sample_rate=50.0)
    for drop in range(3):
        keep = [i for i in range(6) if i != drop]
        b, source = designer.threshold(params, g.subset(keep), np.full(5, SIG))
        assert source == BOUND
    assert len(pool.jobs) == 3
    for n, (key, f) in enumerate(pool.jobs):
        assert saves == []  # a design is still out
        f.set_result((20.0 + n, {}))
        assert designer.ready(key) == 20.0 + n
    assert saves == [1] and designer.designed == 3
    designer.close()
    assert saves == [1]


def test_an_exact_b_that_comes_back_builds_its_detector_later_on_the_data_paths_thread(cold):
    """
    when_known's call for the exact B is a build of one piece, not work on the reply thread.

    The thread that takes a design back (the worker's replies) queued the detector's build and
    returned; the caller's next build_step (the node: its input thread, idle) runs it, and
    wait() finds it even though the design showed done before the piece ran.
    """
    designer = _background()
    pool = designer._pool = _Pool()
    g = Geometry.dodecahedron().subset([0, 1, 2, 3, 4])
    params, noise = DetectorParams(sample_rate=50.0), np.full(5, SIG)
    designer.prepare(params, g, noise)
    assert len(pool.jobs) == 1
    me = threading.get_ident()
    calls: list = []
    designer.when_known(params, g, noise, lambda b: calls.append((b, threading.get_ident())))
    assert len(calls) == 1 and calls[0][1] == me  # the bound, at once
    _, future = pool.jobs[0]
    reply = threading.Thread(target=future.set_result, args=((20.0, {}),))
    reply.start()
    reply.join()
    assert len(calls) == 1  # nothing built on the reply thread
    assert designer.pending == 1  # the detector's build, queued
    assert designer.wait(5)
    assert calls[1] == (20.0, me) and designer.pending == 0
    designer.close()


def test_the_worker_saves_the_roots_after_a_design_when_asked(tmp_path):
    """
    ``--after-design=module:function``: the worker process calls it after its reply.

    The node's threshold-cache save runs there (off the node's GIL). The job's roots are all
    given, so the design runs no chain; the cache file the worker wrote holds every one.
    """
    import json
    import subprocess
    import sys

    from redundant_imu_fdi.core import designer as designer_mod
    from redundant_imu_fdi.core.design_worker import (AFTER_DESIGN, encode_key, roots_list,
                                                      SAME_PRIORITY)

    g, params, noise = Geometry.dodecahedron(), DetectorParams(sample_rate=50.0), np.full(6, SIG)
    key = design_key(params, g, noise)
    keys, target = th.design_keys(*designer_mod._args(key))
    known = {(k, target): 10.0 + j for j, k in enumerate(keys)}
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path),
               PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    env.pop('REDUNDANT_IMU_FDI_NO_THRESHOLD_CACHE', None)
    job = json.dumps({'id': 0, 'key': encode_key(key), 'known': roots_list(known)}) + '\n'
    done = subprocess.run(
        [sys.executable, '-m', 'redundant_imu_fdi.core.design_worker', SAME_PRIORITY,
         AFTER_DESIGN + 'redundant_imu_fdi.threshold_cache:save'],
        input=job, capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    assert 'b' in json.loads(done.stdout.splitlines()[0])
    doc = json.loads((tmp_path / 'redundant_imu_fdi' / 'threshold_roots.json').read_text())
    saved = {k for roots in doc['by_tag'].values() for k in roots}
    assert {f'{a!r}:{t!r}' for a, t in known} <= saved


def _four(rate: float) -> tuple[DetectorParams, Geometry, np.ndarray]:
    """Return a cheap design: four gyros (two roots), mtbf 2 s (a short target ARL)."""
    g = Geometry(axes=np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0.6, 0.48, 0.64]]))
    return DetectorParams(false_alarm_mtbf=2.0, sample_rate=rate), g, np.full(4, SIG)


def test_the_worker_starts_only_for_a_design_no_known_root_answers(cold):
    """
    A node whose designs are all kept (threshold cache) never starts the worker process.

    The first design that needs a root nobody knows starts it, off the caller's thread: the
    caller gets the bound at once, the exact B when the worker has designed it.
    """
    kept, new = _four(50.0), _four(100.0)
    b_kept = th.design_b(6.0, kept[1], kept[2], 50.0, 2.0)  # its roots now known here
    designer = ThresholdDesigner(background=True, idle_worker=False)
    try:
        designer.prepare(*kept)
        assert designer.threshold(*kept) == (b_kept, EXACT)
        assert designer.wait(60) and designer.worker_pid is None  # nothing to design
        b, source = designer.threshold(*new)
        assert source == BOUND and designer.pending == 1
        assert designer.wait(300) and designer.worker_pid is not None
        th.KNOWN_ROOTS.clear()
        th._cached_threshold.cache_clear()
        assert designer.threshold(*new) == (th.design_b(6.0, new[1], new[2], 100.0, 2.0), EXACT)
        assert b >= designer.threshold(*new)[0]  # the bound was the safe side
    finally:
        designer.close()


def test_a_design_queued_while_the_worker_starts_ends_with_close(cold):
    """close() right after the first queued design: its future fails, nothing waits on it."""
    designer = ThresholdDesigner(background=True, idle_worker=False)
    designer.prepare(*_four(50.0))
    designer.close()
    assert designer.wait(60) and designer.pending == 0 and designer.worker_pid is None
