"""
Threshold designs ahead of need, off the data path.

An "arl" design (core/threshold.py) costs about 1 s per Brook & Evans root; the epoch that
reconfigures must not wait for one. A :class:`ThresholdDesigner` answers the Monitor at once:

- the exact B when every root it needs is known (designed earlier, or loaded from the threshold
  cache): source "exact";
- otherwise, in the background mode (the node), the conservative bound of
  ``threshold.bound_design_b`` (never below the exact B: no false alarm comes sooner, a fault
  takes a little longer) with source "bound", and the exact design queued on one worker
  process; the Monitor polls :meth:`ready` each epoch and switches when it is there;
- in the waiting mode (replay, fleet, Monte Carlo: nothing is real time) the exact design is
  computed on the spot, so an offline result does not depend on how fast the machine was.

:meth:`prepare` queues designs the Monitor may need next (every configuration one isolation can
reach); the waiting mode ignores it (designs are computed when needed). ``on_designed`` runs in
this process after each design, in the background mode after each batch (no design left
queued) and at :meth:`ThresholdDesigner.close`; ``after_design`` names a function the worker
process calls after each design (the node saves the roots to the threshold cache there).

:meth:`prepare_later` queues the build of the sets themselves (geometry, KF transfer, the test's
constants): a generator of pieces, 0.1-1 ms of numpy calls each. Nothing runs it at once:
:meth:`build_step` runs one piece on the caller's thread (the node: its input thread when no
input is waiting, FdiSession.idle_step), :meth:`build_for` pieces for a while (the session,
after each sample-set's outputs, for a quarter of the sample period: where no idle runner
exists, or the input never idles), :meth:`wait` runs them all.
Why not a thread of this process: the pieces hold the GIL, and on a loaded machine a thread
holding it is preempted with it. Measured in-process at 1 kHz (transition_epoch_cost's session,
load 6-8 on 2 cores): the builder thread took 25-45 ms of CPU in the second after the first
isolation, and the input thread blocked behind it in 3-16 of those sets, for up to 11-28 ms;
a pause after each piece (the builder sleeping 1 ms) left it at 0-21 sets, up to 10-21 ms.
On the data path's own thread a piece waits for no other thread: it costs the set after which
it runs, and nothing after it.

Why a process, not a thread: a design is ~1 s of numpy calls that hold the GIL between their
releases; on a loaded machine a thread holding the GIL is preempted with it, and the data path
waited on it (measured: epochs of up to 0.57 s at 1 kHz with the design on a thread, 0.04 s
without). The worker process (core/design_worker.py, started as a plain command: no fork of a
process with DDS threads, no import of the caller's main module) shares nothing with the data
path; the roots it finds come back with each design and enter ``threshold.KNOWN_ROOTS`` here.
The roots already known go to it with the job: the same B as a design in this process.
"""
from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future
import json
import os
import subprocess
import sys
import threading
import time

import numpy as np

from . import threshold as th
from .design_worker import (AFTER_DESIGN, encode_key, ONE_BLAS_THREAD, roots_dict, roots_list,
                            SAME_PRIORITY)
from .geometry import Geometry
from .methods import DetectorParams

EXACT = 'exact'
BOUND = 'bound'
#: threshold sources: designed (or given / eq. 7), or the conservative bound until it is
THRESHOLD_SOURCES = (EXACT, BOUND)

DesignKey = tuple


def needs_design(params: DetectorParams) -> bool:
    """Tell whether B comes from the ARL chain (SPRT methods, threshold not given, "arl")."""
    return (params.method in ('advanced', 'modified') and params.threshold is None
            and params.threshold_method == 'arl')


def design_key(params: DetectorParams, geometry: Geometry, noise: np.ndarray) -> DesignKey:
    """Return what one design depends on (hashable)."""
    return (params.design_fault_ratio, geometry.axes.tobytes(), geometry.m,
            tuple(float(v) for v in noise), params.sample_rate, params.false_alarm_mtbf)


def _args(key: DesignKey) -> tuple:
    ratio, axes, m, noise, rate, mtbf = key
    return ratio, Geometry(axes=np.frombuffer(axes).reshape(m, 3)), np.array(noise), rate, mtbf


