"""
The assembler's common sample as a numba kernel (core/assembly.py SampleSetAssembler.push).

Covered: rules 1 and 3-5 (zero stamp, duplicate, out of order, late, non-finite,
saturated), rule 2 when the sample agrees with the consensus (the cached window and the
O(voters) judgement), rule 6's count while no sensor is found over-rate, and the set
emission of ``_emit`` (complete sets, or incomplete once ``wait`` ran out). The kernel
stops *before* a sample that would be held (clock), jump, or turn a sensor over-rate,
or when a FIFO is full; the caller hands the state to the core's assembler for it. It
runs only from a clean state: nothing held, no offending voter, no over-rate sensor.
"""
from __future__ import annotations

import math

from numba import njit
import numpy as np

CAP = 64  # samples per sensor FIFO
# float state slots
FS_NEWEST, FS_LAST_REF, FS_OLDEST, FS_LO, FS_HI, FS_SIZE = range(6)
# int state slots
IS_PENDING, IS_NONEMPTY, IS_EMITTED, IS_JUMP_FLAG, IS_SIZE = range(5)
# float constants
FC_TOL, FC_WAIT, FC_WINDOW, FC_BEHIND, FC_TJT, FC_HALF, FC_RATE, FC_SIZE = range(8)
# core.assembly.REASONS order
R_ZERO, R_NONFINITE, R_SATURATED, R_DUPLICATE, R_OOO, R_LATE = range(6)
RATE_WINDOW = 16
RATE_OVER = 1.5


@njit(cache=True)
def _voter_last(last, members, nmem, voters, m, out):
    if voters == m:
        for h in range(m):
            out[h] = last[h]
        return
    for h in range(voters):
        t = -np.inf
        for r in range(nmem[h]):
            v = last[members[h, r]]
            if v > t:
                t = v
        out[h] = t


@njit(cache=True)
def assemble(sensor, stamp, value, fc, sat, group, members, nmem, fs, ist, last, rate_n, rate_t0,
             q_stamp, q_value, q_bad, q_head, q_len, received, rejected, by_reason,
             o_stamp, o_rates, o_invalid, o_off, o_has_off, o_jump, o_n):
    """
    Push samples i = 0.. until one is not covered; returns i (n when all were).

    Sets are appended to the o_* buffers (o_n[0] of them so far). ``sat`` (m,): each channel's
    saturation limit (inf = off; gyros and accelerometers have their own).
    """
    n = sensor.shape[0]
    m = last.shape[0]
    voters = nmem.shape[0]
    tol, wait = fc[FC_TOL], fc[FC_WAIT]
    nominal = RATE_WINDOW / fc[FC_RATE]
    vlast = np.empty(voters)
    live = np.empty(voters)
    for i in range(n):
        s = sensor[i]
        t = stamp[i]
        v = value[i]
        # ---- rule 2 (judged first; committed with the sample)
        lo, hi = fs[FS_LO], fs[FS_HI]
        if t == 0.0 or math.isinf(t) or math.isnan(t):
            received[s] += 1
            rejected[s] += 1
            by_reason[R_ZERO, s] += 1
            continue
        if t < lo or t > hi:
            _voter_last(last, members, nmem, voters, m, vlast)
            agrees, lo, hi = _consensus(t, group[s], vlast, live, fc, lo, hi)
            if not agrees:
                return i  # held (clock) or a time jump: the core's
        # ---- rules 3, 4
        lst = last[s]
        if t <= lst:
            fs[FS_LO], fs[FS_HI] = lo, hi
            received[s] += 1
            rejected[s] += 1
            by_reason[R_DUPLICATE if t == lst else R_OOO, s] += 1
            continue
        if t <= fs[FS_LAST_REF] + tol:
            fs[FS_LO], fs[FS_HI] = lo, hi
            received[s] += 1
            rejected[s] += 1
            by_reason[R_LATE, s] += 1
            continue
        # ---- rule 6 (count; turning over-rate is the core's)
        rn = rate_n[s] + 1
        if rn > RATE_WINDOW:
            if (t - rate_t0[s]) * RATE_OVER < nominal:
                return i
        if q_len[s] == q_stamp.shape[1]:
            return i  # FIFO full
        # ---- committed from here
        fs[FS_LO], fs[FS_HI] = lo, hi
        received[s] += 1
        last[s] = t
        if rn > RATE_WINDOW:
            rate_t0[s] = t
            rate_n[s] = 1
        else:
            rate_n[s] = rn
        v, bad = _judge_value(v, sat[s], s, rejected, by_reason)
        _enqueue(s, t, v, bad, fs, ist, q_stamp, q_value, q_bad, q_head, q_len)
        if ist[IS_NONEMPTY] < m and fs[FS_NEWEST] - fs[FS_OLDEST] <= wait:
            continue
        _emit(fc, fs, ist, q_stamp, q_value, q_bad, q_head, q_len, o_stamp, o_rates, o_invalid,
              o_off, o_has_off, o_jump, o_n, m, tol, wait)
    return n


