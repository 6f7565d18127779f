"""ParitySPRT: the Modified SPRT (4)-(6) and the controlled parity (22)-(24)."""
import math

import numpy as np
import pytest

from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.sequential import bound_steps, ParitySPRT

DODECA = Geometry.dodecahedron()


def sprt(controlled=False, noise=1.0, ratio=6.0, threshold=10.0, geometry=DODECA):
    return ParitySPRT(geometry, noise, ratio, threshold, controlled=controlled)


def test_cusum_recursion_by_hand():
    # noise 1, V_ii = 1/2: sigma_p^2 = 1/2, a1 = 6 * 1 * 1/2 = 3, gain a1/sigma_p^2 = 6,
    # a1/2 = 1.5. Sensor 0 sees |p| = 2, 3, 0.5, 0, 4:
    #   +6*0.5 = 3 -> 3;  +6*1.5 = 9 -> 12;  6*(-1) -> 6;  6*(-1.5) -> -3 -> 0;  +15 -> 15
    d = sprt()
    assert d.a1 == pytest.approx(np.full(6, 3.0), rel=1e-3)
    st = d.init_state()
    seq = [2.0, -3.0, 0.5, 0.0, 4.0]
    got = []
    for k, v in enumerate(seq):
        p = np.zeros(6)
        p[0] = v
        d.step(st, p, k)
        got.append(st.llr[0])
    expected = np.array([3.0, 12.0, 6.0, 0.0, 15.0])
    # rel 1e-3: the Fig. 3 axes are given to 4 decimals, so V_ii = 0.5 to ~1e-4.
    np.testing.assert_allclose(got, expected, rtol=1e-3, atol=1e-9)
    # Sensors 1..5 saw p = 0: every increment -9, so they sit at 0, reset each epoch.
    np.testing.assert_array_equal(st.llr[1:], 0.0)
    assert st.last_reset[0] == 3  # onset = the last epoch the CUSUM was 0
    assert d.onset(st)[0] == 3
    np.testing.assert_array_equal(d.onset(st)[1:], 4)


def test_onset_is_minus_one_when_never_reset():
    d = sprt()
    st = d.init_state()
    for k in range(3):
        d.step(st, np.full(6, 5.0), k)
    assert np.all(st.llr > 0)
    np.testing.assert_array_equal(d.onset(st), -1)


def test_alarm_isolates_largest_over_threshold():
    d = sprt(threshold=10.0)
    st = d.init_state((3,))
    st.llr[0] = [0, 11, 0, 12, 3, 0]  # two over B: the larger is isolated
    st.llr[1] = [0, 9.99, 0, 0, 0, 0]  # below B
    st.llr[2] = [10.0, 0, 0, 0, 0, 0]  # at B counts
    alarm, index = d.alarm(st)
    np.testing.assert_array_equal(alarm, [True, False, True])
    np.testing.assert_array_equal(index, [3, -1, 0])


def unequal_noise_sprt():
    return sprt(controlled=True, noise=np.array([1.0, 3.0, 1.0, 1.0, 0.5, 2.0]))


def test_controlled_parity_properties():
    d = unequal_noise_sprt()
    rng = np.random.default_rng(3)
    # Parity up to a few a1 so that many components exceed a1/2.
    p = rng.normal(size=(5000, 6)) * 3.0 * d.sigma_p
    ps = d.control(p)
    j = np.argmax(np.abs(p) / d.sigma_p, axis=-1)
    rows = np.arange(len(p))
    # The most likely faulty sensor (normalised argmax) is untouched.
    np.testing.assert_array_equal(ps[rows, j], p[rows, j])
    inc = d._gain * (np.abs(p) - d._half)
    inc_s = d._gain * (np.abs(ps) - d._half)
    other = np.ones_like(p, dtype=bool)
    other[rows, j] = False
    # Non-max components never increase their LLR (1e-12: rounding of |a1/2| - a1/2).
    assert np.all(inc_s[other] <= 1e-12 * d._gain.max())
    # None is lowered: a non-positive increment is kept as it was.
    keep = other & (inc <= 0)
    np.testing.assert_array_equal(ps[keep], p[keep])
    # Clamped ones keep their sign and sit at a1/2.
    clamped = other & (inc > 0)
    assert clamped.sum() > 1000  # the test exercises the clamp
    np.testing.assert_array_equal(np.sign(ps[clamped]), np.sign(p[clamped]))
    np.testing.assert_allclose(np.abs(ps)[clamped], np.broadcast_to(d._half, p.shape)[clamped])


def test_controlled_argmax_is_normalised():
    d = unequal_noise_sprt()
    # Noise 1 on sensor 0, 3 on sensor 1: sigma_p = 1.006, 1.616 (V mixes the noises),
    # a1/2 = 6 * noise * V_ii / 2 = 1.5, 4.5. |p_1| = 5 is the largest raw component and
    # over its a1/2 (z = 3.09), but |p_0| = 3.5 sigma_p,0 is the largest normalised one:
    # sensor 1 is clamped, sensor 0 kept.
    p = np.array([3.5 * d.sigma_p[0], 5.0, 0.0, 0.0, 0.0, 0.0])
    assert np.argmax(np.abs(p)) == 1 and np.argmax(np.abs(p) / d.sigma_p) == 0
    st = d.init_state()
    ps = d.step(st, p, 0)
    assert ps[0] == p[0]
    assert ps[1] == pytest.approx(d._half[1]) and d._half[1] < p[1]
    assert st.llr[1] == 0.0 and st.llr[0] > 0.0


