"""
Fault and bad-input matrix.

Every row has a documented outcome, and none may crash, hang or isolate a healthy gyro.

Monitor rows run 20-30 s of monitoring of simulated Table 2 motion at 50 Hz after the
node's default calibration (30 s), with the node's other defaults too (B from a 3-year
MTBF, the compiled Monitor); fault rows on ideal sensors, the nominal rows with the Table 1
uncertain factors.
So a false isolation in any row is a real defect, not bad luck: at that design the
chance of a false alarm of the set within 30 s of monitoring is ~30 s / 9.5e7 s = 3e-7.
The rows whose faults start at ONSET run on one noise draw (SEED) and one motion of each kind,
so they have the same samples before it (the simulator draws the noise before the faults): they
share that run. One Monitor runs the calibration and the monitoring to ONSET, and each row goes
on from a copy of it (:func:`from_onset`: the samples asserted equal to the bit, the Monitor
deterministic, so each row's epochs are those of its own run from the start;
test_a_row_from_the_shared_start_is_the_row_run_whole checks one). One draw for all of them (not
one per sensor): what the rows cover is each kind of fault on each sensor, and no row's outcome
hangs on its draw (faults of 10 sigma and more against the 6 sigma design, a false isolation
3e-7 per row).
Data rows go through FdiPipeline (the node's path from per-sensor samples to epochs);
configuration rows through FdiConfig.
"""
from __future__ import annotations

import copy
from dataclasses import fields
import math

import numpy as np
import pytest
from redundant_imu_fdi.bench.runs import MonitorRun, run_monitor
from redundant_imu_fdi.config import ConfigError, FdiConfig
from redundant_imu_fdi.sim import Fault, simulate, SmoothRandom, Table2

RATE = 50.0
CAL = FdiConfig.defaults().calibration_time  # s, the node default (30 s)
ONSET = CAL + 5.0  # s, 5 s after the end of calibration
SENSORS = range(6)
SEED = 100  # the noise of the rows with faults from ONSET (module docstring)


def _sim(duration: float, faults=(), seed: int = 7, errors=None, trajectory=None):
    """
    Fault rows use ideal sensors (errors=None) so that each row tests its fault.

    The uncertain factors have their own nominal rows below and the soak (test_soak.py).
    """
    return simulate(_geometry(), duration, RATE, trajectory or Table2(), faults=faults,
                    seed=seed, errors=errors)


def _geometry():
    return FdiConfig.defaults().geometry()


#: the paper's tactical gyros with their noise configured (1 deg/h, as the simulator makes
#: them); the defaults otherwise, noise learning included
TACTICAL = FdiConfig.from_mapping({'noise_std': [4.8481e-6]})


def _monitor(config: FdiConfig):
    """
    Return the node's gyro Monitor for ``config``: compiled (``compiled: true``, its default).

    The compiled Monitor's results are the core's to rounding, per element, on randomized runs
    (test_kernel_contract.py, test_fast_equivalence.py); here each row's outcome is asserted on
    the path the node takes, at a tenth of the core's CPU in the monitoring epochs.
    """
    from redundant_imu_fdi.fast.monitor import FastMonitor

    assert config.compiled
    return FastMonitor(config.geometry(), config.monitor_config())


def _run(sim, config: FdiConfig | None = None):
    return run_monitor(_monitor(config or TACTICAL), sim.t, sim.measurements, sim.true_rate)


def _joined(head: MonitorRun, tail: MonitorRun) -> MonitorRun:
    """Return the run of ``head``'s epochs followed by ``tail``'s (one Monitor, copied between)."""
    modes = head.modes + [m for k, m in enumerate(tail.modes)
                          if k or not head.modes or m[1] is not head.modes[-1][1]]
    return MonitorRun(
        epochs=head.epochs + tail.epochs,
        events=head.events + tail.events,
        max_llr_fraction=max(head.max_llr_fraction, tail.max_llr_fraction),
        modes=modes,
        fused_error=np.vstack([head.fused_error, tail.fused_error]),
        monitoring_epochs=head.monitoring_epochs + tail.monitoring_epochs,
    )


@pytest.fixture(scope='module')
def from_onset():
    """
    Return run(sim): :func:`_run` of ``sim``, its epochs before ONSET shared with other rows.

    The first row of a seed and motion runs the Monitor to ONSET and keeps it; each row asserts
    its samples before ONSET are those (bit for bit), then goes on from a copy of it
    (FastMonitor's deepcopy: the same state).
    """
    starts: dict = {}

    def run(sim) -> MonitorRun:
        k0 = int(np.searchsorted(sim.t, ONSET - 1e-9))
        key = (sim.seed, round(float(sim.true_rate[:k0].sum()), 9))
        if key not in starts:
            mon = _monitor(TACTICAL)
            head = run_monitor(mon, sim.t[:k0], sim.measurements[:k0], sim.true_rate[:k0])
            starts[key] = (sim.t[:k0].copy(), sim.measurements[:k0].copy(), mon, head)
        t, y, mon, head = starts[key]
        assert np.array_equal(t, sim.t[:k0]) and np.array_equal(y, sim.measurements[:k0])
        tail = run_monitor(copy.deepcopy(mon), sim.t[k0:], sim.measurements[k0:],
                           sim.true_rate[k0:])
        return _joined(head, tail)

    return run


