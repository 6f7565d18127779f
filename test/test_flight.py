"""
The Monitor on quadrotor flights (four co-aligned consumer IMUs, 120 Hz).

Synthetic flights (sim/flight.py: motion from the first sample, heavy-tailed vibration and
bursts, unsynchronised IMUs) run anywhere; the shared recordings
(../shared/realdata/ansfl_quad) are replayed when present and skipped with a reason when not.
Every run: formats/ansfl_quad.py -> cli.realdata.evaluate (the offline pipeline), with only the
user-level parameters of cli.results_flight.USER. The whole-flight replays and the study's
section are marked slow (about a minute each on a loaded machine).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from redundant_imu_fdi.cli import results_flight as rf
from redundant_imu_fdi.cli.common import CliError
from redundant_imu_fdi.cli.realdata import evaluate
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.monitor import Monitor
from redundant_imu_fdi.core.sequential import bound_steps, GROSS_SHARE, GROSS_Z, ParitySPRT
from redundant_imu_fdi.formats import ansfl_quad, detect
from redundant_imu_fdi.sim.flight import flight, FlightSpec, write_csv
from script_loader import load_script

DEG = math.pi / 180.0
SHARED = Path(__file__).resolve().parents[1] / '..' / 'shared' / 'realdata' / 'ansfl_quad'
needs_shared = pytest.mark.skipif(
    not (SHARED / 'Horizontal' / 'path_2' / 'IMU_1.csv').is_file(),
    reason='../shared/realdata/ansfl_quad not present (the flights are not committed)',
)


@pytest.fixture(scope='module')
def synthetic(tmp_path_factory) -> Path:
    """Return IMU_1.csv of a 20 s synthetic flight (seed 1) in the recordings' layout."""
    t, g, a = flight(FlightSpec(duration=20.0, seed=1))
    return write_csv(tmp_path_factory.mktemp('flight'), t, g, a)


def _run(rec: Path, inject=(), end=None, accel=False, **extra):
    params = {**rf._extra('default', accel), **extra}
    return evaluate(rec, params, list(inject), fmt='ansfl_quad', end=end)


# ------------------------------------------------------------------ the format
def test_flight_folder_reads_as_four_imus(synthetic):
    rec = ansfl_quad.load_recording(synthetic)
    assert detect(synthetic).name == 'ansfl_quad'
    assert [imu.name for imu in rec.imus] == ['imu_1', 'imu_2', 'imu_3', 'imu_4']
    t, g, _ = flight(FlightSpec(duration=20.0, seed=1))
    # deg/s in the file, rad/s read back (9 significant digits written)
    np.testing.assert_allclose(rec.imus[2].gyro, g[:, 2], rtol=1e-7, atol=1e-9)
    assert rec.sample_rate() == pytest.approx(120.0, rel=1e-6)


# ------------------------------------------------------------------ heavy tails (item 4)
def _capped_detector(n: float = 30.0, n_d: float = 120.0) -> ParitySPRT:
    g = Geometry.from_axes(np.tile(np.eye(3), (4, 1)))
    det = ParitySPRT(g, np.full(12, 1.0), 6.0, 25.0)
    det.limit_increment(n, n_d)
    return det


def test_increment_cap_needs_evidence_time_of_samples():
    """
    With limit_increment(n, n_d) no run of fewer than n non-gross samples reaches B.

    The cap is B / (n - 1/8), the floor a quarter of it (bound_steps): the n-th capped sample
    passes B by an eighth of a step, not by a rounding error.
    """
    det = _capped_detector()
    st = det.init_state()
    burst = np.zeros(12)
    burst[4] = 0.999 * GROSS_Z * det.sigma_p[4]  # just short of gross: capped
    for k in range(29):
        det.step(st, burst, k)
    assert st.llr[4] < det.threshold  # 29 samples: short of B by construction
    assert st.llr[4] == pytest.approx(29 * det.threshold / 29.875)
    det.step(st, burst, 29)
    assert st.llr[4] >= det.threshold  # the 30th passes it: the cost is n samples
    det.step(st, np.zeros(12), 30)  # an ordinary sample takes back at most a quarter step
    assert st.llr[4] == pytest.approx(29.75 * det.threshold / 29.875)


@pytest.mark.parametrize('pattern, alarm', [
    ('c' * 60, True), ('c' * 59 + 'f' * 4 + 'c' * 2, True), ('c' * 59 + 'f' * 5 + 'c' * 2, False),
    ('c' * 30 + 'f' * 8 + 'c' * 32, True), ('c' * 59, False)])
def test_a_run_of_capped_and_floored_samples_decides_the_same_for_any_b(pattern, alarm):
    """
    B is off the values a clipped per-sample statistic takes: the alarm is the same for every B.

    ``pattern``: c a capped sample (just short of gross), f a floored one (a zero parity);
    n = 60, n_d = 240. With the cap at B / n the statistic took (4 k - j) B / 240 and B was
    one of them: the first, second and fourth patterns land on it without crossing before,
    and the last bit of the sum decided (an alarm for 60-62 of the 97 B values). With the cap
    at B / (n - 1/8) and the floor a quarter of it (bound_steps) they reach 240 / 239.5 B and
    the third 239 / 239.5 B: half a quarter step each side, far beyond a rounding error
    (~1e-14 B). B swept over 10-40 in 97 values.
    """
    g = Geometry.from_axes(np.tile(np.eye(3), (4, 1)))
    n_c, n_f = bound_steps(60.0, 240.0)
    seen = set()
    for b in np.linspace(10.0, 40.0, 97):
        det = ParitySPRT(g, np.full(12, 1.0), 6.0, float(b))
        det.limit_increment(60.0, 240.0)
        st = det.init_state()
        capped, zero = np.zeros(12), np.zeros(12)
        capped[4] = 0.999 * GROSS_Z * det.sigma_p[4]
        for k, c in enumerate(pattern):
            det.step(st, capped if c == 'c' else zero, k)
        quarters = st.llr[4] * n_f / det.threshold
        assert quarters == pytest.approx(4 * pattern.count('c') - pattern.count('f'), abs=1e-9)
        seen.add(bool(det.alarm(st)[0]))
    assert seen == {alarm}
    assert (n_c, n_f) == (59.875, 239.5)


def test_a_gross_sample_draws_on_a_credit_that_refills_at_the_cap():
    """
    A sample GROSS_Z sigma_p out or more adds at most B / n plus its sensor's gross credit.

    The credit is B / GROSS_SHARE when full and refills at B / n per epoch. However large the
    sample (1000 sigma_p: the unclipped increment would be ~270 B), the first adds
    B / n_c + B / 3 (n_c = n - 1/8, bound_steps); the next, one epoch later, B / n_c + B / n;
    n / 3 epochs later the credit is full again.
    """
    det = _capped_detector(30.0, 0.0)  # no floor: the increments add up exactly
    st = det.init_state()
    big = np.zeros(12)
    big[2] = 1000.0 * det.sigma_p[2]
    b, n, c = det.threshold, 30, 29.875
    det.step(st, big, 0)
    assert st.llr[2] == pytest.approx(b / c + b / GROSS_SHARE)
    det.step(st, big, 1)
    assert st.llr[2] == pytest.approx(2 * b / c + b / n + b / GROSS_SHARE)
    quiet = np.zeros(12)
    quiet[2] = det.a1[2] / 2  # a zero increment
    for k in range(2, 11):
        det.step(st, quiet, k)
    det.step(st, big, 11)  # 10 epochs: 10 / 30 = 1 / 3, full
    assert st.llr[2] == pytest.approx(3 * b / c + b / n + 2 * b / GROSS_SHARE)
    det.step(st, quiet, 12)
    det.step(st, big, 13)  # 2 epochs: 2 / 30
    assert st.llr[2] == pytest.approx(4 * b / c + 3 * b / n + 2 * b / GROSS_SHARE)
    assert np.all(st.llr[np.arange(12) != 2] == 0)


