"""
output_policy.OutputPolicy without ROS: what is published for which epoch.

Epochs are stand-ins with the fields the policy reads; the outputs record every call.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from redundant_imu_fdi import output_policy as op

B = 20.0


class Recorder:
    """An Outputs that records (kind, stamp, detail) per call."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def fused(self, r):
        self.calls.append(('fused', r.stamp))

    def health(self, r):
        self.calls.append(('health', r.stamp))

    def event(self, ev, fresh):
        self.calls.append(('event', ev.stamp, ev.sensor_index, fresh))

    def calibration(self, r, source):
        self.calls.append(('calibration', r.stamp, source))

    def diagnostics(self, stamp):
        self.calls.append(('diagnostics', stamp))

    def of(self, kind: str) -> list[tuple]:
        return [c for c in self.calls if c[0] == kind]


def epoch(stamp, mode='monitoring', llr=(0.0,) * 6, events=(), fused=True, processed=True,
          threshold=B):
    return SimpleNamespace(stamp=stamp, mode=mode, processed=processed,
                           llr=np.asarray(llr, float), threshold=threshold, events=tuple(events),
                           fused_rate=np.zeros(3) if fused else np.full(3, np.nan))


def event(stamp, index=2, reason='sprt'):
    from redundant_imu_fdi.core.monitor import IsolationEvent

    return IsolationEvent(stamp=stamp, sensor_index=index, sensor_name=f'gyro_{index + 1}',
                          reason=reason, llr=25.0, threshold=B, onset_stamp=stamp - 0.1,
                          active_sensors=(), capability='isolation')


def run(epochs, decimation=1, warn_fraction=0.5, periodic=None, batches=None):
    rec = Recorder()
    policy = op.OutputPolicy(6, rec, periodic=periodic)
    for batch in (batches or [epochs]):
        policy.handle(batch, warn_fraction, decimation)
    return policy, rec


def test_nothing_in_nothing_out():
    """The flush at deactivate with nothing pending (it raised UnboundLocalError once)."""
    policy, rec = run([])
    assert rec.calls == [] and policy.epochs == 0 and policy.last_result is None


def test_health_decimated_fused_only_when_finite():
    epochs = [epoch(float(k), fused=k % 4 != 3) for k in range(1, 11)]
    policy, rec = run(epochs, decimation=3)
    assert [c[1] for c in rec.of('health')] == [3.0, 6.0, 9.0]  # every 3rd epoch, counted from 1
    assert [c[1] for c in rec.of('fused')] == [float(k) for k in range(1, 11) if k % 4 != 3]
    assert policy.epochs == 10 and policy.last_result is epochs[-1]


def test_diagnostics_at_once_on_first_epoch_mode_change_and_event():
    epochs = [epoch(1.0, 'calibrating'), epoch(1.02, 'calibrating'), epoch(1.04), epoch(1.06),
              epoch(1.08, events=[event(1.08)]), epoch(1.10)]
    policy, rec = run(epochs)
    assert [c[1] for c in rec.of('diagnostics')] == [1.0, 1.04, 1.08]
    assert rec.of('event') == [('event', 1.08, 2, True)]
    assert policy.isolation_reason == ['', '', 'sprt', '', '', '']
    # the event goes out before the array that shows it
    assert rec.calls.index(('event', 1.08, 2, True)) < rec.calls.index(('diagnostics', 1.08))


def test_calibration_published_once_at_the_first_processed_monitoring_epoch():
    rec = Recorder()
    policy = op.OutputPolicy(6, rec)
    policy.calibration_pending = 'loaded'
    epochs = [epoch(1.0, 'calibrating'), epoch(1.02, processed=False), epoch(1.04), epoch(1.06)]
    policy.handle(epochs, 0.5, 1)
    assert rec.of('calibration') == [('calibration', 1.04, 'loaded')]
    assert ('diagnostics', 1.04) in rec.calls and policy.calibration_pending == ''


