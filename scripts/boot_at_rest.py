"""
Boot at rest, then motion: a bias after the learning, per seed, with and without block_time.

    python scripts/boot_at_rest.py [--case dodeca|imu4|flight] [--seeds 0-9]
        [--block-times 0,0.5] [--onset 200] [--after 10] [--size 10]
        [--tail-dof 3] [--burst-rate 0.5] [--set NAME=VALUE ...] [--fast]

Cases (each static for 60 s, so the calibration, 30 s by default, sees no motion):

- ``dodeca``: the node's defaults, the dodecahedron's 6 gyros at 50 Hz, 1 deg/h noise,
  Table 1 errors, then ``SmoothRandom`` turns (10 deg/s rms per axis); a bias of ``size``
  noise sigmas on gyro_3 from ``onset``.
- ``imu4``: 4 co-aligned 3-axis IMUs (the node's defaults but the axes, names, devices and
  120 Hz), MEMS errors of sim/flight.py FlightSpec's size (misalignment 2e-3 rad, scale 3e-3,
  bias 0.5 deg/s), 0.1 deg/s white noise, the same turns; ``size`` sigmas on imu3_gx.
- ``flight``: FlightSpec(static_time=60): 4 unsynchronised IMUs at 120 Hz, Student-t noise and
  bursts (``--tail-dof``, ``--burst-rate``), then sim/flight.py's motion (up to 200-300
  deg/s); ``size`` deg/s on imu3_gx (10 by default; the noise's scale is 1.5
  deg/s). Its noise draws depend on the duration (onset + after): another duration is
  another flight.

``--set NAME=VALUE`` (a node parameter, the value read as YAML) goes on top of each case's
parameters (``--set lag_model=true``).

The errors and noise do not depend on the fault (seeded apart), so the run before the onset is
the healthy run. Printed per run: the events (stamp, sensor or reason, test), the delay of the
faulty device's isolation, the healthy alarms (any event before the onset, any isolation of
another device after it), the largest per-sample statistic / B of a healthy channel (all
channels before the onset, those outside the faulty device after it), the same for the block
test's S / B_b, and the sensitivity just before the onset. Runs in the core Monitor; ``--fast``
runs the compiled one (fast/monitor.py FastMonitor: the same results per element,
test_fast_equivalence.py), reads the block statistic only with a block test and prints its
compiled / core epochs; both print the CPU time of the runs.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass
import math
import time

import numpy as np
from redundant_imu_fdi.cli.realdata import parse_set
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.monitor import Monitor
from redundant_imu_fdi.sim import Fault, RestThen, simulate, SmoothRandom, table1_errors
from redundant_imu_fdi.sim.flight import flight, FlightSpec

DEG = math.pi / 180.0
REST = 60.0  # s at rest from the boot
IMUS = 4
MEMS = {'misalignment': 2e-3, 'scale_factor': 3e-3, 'bias': 0.5 * DEG}
MEMS_NOISE = 0.1 * DEG  # rad/s


@dataclass
class Run:
    """One run's figures."""

    events: list
    delay: float
    healthy: list
    stat: float
    block: float
    sensitivity: float
    #: epochs run compiled / in the core (``--fast``; 0, 0 in the core Monitor)
    epochs: tuple[int, int] = (0, 0)


def four_imus(**extra: object) -> FdiConfig:
    """Return the node's defaults on four co-aligned IMUs of three gyros each, at 120 Hz."""
    m = 3 * IMUS
    return FdiConfig.from_mapping({
        'sample_rate': 120.0, 'sensor_axes': np.tile(np.eye(3), (IMUS, 1)).ravel().tolist(),
        'sensor_names': [f'imu{i // 3 + 1}_g{"xyz"[i % 3]}' for i in range(m)],
        'sensor_topics': [f'/imu{i // 3 + 1}' for i in range(m)],
        'sensor_fields': ['x', 'y', 'z'] * IMUS, 'sensor_types': ['imu'], **extra})


def data(case: str, seed: int, onset: float, duration: float, size: float,
         block_time: float, extra: dict | None = None,
         **spec: float) -> tuple[FdiConfig, np.ndarray, np.ndarray, int]:
    """
    Return the parameters, stamps, rows (n, m) rad/s and the faulty sensor's index.

    ``extra``: node parameters on top of the case's (``--set``); ``spec``: FlightSpec fields
    of the flight case (tail_dof, burst_rate).
    """
    extra = dict(extra or {})
    if case == 'flight':
        cfg = four_imus(block_time=block_time, **extra)
        t, g, _ = flight(FlightSpec(duration=duration, static_time=REST, seed=seed, **spec))
        rows = g.reshape(t.size, 3 * IMUS)
        rows[t >= onset, 6] += size * DEG
        return cfg, t, rows, 6
    if case == 'dodeca':
        cfg = FdiConfig.defaults().replace(block_time=block_time, **extra)
        # the errors drawn as test_calibration_uncertainty.py draws them (seed 1 is its case)
        noise, faulty = 1.0 * DEG / 3600.0, 2
        errors = table1_errors(cfg.geometry(), np.random.default_rng(seed))
    else:
        cfg = four_imus(block_time=block_time, **extra)
        noise, faulty = MEMS_NOISE, 6
        errors = table1_errors(cfg.geometry(), np.random.default_rng([seed, 5]), **MEMS)
    sim = simulate(cfg.geometry(), duration, cfg.sample_rate, RestThen(REST, SmoothRandom(
        seed=seed)), noise_std=noise, errors=errors, seed=seed,
        faults=[Fault(faulty, 'bias', onset, size=size)])
    return cfg, sim.t, sim.measurements, faulty


