"""
The compiled paths (redundant_imu_fdi/fast) give the pure-Python core's results.

Each test runs the reference (core) and the compiled path on the same inputs and compares
everything they produce. Tolerance: 1e-12 of each quantity's scale over the run (its
largest magnitude). The kernels call BLAS for the matrix-vector products as numpy's @
does (the same sums, bit for bit); what is left are sums the kernel orders as a loop and
numpy as a reduction (einsum, mean), ~1e-16 relative, which the tracked bias and the
CUSUMs carry on. Events, modes, active sets and counters must be identical. Every test
also checks that the compiled path really ran (and, for a fallback, that it did not).

The default calibration (30 s) runs in the nominal test (and the summary-only replays); the tests
of what comes after it calibrate for SHORT_CAL (10 s): the same epochs of each kind in both
Monitors (the warm-up, the calibration's KF, its end with the noise estimate and the design, the
monitoring), 1000 fewer of the core's calibration epochs per run (0.6 ms each); what is
compared does not depend on how long the calibration lasts.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

from compiled_path import require_numba
import numpy as np
import pytest

require_numba()

from redundant_imu_fdi import fast  # noqa: E402
from redundant_imu_fdi.bag.reader import read_samples, sample_plan  # noqa: E402
from redundant_imu_fdi.cli.main import main  # noqa: E402
from redundant_imu_fdi.config import FdiConfig  # noqa: E402
from redundant_imu_fdi.core.assembly import REASONS, SampleSetAssembler  # noqa: E402
from redundant_imu_fdi.core.kalman import LagKalmanFilter  # noqa: E402
from redundant_imu_fdi.core.monitor import Monitor  # noqa: E402
from redundant_imu_fdi.fast.assembly import BatchAssembler, SetBlock  # noqa: E402
from redundant_imu_fdi.fast.mcap import sample_blocks  # noqa: E402
from redundant_imu_fdi.fast.monitor import FastMonitor  # noqa: E402
from redundant_imu_fdi.sim import (  # noqa: E402
    ConstantRate, DEG, Fault, RestThen, simulate, SmoothRandom,
)
from script_loader import load_script  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / 'bags'
RTOL = 1e-12
SHORT_CAL = 10.0  # s: the calibration of the tests of what follows it (module docstring)
ARRAYS = (
    'fused_rate',
    'fused_covariance',
    'parity',
    'modified_parity',
    'controlled_parity',
    'llr',
)
TIMING = ('elapsed_s', 'epochs_per_second', 'setup_s')


def _event_key(e):
    return (e.sensor_index, e.sensor_name, str(e.reason), e.stamp, e.onset_stamp, e.active_sensors,
            str(e.capability), e.device)


def _close(a: float, b: float, scale: float) -> bool:
    return (a != a and b != b) or abs(a - b) <= RTOL * max(scale, 1e-300)


def _stacked(runs: list, f: str) -> list[np.ndarray]:
    """Return quantity ``f`` of every epoch, stacked into one array per run of equal shapes."""
    out, start = [], 0
    arrays = [np.asarray(getattr(r, f), float) for r in runs]
    for k in range(1, len(arrays) + 1):
        if k == len(arrays) or arrays[k].shape != arrays[start].shape:
            out.append(np.stack(arrays[start:k]))
            start = k
    return out


def _compare_arrays(ref: list, got: list, f: str) -> None:
    """
    Quantity ``f`` of every epoch: NaN where the reference has NaN, else within RTOL of its scale.

    The scale is the quantity's largest magnitude over the run; the epochs are stacked (runs of
    one shape: the active set changes it) for one comparison, the same element-wise bound as
    an epoch at a time at a fraction of its numpy calls.
    """
    a, b = _stacked(ref, f), _stacked(got, f)
    assert [x.shape for x in a] == [y.shape for y in b], f
    scale = max(float(np.nanmax(np.abs(x), initial=0.0)) for x in a) if a else 0.0
    k0 = 0
    for x, y in zip(a, b):
        d = np.abs(np.nan_to_num(x) - np.nan_to_num(y))
        bad = np.flatnonzero((np.isnan(x) != np.isnan(y)).reshape(len(x), -1).any(axis=1)
                             | (d > RTOL * max(scale, 1e-300)).reshape(len(x), -1).any(axis=1))
        assert bad.size == 0, (k0 + int(bad[0]), f, float(d[bad[0]].max()), scale)
        k0 += len(x)


def compare_runs(ref: list, got: list) -> None:
    assert len(ref) == len(got)
    llr_scale = max(
        max((float(np.nanmax(np.abs(r.llr), initial=0.0)) for r in ref), default=0.0), 1.0
    )
    for k, (a, b) in enumerate(zip(ref, got)):
        assert a.mode == b.mode and a.processed == b.processed and a.calibrated == b.calibrated, k
        assert (
            a.stamp == b.stamp
            and np.array_equal(a.active, b.active)
            and np.array_equal(a.present, b.present)
        ), k
        assert (a.threshold == b.threshold) or (
            a.threshold != a.threshold and b.threshold != b.threshold
        ), k
        assert _close(a.motion_std, b.motion_std, max(a.motion_std, 1e-300)), k
        assert [_event_key(e) for e in a.events] == [_event_key(e) for e in b.events], k
        for ea, eb in zip(a.events, b.events):
            assert _close(ea.llr, eb.llr, llr_scale) and _close(
                ea.threshold, eb.threshold, llr_scale
            ), k
    for f in ARRAYS:
        _compare_arrays(ref, got, f)


def compare_monitors(ref: Monitor, got: FastMonitor) -> None:
    assert (
        ref.mode == got.mode
        and np.array_equal(ref.active, got.active)
        and ref.epochs == got.epochs
    )
    for name in ('samples', 'invalid', 'missing'):
        assert np.array_equal(getattr(ref, name), getattr(got, name)), name
    assert np.array_equal(np.isnan(ref.noise_estimate), np.isnan(got.noise_estimate))
    np.testing.assert_allclose(ref.noise_std, got.noise_std, rtol=RTOL, atol=0)
    np.testing.assert_allclose(
        ref.motion_coefficients, got.motion_coefficients, rtol=1e-9, atol=1e-300
    )
    assert ref.inconsistent == got.inconsistent and ref.fault_detected == got.fault_detected
    assert ref.sensitivity == pytest.approx(got.sensitivity, rel=RTOL)


def run_both(cfg: FdiConfig, t, y, invalid=None, offsets=None, state=None, **overrides):
    ref = Monitor(cfg.geometry(), cfg.monitor_config(**overrides))
    got = FastMonitor(cfg.geometry(), cfg.monitor_config(**overrides))
    if state is not None:
        ref.load_calibration(state)
        got.load_calibration(state)
    a, b = [], []
    for k in range(len(t)):
        inv = None if invalid is None else invalid[k]
        off = None if offsets is None else offsets[k]
        a.append(ref.update(float(t[k]), y[k], inv, off))
        b.append(got.update(float(t[k]), y[k], inv, off))
    compare_runs(a, b)
    compare_monitors(ref, got)
    return ref, got, a


def _sim(duration: float, faults=(), seed: int = 3, cfg: FdiConfig | None = None):
    cfg = cfg or FdiConfig.defaults()
    return simulate(
        cfg.geometry(),
        duration,
        cfg.sample_rate,
        SmoothRandom(seed=seed),
        seed=seed,
        faults=list(faults),
    )


@pytest.fixture(scope='module')
def nominal_run():
    """
    Both Monitors on 50 s of defaults (seed 3), compared per element: (ref, got, results).

    test_stored_calibration_starts_compiled takes its stored calibration from this run's core
    Monitor instead of a second core run of its own.
    """
    sim = _sim(50.0)
    return run_both(FdiConfig.defaults(), sim.t, sim.measurements)


def test_nominal_with_calibration_from_data(nominal_run):
    """
    Defaults (noise from data, motion model, tracking, error budget).

    The warm-up before the first noise estimate (2 s) in the core, the calibration's KF and the
    monitoring compiled, the end of calibration (noise estimate, design) in the core.
    """
    ref, got, res = nominal_run
    assert got.fast_epochs >= 2350 and got.core_epochs <= 110
    assert sum(r.calibrated for r in res) == 1
    assert not any(r.events for r in res)


def test_calibration_at_rest_learns_in_the_core_then_runs_compiled():
    """
    A calibration at rest, then motion: the KF learns in the core while motion shows X.

    The epochs whose rate shows the misalignment calibration could not see (core/compensator.py
    ``visible``) step the KF in the core; once X is learned to where it costs the test under
    1 % (the same motion no longer shows it) the kernel takes the epochs back with the learned
    X, b and covariance. Measured (the default 30 s calibration): 496 KF steps (each
    evidence_time after its epoch), 699 epochs in the core, mostly in the first 20 s of motion;
    the rest of the 38 s of motion ran compiled (SHORT_CAL: 890 in the core, 1610 compiled,
    495 steps).
    """
    cfg = FdiConfig.defaults().replace(calibration_time=SHORT_CAL)
    sim = simulate(cfg.geometry(), 50.0, cfg.sample_rate,
                   RestThen(SHORT_CAL + 2.0, SmoothRandom(seed=3, std=30.0 * DEG)), seed=3)
    ref, got, res = run_both(cfg, sim.t, sim.measurements)
    # 30 deg/s learns X to about the 1 rad/s level: whether learning ends there is the same
    # in both (measured: it ends after 496 steps)
    assert ref._comp.learning == got._comp.learning
    assert got._comp.revision == ref._comp.revision >= 300  # the KF stepped, in the core
    # 30 s calibration (compiled after the warm-up), the learning in the core, then compiled
    counts = (got.core_epochs, got.fast_epochs)
    assert got.core_epochs >= 400 and got.fast_epochs >= 400 + 1000, counts
    assert got.sensitivity > 0.99  # learned (measured 0.998)
    assert not any(r.events for r in res)


def test_learn_lag_time_steps_the_kf_in_the_core_and_the_kernel_agrees():
    """
    ``learn_lag_time``: the learning KF's R carries the lag budget; its steps run in the core.

    The same boot at rest as above with learn_lag_time 0.25 s: the compiled Monitor hands every
    visible epoch to the core, where the KF steps with the larger R, and both paths agree per
    element; the KF stepped (in the core) and nothing is isolated.
    """
    cfg = FdiConfig.defaults().replace(calibration_time=SHORT_CAL, learn_lag_time=0.25)
    sim = simulate(cfg.geometry(), 50.0, cfg.sample_rate,
                   RestThen(SHORT_CAL + 2.0, SmoothRandom(seed=3, std=30.0 * DEG)), seed=3)
    ref, got, res = run_both(cfg, sim.t, sim.measurements)
    assert got._comp.revision == ref._comp.revision > 0
    assert not any(r.events for r in res)


def test_learn_lag_runs_compiled_between_the_learning_kfs_steps():
    """
    ``learn_lag``: the epochs between the learning KF's steps run compiled, the lags as the core's.

    The same boot at rest: the calibration (the plain KF; the lag states join when the learning
    starts) runs compiled, the KF with the lags steps in the core on the epochs motion shows X
    (as without the lags), the lag regressor (the fused rate's slope) is kernel state in between;
    both paths agree per element, the lags learned to rounding.
    """
    cfg = FdiConfig.defaults().replace(calibration_time=SHORT_CAL, learn_lag=True)
    sim = simulate(cfg.geometry(), 50.0, cfg.sample_rate,
                   RestThen(SHORT_CAL + 2.0, SmoothRandom(seed=3, std=30.0 * DEG)), seed=3)
    ref, got, res = run_both(cfg, sim.t, sim.measurements)
    assert got._comp.revision == ref._comp.revision > 0
    assert isinstance(got.kalman, LagKalmanFilter) and isinstance(ref.kalman, LagKalmanFilter)
    # to rounding (the fused rates' last bits: the kernel's sums and numpy's differ in order)
    np.testing.assert_allclose(got.kalman.lag, ref.kalman.lag, rtol=1e-12, atol=1e-18)
    np.testing.assert_array_equal(got._slope.value, ref._slope.value)
    assert got._slope.run == ref._slope.run  # the window-moved count, kernel state too
    # measured: 1543 compiled, 957 in the core (without learn_lag 1610 / 890); before the kernel
    # carried the regressor, every monitoring epoch ran in the core
    assert got.fast_epochs >= 1300, (got.core_epochs, got.fast_epochs)
    assert not any(r.events for r in res)


@pytest.mark.parametrize('options', [{'learn_lag': True},
                                     {'learn_lag': True, 'kf_robust': True, 'learn_rise': True},
                                     {'learn_lag': True, 'kf_robust': True, 'learn_rise': True,
                                      'learn_model_error': True}])
def test_boot_at_rest_take_off_with_learn_lag_compiled_as_in_the_core(options):
    """
    scripts/boot_at_rest.py's flight (four unsynchronised IMUs, heavy tails) to 20 s in the air.

    60 s at rest (a 30 s calibration there), then the flight's motion: learn_lag alone and with
    kf_robust and learn_rise (the three learning options together; and with learn_model_error,
    whose R the core's KF steps carry), both Monitors per element,
    the lags too; most epochs compiled, the learning KF's steps in the core (measured: 8528
    compiled / 1072 in the core, the three options 8518 / 1082; kf_robust and learn_rise alone
    8569 / 1031).
    """
    boot = load_script(ROOT / 'scripts' / 'boot_at_rest.py', 'boot_at_rest')
    cfg, t, rows, _ = boot.data('flight', 2, 80.0, 80.0, 0.0, 0.0, options)
    ref, got, res = run_both(cfg, t, rows)
    assert isinstance(got.kalman, LagKalmanFilter) and got._comp.revision == ref._comp.revision
    lag = ref.kalman.lag  # to rounding: b and the statistics differ in the last bits (above)
    np.testing.assert_allclose(got.kalman.lag, lag, rtol=0, atol=RTOL * np.abs(lag).max())
    assert ref._comp.revision > 0  # the KF learned, in the core
    assert got.fast_epochs > 2 * got.core_epochs, (got.core_epochs, got.fast_epochs)
    assert not any(r.events for r in res), (got.core_epochs, got.fast_epochs)


def test_learn_rise_steps_the_kf_in_the_core_and_the_kernel_agrees():
    """
    ``learn_rise``: the learning KF's queue waits out a statistic's rise, not its level.

    The same boot at rest as above: with no hold gate the compiled Monitor hands every visible
    epoch to the core, where it is queued at any level; both paths agree per element, the KF
    stepped (in the core) and nothing is isolated.
    """
    cfg = FdiConfig.defaults().replace(calibration_time=SHORT_CAL, learn_rise=True)
    sim = simulate(cfg.geometry(), 50.0, cfg.sample_rate,
                   RestThen(SHORT_CAL + 2.0, SmoothRandom(seed=3, std=30.0 * DEG)), seed=3)
    ref, got, res = run_both(cfg, sim.t, sim.measurements)
    assert got._comp.revision == ref._comp.revision > 0
    assert not any(r.events for r in res)


def test_at_rest_after_a_calibration_at_rest_the_core_and_compiled_agree():
    """
    A calibration at rest leaves X unseen (learning on); at rest the KF never steps.

    At rest no epoch shows X (the rate is noise about the calibration's, core/compensator.py
    ``visible``), so every monitoring epoch runs compiled: the core runs only the
    calibration's warm-up (2 s) and its end.
    """
    cfg = FdiConfig.defaults().replace(calibration_time=SHORT_CAL)
    sim = simulate(cfg.geometry(), SHORT_CAL + 20.0, cfg.sample_rate, ConstantRate(), seed=5)
    ref, got, res = run_both(cfg, sim.t, sim.measurements)
    assert got._comp.learning and got._comp.revision == ref._comp.revision == 0
    assert sum(r.mode.value == 'monitoring' for r in res) >= 19 * cfg.sample_rate
    assert got.core_epochs <= 2 * cfg.sample_rate + 2, (got.core_epochs, got.fast_epochs)
    assert not any(r.events for r in res)


def test_at_rest_at_1_khz_after_a_calibration_at_rest_every_epoch_runs_compiled():
    """
    The bench's case (``dds_faults``: 1 kHz, at rest): the learning never takes an epoch.

    Calibration 4 s at rest, then 5 s (5000 epochs) at rest: each is within 6 sigma of the
    calibration's rate (3 dof) with probability 1 - 7e-8, so none goes to the core; the core
    runs the warm-up (calibration_time / 4: 1 s, 1000 epochs) and the calibration's end only.
    Before, a node at rest after a calibration at rest kept every epoch in the core for good
    (the bench's calibration is 10 s: a longer one only narrows the calibration's rate).
    """
    rate = 1000.0
    cfg = FdiConfig.defaults().replace(sample_rate=rate, calibration_time=4.0)
    sim = simulate(cfg.geometry(), 9.0, rate, ConstantRate(), seed=5)
    got = FastMonitor(cfg.geometry(), cfg.monitor_config())
    res = [got.update(float(t), y) for t, y in zip(sim.t, sim.measurements)]
    assert got._comp.learning and got._comp.revision == 0, 'calibration at rest: X unseen'
    assert sum(r.mode.value == 'monitoring' for r in res) >= 4_900
    warm = cfg.calibration_time / 4.0 * rate
    assert got.core_epochs <= warm + 2, (got.core_epochs, got.fast_epochs)
    assert got.fast_epochs >= len(res) - warm - 2
    assert not any(r.events for r in res)


def test_a_fault_at_rest_while_x_is_unlearned_runs_compiled_once_its_evidence_holds():
    """
    The bench's fault case (``dds_faults``: 1 kHz, calibration at rest, 10 sigma bias faults).

    A 10 sigma bias on one of six gyros moves the fused rate by ~7 sigma of its noise, so each
    epoch of the fault is ``visible`` (core/compensator.py) while the KF still learns X. The
    core queues none of them (a statistic stands over learn_gate B: a fault hypothesis), and
    once max_i S_i >= Compensator.hold_gate B the kernel runs them, with the core's results.
    Before, the core kept every epoch from the onset to the isolation (~0.5 ms each: the node
    fell 0.24 s behind at 1 kHz before deciding).

    Bound: each S_i rises by at most B / n per sample (n = evidence_time * rate = 500), so the
    isolation takes >= n epochs after the onset, while hold_gate B = B / n + 2 B / (4 n) is
    passed after a few: the bias is ~7 sigma_p, every step of the faulty component is at or
    near its cap. At most 5 % of the epochs from an onset to its isolation in the core leaves
    room for the noise's first steps and fails at once if the core keeps them all again.

    6.5 s (not 10 s: 6500 epochs of both Monitors, not 10 000): each onset is still followed by
    its isolation (>= evidence_time later, measured 0.50 s and 0.55 s) inside the run, the first
    a second after the calibration ends (X still unlearned, nothing moves at rest, so a later
    onset sees the same learning state), the second on the 5-sensor set after the first
    isolation; the bounds above are per onset-to-isolation span and do not use the run length.
    """
    rate, noise = 1000.0, 4.8481e-6
    cfg = FdiConfig.defaults().replace(sample_rate=rate, calibration_time=3.0,
                                       noise_std=(noise,) * 6)
    onsets = {1: 4.0, 4: 5.5}
    sim = simulate(cfg.geometry(), 6.5, rate, ConstantRate(), seed=5,
                   faults=[Fault(i, 'bias', t, size=10.0) for i, t in onsets.items()])
    ref = Monitor(cfg.geometry(), cfg.monitor_config())
    got = FastMonitor(cfg.geometry(), cfg.monitor_config())
    a, b, core_at, fast_at = [], [], [], []
    for t, y in zip(sim.t, sim.measurements):
        a.append(ref.update(float(t), y))
        b.append(got.update(float(t), y))
        core_at.append(got.core_epochs)
        fast_at.append(got.fast_epochs)
    compare_runs(a, b)
    compare_monitors(ref, got)
    assert got._comp.learning and got._comp.revision == 0, 'calibration at rest: X unseen'
    decided = {e.sensor_index: k for k, r in enumerate(b) for e in r.events}
    assert [e.reason.value for r in b for e in r.events] == ['sprt', 'sprt']
    for sensor, onset in onsets.items():
        k0, k1 = int(round(onset * rate)), decided[sensor]
        span = k1 - k0
        core, compiled = core_at[k1] - core_at[k0], fast_at[k1] - fast_at[k0]
        assert span >= 0.9 * cfg.evidence_time * rate, (sensor, span)
        assert core + compiled == span, (sensor, core, compiled, span)
        assert core <= 0.05 * span, (sensor, core, compiled, span)


def test_isolation_reconfiguration_and_detection_only():
    """
    Two bias faults.

    Two isolations (reconfiguration to 5, then 4 sensors), then a third fault on the 4-sensor set,
    which can only be detected (DETECTION_ONLY).
    """
    faults = [
        Fault(2, 'bias', SHORT_CAL + 8.0, size=10.0),
        Fault(4, 'bias', SHORT_CAL + 16.0, size=10.0),
        Fault(0, 'bias', SHORT_CAL + 24.0, size=12.0),
    ]
    sim = _sim(SHORT_CAL + 32.0, faults, seed=5)
    ref, got, res = run_both(FdiConfig.defaults().replace(calibration_time=SHORT_CAL), sim.t,
                             sim.measurements)
    reasons = [e.reason.value for r in res for e in r.events]
    assert reasons.count('sprt') == 2 and 'detected_not_isolable' in reasons, reasons
    assert ref.mode.value == 'detection_only'
    assert got.fast_epochs > 500


def test_gross_glitches_and_spikes_compiled_as_in_the_core():
    """
    The bounded increment's gross credit (core/sequential.py) in both Monitors.

    Two one-sample glitches of 300 sigma on gyro 4, 3 s apart: each adds B / n + B / 3 (the
    credit, full again after n epochs) and decays; counted in full, each alone was an
    isolation. Then +-80 sigma spikes on 5 % of gyro 1's samples: isolated (seeded, 3), by the
    same epoch in both paths.
    """
    t0 = SHORT_CAL + 4.0
    cfg = FdiConfig.defaults().replace(calibration_time=SHORT_CAL)
    dt = 1.0 / cfg.sample_rate
    faults = [Fault(4, 'bias', t0, size=300.0, end=t0 + 0.5 * dt),
              Fault(4, 'bias', t0 + 3.0, size=-300.0, end=t0 + 3.0 + 0.5 * dt),
              Fault(1, 'spikes', t0 + 6.0, size=80.0, probability=0.05)]
    sim = _sim(t0 + 16.0, faults, seed=3)
    ref, got, res = run_both(cfg, sim.t, sim.measurements)
    events = [(e.sensor_index, e.reason.value) for r in res for e in r.events]
    assert events == [(1, 'sprt')], events
    # B / n + B / 3 = 0.37 B (B of the design then in force, 24.0 or the exact 24.6)
    top4 = max(float(r.llr[4]) for r in res if r.llr.size == 6)
    assert ref.threshold / 3 < top4 < ref.threshold / 2
    assert got.fast_epochs > 500


def test_robust_calibration_compiled_as_in_the_core():
    """
    ``kf_robust``: outliers in calibration (200 sigma spikes on 2 % of gyro 2's samples).

    Both paths gate the same epochs; the calibration they end with differs from the Gaussian
    update's (the gate acted).
    """
    faults = [Fault(2, 'spikes', 1.0, size=200.0, end=SHORT_CAL, probability=0.02)]
    sim = _sim(SHORT_CAL + 5.0, faults, seed=4)
    cfg = FdiConfig.defaults().replace(calibration_time=SHORT_CAL, kf_robust=True)
    ref, got, _ = run_both(cfg, sim.t, sim.measurements)
    gaussian = Monitor(cfg.geometry(), cfg.replace(kf_robust=False).monitor_config())
    for k in range(len(sim.t)):
        gaussian.update(float(sim.t[k]), sim.measurements[k])
    assert not np.allclose(gaussian.compensator.X, ref.compensator.X, rtol=1e-3, atol=0)
    assert got.fast_epochs > 100


def _run_with_block_statistics(ref: Monitor, got: FastMonitor, t, y, variance=None,
                               every: int = 5) -> tuple:
    """
    Both Monitors on (t, y) (each sample's ``variance``); the block statistics at every 5th epoch.

    To RTOL of B_b times the blocks summed so far (test_kernel_contract's scale): reading them
    hands the state back to the core, the epochs between run on without a hand-over.
    Returns both runs' results.
    """
    a, b = [], []
    travel = 0.0
    for k in range(len(t)):
        a.append(ref.update(float(t[k]), y[k], variance=variance))
        b.append(got.update(float(t[k]), y[k], variance=variance))
        sa = ref.block_statistic
        if sa is None:
            continue
        travel += ref.block_threshold / (ref.config.block_time * ref.config.sample_rate)
        if k % every == 0:
            sb = got.block_statistic
            scale = max(ref.block_threshold, travel, float(np.abs(sa).max()))
            assert sb is not None and float(np.abs(sa - sb).max()) <= RTOL * scale, k
    return a, b


def test_low_frequency_test_compiled_isolates_as_the_core():
    """
    block_time 0.5: the block test's isolation, one mid-block, detection only, dropouts.

    Sensor 2's 2 sigma bias is found by the block test only (a core Monitor without it isolates
    nothing until 5 s after), at a block's end; sensor 4's 8 sigma bias by the per-sample test in
    the middle of a block (the block state starts again on the 5-sensor set); sensor 0's on
    the 4-sensor set is detected, not isolated (the block test not isolating there). Missing
    samples (0.5 %) run in the core, without a block step, in both. Per element as the core
    (compare_runs, and the block statistics), the compiled path running most monitoring epochs.
    """
    cfg = FdiConfig.defaults().replace(calibration_time=SHORT_CAL)
    faults = [Fault(2, 'bias', SHORT_CAL + 6.0, size=2.0),
              Fault(4, 'bias', SHORT_CAL + 16.13, size=8.0),
              Fault(0, 'bias', SHORT_CAL + 26.0, size=3.0)]
    sim = _sim(SHORT_CAL + 36.0, faults, seed=5)
    y = sim.measurements.copy()
    y[np.random.default_rng(5).random(y.shape) < 0.005] = np.nan
    ref = Monitor(cfg.geometry(), cfg.monitor_config(block_time=0.5))
    got = FastMonitor(cfg.geometry(), cfg.monitor_config(block_time=0.5))
    a, b = _run_with_block_statistics(ref, got, sim.t, y)
    compare_runs(a, b)
    compare_monitors(ref, got)
    events = [(e.sensor_index, e.reason.value, e.stamp) for r in a for e in r.events]
    assert [e[:2] for e in events] == [(2, 'sprt'), (4, 'sprt'), (-1, 'detected_not_isolable')]
    alone = Monitor(cfg.geometry(), cfg.monitor_config(block_time=0.0))
    for k in range(len(sim.t)):
        if sim.t[k] > events[0][2] + 5.0:  # 5 s on, before sensor 4's fault
            break
        assert not alone.update(float(sim.t[k]), y[k]).events, k
    assert got.fast_epochs > 0.8 * len(sim.t) - SHORT_CAL * cfg.sample_rate, got.fast_epochs


def _window_run(cfg: FdiConfig, t, y) -> tuple:
    """
    Core and FastMonitor per epoch (the block statistics too), and a FastMonitor in chunks.

    Compared per element (compare_runs, compare_monitors, the block statistics wherever the
    test runs, the block noise). The third runs its covered epochs through run_kernel a chunk
    of 700 at a time (bench/soak.py's block path): a window that ends mid-chunk is ended there
    and the chunk runs on; its events and block noise are the core's. Returns (ref, got,
    results, window) with the epochs got ran while measuring, compiled and in the core.
    """
    from redundant_imu_fdi.core.monitor import Mode
    from redundant_imu_fdi.fast import monitor_kernel as mk

    mc = cfg.monitor_config()
    ref, got = Monitor(cfg.geometry(), mc), FastMonitor(cfg.geometry(), mc)
    a, b = [], []
    travel = 0.0
    window = {'fast': 0, 'core': 0}
    for k in range(len(t)):
        measuring, core0 = got.block_measuring, got.core_epochs
        a.append(ref.update(float(t[k]), y[k]))
        b.append(got.update(float(t[k]), y[k]))
        assert ref.block_measuring == got.block_measuring, k
        if measuring:
            window['core' if got.core_epochs > core0 else 'fast'] += 1
        sa = ref.block_statistic
        if sa is None:
            assert got.block_statistic is None, k
            continue
        travel += ref.block_threshold / (cfg.block_time * cfg.sample_rate)
        sb = got.block_statistic
        scale = max(ref.block_threshold, travel, float(np.abs(sa).max()))
        assert sb is not None and float(np.abs(sa - sb).max()) <= RTOL * scale, k
    compare_runs(a, b)
    compare_monitors(ref, got)
    np.testing.assert_allclose(got.block_noise, ref.block_noise, rtol=RTOL, atol=0)
    chunked = FastMonitor(cfg.geometry(), mc)
    out = np.empty((len(t), mk.out_width(y.shape[1])))
    no_off = np.zeros(len(t), dtype=bool)
    events, i = [], 0
    while i < len(t):
        if chunked.mode is not Mode.MONITORING or not chunked.covered():
            events += chunked.update(float(t[i]), y[i]).events
            i += 1
            continue
        j, status = chunked.run_kernel(t[i:i + 700], y[i:i + 700], None, None,
                                       no_off[i:i + 700], out[i:i + 700])
        assert status in (mk.DONE, mk.ALARM, mk.FALLBACK), status
        if status == mk.ALARM:
            events += chunked.decide_alarm(float(t[i + j]))
        elif status == mk.FALLBACK:  # epoch i + j untouched: the core's
            events += chunked.update(float(t[i + j]), y[i + j]).events
        i += j + (1 if status != mk.DONE else 0)
    assert [_event_key(e) for e in events] == [_event_key(e) for r in a for e in r.events]
    np.testing.assert_allclose(chunked.block_noise, ref.block_noise, rtol=RTOL, atol=0)
    return ref, got, a, window


def test_the_re_measure_window_after_an_isolation_runs_compiled_as_in_the_core():
    """
    block_time 0.5: an isolation, then the set left's re-measure window of its block means.

    Sensor 2's 10 sigma bias is isolated by the per-sample test; the window (the calibration's
    16 blocks, 8 s) then gathers the 5-sensor set's block means in the kernel, its end (the
    solve, BlockMeanTest.remeasure) in the core, and the test runs on from there with the
    block noise raised. Per element as the core (_window_run), every window epoch compiled.
    """
    cfg = FdiConfig.defaults().replace(calibration_time=SHORT_CAL, block_time=0.5)
    sim = _sim(SHORT_CAL + 17.0, [Fault(2, 'bias', SHORT_CAL + 2.0, size=10.0)], seed=5)
    ref, got, a, window = _window_run(cfg, sim.t, sim.measurements)
    events = [(e.sensor_index, e.reason.value) for r in a for e in r.events]
    assert events == [(2, 'sprt')], events
    assert not got.block_measuring and got.block_statistic is not None  # the window ended
    blocks = ref._block.window_blocks  # the calibration's blocks (16: after its warm-up)
    assert window == {'fast': blocks * 25, 'core': 0}, (window, blocks)  # 25 epochs a block


def test_the_re_measure_window_after_a_calibration_at_rest_runs_compiled_as_in_the_core():
    """
    block_time 0.5: a calibration at rest, then 30 deg/s: the window in motion.

    The test waits for the learning KF's first step on motion (in the core), then gathers the
    calibration's 16 blocks of block means in motion: the epochs whose rate shows X to the KF
    in the core, the rest compiled (measured: 337 and 62 of its 399 epochs after the first),
    the window's sums and means handed over between them; its end in the core. Per element as
    the core (_window_run).
    """
    cfg = FdiConfig.defaults().replace(calibration_time=SHORT_CAL, block_time=0.5)
    sim = simulate(cfg.geometry(), SHORT_CAL + 28.0, cfg.sample_rate,
                   RestThen(SHORT_CAL + 2.0, SmoothRandom(seed=3, std=30.0 * DEG)), seed=3)
    ref, got, a, window = _window_run(cfg, sim.t, sim.measurements)
    assert ref.calibrated_at_rest and not got.block_measuring and got.block_statistic is not None
    assert not any(r.events for r in a)
    blocks = ref._block.window_blocks  # the calibration's blocks (16: after its warm-up)
    assert window['fast'] + window['core'] == blocks * 25 - 1, window  # its first: waiting
    assert window['fast'] >= 50 and window['core'] >= 50, window  # handed over both ways


def test_the_windows_trial_runs_its_window_in_the_core_as_the_core():
    """
    block_window_trial: the window after an isolation runs in the core (FastMonitor.covered).

    The case of the window after an isolation, with the trial deciding in the window: every
    window epoch of the FastMonitor runs the core's code (none compiled), and the run is the
    core Monitor's per element, the trial's statistics too (_window_run); the epochs before
    and after the window run compiled as without it.
    """
    cfg = FdiConfig.defaults().replace(calibration_time=SHORT_CAL, block_time=0.5,
                                       block_window_trial=True)
    sim = _sim(SHORT_CAL + 17.0, [Fault(2, 'bias', SHORT_CAL + 2.0, size=10.0)], seed=5)
    ref, got, a, window = _window_run(cfg, sim.t, sim.measurements)
    events = [(e.sensor_index, e.reason.value) for r in a for e in r.events]
    assert events == [(2, 'sprt')], events
    assert not got.block_measuring and got.block_statistic is not None  # the window ended
    blocks = ref._block.window_blocks
    assert window['fast'] == 0 and window['core'] >= blocks * 25, (window, blocks)


def test_bound_then_exact_threshold_switch_runs_compiled_as_in_the_core():
    """
    B on the bound, then the exact B handed over at one epoch, in both Monitors.

    A background designer whose exact B the test gives (no worker): the kernel's pack is
    rebuilt at the switch; the first fault decided on the bound, the second on the exact B.
    The low-frequency test is off (block_time 0): the subject is the per-sample test's B, and
    the exact B given is designed for the set's whole false-alarm budget under the key of
    config.detector, where the block test beside would halve that budget (each test designed
    for twice the mtbf, another key) and add decisions on its own B_b.
    """
    from redundant_imu_fdi.core import threshold as th
    from redundant_imu_fdi.core.designer import design_key, ThresholdDesigner

    class Given(ThresholdDesigner):
        def __init__(self) -> None:
            super().__init__(background=True)

        def _submit(self, key) -> None:
            pass  # the test gives the exact B

        def ready(self, key):
            # only what the test gives: roots earlier tests of this process left in
            # threshold.KNOWN_ROOTS would make the first design exact at once
            return self._exact.get(key)

    cfg = FdiConfig.defaults().replace(calibration_time=SHORT_CAL, block_time=0.0)
    sim = _sim(SHORT_CAL + 24.0, [Fault(2, 'bias', SHORT_CAL + 8.0, size=10.0),
                                  Fault(4, 'bias', SHORT_CAL + 16.0, size=10.0)], seed=5)
    designers = (Given(), Given())
    ref = Monitor(cfg.geometry(), cfg.monitor_config(), designers[0])
    got = FastMonitor(cfg.geometry(), cfg.monitor_config(), designers[1])
    a, b = [], []
    for t, row in zip(sim.t, sim.measurements):
        if t >= SHORT_CAL + 12.0 and ref.threshold_source == 'bound':  # the exact B, at once
            args = (ref.config.detector, ref.geometry, ref.noise_std[ref.active])
            exact = th.design_b(6.0, ref.geometry, args[2], cfg.sample_rate,
                                cfg.false_alarm_mtbf)
            for d in designers:
                d._exact[design_key(*args)] = exact
        a.append(ref.update(float(t), row))
        b.append(got.update(float(t), row))
    compare_runs(a, b)
    compare_monitors(ref, got)
    evs = [e for r in a for e in r.events if e.reason.value == 'sprt']
    assert [(e.sensor_index, e.threshold_source) for e in evs] == [(2, 'bound'), (4, 'exact')]
    switched = [k for k in range(1, len(a)) if a[k].threshold < a[k - 1].threshold]
    assert switched and a[switched[0]].stamp >= SHORT_CAL + 12.0 and got.fast_epochs > 1000


def test_missing_invalid_samples_and_a_timeout():
    """
    Missing samples (NaN, not flagged), invalid ones (flagged), a gyro that stops for good.

    The stop is a timeout isolation: the core takes those epochs, the kernel the others.
    """
    sim = _sim(SHORT_CAL + 15.0, seed=7)
    rng = np.random.default_rng(7)
    y = sim.measurements.copy()
    invalid = np.zeros(y.shape, dtype=bool)
    drop = rng.random(y.shape) < 0.01
    y[drop] = np.nan
    bad = rng.random(y.shape) < 0.003
    y[bad] = np.nan
    invalid[bad] = True
    # gyro_2 stops: timeout, then its NaN is an inactive sensor's
    y[int((SHORT_CAL + 10.0) * 50):, 1] = np.nan
    ref, got, res = run_both(FdiConfig.defaults().replace(calibration_time=SHORT_CAL), sim.t, y,
                             invalid=invalid)
    reasons = [e.reason.value for r in res for e in r.events]
    assert 'timeout' in reasons
    assert got.fast_epochs > 700 and got.core_epochs > 150, (got.fast_epochs, got.core_epochs)


def test_stored_calibration_starts_compiled(nominal_run):
    """
    A stored calibration: monitoring (compiled) from the first epoch.

    The calibration is the one the nominal run's core Monitor stored (seed 3; before, a 40 s
    core run of its own on seed 9): a calibration of another run on other inputs (seed 10)
    either way, which is what a stored calibration is.
    """
    cfg = FdiConfig.defaults().replace(remeasure_noise=False)
    state = nominal_run[0].calibration_state()
    assert state is not None
    later = _sim(20.0, [Fault(3, 'bias', 10.0, size=10.0)], seed=10)
    ref, got, res = run_both(cfg, later.t, later.measurements, state=state)
    assert got.core_epochs <= 2 and any(r.events for r in res)


def test_stored_calibration_measures_its_noise_in_the_core_then_runs_compiled(nominal_run):
    """
    ``remeasure_noise`` (the default): the noise window's epochs in the core, the rest compiled.

    The same stored calibration and run as test_stored_calibration_starts_compiled, per element
    equal in both Monitors (run_both). That run's first isolation (2.76 s: a calibration of
    another simulated vehicle, whose errors differ) ends the window; the epochs after it are
    compiled, on the noise measured until then (never below the stored one).
    """
    cfg = FdiConfig.defaults()
    state = nominal_run[0].calibration_state()
    later = _sim(20.0, [Fault(3, 'bias', 10.0, size=10.0)], seed=10)
    ref, got, res = run_both(cfg, later.t, later.measurements, state=state)
    first = next(k for k, r in enumerate(res) if r.events)
    assert got.core_epochs == first + 1 and got.fast_epochs == len(res) - first - 1
    assert not got.noise_measuring
    assert np.all(got.noise_std >= np.asarray(state['noise_std']))


def test_paper_setup_modified_sprt_and_no_compensation():
    """
    FdiConfig.paper() with the modified SPRT, and with the raw parity (compensation none).

    The paper set-up: frozen X and b, no motion model, configured noise.
    """
    sim = _sim(SHORT_CAL + 10.0, [Fault(1, 'bias', SHORT_CAL + 2.0, size=10.0)], seed=11,
               cfg=FdiConfig.paper())
    for changes in ({'method': 'modified'}, {'compensation': 'none'}):
        cfg = FdiConfig.paper(calibration_time=SHORT_CAL, **changes)
        ref, got, _ = run_both(cfg, sim.t, sim.measurements)
        assert got.fast_epochs > 400


def test_unsynchronised_offsets_and_isolate_false():
    """
    Per-sample stamp offsets (unsynchronised devices' skew) and isolate=False (no action).

    isolate=False: alarms are not acted on.
    """
    sim = _sim(SHORT_CAL + 15.0, [Fault(5, 'bias', SHORT_CAL + 5.0, size=40.0)], seed=13)
    rng = np.random.default_rng(13)
    offsets = rng.uniform(-0.001, 0.001, size=sim.measurements.shape)
    ref, got, res = run_both(
        FdiConfig.defaults().replace(calibration_time=SHORT_CAL), sim.t, sim.measurements,
        offsets=offsets, isolate=False
    )
    assert (
        not any(r.events for r in res)
        and max(float(r.llr.max()) / r.threshold for r in res[-50:]) > 1
    )
    assert got.fast_epochs > 500


@pytest.mark.parametrize('changes', [{'method': 'glt'}, {'compensation': 'compensated'}])
def test_configurations_outside_the_kernel_run_the_core(changes):
    """
    GLT (or PX4, Nikiforov) and the compensated parity are not covered after calibration.

    The calibration is the same for every method: every monitoring epoch is the core's,
    with its results.
    """
    cfg = FdiConfig.paper(calibration_time=SHORT_CAL, **changes)
    sim = _sim(SHORT_CAL + 2.0, [Fault(2, 'bias', SHORT_CAL + 1.0, size=10.0)], seed=15, cfg=cfg)
    ref, got, res = run_both(cfg, sim.t, sim.measurements)
    monitoring = sum(1 for r in res if r.mode.value != 'calibrating')
    assert (
        monitoring > 50
        and got.core_epochs == monitoring
        and got.fast_epochs == len(sim.t) - monitoring
    )


# ------------------------------------------------------------------ assembler
def _accel_pipelines(duration: float, faults=(), gap=None, seed: int = 6,
                     calibration_time: float = 30.0):
    """
    Four IMUs (gyros and accelerometers with lever arms) turning at 50 Hz, through two pipelines.

    The core's and one with use_fast (both Monitors compiled); ``gap`` (t0, t1): 10 of the 12
    gyros missing then (no fused rate: the accelerometers' epochs held). Returns both pipelines
    and their results.
    """
    from redundant_imu_fdi.core.pipeline import FdiPipeline
    from redundant_imu_fdi.fast.swap import use_fast
    from redundant_imu_fdi.sim.specific_force import simulate_accel

    rot = [np.eye(3)]
    for axis in np.eye(3):
        k = np.cross(np.eye(3), axis)
        rot.append(np.eye(3) + math.sin(0.5) * k + (1 - math.cos(0.5)) * k @ k)
    pos = [[0.02, 0.01, 0.0], [-0.02, 0.01, 0.0], [0.02, -0.01, 0.005], [-0.02, -0.01, -0.005]]
    axes = np.vstack(rot)
    names = [f'imu{k + 1}_g{a}' for k in range(4) for a in 'xyz']
    topics = [f'/imu_{k + 1}/data' for k in range(4) for _ in range(3)]
    cfg = FdiConfig.from_mapping({
        'sensor_names': names, 'sensor_topics': topics, 'sensor_fields': ['x', 'y', 'z'] * 4,
        'sensor_axes': axes.ravel().tolist(), 'sample_rate': 50.0,
        'accel_names': [s.replace('_g', '_a') for s in names], 'accel_topics': topics,
        'accel_fields': ['x', 'y', 'z'] * 4, 'accel_axes': axes.ravel().tolist(),
        'accel_positions': np.repeat(np.asarray(pos), 3, axis=0).ravel().tolist(),
        'calibration_time': calibration_time,
    })
    traj = SmoothRandom(seed=seed, std=math.radians(30.0))
    g = simulate(axes, duration, 50.0, traj, noise_std=math.radians(0.2), errors=None, seed=seed,
                 t0=1.0)
    a = simulate_accel(axes, np.repeat(pos, 3, axis=0), duration, 50.0, traj, noise_std=0.06,
                       errors=None, seed=seed, t0=1.0, faults=list(faults))
    gyro = g.measurements.copy()
    if gap is not None:
        gyro[(g.t >= gap[0]) & (g.t < gap[1]), 2:] = np.nan
    ref, got = FdiPipeline(cfg), FdiPipeline(cfg)
    assert use_fast(got, 'test_fast_equivalence')
    runs = []
    for pipe in (ref, got):
        out = []
        for k in range(g.t.size):
            st = float(g.t[k])
            for i in range(12):
                if gyro[k, i] == gyro[k, i]:
                    out += pipe.push(i, st, float(gyro[k, i]))
            for i in range(12):
                out += pipe.push(12 + i, st, float(a.measurements[k, i]))
        runs.append(out + pipe.flush())
    return ref, got, runs[0], runs[1]


def test_accelerometer_monitor_compiled_gives_the_cores_results():
    """
    The accelerometers' Monitor compiled: per-epoch extra variance, held epochs, an isolation.

    Its calibration KF with the lever-arm compensation's variance in R, its monitoring with that
    variance in the test's, the epochs held while no fused gyro rate exists (the core's) and an
    accelerometer bias isolated with its device: per element as the core's, gyros and
    accelerometers (compare_runs' tolerance).

    A 10 s calibration (not the default 30 s: the same epochs of the same kinds, calibration
    warm-up, calibration, its end, held epochs, monitoring, an isolation, in 26 s instead of
    46 s of the two per-sample pipelines; what is compared does not depend on how long each
    lasts).
    """
    from redundant_imu_fdi.fast.monitor import FastMonitor as Fast

    fault = Fault(4, 'bias', 18.0, size=10.0)  # imu2_ax, 10 sigma (0.6 m/s^2)
    # calibration until 11.5 s; the gap in the monitoring
    ref, got, a, b = _accel_pipelines(26.0, [fault], gap=(14.0, 14.5), calibration_time=10.0)
    acc = got.accel_monitor
    assert isinstance(acc, Fast) and type(ref.accel_monitor) is Monitor
    compare_runs(a, b)
    compare_runs([r.accel for r in a], [r.accel for r in b])
    compare_monitors(ref.accel_monitor, acc)
    held = [r for r in b if not r.accel.processed and r.accel.mode.value == 'monitoring']
    isolated = {e.sensor_name for r in b for e in r.accel.events if e.reason == 'sprt'}
    assert len(held) >= 20 and isolated == {'imu2_ax', 'imu2_ay', 'imu2_az'}
    # compiled: the calibration after its warm-up and the monitoring; the core: the warm-up,
    # the held epochs, the calibration's end and the isolation's reconfiguration
    assert acc.fast_epochs > 1000 and acc.core_epochs < 200, (acc.fast_epochs, acc.core_epochs)


def test_accelerometer_monitor_with_the_low_frequency_test_compiled_gives_the_cores_results():
    """
    The accelerometers' Monitor with its low-frequency test (accel_block_time 0.5, opt-in).

    Four co-aligned IMUs' accelerometers at 50 Hz turning (specific force with gravity: the
    motion model's reference), each sample's own extra variance given (the lever-arm
    compensation's input), a 1.5 m/s^2 bias on one axis from 20 s: per element as the core,
    the block statistics included, and the isolation identical.
    """
    from redundant_imu_fdi.sim.specific_force import simulate_accel

    axes = np.tile(np.eye(3), (4, 1))
    names = [f'imu{k + 1}_g{a}' for k in range(4) for a in 'xyz']
    cfg = FdiConfig.from_mapping({
        'sensor_names': names, 'sensor_topics': [f'/imu_{k // 3 + 1}' for k in range(12)],
        'sensor_fields': ['x', 'y', 'z'] * 4, 'sensor_axes': axes.ravel().tolist(),
        'sample_rate': 50.0, 'accel_names': [s.replace('_g', '_a') for s in names],
        'accel_topics': [f'/imu_{k // 3 + 1}' for k in range(12)],
        'accel_fields': ['x', 'y', 'z'] * 4, 'accel_axes': axes.ravel().tolist(),
        'accel_positions': [0.0] * 36, 'calibration_time': SHORT_CAL, 'accel_block_time': 0.5})
    mc = cfg.accel_monitor_config()
    # the accelerometers' own block time; the gyros keep theirs (block_time, default 0.5 s)
    assert mc.block_time == 0.5 and cfg.monitor_config().block_time == cfg.block_time == 0.5
    traj = SmoothRandom(seed=6, std=math.radians(30.0))
    acc = simulate_accel(axes, np.zeros((12, 3)), 30.0, 50.0, traj, noise_std=0.06, errors=None,
                         seed=6, t0=1.0, faults=[Fault(4, 'bias', 20.0, size=1.5)])
    variance = np.full(12, 0.02 ** 2)
    ref, got = Monitor(cfg.accel_geometry(), mc), FastMonitor(cfg.accel_geometry(), mc)
    a, b = _run_with_block_statistics(ref, got, acc.t, acc.measurements, variance)
    compare_runs(a, b)
    compare_monitors(ref, got)
    isolated = {int(e.sensor_index) for r in a for e in r.events if e.reason == 'sprt'}
    assert isolated == {3, 4, 5}, isolated
    # the set left measures its block noise in flight (its window compiled, its end in the core)
    assert ref.block_measuring and got.block_measuring
    k_iso = next(k for k, r in enumerate(a) if r.events)
    assert got.fast_epochs > 0.8 * (k_iso - SHORT_CAL * 50.0), got.fast_epochs


def _stream(rng, m: int = 6, n: int = 2500, rate: float = 50.0) -> list[tuple[int, float, float]]:
    """
    Return a stream with jitter, missing, zero stamps, NaN, duplicates, a backward jump.

    Also one sensor's clock off for 2 s and another at 3x the rate for 2 s.
    """
    out, period = [], 1.0 / rate
    for k in range(n):
        base = 1.7e9 + k * period - (5.0 if 800 <= k < 900 else 0.0)
        for i in rng.permutation(m):
            r = rng.random()
            if r < 0.03:
                continue
            st = base + rng.uniform(-0.004, 0.004) + (0.3 if i == 2 and 1500 <= k < 1600 else 0.0)
            st = 0.0 if r > 0.995 else st
            v = float('nan') if 0.99 < r <= 0.995 else float(rng.normal())
            out.append((int(i), st, v))
            if 0.985 < r <= 0.99:
                out.append((int(i), st, v))
            if i == 4 and 2000 <= k < 2100:
                out += [(4, st + period / 3, v), (4, st + 2 * period / 3, v)]
    return out


def _set_key(s):
    return (s.stamp, np.nan_to_num(s.rates, nan=1e300).tolist(), s.invalid.tolist(), s.time_jump,
            None if s.offsets is None else s.offsets.tolist())


#: one limit per channel (gyros and accelerometers differ): |N(0, 1)| >= 1.5 on channel 1 and
#: >= 2 on channel 3 are saturated (~13 % and ~5 % of their samples), the others never
LIMITS = [0.0, 1.5, 0.0, 2.0, 0.0, 0.0]


@pytest.mark.parametrize('groups, limits', [(None, 0.0), ([0, 0, 0, 1, 1, 1], 0.0),
                                            (None, LIMITS)])
def test_assembler_kernel_gives_the_cores_sets(groups, limits):
    samples = _stream(np.random.default_rng(1))
    ref = SampleSetAssembler(6, 50.0, groups=groups, saturation_limit=limits)
    expected = [s for i, t, v in samples for s in ref.push(i, t, v)] + ref.flush()
    core = SampleSetAssembler(6, 50.0, groups=groups, saturation_limit=limits)
    batch = BatchAssembler(core)
    a = np.array(samples)
    sensor, stamp, value = a[:, 0].astype(np.int64), a[:, 1].copy(), a[:, 2].copy()
    got = []
    for j in range(0, len(samples), 997):
        for seg in batch.push_block(sensor[j:j + 997], stamp[j:j + 997], value[j:j + 997]):
            got += [seg.sample_set(k) for k in range(seg.n)] if isinstance(seg, SetBlock) else seg
    got += batch.flush()
    assert [_set_key(s) for s in got] == [_set_key(s) for s in expected]
    for name in ('received', 'rejected'):
        assert np.array_equal(getattr(ref, name), getattr(core, name)), name
    for r in REASONS:
        assert np.array_equal(ref.rejected_by_reason[r], core.rejected_by_reason[r]), r
    assert (ref.time_jumps, ref.emitted, ref.clock_alarms) == (
        core.time_jumps,
        core.emitted,
        core.clock_alarms,
    )
    assert (
        ref.time_jumps >= 1
        and ref.rejected_by_reason['clock'].sum() > 0
        and ref.rejected_by_reason['rate'].sum() > 0
    )
    assert batch.kernel_samples > 0.8 * len(samples) and batch.core_samples > 0
    saturated = ref.rejected_by_reason['saturated']
    assert (saturated[[1, 3]] > 50).all() if limits else not saturated.any()
    assert not saturated[[0, 2, 4, 5]].any()


# ------------------------------------------------------------------ bag reading
def _blocks_as_samples(bag, cfg) -> list[tuple[int, float, float]]:
    blocks = sample_blocks(
        bag, sample_plan(bag, cfg.sensor_topics, cfg.sensor_types, cfg.sensor_fields)
    )
    assert blocks is not None
    out = []
    for s, t, v in blocks:
        out += list(zip(s.tolist(), t.tolist(), v.tolist()))
    return out


def _same_samples(a, b) -> bool:
    return len(a) == len(b) and all(
        x[0] == y[0] and x[1] == y[1] and (x[2] == y[2] or (x[2] != x[2] and y[2] != y[2]))
        for x, y in zip(a, b)
    )


@pytest.mark.parametrize(
    'bag, params',
    [
        ('bias_fault.mcap', None),
        ('two_imus.mcap', 'two_imus.yaml'),
        ('mimu4444_exp1_excerpt.mcap', 'mimu4444_exp1_excerpt.params.yaml'),
    ],
)
def test_block_reader_gives_the_reference_samples(bag, params):
    cfg = FdiConfig.from_yaml(str(BAGS / params)) if params else FdiConfig.defaults()
    ref = list(
        read_samples(BAGS / bag, cfg.sensor_topics, cfg.sensor_types, cfg.sensor_fields)
    )
    assert _same_samples(_blocks_as_samples(BAGS / bag, cfg), ref) and len(ref) > 1000


@pytest.mark.parametrize('kind', ['vector3_stamped', 'float64'])
def test_block_reader_other_message_types(tmp_path, kind):
    from redundant_imu_fdi.bag.synth import write_sim_bag

    cfg = FdiConfig.defaults().replace(sensor_types=(kind,) * 6)
    sim = _sim(4.0, seed=2)
    sim.measurements[5:9, 2] = np.nan
    bag = write_sim_bag(tmp_path / 'b.mcap', sim, msg_type=kind)
    ref = list(read_samples(bag, cfg.sensor_topics, cfg.sensor_types, cfg.sensor_fields))
    assert _same_samples(_blocks_as_samples(bag, cfg), ref) and len(ref) == 6 * len(sim.t)


def test_block_reader_leaves_db3_to_the_reference(tmp_path):
    from redundant_imu_fdi.bag.synth import write_sim_bag

    cfg = FdiConfig.defaults()
    bag = write_sim_bag(tmp_path / 'b.db3', _sim(2.0), storage='sqlite3')
    assert (
        sample_blocks(
            bag, sample_plan(bag, cfg.sensor_topics, cfg.sensor_types, cfg.sensor_fields)
        )
        is None
    )


def _bag_directory(path: Path, parts: list) -> Path:
    """
    Write a rosbag2 directory of one .mcap per SimResult in ``parts`` (metadata.yaml lists them).

    The layout ``ros2 bag record`` writes when it splits a recording (max bag size / duration).
    """
    import shutil

    from redundant_imu_fdi.bag.synth import write_sim_bag
    import yaml

    docs = []
    for k, sim in enumerate(parts):
        one = write_sim_bag(path.parent / f'{path.name}_part{k}', sim)
        docs.append(yaml.safe_load((one / 'metadata.yaml').read_text()))
        if k == 0:
            shutil.move(str(one), str(path))
        else:
            shutil.move(str(one / f'{one.name}.mcap'), str(path / f'{one.name}.mcap'))
            shutil.rmtree(one)
    meta = docs[0]['rosbag2_bagfile_information']
    for d in docs[1:]:
        other = d['rosbag2_bagfile_information']
        meta['files'] += other['files']
        meta['relative_file_paths'] += other['relative_file_paths']
        meta['message_count'] += other['message_count']
        counts = {t['topic_metadata']['name']: t['message_count']
                  for t in other['topics_with_message_count']}
        for t in meta['topics_with_message_count']:
            t['message_count'] += counts.get(t['topic_metadata']['name'], 0)
    (path / 'metadata.yaml').write_text(yaml.safe_dump(docs[0]))
    return path


@pytest.mark.parametrize('files', [1, 3])
def test_block_reader_covers_a_bag_directory_of_one_or_several_mcap_files(tmp_path, files):
    cfg = FdiConfig.defaults()
    parts = [simulate(cfg.geometry(), 2.0, cfg.sample_rate, SmoothRandom(seed=20 + k),
                      seed=20 + k, t0=2.0 * k) for k in range(files)]
    bag = _bag_directory(tmp_path / 'recorded', parts)
    assert sorted(p.suffix for p in bag.iterdir()) == ['.mcap'] * files + ['.yaml']
    ref = list(read_samples(bag, cfg.sensor_topics, cfg.sensor_types, cfg.sensor_fields))
    assert len(ref) == 6 * sum(len(p.t) for p in parts)
    assert _same_samples(_blocks_as_samples(bag, cfg), ref)


# ------------------------------------------------------------------ replay --summary-only
def _replay(bag: Path, out: Path, params: str | None, compiled: bool) -> dict:
    assert _replay_status(bag, out, params, compiled) == 0
    return json.loads((out / 'summary.json').read_text())


def _replay_status(bag: Path, out: Path, params: str | None, compiled: bool) -> int:
    """Run ``replay --summary-only`` in this process, the compiled path on or off: its status."""
    key = fast.DISABLE_ENV
    old = os.environ.get(key)
    try:
        if compiled:
            os.environ.pop(key, None)
        else:
            os.environ[key] = '1'
        fast._STATE.clear()
        argv = ['replay', str(bag), '--out', str(out), '--summary-only'] + (
            ['--params', params] if params else []
        )
        return main(argv)
    finally:
        if old is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = old
        fast._STATE.clear()


def _same_summary(a: dict, b: dict) -> None:
    assert set(a) == set(b)
    for k in a:
        if k in TIMING:
            continue
        assert a[k] == b[k] or _float_close(a[k], b[k]), (k, a[k], b[k])


def _float_close(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=RTOL, abs_tol=0.0)
    if isinstance(a, dict) and isinstance(b, dict) and set(a) == set(b):
        return all(a[k] == b[k] or _float_close(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return all(x == y or _float_close(x, y) for x, y in zip(a, b))
    return False


@pytest.mark.parametrize(
    'bag, params',
    [
        ('bias_fault.mcap', None),
        ('two_imus.mcap', 'two_imus.yaml'),
        ('mimu4444_exp1_excerpt.mcap', 'mimu4444_exp1_excerpt.params.yaml'),
    ],
)
def test_summary_only_compiled_is_the_reference(summaries, bag, params):
    ref, got = summaries(bag, params)
    _same_summary(ref, got)
    assert got['epochs'] > 1000


@pytest.fixture(scope='module')
def summaries(tmp_path_factory):
    """
    Return (reference, compiled) ``replay --summary-only`` summaries of a bag, each replayed once.

    test_largest_llr_fraction reads the same two replays of bias_fault.mcap that
    test_summary_only_compiled_is_the_reference compares: a replay is deterministic (offline
    it waits for the exact B), so a second one would give the same summary.
    """
    done: dict = {}

    def get(bag: str, params: str | None) -> tuple[dict, dict]:
        if (bag, params) not in done:
            out = tmp_path_factory.mktemp('summary')
            p = str(BAGS / params) if params else None
            done[bag, params] = tuple(
                _replay(BAGS / bag, out / name, p, compiled=compiled)
                for name, compiled in (('ref', False), ('fast', True))
            )
        return done[bag, params]

    return get


@pytest.mark.parametrize('compiled', [False, True], ids=['reference', 'compiled'])
def test_largest_llr_fraction_counts_the_epochs_that_decided(summaries, compiled):
    # an SPRT isolation's llr is at or over its B at the epoch that decided: the summary's
    # largest llr / B (the fleet's ranking) is at least that, not the llr over the B of the set
    # left after the isolation
    s = summaries('bias_fault.mcap', None)[compiled]
    sprt = [e for e in s['isolations'] if e['reason'] == 'sprt']
    assert sprt and s['threshold_final'] != s['threshold']
    decided = max(e['llr'] / e['threshold'] for e in sprt)
    assert decided >= 1.0
    assert s['max_llr_fraction_of_threshold'] >= decided
    assert all(e['threshold_source'] == 'exact' for e in s['isolations'])  # offline: waited


def test_summary_only_corrupt_bag_fails_as_the_reference(tmp_path, capsys):
    """
    A chunk the block reader cannot read.

    The reference reader takes over at the same sample and reports its own error. Both runs
    in this process through the CLI's main (not two interpreters: the status and the error
    line are main's, which the console script returns and prints as they are).
    """
    data = bytearray((BAGS / 'bias_fault.mcap').read_bytes())
    mid = len(data) // 2
    data[mid:mid + 4096] = bytes(4096)
    bag = tmp_path / 'corrupt.mcap'
    bag.write_bytes(bytes(data))
    errors = []
    for compiled in (False, True):
        capsys.readouterr()
        status = _replay_status(bag, tmp_path / str(compiled), None, compiled)
        errors.append((status, capsys.readouterr().err.strip().splitlines()[-1]))
    assert errors[0] == errors[1] and errors[0][0] != 0, errors


def test_without_numba_the_reference_runs_and_says_so(tmp_path, capsys):
    """
    The compiled path off (as without numba): one line on stderr, the same summary.

    In this process through the CLI's main, as the corrupt-bag test (the console script returns
    main's status and prints what it prints; test_cli.py starts the script itself).
    """
    capsys.readouterr()
    assert _replay_status(BAGS / 'nominal.mcap', tmp_path / 'ref', None, compiled=False) == 0
    err = capsys.readouterr().err
    assert 'runs the pure-Python reference path' in err and fast.DISABLE_ENV in err, err
    got = _replay(BAGS / 'nominal.mcap', tmp_path / 'fast', None, compiled=True)
    assert 'reference path' not in capsys.readouterr().err
    _same_summary(json.loads((tmp_path / 'ref' / 'summary.json').read_text()), got)


def test_the_per_sample_kernel_refuses_an_array_it_cannot_read_in_c_order():
    """monitor_one hands its arguments on without a MemInfo (_bare): C-ordered ones only."""
    from redundant_imu_fdi.fast import monitor_kernel as mk

    strided = np.zeros((4, 6))[:, ::2]
    with pytest.raises(ValueError, match='C-contiguous'):
        mk._bare(strided)
    a = np.arange(6.0).reshape(2, 3)
    assert np.array_equal(mk._bare(a), a)
