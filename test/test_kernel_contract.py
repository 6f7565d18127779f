"""
The compiled Monitor's contract with the core: shapes, ring lengths, randomized equivalence.

Shapes are checked at the kernel's boundary; the rings wrap at the core's length.

The randomized test (hypothesis, derandomized: the same 25 scenarios every run, so a failure
repeats) draws geometry (the six dodecahedron gyros, or 2-4 co-aligned 3-axis IMUs), noise
(level, configured or estimated), faults (bias, stuck, noise), dropouts (missing and flagged
samples, a sensor that stops), motion, and the kernel's options (method, compensation,
motion model, tracking, the low-frequency test's block_time: off, 0.3 s or 0.5 s). Both
Monitors get the same epochs; every epoch's results are compared per element against that
epoch's own scale of the quantity (its largest magnitude in that epoch; for the parities,
V m - X w - b, at least the raw parity's and the epoch's rate's, the size of the terms the
subtraction cancels), to RTOL = 1e-11: the kernel does the
core's arithmetic with BLAS for the products as numpy's @, so what differs are loop-ordered
sums, ~1e-16 relative, carried on by the tracking and the CUSUMs for a few hundred epochs.
The core's own sums are not fixed either: numpy's and OpenBLAS's vector loops can group terms
by where an array happens to sit in memory, so the same scenario run after other tests in one
process differs from the kernel by up to 3.4e-12 of the scale where run alone it stays below
1e-12 (seen in a full suite run: motion_std, llr and a block statistic, 1.1-3.4e-12); 1e-11
leaves that a factor 3 and is still 1e-8 of any difference a wrong index or a missing term
makes (1e-3 of the scale or more).
The llr's scale is at least the epoch's threshold B, the level the statistic is compared
with, times the number of epochs the statistic has summed so far: each epoch adds an
increment gain |p| - drift whose two terms are each of order B at most (a larger one decides
at once) and cancel, each carrying the parity's relative difference of about 1e-12, so the
paths may drift apart by up to 1e-11 B per epoch summed, not by 1e-11 of the statistic's
present value (seen: 1.4e-11 on an llr of 0.36 after one increment of 6 gyros at 1e-5 rad/s).
A difference of 1e-11 of that scale cannot move a decision, and the decisions themselves are
compared exactly: modes, active sets, thresholds, events and counters must be identical.
The block statistics S_j (block_time > 0) are compared the same way, their scale B_b times
the blocks summed so far (one increment of order B_b each), at every third epoch: reading
them hands the state back to the core, and the two epochs between run on the per-sample path
without a hand-over, as a node runs.
"""
from __future__ import annotations

import math
import re

from compiled_path import require_numba
from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

require_numba()

from redundant_imu_fdi.config import FdiConfig  # noqa: E402
from redundant_imu_fdi.core import decision as core_decision  # noqa: E402
from redundant_imu_fdi.core import monitor as core_monitor  # noqa: E402
from redundant_imu_fdi.core.monitor import Mode, Monitor  # noqa: E402
from redundant_imu_fdi.fast import monitor_kernel as mk  # noqa: E402
from redundant_imu_fdi.fast.monitor import FastMonitor  # noqa: E402
from redundant_imu_fdi.sim import ConstantRate, Fault, simulate, SmoothRandom  # noqa: E402

RTOL = 1e-11
ARRAYS = ('fused_rate', 'fused_covariance', 'parity', 'modified_parity', 'controlled_parity',
          'llr')
DEG = np.pi / 180.0
RATE = 50.0


def _config(n_imus: int, calibration_time: float, noise: float, **params) -> FdiConfig:
    """Six dodecahedron gyros (n_imus 0) or n_imus co-aligned 3-axis IMUs."""
    d = {'calibration_time': calibration_time, 'noise_std': [noise], **params}
    if n_imus:
        d.update(
            sensor_names=[f'imu{i}_{a}' for i in range(n_imus) for a in 'xyz'],
            sensor_topics=[f'/imu{i}/data' for i in range(n_imus) for _ in 'xyz'],
            sensor_types=['imu'],
            sensor_fields=['x', 'y', 'z'] * n_imus,
            sensor_axes=[float(v) for v in np.tile(np.eye(3), (n_imus, 1)).ravel()],
        )
    return FdiConfig.from_mapping(d)


