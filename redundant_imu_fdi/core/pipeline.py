"""FdiPipeline: samples in, epochs out. The one path shared by the node and the replay.

SampleSetAssembler (stamps -> sample-sets, rejects counted) feeding a Monitor; a time
jump seen by the assembler is forwarded to :meth:`Monitor.notify_time_jump` before the
first set after it, so a looping bag causes no timeout isolation.

Clock faults (issue 11): sensors sharing a topic share a clock (one voter of the
assembler's consensus); a sensor whose stamps stay off the others' for sensor_timeout / 2
of consensus time is isolated with reason "clock" (:meth:`Monitor.isolate`) before the
next set goes to the Monitor, event stamp = that set's stamp (the time base of every
other event), onset = the consensus stamp when the offence began. Decisions: the
Monitor's timeout counts sensor_timeout from the sensor's last valid sample, so the
clock isolation comes first and the event names the cause, not its symptom (the sensor
looked silent). Half of it: until then every epoch lacks an active sensor and the
Monitor holds the detector (a fault on another gyro waits that long), against the
margin a late-delivered topic needs: offence time is consensus time, and a topic whose
samples arrive late for a while (a loaded machine, one DDS queue behind: seen here at
~50 ms) is judged behind the others for that long; the sync window (0.1 s) was too
tight for that. The event rides on that set's EpochResult, before the set's own events.

Dropped sets are counted, never silent (issue 11): ``incomplete_sets`` = sets emitted
without the sample of an active sensor (lost in transport, late, or not come when
sync_wait ran out; an invalid sample is counted as rejected instead), ``missing_sets`` =
sets of which no sample came at all, from the gaps of more than 1.5 periods between
consecutive set stamps (not across a time jump).

Configured by a :class:`PipelineConfig` (core configs only: core/ imports nothing
outside core/), or by anything with a ``pipeline_config()`` method giving one, such as
the node's FdiConfig, so ``FdiPipeline(FdiConfig...)`` reads as before.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import math
from typing import Hashable, Protocol

import numpy as np

from .assembly import SampleSet, SampleSetAssembler
from .geometry import Geometry
from .monitor import EpochResult, Monitor, MonitorConfig


@dataclass(frozen=True)
class PipelineConfig:
    """
    What FdiPipeline needs: the Monitor's config and geometry, and the assembler's.

    m and the sample rate are the Monitor's (names, sample_rate); ``stamp_groups`` gives
    one key per sensor, equal for sensors whose stamps come from one clock (None: each
    its own); ``clock_isolation_time`` is how long a sensor's stamps may stay off the
    others' before it is isolated (reason clock).
    """

    geometry: Geometry
    monitor: MonitorConfig
    sync_tolerance: float  # fraction of the period
    sync_wait: float  # s
    time_jump_threshold: float  # s
    saturation_limit: float  # rad/s, 0 = off
    clock_isolation_time: float  # s
    stamp_groups: tuple[Hashable, ...] | None = None


class PipelineConfigSource(Protocol):
    """Anything that gives a PipelineConfig (the node's FdiConfig does)."""

    def pipeline_config(self) -> PipelineConfig: ...


class FdiPipeline:
    """Assembler + Monitor configured from a :class:`PipelineConfig`."""

    def __init__(self, config: PipelineConfig | PipelineConfigSource, **monitor_overrides) -> None:
        if not isinstance(config, PipelineConfig):
            config = config.pipeline_config()
        if monitor_overrides:
            config = dataclasses.replace(config, monitor=dataclasses.replace(config.monitor,
                                                                             **monitor_overrides))
        self.config = config
        mon = config.monitor
        self.assembler = SampleSetAssembler(
            len(mon.names), mon.sample_rate, tolerance=config.sync_tolerance,
            wait=config.sync_wait, time_jump_threshold=config.time_jump_threshold,
            saturation_limit=config.saturation_limit,
            groups=config.stamp_groups,
            clock_isolation_time=config.clock_isolation_time,
        )
        self.monitor = Monitor(config.geometry, mon)
        self._clock_alarms = self.assembler.clock_alarms  # the assembler appends, _run takes
        self.incomplete_sets = 0
        self.missing_sets = 0
        self._prev_stamp = math.nan
        self._rate = mon.sample_rate
        #: called with the stamp of the epoch that ended a calibration, before the next
        #: epoch: Monitor.calibration_state() is then that calibration's (the stored one)
        self.on_calibrated = None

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
            if self._clock_alarms:
                events = self._isolate_clock(s.stamp)
                r = mon.update(s.stamp, rates, s.invalid, s.offsets)
                out.append(dataclasses.replace(r, events=events + r.events) if events else r)
                continue
            out.append(r := mon.update(s.stamp, rates, s.invalid, s.offsets))
            if r.calibrated and self.on_calibrated is not None:
                self.on_calibrated(r.stamp)
        return out

    def _isolate_clock(self, stamp: float) -> tuple:
        events = []
        for sensors, _, onset in self._clock_alarms:
            for i in sensors:
                ev = self.monitor.isolate(i, "clock", stamp, onset=min(onset, stamp))
                if ev is not None:
                    events.append(ev)
        self._clock_alarms.clear()
        return tuple(events)

    def push(self, sensor: int, stamp: float, value: float) -> list[EpochResult]:
        """One sample of sensor ``sensor`` (index in config order); the epochs it completed."""
        sets = self.assembler.push(sensor, stamp, value)
        return self._run(sets) if sets else []

    def flush(self) -> list[EpochResult]:
        """Process every pending set (end of a bag, shutdown)."""
        return self._run(self.assembler.flush())

    def reset(self) -> None:
        """Re-admit all sensors and calibrate again (the node's ~/reset); a sensor whose
        clock is still off is isolated again after the clock isolation time."""
        self.monitor.reset()
        self._clock_alarms.clear()
        self.assembler.rearm()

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

