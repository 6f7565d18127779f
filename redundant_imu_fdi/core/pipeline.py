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
"""
from __future__ import annotations

import dataclasses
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
            groups=stamp_groups(config),
            clock_isolation_time=0.5 * config.sensor_timeout,
        )
        self.monitor = Monitor(config.geometry(), config.monitor_config(**monitor_overrides))
        self._clock_alarms = self.assembler.clock_alarms  # the assembler appends, _run takes
        self.incomplete_sets = 0
        self.missing_sets = 0
        self._prev_stamp = math.nan
        self._rate = config.sample_rate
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


def stamp_groups(config: FdiConfig) -> list[tuple]:
    """One key per sensor, equal for sensors whose stamps come from one clock: the
    channels of one stamped topic. Float64 sensors are stamped on arrival, one by one."""
    return [(t, k) if k != "float64" else ("float64", i)
            for i, (t, k) in enumerate(zip(config.sensor_topics, config.sensor_types))]