class _Epochs:
    """
    The core's (a) and the compiled path's (b) results of one run, epoch by epoch.

    :meth:`add` compares an epoch's decisions at once (modes, stamps, thresholds, events);
    :meth:`check` its arrays, all epochs stacked (the same element-wise comparison as one epoch
    at a time, at a fraction of its numpy calls).
    """

    def __init__(self) -> None:
        self.a: list = []
        self.b: list = []
        self.travel: list[float] = []

    def add(self, a, b, k: int, travel: float = 0.0) -> None:
        """
        Compare epoch ``k``'s decisions; keep its arrays for :meth:`check`.

        ``travel``: B times the epochs the core's llr has summed up to this one (its rounding).
        """
        assert k == len(self.a)
        assert a.mode == b.mode and a.processed == b.processed and a.calibrated == b.calibrated, k
        assert a.stamp == b.stamp, k
        assert a.threshold == b.threshold or (a.threshold != a.threshold and b.threshold
                                              != b.threshold), k
        ms = max(abs(a.motion_std), abs(b.motion_std))
        assert abs(a.motion_std - b.motion_std) <= RTOL * ms or a.motion_std == b.motion_std, k
        ea = [(e.sensor_index, str(e.reason), e.stamp, e.onset_stamp, e.active_sensors, e.device)
              for e in a.events]
        eb = [(e.sensor_index, str(e.reason), e.stamp, e.onset_stamp, e.active_sensors, e.device)
              for e in b.events]
        assert ea == eb, k
        self.a.append(a)
        self.b.append(b)
        self.travel.append(travel)

    def _stack(self, f: str) -> tuple[np.ndarray, np.ndarray]:
        return (np.array([np.asarray(getattr(r, f)) for r in self.a]),
                np.array([np.asarray(getattr(r, f)) for r in self.b]))

    def check(self) -> None:
        """Compare every epoch's arrays: exactly (active, present), else to RTOL of its scale."""
        if not self.a:
            return
        for f in ('active', 'present'):
            x, y = self._stack(f)
            bad = np.flatnonzero((x != y).reshape(len(x), -1).any(axis=1))
            assert bad.size == 0, (int(bad[0]), f)
        rate_scale = np.abs(np.nan_to_num(self._stack('fused_rate')[0])).reshape(
            len(self.a), -1).max(axis=1, initial=0.0)
        threshold = np.array([r.threshold for r in self.a], float)
        scales = {}
        for f in ARRAYS:
            x, y = (v.astype(float).reshape(len(self.a), -1) for v in self._stack(f))
            nan = np.isnan(x) != np.isnan(y)
            assert not nan.any(), (int(np.flatnonzero(nan.any(axis=1))[0]), f)
            x, y = np.nan_to_num(x), np.nan_to_num(y)
            scale = scales[f] = np.maximum(np.abs(x).max(axis=1, initial=0.0),
                                           np.abs(y).max(axis=1, initial=0.0))
            if f in ('parity', 'modified_parity', 'controlled_parity'):  # V m - X w - b
                scale = np.maximum.reduce([scale, scales['parity'], rate_scale])
            if f == 'llr':  # the statistic's own scale is B, the level it is compared with
                scale = np.maximum.reduce([scale, np.array(self.travel),
                                           np.where(np.isfinite(threshold), threshold, 1.0)])
            err = np.abs(x - y).max(axis=1, initial=0.0)
            bad = np.flatnonzero(~((err <= RTOL * scale) | (err == 0.0)))
            assert bad.size == 0, (int(bad[0]), f, float(err[bad[0]]), float(scale[bad[0]]))