def test_a_run_of_gross_samples_needs_a_third_of_the_window():
    """
    No run of fewer than n (1 - 1 / K) / 2 + 1 / 2 samples reaches B (K = GROSS_SHARE).

    n = 30, K = 3: after L gross samples L B / 29.875 + (L - 1) B / 30 + B / 3 (the cap
    B / (n - 1/8), the credit's refill B / n), under B for L = 10 (0.968 B), over it for
    L = 11 (1.035 B).
    """
    det = _capped_detector(30.0, 120.0)
    st = det.init_state()
    gross = np.zeros(12)
    gross[5] = 50.0 * det.sigma_p[5]
    for k in range(10):
        det.step(st, gross, k)
    assert st.llr[5] == pytest.approx((10 / 29.875 + 9 / 30 + 1 / 3) * det.threshold)
    det.step(st, gross, 10)
    assert st.llr[5] >= det.threshold


def test_isolated_gross_glitches_never_carry_a_channel_over_b():
    """
    Student-t (3 dof) parity of std sigma_p, gross glitches (30-300 sigma_p) on every channel.

    A channel's glitches 84-200 epochs apart (at least 4 (n / 3 + 1), n = 60): each adds at
    most B / n + B / 3, and the floor takes back B / (4 n) an epoch, at least as much between
    two, so no statistic passes B / 3 + B / n by more than the heavy-tailed ordinary samples
    add: under B (0.53 B here, with 30-70 glitches a channel). Counted in full, as before the
    gross credit, any one of them alone would pass B (the last assertion). Seeded (11); 6000
    epochs.
    """
    rng = np.random.default_rng(11)
    det = _capped_detector(60.0, 240.0)
    st = det.init_state()
    n = 6000
    x = rng.standard_t(3, size=(n, 12)) * det.sigma_p / np.sqrt(3.0)  # std sigma_p
    hits = []
    for ch in range(12):
        at = np.cumsum(rng.integers(84, 201, size=n // 84))
        at = at[at < n]
        x[at, ch] = rng.uniform(30, 300, at.size) * rng.choice([-1, 1], at.size) * det.sigma_p[ch]
        hits.append(at.size)
    top = 0.0
    for k, p in enumerate(x):
        det.step(st, p, k)
        top = max(top, float(st.llr.max()))
    assert min(hits) >= 30
    assert top < det.threshold
    z = np.abs(x) / det.sigma_p
    gain = det.a1 / det.sigma_p  # the unclipped increment in sigma_p units: gain (z - a1/2)
    full = gain * (z - det.a1 / (2 * det.sigma_p))
    assert np.all(full[z >= 30] > det.threshold)


def test_capped_statistic_is_never_above_the_unclipped_without_floor():
    """
    Cap alone (n_d = 0): every statistic at or below the CUSUM's on the same parity.

    Student-t (3 dof) parity, 20000 epochs, seed 5: the bounded test's false-alarm design
    stays a bound (its increments are pointwise at most the CUSUM's).
    """
    capped, bare = _capped_detector(30.0, 0.0), _capped_detector(0.0, 0.0)
    sc, sb = capped.init_state(), bare.init_state()
    rng = np.random.default_rng(5)
    x = rng.standard_t(3, size=(20000, 12)) * capped.sigma_p
    worst = 0.0
    for k, p in enumerate(x):
        capped.step(sc, p, k)
        bare.step(sb, p, k)
        worst = max(worst, float(np.max(sc.llr - sb.llr)))
    assert worst <= 1e-9


def test_sparse_gross_spikes_accumulate_and_bursts_do_not():
    """
    Gaussian parity with +-40 sigma spikes on 5 % of one channel's samples: over B.

    n = 60: a spike every 20 epochs on average finds the credit refilled by 20 / 60 (full:
    B / 3) and adds B / 3 + B / 60, against 19 B / 240 of floor between two: +0.27 B a
    spike, so B within about 100 of the 4000 epochs.

    The same stream with 6-sample bursts of 8 sigma (below GROSS_Z: what the flights' worst
    deviations look like, see docs/results.md) every 200 samples instead: never over B.
    Seeded (7); 4000 epochs.
    """
    rng = np.random.default_rng(7)
    n = 4000
    for kind in ('spikes', 'bursts'):
        det = _capped_detector(60.0, 240.0)
        st = det.init_state()
        x = rng.standard_normal((n, 12)) * det.sigma_p
        if kind == 'spikes':
            hit = rng.random(n) < 0.05
            x[hit, 7] = 40.0 * det.sigma_p[7] * rng.choice([-1.0, 1.0], hit.sum())
        else:
            for k0 in range(100, n, 200):
                x[k0:k0 + 6, 7] = 8.0 * det.sigma_p[7]
        top = 0.0
        for k, p in enumerate(x):
            det.step(st, p, k)
            top = max(top, float(st.llr[7]))
        if kind == 'spikes':
            assert top >= det.threshold
        else:
            assert top < det.threshold


def test_burst_isolates_without_cap_and_not_with_it(synthetic):
    """
    A 6-sample burst of 40 deg/s on one healthy gyro (synthetic flight).

    Without the cap it alone carries the channel over B; with evidence_time 0.5 s (60
    samples) it cannot.
    """
    burst = [f'imu2_gy:bias:14.0:{40 * DEG}', f'imu2_gy:bias:14.05:{-40 * DEG}']
    capped = _run(synthetic, burst)
    bare = _run(synthetic, burst, evidence_time=0.0)
    assert [d['channel'] for d in capped['isolations']] == []
    assert 'imu2_gy' in [d['channel'] for d in bare['isolations']]


def test_the_node_defaults_bound_the_evidence_and_the_paper_does_not():
    """The flight design is the default (FdiConfig); the paper's set-up keeps the bare CUSUM."""
    d, p = FdiConfig.defaults(), FdiConfig.paper()
    assert d.evidence_time > 0 and d.settle_time > 0
    assert p.evidence_time == 0 and p.settle_time == 0
    mc = d.monitor_config()
    assert (mc.evidence_time, mc.settle_time) == (d.evidence_time, d.settle_time)


# ------------------------------------------------------------------ calibration in flight
def test_sensitivity_rises_from_zero_after_calibration():
    """
    settle_time 2 s after a calibration in flight: the test sees (k + 1) / n of the parity.

    The largest normalised component of the controlled parity is the uncapped one times the
    ramp, and every statistic stays at or below the one without the ramp (never higher).
    """
    cfg = FdiConfig.from_mapping({**rf.USER, **rf.FLIGHT, 'sample_rate': 120.0,
                                  'sensor_axes': np.tile(np.eye(3), (4, 1)).ravel().tolist(),
                                  'sensor_names': [f'g{i}' for i in range(12)],
                                  'sensor_topics': [f'/imu{i // 3}' for i in range(12)],
                                  'sensor_fields': ['x', 'y', 'z'] * 4,
                                  'sensor_types': ['imu']})
    t, g, _ = flight(FlightSpec(duration=13.0, seed=3, burst_rate=0.0))
    rates = g.reshape(t.size, 12)
    out, mons = {}, {}
    for settle in (0.0, 2.0):
        mon = mons[settle] = Monitor(cfg.geometry(), cfg.monitor_config(settle_time=settle))
        res = [mon.update(float(s), r) for s, r in zip(t, rates)]
        out[settle] = [r for r in res if r.mode.value != 'calibrating']
    half = mons[0.0]._det._half  # a1 / 2: where the control clamps a component
    n = 2.0 * 120.0
    for k in (0, 10, 100, 239, 300):
        a, b = out[0.0][k], out[2.0][k]
        free = ~np.isclose(np.abs(a.controlled_parity), half)  # the argmax and those below a1/2
        ratio = min(1.0, (k + 1) / n)
        np.testing.assert_allclose(b.controlled_parity[free], a.controlled_parity[free] * ratio,
                                   rtol=1e-9, atol=1e-15)
    for a, b in zip(out[0.0], out[2.0]):
        assert np.all(b.llr <= a.llr + 1e-12)


# ------------------------------------------------------------------ synthetic flights
def test_synthetic_flight_healthy_then_biased(synthetic):
    """Healthy: nothing isolated. A 10 deg/s bias on imu3_gx at 12 s: imu_3 within 5 s, alone."""
    healthy = _run(synthetic)
    assert healthy['isolations'] == [] and healthy['other_events'] == []
    r = _run(synthetic, [f'imu3_gx:bias:12.0:{10 * DEG}'])
    out = rf.fault_outcome(r, 'imu3_gx', 12.0)
    assert out['delay'] is not None and out['delay'] <= 5.0
    assert out['others'] == []


# ------------------------------------------------------------------ accelerometers in flight
#: the flights' accelerometer deviation per body axis (m/s^2 per sample, rms over the
#: development flights' IMUs: x 1.5-3.7, y 0.7-1.5, z 2.7-4.1)
FLIGHT_VIBRATION = (2.0, 0.9, 3.3)


def test_synthetic_vibration_is_what_the_flights_show():
    """
    The differenced vibration: rms s per sample, 0.5 s means far below s / sqrt(60).

    Telescoping gives a 60-sample mean of std s / 60 = 0.13 s / sqrt(60) (seeds 0-5: at
    most 0.20 s / sqrt(60)); the bound 0.5 s / sqrt(60) is what white noise of rms s would
    break by a factor of 2. The rms of 3600 Student-t(3) differences is erratic (infinite
    4th moment: seeds 0-5 give 0.89-1.30 s), hence rtol 0.3 (seed 3: 0.95-1.07 s); a scale
    off by sqrt(2) (no /sqrt(2)) or sqrt(3) (t not normalised) still fails it.
    """
    spec = FlightSpec(duration=30.0, seed=3, accel_vibration_std=FLIGHT_VIBRATION,
                      accel_noise_std=0.0)
    _, _, a = flight(spec)
    e = a - np.array([0.0, 0.0, 9.80665])
    rms = np.sqrt((e ** 2).mean(axis=0))  # (imus, 3)
    np.testing.assert_allclose(rms, np.broadcast_to(FLIGHT_VIBRATION, rms.shape), rtol=0.3)
    means = e[: 60 * (e.shape[0] // 60)].reshape(-1, 60, *e.shape[1:]).mean(axis=1)
    assert np.all(means.std(axis=0) < 0.5 * np.asarray(FLIGHT_VIBRATION) / math.sqrt(60))
    with pytest.raises(ValueError, match='accel_vibration_std'):
        flight(FlightSpec(accel_vibration_std=(1.0, -1.0, 0.0)))


def test_static_start_is_at_rest_then_takes_off_into_the_same_motion():
    """
    static_time: the body rate is 0 before it, then the flight's motion from its own t = 0.

    After the 1 s take-off (TAKE_OFF) every IMU's rate, less its noise, is the moving flight's
    shifted by static_time, to rounding: the same phases, errors and noise draws (one draw
    order). Before it the gyros hold their noise alone. static_time 0 is the flight as before
    (bit for bit) and a negative one is refused.
    """
    from redundant_imu_fdi.sim.flight import TAKE_OFF

    quiet = {'noise_std': 0.0, 'burst_rate': 0.0, 'seed': 4}
    # the same duration: the same draws per IMU (its errors follow the previous IMU's noise)
    _, moving, _ = flight(FlightSpec(duration=15.0, **quiet))
    _, booted, _ = flight(FlightSpec(duration=15.0, static_time=5.0, **quiet))
    k = int(round(5.0 * 120.0))
    # at rest: no rate at all (the offsets' few ms before the take-off included)
    assert np.all(booted[:k - 1] == 0.0)
    # after the ramp: the moving flight's rates 5 s later (both from the same t = 0 phase)
    after = slice(k + int(round(TAKE_OFF * 120.0)) + 1, None)
    np.testing.assert_allclose(booted[after], moving[after.start - k:-k], rtol=0, atol=1e-12)
    # during the take-off the rate rises from 0, never beyond the flight's own
    ramp = booted[k:after.start]
    assert np.all(np.abs(ramp) <= np.abs(moving[:ramp.shape[0]]) + 1e-12)
    _, again, _ = flight(FlightSpec(duration=15.0, static_time=0.0, **quiet))
    assert np.array_equal(again, moving)
    with pytest.raises(ValueError, match='static_time'):
        flight(FlightSpec(static_time=-1.0))


def test_block_test_calibrated_at_rest_measures_its_noise_again_in_flight():
    """
    A boot at rest, then flight: the low-frequency test's block noise is measured in motion.

    FlightSpec(static_time=60), seed 0, near-Gaussian noise without bursts (the gross-sample
    rule out of the way), the node's defaults on 4 IMUs (calibration 30 s, at rest) with
    block_time 0.5 s and kf_robust. Calibrated at rest the block noise (about 0.22 deg/s) met
    block means of 0.4-1 deg/s rms in flight, nearly all the unsynchronised IMUs' lag (with
    the offsets 0 the same flight's block means stay at rest's level, the X errors at 0 change
    nothing): a healthy IMU was isolated by the block test 4.5 s after the take-off (64.5 s).
    Now the test holds no evidence from the calibration's end until a window of the
    calibration's blocks in motion measured its noise again (from the learning KF's first step
    at about 60.6 s: 28 s of blocks), then runs: no event in 110 s, the block statistics held
    (None) at the take-off and running at the end, below B_b. The compiled Monitor runs the
    window's epochs compiled (its end in the core) and decides the same: the same events and
    block statistics (1e-12 B_b).
    """
    from redundant_imu_fdi.fast.monitor import FastMonitor

    boot = load_script(Path(__file__).resolve().parents[1] / 'scripts' / 'boot_at_rest.py',
                       'boot_at_rest')
    cfg, t, rows, _ = boot.data('flight', 0, 110.0, 110.0, 10.0, 0.5, {'kf_robust': True},
                                tail_dof=1000.0, burst_rate=0.0)
    core = Monitor(cfg.geometry(), cfg.monitor_config())
    fast = FastMonitor(cfg.geometry(), cfg.monitor_config())
    events, measured, held_at_take_off = [], False, None
    for stamp, row in zip(t, rows):
        a, b = core.update(float(stamp), row), fast.update(float(stamp), row)
        assert a.events == b.events
        events += a.events
        measured = measured or core.block_measuring
        if held_at_take_off is None and stamp >= 65.0:
            held_at_take_off = core.block_statistic is None
    assert events == [], events
    assert measured and held_at_take_off
    s_core, s_fast = core.block_statistic, fast.block_statistic
    assert s_core is not None and s_fast is not None
    np.testing.assert_allclose(s_fast, s_core, rtol=0, atol=1e-12 * core.block_threshold)
    assert float(s_core.max()) < core.block_threshold
    assert fast.fast_epochs > 0  # the epochs outside the window ran compiled


def _boot_run(boot, seed: int, until: float, *, heavy: bool = False,
              **extra) -> tuple[list, float]:
    """
    Run scripts/boot_at_rest.py's near-Gaussian flight of ``seed`` (its 210 s draws) to ``until``.

    ``heavy``: its default heavy-tailed noise with bursts instead. Returns the isolations and
    "inconsistent" events, and the largest statistic / B.
    """
    spec = {} if heavy else {'tail_dof': 1000.0, 'burst_rate': 0.0}
    cfg, t, rows, _ = boot.data('flight', seed, 200.0, 210.0, 10.0, 0.0,
                                {'kf_robust': True, **extra}, **spec)
    mon = Monitor(cfg.geometry(), cfg.monitor_config())
    events, top = [], 0.0
    for stamp, row in zip(t[t < until], rows[t < until]):
        r = mon.update(float(stamp), row)
        events += [e for e in r.events if e.sensor_index < 0 or e.llr >= e.threshold]
        if r.mode.value == 'monitoring':
            top = max(top, float(np.max(r.llr / r.threshold)))
    return events, top


def test_learn_lag_time_keeps_a_take_off_lag_out_of_x():
    """
    A boot at rest, then a take-off of unsynchronised IMUs: the learning KF and their lag.

    The flight of scripts/boot_at_rest.py --case flight, seed 7 (near-Gaussian, no bursts,
    kf_robust on, 0 / +4 / -3 / +6 ms clocks): the calibration at rest leaves X unlearned, and
    the KF that learns it after the take-off at 60 s took the clocks' lag on the angular
    acceleration for X (during the rise of the rate w_dot holds w / t) within 100 epochs; the
    statistic then stopped its learning and the X error, 0.03 on imu_4's z row, isolated
    healthy imu_4 at 68.4 s. With learn_lag_time 0.25 s its R carries the lag budget as an error
    correlated over 0.25 s: it learns over longer motion and nothing is isolated to 120 s (the
    largest statistic over the 210 s run 0.54 B; docs/results.md "Boot at rest, then motion").
    """
    boot = load_script(Path(__file__).resolve().parents[1] / 'scripts' / 'boot_at_rest.py',
                       'boot_at_rest')
    before, _ = _boot_run(boot, 7, 70.0)
    assert [e.sensor_name for e in before if e.sensor_index >= 0][:1] == ['imu4_gz'], before
    events, top = _boot_run(boot, 7, 120.0, learn_lag_time=0.25)
    assert events == [] and top < 1.0, (events, top)


def test_learn_rise_keeps_a_take_off_jerk_in_x_from_locking_the_learning_out():
    """
    A boot at rest, then a take-off: the learning KF's gate on a statistic's rise, not its level.

    The heavy-tailed flight of scripts/boot_at_rest.py --case flight, seed 8, kf_robust on: the
    KF that learns X after the calibration at rest took a jerk for X, and the X error then held
    a statistic over learn_gate B (B / n, one capped step) in the epochs that would correct it:
    the level gate shut 439 of its 905 visible epochs, it stepped 127 times, and healthy imu_3
    was isolated at 78.95 s. With ``learn_rise`` a waiting epoch is dropped only if some
    statistic rose by learn_gate B over its wait: 271 steps, nothing isolated to 85 s (the
    whole 210 s run: the 10 sigma bias at 200 s in 3.62 s, nothing healthy).
    """
    boot = load_script(Path(__file__).resolve().parents[1] / 'scripts' / 'boot_at_rest.py',
                       'boot_at_rest')
    before, _ = _boot_run(boot, 8, 85.0, heavy=True)
    assert [e.sensor_name for e in before if e.sensor_index >= 0][:1] == ['imu3_gz'], before
    events, top = _boot_run(boot, 8, 85.0, heavy=True, learn_rise=True)
    assert events == [] and top < 1.0, (events, top)


def test_synthetic_flight_with_accelerometers_healthy_then_biased(synthetic):
    """
    Accelerometers on: healthy, nothing isolated; 5 m/s^2 on imu3_az: imu_3 within 5 s.

    Positions 0, as the flights'; the bias from 12 s, nothing else isolated.
    The synthetic accelerometers carry 0.5 m/s^2 of white noise: 5 m/s^2 is 10 sigma a
    sample, the per-sample test's regime (at the flights' vibration it is not: the next test).
    """
    healthy = _run(synthetic, accel=True)
    assert healthy['accel_channels'] == 12
    assert healthy['isolations'] == [] and healthy['accel_isolations'] == []
    assert healthy['other_events'] == [] and healthy['accel_other_events'] == []
    r = _run(synthetic, ['imu3_az:bias:12.0:5.0'], end=17.0, accel=True)
    out = rf.fault_outcome(r, 'imu3_az', 12.0, accel=True)
    assert out['delay'] is not None and out['delay'] <= 5.0, r['accel_isolations']
    assert out['others'] == []


def test_synthetic_flight_vibration_no_healthy_accelerometer_isolated(tmp_path):
    """
    The flights' accelerometer vibration: no healthy IMU isolated through its accelerometers.

    Heavy-tailed, per-sample rms up to 3.3 m/s^2, a calibration that starts moving.
    """
    t, g, a = flight(FlightSpec(duration=20.0, seed=1, accel_vibration_std=FLIGHT_VIBRATION))
    rec = write_csv(tmp_path, t, g, a)
    r = _run(rec, accel=True)
    assert r['isolations'] == [] and r['accel_isolations'] == [], r['accel_isolations']
    assert r['other_events'] == [] and r['accel_other_events'] == []
    # the noise estimate saw the vibration: z (3.3 m/s^2) over y (0.9 m/s^2) on every IMU
    est = r['accel_noise_estimate']
    assert all(est[f'imu{k}_az'] > 2.0 * est[f'imu{k}_ay'] for k in range(1, 5)), est


@pytest.fixture(scope='module')
def vibrating(tmp_path_factory) -> Path:
    """Return IMU_1.csv of a 20 s synthetic flight (seed 1) with the flights' vibration."""
    t, g, a = flight(FlightSpec(duration=20.0, seed=1, accel_vibration_std=FLIGHT_VIBRATION))
    return write_csv(tmp_path_factory.mktemp('vibrating'), t, g, a)


def test_accel_block_time_finds_5_m_s2_on_z_under_the_flights_vibration(vibrating):
    """
    accel_block_time 0.5: 5 m/s^2 on imu3_az from 12 s isolates imu_3 within 5 s, alone.

    Under the flights' vibration (z 3.3 m/s^2 a sample) the per-sample test does not reach
    5 m/s^2 within 5 s (the control: the same run without the option); the vibration's 0.5 s
    means spread far less (the differenced noise, test_synthetic_vibration_is_what_the_flights_
    show), so the block test sees it. Healthy with the option: nothing isolated, gyros or
    accelerometers. The runs are the node's compiled Monitors (the offline pipeline).
    """
    healthy = _run(vibrating, accel=True, accel_block_time=0.5)
    assert healthy['isolations'] == [] and healthy['accel_isolations'] == []
    assert healthy['other_events'] == [] and healthy['accel_other_events'] == []
    fault = ['imu3_az:bias:12.0:5.0']
    r = _run(vibrating, fault, end=17.0, accel=True, accel_block_time=0.5)
    out = rf.fault_outcome(r, 'imu3_az', 12.0, accel=True)
    assert out['delay'] is not None and out['delay'] <= 5.0, r['accel_isolations']
    assert out['others'] == []  # device scope: imu_3's gyros leave with it, nothing else
    assert {d['channel'].split('_')[0] for d in r['isolations']} <= {'imu3'}
    off = rf.fault_outcome(_run(vibrating, fault, end=17.0, accel=True), 'imu3_az', 12.0,
                           accel=True)
    assert off['delay'] is None, off


#: m: where the hover case's four IMUs sit (a 6 x 4 x 1 cm box), configured as 0
HOVER_BOX = ((0.03, 0.02, 0.005), (-0.03, 0.02, -0.005), (-0.03, -0.02, 0.005),
             (0.03, -0.02, -0.005))


@pytest.fixture(scope='module')
def hovering(tmp_path_factory) -> Path:
    """
    Return IMU_1.csv of 40 s: a calm hover (2 deg/s) calibrated at rest, turns from 25 s.

    The flights' vibration, the accelerometers' unconfigured arms of HOVER_BOX (seed 0).
    """
    t, g, a = flight(FlightSpec(duration=40.0, seed=0, static_time=25.0, static_rate=2.0 * DEG,
                                accel_vibration_std=FLIGHT_VIBRATION, accel_positions=HOVER_BOX))
    return write_csv(tmp_path_factory.mktemp('hovering'), t, g, a)


def test_accel_block_test_runs_through_a_calm_hover_calibrated_at_rest(hovering):
    """
    accel_block_time 0.5 after a calibration in a calm hover: 5 m/s^2 from 12 s within 5 s.

    The hover's 10 s calibration counts as at rest by the gyros' rule (checked on the core
    pipeline), so the block noise is rest's; the hover goes on as calibrated (its lever-arm
    regressor within calibration's, core/lever_arm.py LeverEnvelope), so the test keeps that
    noise instead of holding for a re-measure window that would cover the fault's first 5 s
    (before: z never within 5 s). Healthy, with the turns of 200 deg/s from 25 s on the
    unconfigured 6 x 4 x 1 cm arms: the test is held there and measures its noise in them, and
    nothing is isolated, gyros or accelerometers.
    """
    assert _calibrated_at_rest(hovering)
    healthy = _run(hovering, accel=True, accel_block_time=0.5)
    assert healthy['isolations'] == [] and healthy['accel_isolations'] == []
    assert healthy['other_events'] == [] and healthy['accel_other_events'] == []
    for channel in rf.ACCEL_CHANNELS:
        r = _run(hovering, [f'{channel}:bias:12.0:5.0'], end=17.0, accel=True,
                 accel_block_time=0.5)
        out = rf.fault_outcome(r, channel, 12.0, accel=True)
        assert out['delay'] is not None and out['delay'] <= 5.0, (channel, r['accel_isolations'])
        assert out['others'] == []


def _calibrated_at_rest(rec: Path) -> bool:
    """Whether the gyros' calibration (the first 10 s, core pipeline) counts as at rest."""
    from redundant_imu_fdi.bag.synth import DEFAULT_STAMP0
    from redundant_imu_fdi.cli.realdata import load_samples
    from redundant_imu_fdi.core.pipeline import FdiPipeline

    s = load_samples(rec, rf._extra('default', True), None, 'ansfl_quad', None, 10.5,
                     DEFAULT_STAMP0)
    pipe = FdiPipeline(s.cfg)
    for i, st, v in zip(s.idx, s.stamps, s.values):
        pipe.push(int(i), float(st), float(v))
    return pipe.monitor.calibrated_at_rest


def _first_isolation(r: dict, device: str, after: float) -> float | None:
    return min((d['t'] for d in r['isolations'] if d['channel'].split('_')[0] == device
                and d['t'] >= after), default=None)


def test_three_coaligned_imus_left_isolate_a_second_fault(tmp_path):
    """
    Four IMUs, imu_3 biased at 12 s and isolated; then imu_2 biased at 20 s: isolated too.

    The three co-aligned IMUs left (nine channels, parity of dimension 6, each IMU's span of
    dimension 3) still isolate; nothing else is isolated and no cascade is declared. (Both
    faults present before the first is isolated is two devices over B at once: one
    "inconsistent" event by design, not this test.) Isolated by the flight's end, 6 s after
    the onset, not within 5 s: with three IMUs the motion variance keeps the other IMUs' own
    error (core/variance.py, channel units), which lowers the sensitivity in this violent
    flight (|w| 100-300 deg/s); the 5 s of the issue are asked of four IMUs.
    """
    t, g, a = flight(FlightSpec(duration=26.0, seed=1))
    rec = write_csv(tmp_path, t, g, a)
    r = _run(rec, [f'imu3_gx:bias:12.0:{10 * DEG}', f'imu2_gy:bias:20.0:{10 * DEG}'])
    first = _first_isolation(r, 'imu3', 12.0)
    second = _first_isolation(r, 'imu2', 20.0)
    assert first is not None and first <= 17.0, r['isolations']
    assert second is not None and second <= 26.0, r['isolations']
    assert {d['channel'].split('_')[0] for d in r['isolations']} == {'imu3', 'imu2'}
    assert r['other_events'] == []


def test_three_unsynchronised_imus_keep_each_other_with_the_lag_term(tmp_path):
    """
    Three IMUs from the start whose clocks differ (+4, -3, +6 ms): none isolated with lag_model.

    sim/flight.py seed 1, max_rate 380 deg/s (|w_dot| p99 1.6e3 deg/s^2, the development
    flights' p99), imu_2, imu_3, imu_4. imu_3's clock puts -5.3 ms x w_dot on its z channel
    against the others' mean (-9 to -16 deg/s over 0.7 s at 24 s). With three devices the
    motion variance removes the largest channel, so that error is not in s(t), and the model
    learned in calibration spreads it over all six parity dimensions (std 2.2 ms x w_dot
    modelled on the channel against 5.3): with the defaults imu_3 is isolated at 24.7 s, which
    pins that this flight exercises the mechanism. The lag term (core/lag.py) learns each
    channel's delay and takes it out of the parity: nothing isolated, nothing else declared.
    Not a gross-sample effect: with gross samples capped like the rest the defaults still
    lose imu_3 here (measured).
    """
    t, g, a = flight(FlightSpec(duration=60.0, seed=1, max_rate=380.0 * DEG))
    rec = write_csv(tmp_path, t, g, a)
    sub = rf.imu_subset(rec, (2, 3, 4))
    before = _run(rec, end=27.0, **sub)
    assert {d['channel'].split('_')[0] for d in before['isolations']} == {'imu3'}, before
    r = _run(rec, end=27.0, lag_model=True, **sub)
    assert r['isolations'] == [] and r['other_events'] == [], r['isolations']
    assert max(r['max_stat_over_b'].values()) < 1.0


def test_three_unsynchronised_imus_keep_each_other_with_the_block_test_too(tmp_path):
    """
    The same flight with the low-frequency test (block_time 0.5 s): nothing isolated either.

    The calibration's X took up -V (g o tau)'s share along the rate (X off by 0.016, 25 of its
    KF stds, on imu_3's z row), an error of X in later motion that a block mean carries in
    full: against the block noise of the in-sample rows (1.4 deg/s) the block means reached
    3.5 of it on imu_3 and isolated it at 25.0 s. The block noise of the cross-fitted rows
    (core/block_test.py cross_fitted) holds them under the reference.
    """
    t, g, a = flight(FlightSpec(duration=60.0, seed=1, max_rate=380.0 * DEG))
    rec = write_csv(tmp_path, t, g, a)
    r = _run(rec, end=27.0, lag_model=True, block_time=0.5, **rf.imu_subset(rec, (2, 3, 4)))
    assert r['isolations'] == [] and r['other_events'] == [], r['isolations']
    assert max(r['max_stat_over_b'].values()) < 1.0


def test_imu_subset_runs_the_chosen_imus_alone(synthetic):
    """imu_subset keeps the chosen IMUs' channels, axes and names: a three-IMU vehicle."""
    sub = rf.imu_subset(synthetic, (1, 2, 4))
    assert sub['device_names'] == ['imu_1', 'imu_2', 'imu_4']
    assert sub['sensor_names'] == [f'imu{k}_g{a}' for k in (1, 2, 4) for a in 'xyz']
    assert len(sub['sensor_axes']) == 27 and sub['accel_names'] == []
    r = _run(synthetic, **sub)
    assert sorted(r['max_stat_over_b']) == sorted(sub['sensor_names'])
    with pytest.raises(ValueError):
        rf.imu_subset(synthetic, (1, 5))


@needs_shared
def test_three_imus_from_the_start_isolate_nothing_on_a_development_flight():
    """
    Horizontal/path_2 (development) with each three of its four IMUs: nothing isolated.

    The vehicle with three IMUs (every Pixhawk) from the first sample; the defaults, noise
    estimated, gyros only.
    """
    rec = SHARED / 'Horizontal' / 'path_2' / 'IMU_1.csv'
    for imus in ((1, 2, 3), (1, 2, 4), (1, 3, 4), (2, 3, 4)):
        r = _run(rec, **rf.imu_subset(rec, imus))
        assert r['isolations'] == [] and r['other_events'] == [], (imus, r['isolations'])
        assert max(r['max_stat_over_b'].values()) < 1.0


def test_ardupilot_rule_needs_ten_seconds():
    """An IMU 6 deg/s off the primary fails ArduPilot's rule after 10 s, not before."""
    rate = 120.0
    t = np.arange(int(20 * rate)) / rate
    gyro = np.zeros((t.size, 3, 3))
    gyro[t >= 5.0, 2, 0] = 6.0 * DEG
    flags = rf.ardupilot_flags(t, gyro, rate)
    assert flags[0] is None and flags[1] is None
    assert flags[2] == pytest.approx(15.0, abs=0.1)  # 10 s after 5 s (+ the filter's lag)


def test_ardupilot_rule_now_fails_at_the_first_sample_and_a_pass_restarts_the_hold():
    """
    Fail at the first sample over 5 deg/s with hold 0; with 10 s, one pass restarts the hold.

    Hold 0 is ArduPilot's check as it is now; with 10 s (a pass time per gyro) one sample
    back under 5 deg/s restarts the 10 s.
    """
    rate = 120.0
    t = np.arange(int(30 * rate)) / rate
    g = np.zeros((t.size, 3, 3))
    g[t >= 5.0, 1, 2] = 6.0 * DEG
    g[np.argmin(np.abs(t - 12.0)), 1, 2] = 0.0  # one pass at 12 s
    g[t >= 3.0, 2, 0] = 4.9 * DEG  # under the threshold: never inconsistent
    flags = rf.consistency_flags(t, g, rf.AP_THRESHOLD, 0.0)
    assert flags == [None, pytest.approx(5.0, abs=0.5 / rate), None]
    flags = rf.consistency_flags(t, g, rf.AP_THRESHOLD, rf.AP_TIME)
    assert flags == [None, pytest.approx(22.0, abs=1.5 / rate), None]  # 10 s after the pass


def test_fault_schedule_and_outcome_windows():
    """
    Schedule the bias runs a segment fits; an ArduPilot failure before the onset is not found.

    5 deg/s is cut to the segment's end; 10 deg/s runs twice when the second onset fits.
    """
    assert rf.bias_schedule((5.0, 10.0, 20.0), 16.0) == []
    assert rf.bias_schedule((5.0, 10.0, 20.0), 20.0) == [(5.0, 12.0, 8.0), (10.0, 12.0, 5.0),
                                                         (20.0, 12.0, 5.0)]
    assert rf.bias_schedule((5.0, 10.0), 30.0) == [(5.0, 12.0, 15.0), (10.0, 12.0, 5.0),
                                                   (10.0, 20.0, 5.0)]
    assert rf.kind_window(16.0) is None and rf.kind_window(20.0) == 8.0
    assert rf.kind_window(40.0) == rf.HORIZON_5
    assert rf.kind_size('noise', 0.01) == pytest.approx(math.sqrt(8.0) * 0.01)
    assert rf.kind_size('noise', math.nan) is None and rf.kind_size('stuck', 0.01) == 0.0
    early = rf.ardupilot_outcome([None, None, 3.0, None], 12.0, 5.0)
    assert early['delay'] is None
    late = rf.ardupilot_outcome([None, 30.0, 15.0, None], 12.0, 5.0)
    assert late == {'delay': 3.0, 'window': 5.0, 'others': []}  # imu_2 failed after the window
    assert rf.ardupilot_outcome([None, None, 17.5, None], 12.0, 5.0)['delay'] is None


def _study(runs: dict, stuck=None) -> dict:
    """Return a study of one flight, one method, from {(size, onset): (delay, window)}."""
    bias = {k: {'delay': d, 'window': w, 'others': []} for k, (d, w) in runs.items()}
    res = {'healthy': [], 'bias': bias}
    if stuck is not None:
        res['stuck'] = {'delay': stuck, 'others': ['imu1_gx']}
    return {'name': 'x', 'methods': {'default': res}}


def test_smallest_bias_needs_every_larger_size_in_every_run():
    """
    Find the smallest bias from which every larger size is isolated in every run.

    3 deg/s found everywhere but 5 deg/s missed in one flight: the smallest is 7, not 3; a
    5 deg/s run cut to 8 s counts for "within 5 s" but not in the 15 s delay column; a fault
    run that isolates another IMU is counted and listed.
    """
    a = _study({(3.0, 12.0): (4.0, 5.0), (5.0, 12.0): (2.0, 15.0), (7.0, 12.0): (1.0, 5.0),
                (10.0, 12.0): (0.5, 5.0), (10.0, 20.0): (0.6, 5.0)}, stuck=1.0)
    b = _study({(3.0, 12.0): (4.5, 5.0), (5.0, 12.0): (6.0, 8.0), (7.0, 12.0): (2.0, 5.0),
                (10.0, 12.0): (0.7, 5.0)})
    sizes = (3.0, 5.0, 7.0, 10.0)
    s = rf.summarize([a, b], 'default', sizes)
    assert s['smallest'] == 7.0
    assert s['delays'][5.0] == ([2.0], 1)  # b's 8 s run is not a 15 s window
    assert s['delays'][10.0] == ([0.5, 0.6, 0.7], 3)
    assert s['found']['stuck'] == (1, 1) and s['wrong'] == 1
    assert rf.wrong_runs([a, b], 'default') == ['x stuck: imu1_gx']
    b['methods']['default']['bias'][(10.0, 12.0)] = {'delay': None, 'window': 5.0, 'others': []}
    assert rf.summarize([a, b], 'default', sizes)['smallest'] is None  # the largest failed
    row = rf.table([a, b], (('default', 'd'),), group='development', sizes=sizes)[-1]
    assert row.split('|')[2].strip() == 'development (2)'
    assert row.split('|')[4].strip() == f'none up to {max(sizes):g} deg/s'
    assert rf.sweep_line([a, b], (('default', 'd'),), sizes) == (
        'Bias runs isolated within 5 s, per size (deg/s: found/runs): d 3: 2/2, 5: 1/2, 7: 2/2, '
        '10: 2/3.')


def _swept(sizes: tuple[float, ...], found_from: dict[str, float]) -> list[dict]:
    """Two flights whose bias runs of each method are isolated in 1 s iff size >= found_from."""
    studies = []
    for name in ('a', 'b'):
        methods = {}
        for method, least in found_from.items():
            bias = {(z, 12.0): {'delay': 1.0 if z >= least else None, 'window': 5.0,
                                'others': []} for z in sizes}
            methods[method] = {'healthy': [], 'bias': bias}
        studies.append({'name': name, 'methods': methods})
    return studies


def test_the_goals_verdict_accounts_for_the_sweeps_resolution():
    """
    'holds' only if the default's size found is at most half the largest size PX4 missed.

    Both found from a true smallest bias (the default 13.5, PX4 25 deg/s: a ratio of 0.54).
    Swept at 10, 20, 40 the default finds 20 and PX4 40: 20 <= 40 / 2 read "holds", an
    artefact of two upper bounds; with PX4 missing 20 its smallest may be 21, so undecided.
    Swept at 1 deg/s it does not hold (the default misses 13 > 25 / 2); a default from 9.5 at
    the same resolution holds (10 <= 24 / 2), and so does one at 14 against a PX4 that finds
    none up to 40 (at least 40: 14 <= 20).
    """
    coarse, fine = (10.0, 20.0, 40.0), tuple(float(z) for z in range(10, 41))
    truth = {'default': 13.5, 'px4': 25.0}
    assert rf.smallest_bounds(_swept(coarse, truth), 'default', coarse) == (10.0, 20.0)
    assert rf.smallest_bounds(_swept(coarse, truth), 'px4', coarse) == (20.0, 40.0)
    line = rf.goal_line(_swept(coarse, truth), coarse)
    assert "PX4's undecided at this resolution" in line, line
    assert 'default 20 deg/s (over 10), PX4 40 deg/s (over 20); ratio 0.25-1.00' in line
    line = rf.goal_line(_swept(fine, truth), fine)
    assert "PX4's does not hold" in line and 'default 14 deg/s (over 13)' in line, line
    assert "PX4's holds" in rf.goal_line(_swept(fine, {'default': 9.5, 'px4': 25.0}), fine)
    none = _swept(fine, {'default': 14.0, 'px4': 99.0})
    assert rf.smallest_bounds(none, 'px4', fine) == (40.0, math.inf)
    line = rf.goal_line(none, fine)
    assert "PX4's holds (default 14 deg/s (over 13), PX4 none up to 40 deg/s)" in line, line
    assert rf.half_verdict((0.0, 10.0), (30.0, math.inf)) == 'holds'
    assert rf.half_verdict((50.0, math.inf), (10.0, 20.0)) == 'does not hold'


def test_faulty_gyro_changes_only_the_fault_channel(synthetic):
    """The ArduPilot rules' injection: a bias on imu3_gx moves gyro[:, imu_3, x] only."""
    samples = rf.ardupilot_samples(synthetic)
    t, gyro, names, _ = samples
    assert names.index(rf.FAULT_CHANNEL) == 6  # imu_3's x: the channel the rules watch
    out = rf.faulty_gyro(samples, [('bias', 12.0, 20.0 * DEG)])
    delta = out - gyro
    assert np.allclose(delta[t >= 12.0, 2, 0], 20.0 * DEG)
    delta[:, 2, 0][t >= 12.0] = 0.0
    assert not delta.any()
    stuck = rf.faulty_gyro(samples, [('stuck', 12.0, 0.0)])[:, 2, 0]
    assert np.ptp(stuck[t >= 12.0]) == 0.0 and np.ptp(gyro[t >= 12.0, 2, 0]) > 0.0


def test_study_section_on_a_synthetic_flight(synthetic, tmp_path):
    """
    Write the section at a small size: one flight, 10 deg/s, stuck, noise.

    The default method and ArduPilot's two rules on the same faults.

    The synthetic flight is laid out as a shared segment (Horizontal/path_1, a development
    flight); the table's rows say 0 healthy isolations, 10 deg/s found, stuck found. The
    heading is the section's title, with no issue number.
    """
    src = tmp_path / 'flights' / 'Horizontal' / 'path_1'
    src.mkdir(parents=True)
    for p in synthetic.parent.glob('IMU_*.csv'):
        (src / p.name).write_bytes(p.read_bytes())
    md = rf.section(tmp_path / 'flights', tmp_path, sizes=(10.0,), methods=('default',),
                    accel=False, plots=1)
    assert md.splitlines()[0] == '## Real flights' and 'issue' not in md.lower()
    rows = {ln.split('|')[1].strip(): [c.strip() for c in ln.split('|')[2:-1]]
            for ln in md.splitlines() if ln.startswith('| ') and 'development (1)' in ln}
    cells = rows["this project's default"]
    assert cells[1] == '0 (0 of 1)'  # healthy isolations
    assert cells[2] == '10 deg/s'  # the smallest (only) size, isolated within 5 s
    assert cells[6].startswith('1 of 1')  # stuck found
    assert cells[7].endswith('of 1')  # noise ×3 run
    ap = [v for k, v in rows.items() if k.startswith('ArduPilot')]
    assert len(ap) == 2 and all(v[6].endswith('of 1') and v[7].endswith('of 1') for v in ap)
    held = rows["ArduPilot's gyro consistency (5 deg/s for 10 s, continuous)"]
    assert held[2] == 'none up to 10 deg/s'  # a 10 s hold cannot fit in 5 s
    assert (tmp_path / 'flight_Horizontal_path_1.png').is_file()


# ------------------------------------------------------------------ the shared flights
@needs_shared
@pytest.mark.parametrize('name', ['Horizontal/path_2', 'Vertical/path_1', 'Vertical/path_6'])
def test_shared_flight_healthy(name):
    """Development flights that lost healthy IMUs before the defaults bounded the evidence."""
    r = _run(SHARED / name / 'IMU_1.csv')
    assert r['isolations'] == [], r['isolations']
    assert r['other_events'] == [], r['other_events']
    assert r['calibrated_at'] == pytest.approx(10.0, abs=0.1)


@needs_shared
def test_shared_flight_second_fault_after_an_isolation():
    """Horizontal 2: imu_3 biased 10 deg/s at 12 s and isolated, then imu_2 at 18 s: isolated."""
    r = _run(SHARED / 'Horizontal' / 'path_2' / 'IMU_1.csv',
             [f'imu3_gx:bias:12.0:{10 * DEG}', f'imu2_gy:bias:18.0:{10 * DEG}'], end=24.0)
    first = _first_isolation(r, 'imu3', 12.0)
    second = _first_isolation(r, 'imu2', 18.0)
    assert first is not None and first <= 17.0, r['isolations']
    assert second is not None and second <= 23.0, r['isolations']
    assert {d['channel'].split('_')[0] for d in r['isolations']} == {'imu3', 'imu2'}


@needs_shared
def test_shared_flight_bias_isolated_within_5_s():
    r = _run(SHARED / 'Horizontal' / 'path_2' / 'IMU_1.csv', [f'imu3_gx:bias:12.0:{10 * DEG}'],
             end=17.0)
    out = rf.fault_outcome(r, 'imu3_gx', 12.0)
    assert out['delay'] is not None and out['delay'] <= 5.0
    assert out['others'] == []


@needs_shared
def test_shared_flight_accelerometers_healthy_and_x_bias():
    """
    Horizontal 16 with the accelerometers on: healthy quiet, 5 m/s^2 on x and on z within 5 s.

    A development flight: nothing isolated over the whole flight; 5 m/s^2 on imu3_ax, then on
    imu3_az, from 12 s: imu_3 within 5 s (measured 0.97 s, the per-sample test; 2.01 s, the
    low-frequency test, accel_block_time 0.5, which z needs), alone. At the flights' z vibration
    (rms 2.9-3.3 m/s^2 on this flight) the per-sample test alone does not isolate 5 m/s^2 on z
    (docs/results.md "The accelerometers in flight").
    """
    rec = SHARED / 'Horizontal' / 'path_16' / 'IMU_1.csv'
    healthy = _run(rec, accel=True, accel_block_time=0.5)
    assert healthy['isolations'] == [] and healthy['accel_isolations'] == []
    assert healthy['other_events'] == [] and healthy['accel_other_events'] == []
    for channel in ('imu3_ax', 'imu3_az'):
        r = _run(rec, [f'{channel}:bias:12.0:5.0'], end=17.0, accel=True, accel_block_time=0.5)
        out = rf.fault_outcome(r, channel, 12.0, accel=True)
        assert out['delay'] is not None and out['delay'] <= 5.0, r['accel_isolations']
        assert out['others'] == []


# ------------------------------------------------------------------ stored calibration
def test_stored_calibration_carries_to_another_flight(synthetic, tmp_path):
    """
    calibration_out stores flight 1's calibration; calibration= starts flight 2 from it.

    Loaded, flight 2 is monitored from its first sample (its noise measured again, never
    below flight 1's), so a
    10 deg/s bias at 4 s is isolated (imu_3 alone) before flight 2's own 10 s calibration
    could have ended; a file that is not there is an error naming the option.
    """
    cal = tmp_path / 'cal.yaml'
    params = rf._extra('default', False)
    first = evaluate(synthetic, params, fmt='ansfl_quad', calibration_out=str(cal))
    assert cal.is_file() and first['calibrated_at'] >= 10.0
    t, g, a = flight(FlightSpec(duration=12.0, seed=2))
    second = write_csv(tmp_path / 'second', t, g, a)
    r = evaluate(second, params, [f'imu3_gx:bias:4.0:{10 * DEG}'], fmt='ansfl_quad',
                 calibration=str(cal))
    assert r['calibrated_at'] == pytest.approx(r['t_first'])
    # measured again over flight 2's first 10 s (remeasure_noise), never below flight 1's
    assert all(r['noise_in_use'][c] >= v for c, v in first['noise_in_use'].items())
    out = rf.fault_outcome(r, 'imu3_gx', 4.0)
    assert out['delay'] is not None and 4.0 + out['delay'] < 10.0, out
    assert out['others'] == []
    with pytest.raises(CliError, match='--calibration'):
        evaluate(second, params, fmt='ansfl_quad', calibration=str(tmp_path / 'none.yaml'))


def test_realdata_cli_stores_and_demands_the_calibration(synthetic, tmp_path, capsys):
    """`realdata --calibration-out FILE` writes FILE; `--calibration` of a missing file: exit 2."""
    from redundant_imu_fdi.cli.main import main

    cal = tmp_path / 'cli.yaml'
    base = ['realdata', str(synthetic), '--format', 'ansfl_quad', '--end', '12',
            '--set', 'calibration_time=10', '--set', 'noise_std=[0.0]', '--json']
    assert main([*base, '--calibration-out', str(cal)]) == 0 and cal.is_file()
    (r,) = json.loads(capsys.readouterr().out)
    assert r['calibration_loaded'] is None and r['calibrated_at'] >= 10.0
    assert main([*base, '--calibration', str(cal)]) == 0
    (r,) = json.loads(capsys.readouterr().out)
    assert r['calibration_loaded'] == str(cal) and r['calibrated_at'] == r['t_first']
    assert main([*base, '--calibration', str(tmp_path / 'none.yaml')]) == 2
    assert '--calibration' in capsys.readouterr().err
