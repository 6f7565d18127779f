"""
The designed threshold gives the targeted false-alarm rate, by simulation.

White-noise parity of the dodecahedron (no uncertain factors), 50 Hz, default design
fault ratio 6, thresholds designed by core/threshold.py (method "arl") for a per-system
mean time between false alarms of 1 min and 10 min. Vectorized over runs. A system false
alarm is the first alarm of any sensor; after it the detector is cleared (all LLRs 0,
the state it started from), so each run is a renewal process and the mean time between
false alarms is (runs x horizon) / (number of alarms): no run is censored.
"""
import numpy as np
import pytest

from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.methods import DetectorParams, make_detector

SIGMA = 4.8481e-6
RATE = 50.0
DODECA = Geometry.dodecahedron()


def simulate(mtbf_s, runs, horizon, seed, chunk=500):
    """
    Mean time between system false alarms (s) and first-alarm epochs per run.

    Parity p = sigma * U^T z, z ~ N(0, I_3): exactly the law of V nu (V = U^T U) at half
    the random numbers.
    """
    dets = [make_detector(DetectorParams(method=m, false_alarm_mtbf=mtbf_s, sample_rate=RATE),
                          DODECA, SIGMA) for m in ('modified', 'advanced')]
    states = [d.init_state((runs,)) for d in dets]
    alarms = np.zeros(2, dtype=np.int64)
    first = np.full((2, runs), -1)
    rng = np.random.default_rng(seed)
    u = SIGMA * DODECA.basis
    for c0 in range(0, horizon, chunk):
        n = min(chunk, horizon - c0)
        p = (rng.standard_normal((n * runs, 3)) @ u).reshape(n, runs, 6)
        for i in range(n):
            for j, (d, st) in enumerate(zip(dets, states)):
                d.step(st, p[i], c0 + i)
                alarm, _ = d.alarm(st)
                if alarm.any():
                    alarms[j] += alarm.sum()
                    first[j, alarm & (first[j] < 0)] = c0 + i
                    d.clear(st, alarm)
    mtbfa = runs * horizon / RATE / np.maximum(alarms, 1)
    return mtbfa, alarms, first, dets[0].threshold


@pytest.mark.parametrize(
    'target_s, runs, horizon',
    [
        (60.0, 2000, 3000),  # 1 min: ~2000 alarms expected in 2000 x 60 s
        # 10 min: ~330 alarms at the target in 2000 x 100 s. Renewal counting needs no horizon
        # longer than the target, only enough alarms: each run starts where the detector is put
        # after an alarm (cleared), and the run lengths are near-exponential (a CUSUM from 0:
        # a shift of a few samples, ~1e-3 of the mean), so the counts per run are t / MTBF up to
        # that shift. (2000 x 200 s gave 651 alarms: MTBFA 614 s.)
        (600.0, 2000, 5000),
    ],
)
def test_measured_mtbfa_matches_design(target_s, runs, horizon):
    mtbfa, alarms, first, b = simulate(target_s, runs, horizon, seed=int(target_s))
    mod, adv = mtbfa
    print(f'\ntarget {target_s:.0f} s, B = {b:.4f}: Modified SPRT MTBFA {mod:.1f} s '
          f'({alarms[0]} alarms), Advanced SPRT {adv:.1f} s ({alarms[1]} alarms)')
    # Enough alarms that Monte Carlo noise is small: the count is ~Poisson, so with
    # >= 250 alarms the MTBFA estimate has a relative std <= 1/sqrt(250) = 6.3 %, and the factor
    # of 2 below (ln 2 = 0.69 on a log scale) is > 10 of those std away.
    assert alarms[0] >= 250, alarms
    # The design's claim: within a factor of 2 of the target. The
    # factor covers the design's approximations (union bound over 6 correlated
    # sensors, Markov-chain ARL, near-exponential run lengths), Monte Carlo noise is
    # ~20x smaller than it.
    assert target_s / 2 <= mod <= 2 * target_s, (mod, target_s)
    # Advanced SPRT: the controlled parity only lowers increments (non-max components
    # clamped to zero increment, the max one unchanged), so from the same start its
    # LLRs stay pathwise <= the Modified SPRT's: its first alarm is never earlier.
    never = first < 0
    t_mod = np.where(never[0], horizon, first[0])
    t_adv = np.where(never[1], horizon, first[1])
    assert np.all(t_adv >= t_mod)
    # Its measured MTBFA is then at least the Modified SPRT's up to Monte Carlo noise: three
    # relative std of the ratio of the two Poisson counts, conservatively taken as independent
    # (they are positively correlated: the same noise), 3 sqrt(1/n_mod + 1/n_adv) (~0.1 at
    # 2000 alarms, ~0.24 at 330), and so also at least half the target: the design is
    # conservative for it.
    noise = 3.0 * np.sqrt(1.0 / alarms[0] + 1.0 / max(alarms[1], 1))
    assert adv >= (1.0 - noise) * mod, (adv, mod, noise)
    assert adv >= target_s / 2, (adv, target_s)