def test_a_row_from_the_shared_start_is_the_row_run_whole(from_onset) -> None:
    """A row gone on from the shared Monitor at ONSET has the epochs of its run from the start."""
    sim = _sim(ONSET + 15.0, [Fault(3, 'bias', ONSET, size=10.0)], seed=SEED)
    whole, shared = _run(sim), from_onset(sim)
    key = [(e.sensor_index, e.reason, e.stamp, e.onset_stamp, e.llr, e.threshold)
           for e in whole.events]
    assert key and key == [(e.sensor_index, e.reason, e.stamp, e.onset_stamp, e.llr,
                            e.threshold) for e in shared.events]
    assert whole.modes == shared.modes and whole.epochs == shared.epochs
    assert whole.max_llr_fraction == shared.max_llr_fraction
    assert np.array_equal(whole.fused_error, shared.fused_error)


# ---------------------------------------------------------------- single faults
# kind -> (size, probability, latest isolation after onset in s). Sizes are in units of
# noise_std (F/N), ramp in noise_std per second, scale as a fraction. Each is well above
# the design fault (F/N = 6) once it has developed, so isolation within the window is
# the promised outcome; the window only bounds the run, it is not a timing assertion.
DETECTED = {
    'bias': (10.0, 0.01, 5.0),
    'ramp': (1.0, 0.01, 12.0),  # 1 sigma/s: 6 sigma after 6 s
    'stuck': (0.0, 0.01, 5.0),  # frozen at its value at onset; the body keeps turning
    'noise': (10.0, 0.01, 5.0),  # std x10 on one gyro
    'scale': (1e-3, 0.01, 5.0),  # 1000 ppm of ~10 deg/s = ~36 deg/h = ~36 sigma
    'spikes': (40.0, 0.05, 10.0),  # +-40 sigma on 5 % of the samples
}


MOTION_FAULTS = ('scale', 'stuck')
#: the kinds the low-frequency test isolates first, in 3 s of 0.5 s blocks (its bound: 4 blocks
#: of evidence): a 1 sigma/s ramp (its block means step up block by block) and the spikes
#: (their block means are several block-noise sigmas), both before the per-sample CUSUM
BLOCK_DECIDES = ('ramp', 'spikes')


@pytest.mark.parametrize('sensor', SENSORS)
@pytest.mark.parametrize('kind', sorted(DETECTED))
def test_fault_isolates_the_faulty_gyro_only(kind: str, sensor: int, from_onset) -> None:
    size, prob, window = DETECTED[kind]
    fault = Fault(sensor, kind, ONSET, size=size, probability=prob)
    # scale and stuck show only where the body turns about the gyro's axis: Table 2's
    # axis is nearly perpendicular to gyro 3 (projection -0.02), so these two kinds run
    # on SmoothRandom motion, which turns every axis (10 deg/s rms each).
    traj = SmoothRandom(seed=0) if kind in MOTION_FAULTS else None
    run = from_onset(_sim(ONSET + 15.0, [fault], seed=SEED, trajectory=traj))
    assert [e.sensor_index for e in run.events] == [sensor], run.events
    ev = run.events[0]
    assert ev.reason == 'sprt'
    assert ONSET <= ev.stamp <= ONSET + window
    # the deciding test's statistic over its own threshold: the per-sample llr over B, or the
    # low-frequency test's S over B_b (block_time 0.5 s, the node's default) for the kinds
    # whose 0.5 s means leave the block noise first (BLOCK_DECIDES)
    assert ev.test == ('block' if kind in BLOCK_DECIDES else 'sample')
    assert ev.llr >= ev.threshold > 0
    # Page's change-time estimate: the last zero of that CUSUM, before the alarm; it may
    # precede the onset by noise-driven excursions (a few seconds at most at this design).
    assert ONSET - 5.0 <= ev.onset_stamp <= ev.stamp
    assert len(ev.active_sensors) == 5 and f'gyro_{sensor + 1}' not in ev.active_sensors
    assert ev.capability.value == 'isolation'  # 5 dodecahedron gyros still isolate
    assert np.all(np.isfinite(run.fused_error[-10:]))


@pytest.mark.parametrize('sensor', SENSORS)
def test_ramp_too_slow_to_cross_threshold_stays_undetected_without_harm(
    sensor: int, from_onset
) -> None:
    """
    0.005 sigma/s for 15 s is 0.075 sigma at the end: far below the design fault.

    Outcome: no isolation, and the fused rate moves only by the drift's own LS share.
    """
    rate = 0.005
    fault = Fault(sensor, 'ramp', ONSET, size=rate)
    faulty = _sim(ONSET + 15.0, [fault], seed=SEED)
    nominal = _sim(ONSET + 15.0, [], seed=SEED)  # same seed: differs by the fault only
    run_f, run_n = from_onset(faulty), from_onset(nominal)
    assert run_f.events == [] and run_n.events == []
    assert run_f.max_llr_fraction < 1.0
    drift = rate * faulty.noise_std[sensor] * (faulty.t[-1] - ONSET)
    bound = np.linalg.norm(_geometry().pinv[:, sensor]) * drift
    diff = np.abs(run_f.fused_error - run_n.fused_error).max()
    # the LS fused rate is linear in the measurements: the only difference is pinv[:, k] * drift
    assert diff <= bound * (1 + 1e-6) + 1e-15


