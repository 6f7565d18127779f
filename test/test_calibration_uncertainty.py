"""
The test is scaled by what calibration left unknown (Monitor._test_scale), and learns it later.

A vehicle that stands still while the two-stage KF calibrates gives it no way to learn
the misalignment (X w = 0 at rest). Without the scaling, the first manoeuvre turns the
unlearned misalignment (5e-4 rad x 10 deg/s ~ 25 sigma_p at 1 deg/h noise) into false
isolations of healthy gyros; with it, the test loses sensitivity instead, and says so.
With tracking on, the KF goes on learning the directions calibration did not see once
motion arrives (core/compensator.py ``learning``), and the sensitivity comes back.

The two seeded pairs of 120 s runs use the FastMonitor (``compiled``, the node's default): its
epochs equal the core's per element (test_fast_equivalence.py, test_kernel_contract.py; on
these runs events and every epoch's sensitivity agree to 3e-16) and cost 2-2.6x less CPU; the
fault while the KF learns runs through the core Monitor itself.
"""
import numpy as np
import pytest
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core.monitor import Monitor
from redundant_imu_fdi.fast.monitor import FastMonitor
from redundant_imu_fdi.sim import Fault, RestThen, simulate, SmoothRandom, table1_errors, Table2


def _run(trajectory, seed, duration=120.0, faults=(), until_first_event=False, monitor=Monitor,
         block_time=0.0, **overrides):
    """
    Return the events and the monitoring epochs' (t, sensitivity); until_first_event: to one.

    ``monitor``: the Monitor class (Monitor, the core, or FastMonitor, compiled);
    ``block_time``: the node's parameter (the low-frequency test, its budget split).
    """
    cfg = FdiConfig.defaults().replace(block_time=block_time)
    g = cfg.geometry()
    sim = simulate(
        g,
        duration,
        cfg.sample_rate,
        trajectory,
        errors=table1_errors(g, np.random.default_rng(seed)),
        faults=faults,
        seed=seed,
    )
    mon = monitor(g, cfg.monitor_config(**overrides))
    events, sens = [], []
    for t, row in zip(sim.t, sim.measurements):
        r = mon.update(float(t), row)
        events += r.events
        if r.mode.value == 'monitoring':
            block = mon.block_statistic if block_time > 0 else None
            top = float(block.max()) / mon.block_threshold if block is not None else 0.0
            sens.append((t, mon.sensitivity, float(r.llr.max()) / r.threshold, top))
        if events and until_first_event:
            break
    return events, np.array(sens)


@pytest.mark.parametrize('seed', [1, 2])
def test_calibration_at_rest_gives_no_false_isolation_and_reports_low_sensitivity(seed):
    rest = RestThen(35.0, SmoothRandom(seed=seed))  # calibration (30 s) entirely at rest
    # frozen X, b (tracking 0): the scaling alone, without the later learning
    unscaled, _ = _run(rest, seed, until_first_event=True, calibration_covariance=False,
                       tracking_time=0.0, monitor=FastMonitor)
    assert unscaled, 'the scenario must provoke false isolations without the scaling'
    events, sens = _run(rest, seed, tracking_time=0.0, monitor=FastMonitor)
    assert events == []
    # moving at ~10 deg/s with the misalignment unknown (prior 2e-3): sigma_e >> sigma_p
    assert sens[:, 1].min() < 0.1


@pytest.mark.parametrize('seed', [1, 2])
def test_calibration_in_motion_keeps_full_sensitivity(seed):
    events, sens = _run(SmoothRandom(seed=seed), seed, monitor=FastMonitor)
    assert events == []
    # 30 s of motion pins X and b to well under sigma_p: the scale stays ~1 (measured
    # >= 0.98 on such runs; 0.95 leaves room for other seeds)
    assert sens[:, 1].min() > 0.95


