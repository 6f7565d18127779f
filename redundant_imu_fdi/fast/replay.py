"""
`replay --summary-only` (and so `fleet`) through the compiled paths.

MCAP blocks (fast/mcap.py) -> assembler kernel (fast/assembly.py) -> Monitor kernel
(fast/monitor.py), folded into the summary's running maxima block by block, as
cli/replay._summary_only does epoch by epoch. Every set the kernels do not cover goes through the
pipeline's own ``_run`` (the core), so the summary is the reference's
(test/test_fast_equivalence.py).

With accelerometers the blocks and the assembler kernel take every channel (gyros and
accelerometers, each with its own saturation limit), and each set of a kernel block goes through
the pipeline's own epoch (``_run``: the gyros' FastMonitor, the lever-arm compensation with that
epoch's fused rate, the accelerometers' FastMonitor, the device coupling), both Monitors compiled
one epoch at a time (FastMonitor.update): the accelerometers' inputs depend on the gyros' result
of the same epoch, and an accelerometer isolation reaches the gyros in that epoch, so the gyros
cannot run a block ahead of them.

Fallbacks, each to the reference code for that part only: a bag the block reader does
not cover -> the reference sample reader (bag/reader.py) in blocks; samples the
assembler kernel does not cover -> the core's assembler; epochs or configurations the
Monitor kernel does not cover (fast/monitor.py) -> the core's Monitor.
"""
from __future__ import annotations

import itertools
import time

import numpy as np

from .swap import prepare_kernels, use_fast  # noqa: F401 - use_fast: the replay's entry

BLOCK = 8192  # samples per block from the reference reader


_WARM: list[bool] = []


def prepare() -> bool:
    """
    Once per process: :func:`fast.swap.prepare_kernels`, the MCAP block reader and the typestore.

    So that no run pays them at its first epochs; a fleet calls it before it forks its workers.
    False when numba is not available.
    """
    if not prepare_kernels():
        return False
    if not _WARM:
        from redundant_imu_fdi.bag.typestore import typestore

        from . import mcap

        typestore()  # parsed once (run_replay asks for it; forked workers inherit it)
        mcap.warm()
        _WARM.append(True)
    return True


def _peaks_class(base):
    class Peaks(base):
        """_Peaks with a bulk add of kernel rows (the same fold, block by block)."""

        def add_rows(self, t: np.ndarray, b: float, llr: np.ndarray) -> None:
            i, n = 0, t.shape[0]
            while i < n:
                if self.n == self.BLOCK:
                    self._fold()
                k = min(n - i, self.BLOCK - self.n)
                j = self.n
                self.t[j:j + k] = t[i:i + k]
                self.b[j:j + k] = b
                self.llr[j:j + k] = llr[i:i + k]
                self.n = j + k
                i += k

    return Peaks


def _reference_blocks(samples, skip: int = 0):
    """Yield the reference reader's samples in blocks of BLOCK (after ``skip`` of them)."""
    it = itertools.islice(samples, skip, None) if skip else iter(samples)
    while True:
        rows = list(itertools.islice(it, BLOCK))
        if not rows:
            return
        a = np.array(rows, dtype=float).reshape(-1, 3)
        yield a[:, 0].astype(np.int64), np.ascontiguousarray(a[:, 1]), np.ascontiguousarray(
            a[:, 2]
        )


def _source(bag, samples, source):
    """
    Sample blocks: the MCAP block reader where it covers the bag, else the reference.

    ``source``: the bag opened once (bag/reader.BagSource): its reader and plan (every configured
    channel, gyros and accelerometers) are used, no second open.
    """
    from .mcap import Stop, sample_blocks

    blocks = sample_blocks(bag, source.wanted, reader=source.reader)
    if blocks is None:
        yield from _reference_blocks(samples)
        return
    try:
        yield from blocks
    except Stop as s:  # the reference reader past what was read: its own error, at its sample
        yield from _reference_blocks(samples, s.samples)


