"""SampleSetAssembler: grouping by stamp, every reject reason, jitter, gaps, time jumps."""
import math

import numpy as np
import pytest

from redundant_imu_fdi.core.assembly import REASONS, SampleSetAssembler

RATE = 50.0
T = 1.0 / RATE
T0 = 1_700_000_000.0  # ROS-like stamps: float64 keeps ~0.2 us here


def feed(asm, samples):
    """sample: iterable of (sensor, stamp, value) in arrival order -> all sets, flushed."""
    out = []
    for s, t, v in samples:
        out += asm.push(s, t, v)
    return out + asm.flush()


def interleaved(n, m=6, jitter=None, rng=None, skip=lambda i, k: False):
    """Sample of n epochs, sensors interleaved per epoch; value = 1000 * i + k."""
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


@pytest.mark.parametrize('seed', [0, 1])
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


@pytest.mark.parametrize('lag', [2, 4])
def test_arrival_skew_across_epochs_still_groups(lag):
    # Sensor 5 is delivered ``lag`` epochs behind the others (transport delay < wait;
    # 4 epochs = 0.08 s is inside the clock rule's tolerance behind, W - T / 2 = 0.09 s).
    samples = []
    n = 50
    for k in range(n + lag):
        for i in range(5):
            if k < n:
                samples.append((i, T0 + k * T, float(k)))
        if k >= lag:
            samples.append((5, T0 + (k - lag) * T, float(k - lag)))
    asm = SampleSetAssembler(6, RATE)
    sets = feed(asm, samples)
    assert len(sets) == n and asm.rejected.sum() == 0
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
    assert r['zero_stamp'][0] == 2
    assert r['duplicate'][0] == 1 and r['out_of_order'][1] == 1 and r['late'][2] == 1
    assert r['non_finite'][3] == 1 and r['saturated'][4] == 1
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
    with pytest.raises(ValueError, match='sample_rate'):
        SampleSetAssembler(6, 0.0)
    with pytest.raises(ValueError, match='tolerance'):
        SampleSetAssembler(6, 50.0, tolerance=1.0)


# ------------------------------------------ clock: each stamp judged against the others
def clocked(n, bad, offset, start, m=6, single=False, rng=None):
    """
    Return interleaved() with sensor ``bad`` stamped ``offset`` s off from epoch ``start``.

    Only that epoch if ``single``; arrival order unchanged (the driver's stamp is wrong, the
    sample arrives when it does).
    """
    for i, t, v in interleaved(n, m=m, rng=rng):
        k = round((t - T0) / T)
        if i == bad and (k == start if single else k >= start):
            t += offset
        yield i, t, v


def feed_timed(asm, samples):
    """(set, [consensus stamp at which each set came out])."""
    out, at = [], []
    for i, t, v in samples:
        got = asm.push(i, t, v)
        out += got
        at += [asm.newest] * len(got)
    tail = asm.flush()
    return out + tail, at + [math.inf] * len(tail)


@pytest.mark.parametrize('offset', [0.12, 0.3, 0.7, -0.12, -0.3, -1.2, -5.0, 5.0, 1e8, -T0 + 1.0])
def test_one_sensor_off_is_rejected_and_alarmed_the_others_untouched(offset):
    """
    Sensor 2 stamped ``offset`` from epoch 100 (the last is a negative stamp's equivalent.

    1 s after the epoch origin). Outcome: every one of its samples from then on is rejected
    "clock", its alarm comes after clock_isolation_time of consensus time, the other five are in
    every set and no set waits for sensor 2 (each comes out at the stamp of its last member):
    nothing is late, nothing is reset.
    """
    n, start, iso = 300, 100, 0.1
    asm = SampleSetAssembler(6, RATE, clock_isolation_time=iso)
    sets, at = feed_timed(asm, clocked(n, 2, offset, start))
    assert len(sets) == n and asm.time_jumps == 0
    rates = np.array([s.rates for s in sets])
    assert np.isfinite(np.delete(rates, 2, axis=1)).all()
    assert np.isfinite(rates[:start, 2]).all() and np.isnan(rates[start:, 2]).all()
    r = asm.rejected_by_reason
    assert r['clock'][2] == n - start and asm.rejected.sum() == n - start
    assert max(np.array(at[start:-1]) - np.array([s.stamp for s in sets[start:-1]])) < 1e-6
    ((sensors, stamp, onset),) = asm.clock_alarms
    assert sensors == (2,)
    assert onset == pytest.approx(T0 + (start - 1) * T, abs=1e-6)  # the others' time then
    assert iso <= stamp - onset <= iso + T + 1e-6