def test_a_warn_flip_is_published_at_most_every_limit_and_never_lost():
    """
    Epochs every 1/32 s (exact in binary).

    gyro_3's flag goes up at k = 4 (published), down at k = 5 and up again at k = 6 (inside the 0.1
    s limit: held), then stays: the held change goes out at the first epoch past the limit, k = 8
    (4/32 s after k = 4), showing the flags in force then. The limit runs on data time, not wall
    time.
    """
    t = [10.0 + k / 32 for k in range(16)]
    up = [0.0, 0.0, 15.0, 0.0, 0.0, 0.0]  # 15 > 0.5 * B
    epochs = [epoch(t[k], llr=up if k == 4 or k >= 6 else [0.0] * 6) for k in range(16)]
    _, rec = run(epochs)
    # the first epoch, the flip, the held flip
    assert [c[1] for c in rec.of('diagnostics')] == [t[0], t[4], t[8]]


def test_no_warn_before_a_threshold_exists():
    epochs = [epoch(1.0 + 0.5 * k, llr=[3.0] * 6, threshold=t)
              for k, t in enumerate([0.0, math.nan, 0.0])]
    _, rec = run(epochs)
    assert [c[1] for c in rec.of('diagnostics')] == [1.0]  # the first epoch only


def test_held_events_go_out_with_the_first_epoch_in_its_stamp():
    rec = Recorder()
    policy = op.OutputPolicy(6, rec)
    policy.held_events.append(event(math.nan, index=4, reason='persisted'))
    policy.handle([epoch(7.0, 'calibrating'), epoch(7.02, 'calibrating')], 0.5, 1)
    assert rec.of('event') == [('event', 7.0, 4, False)]  # not fresh: on record already
    assert policy.isolation_reason[4] == 'persisted' and policy.held_events == []


def test_restart_publishes_afresh_and_readmit_forgets_isolations():
    policy, rec = run([epoch(1.0, events=[event(1.0)]), epoch(1.02)])
    policy.restart(readmit=False)
    assert policy.isolation_reason[2] == 'sprt'
    policy.handle([epoch(1.04)], 0.5, 1)
    assert rec.of('diagnostics')[-1] == ('diagnostics', 1.04)  # a first epoch again
    policy.restart(readmit=True)
    assert policy.isolation_reason == [''] * 6 and policy.last_result is None


def test_periodic_in_data_time_for_the_replay():
    epochs = [epoch(10.0 + 0.25 * k) for k in range(13)]  # 10.0 .. 13.0
    _, rec = run(epochs, periodic=1.0)
    assert [c[1] for c in rec.of('diagnostics')] == [10.0, 11.0, 12.0, 13.0]
    _, node = run(epochs)  # the node: its own timer
    assert [c[1] for c in node.of('diagnostics')] == [10.0]


def test_batches_do_not_change_the_decisions():
    """
    The node gets epochs in the input thread's batches, the replay in push()'s.

    One decision per epoch either way.
    """
    epochs = [epoch(1.0 + 0.02 * k, 'calibrating' if k < 5 else 'monitoring',
                    llr=[12.0 if k in (8, 9, 14) else 0.0] + [0.0] * 5,
                    events=[event(1.0 + 0.02 * k)] if k == 20 else ()) for k in range(30)]
    _, whole = run(epochs, decimation=2)
    batches = [epochs[:3], epochs[3:4], epochs[4:17], [], epochs[17:]]
    _, parts = run(epochs, decimation=2, batches=batches)
    assert whole.calls == parts.calls


@pytest.mark.parametrize('state, error, level, words', [
    ('unconfigured', '', op.WARN, 'not monitoring'),
    ('inactive', '', op.WARN, 'inactive'),
    ('unconfigured', 'configure failed: sensor_axes: 5 values', op.ERROR,
     'configure failed: sensor_axes'),
])
def test_lifecycle_status(state, error, level, words):
    st = op.lifecycle_status('fdi', state, error)
    assert st.name == 'fdi: gyro set' and st.level == level and words in st.message
    assert dict(st.values)['lifecycle_state'] == state
    assert dict(st.values).get('error', '') == error
