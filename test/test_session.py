"""
FdiSession without ROS: a recording fake output, no DDS.

The stream: six gyros of the default dodecahedron at 50 Hz, white noise of 1 deg/h (the
default noise_std), calibration 2 s, B fixed at 24 (no threshold design in a unit test);
a bias of 300 sigma on gyro_3 from 4 s, far past B within a few epochs, so the SPRT
isolates it whatever the seed's noise.
"""
from __future__ import annotations

import numpy as np
import pytest
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.event_log import read_events
from redundant_imu_fdi.session import FdiSession
import yaml

RATE = 50.0
T0 = 1_700_000_000.0
SIGMA = 4.8481e-6  # rad/s, 1 deg/h: FdiConfig's default noise_std
FAULTY = 2  # gyro_3
ONSET = 4.0  # s


class Recorder:
    """A SessionOutputs that records every call, and what the event log held at each event."""

    def __init__(self, log_path: str = '') -> None:
        self.calls: list[tuple] = []
        self.lines: list[tuple[str, str]] = []
        self.log_path = log_path
        self.logged_at_publication: list[int] = []

    def fused(self, r) -> None:
        self.calls.append(('fused', r.stamp))

    def health(self, r) -> None:
        self.calls.append(('health', r.stamp))

    def event(self, ev) -> None:
        reason = getattr(ev.reason, 'value', ev.reason)
        self.calls.append(('event', ev.stamp, ev.sensor_name, str(reason)))
        if self.log_path:
            self.logged_at_publication.append(len(read_events(self.log_path)))

    def calibration(self, r, source, path, monitors) -> None:
        self.calls.append(('calibration', r.stamp, source, path, len(monitors)))

    def diagnostics(self, stamp, statuses) -> None:
        self.calls.append(('diagnostics', stamp, [(s.name, s.level) for s in statuses]))

    def log(self, level, text) -> None:
        self.lines.append((level, text))

    def of(self, kind: str) -> list[tuple]:
        return [c for c in self.calls if c[0] == kind]


def _config(tmp_path, **params) -> FdiConfig:
    base = {'calibration_time': 2.0, 'threshold': 24.0, 'compiled': False,
            'event_log': str(tmp_path / 'events.jsonl'),
            'calibration_file': str(tmp_path / 'calibration.json')}
    return FdiConfig.defaults().replace(**{**base, **params})


def _samples(seconds: float, fault: bool = True, seed: int = 7, t0: float = T0):
    """(channel, stamp, value) per set, gyros in order: noise, and the bias from ONSET."""
    rng = np.random.default_rng(seed)
    n = int(seconds * RATE)
    values = rng.standard_normal((n, 6)) * SIGMA
    if fault:
        values[int(ONSET * RATE):, FAULTY] += 300 * SIGMA
    for k in range(n):
        for i in range(6):
            yield i, t0 + k / RATE, float(values[k, i])


@pytest.fixture
def faulted(tmp_path):
    """Feed a session 8 s with the fault; yield (session, recorder, cfg)."""
    cfg = _config(tmp_path)
    rec = Recorder(cfg.event_log)
    session = FdiSession(cfg, rec, background_save=False)
    assert session.load_calibration().status == 'none'  # first start
    assert session.restore_isolations() == []
    n = session.feed(_samples(8.0))
    assert n == 8 * 50 * 6
    yield session, rec, cfg
    session.close()


def test_an_isolation_is_logged_before_it_is_published_and_said(faulted):
    session, rec, cfg = faulted
    events = rec.of('event')
    assert [e[2:] for e in events] == [('gyro_3', 'sprt')]
    stamp = events[0][1]
    assert T0 + ONSET <= stamp < T0 + ONSET + 1.0
    # the record was on disk when the event was published (log first, then publish)
    assert rec.logged_at_publication == [1]
    (record,) = read_events(cfg.event_log)
    assert record['type'] == 'isolation' and record['sensor_name'] == 'gyro_3'
    assert record['stamp'] == pytest.approx(stamp)
    warnings = [t for lvl, t in rec.lines if lvl == 'warning' and t.startswith('sprt: gyro_3')]
    assert len(warnings) == 1 and 'active: gyro_1, gyro_2, gyro_4' in warnings[0]
    # the diagnostics at the event's epoch say ERROR for gyro_3
    diag = [c for c in rec.of('diagnostics') if c[1] == stamp]
    assert diag and dict(diag[-1][2])['redundant_imu_fdi: gyro_3'] == 2
    assert session.received == [400] * 6
    assert session.last_stamp == [T0 + 399 / RATE] * 6
    assert session.gyro_set_state().event_log == 'ok'