# ---------------------------------------------------------------- sequences
@pytest.mark.parametrize('first,second', [(0, 3), (2, 5), (4, 1)])
def test_second_fault_after_first_isolation_is_isolated(first: int, second: int,
                                                        from_onset) -> None:
    faults = [
        Fault(first, 'bias', ONSET, size=10.0),
        Fault(second, 'bias', ONSET + 10.0, size=10.0),
    ]
    run = from_onset(_sim(ONSET + 20.0, faults, seed=SEED))
    assert [(e.sensor_index, e.reason) for e in run.events] == [(first, 'sprt'), (second, 'sprt')]
    assert run.events[1].stamp >= ONSET + 10.0
    assert len(run.events[1].active_sensors) == 4
    # 4 gyros left: detection only (rank-1 parity)
    assert run.events[1].capability.value == 'detection_only'


@pytest.mark.parametrize('sensors', [(0, 3, 5), (1, 2, 4)])
def test_third_fault_is_detected_not_isolable(sensors: tuple[int, int, int],
                                              from_onset) -> None:
    a, b, c = sensors
    faults = [Fault(a, 'bias', ONSET, size=10.0), Fault(b, 'bias', ONSET + 10.0, size=10.0),
              Fault(c, 'bias', ONSET + 20.0, size=10.0)]
    run = from_onset(_sim(ONSET + 30.0, faults, seed=SEED))
    got = [(e.sensor_index, e.reason) for e in run.events]
    assert got[:2] == [(a, 'sprt'), (b, 'sprt')]
    third = run.events[2:]
    assert third, 'the third fault was not reported'
    # outcome: reported as a detection with no sensor named, never a guess at a sensor
    assert all(e.reason == 'detected_not_isolable' and e.sensor_index == -1 for e in third)
    assert len(third) == 1  # one event per fault (latched), not one per re-crossing
    assert third[0].stamp >= ONSET + 20.0
    assert run.modes[-1][1].value == 'detection_only'


@pytest.mark.parametrize('sensor', [0, 3, 5])
def test_fault_during_calibration_absorbed_without_wrong_isolation(sensor: int) -> None:
    """
    A 10 sigma bias from t = 1 s, during the calibration (CAL s).

    Assumption (a) of eq. (21) (no fault at the start) is broken, so the outcome is whatever the KF
    made of the step when it froze X and b at the end of calibration: mostly taken for the sensor's
    fixed bias, the rest left in the modified parity (observed: the faulty gyro is isolated right
    after calibration for some sensors, not at all for others). What is promised, and asserted: no
    healthy gyro is ever isolated, and an isolation, if any, names the faulty gyro and comes after
    calibration.
    """
    fault = Fault(sensor, 'bias', 1.0, size=10.0)
    run = _run(_sim(CAL + 30.0, [fault], seed=500 + sensor))
    assert [e.sensor_index for e in run.events] in ([], [sensor])
    assert all(e.reason == 'sprt' and e.stamp >= CAL for e in run.events)
    assert run.modes[0][1].value == 'calibrating' and run.modes[1][1].value == 'monitoring'


@pytest.mark.parametrize('trajectory', ['table2', 'random'])
@pytest.mark.parametrize('seed', [101, 102, 104])
def test_nominal_run_with_uncertain_factors_has_no_isolation(seed: int, trajectory: str) -> None:
    """
    Table 1 misalignment, scale factor and bias, 30 s after calibration.

    The modified parity (21) must keep every LLR below B (Fig. 7); at the 3-year design a crossing
    in 30 s has probability ~3e-7, so one is a compensation defect.
    """
    traj = Table2() if trajectory == 'table2' else SmoothRandom(seed=seed)
    run = _run(_sim(CAL + 30.0, [], seed=seed, errors='table1', trajectory=traj))
    assert run.events == []
    assert [m.value for _, m in run.modes] == ['calibrating', 'monitoring']
    assert math.isclose(run.modes[1][0], CAL, abs_tol=2.0 / RATE)
    assert run.max_llr_fraction < 1.0