@pytest.mark.parametrize('block_time', [0.0, 0.5])
def test_boot_at_rest_then_motion_learns_misalignment_and_isolates_a_10_sigma_bias(block_time):
    """
    Static for 60 s (calibration 30 s at rest), then tumbling; Table 1 errors, defaults.

    A 10 sigma bias at 200 s on gyro 3: isolated within 5 s, nothing before (the noise and
    errors do not depend on the fault, so the run before 200 s is the healthy run).
    Before the KF went on learning after calibration, the first motion took the sensitivity
    to 0.001 for good and this bias was never isolated. With the low-frequency test on
    (block_time 0.5 s, its B_b and the per-sample B each of half the budget) the same, and
    its statistics stay low: the largest healthy S_j over seeds 0-9 is 0.20 B_b
    (``scripts/boot_at_rest.py --case dodeca``; this seed 0.06; 0.175 B_b with kf_robust and
    the block noise measured again in motion after this calibration at rest), the per-sample
    one 0.11 B.
    """
    seed = 1
    events, sens = _run(RestThen(60.0, SmoothRandom(seed=seed)), seed, duration=206.0,
                        faults=[Fault(2, 'bias', 200.0, size=10.0)], block_time=block_time)
    assert [(e.sensor_index, e.reason.value) for e in events] == [(2, 'sprt')], events
    assert 200.0 <= events[0].stamp <= 205.0
    t, s = sens[:, 0], sens[:, 1]
    healthy = t < 200.0
    # bounds at 2.5 times the largest of seeds 0-9 (0.11 B, 0.20 B_b): room for a seed's
    # spread, far under an alarm
    assert sens[healthy, 2].max() < 0.3
    assert sens[healthy, 3].max() < 0.5
    # the unlearned misalignment at the first motion (prior 0.05 x 10 deg/s >> sigma_p) ...
    assert s[(t > 60.0) & (t < 62.0)].min() < 0.1
    # ... learned within 100 s of motion (measured: back above 0.99 by 80 s; 0.95 leaves room)
    assert s[(t > 160.0) & (t < 200.0)].min() > 0.95


@pytest.mark.parametrize('learn_rise, model_error', [(False, False), (True, False), (True, True)])
def test_a_fault_while_the_kf_learns_is_isolated_not_learned(learn_rise, model_error):
    """
    Calibration 2 s at low rate (X left unseen), then Table 2's motion: the KF learns X.

    A 30 sigma bias on gyro 2 at 2.6 s and a 10 sigma one on gyro 5 at 3.6 s arrive while
    it learns; each is isolated within evidence_time + 3 periods of its onset, the least
    time the bounded SPRT takes (evidence_time * sample_rate capped steps) and the delay it
    has without the learning. When the KF stepped on the epochs right after an onset it
    explained the fault as X w: the 30 sigma bias was never isolated, the 10 sigma one
    took 0.6 s. The same with ``learn_rise`` (a waiting epoch dropped on a statistic's rise
    of one capped step, not its level): each fault raises its statistic by a capped step an
    epoch; and with ``learn_model_error`` beside it (R gains what the innovations show beyond
    the KF's covariance: a fault's residual would widen X's covariance, not be taught to X).
    """
    cfg = FdiConfig.defaults().replace(calibration_time=2.0, learn_rise=learn_rise,
                                       learn_model_error=model_error)
    g = cfg.geometry()
    onsets = {1: 2.6, 4: 3.6}
    sim = simulate(g, 5.0, cfg.sample_rate, Table2(), errors=None, seed=31,
                   faults=[Fault(1, 'bias', 2.6, size=30.0), Fault(4, 'bias', 3.6, size=10.0)])
    mon = Monitor(g, cfg.monitor_config())
    events, learning_at = [], {}
    for t, row in zip(sim.t, sim.measurements):
        for i, onset in onsets.items():
            if i not in learning_at and t >= onset:
                learning_at[i] = mon.compensator.learning
        events += mon.update(float(t), row).events
    assert learning_at == {1: True, 4: True}, 'both faults must arrive while the KF learns'
    assert [(e.sensor_index, e.reason.value) for e in events] == [(1, 'sprt'), (4, 'sprt')]
    bound = cfg.evidence_time + 3.0 / cfg.sample_rate
    for e in events:
        assert 0.0 <= e.stamp - onsets[e.sensor_index] <= bound, (e, bound)


@pytest.mark.parametrize('learn_rise, model_error', [(False, False), (True, False), (True, True)])
def test_a_stuck_axis_while_the_kf_learns_is_isolated_not_learned(learn_rise, model_error):
    """
    As above, a stuck gyro 2 from 2.6 s: an X row of -h_2 would explain it (a scale of -1).

    Its residual, the rate's change since the onset, takes the statistic up by capped steps:
    isolated within evidence_time + 3 periods, with either gate (and ``learn_model_error``),
    and nothing else.
    """
    cfg = FdiConfig.defaults().replace(calibration_time=2.0, learn_rise=learn_rise,
                                       learn_model_error=model_error)
    g = cfg.geometry()
    sim = simulate(g, 5.0, cfg.sample_rate, Table2(), errors=None, seed=31,
                   faults=[Fault(1, 'stuck', 2.6)])
    mon = Monitor(g, cfg.monitor_config())
    events, learning = [], None
    for t, row in zip(sim.t, sim.measurements):
        if learning is None and t >= 2.6:
            learning = mon.compensator.learning
        events += mon.update(float(t), row).events
    assert learning, 'the fault must arrive while the KF learns'
    assert [(e.sensor_index, e.reason.value) for e in events] == [(1, 'sprt')], events
    assert 0.0 <= events[0].stamp - 2.6 <= cfg.evidence_time + 3.0 / cfg.sample_rate, events