@st.composite
def scenarios(draw) -> dict:
    """One randomized run: geometry, noise, motion, faults, dropouts, kernel options."""
    n_imus = draw(st.sampled_from([0, 2, 3, 4]))
    m = 6 if n_imus == 0 else 3 * n_imus
    calibration = draw(st.sampled_from([4.0, 6.0]))
    duration = calibration + draw(st.floats(8.0, 14.0))
    noise = 10.0 ** draw(st.floats(-5.0, -2.5))  # rad/s per sample: tactical to MEMS grade
    faults = []
    for _ in range(draw(st.integers(0, 2))):
        kind = draw(st.sampled_from(['bias', 'stuck', 'noise']))
        size = draw(st.floats(3.0, 20.0)) if kind != 'noise' else draw(st.floats(2.0, 8.0))
        faults.append(Fault(draw(st.integers(0, m - 1)), kind,
                            draw(st.floats(calibration + 0.5, duration - 1.0)), size=size))
    motion = draw(st.sampled_from(['rest', 'constant', 'smooth']))
    return {
        'n_imus': n_imus,
        'm': m,
        'calibration': calibration,
        'duration': duration,
        'noise': noise,
        'configured_noise': draw(st.booleans()),
        'faults': faults,
        'motion': motion,
        'motion_std': draw(st.floats(1.0, 30.0)) * DEG,
        'missing': draw(st.sampled_from([0.0, 0.002, 0.02])),
        'flagged': draw(st.sampled_from([0.0, 0.005])),
        'stops': draw(st.one_of(st.none(), st.integers(0, m - 1))),
        'method': draw(st.sampled_from(['advanced', 'modified'])),
        'compensation': draw(st.sampled_from(['modified', 'none'])),
        'motion_model': draw(st.booleans()),
        'tracking_time': draw(st.sampled_from([0.0, 20.0])),
        'seed': draw(st.integers(0, 2**16)),
        'block_time': draw(st.sampled_from([0.0, 0.3, 0.5])),
    }


