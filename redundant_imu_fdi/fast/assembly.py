"""
BatchAssembler.

Blocks of samples through the assembler kernel (fast/assembly_kernel.py), with the core's
SampleSetAssembler taking every sample the kernel does not cover.

The kernel's arrays hold the state while it runs; they are written into the core's
assembler before it takes a sample and read back when the core's state is clean again
(nothing held, no offending voter, no over-rate sensor) and a short stretch of samples
(RESUME) has passed without a sample of its own, so a clock fault is not bounced between
the two paths sample by sample.
"""
from __future__ import annotations

from collections import deque

import numpy as np

from redundant_imu_fdi.core.assembly import REASONS, SampleSet, SampleSetAssembler

from . import assembly_kernel as ak

RESUME = 256  # samples the core keeps after it took one


class SetBlock:
    """Sets the kernel emitted, as arrays (rows 0..n-1)."""

    __slots__ = ('n', 'stamp', 'rates', 'invalid', 'offsets', 'has_off', 'jump')

    def __init__(self, n, stamp, rates, invalid, offsets, has_off, jump) -> None:
        self.n, self.stamp, self.rates, self.invalid = n, stamp, rates, invalid
        self.offsets, self.has_off, self.jump = offsets, has_off, jump

    def sample_set(self, k: int) -> SampleSet:
        """Row k as the core's SampleSet."""
        return SampleSet(
            float(self.stamp[k]),
            self.rates[k].copy(),
            self.invalid[k].copy(),
            bool(self.jump[k]),
            self.offsets[k].copy() if self.has_off[k] else None,
        )


