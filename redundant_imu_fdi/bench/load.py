"""
DDS load benchmark: the FDI node (or the pass-through relay) under six Imu topics.

One process (this one) is both the load generator and the receiver, so publication and
reception times are read from the same clock (``time.perf_counter``): a side table maps
each sample-set's stamp to the moment its last (sixth) sample was handed to publish() (read
before the call: a reading after it can come later than the reply's when this thread is
preempted), and the latency of a ``~/fused_imu`` message is its reception time minus that
moment. That is
the delay the node adds to a complete set; a set the node emits on ``sync_wait`` with a
sample missing would be timed from the last publication too. Publication runs on the
main thread against absolute deadlines (k / rate from the start), not an rclpy timer, so
the offered rate does not sag under load; the receiver is the nodes' own input thread
(ros.fast_io.InputLoop), so it costs no executor either.

Both nodes run with the same arguments (topics, sample_rate, QoS), so the FDI's cost is
the ratio of the two figures measured in the same run, which holds on a noisy machine.

A vehicle computer is never idle: ``competing_load=n`` runs n busy-loop
processes (one core each) from before the node starts to the end of the run, started and
stopped by run_load itself (each also ends on its own after a bound). With the FDI node
the receiver also reads its /diagnostics, so the sets the node itself counted as dropped
(incomplete_sets + missing_sets over the measured window) stand beside the sets the
receiver never saw.

Faults (``faults``: gyro, onset s into the measured window, bias in noise sigmas): the receiver
also takes the node's ~/isolation_events; each isolation's event latency is its reception
time minus the publication of the deciding sample (the event's stamp is that set's), and the
fused-rate latency over the isolation is the largest of the sets from the deciding sample to
ISOLATION_WINDOW s after it. ``cache_dir`` gives the node its own threshold cache
(XDG_CACHE_HOME): an empty directory is a cold cache, every design computed in that run.
"""
from __future__ import annotations

from contextlib import contextmanager, ExitStack
from dataclasses import asdict, dataclass, field, replace
import os
from pathlib import Path
import struct
import subprocess
import sys
import threading
import time
from typing import Any

import numpy as np

from ..interface import NODE_NAME

FDI_NODE = NODE_NAME
RELAY_NODE = 'bench_relay'
NOISE_STD = 4.8481e-6  # rad/s, the node's default noise_std (1 deg/h)
#: s after an isolation's deciding sample over which its fused-rate latency is taken
ISOLATION_WINDOW = 1.0


@dataclass
class LoadResult:
    node: str  # "fdi" | "relay"
    rate_hz: float
    duration_s: float  # measured window (after warm-up)
    published_sets: int
    received_sets: int
    dropped_sets: int  # sets of the window with no fused output
    latency_p50_ms: float
    latency_p99_ms: float
    latency_max_ms: float
    cpu_share: float  # node's CPU time / wall time over the window (1.0 = one core)
    load_cpu_share: float  # this process's (generator + receiver) CPU share, same window
    rss_start_mb: float
    rss_end_mb: float
    command: str
    segments: int = 1  # runs pooled into this result (pooled)
    competing_load: int = 0  # busy-loop processes (cores) running beside the node
    competing_load_share: float = 0.0  # their CPU share over the window (1.0 = one core)
    node_incomplete_sets: int | None = None  # fdi: its diagnostics' counts over the window
    node_missing_sets: int | None = None
    #: faults: per isolation event received, in order: sensor_index, reason, threshold_source,
    #: deciding-sample offset in the window (s), event latency (ms), fused latency max over
    #: ISOLATION_WINDOW (ms), the deciding set's fused-rate latency (ms)
    isolations: list[dict] = field(default_factory=list)
    latencies_ms: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)

    def as_dict(self) -> dict:
        d = asdict(self)
        del d['latencies_ms']
        return d


def _percentiles(lat_ms: np.ndarray) -> tuple[float, float, float]:
    if not lat_ms.size:
        return (float('nan'),) * 3
    return float(np.percentile(lat_ms, 50)), float(np.percentile(lat_ms, 99)), float(lat_ms.max())


