"""
Monitor: modes, fused rate, missing data, timeouts, time jumps, reconfiguration, events.

A fixed B = 24.0 (the "arl" design for the dodecahedron at F/N = 6 and 3 years, see
test_paper_figures.py) keeps these tests free of the threshold design's cost; the design
itself is tested with core/threshold.py.
"""
import math

import numpy as np
import pytest

from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.kalman import KalmanConfig
from redundant_imu_fdi.core.methods import DetectorParams
from redundant_imu_fdi.core.monitor import Mode, Monitor, MonitorConfig
from redundant_imu_fdi.core.pipeline import FdiPipeline
from redundant_imu_fdi.sim import Fault, simulate

SIG = 4.8481e-6  # 1 deg/h in rad/s
RATE = 50.0
T = 1.0 / RATE
B = 24.0
GEOM = Geometry.dodecahedron()
KF = KalmanConfig()  # the node's default model


def make_monitor(**kw):
    kw.setdefault('calibration_time', 10.0)
    kw.setdefault('detector', DetectorParams(threshold=B))
    kw.setdefault('kalman', KF)
    return Monitor(GEOM, MonitorConfig.for_geometry(GEOM, SIG, RATE, **kw))


def run(mon, sim, invalid=None):
    """Feed a SimResult; a dropout is missing, a NaN sample invalid (as the assembler says)."""
    if invalid is None:
        invalid = np.isnan(sim.measurements) & ~sim.missing
    return [mon.update(t, row, inv) for t, row, inv in zip(sim.t, sim.measurements, invalid)]


def events(results):
    return [e for r in results for e in r.events]


def test_mode_sequence_second_fault_isolated_third_not_isolable():
    faults = [
        Fault(0, 'bias', 15.0, 10.0),
        Fault(3, 'bias', 25.0, 10.0),
        Fault(5, 'bias', 35.0, 10.0),
        Fault(1, 'dropout', 45.0),
    ]
    sim = simulate(GEOM, 50.0, RATE, noise_std=SIG, faults=faults, seed=11)
    res = run(make_monitor(), sim)
    modes = [r.mode for r in res]
    change = [modes[0]] + [b for a, b in zip(modes, modes[1:]) if a is not b]
    assert change == [Mode.CALIBRATING, Mode.MONITORING, Mode.DETECTION_ONLY, Mode.NO_FDI]
    # calibration for 10 s of stamp time, no statistic during it
    t_mon = next(r.stamp for r in res if r.mode is Mode.MONITORING)
    assert 10.0 <= t_mon <= 10.0 + 2 * T
    assert all(not r.llr.any() for r in res if r.mode is Mode.CALIBRATING)
    ev = events(res)
    sprt = [e for e in ev if e.reason == 'sprt']
    assert [e.sensor_index for e in sprt] == [0, 3]
    for e, onset in zip(sprt, (15.0, 25.0)):
        assert e.llr >= e.threshold == B
        # a 10 sigma bias adds ~21 to the LLR per sample (alpha (z - alpha/2), z = 7.1,
        # alpha = 4.24): isolation within a few samples, Page's onset on the true onset
        assert onset <= e.stamp <= onset + 0.2
        assert e.onset_stamp <= e.stamp and abs(e.onset_stamp - onset) <= 0.1
    assert sprt[0].active_sensors == ('gyro_2', 'gyro_3', 'gyro_4', 'gyro_5', 'gyro_6')
    assert sprt[1].capability.value == 'detection_only'
    det = [e for e in ev if e.reason == 'detected_not_isolable']
    # one event per fault: the persisting third fault is reported once, not every time
    # the cleared statistic crosses again
    assert len(det) == 1 and all(e.sensor_index == -1 and e.llr >= B for e in det)
    assert 35.0 <= det[0].stamp <= 35.2 and abs(det[0].onset_stamp - 35.0) <= 0.1
    assert all(35.0 <= e.stamp < 45.6 for e in det)
    (to,) = [e for e in ev if e.reason == 'timeout']
    assert to.sensor_index == 1 and 45.5 <= to.stamp <= 45.5 + 2 * T
    assert to.capability.value == 'none'
    assert len(ev) == len(sprt) + len(det) + 1
    final = res[-1]
    assert final.active.tolist() == [False, False, True, False, True, True]
    assert np.all(np.isfinite(final.fused_rate)) and not final.llr.any()


