"""SampleSetAssembler: grouping by stamp, every reject reason, jitter, gaps, time jumps."""
import math

import numpy as np
import pytest

from redundant_imu_fdi.core.assembly import REASONS, SampleSetAssembler

RATE = 50.0
T = 1.0 / RATE
T0 = 1_700_000_000.0  # ROS-like stamps: float64 keeps ~0.2 us here


def feed(asm, samples):
    """samples: iterable of (sensor, stamp, value) in arrival order -> all sets, flushed."""
    out = []
    for s, t, v in samples:
        out += asm.push(s, t, v)
    return out + asm.flush()


def interleaved(n, m=6, jitter=None, rng=None, skip=lambda i, k: False):
    """Samples of n epochs, sensors interleaved per epoch; value = 1000 * i + k."""
    for k in range(n):
        order = rng.permutation(m) if rng is not None else range(m)
        for i in order:
            if skip(i, k):
                continue
            dt = jitter[i, k] if jitter is not None else 0.0
            yield int(i), T0 + k * T + dt, 1000.0 * i + k


def test_complete_sets_are_emitted_at_once():
    asm = SampleSetAssembler(6, RATE)
    for i in range(5):
        assert asm.push(i, T0, float(i)) == []
    (s,) = asm.push(5, T0, 5.0)
    np.testing.assert_array_equal(s.rates, np.arange(6.0))
    assert s.stamp == T0 and not s.invalid.any() and not s.time_jump
    assert asm.pending == 0


@pytest.mark.parametrize("seed", [0, 1])
def test_jitter_up_to_half_a_period_peak_to_peak(seed):
    # Each stamp uniform in +-T/4 (0.5 T peak-to-peak, just inside), arrival order shuffled
    # within the epoch: every set must hold the six samples of one epoch.
    rng = np.random.default_rng(seed)
    n = 500
    jitter = rng.uniform(-0.2499 * T, 0.2499 * T, size=(6, n))
    sets = feed(SampleSetAssembler(6, RATE), interleaved(n, jitter=jitter, rng=rng))
    assert len(sets) == n
    k = np.array([s.rates for s in sets]) - 1000.0 * np.arange(6)
    np.testing.assert_array_equal(k, np.repeat(np.arange(n)[:, None], 6, axis=1))
    assert np.all(np.diff([s.stamp for s in sets]) > 0)


def test_arrival_skew_across_epochs_still_groups():
    # Sensor 5 is delivered two epochs behind the others (transport delay < wait).
    samples = []
    n = 50
    for k in range(n + 2):
        for i in range(5):
            if k < n:
                samples.append((i, T0 + k * T, float(k)))
        if k >= 2:
            samples.append((5, T0 + (k - 2) * T, float(k - 2)))
    sets = feed(SampleSetAssembler(6, RATE), samples)
    assert len(sets) == n
    assert all(np.all(s.rates == s.rates[0]) for s in sets)


def test_silent_sensor_is_nan_after_wait():
    wait = 0.1
    asm = SampleSetAssembler(6, RATE, wait=wait)
    out = []
    emitted_at = []  # newest stamp when each set came out
    for i, t, v in interleaved(40, skip=lambda i, k: i == 3 and k >= 10):
        got = asm.push(i, t, v)
        out += got
        emitted_at += [t] * len(got)
    assert len(out) >= 30
    for s, t_emit in zip(out, emitted_at):
        k = round((s.stamp - T0) / T)
        if k < 10:
            assert not np.isnan(s.rates).any()
        else:
            assert np.isnan(s.rates[3]) and np.isfinite(np.delete(s.rates, 3)).all()
            # held no longer than wait (+ one period of granularity)
            assert t_emit - s.stamp <= wait + T + 1e-6  # float64 at 1.7e9 s: 2.4e-7 s
    assert not out[-1].invalid.any()


def test_sensor_starting_late_joins():
    sets = feed(SampleSetAssembler(6, RATE), interleaved(100, skip=lambda i, k: i == 0 and k < 30))
    assert len(sets) == 100
    assert all(np.isnan(s.rates[0]) for s in sets[:30])
    assert all(np.isfinite(s.rates).all() for s in sets[30:])


