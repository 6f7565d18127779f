"""
Per-sensor samples -> sample-sets by stamp (the node's and the replay's input stage).

Each sensor publishes on its own topic, so the Monitor's epoch (one rate per sensor at
one instant) has to be assembled from stamps. Rules, in the order they are applied to a
pushed sample (T = 1 / sample_rate, tol = tolerance * T, W = the sync window,
max(wait, 3 T)):

1. stamp 0 or non-finite -> rejected, "zero_stamp" (an unset header stamp).
2. Clock: the stamp is judged against the *others*, never the others against
   it. Sensors that share a topic share one stamp and count as one voter (``groups``).
   A voter is live while its last accepted stamp is within W of the newest accepted
   stamp of any voter. The sample agrees with the consensus if its stamp is at most W
   ahead of and at most W - T / 2 behind the last accepted stamps of at least half of
   the other live voters (and not more than ``time_jump_threshold`` behind its own
   voter's last one). Why less behind: those last stamps lag the epoch being pushed by
   up to a period (the sensors after this one have not pushed it yet), and a sample
   W - T / 2 behind them is about W behind the newest stamp: late for the assembly
   anyway. Healthy jitter (T / 4) plus that lag stays below W - T / 2 >= 2.5 T.
   - It agrees: go on with rule 3.
   - It does not (ahead, behind, or jumped): it is *held*, not used: held samples never
     move the newest stamp, the references or any set. The sensor's voter is
     offending from that moment (consensus time = the median of the other live voters'
     stamps): the sets no longer wait for it. Its next sample that agrees ends the
     offence and drops the held one, counted "clock" (a single stray stamp is rejected
     and forgotten); a held sample replaced by the next held one is counted "clock".
   - Offending for ``clock_isolation_time`` of consensus time (the pipeline sets
     sensor_timeout / 2, so it comes before the Monitor's timeout, which counts from the
     last valid sample, about when the offence began): an entry (sensors of the voter,
     consensus stamp, offence start) is appended to :attr:`clock_alarms`, once per
     offence; the pipeline isolates those sensors with reason "clock".
   - Majority move: when the held samples of more than half of the voters (live ones
     and those with a held sample) agree with each other within W, the whole set has
     moved (a looping bag, a reset sim clock, a restart after a gap): if the move is
     more than ``time_jump_threshold`` back from the consensus, the pending sets are
     emitted as they are, every reference is forgotten, ``time_jumps`` counts it and the
     first set built after it has ``time_jump=True``; a forward (or smaller) move is
     taken as it is. Either way the agreeing held samples are then processed (rule 3
     on) in stamp order, so the set loses no sample to the jump. Other held samples are
     dropped ("clock") at a reset.
   - No other live voter (m = 1, or the others silent): the old rule, a stamp more than
     ``time_jump_threshold`` behind the voter's own last stamp is a time jump.
   Decision (the brief left it open): with no majority (two voters, or a 3 / 3 split of
   two IMUs) the time base the set was running on wins: the sensors that leave it are
   the offending ones. A bad clock on the first sensor to speak is out-voted by the next
   sensors (a majority move, counted as a time jump when it goes back).
3. stamp equal to that sensor's previous stamp -> "duplicate"; smaller -> "out_of_order".
4. stamp <= (reference of the last emitted set) + tol -> "late": it belongs to a set
   already emitted (or an older one); "rate" if the sensor is over-rate (rule 6).
5. value non-finite -> "non_finite"; |value| >= saturation_limit (if > 0; one for all
   sensors or one per sensor: gyros and accelerometers in one set) ->
   "saturated". Both are counted as rejected *and* take their place in the set of that
   stamp with ``invalid`` set and the rate NaN, so the Monitor can count consecutive
   invalid samples; the value itself never goes anywhere.
6. Over-rate: every RATE_WINDOW (16) sample intervals a sensor's stamp span is
   compared with 16 T. Above RATE_OVER (1.5) x sample_rate the sensor is over-rate until it is
   below RATE_BACK (1.2) x again. An over-rate sensor never sets a set's reference, and of its
   samples each set takes the one closest to the reference (within tol); the others
   are rejected, "rate". Without that, a gyro at 4 x the rate made three sets of one
   sample per epoch: incomplete epochs, so calibration and detection stood still.

Grouping: each sensor has a FIFO of pending samples. The reference of the next set is
the oldest pending stamp; the set takes, per sensor, the oldest pending sample if its
stamp is within tol of the reference. It is emitted as soon as every sensor that is not
offending has contributed, or when the newest stamp seen is more than ``wait`` s newer
than the reference (the absent sensors are NaN). With tolerance 0.5 the window edge
lies half a period from the reference, midway between "same epoch" and "next epoch",
so stamps jittered by up to half a period peak-to-peak are grouped correctly.

Decision: the set's stamp is the mean of its members' stamps (the best estimate of the
sampling instant under symmetric jitter); the reference (oldest member) is kept for
rule 4. Set stamps are strictly increasing between time jumps (except while an
over-rate sensor is not yet found: its extra samples can make a set out of order).

Cost: rule 2 is one comparison per sample against a cached window (consensus median
+- W / 2, at most W / 2 old: no sample it lets through can be more than W off; narrower
if time_jump_threshold / 2 is smaller); the O(m) count over the voters runs only when a
stamp leaves that window (about once per W / 2 of stamp time, and for every sample of
an offending sensor). Measured: +0.1 to +0.3 us per sample (1000 Hz, m = 6 and 24).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math
from typing import Hashable, Sequence

import numpy as np

REASONS = (
    'zero_stamp',
    'non_finite',
    'saturated',
    'duplicate',
    'out_of_order',
    'late',
    'clock',
    'rate',
)
#: Samples per over-rate check, and the rate ratios that set / clear it (rule 6).
RATE_WINDOW = 16
RATE_OVER = 1.5
RATE_BACK = 1.2
_NAN = math.nan


@dataclass(frozen=True, eq=False)
class SampleSet:
    """
    One epoch.

    ``rates`` (m,) NaN where missing or invalid; ``invalid`` (m,) marks a sample that came but was
    non-finite or saturated.
    """

    stamp: float
    rates: np.ndarray
    invalid: np.ndarray
    time_jump: bool = False
    #: (m,) s, each member's stamp minus ``stamp`` (0 where absent); None when all members
    #: share one stamp (the common case: nothing to carry)
    offsets: np.ndarray | None = None

    @property
    def present(self) -> np.ndarray:
        """Sensors with a valid rate in this set."""
        return ~np.isnan(self.rates)


class SampleSetAssembler:
    """
    Group per-sensor samples into :class:`SampleSet` s (rules in the module docstring).

    ``groups``: one hashable per sensor, equal for sensors whose stamps come from one
    clock (channels of one topic); default: every sensor its own voter.
    """

    def __init__(
        self,
        m: int,
        sample_rate: float,
        tolerance: float = 0.5,
        wait: float = 0.1,
        time_jump_threshold: float = 1.0,
        saturation_limit: float | Sequence[float] = 0.0,
        groups: Sequence[Hashable] | None = None,
        clock_isolation_time: float = 0.25,
    ) -> None:
        if m < 1:
            raise ValueError(f'm: must be >= 1, got {m}')
        if not (math.isfinite(sample_rate) and sample_rate > 0):
            raise ValueError(f'sample_rate: must be finite and > 0, got {sample_rate}')
        if not 0.0 < tolerance < 1.0:
            raise ValueError(
                f'tolerance: must be in (0, 1) (fraction of the period), got {tolerance}'
            )
        if not (math.isfinite(wait) and wait >= 0):
            raise ValueError(f'wait: must be finite and >= 0, got {wait}')
        if not (math.isfinite(time_jump_threshold) and time_jump_threshold > 0):
            raise ValueError(
                f'time_jump_threshold: must be finite and > 0, got {time_jump_threshold}'
            )
        limits = [float(v) for v in (saturation_limit if isinstance(saturation_limit, Sequence)
                                     else [saturation_limit] * m)]
        if len(limits) != m or not all(math.isfinite(v) and v >= 0 for v in limits):
            raise ValueError(
                f'saturation_limit: must be one or {m} values, finite and >= 0, got '
                f'{saturation_limit}'
            )
        if not (math.isfinite(clock_isolation_time) and clock_isolation_time >= 0):
            raise ValueError(
                f'clock_isolation_time: must be finite and >= 0, got {clock_isolation_time}'
            )
        if groups is not None and len(groups) != m:
            raise ValueError(f'groups: {len(groups)} entries for {m} sensors')
        self.m = int(m)
        self.sample_rate = float(sample_rate)
        self.tol = float(tolerance) / float(sample_rate)
        self.wait = float(wait)
        self.window = max(self.wait, 3.0 / self.sample_rate)
        self._behind = self.window - 0.5 / self.sample_rate  # rule 2: tolerance behind the others
        self.time_jump_threshold = float(time_jump_threshold)
        # half-width of the cached window (rule 2's fast path): it must not hide a step
        # back of time_jump_threshold either
        self._half = min(0.5 * self.window, 0.5 * self.time_jump_threshold)
        #: per sensor; inf = off
        self.saturation_limit = [v if v > 0 else math.inf for v in limits]
        self.clock_isolation_time = float(clock_isolation_time)
        ids: dict = {}
        self._group = [
            ids.setdefault(g, len(ids)) for g in (groups if groups is not None else range(self.m))
        ]
        self._voters = len(ids)
        self._members = [
            [i for i in range(self.m) if self._group[i] == g] for g in range(self._voters)
        ]
        self.received = np.zeros(self.m, dtype=np.int64)
        self.rejected = np.zeros(self.m, dtype=np.int64)
        self.rejected_by_reason = {r: np.zeros(self.m, dtype=np.int64) for r in REASONS}
        self.time_jumps = 0
        self.emitted = 0
        #: (sensors, consensus stamp, offence start) per persistent clock offence; the
        #: pipeline takes (and clears) them.
        self.clock_alarms: list[tuple[tuple[int, ...], float, float]] = []
        self._fast = [False] * self.m  # over-rate (rule 6); kept across time jumps
        self._nfast = 0
        self._restart()

    def _restart(self) -> None:
        m, v = self.m, self._voters
        self._fifo: list[deque] = [deque() for _ in range(m)]
        self._last = [-math.inf] * m  # last accepted stamp per sensor
        self._newest = -math.inf
        self._last_ref = -math.inf  # reference of the last emitted set
        self._pending = 0
        self._jump_flag = False
        self._nonempty = 0  # sensors with a pending sample
        self._oldest = math.inf  # oldest pending stamp (the next set's reference)
        # rule 2 (a voter's last accepted stamp: the newest of its sensors', see _voter_last)
        self._lo, self._hi = math.inf, -math.inf  # cached agreement window: empty
        self._held: list[tuple[float, float] | None] = [None] * m
        self._nheld = 0
        self._vheld = [_NAN] * v  # stamp of the voter's latest held sample
        self._off_start = [_NAN] * v  # consensus stamp when the voter began to offend
        self._off_alarmed = [False] * v
        self._noff = 0  # sensors of offending voters
        self._off = [False] * m  # per sensor: its voter is offending
        self._expected = m  # sensors a set waits for
        # rule 6
        self._rate_n = [RATE_WINDOW] * m  # samples in the window (the first sample starts one)
        self._rate_t0 = [-math.inf] * m  # stamp of the window's first sample

    def _reject(self, sensor: int, reason: str) -> None:
        self.rejected[sensor] += 1
        self.rejected_by_reason[reason][sensor] += 1

    @property
    def newest(self) -> float:
        """Newest accepted stamp (-inf before the first): data time, no held sample in it."""
        return self._newest

    @property
    def offending(self) -> list[int]:
        """Sensors whose stamps are off the consensus now (held, not used)."""
        return [
            i
            for i in range(self.m)
            if self._off_start[self._group[i]] == self._off_start[self._group[i]]
        ]

    @property
    def over_rate(self) -> list[int]:
        """Sensors found over-rate (rule 6)."""
        return [i for i in range(self.m) if self._fast[i]]

    def push(self, sensor: int, stamp: float, value: float) -> list[SampleSet]:
        """Add one sample; returns the sets it completed (in stamp order, often none)."""
        self.received[sensor] += 1
        stamp = float(stamp)
        if stamp == 0.0 or not math.isfinite(stamp):
            self._reject(sensor, 'zero_stamp')
            return []
        out: list[SampleSet] = []
        if (stamp < self._lo or stamp > self._hi) and not self._clock(sensor, stamp, value, out):
            return out
        self._admit(sensor, stamp, value, out)
        return out

    # ------------------------------------------------------------------ rule 2
    def _clock(self, sensor: int, stamp: float, value: float, out: list[SampleSet]) -> bool:
        """Return the O(voters) judgement; True if the sample goes on (rule 3)."""
        g = self._group[sensor]
        vlast, w = self._voter_last(), self.window
        top = max(vlast)
        live_from = top - w if top > -math.inf else math.inf
        others = [t for h, t in enumerate(vlast) if h != g and t >= live_from]
        live = sorted(t for t in vlast if t >= live_from)
        if live:  # the cached window: consensus median +- W / 2
            c = live[len(live) // 2]
            self._lo, self._hi = c - self._half, c + self._half
        back = stamp < vlast[g] - self.time_jump_threshold  # behind its own last stamp
        if not others:
            if back:
                self._jump(out)
            return True
        wb = self._behind
        agree = sum(1 for t in others if -wb <= stamp - t <= w)
        if 2 * agree >= len(others) and not back:
            return True
        others.sort()
        self._suspect(sensor, g, stamp, value, others[len(others) // 2], live_from, out)
        return False

    def _suspect(self, sensor: int, g: int, stamp: float, value: float, consensus: float,
                 live_from: float, out: list[SampleSet]) -> None:
        if self._held[sensor] is not None:
            self._reject(sensor, 'clock')
        else:
            self._nheld += 1
        self._held[sensor] = (stamp, value)
        self._vheld[g] = stamp
        w = self.window
        moved = [h for h, t in enumerate(self._vheld) if abs(t - stamp) <= w]
        vlast = self._voter_last()
        voters = sum(
            1
            for h in range(self._voters)
            if vlast[h] >= live_from or self._vheld[h] == self._vheld[h]
        )
        if 2 * len(moved) > voters:
            self._majority_move(moved, stamp, consensus, out)
            return
        start = self._off_start[g]
        if start != start:  # a new offence: the sets stop waiting for this voter
            self._off_start[g] = consensus
            self._off_alarmed[g] = False
            self._noff += len(self._members[g])
            self._expected = self.m - self._noff
            for i in self._members[g]:
                self._off[i] = True
            if self._pending:
                self._emit(out, force=False)
        elif not self._off_alarmed[g] and consensus - start >= self.clock_isolation_time:
            self._off_alarmed[g] = True
            self.clock_alarms.append((tuple(self._members[g]), consensus, start))

    def _voter_last(self) -> list[float]:
        """Last accepted stamp per voter (sensors of one voter share their stamps)."""
        last = self._last
        if self._voters == self.m:
            return last
        return [max(last[i] for i in members) for members in self._members]

    def _end_offence(self, g: int) -> None:
        self._off_start[g] = _NAN
        self._off_alarmed[g] = False
        self._noff -= len(self._members[g])
        self._expected = self.m - self._noff
        for i in self._members[g]:
            self._off[i] = False

    def _majority_move(
        self, moved: list[int], stamp: float, consensus: float, out: list[SampleSet]
    ) -> None:
        """More than half of the voters left the time base together: the set moved."""
        replay = []
        for h in moved:
            self._vheld[h] = _NAN
            for i in self._members[h]:
                held = self._held[i]
                if held is not None:
                    replay.append((held[0], i, held[1]))
                    self._held[i] = None
                    self._nheld -= 1
        if stamp < consensus - self.time_jump_threshold:
            self._jump(out)
        self._lo, self._hi = math.inf, -math.inf
        replay.sort()
        for t, i, v in replay:
            self._admit(i, t, v, out)

    def _jump(self, out: list[SampleSet]) -> None:
        """Time jump of the set: pending sets out as they are, references forgotten."""
        self._emit(out, force=True)
        self._drop_held()
        self._restart()
        self.time_jumps += 1
        self._jump_flag = True

    def _drop_held(self) -> None:
        for i, held in enumerate(self._held):
            if held is not None:
                self._reject(i, 'clock')
                self._held[i] = None
        self._nheld = 0
        self._vheld = [_NAN] * self._voters

    def rearm(self) -> None:
        """
        Start the clock offences over (the Monitor's reset).

        A sensor still off is found again after clock_isolation_time.
        """
        for g in range(self._voters):
            if self._off_start[g] == self._off_start[g]:
                self._end_offence(g)

    # ------------------------------------------------------------- rules 3-6
    def _admit(self, sensor: int, stamp: float, value: float, out: list[SampleSet]) -> None:
        last = self._last[sensor]
        if stamp <= last:
            self._reject(sensor, 'duplicate' if stamp == last else 'out_of_order')
            return
        if stamp <= self._last_ref + self.tol:
            self._reject(sensor, 'rate' if self._fast[sensor] else 'late')
            return
        self._last[sensor] = stamp
        if self._nheld and self._held[sensor] is not None:
            self._held[sensor] = None
            self._nheld -= 1
            self._vheld[self._group[sensor]] = _NAN
            self._reject(sensor, 'clock')
        if self._noff and self._off[sensor]:
            self._end_offence(self._group[sensor])
        n = self._rate_n[sensor] + 1
        if n > RATE_WINDOW:
            self._rate_check(sensor, stamp)
        else:
            self._rate_n[sensor] = n
        try:
            value = float(value)
        except (TypeError, ValueError):
            value = math.nan
        invalid = not math.isfinite(value) or abs(value) >= self.saturation_limit[sensor]
        if invalid:
            self._reject(sensor, 'non_finite' if not math.isfinite(value) else 'saturated')
            value = math.nan
        q = self._fifo[sensor]
        q.append((stamp, value, invalid))
        self._pending += 1
        if stamp > self._newest:
            self._newest = stamp
        if len(q) == 1:
            self._nonempty += 1
            if stamp < self._oldest:
                self._oldest = stamp
        # a sensor without a pending sample and the wait not over: no set can be complete
        # (the first test of _emit, without the scan)
        if self._nonempty < self._expected and self._newest - self._oldest <= self.wait:
            return
        self._emit(out, force=False)

    def _rate_check(self, sensor: int, stamp: float) -> None:
        """
        Rule 6.

        The span of the last RATE_WINDOW intervals against RATE_WINDOW periods; this sample starts
        the next window.
        """
        t0 = self._rate_t0[sensor]
        self._rate_t0[sensor] = stamp
        self._rate_n[sensor] = 1
        nominal = RATE_WINDOW / self.sample_rate
        span = stamp - t0
        if not self._fast[sensor] and span * RATE_OVER < nominal:
            self._fast[sensor] = True
            self._nfast += 1
        elif self._fast[sensor] and span * RATE_BACK > nominal:
            self._fast[sensor] = False
            self._nfast -= 1

    def flush(self) -> list[SampleSet]:
        """
        Emit every pending set, complete or not (end of a bag, shutdown).

        Held samples are dropped ("clock").
        """
        out: list[SampleSet] = []
        self._emit(out, force=True)
        if self._nheld:
            self._drop_held()
        return out

    @property
    def pending(self) -> int:
        """Return the samples waiting for their set."""
        return self._pending

    def _emit(self, out: list[SampleSet], force: bool) -> None:
        if self._nfast:
            self._emit_decimating(out, force)
            return
        fifo, m, nan = self._fifo, self.m, math.nan
        try:
            while self._pending:
                ref = min(q[0][0] for q in fifo if q)
                lim = ref + self.tol
                members = [i for i in range(m) if fifo[i] and fifo[i][0][0] <= lim]
                if len(members) < m and not force and self._newest - ref <= self.wait \
                        and self._waiting(members):
                    return
                rates = [nan] * m
                invalid = [False] * m
                stamps = [nan] * m
                total = 0.0
                for i in members:
                    s, v, bad = fifo[i].popleft()
                    total += s
                    rates[i] = v
                    invalid[i] = bad
                    stamps[i] = s
                self._pending -= len(members)
                self._last_ref = ref
                self.emitted += 1
                mean = total / len(members)
                out.append(SampleSet(mean, np.array(rates), np.array(invalid), self._jump_flag,
                                     _offsets(stamps, mean, ref)))
                self._jump_flag = False
        finally:
            heads = [q[0][0] for q in fifo if q]
            self._nonempty = len(heads)
            self._oldest = min(heads, default=math.inf)

    def _waiting(self, members) -> bool:
        """Return an incomplete set still waits: a sensor that is not offending is missing."""
        if not self._noff:
            return True
        off = self._off
        return sum(1 for i in members if not off[i]) < self._expected

    def _emit_decimating(self, out: list[SampleSet], force: bool) -> None:
        """
        _emit with over-rate sensors (rule 6).

        They never set the reference; each set takes their sample closest to it, the rest is
        rejected ("rate").
        """
        fifo, m, nan, fast, tol = self._fifo, self.m, math.nan, self._fast, self.tol
        try:
            while self._pending:
                heads = [q[0][0] for i, q in enumerate(fifo) if q and not fast[i]]
                ref = min(heads) if heads else min(q[0][0] for q in fifo if q)
                lo, lim = ref - tol, ref + tol
                picks: dict[int, tuple[int, int]] = {}  # sensor -> (index taken, entries used)
                for i in range(m):
                    q = fifo[i]
                    if not q:
                        continue
                    if not fast[i]:
                        if q[0][0] <= lim:
                            picks[i] = (0, 1)
                        continue
                    while q and q[0][0] < lo:  # between sets: excess
                        q.popleft()
                        self._pending -= 1
                        self._reject(i, 'rate')
                    k, best, dist = 0, 0, math.inf
                    for j, e in enumerate(q):
                        if e[0] > lim:
                            break
                        k = j + 1
                        if abs(e[0] - ref) < dist:
                            best, dist = j, abs(e[0] - ref)
                    if k:
                        picks[i] = (best, k)
                if not picks:
                    continue  # only excess was pending
                if (
                    len(picks) < m
                    and not force
                    and self._newest - ref <= self.wait
                    and self._waiting(picks)
                ):
                    return
                rates = [nan] * m
                invalid = [False] * m
                stamps = [nan] * m
                total = 0.0
                for i, (best, k) in picks.items():
                    q = fifo[i]
                    for j in range(k):
                        s, v, bad = q.popleft()
                        if j == best:
                            total += s
                            rates[i] = v
                            invalid[i] = bad
                            stamps[i] = s
                        else:
                            self._reject(i, 'rate')
                    self._pending -= k
                self._last_ref = ref
                self.emitted += 1
                mean = total / len(picks)
                out.append(SampleSet(mean, np.array(rates), np.array(invalid), self._jump_flag,
                                     _offsets(stamps, mean, ref)))
                self._jump_flag = False
        finally:
            heads = [q[0][0] for i, q in enumerate(fifo) if q and not fast[i]]
            self._nonempty = sum(1 for q in fifo if q)
            self._oldest = (
                min(heads) if heads else min((q[0][0] for q in fifo if q), default=math.inf)
            )


def _offsets(stamps: list[float], mean: float, ref: float) -> np.ndarray | None:
    """
    Members' stamp offsets from the set stamp.

    None when they all share the oldest one (one clock: the offsets are 0 and the Monitor need not
    carry them).
    """
    if all(s == ref or s != s for s in stamps):
        return None
    off = np.array(stamps) - mean
    off[np.isnan(off)] = 0.0
    return off
