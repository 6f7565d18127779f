"""
The node's input thread hands its log lines and /diagnostics arrays to the executor.

ros/deferred.py (DeferredWork) and publishers.NodeOutputs: what the input thread would log or
publish on /diagnostics waits, in order, for the executor thread; the isolation event itself
is published on the input thread, before any of them runs. On any other thread (the executor,
a transition) a line or array goes out at once, after the deferred ones before it.
"""
from __future__ import annotations

import threading
from types import SimpleNamespace

from redundant_imu_fdi.ros.deferred import DeferredWork
from redundant_imu_fdi.ros.publishers import NodeOutputs


def test_deferred_calls_wait_for_run_and_run_in_order():
    woken = []
    work = DeferredWork(wake=lambda: woken.append(1))
    done = []
    t = threading.Thread(target=lambda: [work.defer(done.append, i) for i in range(5)])
    t.start()
    t.join()
    assert done == [] and len(work) == 5 and len(woken) == 5  # nothing ran on the caller
    assert work.run() == 5
    assert done == [0, 1, 2, 3, 4] and len(work) == 0
    assert work.run() == 0


def test_a_deferred_call_that_raises_is_reported_and_the_rest_still_run():
    errors, done = [], []
    work = DeferredWork(on_error=errors.append)

    def bad() -> None:
        raise OSError('publisher gone')

    work.defer(done.append, 'a')
    work.defer(bad)
    work.defer(done.append, 'b')
    assert work.run() == 3
    assert done == ['a', 'b']
    assert errors == ['bad: OSError: publisher gone']


def test_beyond_the_bound_the_oldest_calls_are_dropped_and_counted():
    work = DeferredWork(max_pending=3)
    done = []
    for i in range(5):
        work.defer(done.append, i)
    assert work.dropped == 2
    work.run()
    assert done == [2, 3, 4]


class _Logger:
    def __init__(self, lines: list) -> None:
        self._lines = lines

    def info(self, text: str) -> None:
        self._lines.append(('info', text))

    def warning(self, text: str) -> None:
        self._lines.append(('warning', text))

    def error(self, text: str) -> None:
        self._lines.append(('error', text))

    def debug(self, text: str) -> None:
        self._lines.append(('debug', text))


def _outputs(lines: list, published: list, input_thread: list,
             deferred: DeferredWork) -> NodeOutputs:
    """Return the node's NodeOutputs on stand-in publishers (input_thread[0]: its input thread)."""
    publishers = SimpleNamespace(
        events=SimpleNamespace(publish=lambda msg: published.append(('event', msg))),
        messages=SimpleNamespace(event=lambda ev: ev))
    return NodeOutputs(
        publishers=lambda: publishers,
        publish_diagnostics=lambda statuses: published.append(('diagnostics', statuses)),
        deferred=deferred,
        on_input_thread=lambda: bool(input_thread) and threading.current_thread()
        is input_thread[0],
        logger=_Logger(lines))


def test_the_input_thread_publishes_the_event_and_defers_its_line_to_the_executor():
    lines, published, input_thread = [], [], []
    deferred = DeferredWork()
    out = _outputs(lines, published, input_thread, deferred)

    def isolation() -> None:  # what FdiSession._emit_event does on the input thread
        out.event('gyro_3 isolated')
        out.log('warning', 'sprt: gyro_3')

    t = threading.Thread(target=isolation)
    input_thread.append(t)
    t.start()
    t.join()
    assert published == [('event', 'gyro_3 isolated')]  # out on the input thread
    assert lines == [] and len(deferred) == 1  # the line waits for the executor
    # on the executor (this thread) a new line goes out at once, after the older deferred one
    out.log('info', 'reset: all 6 gyros re-admitted')
    assert lines == [('warning', 'sprt: gyro_3'), ('info', 'reset: all 6 gyros re-admitted')]
    assert len(deferred) == 0