def pooled(results: list[LoadResult]) -> LoadResult:
    """
    One result of several runs of the same node and rate.

    Counts and latencies pooled, CPU shares time-weighted, RSS from the first run's start to the
    last run's end.
    """
    w = np.array([r.duration_s for r in results])
    lat = np.concatenate([r.latencies_ms for r in results])
    p50, p99, mx = _percentiles(lat)

    def total(name: str) -> int | None:
        vals = [getattr(r, name) for r in results]
        return None if any(v is None for v in vals) else sum(vals)

    return replace(
        results[0],
        duration_s=float(w.sum()),
        published_sets=sum(r.published_sets for r in results),
        received_sets=sum(r.received_sets for r in results),
        dropped_sets=sum(r.dropped_sets for r in results),
        latency_p50_ms=p50,
        latency_p99_ms=p99,
        latency_max_ms=mx,
        cpu_share=float(np.average([r.cpu_share for r in results], weights=w)),
        load_cpu_share=float(np.average([r.load_cpu_share for r in results], weights=w)),
        rss_end_mb=results[-1].rss_end_mb,
        segments=sum(r.segments for r in results),
        latencies_ms=lat,
        competing_load_share=float(
            np.average([r.competing_load_share for r in results], weights=w)
        ),
        node_incomplete_sets=total('node_incomplete_sets'),
        node_missing_sets=total('node_missing_sets'),
    )


def run_abba(rate: float, duration: float, **kwargs) -> dict[str, LoadResult]:
    """
    Run FDI and relay at ``rate``, ``duration`` s each, in four half-length runs (ABBA).

    The runs are ordered fdi, relay, relay, fdi and pooled per node: a slow drift of the
    machine's load (other jobs, thermal) then weighs on both nodes alike, and their ratio holds.
    """
    runs: dict[str, list[LoadResult]] = {'fdi': [], 'relay': []}
    for kind in ('fdi', 'relay', 'relay', 'fdi'):
        runs[kind].append(run_load(kind, rate, duration / 2.0, **kwargs))
    return {kind: pooled(rs) for kind, rs in runs.items()}


#: A busy loop that ends by itself at a deadline (argv[1], monotonic s): the competing load.
_BUSY = """import sys, time
end = float(sys.argv[1])
x = 0
while time.monotonic() < end:
    for _ in range(20000):
        x += 1
"""


@contextmanager
def cpu_load(cores: int, max_s: float):
    """
    ``cores`` busy-loop processes (one core each), for at most ``max_s`` s.

    Stopped on exit (SIGTERM, then SIGKILL). Yields their psutil.Process objects.
    """
    import psutil

    deadline = time.monotonic() + max_s
    # a session of its own, as another program on the vehicle: with the kernel's autogroup
    # scheduling it would otherwise share the bench's group and starve the load generator
    procs = [
        subprocess.Popen(
            [sys.executable, '-c', _BUSY, repr(deadline)],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        for _ in range(cores)
    ]
    try:
        yield [psutil.Process(p.pid) for p in procs]
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def _cpu_s(procs) -> float:
    try:
        return sum(sum(p.cpu_times()[:2]) for p in procs)
    except Exception:  # noqa: BLE001 - a process gone
        return float('nan')


def node_command(kind: str, rate: float, calibration_time: float,
                 event_log: str = '') -> list[str]:
    """Console script of the node with the benchmark's parameters (``event_log``: '' = off)."""
    exe = Path(sys.executable).parent / ('fdi_node' if kind == 'fdi' else 'relay_node')
    args = [str(exe), '--ros-args', '-p', f'sample_rate:={float(rate)}']
    if kind == 'fdi':
        log = f'event_log:={event_log}' if event_log else "event_log:=''"
        args += ['-p', f'calibration_time:={float(calibration_time)}', '-p', log,
                 '-p', "calibration_file:=''"]
    else:
        args += ['-r', f'__node:={RELAY_NODE}']
    return args


def _fused_topic(kind: str) -> str:
    return f"/{FDI_NODE if kind == 'fdi' else RELAY_NODE}/fused_imu"


def _rss_mb(proc) -> float:
    try:
        return proc.memory_info().rss / 2**20
    except Exception:  # process gone
        return float('nan')


def run_load(kind: str, rate: float, duration: float, warmup: float = 5.0,
             calibration_time: float = 3.0, settle: float = 1.0, seed: int = 0,
             start_timeout: float = 30.0, competing_load: int = 0,
             faults: tuple[tuple[int, float, float], ...] = (),
             cache_dir: str | None = None, event_log: str = '') -> LoadResult:
    """
    Start the node, offer ``warmup + duration`` s of six topics at ``rate``, measure.

    The window measured is the one after the warm-up (the FDI node is past calibration by
    then); ``competing_load`` busy-loop processes run from before the node starts to the end;
    ``faults`` and ``cache_dir`` as the module docstring says; ``event_log``: the node's event
    log file ('' = off), so an isolation's latency includes writing its record.
    """
    import psutil
    import rclpy

    cmd = node_command(kind, rate, calibration_time, event_log if kind == 'fdi' else '')
    stack = ExitStack()  # the competing load: bounded, and stopped in the finally below
    load = (
        stack.enter_context(
            cpu_load(competing_load, start_timeout + warmup + duration + settle + 30.0)
        )
        if competing_load
        else []
    )
    log = open(os.environ.get('LOAD_NODE_LOG', os.devnull), 'wb')
    env = dict(os.environ, XDG_CACHE_HOME=cache_dir) if cache_dir else None
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                            env=env)
    own_init = not rclpy.ok()
    if own_init:
        rclpy.init()
    side = _Receiver(kind, rate, bool(faults))
    try:
        _wait_for_node(proc, cmd, side, kind, start_timeout)
        time.sleep(0.5)  # let discovery settle both ways
        n_warm = int(round(warmup * rate))
        n = n_warm + int(round(duration * rate))
        values = np.random.default_rng(seed).standard_normal((n, 6)) * NOISE_STD
        for gyro, onset, size in faults:  # a bias from onset s into the window on
            values[n_warm + int(round(onset * rate)):, gyro] += size * NOISE_STD
        offered = _offer(side.templates(), values, rate, n_warm, psutil.Process(proc.pid),
                         load)
        time.sleep(settle)
        if kind == 'fdi':  # the node's counts after the window: its next /diagnostics
            side.wait_for_counts(offered.cpu['end'][0], 3.0)
    finally:
        side.close()
        if own_init:
            rclpy.shutdown()
        _stop(proc)
        log.close()
        stack.close()
    return _result(kind, rate, duration, cmd, side, offered, n_warm, competing_load, load)


