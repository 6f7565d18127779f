"""FdiPipeline: samples in, epochs out. The one path shared by the node and the replay.

SampleSetAssembler (stamps -> sample-sets, rejects counted) feeding a Monitor; a time
jump seen by the assembler is forwarded to :meth:`Monitor.notify_time_jump` before the
first set after it, so a looping bag causes no timeout isolation.
"""
from __future__ import annotations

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

    def _run(self, sets: list[SampleSet]) -> list[EpochResult]:
        mon = self.monitor
        out = []
        for s in sets:
            if s.time_jump:
                mon.notify_time_jump()
            out.append(mon.update(s.stamp, s.rates, s.invalid))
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
