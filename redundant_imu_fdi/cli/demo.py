"""
`make demo`: the node isolates a biased gyro in a replayed bag.

Starts ``fdi_node`` as its own process (the console entry point, loopback DDS), records
its outputs (~/fused_imu, ~/health, ~/isolation_events, ~/calibration, /diagnostics) to
``out/demo/fdi_output.mcap``, replays ``bags/bias_fault.mcap`` into it (recorded timing
unless ``--rate``), then prints the isolation event(s), the final diagnostics per gyro
and where the recorded bag is. Exit 0 when the node ran and the bag was written.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import threading
import time

from .. import dds_loopback
from ..interface import NODE_NAME, node_namespace, output_topics

ROOT = Path(__file__).resolve().parents[2]
NODE = node_namespace(NODE_NAME)
LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
OUTPUTS = output_topics()  # the node's outputs (gyros: the demo bag has no accelerometers)


def loopback_env() -> None:
    """DDS on 127.0.0.1 only (dds_loopback), own domain unless one is set."""
    dds_loopback.apply(os.environ)


def node_executable() -> str:
    exe = Path(sys.executable).parent / 'fdi_node'
    return str(exe) if exe.exists() else shutil.which('fdi_node') or 'fdi_node'


def event_line(sensor: str, t: float, onset: float, reason: str, llr: float, threshold: float,
               active: list[str], capability: str, test: str = '') -> str:
    """
    Return the demo's line for one isolation event (times in s since the bag's start).

    ``test``: the event's deciding test ("sample" or "block"), whose statistic and threshold
    llr and threshold are. The README quotes the line; test/test_readme_figures.py checks the
    quote against this line of the same pipeline run offline.
    """
    which = f' ({test} test)' if test else ''
    return (f"  {sensor or '(not isolable)'}: isolated at t = {t:.3f} s, reason {reason}{which}, "
            f'llr {llr:.2f} vs threshold {threshold:.2f}, estimated onset t = {onset:.3f} s '
            f"(decided {t - onset:.3f} s after it); still active: {', '.join(active)} "
            f'({capability})')


def _arguments(argv: list[str] | None) -> argparse.Namespace:
    """Return the command line read (--bag, --rate, --out)."""
    p = argparse.ArgumentParser(prog='demo', description=__doc__.strip().splitlines()[0])
    p.add_argument('--bag', type=Path, default=ROOT / 'bags' / 'bias_fault.mcap')
    p.add_argument('--rate', type=float, default=1.0, help='replay rate (1 = recorded timing)')
    p.add_argument('--out', type=Path, default=ROOT / 'out' / 'demo')
    return p.parse_args(argv)


def _demo_params(out: Path) -> tuple[Path, Path]:
    """
    Write the demo's parameter file over the project's; return (it, the event log's path).

    A fresh event log and calibration file in ``out``: each demo calibrates, then stores it there.
    """
    import yaml

    events_log = out / 'events.jsonl'
    events_log.unlink(missing_ok=True)
    calibration = out / 'calibration.yaml'  # each demo calibrates, then stores it here
    calibration.unlink(missing_ok=True)
    params = out / 'demo_params.yaml'
    params.write_text(
        yaml.safe_dump(
            {
                '/**': {
                    'ros__parameters': {
                        'event_log': str(events_log),
                        'calibration_file': str(calibration),
                        'input_qos': 'reliable',
                        'stale_timeout': 5.0,
                    }
                }
            }
        )
    )
    return params, events_log


def _start_node(params: Path, node_log: Path) -> subprocess.Popen:
    """Start fdi_node as its own process (own session), its output into ``node_log``."""
    with open(node_log, 'wb') as log:
        return subprocess.Popen(
            [
                node_executable(),
                '--ros-args',
                '--params-file',
                str(ROOT / 'config' / 'redundant_imu_fdi.yaml'),
                '--params-file',
                str(params),
            ],
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )


def _node_up(node, proc: subprocess.Popen, node_log: Path) -> bool:
    """Spin until the node publishes ~/health (30 s); False, its log printed, if it does not."""
    import rclpy

    deadline = time.monotonic() + 30.0
    while node.count_publishers(f'{NODE}/health') < 1:
        if proc.poll() is not None or time.monotonic() > deadline:
            print(f'demo: fdi_node did not come up:\n{node_log.read_text()}', file=sys.stderr)
            return False
        rclpy.spin_once(node, timeout_sec=0.1)
    return True


def _play(node, bag: Path, rate: float) -> None:
    """Replay the bag's gyros into the node at ``rate``, then spin 1.5 s for its last outputs."""
    import rclpy

    from ..bag.player import BagPlayer

    player = BagPlayer(bag, node=node, rate=rate, qos='reliable',
                       topics=[f'/gyros/gyro_{i}' for i in range(1, 7)], wait_subscribers=1)
    duration = player.stats.bag_duration
    print(f'demo: replaying {bag.name} ({duration:.0f} s) at rate {rate:g}', flush=True)
    thread = threading.Thread(target=player.play, daemon=True)
    thread.start()
    while thread.is_alive():
        rclpy.spin_once(node, timeout_sec=0.05)
    settle = time.monotonic() + 1.5  # last epochs, one periodic /diagnostics
    while time.monotonic() < settle:
        rclpy.spin_once(node, timeout_sec=0.05)
    player.close()


def _bag_start(bag: Path) -> float:
    """Return the bag's first stamp: the origin of the printed times (a default if unread)."""
    t0 = 1700000000.0
    try:
        from ..bag.reader import read_info

        t0 = float((read_info(bag) or {}).get('stamp0', t0))
    except Exception:  # noqa: BLE001 - only the "time since start" origin
        pass
    return t0


def _print_outcome(events: list, diags: list, t0: float) -> None:
    """Print one line per isolation event, then the last /diagnostics status per name."""
    from ..ros.conversions import stamp_to_sec

    print()
    print(f'Isolation events ({len(events)}):')
    for e in events:
        print(event_line(e.sensor_name, stamp_to_sec(e.header.stamp) - t0,
                         stamp_to_sec(e.onset) - t0, e.reason_text, e.llr, e.threshold,
                         e.active_sensors, e.capability_text, e.test))
    if not events:
        print('  none')
    print('\nFinal diagnostics:')
    for s in (diags[-1].status if diags else []):
        print(f'  {s.name:<32} {LEVELS.get(s.level[0], s.level[0]):<6} {s.message}')


def _stop_node(proc: subprocess.Popen) -> None:
    """Stop the node as Ctrl-C would (SIGINT), killed if it has not exited after 10 s."""
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()


def main(argv: list[str] | None = None) -> int:
    """Run the demo: node up, bag replayed, outputs recorded, the outcome printed (0: done)."""
    args = _arguments(argv)
    loopback_env()

    import rclpy

    from ..bag.recorder import BagRecorder
    from redundant_imu_fdi_msgs.msg import IsolationEvent
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    params, events_log = _demo_params(out)
    node_log = out / 'fdi_node.log'
    print(
        f"demo: starting fdi_node (log {node_log}), domain {os.environ['ROS_DOMAIN_ID']}",
        flush=True,
    )
    proc = _start_node(params, node_log)
    rclpy.init()
    node = rclpy.create_node('fdi_demo')
    events, diags = [], []
    latched = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(IsolationEvent, f'{NODE}/isolation_events', events.append, latched)
    node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 100)
    recorder = BagRecorder(
        out / 'fdi_output.mcap', list(OUTPUTS), types=OUTPUTS, node=node, overwrite=True
    )
    rc = 1
    try:
        if not _node_up(node, proc, node_log):
            return 1
        recorder.start()
        _play(node, args.bag, args.rate)
        bag_path = recorder.stop()
        _print_outcome(events, diags, _bag_start(args.bag))
        print(f'\nRecorded node outputs: {bag_path}  ({recorder.summary()})')
        print(f'Event log: {events_log}')
        rc = 0 if diags and bag_path.exists() else 1
    finally:
        if recorder._bag is not None:
            recorder.stop()
        _stop_node(proc)
        node.destroy_node()
        rclpy.shutdown()
    return rc


if __name__ == '__main__':
    sys.exit(main())
