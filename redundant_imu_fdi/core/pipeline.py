"""
FdiPipeline: samples in, epochs out. The one path shared by the node and the replay.

SampleSetAssembler (stamps -> sample-sets, rejects counted) feeding a Monitor; a time
jump seen by the assembler is forwarded to :meth:`Monitor.notify_time_jump` before the
first set after it, so a looping bag causes no timeout isolation.

Clock faults: sensors sharing a topic share a clock (one voter of the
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

Dropped sets are counted, never silent: ``incomplete_sets`` = sets emitted
without the sample of an active sensor (lost in transport, late, or not come when
sync_wait ran out; an invalid sample is counted as rejected instead), ``missing_sets`` =
sets of which no sample came at all, from the gaps of more than 1.5 periods between
consecutive set stamps (not across a time jump).

Accelerometers (none configured = exactly the gyros-only path): channels
0..m-1 are the gyros, m..m+n-1 the accelerometers, in one assembler (a topic's gyro and
accelerometer channels share a clock: one voter; each channel its own saturation limit).
Per set the gyros go first; their fused rate w (and covariance, and motion_std) gives the
lever-arm compensation of the accelerometers (core/lever_arm.py), whose compensated
specific forces go through a second Monitor, the same algorithm, with the compensation's
variance as each channel's extra variance. Its result is ``EpochResult.accel`` of the
gyros' result. No fused rate (fewer than 3 gyros valid, e.g. saturated in a fast turn),
or no w_dot yet (first epoch, after a gap): that accelerometer epoch is held
(``testable`` False: its statistics held, its samples still count as received).
Devices, under isolation_scope device: a device all of whose channels one Monitor has
isolated is isolated in the other too, with the event's reason, stamp and onset, its
events on that Monitor's result of the same epoch (gyros first, then accelerometers;
an accelerometer isolation reaches the gyros in the same epoch's result). Clock
isolations (the assembler) cover every channel of the voter, in both. The accelerometers'
low-frequency test (``block_time`` > 0 in their Monitor) after the gyros' calibration at
rest runs on that calibration's block noise while the body's rotation stays within what the
calibration saw (core/lever_arm.py LeverEnvelope: a calm hover), then from the first window
beyond it holds no evidence and measures its block noise in that motion (core/block_test.py).

The data checked against the parameters (core/data_check.py): each channel's first stamps
give its rate (:attr:`rate_findings`); a rate off by 2x or more sets :attr:`refused` (the
reason) and from then on no set reaches a Monitor: no epoch, no decision, until the pipeline
is made again with a fitting sample_rate. The Monitors' calibrations check the mounting
(``Monitor.mounting_findings``); :attr:`data_findings` lists both.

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
from .data_check import Finding, rate_findings, RateMeter
from .designer import ThresholdDesigner
from .events import IsolationEvent
from .geometry import Geometry
from .lever_arm import LeverArm, LeverEnvelope
from .monitor import EpochResult, Mode, Monitor, MonitorConfig


@dataclass(frozen=True)
class PipelineConfig:
    """
    What FdiPipeline needs: the Monitor's config and geometry, and the assembler's.

    m and the sample rate are the Monitor's (names, sample_rate); ``stamp_groups`` gives
    one key per channel (gyros, then accelerometers), equal for channels whose stamps
    come from one clock (None: each its own); ``clock_isolation_time`` is how long a
    sensor's stamps may stay off the others' before it is isolated (reason clock).
    Accelerometers (None = gyros only): their Monitor's config and geometry,
    their positions (n x 3, m, body frame) and saturation limit.
    """

    geometry: Geometry
    monitor: MonitorConfig
    sync_tolerance: float  # fraction of the period
    sync_wait: float  # s
    time_jump_threshold: float  # s
    saturation_limit: float  # rad/s, 0 = off
    clock_isolation_time: float  # s
    stamp_groups: tuple[Hashable, ...] | None = None
    accel_geometry: Geometry | None = None
    accel_monitor: MonitorConfig | None = None
    accel_positions: tuple[tuple[float, float, float], ...] = ()  # m, body frame
    accel_saturation_limit: float = 0.0  # m/s^2, 0 = off

    @property
    def n_accel(self) -> int:
        return 0 if self.accel_monitor is None else len(self.accel_monitor.names)

    def accel_positions_array(self) -> np.ndarray:
        """(n, 3) m, body frame."""
        return np.asarray(self.accel_positions, float).reshape(self.n_accel, 3)


class PipelineConfigSource(Protocol):
    """Anything that gives a PipelineConfig (the node's FdiConfig does)."""

    def pipeline_config(self) -> PipelineConfig: ...


class FdiPipeline:
    """Assembler + Monitor configured from a :class:`PipelineConfig`."""

    def __init__(
        self,
        config: PipelineConfig | PipelineConfigSource,
        accel_overrides: dict | None = None,
        designer: ThresholdDesigner | None = None,
        **monitor_overrides,
    ) -> None:
        """
        Build the assembler and the Monitors.

        ``designer``: where both Monitors' B come from (None: computed when needed, offline;
        the node passes one working in the background, core/designer.py).
        """
        if not isinstance(config, PipelineConfig):
            config = config.pipeline_config()
        if monitor_overrides:
            config = dataclasses.replace(config, monitor=dataclasses.replace(config.monitor,
                                                                             **monitor_overrides))
        if accel_overrides and config.accel_monitor is not None:
            config = dataclasses.replace(
                config, accel_monitor=dataclasses.replace(config.accel_monitor, **accel_overrides)
            )
        self.config = config
        mon = config.monitor
        m, n = len(mon.names), config.n_accel
        self.assembler = SampleSetAssembler(
            m + n, mon.sample_rate, tolerance=config.sync_tolerance,
            wait=config.sync_wait, time_jump_threshold=config.time_jump_threshold,
            saturation_limit=(config.saturation_limit if not n else
                              [config.saturation_limit] * m + [config.accel_saturation_limit] * n),
            groups=config.stamp_groups,
            clock_isolation_time=config.clock_isolation_time,
        )
        self.designer = designer
        self.monitor = Monitor(config.geometry, mon, designer)
        #: the accelerometers' Monitor (None without accelerometers)
        self.accel_monitor: Monitor | None = None
        self._m, self._n = m, n
        if n:
            self.accel_monitor = Monitor(config.accel_geometry, config.accel_monitor, designer)
            self.lever_arm = LeverArm(
                self.accel_monitor.geometry0.axes, config.accel_positions_array(), mon.sample_rate
            )
            self._model_cov: dict[int, np.ndarray] = {}
            self._gyro_s = 0.0
            self._calibrated = [False, False]
            n_block = self.accel_monitor.block_length
            #: the rotation's lever-arm regressor against its calibration's (the accelerometers'
            #: block test after the gyros' calibration at rest; None without that test)
            self._envelope = (LeverEnvelope(n_block, 1.0 / mon.sample_rate,
                                            2.5 / mon.sample_rate) if n_block
                              else None)
            self._watching = False  # the block test runs on calibration's noise, watched
        self._clock_alarms = self.assembler.clock_alarms  # the assembler appends, _run takes
        self.incomplete_sets = 0
        self.missing_sets = 0
        self._prev_stamp = math.nan
        self._rate = mon.sample_rate
        self.rate_meter = RateMeter(m + n)
        #: the measured rates' findings (set once the meter is full, or at flush)
        self.rate_findings: list[Finding] = []
        self.measured_rates = np.full(m + n, np.nan)
        self._rates_checked = False
        #: why the pipeline refuses to monitor ('' while it monitors)
        self.refused = ''
        #: called with new findings (a list of data_check.Finding) when the rates are judged
        #: and at each end of calibration that found something (the node logs them)
        self.on_findings = None
        #: called with the stamp of the epoch that ended a calibration, before the next
        #: epoch: Monitor.calibration_state() is then that calibration's (the stored one)
        self.on_calibrated = None

    def observe_stamps(self, channels: np.ndarray, stamps: np.ndarray) -> None:
        """Stamps of samples pushed some other way (the compiled replay's blocks) for the rates."""
        if not self._rates_checked:
            self.rate_meter.add_block(channels, stamps)
            if self.rate_meter.full:
                self.check_rates()

    def check_rates(self) -> None:
        """Judge the rates measured so far (once; at the latest at flush)."""
        if self._rates_checked:
            return
        self._rates_checked = True
        self.measured_rates = self.rate_meter.rates()
        names = self.monitor.names + (self.accel_monitor.names if self._n else ())
        self.rate_findings, self.refused = rate_findings(names, self._rate, self.measured_rates)
        if self.rate_findings and self.on_findings is not None:
            self.on_findings(list(self.rate_findings))

    @property
    def data_findings(self) -> list[Finding]:
        """Return the rates' findings, then the gyros' and the accelerometers' mounting ones."""
        out = list(self.rate_findings) + list(self.monitor.mounting_findings)
        if self._n:
            out += list(self.accel_monitor.mounting_findings)
        return out

    def _run(self, sets: list[SampleSet]) -> list[EpochResult]:
        if self.refused:
            return []
        out = self._run_with_accel(sets) if self._n else self._run_gyros(sets)
        for r in out:
            if r.calibrated or (r.accel is not None and r.accel.calibrated):
                self.check_rates()  # a channel that never came does not hold the check back
                found = list(self.monitor.mounting_findings) if r.calibrated else []
                if r.accel is not None and r.accel.calibrated:
                    found += list(self.accel_monitor.mounting_findings)
                if found and self.on_findings is not None:
                    self.on_findings(found)
        return out

    def _run_gyros(self, sets: list[SampleSet]) -> list[EpochResult]:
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
            # a NaN first: cheap
            if total != total and (np.isnan(rates) & ~s.invalid & mon.active).any():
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
                if i >= self._m:
                    continue
                ev = self.monitor.isolate(i, 'clock', stamp, onset=min(onset, stamp))
                if ev is not None:
                    events.append(ev)
        if not self._n:
            self._clock_alarms.clear()
        return tuple(events)

    # ------------------------------------------------------------- accelerometers
    def _run_with_accel(self, sets: list[SampleSet]) -> list[EpochResult]:
        """_run with accelerometers (module docstring)."""
        mon, acc, m = self.monitor, self.accel_monitor, self._m
        out = []
        for s in sets:
            if s.time_jump:
                mon.notify_time_jump()
                acc.notify_time_jump()
                self.lever_arm.reset()
                if self._envelope is not None:
                    self._envelope.reset()
                self._prev_stamp = math.nan
            gap = (s.stamp - self._prev_stamp) * self._rate  # in periods; NaN at the start
            if gap > 1.5:
                self.missing_sets += int(round(gap)) - 1
            self._prev_stamp = s.stamp
            rates, invalid, off = s.rates, s.invalid, s.offsets
            if (np.isnan(rates) & ~invalid & np.concatenate([mon.active, acc.active])).any():
                self.incomplete_sets += 1
            g_pre: list[IsolationEvent] = []
            a_pre: list[IsolationEvent] = []
            if self._clock_alarms:
                g_pre = list(self._isolate_clock(s.stamp))
                for sensors, _, onset in self._clock_alarms:
                    a_pre += acc.isolate_group(
                        [i - m for i in sensors if i >= m],
                        'clock',
                        s.stamp,
                        onset=min(onset, s.stamp),
                    )
                self._clock_alarms.clear()
            rg = mon.update(s.stamp, rates[:m], invalid[:m], None if off is None else off[:m])
            a_pre += self._couple(g_pre + list(rg.events), mon, acc)
            if self._envelope is not None:
                self._accel_envelope(s.stamp, rg.fused_rate)
            ra = self._accel_epoch(s, rg)
            self._accel_block_motion(rg, ra)
            if a_pre:
                ra = dataclasses.replace(ra, events=tuple(a_pre) + ra.events, active=acc.active)
            g_post = self._couple(a_pre + list(ra.events), acc, mon)
            rg = dataclasses.replace(rg, events=tuple(g_pre) + rg.events + tuple(g_post),
                                     active=mon.active if g_post else rg.active, accel=ra)
            out.append(rg)
            if rg.calibrated or ra.calibrated:
                self._calibrated[0] |= rg.calibrated
                self._calibrated[1] |= ra.calibrated
                if all(self._calibrated) and self.on_calibrated is not None:
                    self.on_calibrated(rg.stamp)
        return out

    def _accel_epoch(self, s: SampleSet, rg: EpochResult) -> EpochResult:
        """Return the accelerometers of set ``s``, compensated with the gyros' result ``rg``."""
        acc, m = self.accel_monitor, self._m
        f, inv = s.rates[m:], s.invalid[m:]
        off = None if s.offsets is None else s.offsets[m:]
        if rg.processed:
            self._gyro_s = rg.motion_std
        w = rg.fused_rate
        step = None
        if np.isfinite(w).all():
            step = self.lever_arm.step(s.stamp, w, rg.fused_covariance, self._model_covariance())
        else:
            self.lever_arm.reset()
        if step is None:
            return acc.update(s.stamp, f, inv, off, testable=False)
        c, var = step
        return acc.update(s.stamp, f - c, inv, off, variance=var)

    def _accel_envelope(self, stamp: float, w: np.ndarray) -> None:
        """
        Before the accelerometers' epoch: keep calibration's lever-arm regressor, or watch it.

        While the block test runs on the block noise of a calibration at rest (the gyros'
        rule), the first window of a block's length whose rotation is beyond calibration's
        (LeverEnvelope.exceeded) holds the test and starts its re-measure window there, before
        a block that ends in it is stepped (:meth:`_accel_block_motion`).
        """
        acc, env = self.accel_monitor, self._envelope
        if acc.mode is Mode.CALIBRATING:
            env.calibration_epoch(stamp, w)
        elif self._watching and env.exceeded(stamp, w):
            self._watching = False
            acc.hold_block_for_motion()
            acc.start_block_window()

    def _accel_block_motion(self, rg: EpochResult, ra: EpochResult) -> None:
        """
        After the gyros' calibration at rest, watch the accelerometers' block test's rotation.

        Its block noise is measured in calibration; the lever arms left unconfigured put
        w_dot x r + w x (w x r) into the block means once the body turns, which a calibration
        without rotation never saw. At rest is the gyros' rule (Monitor.calibrated_at_rest: the
        body's rate within REST_SIGMA of its fused noise), not the accelerometers' own: their
        noise estimate in flight is the vibration's (1.5-4 m/s^2 per sample), against which
        the specific force of a flight stays "at rest", and their specific force may vary in a
        calibration without rotation. The test then runs on calibration's block noise while
        the rotation's lever-arm regressor stays within what calibration saw (a calm hover:
        core/lever_arm.py LeverEnvelope), and from the first window beyond it holds no
        evidence and measures its noise again there (Monitor.hold_block_for_motion,
        start_block_window, core/block_test.py BlockMeanTest.remeasure). A calibration too
        short for the envelope holds the test until the body's rate moves off calibration's.
        """
        acc, mon = self.accel_monitor, self.monitor
        if ra.calibrated:
            self._watching = False
            if mon.calibrated_at_rest and acc.block_statistic is not None:  # the test runs
                if self._envelope is not None and self._envelope.close_calibration():
                    self._watching = True
                else:
                    acc.hold_block_for_motion()
            elif self._envelope is not None:  # nothing to watch: drop calibration's rows
                self._envelope.forget()
        elif acc.block_waiting and mon.moving(rg.fused_rate):
            acc.start_block_window()

    def _model_covariance(self) -> np.ndarray | None:
        """s_g^2 (H^T H)^-1: the gyros' model error (motion_std per gyro) in their fused rate."""
        g = self.monitor.geometry
        if g is None or self._gyro_s <= 0:
            return None
        key = id(g)
        hth = self._model_cov.get(key)
        if hth is None:
            if len(self._model_cov) > 64:
                self._model_cov.clear()
            hth = self._model_cov[key] = g.pinv @ g.pinv.T
        return self._gyro_s**2 * hth

    def _couple(self, events, src: Monitor, dst: Monitor) -> list[IsolationEvent]:
        """
        Device scope.

        Each device of ``events`` left with no active channel in ``src`` is isolated in ``dst`` too
        (same reason, stamp and onset).
        """
        if self.config.monitor.isolation_scope != 'device' or not events:
            return []
        out: list[IsolationEvent] = []
        done: set[int] = set()
        active = src.active
        for ev in events:
            if ev.sensor_index < 0 or ev.kind != src.config.kind:
                continue
            d = int(src.devices[ev.sensor_index])
            if d in done or active[src.devices == d].any():
                continue
            done.add(d)
            out += dst.isolate_group(
                np.flatnonzero(dst.devices == d), ev.reason, ev.stamp, ev.onset_stamp
            )
        return out

    def push(self, sensor: int, stamp: float, value: float) -> list[EpochResult]:
        """One sample of sensor ``sensor`` (index in config order); the epochs it completed."""
        if not self._rates_checked:
            meter = self.rate_meter
            meter.add(sensor, stamp)
            if meter.full:
                self.check_rates()
        sets = self.assembler.push(sensor, stamp, value)
        return self._run(sets) if sets else []

    def flush(self) -> list[EpochResult]:
        """Process every pending set (end of a bag, shutdown)."""
        self.check_rates()
        return self._run(self.assembler.flush())

    def reset(self) -> None:
        """
        Re-admit all sensors and calibrate again (the node's ~/reset).

        A sensor whose clock is still off is isolated again after the clock isolation time.
        """
        self.monitor.reset()
        if self._n:
            self.accel_monitor.reset()
            self.lever_arm.reset()
            self._calibrated = [False, False]
            self._forget_envelope()
        self._clock_alarms.clear()
        self.assembler.rearm()

    def recalibrate(self) -> None:
        """Calibrate again with the sensors active now, gyros and accelerometers (~/calibrate)."""
        self.monitor.recalibrate()
        if self._n:
            self.accel_monitor.recalibrate()
            self._calibrated = [False, False]
            self._forget_envelope()

    def _forget_envelope(self) -> None:
        """Start a new calibration's lever-arm envelope; nothing is watched until it ends."""
        self._watching = False
        if self._envelope is not None:
            self._envelope.forget()

    # ------------------------------------------------------- stored calibration
    @property
    def names(self) -> tuple[str, ...]:
        """
        Return the gyros' names.

        With :attr:`geometry0`, what calibration_file checks the stored calibration against (the
        accelerometers' part carries its own digest).
        """
        return self.monitor.names

    @property
    def geometry0(self):
        return self.monitor.geometry0

    def calibration_state(self) -> dict | None:
        """
        Return the gyros' state as Monitor.calibration_state gives it.

        With accelerometers, theirs (with their positions) under ``accel``, and None until both
        have calibrated.
        """
        state = self.monitor.calibration_state()
        if state is None or not self._n:
            return state
        a = self.accel_monitor.calibration_state()
        if a is None:
            return None
        a['positions'] = self.config.accel_positions_array().tolist()
        return {**state, 'accel': a}

    def load_calibration(self, state: dict) -> None:
        """
        Both Monitors from :meth:`calibration_state`'s form.

        A gyros-only file (no ``accel``) loads into a gyros-only pipeline. Raises ValueError naming
        the mismatch.
        """
        accel = state.get('accel')
        if (accel is None) != (not self._n):
            raise ValueError('calibration does not match: ' + (
                'it holds no accelerometers, accel_names are configured' if accel is None
                else 'it holds accelerometers, none are configured'))
        if accel is not None:
            pos = np.asarray(accel.get('positions', []), float)
            if pos.shape != (self._n, 3) or not np.allclose(
                pos, self.config.accel_positions_array(), atol=1e-6
            ):
                raise ValueError("calibration does not match the accelerometers' positions")
            self.accel_monitor.load_calibration(
                {k: v for k, v in accel.items() if k != 'positions'}
            )
            self._calibrated = [True, True]
            self.lever_arm.reset()
            self._forget_envelope()
        self.monitor.load_calibration({k: v for k, v in state.items() if k != 'accel'})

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