def _roots_of(key: DesignKey, alphas: tuple | None = None) -> dict:
    """
    Return the roots ``key``'s design takes that are known here.

    ``alphas``: th.design_keys of ``key`` if known already (else computed).
    """
    keys, target = th.design_keys(*_args(key)) if alphas is None else alphas
    return {(k, target): th.KNOWN_ROOTS[(k, target)] for k in keys
            if (k, target) in th.KNOWN_ROOTS}


def design_job(key: DesignKey, known: dict) -> tuple[float, dict]:
    """Run in the worker process: (B, the roots of that design) given the roots ``known``."""
    th.KNOWN_ROOTS.update(known)
    b = th.design_b(*_args(key), method='arl')
    return b, _roots_of(key)


class _Worker:
    """The design worker process, and the thread that reads its replies into futures."""

    def __init__(self, idle: bool = True, after_design: str = '') -> None:
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p),
                   **ONE_BLAS_THREAD)
        module = __name__.rsplit('.', 1)[0] + '.design_worker'
        argv = [sys.executable, '-m', module] + ([] if idle else [SAME_PRIORITY])
        if after_design:
            argv.append(AFTER_DESIGN + after_design)
        self._proc = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      text=True, bufsize=1, env=env)
        self.pid = self._proc.pid
        self._futures: dict[int, Future] = {}
        self._next = 0
        self._lock = threading.Lock()
        threading.Thread(target=self._read, name='threshold_design_replies', daemon=True).start()

    def submit(self, key: DesignKey, known: dict) -> Future:
        future: Future = Future()
        with self._lock:
            job, self._next = self._next, self._next + 1
            self._futures[job] = future
            try:
                self._proc.stdin.write(json.dumps(
                    {'id': job, 'key': encode_key(key), 'known': roots_list(known)}) + '\n')
                self._proc.stdin.flush()
            except (OSError, ValueError) as e:  # the worker is gone
                del self._futures[job]
                future.set_exception(RuntimeError(f'threshold design worker: {e}'))
        return future

    def _read(self) -> None:
        for line in self._proc.stdout:
            reply = json.loads(line)
            with self._lock:
                future = self._futures.pop(reply['id'], None)
            if future is None:
                continue
            if 'error' in reply:
                future.set_exception(th.ThresholdDesignError(reply['error']))
            else:
                future.set_result((float(reply['b']), roots_dict(reply['roots'])))
        with self._lock:
            left, self._futures = list(self._futures.values()), {}
        for future in left:
            future.set_exception(RuntimeError('threshold design worker ended'))

    def close(self) -> None:
        """End the worker (its stdin closed; killed if it is inside a design)."""
        try:
            self._proc.stdin.close()
        except OSError:
            pass
        self._proc.terminate()
        try:
            self._proc.wait(5)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()


