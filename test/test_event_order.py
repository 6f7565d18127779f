"""
An isolation's event goes out before the event log's fsync thread is woken (FdiSession).

The record is in the log's file before the event is published (a crash after the publish
still finds it), and the thread that fsyncs it is woken only after the publish: a thread woken
before it takes the GIL from the data path on its way to the fsync, and on a busy machine the
event waited for that thread to get a CPU back. The session of test_session's stream (six gyros
at 50 Hz, B fixed, a 300 sigma bias on gyro_3), with the node's background fsync.
"""
from __future__ import annotations

import threading

from redundant_imu_fdi.core.event_log import read_events
from redundant_imu_fdi.session import FdiSession

from test_session import _config, _samples, Recorder  # noqa: I100


def test_the_event_is_published_after_its_record_and_before_the_fsync_thread_wakes(
        tmp_path, monkeypatch):
    cfg = _config(tmp_path)
    order: list[str] = []

    class Published(Recorder):
        def event(self, ev) -> None:
            order.append(f'publish ({len(read_events(cfg.event_log))} on file)')
            super().event(ev)

    rec = Published(cfg.event_log)
    session = FdiSession(cfg, rec, background_save=True)  # the node's: fsync on a thread
    log = session.event_log
    cond = log._cond  # noqa: SLF001 - the condition the fsync thread waits on
    real = type(cond).notify_all

    def notify_all(self):
        if self is cond and threading.current_thread() is threading.main_thread():
            order.append('wake the fsync thread')
        return real(self)

    monkeypatch.setattr(type(cond), 'notify_all', notify_all)
    session.load_calibration()
    session.feed(_samples(8.0))
    monkeypatch.undo()
    assert [e[2:] for e in rec.of('event')] == [('gyro_3', 'sprt')]
    assert order == ['publish (1 on file)', 'wake the fsync thread']
    assert log.wait_synced(10.0)  # and the fsync did follow
    session.close()