class _Receiver:
    """
    The generator's publishers and the receiver: ~/fused_imu (raw), /diagnostics, the events.

    Each fused rate is kept as (stamp ns, perf_counter at reception); with the FDI node the
    gyro set's counts (perf_counter, incomplete_sets, missing_sets) from /diagnostics and, with
    faults, each isolation event (perf_counter, stamp ns, index, reason, threshold source).
    """

    def __init__(self, kind: str, rate: float, faults: bool) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import Imu

        from ..ros.fast_io import InputLoop, tune_interpreter
        from ..ros.inputs import input_qos

        self.node = rclpy.create_node(f'bench_load_{kind}_{int(rate)}')
        self.pubs = [
            self.node.create_publisher(Imu, f'/gyros/gyro_{i + 1}', qos_profile_sensor_data)
            for i in range(6)
        ]
        self.received: list[tuple[int, float]] = []
        self.counted: list[tuple[float, int, int]] = []
        self.events: list[tuple[float, int, int, str, str]] = []
        # the nodes' own input thread and QoS (QUEUE_SECONDS deep): the receiver is as lean as
        # their inputs, and a stall of this process is not counted as the node's drop
        self.loop = InputLoop(self.node, threading.Lock())
        self.loop.subscribe(Imu, _fused_topic(kind), self._on_fused,
                            input_qos('sensor_data', rate), raw=True)
        if kind == 'fdi':
            self.loop.subscribe(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10,
                                raw=False)
        if kind == 'fdi' and faults:
            from redundant_imu_fdi_msgs.msg import IsolationEvent

            self.loop.subscribe(IsolationEvent, f'/{FDI_NODE}/isolation_events',
                                self._on_event, 10, raw=False)
        tune_interpreter()  # this process is the receiver's executable: the nodes' settings
        self.loop.start()

    # raw receive: the stamp at its CDR offset (bytes 4..12), no message object; the
    # generator and the receiver share the 2 cores with the node, so both stay cheap
    _stamp_of = struct.Struct('<iI').unpack_from

    def _on_fused(self, data: bytes) -> None:
        t = time.perf_counter()
        sec, nsec = self._stamp_of(data, 4)
        self.received.append((sec * 1_000_000_000 + nsec, t))

    def _on_diagnostics(self, msg) -> None:
        for st in msg.status:
            if st.name == f'{FDI_NODE}: gyro set':
                v = {kv.key: kv.value for kv in st.values}
                if 'incomplete_sets' in v:
                    self.counted.append(
                        (time.perf_counter(), int(v['incomplete_sets']), int(v['missing_sets']))
                    )

    def _on_event(self, msg) -> None:
        self.events.append((time.perf_counter(),
                            msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                            int(msg.sensor_index), msg.reason_text, msg.threshold_source))

    def templates(self) -> list[tuple[bytearray, int, Any]]:
        """
        Return one CDR template per gyro (stamp and angular_velocity.x patched), its publish.

        Publish takes bytes: one copy per sample.
        """
        from rclpy.serialization import serialize_message
        from sensor_msgs.msg import Imu

        from ..bag.typestore import IMU, value_offset

        out = []
        for i, pub in enumerate(self.pubs):
            msg = Imu()
            msg.header.frame_id = f'gyro_{i + 1}'
            msg.orientation_covariance[0] = -1.0
            tpl = bytearray(serialize_message(msg))
            if not tpl[1] & 1:
                raise RuntimeError(
                    'big-endian CDR from rclpy: the load generator assumes little-endian'
                )
            out.append((tpl, value_offset(bytes(tpl), IMU), pub.publish))
        return out

    def wait_for_counts(self, after: float, timeout: float) -> None:
        """Wait (at most ``timeout`` s) for a /diagnostics count taken after ``after``."""
        t_wait = time.monotonic() + timeout
        while not (self.counted and self.counted[-1][0] > after) and time.monotonic() < t_wait:
            time.sleep(0.05)

    def close(self) -> None:
        self.loop.stop()
        self.node.destroy_node()