# assemble's steps are plain numba calls: inlined in numba's IR (inline='always') the kernel
# cost 1.36x as much per sample (both in one process, runs interleaved)
@njit(cache=True)
def _consensus(t, g, vlast, live, fc, lo, hi):
    """
    Rule 2 on a stamp outside the cached window: (agrees, the new window's lo, hi).

    Of the voters live (within ``window`` of the newest), at least half of the others within
    [t - window, t + behind] and t not over tjt behind its own voter's last (else held); no
    other live voter: only the latter (else a time jump). The new window: live median +- half.
    """
    window, behind, tjt, half = fc[FC_WINDOW], fc[FC_BEHIND], fc[FC_TJT], fc[FC_HALF]
    voters = vlast.shape[0]
    top = -np.inf
    for h in range(voters):
        if vlast[h] > top:
            top = vlast[h]
    live_from = top - window if top > -np.inf else np.inf
    nlive = 0
    nothers = 0
    agree = 0
    for h in range(voters):
        if vlast[h] >= live_from:
            live[nlive] = vlast[h]
            nlive += 1
            if h != g:
                nothers += 1
                d = t - vlast[h]
                if -behind <= d <= window:
                    agree += 1
    back = t < vlast[g] - tjt
    if nothers == 0:
        if back:
            return False, lo, hi  # a time jump
    elif not (2 * agree >= nothers and not back):
        return False, lo, hi  # held (clock)
    if nlive:
        srt = np.sort(live[:nlive])
        c = srt[nlive // 2]
        lo, hi = c - half, c + half
    return True, lo, hi


@njit(cache=True)
def _judge_value(v, limit, s, rejected, by_reason):
    """Rule 5: a non-finite or saturated (|v| >= limit) value is counted and queued as NaN."""
    bad = math.isinf(v) or math.isnan(v) or abs(v) >= limit
    if bad:
        rejected[s] += 1
        by_reason[R_SATURATED if not (math.isinf(v) or math.isnan(v)) else R_NONFINITE, s] += 1
        v = np.nan
    return v, bad


@njit(cache=True)
def _enqueue(s, t, v, bad, fs, ist, q_stamp, q_value, q_bad, q_head, q_len):
    """Append (t, v, bad) to sensor s's FIFO ring; keep the newest and the oldest head stamp."""
    cap = q_stamp.shape[1]
    j = (q_head[s] + q_len[s]) % cap
    q_stamp[s, j] = t
    q_value[s, j] = v
    q_bad[s, j] = bad
    q_len[s] += 1
    ist[IS_PENDING] += 1
    if t > fs[FS_NEWEST]:
        fs[FS_NEWEST] = t
    if q_len[s] == 1:
        ist[IS_NONEMPTY] += 1
        if t < fs[FS_OLDEST]:
            fs[FS_OLDEST] = t


@njit(cache=True)
def _emit(fc, fs, ist, q_stamp, q_value, q_bad, q_head, q_len, o_stamp, o_rates, o_invalid, o_off,
          o_has_off, o_jump, o_n, m, tol, wait):
    """Emit as core.assembly's SampleSetAssembler._emit does (force=False, nothing offending)."""
    cap = q_stamp.shape[1]
    while ist[IS_PENDING]:
        ref = np.inf
        for s in range(m):
            if q_len[s] and q_stamp[s, q_head[s]] < ref:
                ref = q_stamp[s, q_head[s]]
        lim = ref + tol
        nmem = 0
        for s in range(m):
            if q_len[s] and q_stamp[s, q_head[s]] <= lim:
                nmem += 1
        if nmem < m and fs[FS_NEWEST] - ref <= wait:
            break
        k = o_n[0]
        total = 0.0
        same = True
        for s in range(m):
            o_rates[k, s] = np.nan
            o_invalid[k, s] = False
            o_off[k, s] = np.nan
            if q_len[s] and q_stamp[s, q_head[s]] <= lim:
                h = q_head[s]
                st = q_stamp[s, h]
                total += st
                o_rates[k, s] = q_value[s, h]
                o_invalid[k, s] = q_bad[s, h]
                o_off[k, s] = st
                if st != ref:
                    same = False
                q_head[s] = (h + 1) % cap
                q_len[s] -= 1
        ist[IS_PENDING] -= nmem
        fs[FS_LAST_REF] = ref
        ist[IS_EMITTED] += 1
        mean = total / nmem
        o_stamp[k] = mean
        o_has_off[k] = not same
        for s in range(m):
            if same:
                o_off[k, s] = 0.0
            else:
                x = o_off[k, s] - mean
                o_off[k, s] = 0.0 if x != x else x
        o_jump[k] = ist[IS_JUMP_FLAG] != 0
        ist[IS_JUMP_FLAG] = 0
        o_n[0] = k + 1
    nonempty = 0
    oldest = np.inf
    for s in range(m):
        if q_len[s]:
            nonempty += 1
            if q_stamp[s, q_head[s]] < oldest:
                oldest = q_stamp[s, q_head[s]]
    ist[IS_NONEMPTY] = nonempty
    fs[FS_OLDEST] = oldest


def warm() -> None:
    """Load the kernel with the types of the real calls (monitor_kernel.warm)."""
    i8, f8 = np.int64, np.float64
    m = 1
    fc = np.zeros(FC_SIZE)
    fc[FC_RATE] = 1.0
    assemble(
        np.zeros(0, i8),
        np.zeros(0),
        np.zeros(0),
        fc,
        np.full(m, np.inf),
        np.zeros(m, i8),
        np.zeros((m, 1), i8),
        np.ones(m, i8),
        np.zeros(FS_SIZE),
        np.zeros(IS_SIZE, i8),
        np.zeros(m),
        np.zeros(m, i8),
        np.zeros(m),
        np.zeros((m, CAP)),
        np.zeros((m, CAP)),
        np.zeros((m, CAP), np.bool_),
        np.zeros(m, i8),
        np.zeros(m, i8),
        np.zeros(m, i8),
        np.zeros(m, i8),
        np.zeros((6, m), i8),
        np.zeros(0, f8),
        np.zeros((0, m)),
        np.zeros((0, m), np.bool_),
        np.zeros((0, m)),
        np.zeros(0, np.bool_),
        np.zeros(0, np.bool_),
        np.zeros(1, i8),
    )