# ---------------------------------------------------------------- configuration
BAD_PARAMETERS = [
    ('sensor_names', ['a', 'a', 'b', 'c', 'd', 'e']),
    ('sensor_names', 'gyro_1'),
    ('sensor_topics', ['/g'] * 6),
    ('sensor_types', ['imu'] * 5),
    ('sensor_types', 'quaternion'),
    ('sensor_fields', 'w'),
    ('sensor_axes', [1.0, 0.0, 0.0] * 6),  # rank 1
    ('sensor_axes', [2.0, 0.0, 0.0] * 6),  # not unit
    ('sensor_axes', [1.0, 0.0] * 6),  # not 3 per sensor
    ('noise_std', -1e-6),
    ('noise_std', float('nan')),
    ('noise_std', [1e-6] * 5),
    ('sample_rate', 0.0),
    ('sample_rate', float('inf')),
    ('sample_rate', 'fast'),
    ('body_frame_id', 3),
    ('autostart', 'yes'),
    ('method', 'kalman'),
    ('compensation', 'full'),
    ('calibration_time', -1.0),
    ('design_fault_ratio', 1.0),  # a1 / sigma_p < 1.596: CUSUM drifts up with no fault
    ('design_fault_ratio', 0.0),
    ('false_alarm_mtbf', 0.0),
    ('threshold', -1.0),
    ('threshold_method', 'siegmund'),
    ('warn_fraction', 1.5),
    ('warn_fraction', 0.0),
    ('sensor_timeout', 0.0),
    ('max_consecutive_invalid', 0),
    ('max_consecutive_invalid', 2.5),
    ('accel_bias_std', -1.0),
    ('accel_kf_x_std', 0.0),
    ('accel_kf_bias_std', -1.0),
    ('accel_px4_rate_threshold', 0.0),
    ('accel_px4_angle_threshold', -1.0),
    ('evidence_time', -0.5),
    ('evidence_time', 61.0),
    ('settle_time', -1.0),
    ('block_time', -0.5),
    ('block_time', 61.0),
    ('accel_block_time', -0.5),
    ('accel_block_time', 61.0),
    ('motion_average_time', -0.5),
    ('motion_average_time', 61.0),
    ('learn_lag_time', -0.5),
    ('learn_lag_time', 61.0),
    ('saturation_limit', -1.0),
    ('sync_tolerance', 1.0),
    ('sync_wait', -0.1),
    ('time_jump_threshold', 0.0),
    ('health_decimation', 0),
    ('diagnostics_period', 0.0),
    ('stale_timeout', -1.0),
    ('event_log', 5),
    ('persist_isolations', 1),
    ('input_qos', 'best_effort'),
    ('kf_tau', 0.0),
    ('kf_x_std', -1.0),
    ('kf_bias_std', 0.0),
    ('kf_bias_walk', -1.0),
    ('px4_rate_threshold', 0.0),
    ('px4_angle_threshold', -1.0),
    ('glt_persistence', 0),
    ('misalignment_std', -1e-4),
    ('scale_factor_std', float('nan')),
    ('bias_std', -1e-6),
    ('quantization', -1e-3),
    ('tracking_time', -1.0),
    ('motion_model', 'yes'),
    ('lag_model', 'on'),  # a string, not a bool
    ('learn_lag', 'on'),  # a string, not a bool
    ('learn_rise', 'on'),  # a string, not a bool
    ('remeasure_noise', 'on'),  # a string, not a bool
    ('learn_model_error', 'on'),  # a string, not a bool
    ('block_window_trial', 'on'),  # a string, not a bool
    ('kf_robust', 'yes'),  # a string, not a bool
    ('fast_io', 'true'),  # a string, not a bool
    ('compiled', 1),  # an integer, not a bool
    ('device_names', ['imu_a']),  # 1 name for 6 devices (topics)
    ('isolation_scope', 'imu'),
    ('cascade_window', float('nan')),
    ('calibration_file', 5),
    ('calibration_max_age', -1.0),
    # accelerometers: alone, with no accel_names, a list of another count
    ('accel_names', ['a1', 'a2']),  # fewer than 4
    ('accel_names', ['gyro_1', 'a2', 'a3', 'a4']),  # a gyro's name
    ('accel_topics', ['/a']),
    ('accel_types', ['imu', 'imu']),
    ('accel_fields', ['x', 'y']),
    ('accel_axes', [1.0, 0.0, 0.0]),
    ('accel_positions', [0.0, 0.0, 0.0]),
    ('accel_noise_std', [0.1, 0.1]),
    ('accel_quantization', [0.1, 0.1]),
    ('accel_saturation_limit', -1.0),
    ('no_such_parameter', 1.0),
    ('sampel_rate', 100.0),  # a typo: refused, not silently ignored
    # ranges: beyond them the node would misbehave
    ('sync_wait', 1e9),  # the fused rate stalls at the first dropout
    ('sync_wait', 0.6),  # longer than sensor_timeout (0.5 s)
    ('diagnostics_period', 1e-6),  # 2,200 arrays/s
    ('diagnostics_period', 1e4),
    ('sensor_timeout', 1e3),
    ('sensor_timeout', 0.01),  # under two periods at 50 Hz
    ('stale_timeout', 1e-4),
    ('stale_timeout', 1e4),
    ('time_jump_threshold', 1e9),  # a real jump back never recognised
    ('time_jump_threshold', 0.05),  # under sync_wait (0.1 s)
    ('health_decimation', 10**9),
    ('calibration_time', 1e9),
    ('false_alarm_mtbf', 1e300),  # beyond what the ARL design resolves
    ('false_alarm_mtbf', 0.1),
    ('design_fault_ratio', 1e6),
    ('sample_rate', 1e6),
    ('sample_rate', 0.1),
]


@pytest.mark.parametrize(
    'name,value', BAD_PARAMETERS, ids=[f'{n}={v!r}'[:40] for n, v in BAD_PARAMETERS]
)
def test_invalid_parameter_rejected_naming_it(name: str, value) -> None:
    with pytest.raises(ConfigError) as info:
        FdiConfig.from_mapping({name: value})
    assert info.value.parameter == name
    assert str(info.value).startswith(name)


#: The edges of every range the spec sets: accepted. Third item: the other parameters the
#: edge needs (sync_wait <= sensor_timeout <= ...; the defaults otherwise).
EDGES = [
    ('sync_wait', 0.0, {}),
    ('sync_wait', 1.0, {'sensor_timeout': 3.0}),
    ('diagnostics_period', 0.05, {}),
    ('diagnostics_period', 60.0, {}),
    ('sensor_timeout', 0.04, {'sync_wait': 0.04}),
    ('sensor_timeout', 10.0, {}),
    ('stale_timeout', 0.1, {}),
    ('stale_timeout', 60.0, {}),
    ('time_jump_threshold', 0.1, {}),
    ('time_jump_threshold', 60.0, {}),
    ('health_decimation', 3000, {}),
    ('calibration_time', 3600.0, {}),
    ('false_alarm_mtbf', 1.0, {}),
    ('false_alarm_mtbf', 3.3e10, {}),
    ('design_fault_ratio', 100.0, {}),
    ('sample_rate', 1.0, {'sensor_timeout': 2.0, 'time_jump_threshold': 2.0}),
    ('sample_rate', 10_000.0, {}),
    ('block_time', 0.04, {}),  # two periods at 50 Hz
    ('block_time', 0.02, {}),  # one: valid, the test off with a warning (test_block_test.py)
    ('accel_block_time', 0.04, {}),
    ('accel_block_time', 60.0, {}),
]


