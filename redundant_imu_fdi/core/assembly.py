"""Per-sensor samples -> sample-sets by stamp (the node's and the replay's input stage).

Each sensor publishes on its own topic, so the Monitor's epoch (one rate per sensor at
one instant) has to be assembled from stamps. Rules, in the order they are applied to a
pushed sample (T = 1 / sample_rate, tol = tolerance * T):

1. stamp 0 or non-finite -> rejected, "zero_stamp" (an unset header stamp).
2. stamp more than ``time_jump_threshold`` behind the newest stamp seen -> time jump
   (a looping bag, a reset sim clock): the pending sets are emitted as they are, all
   stamp references are forgotten, ``time_jumps`` counts it, and the first set built
   after it has ``time_jump=True``. The sample is then processed normally.
3. stamp equal to that sensor's previous stamp -> "duplicate"; smaller -> "out_of_order".
4. stamp <= (reference of the last emitted set) + tol -> "late": it belongs to a set
   already emitted (or an older one).
5. value non-finite -> "non_finite"; |value| >= saturation_limit (if > 0) ->
   "saturated". Both are counted as rejected *and* take their place in the set of that
   stamp with ``invalid`` set and the rate NaN, so the Monitor can count consecutive
   invalid samples; the value itself never goes anywhere.

Grouping: each sensor has a FIFO of pending samples. The reference of the next set is
the oldest pending stamp; the set takes, per sensor, the oldest pending sample if its
stamp is within tol of the reference. It is emitted as soon as every sensor has
contributed, or when the newest stamp seen is more than ``wait`` s newer than the
reference (the absent sensors are NaN). With tolerance 0.5 the window edge lies half a
period from the reference, midway between "same epoch" and "next epoch", so stamps
jittered by up to half a period peak-to-peak are grouped correctly.

Decision: the set's stamp is the mean of its members' stamps (the best estimate of the
sampling instant under symmetric jitter); the reference (oldest member) is kept for
rule 4. Set stamps are strictly increasing between time jumps.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

REASONS = ("zero_stamp", "non_finite", "saturated", "duplicate", "out_of_order", "late")


@dataclass(frozen=True, eq=False)
class SampleSet:
    """One epoch: ``rates`` (m,) NaN where missing or invalid; ``invalid`` (m,) marks a
    sample that came but was non-finite or saturated."""

    stamp: float
    rates: np.ndarray
    invalid: np.ndarray
    time_jump: bool = False

    @property
    def present(self) -> np.ndarray:
        """Sensors with a valid rate in this set."""
        return ~np.isnan(self.rates)


class SampleSetAssembler:
    """Group per-sensor samples into :class:`SampleSet` s (rules in the module docstring)."""

    def __init__(
        self,
        m: int,
        sample_rate: float,
        tolerance: float = 0.5,
        wait: float = 0.1,
        time_jump_threshold: float = 1.0,
        saturation_limit: float = 0.0,
    ) -> None:
        if m < 1:
            raise ValueError(f"m: must be >= 1, got {m}")
        if not (math.isfinite(sample_rate) and sample_rate > 0):
            raise ValueError(f"sample_rate: must be finite and > 0, got {sample_rate}")
        if not 0.0 < tolerance < 1.0:
            raise ValueError(f"tolerance: must be in (0, 1) (fraction of the period), got {tolerance}")
        if not (math.isfinite(wait) and wait >= 0):
            raise ValueError(f"wait: must be finite and >= 0, got {wait}")
        if not (math.isfinite(time_jump_threshold) and time_jump_threshold > 0):
            raise ValueError(f"time_jump_threshold: must be finite and > 0, got {time_jump_threshold}")
        if not (math.isfinite(saturation_limit) and saturation_limit >= 0):
            raise ValueError(f"saturation_limit: must be finite and >= 0, got {saturation_limit}")
        self.m = int(m)
        self.sample_rate = float(sample_rate)
        self.tol = float(tolerance) / float(sample_rate)
        self.wait = float(wait)
        self.time_jump_threshold = float(time_jump_threshold)
        self.saturation_limit = float(saturation_limit) if saturation_limit > 0 else math.inf
        self.received = np.zeros(self.m, dtype=np.int64)
        self.rejected = np.zeros(self.m, dtype=np.int64)
        self.rejected_by_reason = {r: np.zeros(self.m, dtype=np.int64) for r in REASONS}
        self.time_jumps = 0
        self.emitted = 0
        self._restart()

    def _restart(self) -> None:
        self._fifo: list[deque] = [deque() for _ in range(self.m)]
        self._last = [-math.inf] * self.m  # last accepted stamp per sensor
        self._newest = -math.inf
        self._last_ref = -math.inf  # reference of the last emitted set
        self._pending = 0
        self._jump_flag = False
        self._nonempty = 0  # sensors with a pending sample
        self._oldest = math.inf  # oldest pending stamp (the next set's reference)

    def _reject(self, sensor: int, reason: str) -> None:
        self.rejected[sensor] += 1
        self.rejected_by_reason[reason][sensor] += 1

    def push(self, sensor: int, stamp: float, value: float) -> list[SampleSet]:
        """Add one sample; returns the sets it completed (in stamp order, often none)."""
        self.received[sensor] += 1
        stamp = float(stamp)
        if stamp == 0.0 or not math.isfinite(stamp):
            self._reject(sensor, "zero_stamp")
            return []
        out: list[SampleSet] = []
        if stamp < self._newest - self.time_jump_threshold:
            out = self.flush()
            self._restart()
            self.time_jumps += 1
            self._jump_flag = True
        last = self._last[sensor]
        if stamp <= last:
            self._reject(sensor, "duplicate" if stamp == last else "out_of_order")
            return out
        if stamp <= self._last_ref + self.tol:
            self._reject(sensor, "late")
            return out
        self._last[sensor] = stamp
        try:
            value = float(value)
        except (TypeError, ValueError):
            value = math.nan
        invalid = not math.isfinite(value) or abs(value) >= self.saturation_limit
        if invalid:
            self._reject(sensor, "non_finite" if not math.isfinite(value) else "saturated")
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
        if self._nonempty < self.m and self._newest - self._oldest <= self.wait:
            return out
        self._emit(out, force=False)
        return out

    def flush(self) -> list[SampleSet]:
        """Emit every pending set, complete or not (end of a bag, shutdown)."""
        out: list[SampleSet] = []
        self._emit(out, force=True)
        return out

    @property
    def pending(self) -> int:
        """Samples waiting for their set."""
        return self._pending

    def _emit(self, out: list[SampleSet], force: bool) -> None:
        fifo, m, nan = self._fifo, self.m, math.nan
        try:
            while self._pending:
                ref = min(q[0][0] for q in fifo if q)
                lim = ref + self.tol
                members = [i for i in range(m) if fifo[i] and fifo[i][0][0] <= lim]
                if len(members) < m and not force and self._newest - ref <= self.wait:
                    return
                rates = [nan] * m
                invalid = [False] * m
                total = 0.0
                for i in members:
                    s, v, bad = fifo[i].popleft()
                    total += s
                    rates[i] = v
                    invalid[i] = bad
                self._pending -= len(members)
                self._last_ref = ref
                self.emitted += 1
                out.append(SampleSet(total / len(members), np.array(rates), np.array(invalid), self._jump_flag))
                self._jump_flag = False
        finally:
            heads = [q[0][0] for q in fifo if q]
            self._nonempty = len(heads)
            self._oldest = min(heads, default=math.inf)