@settings(max_examples=25, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(s=scenarios())
def test_fast_monitor_equals_the_core_monitor_per_element(s):
    """The compiled and the core Monitor give the same epochs on a randomized scenario."""
    cfg = _config(s['n_imus'], s['calibration'], s['noise'] if s['configured_noise'] else 0.0,
                  method=s['method'], compensation=s['compensation'],
                  motion_model=s['motion_model'], tracking_time=s['tracking_time'],
                  block_time=s['block_time'])
    trajectory = {
        'rest': ConstantRate((0.0, 0.0, 0.0)),
        'constant': ConstantRate((s['motion_std'], -0.5 * s['motion_std'], 0.2 * s['motion_std'])),
        'smooth': SmoothRandom(std=s['motion_std'], seed=s['seed']),
    }[s['motion']]
    sim = simulate(cfg.geometry(), s['duration'], RATE, trajectory, noise_std=s['noise'],
                   faults=s['faults'], seed=s['seed'])
    rng = np.random.default_rng(s['seed'])
    y = sim.measurements.copy()
    y[rng.random(y.shape) < s['missing']] = np.nan
    invalid = rng.random(y.shape) < s['flagged']
    y[invalid] = np.nan
    if s['stops'] is not None:  # a sensor that stops for good: a timeout isolation
        y[int((s['duration'] - 2.0) * RATE):, s['stops']] = np.nan
    ref = Monitor(cfg.geometry(), cfg.monitor_config())
    got = FastMonitor(cfg.geometry(), cfg.monitor_config())
    travel = 0.0
    blocks = _BlockStatistics(s['block_time'] * RATE)
    epochs = _Epochs()
    for k in range(len(sim.t)):
        flags = invalid[k] if invalid[k].any() else None
        try:
            a = ref.update(float(sim.t[k]), y[k], flags)
        except ValueError as e:  # the core refuses (a set it cannot design for): so must this
            with pytest.raises(type(e), match=re.escape(str(e))):
                got.update(float(sim.t[k]), y[k], flags)
            break
        b = got.update(float(sim.t[k]), y[k], flags)
        if math.isfinite(a.threshold):
            travel += a.threshold
        epochs.add(a, b, k, travel)
        blocks.add(ref, got, k)
    epochs.check()
    assert got.fast_epochs > 0  # the compiled path ran (every scenario here is covered)
    assert ref.mode == got.mode and ref.epochs == got.epochs
    assert np.array_equal(ref.active, got.active)
    for name in ('samples', 'invalid', 'missing'):
        assert np.array_equal(getattr(ref, name), getattr(got, name)), name


class _BlockStatistics:
    """The low-frequency test's S_j of both Monitors, compared at every third epoch."""

    def __init__(self, n_block: float) -> None:
        self.n_block = n_block
        self.travel = 0.0  # B_b per block summed so far

    def add(self, ref: Monitor, got: FastMonitor, k: int) -> None:
        sa = ref.block_statistic
        if sa is None:
            return
        self.travel += ref.block_threshold / self.n_block
        if k % 3:
            return
        sb = got.block_statistic
        assert sb is not None, k
        scale = max(ref.block_threshold, self.travel, float(np.abs(sa).max()))
        err = float(np.abs(sa - sb).max())
        assert err <= RTOL * scale or err == 0.0, (k, err, scale)


# ------------------------------------------------------------------ shapes at the boundary
def _monitor_pair(n: int = 20) -> tuple[Monitor, FastMonitor, np.ndarray, np.ndarray]:
    """
    Return a core and a compiled Monitor (calibration 2 s, noise configured) and their data.

    Tracking off: 2 s of slow motion leave X unseen in one direction (0.46 of its prior), and
    with tracking the KF would go on learning in the core (core/compensator.py ``learning``).
    """
    cfg = _config(0, 2.0, 5e-4, tracking_time=0.0)
    sim = simulate(cfg.geometry(), 2.0 + n / RATE, RATE, SmoothRandom(seed=4), noise_std=5e-4,
                   seed=4)
    return (Monitor(cfg.geometry(), cfg.monitor_config()),
            FastMonitor(cfg.geometry(), cfg.monitor_config()), sim.t, sim.measurements)


@pytest.mark.parametrize('module, name, argument', [
    (core_monitor, 'STAMP_RING', 'monitor.stamp_ring'),
    (core_decision, 'RING', 'guard.ring'),
])
def test_a_ring_of_another_length_than_the_kernels_is_refused(monkeypatch, module, name,
                                                              argument):
    """The core allocating a ring the kernel was not built for: an error naming the array."""
    monkeypatch.setattr(module, name, 64)
    _, got, t, y = _monitor_pair()
    with pytest.raises(ValueError, match=f'monitor kernel argument {re.escape(argument)}: shape'):
        for k in range(len(t)):
            got.update(float(t[k]), y[k])


def test_the_kernel_indexes_the_rings_by_their_own_length(monkeypatch):
    """
    Rings of 64 epochs in core and kernel alike: the kernel wraps where the core does.

    A kernel that wrapped at a length of its own would write past these arrays or read
    other epochs' stamps (the onset estimate) and parity (the guard's consistency check).
    """
    for module, name in ((core_monitor, 'STAMP_RING'), (core_decision, 'RING'),
                         (mk, 'STAMP_RING'), (mk, 'GUARD_RING')):
        monkeypatch.setattr(module, name, 64)
    # the unbounded test (evidence_time 0): the 12 sigma bias meets a sensitivity of 0.2 after
    # this short calibration in motion, and the isolation it needs comes 5.9 s after onset;
    # the per-sample test alone (block_time 0): its rings are the subject
    cfg = _config(0, 3.0, 5e-4, evidence_time=0.0, block_time=0.0)
    sim = simulate(cfg.geometry(), 12.0, RATE, SmoothRandom(seed=6), noise_std=5e-4, seed=6,
                   faults=[Fault(2, 'bias', 6.0, size=12.0)])
    ref = Monitor(cfg.geometry(), cfg.monitor_config())
    got = FastMonitor(cfg.geometry(), cfg.monitor_config())
    events, epochs = [], _Epochs()
    for k in range(len(sim.t)):
        a = ref.update(float(sim.t[k]), sim.measurements[k])
        b = got.update(float(sim.t[k]), sim.measurements[k])
        epochs.add(a, b, k)
        events += a.events
    epochs.check()
    assert got.fast_epochs > 300 and got._ring.shape == (64,)
    assert [e.reason.value for e in events] == ['sprt'], events


@pytest.mark.parametrize('field, bad', [
    ('rates', lambda n, m: np.zeros((n, m - 1))),
    ('stamps', lambda n, m: np.zeros((n, 1))),
    ('invalid', lambda n, m: np.zeros((n, m + 1), dtype=bool)),
    ('out', lambda n, m: np.zeros((n - 1, mk.out_width(m)))),
])
def test_run_kernel_refuses_inputs_of_the_wrong_shape(field, bad):
    """A block the kernel would index past its end is refused before it runs, by name."""
    ref, got, t, y = _monitor_pair()
    for k in range(len(t) - 5):  # into MONITORING, the pack built
        ref.update(float(t[k]), y[k])
        got.update(float(t[k]), y[k])
    assert got.covered()
    n, m = 5, got.m
    args = {'stamps': t[-n:], 'rates': y[-n:], 'invalid': np.zeros((n, m), dtype=bool),
            'out': np.empty((n, mk.out_width(m)))}
    args[field] = bad(n, m)
    with pytest.raises(ValueError, match=f'monitor kernel (input|output) {field}: shape'):
        got.run_kernel(args['stamps'], args['rates'], args['invalid'], None,
                       np.zeros(len(args['stamps']), dtype=bool), args['out'])


def test_a_strided_row_runs_as_a_c_ordered_one_and_a_strided_block_is_refused():
    """
    Rows of a Fortran-ordered array (a recording's columns stacked): the kernel gets C rows.

    Per epoch the same results as the core's (compare_runs' tolerance). A strided block handed to
    run_kernel is refused by name: numba would compile a second specialization for it (25-30 s
    of CPU at its first call, seen on a 12-gyro recording) and walk it strided.
    """
    from test_fast_equivalence import compare_runs

    ref, got, t, y = _monitor_pair()
    y = np.asfortranarray(y)
    assert not y[0].flags.c_contiguous
    a, b = [], []
    for k in range(len(t) - 5):
        a.append(ref.update(float(t[k]), y[k]))
        b.append(got.update(float(t[k]), y[k]))
    compare_runs(a, b)
    assert got.covered() and got.fast_epochs > 10
    n, m = 5, got.m
    with pytest.raises(ValueError, match='monitor kernel input rates: not C-contiguous'):
        got.run_kernel(t[-n:], np.asfortranarray(y[-n:]), None, None, np.zeros(n, dtype=bool),
                       np.empty((n, mk.out_width(m))))


@pytest.mark.parametrize('field', ['rates', 'invalid', 'variance'])
def test_a_calibration_epoch_row_of_the_wrong_length_is_refused_before_the_kernel(field):
    """
    The per-sample path hands the kernel one epoch's rows unchecked only when they are (m,).

    FastMonitor.update skips monitor_kernel.check_epoch_inputs for rows it checked itself (m,):
    a row of another length still reaches that check and is refused by name, in a calibration
    epoch (the kernel's KF path) as in a monitoring one; the next right row runs compiled.
    """
    from test_fast_equivalence import compare_runs

    ref, got, t, y = _monitor_pair()
    k0 = 50  # of the 100 calibration epochs (2 s at RATE): compiled, the pack built
    for k in range(k0):
        ref.update(float(t[k]), y[k])
        got.update(float(t[k]), y[k])
    assert got.mode is Mode.CALIBRATING and got.state is not None
    m, compiled = got.m, got.fast_epochs
    rows = {'rates': y[k0], 'invalid': np.zeros(m, dtype=bool), 'variance': None}
    rows[field] = np.zeros(m + 1, dtype=bool if field == 'invalid' else float)
    with pytest.raises(ValueError, match=f'monitor kernel input {field}: shape'):
        got.update(float(t[k0]), rows['rates'], rows['invalid'], variance=rows['variance'])
    a = ref.update(float(t[k0]), y[k0])
    b = got.update(float(t[k0]), y[k0])
    assert got.fast_epochs == compiled + 1
    compare_runs([a], [b])


@pytest.mark.parametrize('n_imus', [0, 2, 3, 4])
def test_pack_sizes_are_the_cursors_of_the_pack(n_imus):
    """
    pack_sizes counts what FastMonitor packs, calibrating and monitoring, 1-4 devices.

    Three IMUs: one removal unit per channel (core/variance.py), nine, not three.
    """
    cfg = _config(n_imus, 2.0, 5e-4, tracking_time=0.0)  # as _monitor_pair
    got = FastMonitor(cfg.geometry(), cfg.monitor_config())
    sim = simulate(cfg.geometry(), 2.5, RATE, SmoothRandom(seed=4), noise_std=5e-4, seed=4)
    seen = set()
    for k in range(len(sim.t)):
        got.update(float(sim.t[k]), sim.measurements[k])
        if got.state is None:
            continue
        cf, ci = got.state.cf, got.state.ci
        ma = int(ci[mk.CI_MA])
        calibrating = bool(ci[mk.CI_CALIBRATING])
        seen.add(calibrating)
        want = mk.pack_sizes(ma, int(ci[mk.CI_NDEV]), int(ci[mk.CI_DMAX]), calibrating)
        assert (cf.size, ci.size) == want and ma == got.m
    assert seen == {True, False}