class ThresholdDesigner:
    """
    Exact B when known, else the bound (background) or the design on the spot (waiting).

    ``idle_worker``: the worker process runs on idle CPU only (the node: its data path first).
    False keeps the caller's priority, for a caller that waits on its designs (the tests): on a
    machine whose cores are all busy, an idle-priority worker would not run until one is free.
    ``after_design``: "module:function" the worker process calls after each design it replied
    (the node's threshold-cache save: 3-18 ms of CPU per save, there on idle CPU instead of in
    the node's process holding its GIL; core/design_worker.py).
    """

    def __init__(self, background: bool = False,
                 on_designed: Callable[[], None] | None = None,
                 idle_worker: bool = True, after_design: str = '') -> None:
        self.background = bool(background)
        self.idle_worker = bool(idle_worker)
        self.after_design = after_design
        self.on_designed = on_designed
        self._exact: dict[DesignKey, float] = {}
        self._queued: dict[DesignKey, Future] = {}
        self._polled: dict[DesignKey, int] = {}  # designs done at each key's last full check
        #: th.design_keys of each key met (its alphas' keys and the target ARL): computed once,
        #: they were computed three times per reconfiguration (~0.3 ms each at six gyros)
        self._alphas: dict[DesignKey, tuple] = {}
        self._bounds: dict[DesignKey, float] = {}  # th.bound_b of each key met
        self._lock = threading.Lock()
        self._pool: _Worker | None = None
        #: jobs queued while the worker starts (key, the roots known, the caller's future)
        self._waiting: list[tuple[DesignKey, dict, Future]] = []
        self._starting = 0  # the generation a start is under way for (0: none)
        self._generation = 1  # one per worker: close() ends one
        #: builds queued by prepare_later, in all (a caller tells whether a call queued one)
        self.builds_queued = 0
        #: prepare_later's builds not finished, oldest first (build_step runs their pieces)
        self._builds: deque[Iterator[tuple | None]] = deque()
        self._building = threading.Lock()  # one piece at a time (a generator runs on one thread)
        #: when_known's calls waiting for a queued design, by key (queued as builds by _done)
        self._on_exact: dict[DesignKey, list] = {}
        #: designs computed (by the worker or on the spot), and answers given with the bound
        self.designed = 0
        self.bounds_used = 0
        self._unannounced = 0  # designs recorded since on_designed last ran

    def threshold(self, params: DetectorParams, geometry: Geometry,
                  noise: np.ndarray) -> tuple[float, str]:
        """(B, source) for the data path; raises ThresholdDesignError as design_b does."""
        key = design_key(params, geometry, noise)
        b = self.ready(key)
        if b is not None:
            return b, EXACT
        if not self.background:
            b = self._design(key)
            return b, EXACT
        bound = self._bound(key)  # validates alpha (ThresholdDesignError)
        self._submit(key)
        self.bounds_used += 1
        return bound, BOUND

    def poll(self, key: DesignKey) -> float | None:
        """
        :meth:`ready` for a per-epoch call: a dictionary look-up.

        The full check (every root of ``key`` known) runs again only after a design has come
        back since this key's last one: recomputing the keys at every epoch while the bound is
        in force cost the node its real time at 1 kHz.
        """
        b = self._exact.get(key)
        if b is not None or self._polled.get(key) == self.designed:
            return b
        self._polled[key] = self.designed
        return self.ready(key)

    def ready(self, key: DesignKey) -> float | None:
        """Return the exact B of ``key`` if designed or all its roots are known, else None."""
        b = self._exact.get(key)
        if b is None:
            b = th.known_b(*self._design_keys(key))
            if b is not None:
                self._exact[key] = b
        return b

    def _bound(self, key: DesignKey, geometry: Geometry | None = None) -> float:
        """Return th.bound_b of ``key``, computed once (seven root searches at six gyros)."""
        b = self._bounds.get(key)
        if b is None:
            b = self._bounds[key] = th.bound_b(*self._design_keys(key, geometry))
        return b

    def _design_keys(self, key: DesignKey, geometry: Geometry | None = None) -> tuple:
        """
        Return th.design_keys of ``key`` (raises as it does), computed once per key.

        ``geometry``: ``key``'s geometry if built already (its projector is reused).
        """
        got = self._alphas.get(key)
        if got is None:
            ratio, _, _, noise, rate, mtbf = key
            args = _args(key) if geometry is None else (ratio, geometry, np.array(noise), rate,
                                                        mtbf)
            got = self._alphas[key] = th.design_keys(*args)
        return got

    def keys_of(self, params: DetectorParams, geometry: Geometry, noise: np.ndarray) -> tuple:
        """
        Return th.design_keys of a configuration, computed once (raises ValueError as it does).

        On ``geometry`` (its projector is reused); :meth:`prepare` of the same then finds them.
        """
        return self._design_keys(design_key(params, geometry, noise), geometry)

    def prepare(self, params: DetectorParams, geometry: Geometry, noise: np.ndarray) -> None:
        """Queue the design of a configuration the Monitor may need (background mode only)."""
        if not self.background or not needs_design(params):
            return
        key = design_key(params, geometry, noise)
        if key in self._exact or key in self._queued:
            return
        try:
            # on the geometry given (its projector is built); raises for a design that cannot
            # exist, which is not queued
            self._design_keys(key, geometry)
            if self.ready(key) is None:
                self._submit(key)
        except ValueError:
            pass  # the Monitor meets that error itself when it needs this design

    def when_known(self, params: DetectorParams, geometry: Geometry, noise: np.ndarray,
                   fn: Callable[[float], None]) -> None:
        """
        Call ``fn(B)`` with the B :meth:`threshold` would answer now, and with the exact B.

        The exact one when its queued design comes back: queued then as a build of one piece
        (:meth:`build_step` runs it on the data path's thread, like the set's other pieces), not
        run on the thread that takes the design back: that thread held the GIL for the
        detector's ms while the samples waited (a configuration built ahead gets the detector
        of either). Counts nothing, queues no design; raises ThresholdDesignError as
        :meth:`threshold` does.
        """
        key = design_key(params, geometry, noise)
        b = self.ready(key)
        if b is not None:
            fn(b)
            return
        fn(self._bound(key, geometry))
        with self._lock:
            future = self._queued.get(key)
            if future is not None and not future.done():  # _done queues it (same lock)
                self._on_exact.setdefault(key, []).append(fn)
                return
        if future is not None and future.exception() is None:
            self._build_later([fn], future.result())

    def start(self) -> None:
        """
        Start the worker process now, on a thread of its own (background mode).

        Without this call the worker starts at the first design no known root answers, on a
        thread of its own too (its fork and exec, ~5-20 ms, never fall in that epoch): a process
        whose designs are all in the threshold cache never pays the worker's imports (~1.5 s
        of CPU). The call is for a caller that knows it will design.
        """
        if self.background:
            with self._lock:
                self._launch()

    def _launch(self) -> None:
        """Start the worker on a thread unless it runs or is starting (under ``_lock``)."""
        if self._pool is None and self._starting != self._generation:
            self._starting = self._generation
            threading.Thread(target=self._start_worker, args=(self._generation,),
                             name='threshold_design_start', daemon=True).start()

    def _start_worker(self, generation: int) -> None:
        """Start the worker (outside the lock: fork, exec), then send it the jobs waiting."""
        pool = _Worker(self.idle_worker, self.after_design)
        with self._lock:
            if generation != self._generation or self._pool is not None:
                spare = pool  # closed meanwhile: this worker is nobody's
                sent = []
            else:
                spare, self._pool = None, pool
                waiting, self._waiting = self._waiting, []
                sent = [(key, pool.submit(key, known), outer) for key, known, outer in waiting]
            if self._starting == generation:
                self._starting = 0
        if spare is not None:
            spare.close()
        for key, inner, outer in sent:
            self._chain(key, inner, outer)

    @property
    def worker_pid(self) -> int | None:
        """Return the worker process's id (None before it starts, and after :meth:`close`)."""
        pool = self._pool
        return None if pool is None else pool.pid

    def prepare_later(self, configurations: Callable[[], Iterable[tuple | None]]) -> None:
        """
        Queue the build of ``configurations()``: :meth:`prepare` each (params, geometry, noise).

        The sets are built there too (a subset's geometry costs ~0.1 ms, a 24-channel array's
        24 of them would cost the epoch that reconfigures). ``configurations()`` yields None
        where a piece of that work ends. Nothing runs now: :meth:`build_step` runs one piece,
        :meth:`wait` all of them. Background mode only.
        """
        if not self.background:
            return
        with self._lock:
            self._builds.append(iter(configurations()))
            self.builds_queued += 1

    def _build_later(self, fns: list, b: float, locked: bool = False) -> None:
        """Queue each ``fn(b)`` of ``fns`` as a build of one piece (not in builds_queued)."""
        def piece(fn: Callable[[float], None]) -> Iterator[None]:
            fn(b)
            yield from ()
        if not locked:
            with self._lock:
                self._build_later(fns, b, locked=True)
            return
        self._builds.extend(piece(fn) for fn in fns)

    def build_for(self, seconds: float) -> bool:
        """
        Run pieces of the builds queued for up to ``seconds`` (one at least); True if any is left.

        A look-up when none is queued. The time is checked after each piece: one may run over.
        """
        if not self._builds:
            return False
        end = time.perf_counter() + seconds
        while self.build_step():
            if time.perf_counter() >= end:
                return True
        return False

    def build_step(self) -> bool:
        """
        Run one piece of the oldest build queued (a look-up when none is); True if any is left.

        A piece runs to the build's next None (or one :meth:`prepare`). A build that raises is
        dropped: the Monitor builds that set in the epoch that needs it (inline).
        """
        if not self._builds:
            return False
        with self._building:
            with self._lock:
                if not self._builds:
                    return False
                build = self._builds[0]
            try:
                item = next(build)
                if item is not None:
                    self.prepare(*item)
            except Exception:  # noqa: BLE001 - StopIteration: done; else dropped (inline)
                with self._lock:
                    if self._builds and self._builds[0] is build:
                        self._builds.popleft()
                    return bool(self._builds)
            return True

    def wait(self, timeout: float | None = None) -> bool:
        """
        Run every build queued, then block until every queued design is done; False on timeout.

        The builds run on the caller's thread (tests, the bench).
        """
        done = -1
        while True:  # a prepare job queues more, a design back queues its detector's build
            while self.build_step():
                pass
            with self._lock:
                futures = list(self._queued.values())
                if len(futures) == done and not self._builds:
                    return True
            done = len(futures)
            for f in futures:
                try:
                    f.result(timeout)
                except TimeoutError:
                    return False
                except Exception:  # noqa: BLE001 - a failed design is the Monitor's to meet
                    pass

    @property
    def pending(self) -> int:
        """Designs queued and not done, and builds (prepare_later) not finished."""
        with self._lock:
            return sum(not f.done() for f in self._queued.values()) + len(self._builds)

    def close(self) -> None:
        """Stop the worker process (queued designs are dropped; on_designed for those done)."""
        self._announce()
        with self._lock:
            pool, self._pool = self._pool, None
            self._generation += 1  # a start under way ends its worker
            waiting, self._waiting = self._waiting, []
            self._builds.clear()
            self._on_exact.clear()
        for _, _, outer in waiting:
            outer.set_exception(RuntimeError('threshold design worker ended'))
        if pool is not None:
            pool.close()

    def _submit(self, key: DesignKey) -> None:
        with self._lock:
            if key in self._queued:
                return
            known = _roots_of(key, self._design_keys(key))
            self._queued[key] = outer = Future()
            if self._pool is None:  # sent when the worker has started
                self._waiting.append((key, known, outer))
                self._launch()
                return
            inner = self._pool.submit(key, known)
        self._chain(key, inner, outer)

    def _chain(self, key: DesignKey, inner: Future, outer: Future) -> None:
        """Take the worker's answer back into ``outer`` (outside ``_lock``: it may be done)."""
        inner.add_done_callback(lambda f: self._done(key, f, outer))

    def _done(self, key: DesignKey, inner: Future, outer: Future) -> None:
        """Take a design back from the worker: its B and roots here, then ``on_designed``."""
        try:
            b, roots = inner.result()
        except BaseException as e:  # noqa: BLE001 - the Monitor meets it itself (bound in force)
            with self._lock:
                self._on_exact.pop(key, None)
                outer.set_exception(e)
            return
        for root_key, root in roots.items():
            th.KNOWN_ROOTS.setdefault(root_key, root)
        self._record(key, b, announce=False)
        with self._lock:
            # the detectors for this B queued before the design shows done (wait() then finds
            # them); under the lock when_known registers under (none is lost between)
            self._build_later(self._on_exact.pop(key, []), b, locked=True)
            outer.set_result(b)
            # the batch done (no design left queued): one on_designed for all
            left = any(not f.done() for f in self._queued.values())
        if not left:
            self._announce()

    def _design(self, key: DesignKey) -> float:
        """Design ``key`` in this process (the waiting mode)."""
        b = th.design_b(*_args(key), method='arl')
        self._record(key, b)
        return b

    def _record(self, key: DesignKey, b: float, announce: bool = True) -> None:
        self._exact[key] = b
        self.designed += 1
        self._unannounced += 1
        if announce:
            self._announce()

    def _announce(self) -> None:
        """
        Run ``on_designed`` for the designs recorded since its last run.

        In the background mode once per batch (no design left queued), not per design: the
        node saves the threshold cache there, 3-18 ms of CPU per save (50-2000 roots), in the
        node's process, and a calibration's end queues a dozen designs.
        """
        if not self._unannounced:
            return
        self._unannounced = 0
        if self.on_designed is not None:
            try:
                self.on_designed()
            except Exception:  # noqa: BLE001 - saving the roots is best effort
                pass


#: the offline default: every design computed when needed (deterministic results)
WAITING = ThresholdDesigner(background=False)
