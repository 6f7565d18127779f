"""
Where the node's time goes between an isolation's deciding sample and its event (a profile).

``python scripts/trace_isolation_path.py [--seconds S] [--load N]`` runs bench.load.run_load
(1 kHz, six gyros, two 10 sigma faults, cold threshold cache, an event log) with the node
started as ``scripts/trace_isolation_path.py --node ...``: fdi_node with timestamps
(CLOCK_MONOTONIC, the bench's perf_counter) and the input thread's CPU time at each step of
the path (Monitor epoch, decision, event record, publish, reconfiguration). It prints, per
isolation, each step's wall time after the deciding sample's publication and the input
thread's CPU from the start of the deciding epoch; then a table of the CPU figures, which hold
on a shared machine where the wall times do not. A profile, not a test or a bench figure.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

OUT = 'TRACE_ISOLATION_OUT'


def _node(argv: list[str]) -> None:
    """Run fdi_node with the steps of the isolation path timed (the child process)."""
    import atexit

    from redundant_imu_fdi import session as s_mod
    from redundant_imu_fdi.core import event_log as log_mod
    from redundant_imu_fdi.core import monitor as core_mod
    from redundant_imu_fdi.fast import monitor as fast_mod
    from redundant_imu_fdi.ros import fdi_node as node_mod

    now, cpu = time.perf_counter_ns, time.thread_time_ns
    epochs: list[tuple[int, int]] = []  # (wall, CPU) at each gyro Monitor epoch
    isolations: list[dict] = []

    def step(label: str) -> None:
        if isolations:
            isolations[-1]['steps'].append((label, now(), cpu()))

    def timed(cls, name: str, label: str) -> None:
        real = getattr(cls, name)

        def run(self, *a, **k):
            step(label)
            try:
                return real(self, *a, **k)
            finally:
                step(label + ' end')
        setattr(cls, name, run)

    real_update = fast_mod.FastMonitor.update

    def update(self, *a, **k):
        epochs.append((now(), cpu()))
        return real_update(self, *a, **k)
    fast_mod.FastMonitor.update = update

    real_hook = s_mod.FdiSession._isolated_now

    def hook(self, events):
        if not hasattr(self.outputs, 'traced'):  # the node's publish of an event, timed
            publish = self.outputs.event

            def event(ev):
                step('publish')
                try:
                    return publish(ev)
                finally:
                    step('publish end')
            self.outputs.event, self.outputs.traced = event, True
        if self._live and events:
            isolations.append({'stamp': events[0].stamp, 'epoch': len(epochs) - 1,
                               'steps': [('on_isolated', now(), cpu())]})
        return real_hook(self, events)
    s_mod.FdiSession._isolated_now = hook
    timed(log_mod.EventLog, 'append', 'event log record')
    timed(core_mod.Monitor, '_configure', 'reconfiguration')

    def dump() -> None:
        with open(os.environ[OUT], 'w') as f:
            json.dump({'epochs': epochs, 'isolations': isolations}, f)
    atexit.register(dump)
    sys.argv = ['fdi_node', *argv]
    node_mod.main()


def _drive(seconds: float, load: int) -> int:
    """Run the bench's load generator against the traced node and print the path."""
    import numpy as np

    from redundant_imu_fdi import dds_loopback

    dds_loopback.apply(os.environ)
    from redundant_imu_fdi.bench import load as load_mod
    from redundant_imu_fdi.ros import fast_io

    trace = tempfile.NamedTemporaryFile(prefix='trace_isolation_', suffix='.json', delete=False)
    trace.close()
    os.environ[OUT] = trace.name
    real_command = load_mod.node_command

    def command(kind, *a, **k):
        cmd = real_command(kind, *a, **k)
        return [sys.executable, os.path.abspath(__file__), '--node', *cmd[1:]] if kind == 'fdi' \
            else cmd
    load_mod.node_command = command
    received: list[int] = []  # the bench's reception of each event (perf_counter ns)
    real_subscribe = fast_io.InputLoop.subscribe

    def subscribe(self, msgtype, topic, callback, qos, raw=True):
        if topic.endswith('isolation_events'):
            def on_event(msg, inner=callback):
                received.append(time.perf_counter_ns())
                inner(msg)
            return real_subscribe(self, msgtype, topic, on_event, qos, raw)
        return real_subscribe(self, msgtype, topic, callback, qos, raw)
    fast_io.InputLoop.subscribe = subscribe
    faults = ((1, seconds * 0.25, 10.0), (4, seconds * 0.6, 10.0))
    with tempfile.TemporaryDirectory(prefix='trace_isolation_cache_') as cache:
        r = load_mod.run_load('fdi', 1000.0, seconds, warmup=3.0, calibration_time=1.0,
                              faults=faults, cache_dir=cache, competing_load=load,
                              event_log=os.path.join(cache, 'events.jsonl'))
    time.sleep(0.5)
    with open(trace.name) as f:
        doc = json.load(f)
    os.unlink(trace.name)
    epoch_cpu = np.diff(np.array([c for _, c in doc['epochs']], dtype=float)) / 1e6
    print(f'1 kHz, {seconds:g} s, competing_load={load}, 1-min load average '
          f'{os.getloadavg()[0]:.1f}: dropped {r.dropped_sets} of {r.published_sets}, latency '
          f'p50 {r.latency_p50_ms:.2f} ms, max {r.latency_max_ms:.1f} ms')
    rows = []
    for iso, got, t_recv in zip(r.isolations, doc['isolations'], received):
        t_pub = t_recv - iso['event_latency_ms'] * 1e6  # the deciding sample's publication
        j = got['epoch']
        w0, c0 = doc['epochs'][j]
        print(f"\nisolation of gyro index {iso['sensor_index']} (B {iso['threshold_source']}): "
              f"event received {iso['event_latency_ms']:.2f} ms after the deciding sample")
        print(f'  {"deciding epoch starts":28s} {(w0 - t_pub) / 1e6:9.3f} ms   CPU {0.0:7.3f} ms')
        for label, w, c in got['steps']:
            print(f'  {label:28s} {(w - t_pub) / 1e6:9.3f} ms   CPU {(c - c0) / 1e6:7.3f} ms')
        steps = {label: c for label, _, c in got['steps']}
        base = float(np.median(epoch_cpu[max(0, j - 600):max(1, j - 100)]))
        rows.append((iso['sensor_index'], (steps['publish end'] - c0) / 1e6,
                     (steps['reconfiguration end'] - steps['reconfiguration']) / 1e6,
                     epoch_cpu[j], epoch_cpu[j + 1], base))
    print('\ngyro | input-thread CPU, deciding epoch start -> event published (ms) | '
          'reconfiguration (ms) | deciding epoch (ms) | next epoch (ms) | median epoch (ms)')
    for row in rows:
        print(' | '.join(str(v) if isinstance(v, int) else f'{v:.3f}' for v in row))
    return 0


def main() -> int:
    """Drive the bench and print the path; ``--node ARGS``: be the traced node."""
    if len(sys.argv) > 1 and sys.argv[1] == '--node':
        _node(sys.argv[2:])
        return 0
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=8.0, help='measured window, s')
    ap.add_argument('--load', type=int, default=0, help='busy-loop cores beside the node')
    args = ap.parse_args()
    return _drive(args.seconds, args.load)


if __name__ == '__main__':
    sys.exit(main())