class _SummaryPass:
    """
    The compiled summary-only pass's state: the session's pipeline, the series, the events.

    A class so that the block loop, the kernel span and the fold of results are each a method;
    one instance per run.
    """

    def __init__(self, cfg, session, peaks) -> None:
        from . import monitor_kernel as mk
        from .assembly import BatchAssembler

        self.mk = mk
        self.cfg = cfg
        self.pipeline = pipeline = session.pipeline
        self.series = _peaks_class(peaks)(0, cfg.m, cfg.n_accel)
        self.events: list = []
        self.asm = BatchAssembler(pipeline.assembler)
        self.mon = pipeline.monitor
        self.first_mode = None
        self.rate = float(cfg.sample_rate)
        self.width = mk.out_width(cfg.m)
        session.on_results = self.add_results
        self.handle = session.handle

    def add_results(self, results) -> None:
        """Fold the epochs the core ran (the session's on_results) into the series and events."""
        if results and self.first_mode is None:
            self.first_mode = results[0].mode.value
        series, events = self.series, self.events
        for r in results:
            series.add(r)
            if r.events:
                events.extend(r.events)
            if r.accel is not None and r.accel.events:
                events.extend(r.accel.events)

    def run_block(self, b) -> None:
        """Run one block of sets: kernel spans where it covers them, else the core set by set."""
        pipeline, mon, handle = self.pipeline, self.mon, self.handle
        if pipeline.refused:  # the rates do not fit sample_rate: no epoch (core/pipeline.py)
            return
        if pipeline.accel_monitor is not None:  # set by set, the pipeline's epoch (above)
            handle(pipeline._run([b.sample_set(k) for k in range(b.n)]))
            return
        i, n = 0, b.n
        out = np.empty((n, self.width))
        while i < n:
            if pipeline._clock_alarms or b.jump[i] or not mon.covered():
                handle(pipeline._run([b.sample_set(i)]))
                i += 1
                continue
            i = self._kernel_span(b, i, out)

    def _kernel_span(self, b, i: int, out: np.ndarray) -> int:
        """
        Run the Monitor kernel from set ``i`` to the next time jump; return the next set to run.

        The kernel stops at an alarm, the end of calibration or a fallback epoch; the rows it
        ran go into the series with the B of their epoch, the stop is handled here.
        """
        mk, mon, pipeline, cfg = self.mk, self.mon, self.pipeline, self.cfg
        n = b.n
        mon.poll_design()  # a background designer's exact B (the waiting one has no bound)
        mode, threshold = mon.mode, mon.threshold
        stop = n
        jumps = np.flatnonzero(b.jump[i:])
        if jumps.size:
            stop = i + int(jumps[0])
        j, status = mon.run_kernel(
            b.stamp[i:stop],
            b.rates[i:stop],
            b.invalid[i:stop],
            b.offsets[i:stop],
            b.has_off[i:stop],
            out[i:stop],
        )
        done = j + (1 if status in (mk.ALARM, mk.CALIBRATED) else 0)
        if done:
            if self.first_mode is None:
                self.first_mode = mode.value
            _count_gaps(pipeline, b.stamp[i:i + done], self.rate)
            llr = out[i:i + done, 12 + 3 * cfg.m:12 + 4 * cfg.m]
            if status == mk.CALIBRATED:  # that epoch's B is the one designed at its end
                self.series.add_rows(b.stamp[i:i + j], threshold, llr[:j])
                self.series.add_rows(b.stamp[i + j:i + done], mon.threshold, llr[j:])
            else:
                self.series.add_rows(b.stamp[i:i + done], threshold, llr)
            mon.fast_epochs += done
        if status == mk.ALARM:
            self.events.extend(mon.decide_alarm(float(b.stamp[i + j])))
        elif status == mk.CALIBRATED and pipeline.on_calibrated is not None:
            pipeline.on_calibrated(float(b.stamp[i + j]))
        i += done
        if status == mk.FALLBACK:
            self.handle(pipeline._run([b.sample_set(i)]))
            i += 1
        return i

    def read(self, blocks, progress) -> None:
        """Push every sample block through the assembler kernel, then flush the last sets."""
        from .assembly import SetBlock

        pipeline, handle = self.pipeline, self.handle
        for sensor, stamp, value in blocks:
            pipeline.observe_stamps(sensor, stamp)
            for seg in self.asm.push_block(sensor, stamp, value):
                if isinstance(seg, SetBlock):
                    self.run_block(seg)
                else:
                    handle(pipeline._run(seg))
            progress(int(sensor.shape[0]))
        pipeline.check_rates()
        handle(pipeline._run(self.asm.flush()))


def summary_only(bag, cfg, session, samples, t_start: float, peaks, summarize, source,
                 total: int = 0) -> tuple:
    """
    Run cli/replay's summary-only pass on the compiled paths (the session holds FastMonitors).

    (summary, series, first epoch's mode). The session has no outputs: the epochs the core runs
    go through :meth:`FdiSession.handle` to its on_results (set here), the kernel's rows into the
    series directly; the session stores each calibration (pipeline.on_calibrated). ``peaks``: the
    replay's running maxima class; ``summarize``: its summary(bag, cfg, pipeline, events, epochs,
    series, elapsed); ``source``: the bag opened once (bag/reader.BagSource), read through its
    reader; ``total``: messages for the progress bar (0 = none).
    """
    from redundant_imu_fdi.bag.reader import BagError
    from redundant_imu_fdi.cli.common import CliError, one_line, progress_bar

    run = _SummaryPass(cfg, session, peaks)
    bar = progress_bar(total, 'replay', 'msg')
    try:
        run.read(_source(bag, samples, source), bar.update)
    except BagError as e:
        raise CliError(one_line(e)) from None
    finally:
        bar.close()
    elapsed = time.perf_counter() - t_start
    from redundant_imu_fdi import threshold_cache

    threshold_cache.save()
    series = run.series
    return (
        summarize(bag, cfg, run.pipeline, run.events, series.epochs, series, elapsed),
        series,
        run.first_mode,
    )


def _count_gaps(pipeline, stamps: np.ndarray, rate: float) -> None:
    """FdiPipeline._run's missing-set count over kernel epochs (no time jump among them)."""
    prev = np.empty_like(stamps)
    prev[0] = pipeline._prev_stamp
    prev[1:] = stamps[:-1]
    gap = (stamps - prev) * rate
    big = gap[gap > 1.5]
    if big.size:
        pipeline.missing_sets += int(sum(int(round(float(g))) - 1 for g in big))
    pipeline._prev_stamp = float(stamps[-1])