def run(case: str, seed: int, block_time: float, onset: float, after: float,
        size: float, extra: dict | None = None, fast: bool = False, **spec: float) -> Run:
    """
    Run one case through the core Monitor (``fast``: the compiled one); its figures.

    ``extra``: node parameters. The block statistic is read per epoch only with a block test,
    the sensitivity at the last epoch before the onset (a read hands the compiled Monitor's
    state back to the core).
    """
    cfg, t, rows, faulty = data(case, seed, onset, onset + after, size, block_time, extra,
                                **spec)
    if fast:
        from redundant_imu_fdi.fast.monitor import FastMonitor
        from redundant_imu_fdi.fast.swap import prepare_kernels

        if not prepare_kernels():
            raise SystemExit('--fast: numba is not available')
        mon = FastMonitor(cfg.geometry(), cfg.monitor_config())
    else:
        mon = Monitor(cfg.geometry(), cfg.monitor_config())
    last = int(np.searchsorted(t, onset)) - 1  # the last epoch before the onset
    devices = [n.split('_')[0] for n in cfg.sensor_names]
    mine = np.array([d == devices[faulty] for d in devices]) if case != 'dodeca' else (
        np.arange(len(devices)) == faulty)
    events: list = []
    stat = block = 0.0
    sens = math.nan
    for k, (stamp, row) in enumerate(zip(t, rows)):
        r = mon.update(float(stamp), row)
        # an isolation's own event (its device's other axes go with it), and every other
        # event (inconsistent, detected_not_isolable): each a healthy alarm unless the fault's
        events += [e for e in r.events if e.sensor_index < 0 or e.llr >= e.threshold]
        if r.mode.value != 'monitoring':
            continue
        keep = ~mine if stamp >= onset else np.ones(len(devices), bool)
        stat = max(stat, float(np.max(r.llr[keep] / r.threshold)))
        b = mon.block_statistic if block_time > 0 else None
        if b is not None:
            block = max(block, float(np.max(b[keep])) / mon.block_threshold)
        if k == last:
            sens = mon.sensitivity
    # the fault's isolation: its device's (the alarm may come on another of its axes)
    hits = [e for e in events if e.stamp >= onset and e.sensor_index >= 0
            and mine[e.sensor_index]][:1]
    # healthy: any event before the onset, any isolation of another device after it (an
    # inconsistent or not-isolable event after the onset is the fault's, not isolated)
    healthy = [e for e in events if e.stamp < onset or (e.sensor_index >= 0 and not mine[
        e.sensor_index])]
    delay = hits[0].stamp - onset if hits else math.inf
    return Run(events, delay, healthy, stat, block, sens,
               (getattr(mon, 'fast_epochs', 0), getattr(mon, 'core_epochs', 0)))


def seeds(text: str) -> list[int]:
    """'0-9' or '0,3,5' -> the seeds."""
    if '-' in text:
        a, b = text.split('-')
        return list(range(int(a), int(b) + 1))
    return [int(v) for v in text.split(',')]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    ap.add_argument('--case', default='dodeca', choices=('dodeca', 'imu4', 'flight'))
    ap.add_argument('--seeds', default='0-9')
    ap.add_argument('--block-times', default='0,0.5')
    ap.add_argument('--onset', type=float, default=200.0)
    ap.add_argument('--after', type=float, default=10.0, help='s run after the onset')
    ap.add_argument('--size', type=float, default=10.0)
    ap.add_argument('--tail-dof', type=float, default=FlightSpec.tail_dof,
                    help="flight: the noise's Student-t degrees of freedom")
    ap.add_argument('--burst-rate', type=float, default=FlightSpec.burst_rate,
                    help='flight: bursts per s')
    ap.add_argument('--set', action='append', default=[],
                    help='NAME=VALUE: a node parameter on top of the case (YAML value)')
    ap.add_argument('--fast', action='store_true',
                    help='run the compiled Monitor (FastMonitor); print its compiled / core '
                         'epochs')
    a = ap.parse_args()
    extra = parse_set(a.set)
    spec = {'tail_dof': a.tail_dof, 'burst_rate': a.burst_rate} if a.case == 'flight' else {}
    cpu0 = time.process_time()
    for bt in (float(v) for v in a.block_times.split(',')):
        delays, healthy, stats, blocks = [], 0, [], []
        fast_n = core_n = 0
        for seed in seeds(a.seeds):
            r = run(a.case, seed, bt, a.onset, a.after, a.size, extra, a.fast, **spec)
            fast_n += r.epochs[0]
            core_n += r.epochs[1]
            delays.append(r.delay)
            healthy += len(r.healthy)
            stats.append(r.stat)
            blocks.append(r.block)
            ev = ', '.join(f'{e.sensor_name or e.reason.value} {e.stamp:.2f} s ({e.test})'
                           for e in r.events)
            print(f'{a.case} block_time {bt:g} seed {seed}: delay {r.delay:.2f} s; healthy alarms '
                  f'{len(r.healthy)}; max healthy stat/B {r.stat:.3f}, block S/B_b '
                  f'{r.block:.3f}; sensitivity before onset {r.sensitivity:.3f}; events: '
                  f'{ev or "none"}', flush=True)
        d = np.array(delays)
        within = int(np.sum(d <= 5.0))
        fin = d[np.isfinite(d)]
        med = f'median {np.median(fin):.2f} s, max {fin.max():.2f} s' if fin.size else 'none'
        print(f'== {a.case} block_time {bt:g}: within 5 s {within} of {d.size} ({med}); '
              f'healthy alarms {healthy}; max healthy stat/B {max(stats):.3f}; block S/B_b '
              f'{max(blocks):.3f}', flush=True)
        if a.fast:
            print(f'== epochs compiled {fast_n}, in the core {core_n}', flush=True)
    print(f'== cpu {time.process_time() - cpu0:.1f} s', flush=True)


if __name__ == '__main__':
    main()
