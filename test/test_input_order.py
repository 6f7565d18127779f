"""
The input thread's drain-and-order step (ros/input_order.StampOrder, fast_io.take_pass).

Fake take functions over in-memory queues (the exact pass InputLoop._run makes on its
subscriptions), no DDS: deterministic. Stamps are 50 Hz sets (T = 20 ms); the assembler's sync
window at that rate is W = 3 T = 60 ms (core/assembly.py), the lead that the clock rule holds.
"""
from __future__ import annotations

from collections import deque

from geometry_msgs.msg import Vector3Stamped
import pytest
from rclpy.serialization import serialize_message
from redundant_imu_fdi.ros.fast_io import raw_stamp, stamp_reader, take_pass
from redundant_imu_fdi.ros.input_order import StampOrder
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64

T = 0.02
W = 3 * T
T0 = 1_700_000_000.0


def _queues(sets_per_topic):
    """One FIFO of (topic, set k, stamp) per topic."""
    return [deque((j, k, T0 + k * T) for k in ks) for j, ks in enumerate(sets_per_topic)]


def _takes(queues, stamped=True):
    """take_pass's takes over the queues; the 'message' is (topic, k, stamp)."""
    def take_of(q):
        return lambda mtype, raw: (q.popleft(),) if q else None
    return [(take_of(q), None, True, (lambda m: m[2]) if stamped else None) for q in queues]


def _drain(queues, rounds=16, stamped=True):
    """Everything queued, through take_pass until it says no more (as after one wait)."""
    order, takes, out = StampOrder(len(queues)), _takes(queues, stamped), []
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
        out += [q.popleft() for q in queues if q]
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
    # equal stamps keep take order: gyro_4's set 20 was taken 10 rounds before the others'
    assert [j for j, k, _ in new if k == 20] == [3, 0, 1, 2, 4, 5]


def test_a_topic_that_gave_the_bound_holds_newer_items_back_to_the_next_pass():
    # topic 0: 40 queued (0-39), topic 1: 8 queued (32-39); bound 16 per pass
    queues = _queues([range(40), range(32, 40)])
    order, takes = StampOrder(2), _takes(queues)
    ready, more = take_pass(takes, order, 16)
    # topic 0 gave 0-15 and may hold 16-39: topic 1's 32-39 wait
    assert [(j, m[1]) for j, m in ready] == [(0, k) for k in range(16)] and more
    ready, more = take_pass(takes, order, 16)
    assert [m[1] for _, m in ready] == list(range(16, 32)) and more
    ready, more = take_pass(takes, order, 16)
    # equal stamps in take order: topic 1's were taken a pass earlier
    assert [(m[0], m[1]) for _, m in ready] == [(j, k) for k in range(32, 40) for j in (1, 0)]
    assert not more


def test_a_whole_set_jump_back_in_the_backlog_stays_one_jump():
    # a looped bag: every topic sends sets 290-299, then 0-19 (stamps back 6 s); topic 2
    # is behind in the loop (its queue holds less of the old part)
    looped = list(range(290, 300)) + list(range(20))
    sets = [looped, looped, looped[5:]]
    out = _drain(_queues(sets), rounds=4)
    ks = [k for _, k, _ in out]
    first_new = ks.index(0)
    assert all(k >= 290 for k in ks[:first_new]) and all(k < 20 for k in ks[first_new:])
    old_part = [t for _, k, t in out[:first_new]]
    new_part = [t for _, k, t in out[first_new:]]
    assert old_part == sorted(old_part) and new_part == sorted(new_part)
    assert _per_topic(out, 3) == sets


def test_a_topic_whose_stamps_go_back_keeps_its_own_order():
    # topic 1 sends set 5 after set 6 (out of order): handed on as sent, the assembler counts
    # it; nothing is lost and the other topics stay in stamp order
    sets = [range(12), [0, 1, 2, 3, 4, 6, 5, 7, 8, 9, 10, 11], range(12)]
    out = _drain(_queues(sets), rounds=3)
    assert _per_topic(out, 3) == [list(s) for s in sets]
    others = [t for j, _, t in out if j != 1]
    assert others == sorted(others)


def test_unstamped_messages_are_never_held_and_keep_round_robin_order():
    # Float64 (stamped on arrival): no header to sort by, so take order, as before the fix
    sets = [range(30), range(10, 30), range(30)]
    out = _drain(_queues(sets), rounds=4, stamped=False)
    assert out == _round_robin(_queues(sets))
    # mixed: an unstamped item goes out in the pass that took it, ahead of held stamped ones
    order = StampOrder(2)
    order.begin()
    assert order.add(0, T0 + 1.0, 'stamped')
    assert order.add(1, None, 'float64') and order.add(1, 0.0, 'unset header')
    ready, more = order.release()  # topic 0 still open: its item may wait, the others not
    assert ready == [(1, 'float64'), (1, 'unset header')] and more
    order.begin()
    order.empty(0)
    order.empty(1)
    assert order.release() == ([(0, 'stamped')], False)


def test_raw_stamp_reads_the_header_of_imu_and_vector3stamped_cdr():
    imu, vec = Imu(), Vector3Stamped()
    for msg in (imu, vec):
        msg.header.stamp.sec, msg.header.stamp.nanosec = 1_700_000_123, 456_000_000
        msg.header.frame_id = 'gyro_1'
        data = serialize_message(msg)
        reader = stamp_reader(type(msg), raw=True)
        assert reader is raw_stamp
        assert reader(data) == 1_700_000_123 + 0.456
        assert stamp_reader(type(msg), raw=False)(msg) == 1_700_000_123 + 0.456
    assert stamp_reader(Float64, raw=True) is None  # no header: stamped on arrival
    assert raw_stamp(b'\x00\x07' + bytes(20)) is None  # not CDR
    assert raw_stamp(b'\x00\x01\x00\x00\x01') is None  # too short
