"""
Helpers for tests over DDS (loopback only, this run's ROS_DOMAIN_ID; see conftest.py).

    from ros_helpers import ros_env, start_process, spin_until

Fixtures (conftest.py makes them available to every test module): `ros_node` (an rclpy node on
the process-wide context, destroyed after the test) and `ros_processes` (everything
start_process() launched during the test is stopped at teardown, output kept in
tmp_path). rclpy is initialised once per test process (ensure_rclpy) and shut down at
exit; do not call rclpy.shutdown() in a test.
"""
from __future__ import annotations

import atexit
from collections.abc import Callable, Sequence
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import pytest
from redundant_imu_fdi import dds_loopback

ROOT = Path(__file__).resolve().parents[1]
PREFIX = Path(sys.prefix)  # the venv: a ROS prefix (lib/, share/, bin/)
BIN = Path(sys.executable).parent

_live: list['RosProcess'] = []
#: Node id of the running test when conftest classified it neither dds nor slow: it must not
#: start rclpy or a process (conftest.py's layers).
UNIT_TEST: str | None = None


def _refuse_in_unit_test(what: str) -> None:
    if UNIT_TEST is not None:
        raise RuntimeError(
            f'{UNIT_TEST} {what}, but test/conftest.py classified it unit: it does not reach '
            'ros_node / ros_processes / ensure_rclpy / start_process / ros_env through its '
            'fixtures or the functions of the test modules it names; call one of them by its '
            'name or add the test to conftest.SLOW')


_homes: list[str] = []


def fresh_home() -> str:
    """
    Return an empty HOME of its own (removed at exit).

    A node's default files under ~/.ros (calibration_file, event_log) never come from or go to the
    user's home, nor pass from one test's node to the next (a stored calibration would skip its
    calibration).
    """
    if not _homes:
        _homes.append(tempfile.mkdtemp(prefix='fdi_test_homes_'))
        atexit.register(shutil.rmtree, _homes[0], True)
    return tempfile.mkdtemp(prefix='home_', dir=_homes[0])


def ros_env(**overrides: str) -> dict[str, str]:
    """
    Environment for a ROS subprocess.

    Loopback Fast DDS profile, rmw_fastrtps_cpp, this test run's ROS_DOMAIN_ID, the venv as
    AMENT_PREFIX_PATH and first on PATH, unbuffered Python output, a fresh HOME
    (:func:`fresh_home`). Keyword arguments override (e.g. ROS_DOMAIN_ID="7").
    """
    _refuse_in_unit_test('makes a ROS process environment')
    env = dds_loopback.apply(dict(os.environ))
    env.update(
        AMENT_PREFIX_PATH=env.get('AMENT_PREFIX_PATH') or str(PREFIX),
        PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",
        PYTHONUNBUFFERED='1',
        HOME=fresh_home(),
    )
    env.update(overrides)
    return env


def script(name: str) -> str:
    """Path of a console script of the venv (fdi_node, bag_play, bag_record, ...)."""
    return str(BIN / name)


class RosProcess:
    """
    A subprocess with stdout+stderr in `log_path`.

    stop() ends it (SIGINT, then SIGTERM, then SIGKILL) and returns its exit code.
    """

    def __init__(
        self, args: Sequence[str], log_path: Path, env: dict[str, str], cwd: Path
    ) -> None:
        self.args = [str(a) for a in args]
        self.log_path = Path(log_path)
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log = self.log_path.open('wb')
        self.popen = subprocess.Popen(
            self.args,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
            cwd=cwd,
            start_new_session=True,
        )
        _live.append(self)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def poll(self) -> int | None:
        return self.popen.poll()

    def output(self) -> str:
        """Everything the process wrote so far."""
        self._log.flush()
        return self.log_path.read_text(errors='replace')

    def wait(self, timeout: float) -> int:
        """Exit code; raises subprocess.TimeoutExpired (the process keeps running)."""
        return self.popen.wait(timeout)

    def signal(self, sig: int) -> None:
        if self.popen.poll() is None:
            self.popen.send_signal(sig)

    def stop(self, timeout: float = 5.0) -> int:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.popen.poll() is not None:
                break
            self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                continue
        code = self.popen.wait()
        self._log.close()
        if self in _live:
            _live.remove(self)
        return code

    def __repr__(self) -> str:
        return f'RosProcess(pid={self.pid}, args={self.args[:3]}..., log={self.log_path})'