@pytest.mark.parametrize('name,value,others', EDGES, ids=[f'{n}={v!r}' for n, v, _ in EDGES])
def test_range_edges_accepted(name: str, value, others: dict) -> None:
    assert getattr(FdiConfig.from_mapping({**others, name: value}), name) == value


@pytest.mark.parametrize('name,value', [('sync_wait', 1e9), ('diagnostics_period', 1e-6)])
def test_range_refusal_gives_the_range(name: str, value) -> None:
    with pytest.raises(ConfigError, match=r'must be in \[[0-9.e+-]+, [0-9.e+-]+\] s, got'):
        FdiConfig.from_mapping({name: value})


# A parameter file as the node reads it (rcl): YAML 1.2 numbers are doubles in both.
YAML_ROWS = [
    ('noise_std: 1e-6', 'noise_std', (1e-6,) * 6),
    ('false_alarm_mtbf: 1.0e9', 'false_alarm_mtbf', 1e9),
    ('sample_rate: 0x64', 'sample_rate', 100.0),  # strtol base 0, as rcl
    ('persist_isolations: y', 'persist_isolations', True),  # an rcl bool word
    ('body_frame_id: 1_000', 'body_frame_id', '1_000'),  # a string for rcl, 1000 for YAML 1.1
]


@pytest.mark.parametrize('line,name,value', YAML_ROWS, ids=[r[0] for r in YAML_ROWS])
def test_parameter_file_read_as_ros_reads_it(tmp_path, line: str, name: str, value) -> None:
    f = tmp_path / 'p.yaml'
    f.write_text(f'/**:\n  ros__parameters:\n    {line}\n')
    assert getattr(FdiConfig.from_yaml(f), name) == value


def test_every_parameter_has_an_invalid_row() -> None:
    covered = {n for n, _ in BAD_PARAMETERS}
    missing = {f.name for f in fields(FdiConfig)} - covered
    assert not missing, f'no invalid-value row for {sorted(missing)}'


# ---------------------------------------------------------------- data rows (FdiPipeline)
# Ideal sensors at rest (white noise only): these rows are about transport, so any
# isolation of a healthy gyro here is a defect of the assembly / Monitor path.
DATA_RATE = 50.0
DATA_N = 400  # 8 s
T0 = 1_700_000_000.0  # a ROS-like stamp origin


def _pipeline(**params):
    from redundant_imu_fdi.core.pipeline import FdiPipeline

    cfg = FdiConfig.defaults().replace(calibration_time=2.0, **params)
    return FdiPipeline(cfg)


def _stream(n: int = DATA_N, seed: int = 3):
    """(n, 6) stamps and values of a nominal run, T0 + k / rate."""
    rng = np.random.default_rng(seed)
    stamps = np.repeat((T0 + np.arange(n) / DATA_RATE)[:, None], 6, axis=1)
    return stamps, rng.standard_normal((n, 6)) * 4.8481e-6


def _samples(stamps, values, skip=None):
    """Per set, sensors in order; skip(k, i) -> True drops that sample."""
    for k in range(stamps.shape[0]):
        for i in range(6):
            if skip is None or not skip(k, i):
                yield i, float(stamps[k, i]), float(values[k, i])


def _feed(pipe, samples):
    results = []
    for i, s, v in samples:
        results.extend(pipe.push(i, s, v))
    if hasattr(pipe, 'flush'):
        results.extend(pipe.flush())
    return results


def _events(results):
    return [e for r in results for e in r.events]


def _rejects(pipe, reason: str) -> np.ndarray:
    """Per-sensor reject count for a reason (SampleSetAssembler.rejected_by_reason)."""
    src = getattr(pipe, 'rejected_by_reason', None)
    if src is None:
        src = pipe.assembler.rejected_by_reason
    return np.asarray(src.get(reason, np.zeros(6)))


@pytest.mark.parametrize('sensor', [0, 4])
def test_nan_and_inf_values_rejected_and_counted(sensor: int) -> None:
    stamps, values = _stream()
    bad = {
        150: math.nan,
        160: math.inf,
        170: -math.inf,
        200: math.nan,
        230: math.inf,
        260: -math.inf,
    }
    for k, v in bad.items():
        values[k, sensor] = v
    pipe = _pipeline()
    res = _feed(pipe, _samples(stamps, values))
    assert _events(res) == []
    assert _rejects(pipe, 'non_finite')[sensor] == len(bad)
    assert len(res) == DATA_N  # every set still comes out, without the bad sample
    assert pipe.incomplete_sets == 0  # the sample came: counted as rejected, not as lost
    for k in bad:
        r = next(r for r in res if abs(r.stamp - stamps[k, 0]) < 1e-6)
        assert not r.present[sensor] and r.present.sum() == 5
        assert np.all(np.isfinite(r.fused_rate)) and np.all(np.isfinite(r.llr))


