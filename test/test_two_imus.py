"""Two 3-axis IMUs serving as six gyro channels (issue 2: another component of an Imu)."""
from pathlib import Path

import numpy as np
import pytest

from redundant_imu_fdi.bag.reader import read_gyro_samples
from redundant_imu_fdi.config import ConfigError, FdiConfig
from redundant_imu_fdi.core.pipeline import FdiPipeline

BAGS = Path(__file__).resolve().parents[1] / 'bags'


def _run(bag: Path, cfg: FdiConfig) -> list:
    pipeline = FdiPipeline(cfg)
    out = []
    for i, stamp, value in read_gyro_samples(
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