def _wait_for_node(proc, cmd: list[str], side: _Receiver, kind: str,
                   start_timeout: float) -> None:
    """Wait until the node subscribes to every gyro topic and publishes ~/fused_imu."""
    t_end = time.monotonic() + start_timeout
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            raise RuntimeError(f"{' '.join(cmd)} exited with {proc.returncode} at start")
        if (
            all(p.get_subscription_count() > 0 for p in side.pubs)
            and side.node.count_publishers(_fused_topic(kind)) > 0
        ):
            return
        time.sleep(0.1)
    raise RuntimeError(f"{' '.join(cmd)}: no subscription to /gyros/* within {start_timeout} s")


@dataclass
class _Offered:
    """What the generator published: per set its stamp and publication time, the CPU marks."""

    pub_time: np.ndarray  # perf_counter just before the set's last sample was published
    stamp_ns: np.ndarray
    wall0_ns: int
    period_ns: int
    #: 'start' / 'end' of the window: (perf_counter, node CPU s, node RSS MB, own CPU s);
    #: 'load_start' / 'load_end': the competing load's CPU s
    cpu: dict


def _offer(templates, values: np.ndarray, rate: float, n_warm: int, ps, load) -> _Offered:
    """Publish the (n, 6) ``values`` at ``rate`` against absolute deadlines (module docstring)."""
    import psutil

    me = psutil.Process()
    n = values.shape[0]
    pack_stamp, pack_d = struct.Struct('<iI').pack_into, struct.Struct('<d').pack_into
    pub_time = np.full(n, np.nan)
    stamp_ns = np.empty(n, dtype=np.int64)
    wall0_ns = time.time_ns()
    period_ns = int(round(1e9 / rate))
    cpu = {}

    def marks() -> tuple[float, float, float, float]:
        return (time.perf_counter(), sum(ps.cpu_times()[:2]), _rss_mb(ps),
                sum(me.cpu_times()[:2]))

    t0 = time.perf_counter()
    for k in range(n):
        if k == n_warm:
            cpu['start'] = marks()
            cpu['load_start'] = _cpu_s(load)
        deadline = t0 + k / rate
        delay = deadline - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        s = wall0_ns + k * period_ns
        stamp_ns[k] = s
        sec, nsec = divmod(s, 1_000_000_000)
        row = values[k].tolist()
        for (tpl, off, publish), v in zip(templates[:-1], row[:-1]):
            pack_stamp(tpl, 4, sec, nsec)
            pack_d(tpl, off, v)
            publish(bytes(tpl))
        tpl, off, publish = templates[-1]
        pack_stamp(tpl, 4, sec, nsec)
        pack_d(tpl, off, row[-1])
        data = bytes(tpl)
        # before the last publish(): the module docstring
        pub_time[k] = time.perf_counter()
        publish(data)
    cpu['end'] = marks()
    cpu['load_end'] = _cpu_s(load)
    return _Offered(pub_time, stamp_ns, wall0_ns, period_ns, cpu)