def test_zero_stamps_rejected_and_counted() -> None:
    stamps, values = _stream()
    for k in (120, 121, 300):
        stamps[k, 2] = 0.0
    pipe = _pipeline()
    res = _feed(pipe, _samples(stamps, values))
    assert _events(res) == []
    assert _rejects(pipe, 'zero_stamp')[2] == 3
    assert not any(r.stamp == 0.0 for r in res)


def test_duplicate_and_out_of_order_stamps_rejected() -> None:
    stamps, values = _stream()
    samples = list(_samples(stamps, values))
    # duplicate: gyro_2's sample of set 150 sent twice; out of order: gyro_5's sample of
    # set 200 sent again after set 210 (older than its newest)
    dup = samples.index((1, float(stamps[150, 1]), float(values[150, 1])))
    samples.insert(dup + 1, samples[dup])
    late = samples.index((4, float(stamps[210, 4]), float(values[210, 4])))
    samples.insert(late + 1, (4, float(stamps[200, 4]), 0.0))
    pipe = _pipeline()
    res = _feed(pipe, samples)
    assert _events(res) == []
    assert _rejects(pipe, 'duplicate')[1] == 1
    # the re-sent sample is 0.2 s old, more than the sync window (sync_wait 0.1 s) behind
    # the other gyros: that is "clock" (off the consensus), held and
    # dropped at gyro_5's next sample; within the window it would be out_of_order / late
    assert (
        _rejects(pipe, 'out_of_order')[4] + _rejects(pipe, 'late')[4] + _rejects(pipe, 'clock')[4]
        == 1
    )
    assert len(res) == DATA_N and all(r.present.all() for r in res)


def test_lost_samples_and_sets_are_counted_never_silent() -> None:
    """
    Lost samples and sets are counted, never silent.

    gyro_4 loses sets 150-159 (10 samples), then every gyro loses sets 250-254 (a stall that
    overflowed every input queue). Outcome: 10 incomplete sets and 5 missing sets counted, every
    other set comes out complete, no isolation (0.1 s and 0.2 s are under sensor_timeout).
    """
    stamps, values = _stream()
    pipe = _pipeline()
    res = _feed(
        pipe,
        _samples(stamps, values, skip=lambda k, i: (i == 3 and 150 <= k < 160) or 250 <= k < 255),
    )
    assert _events(res) == []
    assert (pipe.incomplete_sets, pipe.missing_sets) == (10, 5)
    assert len(res) == DATA_N - 5
    assert sum(not r.present.all() for r in res) == 10


def test_stamps_jittered_by_half_a_period_still_assemble() -> None:
    """
    Each stamp off by up to +-1/4 period.

    A set spans at most half a period, the sync_tolerance (0.5 of the period), so every set is
    assembled complete.
    """
    stamps, values = _stream()
    stamps = stamps + np.random.default_rng(9).uniform(-0.25, 0.25, stamps.shape) / DATA_RATE
    pipe = _pipeline()
    res = _feed(pipe, _samples(stamps, values))
    assert _events(res) == []
    assert len(res) == DATA_N and all(r.present.all() for r in res)


def test_gyro_starting_late_joins_without_isolation() -> None:
    """
    gyro_4 starts 0.4 s late (less than sensor_timeout, during calibration).

    The sets before come out with 5 gyros, then it joins; no isolation.
    """
    stamps, values = _stream()
    pipe = _pipeline()
    res = _feed(pipe, _samples(stamps, values, skip=lambda k, i: i == 3 and k < 20))
    assert _events(res) == []
    assert all(r.present[3] for r in res[-100:]) and all(r.active.all() for r in res)


def test_silent_gyro_isolated_by_timeout_and_stays_isolated_when_back() -> None:
    """
    gyro_3 silent from 4 s (set 200) to 6 s, then back.

    Outcome: isolated with reason timeout once sensor_timeout (0.5 s of stamp time) has passed;
    still isolated after it returns (a gyro that dropped out is not trusted again without ~/reset);
    re-admitted by reset.
    """
    stamps, values = _stream()
    pipe = _pipeline()
    res = _feed(pipe, _samples(stamps, values, skip=lambda k, i: i == 2 and 200 <= k < 300))
    ev = _events(res)
    assert [(e.sensor_index, e.reason) for e in ev] == [(2, 'timeout')]
    assert T0 + 4.0 + 0.5 - 0.03 <= ev[0].stamp <= T0 + 4.0 + 0.5 + 0.1
    # incomplete while gyro_3 was active (0.5 s = 25 sets, to the set of its isolation);
    # sets without an isolated gyro are complete
    assert 25 <= pipe.incomplete_sets <= 27 and pipe.missing_sets == 0
    assert not res[-1].active[2] and res[-1].active.sum() == 5
    pipe.reset()
    stamps2, values2 = _stream(200, seed=4)
    res2 = _feed(pipe, _samples(stamps2 + DATA_N / DATA_RATE, values2))
    assert _events(res2) == [] and res2[-1].active.all()


def test_backward_time_jump_resets_without_isolation() -> None:
    """
    After 8 s the stream starts again at T0 (a bag played twice).

    No isolation, the sets after the jump come out.
    """
    stamps, values = _stream()
    s2, v2 = _stream(200, seed=8)
    samples = list(_samples(stamps, values)) + list(_samples(s2, v2))
    pipe = _pipeline()
    res = _feed(pipe, samples)
    assert _events(res) == []
    after = [r for r in res[DATA_N - 5:] if r.stamp < T0 + 4.0 - 1e-6]  # the replayed sets
    assert len(after) >= 190  # all 200 but those the assembly drops while it resets
    assert res[-1].active.all()
    assert pipe.missing_sets == 0  # no gap is counted across the jump