def test_burst_delivery():
    # 20 samples of sensor 0 arrive at once, then the others catch up.
    samples = [(0, T0 + k * T, 1.0) for k in range(20)]
    samples += [(i, T0 + k * T, 1.0) for k in range(20) for i in range(1, 6)]
    sets = feed(SampleSetAssembler(6, RATE, wait=1.0), samples)
    assert len(sets) == 20 and all(np.isfinite(s.rates).all() for s in sets)


def test_reject_reasons_are_counted():
    asm = SampleSetAssembler(6, RATE, saturation_limit=1.0)
    for i in range(6):
        asm.push(i, T0, 0.1)  # one complete set
    asm.push(0, 0.0, 0.1)  # zero stamp
    asm.push(0, math.nan, 0.1)  # non-finite stamp counts as unset
    asm.push(0, T0, 0.1)  # duplicate of sensor 0's last
    asm.push(1, T0 + T, 0.1)
    asm.push(1, T0 + 0.5 * T, 0.1)  # out of order for sensor 1
    asm.push(2, T0 + 0.1 * T, 0.1)  # within the emitted set's window: late
    asm.push(3, T0 + T, math.inf)  # non-finite value
    asm.push(4, T0 + T, -2.0)  # saturated
    r = asm.rejected_by_reason
    assert set(r) == set(REASONS)
    assert r["zero_stamp"][0] == 2
    assert r["duplicate"][0] == 1 and r["out_of_order"][1] == 1 and r["late"][2] == 1
    assert r["non_finite"][3] == 1 and r["saturated"][4] == 1
    np.testing.assert_array_equal(asm.rejected, sum(r.values()))
    np.testing.assert_array_equal(asm.received, [4, 3, 2, 2, 2, 1])
    (s,) = asm.flush()
    # invalid samples take their place in their set, with no value
    assert s.invalid.tolist() == [False, False, False, True, True, False]
    assert np.isnan(s.rates[[0, 2, 3, 4, 5]]).all() and s.rates[1] == 0.1


def test_time_jump_flagged_and_recovered():
    asm = SampleSetAssembler(6, RATE, time_jump_threshold=1.0)
    first = feed(asm, interleaved(100))  # T0 .. T0 + 2 s
    assert asm.time_jumps == 0 and not any(s.time_jump for s in first)
    out = []
    for i, t, v in interleaved(100):  # the bag loops: same stamps again
        out += asm.push(i, t, v)
    out += asm.flush()
    assert asm.time_jumps == 1
    assert len(out) == 100 and out[0].time_jump and not any(s.time_jump for s in out[1:])
    assert all(np.isfinite(s.rates).all() for s in out)
    assert asm.rejected.sum() == 0


def test_pending_sets_emitted_before_a_jump():
    asm = SampleSetAssembler(6, RATE, wait=10.0)
    for k in range(3):
        asm.push(0, T0 + 5 + k * T, 1.0)
    out = asm.push(0, T0, 2.0)
    assert len(out) == 3 and all(s.rates[0] == 1.0 for s in out)
    (s,) = asm.flush()
    assert s.time_jump and s.stamp == T0


def test_any_float_input_never_crashes():
    rng = np.random.default_rng(3)
    asm = SampleSetAssembler(6, RATE, saturation_limit=5.0)
    specials = [0.0, -0.0, math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, T0]
    n = 0
    for _ in range(3000):
        t = rng.choice(specials) if rng.random() < 0.2 else T0 + rng.normal(0, 3.0)
        v = rng.choice(specials) if rng.random() < 0.2 else rng.normal()
        for s in asm.push(int(rng.integers(6)), t, v):
            n += 1
            assert s.rates.shape == (6,) and not np.isinf(s.rates).any()
            assert np.all(np.abs(s.rates[~np.isnan(s.rates)]) < 5.0)
    n += len(asm.flush())
    assert n > 0 and asm.received.sum() == 3000


def test_bad_construction():
    with pytest.raises(ValueError, match="sample_rate"):
        SampleSetAssembler(6, 0.0)
    with pytest.raises(ValueError, match="tolerance"):
        SampleSetAssembler(6, 50.0, tolerance=1.0)
