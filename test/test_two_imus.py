"""Two 3-axis IMUs serving as six gyro channels (each channel one axis of an Imu message)."""
from pathlib import Path

import numpy as np
import pytest

from redundant_imu_fdi.bag.reader import read_samples
from redundant_imu_fdi.config import ConfigError, FdiConfig
from redundant_imu_fdi.core.pipeline import FdiPipeline

BAGS = Path(__file__).resolve().parents[1] / 'bags'


def _run(bag: Path, cfg: FdiConfig) -> list:
    pipeline = FdiPipeline(cfg)
    out = []
    for i, stamp, value in read_samples(
        bag, cfg.sensor_topics, cfg.sensor_types, cfg.sensor_fields
    ):
        out += pipeline.push(i, stamp, value)
    return out + pipeline.flush()


def test_two_imus_give_the_same_fdi_as_six_topics():
    packed = _run(BAGS / 'two_imus.mcap', FdiConfig.from_yaml(BAGS / 'two_imus.yaml'))
    single = _run(BAGS / 'nominal.mcap', FdiConfig.defaults())
    assert len(packed) == len(single) == 3000
    # the same samples through the same pipeline: identical to the last bit
    assert np.array_equal([r.fused_rate for r in packed], [r.fused_rate for r in single])
    assert np.array_equal([r.llr for r in packed], [r.llr for r in single])


def test_same_topic_and_field_twice_is_refused():
    cfg = FdiConfig.from_yaml(BAGS / 'two_imus.yaml').to_ros_parameters()
    cfg['sensor_fields'] = ['x', 'x', 'z', 'x', 'y', 'z']
    with pytest.raises(ConfigError, match='^sensor_topics: the same topic and field'):
        FdiConfig.from_mapping(cfg)


def _co_aligned(n_imus: int, **params) -> FdiConfig:
    """n_imus co-aligned 3-axis IMUs as 3 n_imus channels (one device each)."""
    return FdiConfig.from_mapping({
        'sensor_names': [f'imu{i}_{a}' for i in range(n_imus) for a in 'xyz'],
        'sensor_topics': [f'/imu{i}/data' for i in range(n_imus) for _ in 'xyz'],
        'sensor_types': ['imu'], 'sensor_fields': ['x', 'y', 'z'] * n_imus,
        'sensor_axes': [float(v) for v in np.tile(np.eye(3), (n_imus, 1)).ravel()],
        **params,
    })


@pytest.mark.parametrize('lost', range(6))
def test_two_co_aligned_imus_less_one_channel_can_only_give_the_rate(lost):
    """
    The channel's partner on the other IMU is then measured by no other sensor.

    Its parity column is 0 (a fault on it is invisible): the set has no FDI capability,
    where it read as isolating (a 0 / 0 parity direction) and its threshold design failed.
    """
    from redundant_imu_fdi.core.geometry import Capability, NO_REDUNDANCY

    g = _co_aligned(2).geometry()
    keep = [i for i in range(6) if i != lost]
    five = g.subset(keep)
    partner = (lost + 3) % 6
    assert five.unmonitored == (keep.index(partner),)
    assert float(np.diag(five.projector)[keep.index(partner)]) < NO_REDUNDANCY
    assert five.capability is Capability.NONE and not five.can_detect
    assert g.capability is Capability.DETECTION_ONLY and g.unmonitored == ()
    assert _co_aligned(3).geometry().subset(list(range(1, 9))).unmonitored == ()


@pytest.mark.parametrize('method, compensation', [('modified', 'none'), ('advanced', 'modified')])
def test_a_stopped_channel_of_two_co_aligned_imus_leaves_the_rate_without_fdi(
        method, compensation):
    """
    The channel is isolated, the Monitor goes on with the fused rate only (no exception).

    The case a randomized comparison of the two Monitors found: the isolation reconfigured to
    a set whose threshold could not be designed (a1/sigma_p = nan) and update() raised.
    """
    from redundant_imu_fdi.core.monitor import Mode, Monitor
    from redundant_imu_fdi.sim import ConstantRate, simulate

    cfg = _co_aligned(2, calibration_time=4.0, noise_std=[0.0], method=method,
                      compensation=compensation)
    rate = 50.0
    sim = simulate(cfg.geometry(), 12.0, rate, ConstantRate((0.1, -0.05, 0.02)), noise_std=1e-3,
                   seed=190)
    y = sim.measurements.copy()
    y[int(10.0 * rate):, 4] = np.nan  # imu1_y stops
    mon = Monitor(cfg.geometry(), cfg.monitor_config())
    events = []
    for k in range(len(sim.t)):
        r = mon.update(float(sim.t[k]), y[k])
        events += r.events
    assert [(e.sensor_name, e.capability.value) for e in events] == [('imu1_y', 'none')]
    assert mon.mode is Mode.NO_FDI and not mon.active[4]
    assert np.all(np.isfinite(r.fused_rate))
    assert np.allclose(r.fused_rate, (0.1, -0.05, 0.02), atol=5e-3)  # 5 sigma of one sample