class BatchAssembler:
    """
    Wraps the core's ``assembler``.

    :meth:`push_block` returns the sets in order, as SetBlock (kernel) and lists of SampleSet
    (core) segments.
    """

    def __init__(self, assembler: SampleSetAssembler) -> None:
        a = self.core = assembler
        m = a.m
        self.m = m
        self.fc = np.zeros(ak.FC_SIZE)
        self.fc[ak.FC_TOL], self.fc[ak.FC_WAIT], self.fc[ak.FC_WINDOW] = a.tol, a.wait, a.window
        self.fc[ak.FC_BEHIND], self.fc[ak.FC_TJT], self.fc[ak.FC_HALF] = (
            a._behind,
            a.time_jump_threshold,
            a._half,
        )
        # one limit per channel, as the core keeps them (gyros and accelerometers differ)
        self.sat = np.asarray(a.saturation_limit, float).ravel().copy()
        self.fc[ak.FC_RATE] = a.sample_rate
        self.group = np.asarray(a._group, dtype=np.int64)
        nv = a._voters
        self.nmem = np.array([len(x) for x in a._members], dtype=np.int64)
        self.members = np.zeros((nv, max(1, int(self.nmem.max(initial=1)))), dtype=np.int64)
        for g, mem in enumerate(a._members):
            self.members[g, :len(mem)] = mem
        self.fs = np.zeros(ak.FS_SIZE)
        self.ist = np.zeros(ak.IS_SIZE, dtype=np.int64)
        self.last = np.zeros(m)
        self.rate_n = np.zeros(m, dtype=np.int64)
        self.rate_t0 = np.zeros(m)
        self.q_stamp = np.zeros((m, ak.CAP))
        self.q_value = np.zeros((m, ak.CAP))
        self.q_bad = np.zeros((m, ak.CAP), dtype=bool)
        self.q_head = np.zeros(m, dtype=np.int64)
        self.q_len = np.zeros(m, dtype=np.int64)
        self.by_reason = np.zeros((6, m), dtype=np.int64)
        self._in_kernel = False
        self._core_left = 0  # samples the core still takes before the kernel may resume
        #: samples taken by the kernel / by the core (tests, bench)
        self.kernel_samples = 0
        self.core_samples = 0

    # ------------------------------------------------------------ state hand-over
    def _clean(self) -> bool:
        a = self.core
        return (
            not a._nheld
            and not a._noff
            and not a._nfast
            and all(len(q) <= ak.CAP for q in a._fifo)
        )

    def _from_core(self) -> None:
        a, m = self.core, self.m
        self.fs[ak.FS_NEWEST], self.fs[ak.FS_LAST_REF], self.fs[ak.FS_OLDEST] = (
            a._newest,
            a._last_ref,
            a._oldest,
        )
        self.fs[ak.FS_LO], self.fs[ak.FS_HI] = a._lo, a._hi
        self.ist[ak.IS_PENDING], self.ist[ak.IS_NONEMPTY] = a._pending, a._nonempty
        self.ist[ak.IS_EMITTED], self.ist[ak.IS_JUMP_FLAG] = a.emitted, int(a._jump_flag)
        self.last[:] = a._last
        self.rate_n[:] = a._rate_n
        self.rate_t0[:] = a._rate_t0
        self.q_head[:] = 0
        for s in range(m):
            q = a._fifo[s]
            self.q_len[s] = len(q)
            for j, (t, v, bad) in enumerate(q):
                self.q_stamp[s, j], self.q_value[s, j], self.q_bad[s, j] = t, v, bad
        self.by_reason[:] = 0
        self._in_kernel = True

    def _to_core(self) -> None:
        if not self._in_kernel:
            return
        self._in_kernel = False
        a, m = self.core, self.m
        a._newest, a._last_ref, a._oldest = (
            float(x) for x in self.fs[[ak.FS_NEWEST, ak.FS_LAST_REF, ak.FS_OLDEST]]
        )
        a._lo, a._hi = float(self.fs[ak.FS_LO]), float(self.fs[ak.FS_HI])
        a._pending, a._nonempty = int(self.ist[ak.IS_PENDING]), int(self.ist[ak.IS_NONEMPTY])
        a.emitted, a._jump_flag = int(self.ist[ak.IS_EMITTED]), bool(self.ist[ak.IS_JUMP_FLAG])
        a._last = [float(x) for x in self.last]
        a._rate_n = [int(x) for x in self.rate_n]
        a._rate_t0 = [float(x) for x in self.rate_t0]
        for s in range(m):
            h, n, cap = int(self.q_head[s]), int(self.q_len[s]), ak.CAP
            a._fifo[s] = deque(
                (
                    float(self.q_stamp[s, (h + j) % cap]),
                    float(self.q_value[s, (h + j) % cap]),
                    bool(self.q_bad[s, (h + j) % cap]),
                )
                for j in range(n)
            )
        for r, name in enumerate(REASONS[:6]):
            a.rejected_by_reason[name] += self.by_reason[r]
        self.by_reason[:] = 0

    # ------------------------------------------------------------------ pushing
    def push_block(self, sensor: np.ndarray, stamp: np.ndarray, value: np.ndarray) -> list:
        """
        Sample (n,) in bag order -> the sets they completed, in order.

        A list of SetBlock and list[SampleSet] segments.
        """
        n = sensor.shape[0]
        segments: list = []
        i = 0
        while i < n:
            if not self._in_kernel and self._core_left <= 0 and self._clean():
                self._from_core()
            if self._in_kernel:
                j, block = self._kernel_block(sensor[i:], stamp[i:], value[i:])
                if block is not None:
                    segments.append(block)
                self.kernel_samples += j
                i += j
                if i < n:  # the core takes this sample and RESUME more
                    self._to_core()
                    self._core_left = RESUME
                continue
            stop, out = self._core_span(sensor, stamp, value, i, n)
            i = stop
            if out:
                segments.append(out)
        return segments

    def _kernel_block(self, sensor: np.ndarray, stamp: np.ndarray, value: np.ndarray) -> tuple:
        """
        Run the assembler kernel on the samples given; return (samples taken, SetBlock or None).

        It stops at a sample it does not cover (that one and RESUME more go to the core).
        """
        n = sensor.shape[0]
        a = self.core
        cap = n + self.m * ak.CAP + 1
        o_stamp, o_rates = np.empty(cap), np.empty((cap, self.m))
        o_invalid, o_off = np.empty((cap, self.m), dtype=bool), np.empty((cap, self.m))
        o_has, o_jump, o_n = (
            np.empty(cap, dtype=bool),
            np.empty(cap, dtype=bool),
            np.zeros(1, np.int64),
        )
        j = ak.assemble(
            sensor,
            stamp,
            value,
            self.fc,
            self.sat,
            self.group,
            self.members,
            self.nmem,
            self.fs,
            self.ist,
            self.last,
            self.rate_n,
            self.rate_t0,
            self.q_stamp,
            self.q_value,
            self.q_bad,
            self.q_head,
            self.q_len,
            a.received,
            a.rejected,
            self.by_reason,
            o_stamp,
            o_rates,
            o_invalid,
            o_off,
            o_has,
            o_jump,
            o_n,
        )
        k = int(o_n[0])
        if not k:
            return j, None
        return j, SetBlock(k, o_stamp[:k], o_rates[:k], o_invalid[:k], o_off[:k], o_has[:k],
                           o_jump[:k])

    def _core_span(self, sensor: np.ndarray, stamp: np.ndarray, value: np.ndarray, i: int,
                   n: int) -> tuple[int, list[SampleSet]]:
        """Push samples from ``i`` through the core assembler: (next sample, sets completed)."""
        a = self.core
        stop = min(n, i + max(1, self._core_left)) if self._core_left > 0 else i + 1
        out: list[SampleSet] = []
        push = a.push
        for k in range(i, stop):
            out += push(int(sensor[k]), float(stamp[k]), float(value[k]))
        self.core_samples += stop - i
        self._core_left -= stop - i
        return stop, out

    def flush(self) -> list[SampleSet]:
        """Return the core's flush: every pending set out, held samples dropped."""
        self._to_core()
        return self.core.flush()
