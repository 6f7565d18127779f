"""
FdiSession: one monitoring session, ROS-free, behind every face (node, replay, realdata).

It owns what a running monitor is besides its transport:

- the pipeline (core.pipeline.FdiPipeline; the gyros' Monitor compiled when ``compiled`` is on);
- the output policy (output_policy.OutputPolicy: what is published when);
- the stored calibration (calibration_file.CalibrationStore: loaded before the first sample,
  stored at each end of calibration, its noise warnings logged);
- the event log (core.event_log.EventLog: every fresh isolation written to the log's file
  before it is published, fsynced off the data path, the failures counted, the reset record,
  persisted isolations restored); a fresh isolation is published when the Monitor decides it,
  before the reconfiguration that follows (Monitor.on_isolated);
- the per-channel counters (messages, last stamps), bad messages and internal errors;
- reset and recalibrate, and the diagnostics statuses.

What it decides goes to a :class:`SessionOutputs`: the node's publishers,
the replay's MCAP writer, or a recording fake in a test.

:meth:`FdiSession.push` is the one push loop body (one sample in, its epochs through the policy
out); :meth:`FdiSession.feed` runs it over an iterable of (channel, stamp, value), channels indexed
gyros 0..m-1, then accelerometers m..m+n-1 (FdiPipeline.push's index).

Without outputs (``outputs=None``: ``replay --summary-only``, ``realdata``) no policy runs and
nothing is published: the epochs go to :attr:`FdiSession.on_results` alone, and the calibration
is still stored.
"""
from __future__ import annotations

import math
import os
import time
from typing import Any, Callable, Iterable, Protocol, Sequence

from .calibration_file import CalibrationStore, LoadResult
from .config import ConfigError
from .interface import NODE_NAME
from .output_policy import enum_text, event_channel, OutputPolicy, set_state_of, SetState, Status

#: Seconds between two log lines of one kind on the per-sample path (a flood of bad input).
LOG_THROTTLE = 5.0
#: Share of the sample period given after each set to the sets built ahead (one piece at
#: least): at 1 kHz one piece of 0.1-1 ms per set (a six-gyro isolation's builds in ~40 sets),
#: at 50 Hz ~5 ms per set (in a few sets).
BUILD_SHARE = 0.25
#: With a transport that runs the builds in its idle moments (:meth:`FdiSession.idle_step`: the
#: node's input thread with nothing waiting), s of sets without one after which the pieces run
#: after each set again, as without (a machine that never lets the input idle still builds).
IDLE_FALLBACK = 0.1


class SessionOutputs(Protocol):
    """Where a session's decisions go (output_policy.OutputPolicy decides when)."""

    def fused(self, result) -> None:
        """Publish the epoch's fused rate (and fused specific force) as ~/fused_imu."""

    def health(self, result) -> None:
        """Publish ~/health of ``result``, and ~/accel_health of ``result.accel`` if set."""

    def event(self, event) -> None:
        """Publish an isolation event ``event`` (on the event log already when it is fresh)."""

    def calibration(self, result, source: str, path: str, monitors: Sequence[Any]) -> None:
        """
        Publish the calibration in force, ``source`` "loaded" or "calibrated", at ``result``.

        ``path``: the file it was loaded from or is stored in ('' if none); ``monitors``: the
        gyros' Monitor, then the accelerometers' (~/accel_calibration) when configured.
        """

    def diagnostics(self, stamp: float, statuses: list[Status]) -> None:
        """Publish /diagnostics now (``stamp``: the data time of the epoch that made it due)."""

    def log(self, level: str, text: str) -> None:
        """Log a line for the operator: ``level`` one of debug, info, warning, error."""