def test_fused_rate_within_3_sigma_on_nominal_run():
    # Ideal sensors (no uncertain factors: misalignment is a rate error the parity cannot
    # remove), white noise only: each axis error / sqrt(cov_ii) is N(0,1), so 99.73 % of
    # epochs fall within 3 sigma. 4500 epochs: the fraction's std is 0.08 %; assert >= 99.3 %.
    sim = simulate(GEOM, 90.0, RATE, noise_std=SIG, errors=None, seed=2)
    res = run(make_monitor(), sim)
    err = np.array([r.fused_rate for r in res]) - sim.true_rate
    sd = np.sqrt(np.diag(res[-1].fused_covariance))
    np.testing.assert_allclose(sd, SIG / np.sqrt(2.0), rtol=0.01)  # dodecahedron: H^T H = 2 I
    assert np.mean(np.abs(err) <= 3 * sd) >= 0.993
    assert not events(res)


def test_missing_and_nan_never_enter_filter_or_llr():
    faults = [Fault(2, 'nan', 12.0, probability=0.05), Fault(4, 'dropout', 20.0, end=20.2)]
    sim = simulate(GEOM, 30.0, RATE, noise_std=SIG, faults=faults, seed=3)
    invalid = np.isnan(sim.measurements) & ~sim.missing
    mon = make_monitor()
    res = run(mon, sim, invalid)
    assert not events(res)
    assert mon.missing.tolist() == [0, 0, 0, 0, 10, 0]
    assert mon.invalid[2] == invalid[:, 2].sum() > 0 and mon.invalid.sum() == mon.invalid[2]
    assert mon.samples.sum() == sim.measurements.size - 10 - invalid.sum()
    bad = np.isnan(sim.measurements).any(axis=1)
    for k in np.flatnonzero(bad):
        r = res[k]
        assert not r.processed and np.isnan(r.parity).all()
        assert np.all(np.isfinite(r.fused_rate))  # five sensors present
        if r.mode is Mode.MONITORING and res[k - 1].mode is Mode.MONITORING:
            np.testing.assert_array_equal(r.llr, res[k - 1].llr)  # held
    assert all(r.processed for r, b in zip(res, bad) if not b)
    assert np.isfinite(mon.kalman.x).all() and np.isfinite(mon.kalman.b).all()


def test_timeout_isolates_and_stays_isolated_until_reset():
    sim = simulate(
        GEOM, 30.0, RATE, noise_std=SIG, faults=[Fault(1, 'dropout', 15.0, end=17.0)], seed=4
    )
    mon = make_monitor()
    res = run(mon, sim, np.zeros_like(sim.missing))
    (ev,) = events(res)
    assert ev.reason == 'timeout' and ev.sensor_index == 1 and ev.sensor_name == 'gyro_2'
    # last valid sample at 14.98: isolated at the first epoch more than 0.5 s later
    assert 15.48 < ev.stamp <= 15.5 + 1e-9
    assert not res[-1].active[1] and res[-1].present[1]  # it came back, still isolated
    assert mon.mode is Mode.MONITORING
    mon.reset()
    assert mon.mode is Mode.CALIBRATING and mon.active.all()
    res2 = run(mon, simulate(GEOM, 15.0, RATE, noise_std=SIG, seed=5, t0=30.0))
    assert not events(res2) and res2[-1].mode is Mode.MONITORING and res2[-1].active.all()


