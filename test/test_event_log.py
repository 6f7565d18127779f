"""EventLog: one fsync'd JSON line per event, truncated tail tolerated, reset semantics."""
import json
import os

from redundant_imu_fdi.core import event_log as el
from redundant_imu_fdi.core.event_log import EventLog, isolated_since_reset, read_events, read_log


def event(i, stamp):
    return {
        'stamp': stamp, 'sensor_index': i, 'sensor_name': f'gyro_{i + 1}', 'reason': 'sprt',
        'llr': 5.5, 'threshold': 5.08, 'onset_stamp': stamp - 0.2,
        'active_sensors': ['gyro_1', 'gyro_2'], 'capability': 'isolation',
    }


def test_lines_written_and_fsynced(tmp_path, monkeypatch):
    synced = []
    real = os.fsync
    monkeypatch.setattr(el.os, 'fsync', lambda fd: (synced.append(fd), real(fd)))
    path = tmp_path / 'deep' / 'dir' / 'events.jsonl'  # directories created
    log = EventLog(path)
    log.append(event(2, 101.0))
    assert len(synced) == 1
    # on disk before close (another reader sees it)
    line = path.read_text().splitlines()[0]
    d = json.loads(line)
    assert d['type'] == 'isolation' and d['sensor_index'] == 2 and 'wall_time' in d
    log.append(event(4, 150.0))
    log.close()
    assert len(synced) == 2 and len(read_events(path)) == 2


def test_isolation_event_dataclass_is_serialised(tmp_path):
    from redundant_imu_fdi.core import monitor as mon
    from redundant_imu_fdi.core.geometry import Capability

    ev = mon.IsolationEvent(
        stamp=1.0, sensor_index=0, sensor_name='gyro_1', reason='timeout', llr=float('nan'),
        threshold=5.0, onset_stamp=0.5, active_sensors=('gyro_2',), capability=Capability.NONE,
    )
    with EventLog(tmp_path / 'e.jsonl') as log:
        log.append(ev)
    (d,) = read_events(tmp_path / 'e.jsonl')
    assert d['capability'] == 'none' and d['llr'] is None and d['active_sensors'] == ['gyro_2']


def test_truncated_last_line_is_skipped_and_counted(tmp_path):
    path = tmp_path / 'e.jsonl'
    with EventLog(path) as log:
        log.append(event(0, 1.0))
        log.append(event(1, 2.0))
    with open(path, 'a') as f:
        f.write(json.dumps({'type': 'isolation', **event(3, 3.0)})[:40])  # killed mid-write
    records, skipped = read_log(path)
    assert [r['sensor_index'] for r in records] == [0, 1] and skipped == 1
    # appending after the crash still gives readable lines (new line starts fresh)
    with EventLog(path) as log:
        log.append(event(5, 4.0))
    records, skipped = read_log(path)
    assert [r['sensor_index'] for r in records] == [0, 1, 5] and skipped == 1


def test_reset_semantics(tmp_path):
    path = tmp_path / 'e.jsonl'
    assert isolated_since_reset(path) == []  # no file yet
    with EventLog(path) as log:
        log.append(event(0, 1.0))
        log.append_reset(2.0)
        log.append(event(3, 3.0))
        log.append(event(4, 4.0))
    assert [r['sensor_index'] for r in isolated_since_reset(path)] == [3, 4]
    with EventLog(path) as log:
        log.append_reset(5.0)
    assert isolated_since_reset(path) == []
    assert [r['type'] for r in read_events(path)] == [
        'isolation',
        'reset',
        'isolation',
        'isolation',
        'reset',
    ]


def test_background_sync_writes_at_once_and_fsyncs_on_its_own_thread(tmp_path, monkeypatch):
    """The line is in the file when append returns; the fsync follows on the log's thread."""
    import threading

    gate = threading.Event()
    synced = []
    real = os.fsync

    def slow_fsync(fd):
        gate.wait(10.0)  # held until the test has read the file: the append did not wait for it
        synced.append(threading.current_thread().name)
        real(fd)

    monkeypatch.setattr(el.os, 'fsync', slow_fsync)
    path = tmp_path / 'events.jsonl'
    log = EventLog(path, background_sync=True)
    log.append(event(2, 101.0))
    assert json.loads(path.read_text().splitlines()[0])['sensor_index'] == 2
    assert synced == [] and not log.wait_synced(0.05)  # the fsync is still held
    gate.set()
    assert log.wait_synced(10.0)
    assert synced == ['event_log_fsync']
    log.append(event(4, 150.0))
    log.close()  # fsyncs what was written before it closes
    assert len(synced) == 2 and len(read_events(path)) == 2
    assert log.take_sync_failures() == (0, '')


def test_a_failed_background_fsync_is_counted_not_lost(tmp_path, monkeypatch):
    def failing(fd):
        raise OSError(5, 'Input/output error')

    monkeypatch.setattr(el.os, 'fsync', failing)
    log = EventLog(tmp_path / 'events.jsonl', background_sync=True)
    log.append(event(1, 10.0))
    assert log.wait_synced(10.0)
    assert log.take_sync_failures() == (1, 'Input/output error')
    assert log.take_sync_failures() == (0, 'Input/output error')  # taken once
    log.close()