def test_the_calibration_is_stored_and_published_once(faulted, tmp_path):
    session, rec, cfg = faulted
    cal = rec.of('calibration')
    # published at the first monitored epoch after calibrating: 2 s of data in
    assert len(cal) == 1
    _, stamp, source, path, n_monitors = cal[0]
    assert source == 'calibrated' and path == cfg.calibration_file and n_monitors == 1
    assert T0 + 2.0 - 1 / RATE <= stamp <= T0 + 2.0 + 2 / RATE
    doc = yaml.safe_load((tmp_path / 'calibration.json').read_text())
    assert doc['sample_rate'] == RATE and len(doc['noise_std']) == 6
    assert session.calibration.saved == 1


def test_a_stored_calibration_monitors_from_the_first_sample(faulted, tmp_path):
    _, _, cfg = faulted
    rec = Recorder()
    fresh = FdiSession(cfg.replace(event_log=''), rec, background_save=False)
    loaded = fresh.load_calibration()
    assert loaded.loaded, loaded.message
    assert any(lvl == 'info' and 'loaded' in t for lvl, t in rec.lines)
    fresh.feed(_samples(1.0, fault=False, t0=T0 + 100.0))
    (cal,) = rec.of('calibration')
    assert cal[2:4] == ('loaded', cfg.calibration_file)
    assert cal[1] == pytest.approx(T0 + 100.0)  # the first epoch
    assert rec.of('event') == []


def test_reset_readmits_logs_a_reset_record_and_calibrates_again(faulted):
    session, rec, cfg = faulted
    assert not session.pipeline.monitor.active[FAULTY]
    reply = session.reset()
    assert reply == '6 gyros re-admitted; calibrating for 2 s'
    assert all(session.pipeline.monitor.active)
    assert session.policy.isolation_reason == [''] * 6
    last = read_events(cfg.event_log)[-1]
    assert last['type'] == 'reset' and last['stamp'] == pytest.approx(T0 + 399 / RATE)
    assert ('info', 'reset: all 6 gyros re-admitted, calibrating again') in rec.lines
    assert session.gyro_set_state().mode == 'calibrating'


def test_persisted_isolations_come_back_held_and_are_not_logged_again(faulted):
    session, _, cfg = faulted
    session.close()
    cfg = cfg.replace(persist_isolations=True, calibration_file='')
    rec = Recorder(cfg.event_log)
    again = FdiSession(cfg, rec, background_save=False)
    held = again.restore_isolations()
    assert [(e.sensor_name, str(e.reason.value)) for e in held] == [('gyro_3', 'persisted')]
    assert not again.pipeline.monitor.active[FAULTY]
    again.feed(_samples(0.1, fault=False, t0=T0 + 50.0))
    (ev,) = rec.of('event')
    assert ev[1:] == (T0 + 50.0, 'gyro_3', 'persisted')  # stamped with the first epoch
    assert rec.logged_at_publication == [1]  # still the one record: not logged again
    assert len(read_events(cfg.event_log)) == 1
    assert again.gyro_set_state().persist_isolations == 'on'
    again.close()


def test_an_exception_in_the_pipeline_is_counted_and_logged_once_not_raised(tmp_path):
    cfg = _config(tmp_path, event_log='', calibration_file='')

    def broken(channel, stamp, value):
        raise RuntimeError('boom')

    rec = Recorder()
    session = FdiSession(cfg, rec)
    session.pipeline.push = broken
    assert session.push(0, T0, 0.0) == [] and session.push(1, T0, 0.0) == []
    assert session.internal_errors == 2
    assert session.gyro_set_state().internal_errors == 2
    # throttled: one line for the two
    assert rec.lines == [('error', 'pipeline error on sensor 0: RuntimeError: boom')]
    assert session.received[:2] == [1, 1]
    offline = FdiSession(cfg, Recorder(), guard=False)  # replay: an error stops the run
    offline.pipeline.push = broken
    with pytest.raises(RuntimeError, match='boom'):
        offline.push(0, T0, 0.0)


def test_without_outputs_the_epochs_go_to_on_results_and_the_calibration_is_stored(tmp_path):
    cfg = _config(tmp_path, event_log='')
    session = FdiSession(cfg, None, background_save=False)
    assert session.policy is None
    seen: list = []
    session.on_results = seen.extend
    session.feed(_samples(8.0))
    assert len(seen) == 400 == session.epochs
    events = [e.sensor_name for r in seen for e in r.events]
    assert events == ['gyro_3']
    assert session.calibration.saved == 1