class _PolicyOutputs:
    """OutputPolicy's Outputs, routed through the session (event log, calibration path)."""

    def __init__(self, session: 'FdiSession') -> None:
        self._s = session
        out = session.outputs
        self.fused = out.fused
        self.health = out.health

    def event(self, ev, fresh: bool) -> None:
        self._s._event_due(ev, fresh)

    def calibration(self, result, source: str) -> None:
        s = self._s
        s.outputs.calibration(result, source, s.calibration_path(source), s.monitors())

    def diagnostics(self, stamp: float) -> None:
        s = self._s
        s.outputs.diagnostics(stamp, s.statuses(s.silence(stamp)))


class FdiSession:
    """
    One monitoring session over ``cfg`` (an FdiConfig), emitting to ``outputs``.

    ``prefix``: the diagnostics statuses' prefix (the node's name). ``event_log``: append to
    cfg.event_log (the node; replay writes none). ``calibration_file``: where calibrations are
    stored (None: cfg.calibration_file). ``periodic``: /diagnostics every that many s of data
    time too (replay; the node runs its own timer). ``background_save``: store calibrations
    from a thread, and fsync the event log from its own thread (the node: an fsync must not
    stall the input path, core/event_log.py). ``guard``: an exception
    from the pipeline on one sample is counted and logged, never raised (the node must not die
    of a bad message; an offline run stops on it instead). ``silence``: stamp -> s since each
    channel's last message, for the STALE level (default: data time, as replay judges it; the
    node gives node-clock silence). ``now``: the clock a reset is stamped with when no sample was
    accepted yet (default: wall time). ``compiled_as``: what runs, named in the one stderr line
    when ``compiled`` is on and numba is missing. ``compiled``: overrides cfg.compiled (None: the
    parameter's). ``input_errors``: the transport's own count of exceptions it caught (the
    node's input thread), added to internal_errors. ``background_designs`` (the node): no
    epoch waits on a threshold design (core/designer.py: the bound until the exact B is ready,
    designed in a worker process); False (offline): each design is waited for, the results do
    not depend on the machine's speed.

    Set up in this order: construct (pipeline, compiled swap, policy, event log, store), then
    :meth:`load_calibration`, then :meth:`restore_isolations`, then samples.
    """

    def __init__(self, cfg, outputs: SessionOutputs | None, *, prefix: str = NODE_NAME,
                 event_log: bool = True, calibration_file: str | None = None,
                 periodic: float | None = None, background_save: bool = True,
                 guard: bool = True, silence: Callable[[float], list[float]] | None = None,
                 now: Callable[[], float] | None = None, compiled_as: str = 'the node',
                 input_errors: Callable[[], int] | None = None,
                 compiled: bool | None = None, background_designs: bool = False) -> None:
        from . import threshold_cache
        from .blas import pin_designs
        from .core.designer import ThresholdDesigner
        from .core.pipeline import FdiPipeline

        self.config = cfg
        self.outputs = outputs
        self.prefix = prefix
        self.guard = guard
        self.background_save = background_save
        self.silence = silence if silence is not None else self.data_silence
        self._now = now if now is not None else time.time
        self._input_errors = input_errors if input_errors is not None else (lambda: 0)
        #: called with every non-empty list of epochs, before the policy publishes them
        self.on_results: Callable[[list], None] | None = None
        pin_designs()  # every design of this process on one BLAS thread (blas.py)
        threshold_cache.load()  # the roots of earlier runs, before the first design
        #: where B comes from (core/designer.py): offline the exact design, waited for; the
        #: node's in a worker process, the bound until it is ready, the roots saved as designed
        # the roots saved by the worker process after each design (3-18 ms of CPU per save:
        # on idle CPU there, not holding this process's GIL while the samples wait)
        self.designer = (ThresholdDesigner(background=True,
                                           after_design=f'{threshold_cache.__name__}:save')
                         if background_designs else None)
        self._build_time = BUILD_SHARE / cfg.sample_rate  # s after each set (push)
        #: the transport runs the builds when its input idles (:meth:`idle_step`); push then
        #: builds only after IDLE_FALLBACK s of sets without an idle moment
        self.idle_builds = False
        self._fallback_sets = max(1, math.ceil(IDLE_FALLBACK * cfg.sample_rate))
        self._sets_not_idle = 0  # sets since the last idle_step
        # a ValueError names what the core refused
        # the design worker starts at the first design the threshold cache cannot answer (on
        # a thread of its own, core/designer.py), not here: a node whose designs are all kept
        # never pays its start (~1.5 s of CPU, its imports)
        self.pipeline = FdiPipeline(cfg, designer=self.designer)
        self.compiled = False
        if cfg.compiled if compiled is None else compiled:  # before a stored calibration loads
            from .fast.swap import use_fast

            self.compiled = use_fast(self.pipeline, compiled_as)
        self.policy: OutputPolicy | None = None
        if outputs is not None:
            self.policy = OutputPolicy(cfg.m, _PolicyOutputs(self), periodic=periodic,
                                       n=cfg.n_accel)
        self._init_counters(cfg.m + cfg.n_accel)
        self._open_event_log(event_log, background_save)
        self._wire_pipeline(calibration_file)

    def _init_counters(self, channels: int) -> None:
        """Zero the counters the diagnostics report (per channel: gyros, then accelerometers)."""
        #: messages per channel, and the stamp of each channel's last sample
        self.received = [0] * channels
        self.last_stamp = [math.nan] * channels
        self.bad_messages = 0
        self.internal_errors = 0
        self.log_failures = 0  # records that did not reach the disk, in all
        self._log_unsaved = 0  # ... since the last reset record that did
        self._log_error = ''  # why the last of them failed
        self._log_problem = ''  # what EventLog.problem() said last
        self._throttle: dict[str, float] = {}
        self._jumps = self.pipeline.assembler.time_jumps

    def _open_event_log(self, event_log: bool, background_save: bool) -> None:
        """Open the configured event log (unless ``event_log`` is off); a ConfigError names it."""
        from .core.event_log import EventLog

        cfg = self.config
        self._logs_events = event_log
        self.event_log_path = ''
        self.event_log = None
        if event_log and cfg.event_log:
            path = os.path.expanduser(cfg.event_log)
            try:
                self.event_log = EventLog(path, background_sync=background_save)
            except OSError as e:
                raise ConfigError('event_log', f'cannot open {path!r}: {e}') from e
            self.event_log_path = path

    def _wire_pipeline(self, calibration_file: str | None) -> None:
        """Set the calibration store and the session's handlers as the pipeline's callbacks."""
        cfg = self.config
        target = cfg.calibration_file if calibration_file is None else calibration_file
        self.calibration = CalibrationStore(target, cfg.sample_rate, cfg.calibration_max_age)
        self.loaded_from = ''  # the file the calibration in force was loaded from
        self.pipeline.on_calibrated = self._on_calibrated
        self.pipeline.on_findings = self._on_findings
        #: fresh events published at their decision, ahead of their epoch (see _isolated_now)
        self._sent_early: list = []
        self._live = False  # inside push / flush: decisions of the data path
        if self.policy is not None:  # the gyros' only: see _isolated_now
            self.pipeline.monitor.on_isolated = self._isolated_now

    # ----------------------------------------------------------------- set-up
    def monitors(self) -> list:
        """Return the gyros' Monitor, then the accelerometers' when configured."""
        p = self.pipeline
        return [p.monitor] if p.accel_monitor is None else [p.monitor, p.accel_monitor]

    def load_calibration(self, path: str | None = None) -> LoadResult:
        """
        Load the stored calibration (``path``, else the store's file) into both Monitors.

        A warning (corrupt, mismatching, stale) or info line goes to the log; when it loaded,
        ~/calibration "loaded" is due at the first monitored epoch.
        """
        loaded = self.calibration.load_into(self.pipeline, path=path)
        if loaded.warning:
            self._log('warning', loaded.message)
        elif loaded.status != 'off':
            self._log('info', loaded.message)
        if loaded.loaded:
            self.loaded_from = str(path if path is not None else self.calibration.path)
        if self.policy is not None:
            self.policy.calibration_pending = 'loaded' if loaded.loaded else ''
        return loaded

    def restore_isolations(self) -> list:
        """
        With persist_isolations, isolate again the sensors logged since the last reset.

        By name (unique over gyros and accelerometers: the log outlives a reordering of the
        names), reason "persisted", not logged a second time; the events are published with the
        first epoch, stamped with its stamp (data time; none exists yet). Returns them.
        """
        from .core.event_log import isolated_since_reset

        cfg, path = self.config, self.event_log_path
        if not (cfg.persist_isolations and path and os.path.exists(path)):
            return []
        held = []
        for record in isolated_since_reset(path):
            name = record.get('sensor_name', '')
            accel = name in cfg.accel_names
            names = cfg.accel_names if accel else cfg.sensor_names
            monitor = self.pipeline.accel_monitor if accel else self.pipeline.monitor
            index = names.index(name) if name in names else -1
            if index < 0 or not monitor.active[index]:
                continue
            ev = monitor.isolate(index, 'persisted', math.nan)
            if self.policy is not None:
                self.policy.isolation_reason[event_channel(ev, cfg.m)] = 'persisted'
                self.policy.held_events.append(ev)
            held.append(ev)
            self._log('warning', f'{name} kept isolated: logged in {path} since the last '
                                 'reset (persist_isolations; call ~/reset to re-admit)')
        return held

    def close(self) -> None:
        """Close the event log and stop the threshold designer's worker (the session is done)."""
        if self.event_log is not None:
            self.event_log.close()
        self.event_log = None
        if self.designer is not None:
            self.designer.close()

    # -------------------------------------------------------------- data path
    def push(self, channel: int, stamp: float, value: float) -> list:
        """
        One sample in: counted, through the pipeline, its epochs to on_results and the policy.

        Then, if it completed a set, pieces of the sets the Monitors queued to build ahead
        (ThresholdDesigner.build_for: 0.1-1 ms each, for BUILD_SHARE of the sample period, one
        piece at least; on this thread, after the set's outputs, not in a set whose epoch queued
        one). With :attr:`idle_builds` the transport runs them when its input has nothing
        waiting (:meth:`idle_step`), and push only after IDLE_FALLBACK s of sets without such a
        moment. Returns the epochs it completed (often none).
        """
        self.received[channel] += 1
        self.last_stamp[channel] = stamp
        self._live = True
        designer = self.designer
        queued = -1 if designer is None else designer.builds_queued
        try:
            results = self.pipeline.push(channel, stamp, value)
        except Exception as e:  # noqa: BLE001 - counted, never raised into the transport
            if not self.guard:
                raise
            self.internal_errors += 1
            self._sent_early.clear()  # their epoch never comes to the policy
            self._log('error', f'pipeline error on sensor {channel}: {type(e).__name__}: {e}',
                      throttle='pipeline')
            return []
        finally:
            self._live = False
        jumps = self.pipeline.assembler.time_jumps
        if jumps != self._jumps:
            self._jumps = jumps
            self._log('warning', f'time jumped back to {self.pipeline.assembler.newest:.3f} s '
                                 '(most gyros at once): sample-set assembly reset, no isolation',
                      throttle='time_jump')
        if results:
            self.handle(results)
            # after the set's outputs, and not in the set whose epoch queued a build (an
            # isolation's: its set ends first)
            if designer is not None and designer.builds_queued == queued:
                if not self.idle_builds:
                    designer.build_for(self._build_time)
                else:
                    self._sets_not_idle += 1
                    if self._sets_not_idle >= self._fallback_sets:  # the input never idles
                        designer.build_for(self._build_time)
        return results

    def idle_step(self) -> bool:
        """
        Run one piece of the queued builds: the transport's input has nothing waiting.

        A piece (0.1-1 ms) then delays no sample that was there, and adds no work to a queue
        the node must drain afterwards: at 1 kHz the node uses most of a core, so work after
        each set made a backlog. Returns whether a piece is left (call again once the input is
        found empty again). For a transport that sets :attr:`idle_builds`.
        """
        self._sets_not_idle = 0
        designer = self.designer
        return designer is not None and designer.build_step()

    def feed(self, samples: Iterable[tuple[int, float, float]],
             progress: Callable[[int], None] | None = None, every: int = 4096) -> int:
        """
        Push every (channel, stamp, value) of ``samples``, then flush; returns the count.

        ``progress`` is called with the samples done since its last call, every ``every``.
        """
        push = self.push
        n = tick = 0
        try:
            for i, stamp, value in samples:
                push(i, stamp, value)
                tick += 1
                if tick == every:
                    n += tick
                    tick = 0
                    if progress is not None:
                        progress(every)
            self.flush()
        finally:
            n += tick
            if progress is not None and tick:
                progress(tick)
        return n

    def flush(self) -> list:
        """Emit the sets still held (end of input, deactivate) and handle their epochs."""
        self._live = True
        try:
            results = self.pipeline.flush()
        finally:
            self._live = False
        if results:
            self.handle(results)
        return results

    def handle(self, results: list) -> None:
        """Epochs -> on_results -> the output policy (with the live warn_fraction, decimation)."""
        if self.on_results is not None:
            self.on_results(results)
        if self.policy is not None:
            cfg = self.config
            self.policy.handle(results, cfg.warn_fraction, cfg.health_decimation)
            self._sent_early.clear()

    def bad_message(self, text: str) -> None:
        """Count an input message that could not be read, and log why (throttled)."""
        self.bad_messages += 1
        self._log('error', text, throttle='bad_message')

    def input_error(self, text: str) -> None:
        """Count an exception caught in a transport's input callback, and log it (throttled)."""
        self.internal_errors += 1
        self._log('error', text, throttle='input')

    # ------------------------------------------------------------ calibration
    def calibration_path(self, source: str) -> str:
        """Return the file behind the calibration in force: loaded from, or stored in ('')."""
        if source == 'loaded' and self.loaded_from:
            return self.loaded_from
        path = self.calibration.path
        return str(path) if path is not None else ''

    def _on_calibrated(self, stamp: float) -> None:
        """End of a calibration (in the pipeline, before the next epoch): store it, say so."""
        store = self.calibration
        store.save(store.snapshot(self.pipeline, stamp), background=self.background_save)
        if self.policy is not None:
            self.policy.calibration_pending = 'calibrated'
        for monitor, param in ((self.pipeline.monitor, 'noise_std'),
                               (self.pipeline.accel_monitor, 'accel_noise_std')):
            if monitor is None:
                continue
            unit = 'm/s^2' if param == 'accel_noise_std' else 'rad/s'
            for name, configured, estimate in monitor.noise_warnings:
                self._log('warning', f'{name}: noise {estimate:.3g} {unit} measured, {param} '
                                     f'{configured:.3g} {unit} configured (off by more than 2x)')

    def _on_findings(self, findings) -> None:
        """
        Log what the data check found (core/data_check.py); /diagnostics at once for the rates.

        A mounting finding comes with its calibration, whose own /diagnostics follow.
        """
        for f in findings:
            self._log('error' if f.level == 'error' else 'warning', f.message)
        if self.pipeline.refused:
            self._log('error', self.pipeline.refused)
        stamps = [t for t in self.last_stamp if t == t]
        if (self.policy is not None and stamps
                and any(f.parameter == 'sample_rate' for f in findings)):
            stamp = max(stamps)
            self.outputs.diagnostics(stamp, self.statuses(self.silence(stamp)))

    # ------------------------------------------------------------------ events
    def _isolated_now(self, events: list) -> None:
        """
        Publish an isolation's events the moment the Monitor decides it (Monitor.on_isolated).

        The Monitor's reconfiguration after an isolation (~7 ms at six gyros) and the rest of the
        epoch then come after the announcement, not before it; the policy, handling the epoch,
        skips these events (they are out already) and does the rest of their bookkeeping.
        Only on the data path (push, flush): an isolation at set-up (persisted) is held. The gyros'
        Monitor only: its events come first in an epoch's order (core/pipeline.py: the gyros',
        then the accelerometers'), so publishing them early keeps the order the policy gives.
        """
        if not self._live:
            return
        for ev in events:
            self._emit_event(ev, True)
            self._sent_early.append(ev)

    def _event_due(self, ev, fresh: bool) -> None:
        """Publish the policy's event unless :meth:`_isolated_now` published it already."""
        sent = self._sent_early
        for j, early in enumerate(sent):
            if early is ev:
                del sent[j]
                return
        self._emit_event(ev, fresh)

    def _emit_event(self, ev, fresh: bool) -> None:
        """
        Log first, then publish: a published event is in the log's file (core/event_log.py).

        The record is written to the operating system before the event is published (it
        survives a crash of this process); its fsync (a power loss) follows on the log's own
        thread, off the data path, woken only after the publish (a thread woken before it took
        the GIL from this one on its way to the fsync: on a busy machine the event waited for
        that thread to get a CPU back). A held (persisted) event is on record already: published
        only, no log line.
        """
        if not fresh:
            self.outputs.event(ev)
            return
        log = self.event_log
        if log is not None:
            try:
                log.append(ev, wake=False)
            except Exception as e:  # noqa: BLE001 - a failing log never holds back the event
                self._log_failed(e, 'the event is published but not on disk')
        self.outputs.event(ev)
        if log is not None:  # the fsync's thread woken after the publish, not before it
            log.sync_now()
        self._log('warning', self.event_text(ev))

    def event_text(self, ev) -> str:
        """Return the operator's line for an isolation event."""
        reason = enum_text(ev.reason)
        monitor = self.pipeline.accel_monitor if ev.kind == 'accel' else self.pipeline.monitor
        who = ev.sensor_name or (f'nothing isolated ({monitor.inconsistent_reason})'
                                 if reason == 'inconsistent' else 'fault detected, not isolable')
        if ev.kind == 'accel':
            who = f'accelerometers: {who}'
        bound = ', the bound until the design is ready' if ev.threshold_source == 'bound' else ''
        # the deciding test's statistic and threshold: the low-frequency test's S and B_b
        stat, b = ('block S', 'B_b') if ev.test == 'block' else ('llr', 'B')
        return (f'{reason}: {who} at {ev.stamp:.3f} ({stat} {ev.llr:.3g} / {b} {ev.threshold:.3g}'
                f"{bound}); active: {', '.join(ev.active_sensors)}")

    def _log_failed(self, err: Exception, consequence: str) -> None:
        """
        Count a record not written.

        The set goes ERROR until a reset record is written: persist_isolations cannot restore
        what is not on disk.
        """
        self.log_failures += 1
        self._log_unsaved += 1
        reason = getattr(err, 'strerror', None) or f'{type(err).__name__}: {err}'
        self._log_error = f'write failed: {reason}'
        self._log('error', f'event log {self.config.event_log}: {self._log_error}; {consequence}')

    def event_log_state(self) -> str:
        """Return 'off', 'ok', or why records are (or will be) lost (the log is probed)."""
        if self.event_log is None:
            return 'off'
        lost, why = self.event_log.take_sync_failures()
        if lost:  # written to the file, but its fsync failed: not safe through a power loss
            self.log_failures += lost
            self._log_unsaved += lost
            self._log_error = f'fsync failed: {why}'
            self._log('error', f'event log {self.config.event_log}: {self._log_error}; '
                               f'{lost} record(s) may not be on disk')
        if self._log_unsaved:
            return self._log_error
        problem = self.event_log.problem()
        if problem != self._log_problem:
            self._log_problem = problem
            if problem:
                self._log('error', f'event log: {problem}; the next isolation will not be on disk')
        return problem or 'ok'

    # ------------------------------------------------------- reset, calibrate
    def reset(self) -> str:
        """
        Re-admit every sensor, calibrate again and append a reset record to the event log.

        The record is stamped with the newest accepted sample stamp (a held bad stamp never
        counts), else ``now()``. Returns the reply text.
        """
        self.pipeline.reset()
        if self.policy is not None:
            self.policy.restart(readmit=True)
        newest = self.pipeline.assembler.newest
        stamp = newest if math.isfinite(newest) else self._now()
        if self.event_log is not None:
            try:
                self.event_log.append_reset(stamp)
                self._log_unsaved, self._log_error = 0, ''  # what was lost is reset now
            except Exception as e:  # noqa: BLE001
                self._log_failed(e, 'the log still holds the isolations before this reset')
        cfg = self.config
        what = f'{cfg.m} gyros' + (f' and {cfg.n_accel} accelerometers' if cfg.n_accel else '')
        self._log('info', f'reset: all {what} re-admitted, calibrating again')
        return f'{what} re-admitted; calibrating for {cfg.calibration_time:g} s'

    def recalibrate(self) -> str:
        """Calibrate again with the sensors active now (none re-admitted); the reply text."""
        self.pipeline.recalibrate()  # gyros and accelerometers
        if self.policy is not None:
            self.policy.restart(readmit=False)
        n = int(sum(bool(a) for a in self.pipeline.monitor.active))
        what = f'the {n} active gyros'
        acc = self.pipeline.accel_monitor
        if acc is not None:
            what += f' and {int(sum(bool(a) for a in acc.active))} active accelerometers'
        self._log('info', f'calibrate: calibrating again with {what}')
        path = self.calibration.path
        return (f'calibrating for {self.config.calibration_time:g} s with {what}'
                + ('' if path is None else f'; then stored in {path}'))

    # ------------------------------------------------------------ diagnostics
    @property
    def epochs(self) -> int:
        """Epochs through the policy (the pipeline's count without outputs)."""
        return self.policy.epochs if self.policy is not None else int(self.pipeline.epochs)

    def data_silence(self, stamp: float) -> list[float]:
        """Data-time s since each channel's last sample at ``stamp`` (inf: none yet)."""
        return [(stamp - t) if t == t else math.inf for t in self.last_stamp]

    def set_fields(self) -> dict[str, Any]:
        """Return the session's own SetState fields: messages and exceptions counted, event log."""
        log = self.event_log_state()
        persist = 'off'  # without a log to persist to (replay), persist_isolations is moot
        if self.config.persist_isolations and self._logs_events:
            persist = 'on' if log == 'ok' else 'broken'
        return {'bad_messages': self.bad_messages,
                'internal_errors': self.internal_errors + self._input_errors(),
                'event_log': log, 'event_log_failures': self.log_failures,
                'persist_isolations': persist}

    def gyro_set_state(self) -> SetState:
        """Return the gyro set's SetState now (what its /diagnostics status is made of)."""
        p = self.pipeline
        return set_state_of(p.monitor, self.config.method, self.epochs, self.calibration,
                            incomplete_sets=p.incomplete_sets, missing_sets=p.missing_sets,
                            data_findings=tuple((f.level, f.message) for f in p.data_findings),
                            refused=p.refused, **self.set_fields())

    def statuses(self, silent_for: Sequence[float]) -> list[Status]:
        """/diagnostics now: every channel, device and set status (needs outputs: the policy)."""
        return self.policy.statuses(self.pipeline, self.config, self.received, self.last_stamp,
                                    silent_for, self.calibration, prefix=self.prefix,
                                    **self.set_fields())

    # -------------------------------------------------------------------- log
    def _log(self, level: str, text: str, throttle: str = '') -> None:
        """To outputs.log; ``throttle``: at most one line of that kind per LOG_THROTTLE s."""
        if self.outputs is None:
            return
        if throttle:
            t = time.monotonic()
            if t - self._throttle.get(throttle, -math.inf) < LOG_THROTTLE:
                return
            self._throttle[throttle] = t
        self.outputs.log(level, text)
