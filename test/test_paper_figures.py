"""
The paper's Figs. 5, 7, 8, 9 as assertions.

Set-up: dodecahedron, Table 2 trajectory, Table 1 errors (seeded), sigma = 1 deg/h,
50 Hz, 180 s. Decision: calibration 60 s (the paper does not say; it must end before the
fault at 100 s and see the 10 deg/s sinusoid). B is designed ("arl", F/N = 6, 3 years
per system): B = 24.0 for the dodecahedron (the paper's 5.08 is not reproducible, see
threshold_eq7 in core/threshold.py and docs/results.md). The KF is the node's default
model (KalmanConfig()); its Markov time
must be long (the paper's constant misalignment): with tau = 1 h the X estimate wanders
by ~1e-5 and leaves a ~5 sigma_p parity bias at 30 deg/s, and Fig. 7 fails.

The runs go through the Monitor the node runs, the compiled one (the core's where numba is
off): its epochs are the core's to 1e-12 per element (test_fast_equivalence.py,
test_kernel_contract.py), at a third of the core's CPU here; the claims are the method's.
Horizons: the whole of Table 2 (180 s) where a claim needs its 30 deg/s segment (130-180 s:
Figs. 7 and 9, the compensation's hardest part); Fig. 5 to the end of the sinusoid (80 s),
Fig. 8 to its 0.4 s window after the onset: what they assert lies there.
"""
import numpy as np
import pytest
from redundant_imu_fdi import fast
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.kalman import KalmanConfig
from redundant_imu_fdi.core.methods import DetectorParams
from redundant_imu_fdi.core.monitor import Mode, Monitor, MonitorConfig
from redundant_imu_fdi.sim import Fault, simulate

SIG = 4.8481e-6
RATE = 50.0
GEOM = Geometry.dodecahedron()
CAL = 60.0
FAULTY = 2
ONSET = 100.0


def monitor(method='advanced', compensation='modified', isolate=True, threshold=None):
    """Return the node's Monitor for the set-up: compiled (numba), else the core's."""
    cfg = MonitorConfig.for_geometry(
        GEOM, SIG, RATE, calibration_time=CAL, compensation=compensation, isolate=isolate,
        detector=DetectorParams(method=method, threshold=threshold), kalman=KalmanConfig(),
    )
    if not fast.available():
        return Monitor(GEOM, cfg)
    from redundant_imu_fdi.fast.monitor import FastMonitor

    mon = FastMonitor(GEOM, cfg)
    assert mon.covered(), 'every set-up here is one the kernel covers'
    return mon


@pytest.fixture(scope='module')
def B():
    """Return the designed threshold (the Monitor's own design for six sensors)."""
    b = monitor().threshold
    assert 20.0 < b < 30.0
    return b


def run(mon, sim):
    res = [mon.update(t, row) for t, row in zip(sim.t, sim.measurements)]
    llr = np.array([r.llr for r in res])
    return res, llr


def sim(seed, fault=False, duration=180.0):
    faults = [Fault(FAULTY, 'bias', ONSET, 10.0)] if fault else []
    return simulate(GEOM, duration, RATE, noise_std=SIG, faults=faults, seed=seed)


@pytest.mark.parametrize('seed', [0, 1])
def test_fig5_uncompensated_parity_crosses_B(B, seed):
    # to the end of the 10 deg/s sinusoid (80 s): the crossing comes within a second of the
    # calibration's end (measured 60.4 s and 60.7 s), the LLR at 1300 B and 3600 B by 80 s
    s = sim(seed, duration=80.0)
    res, llr = run(monitor(compensation='none', isolate=False, threshold=B), s)
    # misalignment x rate (5e-4 x 10 deg/s ~ 5 sigma_p) and bias enter the raw parity:
    # the LLR drifts up with no fault, as in Fig. 5 (up to ~1e5 there, at 30 deg/s)
    assert llr.max() > 10 * B
    assert (llr[s.t >= CAL] >= B).any(axis=0).sum() >= 1


@pytest.mark.parametrize('seed', [0, 1])
def test_fig7_modified_parity_stays_below_B(B, seed):
    s = sim(seed)
    res, llr = run(monitor(threshold=B), s)
    mon_period = s.t >= CAL
    # calibration ends on the epoch where 60 s of stamp time have been summed (+- a sample)
    assert all(r.mode is Mode.MONITORING for r, t in zip(res, s.t) if t >= CAL + 0.05)
    # deterministic for the seed; in-control ARL at B is ~3e10 samples per sensor, so a
    # crossing in 6000 epochs would mean the compensation failed, not bad luck
    assert llr[mon_period].max() < B
    assert not [e for r in res for e in r.events]


def test_fig8_uncontrolled_modified_sprt_drives_a_healthy_llr_over_B(B):
    s = sim(3, fault=True, duration=ONSET + 0.4 + 1.0 / RATE)  # to the end of the window
    assert s.t[-1] >= ONSET + 0.4 - 1e-9
    _, llr = run(monitor(method='modified', isolate=False, threshold=B), s)
    healthy = np.delete(np.arange(6), FAULTY)
    before = s.t < ONSET
    assert llr[before].max() < B
    # the fault leaks into every parity component (|V_jk| F = 2.2 sigma = 3.2 sigma_p >
    # a1/2 = 2.1 sigma_p): healthy LLRs rise ~4 per sample; paper: over B within 0.4 s
    window = (s.t >= ONSET) & (s.t <= ONSET + 0.4)
    assert (llr[window][:, healthy] >= B).any()


def test_fig9_advanced_sprt_isolates_the_faulty_sensor_only():
    s = sim(3, fault=True)
    mon = monitor()  # designed B, re-designed for the five sensors after the isolation
    res, llr = run(mon, s)
    ev = [e for r in res for e in r.events]
    assert [(e.sensor_index, e.reason) for e in ev] == [(FAULTY, 'sprt')]
    # 10 sigma bias: ~21 per sample on the faulty LLR; tolerance 0.2 s (10 samples)
    assert ONSET <= ev[0].stamp <= ONSET + 0.2 and ev[0].onset_stamp >= ONSET - 0.1
    assert ev[0].llr >= ev[0].threshold
    healthy = np.delete(np.arange(6), FAULTY)
    thr = np.array([r.threshold for r in res])
    # the controlled parity holds every healthy LLR below B, before and after isolating
    assert np.all(llr[:, healthy] < thr[:, None])
    assert res[-1].active.tolist() == [True, True, False, True, True, True]
    assert res[-1].threshold != ev[0].threshold  # threshold re-designed for 5 sensors