def test_single_stray_stamp_rejected_and_forgotten():
    """
    One sample +0.7 s.

    Rejected "clock" at the sensor's next sample, no alarm, the newest stamp never saw it, the set
    of that epoch comes out without waiting.
    """
    asm = SampleSetAssembler(6, RATE)
    newest = []
    out = []
    for i, t, v in clocked(200, 4, 0.7, 100, single=True):
        out += asm.push(i, t, v)
        newest.append(asm.newest)
    out += asm.flush()
    assert max(newest) == T0 + 199 * T
    assert len(out) == 200 and asm.rejected_by_reason['clock'][4] == 1 and asm.rejected.sum() == 1
    assert [k for k, s in enumerate(out) if not s.present.all()] == [100]
    assert asm.clock_alarms == [] and asm.time_jumps == 0 and asm.offending == []


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_whole_set_jump_in_any_arrival_order_resets_and_loses_nothing(seed):
    """
    Every sensor jumps back 2 s at once, arrival order shuffled per epoch.

    One time jump, the first sensors to jump are held and replayed when the majority has jumped, so
    no sample is lost and no alarm is raised.
    """
    rng = np.random.default_rng(seed)
    asm = SampleSetAssembler(6, RATE)
    first = feed(asm, interleaved(150, rng=rng))
    again = []
    for i, t, v in interleaved(100, rng=rng):
        again += asm.push(i, t, v)
    again += asm.flush()
    assert len(first) == 150 and len(again) == 100
    assert asm.time_jumps == 1 and again[0].time_jump and not any(s.time_jump for s in again[1:])
    assert (
        all(s.present.all() for s in again) and asm.rejected.sum() == 0 and asm.clock_alarms == []
    )


def test_whole_set_forward_gap_is_taken_without_reset():
    """
    Every sensor silent 2 s (stamp time), then back.

    The majority moved forward; no reset, nothing rejected, every set complete.
    """
    asm = SampleSetAssembler(6, RATE)
    samples = list(interleaved(50)) + [
        (i, t + 2.0, v) for i, t, v in interleaved(150) if t >= T0 + 50 * T
    ]
    sets = feed(asm, samples)
    assert len(sets) == 150 and all(s.present.all() for s in sets)
    assert asm.time_jumps == 0 and asm.rejected.sum() == 0 and asm.clock_alarms == []


@pytest.mark.parametrize('m', [2, 3, 5, 24])
def test_attribution_for_m_sensors(m):
    """
    M = 2 has no majority.

    The time base the set ran on wins, the sensor that left it is the offending one. m >= 3: the
    others out-vote it. A whole-set jump is a jump for every m.
    """
    asm = SampleSetAssembler(m, RATE, clock_isolation_time=0.1)
    sets = feed(asm, clocked(200, m - 1, 5.0, 50, m=m))
    assert len(sets) == 200 and asm.time_jumps == 0
    assert all(s.present[: m - 1].all() for s in sets)
    assert asm.rejected_by_reason['clock'][m - 1] == 150 and asm.rejected.sum() == 150
    assert [a[0] for a in asm.clock_alarms] == [(m - 1,)]
    asm = SampleSetAssembler(m, RATE)
    feed(asm, interleaved(100, m=m))
    again = feed(asm, interleaved(100, m=m))
    assert asm.time_jumps == 1 and len(again) == 100 and all(s.present.all() for s in again)