def test_a_rate_4x_off_is_logged_refused_and_the_set_status_says_why(tmp_path):
    """The node's path: sample_rate 200 on a 50 Hz stream (core/data_check.py)."""
    rec = Recorder()
    session = FdiSession(_config(tmp_path, sample_rate=200.0), rec)
    session.feed(_samples(4.0, fault=True))
    errors = [text for level, text in rec.lines if level == 'error']
    assert any('sample_rate: 200 Hz configured' in t and 'arrive at 50 Hz' in t for t in errors)
    assert any(t.startswith('not monitoring:') for t in errors)
    assert rec.of('event') == []  # the bias at 4 s: no decision on data that do not fit
    # /diagnostics at once, the gyro set ERROR (level 2) with the reason
    name, level = rec.of('diagnostics')[-1][2][-1]
    assert name.endswith('gyro set') and level == 2
    state = session.gyro_set_state()
    assert 'arrive at 50 Hz' in state.refused and state.data_findings[0][0] == 'error'


def test_an_isolation_is_published_before_the_monitor_reconfigures(tmp_path, monkeypatch):
    """
    The event goes out when the Monitor decides it, ahead of the reconfiguration that follows.

    Monitor._configure is wrapped to mark the recorder's call list: the event must come before
    the reconfiguration's mark, once, with the fields of the epoch's own event (the capability
    and the active set after the isolation), and still after its record reached the log.
    """
    from redundant_imu_fdi.core.monitor import Monitor

    cfg = _config(tmp_path)
    rec = Recorder(cfg.event_log)
    real = Monitor._configure

    def marked(self, idx, kf='transfer'):
        rec.calls.append(('configure', len(idx)))
        return real(self, idx, kf)

    monkeypatch.setattr(Monitor, '_configure', marked)
    session = FdiSession(cfg, rec, background_save=True)  # the node's: fsync on a thread
    session.load_calibration()
    epoch_events = []
    session.on_results = lambda results: epoch_events.extend(
        ev for r in results for ev in r.events)
    session.feed(_samples(8.0))
    assert session.gyro_set_state().event_log == 'ok'
    session.close()
    order = [c[:2] if c[0] == 'configure' else c[0] for c in rec.calls
             if c[0] in ('configure', 'event')]
    assert order[-2:] == ['event', ('configure', 5)]  # the isolation's reconfiguration: 5 left
    assert [e[2:] for e in rec.of('event')] == [('gyro_3', 'sprt')]  # published once
    (ev,) = epoch_events
    assert ev.active_sensors == ('gyro_1', 'gyro_2', 'gyro_4', 'gyro_5', 'gyro_6')
    assert str(getattr(ev.capability, 'value', ev.capability)) == 'isolation'
    assert rec.logged_at_publication == [1]


def test_a_persisted_isolation_at_set_up_is_held_not_published_early(faulted, tmp_path):
    session, rec, cfg = faulted
    cfg2 = cfg.replace(persist_isolations=True)
    rec2 = Recorder(cfg2.event_log)
    again = FdiSession(cfg2, rec2, background_save=False)
    again.load_calibration()
    assert [e.sensor_name for e in again.restore_isolations()] == ['gyro_3']
    assert rec2.of('event') == []  # held for the first epoch
    again.feed(_samples(0.1, fault=False, t0=T0 + 100.0))
    again.close()
    assert [e[2:] for e in rec2.of('event')] == [('gyro_3', 'persisted')]
    assert len(read_events(cfg.event_log)) == 1  # not logged a second time


def test_the_design_worker_starts_only_for_a_design_the_kept_roots_lack(tmp_path, monkeypatch):
    """
    Check that the node's session starts its design worker only for a root nobody kept.

    Not at set-up: a node whose roots are in the threshold cache never pays the start. A first
    session designs everything 8 s of data need (the sets after calibration and those one
    isolation reaches) in its worker; a second on the same data (the same noise estimate, the
    same designs) finds every root kept and starts none. The workers keep this process's priority
    (idle_worker False, set before they start): an idle-priority one may wait long for a free core
    on a loaded machine, and only whether it starts is in question here.
    """
    import threading

    from redundant_imu_fdi.core import threshold as th

    def starting() -> bool:
        return any(t.name == 'threshold_design_start' for t in threading.enumerate())

    monkeypatch.setattr(th, 'KNOWN_ROOTS', {})
    th._cached_threshold.cache_clear()
    cfg = _config(tmp_path, threshold=0.0, event_log='')  # 0: designed from the noise
    for first in (True, False):
        session = FdiSession(cfg, None, background_save=False, background_designs=True)
        designer = session.designer
        designer.idle_worker = False
        seen: list = []
        session.on_results = seen.extend
        try:
            assert designer.worker_pid is None and not starting()  # not at set-up
            session.feed(_samples(8.0))
            assert designer.wait(300)  # every build and design queued, done
            assert [e.sensor_name for r in seen for e in r.events] == ['gyro_3']
            if first:
                assert designer.bounds_used >= 1 and designer.worker_pid is not None
            else:
                assert designer.bounds_used == 0 and designer.designed == 0
                assert designer.worker_pid is None and not starting()
        finally:
            session.close()
    th._cached_threshold.cache_clear()