def start_process(
    args: Sequence[str],
    log_path: str | Path | None = None,
    env: dict[str, str] | None = None,
    cwd: str | Path = ROOT,
    **env_overrides: str,
) -> RosProcess:
    """
    Start `args` with ros_env() (plus env_overrides, or `env` as given).

    Output goes to `log_path` (default: ROS_LOG_DIR/test_processes/<name>-<time>.log). The
    process is stopped by the `ros_processes` fixture or, at the latest, when pytest exits.
    """
    _refuse_in_unit_test(f'starts {Path(str(args[0])).name}')
    if log_path is None:
        name = Path(str(args[0])).name
        log_path = Path(os.environ.get('ROS_LOG_DIR', ROOT / '.ros_log')) / 'test_processes' / \
            f'{name}-{os.getpid()}-{time.monotonic_ns()}.log'
    return RosProcess(
        args, Path(log_path), env if env is not None else ros_env(**env_overrides), Path(cwd)
    )


@atexit.register
def _stop_all() -> None:
    for proc in list(_live):
        proc.stop(timeout=2.0)


def ensure_rclpy() -> None:
    """rclpy.init() once for this process (shut down at exit)."""
    _refuse_in_unit_test('initialises rclpy')
    import rclpy

    if not rclpy.ok():
        rclpy.init()
        atexit.register(lambda: rclpy.ok() and rclpy.shutdown())


def spin_until(node, predicate: Callable[[], bool], timeout: float, period: float = 0.02) -> bool:
    """Spin `node` until predicate() is true (True) or `timeout` s pass (False)."""
    import rclpy

    deadline = time.monotonic() + timeout
    while True:
        if predicate():
            return True
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return bool(predicate())
        rclpy.spin_once(node, timeout_sec=min(period, remaining))


def _wait(condition: Callable[[], bool], timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.01)
    return True


def wait_for_subscribers(publisher, n: int = 1, timeout: float = 10.0) -> bool:
    """Return True once `publisher` has at least n matched subscriptions."""
    return _wait(lambda: publisher.get_subscription_count() >= n, timeout)


def wait_for_publishers(node, topic: str, timeout: float = 10.0, n: int = 1) -> bool:
    """Return True once the graph shows at least n publishers on `topic` (fully qualified)."""
    return _wait(lambda: node.count_publishers(topic) >= n, timeout)


@pytest.fixture
def ros_node(request):
    """Yield a fresh rclpy node (name from the test) on the process-wide context."""
    import rclpy

    ensure_rclpy()
    name = 'test_' + ''.join(c if c.isalnum() else '_' for c in request.node.name)[:50]
    node = rclpy.create_node(name)
    yield node
    node.destroy_node()


@pytest.fixture
def ros_processes(tmp_path):
    """start(args, **kw) -> RosProcess with its log in tmp_path; all stopped at teardown."""
    started: list[RosProcess] = []

    def start(args: Sequence[str], **kwargs) -> RosProcess:
        kwargs.setdefault('log_path', tmp_path / f'{Path(str(args[0])).name}-{len(started)}.log')
        proc = start_process(args, **kwargs)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        proc.stop()


def two_fault_bag(path: Path, seed: int = 2003) -> Path:
    """
    Write the two-fault bag of the in-process node tests (bag/synth.py) at ``path``.

    24 s at 50 Hz with the committed bags' motion, errors and noise (scripts/make_bags.py's seed):
    a 10-sigma bias on gyro_3 from 15 s (an sprt isolation) and gyro_5 silent from 20 s (a
    timeout isolation).
    """
    from redundant_imu_fdi.bag.synth import write_sim_bag
    from redundant_imu_fdi.core.geometry import Geometry
    from redundant_imu_fdi.sim import DEG_PER_HOUR, Fault, SmoothRandom, simulate

    res = simulate(Geometry.dodecahedron(), 24.0, sample_rate=50.0,
                   trajectory=SmoothRandom(seed=seed), noise_std=DEG_PER_HOUR, errors='table1',
                   seed=seed,
                   faults=(Fault(2, 'bias', 15.0, 10.0), Fault(4, 'dropout', 20.0)))
    return write_sim_bag(path, res)


def wait_until(cond: Callable[[], bool], timeout: float, period: float = 0.02) -> bool:
    """Poll ``cond`` every ``period`` s (its own thread spins, not this one); False at timeout."""
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            return False
        time.sleep(period)
    return True