def test_saturated_values_rejected_briefly_isolated_when_persistent() -> None:
    """
    saturation_limit 0.1 rad/s.

    A 10-sample clip on gyro_1 is rejected (saturated) and counted, no isolation. A gyro stuck at
    its limit for more than max_consecutive_invalid (25) samples is isolated with reason
    invalid_data: its output carries no information while it is pinned.
    """
    limit = 0.1
    stamps, values = _stream()
    values[150:160, 0] = limit
    values[250:300, 5] = -limit
    pipe = _pipeline(saturation_limit=limit)
    res = _feed(pipe, _samples(stamps, values))
    assert _rejects(pipe, 'saturated')[0] == 10
    assert [(e.sensor_index, e.reason) for e in _events(res)] == [(5, 'invalid_data')]


# ------------------------------------------------- clock faults: a bad clock is its fault
# Ideal sensors, Table 2 motion, the node defaults (sync_wait 0.1 s, sensor_timeout 0.5 s,
# so a clock offence isolates after sensor_timeout / 2 = 0.25 s). gyro_2
# (index 1) gets a bad clock, gyro_3 (index 2) a 10 sigma bias at ONSET. Samples arrive in
# the order they were taken (the driver's stamp is wrong, not the arrival), as in a bag.
CLOCK_BAD, BIAS = 1, 2
CLOCK_FROM = ONSET - 3.0
CLOCK_ISOLATION = 0.25  # s: sensor_timeout / 2 at the defaults
CLOCK_T = 1.0 / RATE


def _node_pipeline():
    """Return the node's pipeline at its defaults: the gyros' Monitor compiled (FdiSession's)."""
    from redundant_imu_fdi.core.pipeline import FdiPipeline
    from redundant_imu_fdi.fast.swap import use_fast

    cfg = FdiConfig.defaults()
    pipe = FdiPipeline(cfg)
    assert cfg.compiled and use_fast(pipe, 'the fault matrix')
    return pipe


def _push(pipe, sim, ks, offset: float | None, start: float, single: bool) -> list:
    """Push sets ``ks`` of ``sim``, gyro_2 stamped ``offset`` off from ``start`` (or only then)."""
    res = []
    for k in ks:
        t = sim.t[k]
        hit = offset is not None and (abs(t - start) < 1e-9 if single else t >= start - 1e-9)
        for i in range(6):
            stamp = T0 + t + (offset if hit and i == CLOCK_BAD else 0.0)
            res += pipe.push(i, stamp, float(sim.measurements[k, i]))
    return res


@pytest.fixture(scope='module')
def clock_start():
    """
    Return the clock rows' run (gyro_3 biased at ONSET) to CLOCK_FROM: (pipeline, results, sim).

    No clock fault starts before CLOCK_FROM, so every clock row has these sets first; each goes on
    from a copy of the pipeline (its assembler and its compiled Monitor in the same state).
    """
    sim = _sim(ONSET + 10.0, [Fault(BIAS, 'bias', ONSET, size=10.0)], seed=21)
    pipe = _node_pipeline()
    k0 = int(np.searchsorted(sim.t, CLOCK_FROM - 1e-9))
    res = _push(pipe, sim, range(k0), None, CLOCK_FROM, False)
    return pipe, res, sim, k0


def _clock_run(clock_start, offset: float | None, start: float = CLOCK_FROM,
               single: bool = False):
    """Return (pipeline, results, sim) of the clock rows' run, gyro_2's clock off from start."""
    assert start >= CLOCK_FROM  # the shared sets have no clock fault
    head, res, sim, k0 = clock_start
    pipe = copy.deepcopy(head)
    res = res + _push(pipe, sim, range(k0, len(sim.t)), offset, start, single)
    return pipe, res + pipe.flush(), sim


@pytest.fixture(scope='module')
def clock_reference(clock_start):
    """Return the same run without the clock fault: gyro_3 isolated at its usual delay."""
    pipe, res, _ = _clock_run(clock_start, None)
    (ev,) = _events(res)
    assert (ev.sensor_index, ev.reason) == (BIAS, 'sprt')
    return ev.stamp - T0


@pytest.mark.parametrize('offset', [0.12, 0.7, -5.0, 1e8])
def test_one_gyro_clock_off_isolated_clock_bias_on_another_still_isolated(
    offset, clock_start, clock_reference
) -> None:
    """
    gyro_2 stamped ``offset`` from CLOCK_FROM on.

    Outcome: every one of its samples from then on is rejected "clock"; it is isolated with reason
    clock after CLOCK_ISOLATION of consensus time (before the Monitor's timeout, 0.5 s); no other
    gyro is isolated, no set loses another gyro, nothing resets; the bias on gyro_3 is isolated at
    its usual delay, plus at most 3 periods (measured +1: the five-gyro parity carries a smaller
    share of the fault than the six-gyro one).
    """
    pipe, res, sim = _clock_run(clock_start, offset)
    ev = _events(res)
    assert [(e.sensor_index, e.reason) for e in ev] == [(CLOCK_BAD, 'clock'), (BIAS, 'sprt')]
    clock, bias = ev
    assert T0 + CLOCK_FROM - CLOCK_T - 1e-6 <= clock.onset_stamp <= T0 + CLOCK_FROM + 1e-6
    assert (
        CLOCK_ISOLATION <= clock.stamp - clock.onset_stamp <= CLOCK_ISOLATION + 2 * CLOCK_T + 1e-6
    )
    assert len(clock.active_sensors) == 5 and clock.capability.value == 'isolation'
    delay = bias.stamp - T0 - ONSET
    assert 0 <= delay <= clock_reference - ONSET + 3 * CLOCK_T + 1e-6, (
        delay,
        clock_reference - ONSET,
    )
    n_bad = int(np.sum(sim.t >= CLOCK_FROM - 1e-9))
    assert _rejects(pipe, 'clock')[CLOCK_BAD] == n_bad and pipe.rejected.sum() == n_bad
    assert pipe.time_jumps == 0 and len(res) == len(sim.t)
    assert all(np.delete(r.present, CLOCK_BAD).all() for r in res)