def test_uncontrolled_leaves_parity_untouched():
    d = sprt(controlled=False)
    p = np.random.default_rng(4).normal(size=(50, 6)) * 5
    st = d.init_state((50,))
    out = d.step(st, p, 0)
    np.testing.assert_array_equal(out, p)
    np.testing.assert_allclose(st.llr, np.maximum(0, d._gain * (np.abs(p) - d._half)))


@pytest.mark.parametrize('controlled', [False, True])
def test_batch_and_scalar_paths_agree(controlled):
    d = sprt(controlled=controlled, noise=4.8e-6, threshold=8.0)
    rng = np.random.default_rng(5)
    runs, n = 4, 300
    f = np.zeros((n, runs, 6))
    f[150:, np.arange(runs), np.arange(runs)] = 3 * 4.8e-6  # a fault on sensor r in run r
    p = (f + 4.8e-6 * rng.standard_normal((n, runs, 6))) @ DODECA.projector
    batch = d.init_state((runs,))
    singles = [d.init_state() for _ in range(runs)]
    for k in range(n):
        out_b = d.step(batch, p[k], k)
        for r in range(runs):
            out_s = d.step(singles[r], p[k, r], k)
            np.testing.assert_array_equal(out_s, out_b[r])
        a_b, i_b = d.alarm(batch)
        for r in range(runs):
            a_s, i_s = d.alarm(singles[r])
            assert a_s == a_b[r] and i_s == i_b[r]
            if a_s:
                d.clear(singles[r], True)
        d.clear(batch, a_b)
    for r in range(runs):
        np.testing.assert_array_equal(singles[r].llr, batch.llr[r])
        np.testing.assert_array_equal(singles[r].last_reset, batch.last_reset[r])


def test_detection_only_geometry():
    g4 = DODECA.subset([0, 1, 2, 3])
    noise = 1.0
    d = ParitySPRT(g4, noise, 6.0, 8.0, controlled=True)
    assert not d.isolating
    rng = np.random.default_rng(6)
    p = rng.normal(size=(200, 4)) @ g4.projector
    # Rank-1 parity: every normalised component has the same magnitude.
    z = np.abs(p) / d.sigma_p
    np.testing.assert_allclose(z, z[:, :1].repeat(4, axis=1), rtol=1e-9)
    # The control is not applied (its argmax would be decided by rounding).
    st = d.init_state((200,))
    np.testing.assert_array_equal(d.step(st, p, 0), p)
    # A fault is detected, not isolated: alarm with index -1.
    st = d.init_state()
    f = np.array([10.0, 0, 0, 0])
    for k in range(5):
        d.step(st, f @ g4.projector, k)
    alarm, index = d.alarm(st)
    assert alarm and index == -1
    # clear() restarts the statistic and dates the onset at the current epoch.
    d.clear(st, np.asarray(alarm))
    np.testing.assert_array_equal(st.llr, 0.0)
    np.testing.assert_array_equal(d.onset(st), 4)


def test_clear_only_masked_runs():
    d = sprt()
    st = d.init_state((3,))
    d.step(st, np.full((3, 6), 4.0), 7)
    d.clear(st, np.array([False, True, False]))
    assert np.all(st.llr[[0, 2]] > 0)
    np.testing.assert_array_equal(st.llr[1], 0.0)
    np.testing.assert_array_equal(st.last_reset[1], 7)
    np.testing.assert_array_equal(st.last_reset[0], -1)


@pytest.mark.parametrize(
    'kwargs, field',
    [
        ({'threshold': 0.0}, 'threshold'),
        ({'threshold': np.nan}, 'threshold'),
        ({'noise': np.ones(5)}, 'noise_std'),
        ({'noise': -1.0}, 'noise_std'),
        ({'ratio': 0.0}, 'design_fault_ratio'),
    ],
)
def test_invalid_arguments_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        sprt(**kwargs)


def test_no_redundancy_rejected():
    g3 = DODECA.subset([0, 1, 3])
    with pytest.raises(ValueError, match='geometry'):
        ParitySPRT(g3, 1.0, 6.0, 8.0)


@pytest.mark.parametrize('n', [60.0, 31.25, 0.3 * 100.0, 59.94, 60.05, 12.5 * 0.5, 0.1])
def test_the_cap_keeps_b_half_a_floor_step_off_the_clipped_values_at_any_rate(n):
    """
    bound_steps: 4 n_c is a whole number less 1/2, and the fewest capped steps to B stay ceil(n).

    n = 60 and 31.25 (0.5 s at 120 and 62.5 Hz): n_c = n - 1/8. 0.3 * 100 is 30 plus a rounding
    error: still 29.875, not 30.125. A rate that makes 4 n fractional (59.94: 119.88 Hz) keeps B
    half a quarter step off too. The floor is a quarter of the cap at n_d = 4 n.
    """
    cap, floor = bound_steps(n, 4.0 * n)
    quarters = 4.0 * cap + 0.5
    assert quarters == pytest.approx(round(quarters), abs=1e-12) and quarters >= 1
    assert math.ceil(cap) == max(math.ceil(n - 1e-9), 1)
    assert floor == pytest.approx(4.0 * cap, rel=1e-14)
    if float(4.0 * n).is_integer() or n == 0.3 * 100.0:
        assert cap == pytest.approx(n - 0.125, abs=1e-12)
    assert bound_steps(0.0, 0.0) == (0.0, 0.0)