def _stop(proc) -> None:
    """Terminate the node (killed after 10 s)."""
    proc.terminate()
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _latencies(received, o: _Offered, n_warm: int) -> tuple[np.ndarray, np.ndarray, int]:
    """
    Return the window's latencies (ms), the latency per set index (NaN: not received), sets seen.

    The set's stamp is the mean of its members' stamps as float seconds (~0.2 us of rounding
    at epoch 1.7e9 s): matched to the nearest scheduled stamp.
    """
    n = o.stamp_ns.shape[0]
    lat = []
    seen = set()
    by_k = np.full(n, np.nan)
    for s, t in received:
        k = int(round((s - o.wall0_ns) / o.period_ns))
        if k < n_warm or k >= n or k in seen or abs(s - o.stamp_ns[k]) > o.period_ns // 4:
            continue
        seen.add(k)
        lat.append(t - o.pub_time[k])
        by_k[k] = lat[-1] * 1e3
    return np.asarray(lat) * 1e3, by_k, len(seen)


def _isolations(events, o: _Offered, by_k: np.ndarray, rate: float, n_warm: int) -> list[dict]:
    """Each isolation event: when, its latency, the fused-rate latency over ISOLATION_WINDOW."""
    n = o.stamp_ns.shape[0]
    out = []
    for t, s, index, reason, source in events:
        k = int(round((s - o.wall0_ns) / o.period_ns))
        if not 0 <= k < n:
            continue
        span = by_k[k:k + int(round(ISOLATION_WINDOW * rate)) + 1]
        out.append({
            'sensor_index': index, 'reason': reason, 'threshold_source': source,
            'at_s': (k - n_warm) / rate, 'event_latency_ms': (t - o.pub_time[k]) * 1e3,
            'fused_latency_max_ms': float(np.nanmax(span)) if np.isfinite(span).any()
            else float('nan'),
            # the deciding set's own fused rate: what the machine's queueing gave the data at
            # that moment (NaN if that set was not received)
            'deciding_set_latency_ms': float(by_k[k]),
        })
    return out


def _node_counts(counted, w0: float, w1: float) -> tuple[int | None, int | None]:
    """
    Return the node's own dropped-set counts over the window (None, None if unknown).

    From its last /diagnostics before the window (within one diagnostics_period) to its first
    after it.
    """
    before = [c for c in counted if c[0] <= w0]
    after = [c for c in counted if c[0] > w1]
    if not (before and after):
        return None, None
    return after[0][1] - before[-1][1], after[0][2] - before[-1][2]


def _result(kind: str, rate: float, duration: float, cmd: list[str], side: _Receiver,
            o: _Offered, n_warm: int, competing_load: int, load) -> LoadResult:
    """Return the LoadResult of a run from what it received and offered."""
    n = o.stamp_ns.shape[0]
    lat_ms, by_k, seen = _latencies(side.received, o, n_warm)
    (w0, c0, r0, o0), (w1, c1, r1, o1) = o.cpu['start'], o.cpu['end']
    p50, p99, mx = _percentiles(lat_ms)
    node_counts = _node_counts(side.counted, w0, w1)
    return LoadResult(
        node=kind,
        rate_hz=float(rate),
        duration_s=float(duration),
        published_sets=int(n - n_warm),
        received_sets=seen,
        dropped_sets=int(n - n_warm - seen),
        latency_p50_ms=p50,
        latency_p99_ms=p99,
        latency_max_ms=mx,
        cpu_share=float((c1 - c0) / (w1 - w0)),
        load_cpu_share=float((o1 - o0) / (w1 - w0)),
        rss_start_mb=float(r0),
        rss_end_mb=float(r1),
        command=' '.join(Path(cmd[0]).name if i == 0 else a for i, a in enumerate(cmd)),
        latencies_ms=lat_ms,
        competing_load=int(competing_load),
        competing_load_share=(
            float((o.cpu['load_end'] - o.cpu['load_start']) / (w1 - w0)) if load else 0.0
        ),
        node_incomplete_sets=node_counts[0],
        node_missing_sets=node_counts[1],
        isolations=_isolations(side.events, o, by_k, rate, n_warm),
    )