def test_single_stray_stamp_rejected_forgotten_bias_delay_unchanged(
    clock_start, clock_reference
) -> None:
    """
    One gyro_2 message stamped 0.7 s ahead.

    Rejected "clock" once, no isolation of gyro_2, the bias on gyro_3 isolated at exactly its usual
    stamp.
    """
    pipe, res, _ = _clock_run(clock_start, 0.7, single=True)
    ev = _events(res)
    assert [(e.sensor_index, e.reason) for e in ev] == [(BIAS, 'sprt')]
    assert ev[0].stamp - T0 == pytest.approx(clock_reference, abs=1e-6)
    assert _rejects(pipe, 'clock')[CLOCK_BAD] == 1 and pipe.rejected.sum() == 1
    assert pipe.time_jumps == 0


def test_clock_fault_at_the_bias_onset_delays_it_by_the_clock_isolation_at_most(
    clock_start, clock_reference,
) -> None:
    """
    The worst case: gyro_2's clock goes 0.7 s off at the very onset of gyro_3's bias.

    Until gyro_2 is isolated (CLOCK_ISOLATION) every epoch lacks an active gyro and the Monitor
    holds the detector, so the bias waits that long; outcome asserted: still both isolated, reasons
    right, delay <= usual + CLOCK_ISOLATION + 3 periods.
    """
    pipe, res, _ = _clock_run(clock_start, 0.7, start=ONSET)
    ev = _events(res)
    assert [(e.sensor_index, e.reason) for e in ev] == [(CLOCK_BAD, 'clock'), (BIAS, 'sprt')]
    delay = ev[1].stamp - T0 - ONSET
    assert delay <= clock_reference - ONSET + CLOCK_ISOLATION + 3 * CLOCK_T + 1e-6


def test_whole_set_time_jump_with_a_clock_faulty_gyro_resets_and_isolates_no_healthy_one() -> None:
    """
    A run (gyro_2 off by +0.7 s from CLOCK_FROM, no bias), then the same sensors again.

    Again from 10 s earlier (every gyro at once, a looping bag). Outcome: one time jump, no
    timeout, the only isolation is gyro_2 (clock), once; after the jump every set has the
    five healthy gyros.
    """
    sim = _sim(ONSET + 2.0, [], seed=22)
    pipe = _node_pipeline()
    runs = []
    for t0 in (T0, T0 - 10.0):
        res = []
        for k, t in enumerate(sim.t):
            for i in range(6):
                off = 0.7 if i == CLOCK_BAD and t >= CLOCK_FROM - 1e-9 else 0.0
                res += pipe.push(i, t0 + t + off, float(sim.measurements[k, i]))
        runs.append(res)
    runs[1] += pipe.flush()
    assert pipe.time_jumps == 1
    assert [(e.sensor_index, e.reason) for e in _events(runs[0] + runs[1])] == [
        (CLOCK_BAD, 'clock')
    ]
    # the second pass; the first pass's last sets, emitted at the jump, have later stamps
    second = [r for r in runs[1] if r.stamp <= T0 - 10.0 + sim.t[-1] + 1e-6]
    assert len(second) == len(sim.t) and all(np.delete(r.present, CLOCK_BAD).all() for r in second)


def test_over_rate_gyro_decimated_calibration_and_isolation_go_on(clock_reference) -> None:
    """
    Gyro_5 (index 4) delivers four samples per period from the start.

    Its stamps every T / 4, the same rate value. Outcome: three of four rejected "rate",
    calibration ends on time (the epochs stay complete), no gyro is isolated for it and the
    bias on gyro_3 is isolated at its usual stamp.
    """
    sim = _sim(ONSET + 10.0, [Fault(BIAS, 'bias', ONSET, size=10.0)], seed=21)
    pipe = _node_pipeline()
    res = []
    for k, t in enumerate(sim.t):
        for i in range(6):
            for j in range(4 if i == 4 else 1):
                res += pipe.push(i, T0 + t + j * CLOCK_T / 4, float(sim.measurements[k, i]))
    res += pipe.flush()
    assert [(e.sensor_index, e.reason) for e in _events(res)] == [(BIAS, 'sprt')]
    assert _events(res)[0].stamp - T0 == pytest.approx(clock_reference, abs=1e-6)
    monitoring = next(r.stamp for r in res if r.mode.value == 'monitoring') - T0
    assert monitoring == pytest.approx(CAL, abs=3 * CLOCK_T)
    rate = _rejects(pipe, 'rate')[4]
    assert 3 * len(sim.t) - 40 <= rate <= 3 * len(sim.t) and pipe.rejected.sum() == rate