def test_consecutive_invalid_samples_isolate_with_invalid_data():
    sim = simulate(
        GEOM, 25.0, RATE, noise_std=SIG, faults=[Fault(3, 'nan', 20.0, probability=1.0)], seed=6
    )
    res = run(make_monitor(sensor_timeout=2.0, max_consecutive_invalid=25), sim)
    (ev,) = events(res)
    assert ev.reason == 'invalid_data' and ev.sensor_index == 3
    assert ev.stamp == pytest.approx(20.0 + 24 * T)  # the 25th NaN in a row


def test_time_jump_and_gap_cause_no_isolation():
    mon = make_monitor()
    a = simulate(GEOM, 20.0, RATE, noise_std=SIG, seed=7)
    res = run(mon, a)
    mon.notify_time_jump()  # the bag loops
    same = {'noise_std': SIG, 'errors': a.errors}  # the same gyros, new noise
    res += run(mon, simulate(GEOM, 10.0, RATE, seed=8, **same))
    # backward without notification: handled the same way
    res += run(mon, simulate(GEOM, 10.0, RATE, seed=9, t0=2.0, **same))
    # the whole input stops for 5 s (no epoch at all), then resumes
    res += run(mon, simulate(GEOM, 10.0, RATE, seed=10, t0=17.0, **same))
    assert not events(res) and mon.active.all() and mon.mode is Mode.MONITORING


def test_isolate_from_outside_and_modes_below_four():
    mon = make_monitor()
    ev = mon.isolate(5, 'persisted', 1.0)
    assert ev.reason == 'persisted' and ev.sensor_index == 5 and not mon.active[5]
    assert mon.isolate(5, 'persisted', 1.0) is None
    with pytest.raises(ValueError, match='index'):
        mon.isolate(6, 'persisted', 1.0)
    for i in (4, 3):
        mon.isolate(i, 'persisted', 1.0)
    res = run(mon, simulate(GEOM, 12.0, RATE, noise_std=SIG, errors=None, seed=12))
    assert res[-1].mode is Mode.NO_FDI and math.isnan(res[-1].threshold)
    err = (
        res[-1].fused_rate
        - simulate(GEOM, 12.0, RATE, noise_std=SIG, errors=None, seed=12).true_rate[-1]
    )
    # 5 sigma: one sample
    assert np.all(np.abs(err) <= 5 * np.sqrt(np.diag(res[-1].fused_covariance)))


def test_isolate_false_runs_the_statistic_on():
    sim = simulate(GEOM, 20.0, RATE, noise_std=SIG, faults=[Fault(0, 'bias', 15.0, 10.0)], seed=13)
    res = run(make_monitor(isolate=False), sim)
    assert not events(res) and res[-1].active.all() and res[-1].llr[0] > 10 * B


def test_pipeline_from_config_with_jitter():
    # Through FdiPipeline (assembler + monitor), ROS-like stamps jittered by +-T/5:
    # the fault on sensor 2 is isolated, nothing else, all epochs assembled.
    t0 = 1_700_000_000.0
    cfg = FdiConfig.from_mapping({'calibration_time': 10.0, 'threshold': B})
    sim = simulate(
        GEOM, 20.0, RATE, noise_std=SIG, faults=[Fault(2, 'bias', t0 + 15.0, 10.0)], seed=14, t0=t0
    )
    rng = np.random.default_rng(14)
    pipe = FdiPipeline(cfg)
    out = []
    for t, row in zip(sim.t, sim.measurements):
        for i in rng.permutation(6):
            out += pipe.push(int(i), t + rng.uniform(-0.2, 0.2) * T, row[i])
    out += pipe.flush()
    assert len(out) == sim.n == pipe.epochs and pipe.rejected.sum() == 0
    ev = events(out)
    assert [(e.sensor_index, e.reason) for e in ev] == [(2, 'sprt')]
    # set stamp = mean of jittered stamps; no sooner than evidence_time (the bounded SPRT step)
    late = cfg.evidence_time
    assert t0 + 15.0 + late - T - 0.2 * T <= ev[0].stamp <= t0 + 15.2 + late
