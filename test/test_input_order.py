"""
The input thread's drain-and-order step (ros/input_order.ArrivalOrder, fast_io.take_pass).

Fake take functions over in-memory queues (the exact pass InputLoop._run makes on its
subscriptions), no DDS: deterministic. Stamps are 50 Hz sets (T = 20 ms), each set published
(and received) at its stamp, topic after topic 1 us apart; the assembler's sync window at that
rate is W = 3 T = 60 ms (core/assembly.py), the lead that the clock rule holds.
"""
from __future__ import annotations

from collections import deque

import pytest
from redundant_imu_fdi.ros.fast_io import take_pass
from redundant_imu_fdi.ros.input_order import ArrivalOrder

T = 0.02
W = 3 * T
T0 = 1_700_000_000.0


def _arrival(k, j):
    """received_timestamp of set k on topic j, ns."""
    return round(k * T * 1e9) + 1000 * j


def _queues(sets_per_topic, offset=None):
    """One FIFO of ((topic, set k, header stamp), arrival ns) per topic; offset: stamp shifts."""
    offset = offset or {}
    return [deque(((j, k, T0 + k * T + offset.get(j, 0.0)), _arrival(k, j)) for k in ks)
            for j, ks in enumerate(sets_per_topic)]


def _takes(queues, arrival=True):
    """take_pass's takes over the queues: (message, message info)."""
    def take_of(q):
        def take(mtype, raw):
            if not q:
                return None
            msg, rx = q.popleft()
            return msg, {'received_timestamp': rx if arrival else 0}
        return take
    return [(take_of(q), None, True) for q in queues]


def _drain(queues, rounds=16, arrival=True):
    """Everything queued, through take_pass until it says no more (as after one wait)."""
    order, takes, out = ArrivalOrder(len(queues)), _takes(queues, arrival), []
    for _ in range(10_000):
        ready, more = take_pass(takes, order, rounds)
        out += [msg for _, msg in ready]
        if not more:
            return out
    raise AssertionError('take_pass never ran out')


def _round_robin(queues):
    """Dispatch as the old InputLoop did: one message per topic per round, at once."""
    out = []
    while any(queues):
        out += [q.popleft()[0] for q in queues if q]
    return out


def _max_lead(dispatched, n):
    """Largest lead of a dispatched stamp over the others' latest stamps (their median), s."""
    latest = [None] * n
    lead = 0.0
    for j, _, t in dispatched:
        others = sorted(s for i, s in enumerate(latest) if i != j and s is not None)
        if others:
            lead = max(lead, t - others[len(others) // 2])
        latest[j] = t
    return lead


def _per_topic(dispatched, n):
    return [[k for j, k, _ in dispatched if j == i] for i in range(n)]


@pytest.mark.parametrize('rounds', [16, 200])
def test_backlogs_of_different_depths_come_out_in_stamp_order(rounds):
    # a backlog of 80 sets; gyro_4 (index 3) was silent for sets 0-9: its queue is shorter
    sets = [range(80)] * 3 + [range(10, 80)] + [range(80)] * 2
    old = _round_robin(_queues(sets))
    # the defect: round robin serves gyro_4's fresh samples beside the others' old ones
    assert _max_lead(old, 6) == pytest.approx(10 * T) and 10 * T > W
    new = _drain(_queues(sets), rounds=rounds)
    assert len(new) == 5 * 80 + 70  # nothing lost
    stamps = [t for _, _, t in new]
    assert stamps == sorted(stamps)  # stamp order across the topics
    # one period at most (the others have not sent that set yet): far inside W
    assert _max_lead(new, 6) <= T + 1e-6
    assert _per_topic(new, 6) == [list(ks) for ks in sets]  # each topic in its own order
    assert [j for j, k, _ in new if k == 20] == [0, 1, 2, 3, 4, 5]  # as they arrived


def test_a_topic_that_gave_the_bound_holds_newer_items_back_to_the_next_pass():
    # topic 0: 40 queued (0-39), topic 1: 8 queued (32-39); bound 16 per pass
    queues = _queues([range(40), range(32, 40)])
    order, takes = ArrivalOrder(2), _takes(queues)
    ready, more = take_pass(takes, order, 16)
    # topic 0 gave 0-15 and may hold 16-39: topic 1's 32-39 wait
    assert [(j, m[1]) for j, m in ready] == [(0, k) for k in range(16)] and more
    ready, more = take_pass(takes, order, 16)
    assert [m[1] for _, m in ready] == list(range(16, 32)) and more
    ready, more = take_pass(takes, order, 16)
    assert [(m[0], m[1]) for _, m in ready] == [(j, k) for k in range(32, 40) for j in (0, 1)]
    assert not more


def test_header_stamps_do_not_move_a_gyro_with_a_bad_clock():
    # gyro_2 (index 1) stamps 0.12 s ahead, gyro_3 5 s behind; a backlog of 40 sets with
    # gyro_4 silent for 0-9: handed on as they arrived, the order the node has when not behind
    # (and the offline pipeline's, from the log times); header stamps are the assembler's job
    sets = [range(40)] * 3 + [range(10, 40)] + [range(40)] * 2
    out = _drain(_queues(sets, offset={1: 0.12, 2: -5.0}), rounds=8)
    assert [(j, k) for j, k, _ in out] == sorted(
        ((j, k) for j, ks in enumerate(sets) for k in ks), key=lambda jk: _arrival(jk[1], jk[0]))


def test_arrival_times_that_go_back_keep_the_topic_order():
    # topic 1's arrival times step back (the system clock set back) after its set 5
    order = ArrivalOrder(2)
    takes = _takes(_queues([range(12), range(12)]))
    q1 = deque((m, rx - (10**9 if m[1] > 5 else 0)) for m, rx in _queues([[], range(12)])[1])

    def take1(mtype, raw):
        if not q1:
            return None
        m, rx = q1.popleft()
        return m, {'received_timestamp': rx}
    takes[1] = (take1, None, True)
    out = []
    for _ in range(100):
        ready, more = take_pass(takes, order, 3)
        out += [m for _, m in ready]
        if not more:
            break
    assert _per_topic(out, 2) == [list(range(12))] * 2  # nothing lost, each in its own order
    assert out.index((1, 6, T0 + 6 * T)) > out.index((0, 11, T0 + 11 * T))  # past the barrier


def test_messages_without_an_arrival_time_are_never_held_and_keep_round_robin_order():
    # an rmw that gives no received_timestamp (0): take order, as before the fix
    sets = [range(30), range(10, 30), range(30)]
    out = _drain(_queues(sets), rounds=4, arrival=False)
    assert out == _round_robin(_queues(sets))
    # mixed: an unstamped item goes out in the pass that took it, ahead of held stamped ones
    order = ArrivalOrder(2)
    order.begin()
    assert order.add(0, 10**18, 'stamped')
    assert order.add(1, None, 'no info') and order.add(1, 0, 'zero')
    ready, more = order.release()  # topic 0 still open: its item may wait, the others not
    assert ready == [(1, 'no info'), (1, 'zero')] and more
    order.begin()
    order.empty(0)
    order.empty(1)
    assert order.release() == ([(0, 'stamped')], False)