def test_sensors_of_one_device_are_one_voter():
    """
    Two 3-axis IMUs as six channels (groups a, a, a, b, b, b): IMU b's clock runs 0.7 s ahead.

    Two voters, no majority: the incumbent time base (a) wins and all three channels of b are
    rejected and alarmed together.
    """
    asm = SampleSetAssembler(6, RATE, groups=['a'] * 3 + ['b'] * 3, clock_isolation_time=0.1)
    samples = [
        (i, t + (0.7 if i >= 3 and t >= T0 + 50 * T else 0.0), v) for i, t, v in interleaved(150)
    ]
    sets = feed(asm, samples)
    assert len(sets) == 150 and all(s.present[:3].all() for s in sets)
    assert asm.rejected_by_reason['clock'][3:].tolist() == [100] * 3
    assert [a[0] for a in asm.clock_alarms] == [(3, 4, 5)]


def test_bad_clock_on_the_first_sensor_to_speak_is_outvoted():
    """
    Sensor 0, stamped 1e8 s ahead from the start, speaks first and so sets the time base.

    Sensors 1 and 2 out-vote it (a majority move back: counted as one time jump), and from then on
    sensor 0 is the offending one.
    """
    asm = SampleSetAssembler(6, RATE, clock_isolation_time=0.1)
    sets = feed(asm, clocked(100, 0, 1e8, 0))
    assert asm.time_jumps == 1
    assert [a[0] for a in asm.clock_alarms] == [(0,)]
    good = [s for s in sets if s.stamp < T0 + 1e7]
    assert len(good) == 100 and all(s.present[1:].all() for s in good)


def test_rearm_raises_the_alarm_again():
    asm = SampleSetAssembler(6, RATE, clock_isolation_time=0.1)
    feed(asm, clocked(100, 1, 0.7, 20))
    assert len(asm.clock_alarms) == 1 and asm.offending == [1]
    asm.clock_alarms.clear()
    asm.rearm()
    assert asm.offending == []
    for i, t, v in clocked(200, 1, 0.7, 0):
        if t >= T0 + 100 * T + (0.7 if i == 1 else 0):
            asm.push(i, t, v)
    assert [a[0] for a in asm.clock_alarms] == [(1,)]


# ------------------------------------------ over-rate: a faster sensor is decimated
@pytest.mark.parametrize('factor', [2, 4, 10])
def test_over_rate_sensor_decimated_sets_stay_complete(factor):
    """
    Sensor 3 delivers ``factor`` x the rate (stamps every T / factor).

    Arrival in order with the others. Outcome: it is found over-rate after 16 of its sample
    intervals; from then on every set is complete, one per epoch, and the excess is
    rejected "rate"; nothing else is rejected.
    """
    n = 200
    samples = []
    for k in range(n):
        for i in range(6):
            if i == 3:
                samples += [(3, T0 + (k + j / factor) * T, 1000.0 * k + j) for j in range(factor)]
            else:
                samples.append((i, T0 + k * T, 1000.0 * k))
    asm = SampleSetAssembler(6, RATE)
    sets = feed(asm, samples)
    # found after 16 intervals; the flush at the end makes a set of the excess after the
    # last epoch (no other sensor there), left out
    settled = [s for s in sets if T0 + (16 / factor + 2) * T < s.stamp <= T0 + (n - 1) * T]
    assert asm.over_rate == [3]
    assert all(s.present.all() for s in settled)
    assert len(settled) == len({round((s.stamp - T0) / T) for s in settled})  # one set per epoch
    k = np.array([s.rates for s in settled])
    np.testing.assert_array_equal(k[:, 3], k[:, 0])  # the sample at the epoch's own instant
    r = asm.rejected_by_reason
    assert r['rate'][3] >= (factor - 1) * len(settled)
    assert asm.rejected.sum() == r['rate'].sum() == r['rate'][3]


def test_jittered_sensors_are_not_over_rate():
    rng = np.random.default_rng(4)
    jitter = rng.uniform(-0.2499 * T, 0.2499 * T, size=(6, 2000))
    asm = SampleSetAssembler(6, RATE)
    feed(asm, interleaved(2000, jitter=jitter, rng=rng))
    assert asm.over_rate == [] and asm.rejected.sum() == 0
