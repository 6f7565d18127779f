"""FdiPipeline: samples in, epochs out. The one path shared by the node and the replay.

SampleSetAssembler (stamps -> sample-sets, rejects counted) feeding a Monitor; a time
jump seen by the assembler is forwarded to :meth:`Monitor.notify_time_jump` before the
first set after it, so a looping bag causes no timeout isolation.

Dropped sets are counted, never silent (issue 11): ``incomplete_sets`` = sets emitted
without the sample of an active sensor (lost in transport, late, or not come when
sync_wait ran out; an invalid sample is counted as rejected instead), ``missing_sets`` =
sets of which no sample came at all, from the gaps of more than 1.5 periods between
consecutive set stamps (not across a time jump).
"""
from __future__ import annotations

import math

import numpy as np

from ..config import FdiConfig
from .assembly import SampleSet, SampleSetAssembler
from .monitor import EpochResult, Monitor


class FdiPipeline:
    """Assembler + Monitor configured from an :class:`FdiConfig`."""

    def __init__(self, config: FdiConfig, **monitor_overrides) -> None:
        self.config = config
        self.assembler = SampleSetAssembler(
            config.m, config.sample_rate, tolerance=config.sync_tolerance, wait=config.sync_wait,
            time_jump_threshold=config.time_jump_threshold, saturation_limit=config.saturation_limit,
        )
        self.monitor = Monitor(config.geometry(), config.monitor_config(**monitor_overrides))
        self.incomplete_sets = 0
        self.missing_sets = 0
        self._prev_stamp = math.nan
        self._rate = config.sample_rate

    def _run(self, sets: list[SampleSet]) -> list[EpochResult]:
        mon = self.monitor
        out = []
        for s in sets:
            if s.time_jump:
                mon.notify_time_jump()
                self._prev_stamp = math.nan
            gap = (s.stamp - self._prev_stamp) * self._rate  # in periods; NaN at the start
            if gap > 1.5:
                self.missing_sets += int(round(gap)) - 1
            self._prev_stamp = s.stamp
            rates = s.rates
            total = rates.sum()
            if total != total and (np.isnan(rates) & ~s.invalid & mon.active).any():  # a NaN first: cheap
                self.incomplete_sets += 1
            out.append(mon.update(s.stamp, rates, s.invalid))
        return out

    def push(self, sensor: int, stamp: float, value: float) -> list[EpochResult]:
        """One sample of sensor ``sensor`` (index in config order); the epochs it completed."""
        sets = self.assembler.push(sensor, stamp, value)
        return self._run(sets) if sets else []

    def flush(self) -> list[EpochResult]:
        """Process every pending set (end of a bag, shutdown)."""
        return self._run(self.assembler.flush())

    def reset(self) -> None:
        """Re-admit all sensors and calibrate again (the node's ~/reset)."""
        self.monitor.reset()

    # counters
    @property
    def received(self) -> np.ndarray:
        return self.assembler.received

    @property
    def rejected(self) -> np.ndarray:
        return self.assembler.rejected

    @property
    def rejected_by_reason(self) -> dict[str, np.ndarray]:
        return self.assembler.rejected_by_reason

    @property
    def time_jumps(self) -> int:
        return self.assembler.time_jumps

    @property
    def epochs(self) -> int:
        return self.monitor.epochs
