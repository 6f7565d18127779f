"""FdiConfig: defaults, 1|m expansion, YAML keys, every invalid parameter named."""
import math

import numpy as np
import pytest

from redundant_imu_fdi.config import ConfigError, FdiConfig
from redundant_imu_fdi.core.geometry import DODECAHEDRON_AXES


def test_defaults_are_the_table():
    c = FdiConfig.defaults()
    assert c.m == 6
    assert c.sensor_names == tuple(f'gyro_{i}' for i in range(1, 7))
    assert c.sensor_topics == tuple(f'/gyros/gyro_{i}' for i in range(1, 7))
    assert c.noise_std == (0.0,) * 6  # learned from data during calibration
    assert c.tracking_time > 0 and c.motion_model and c.isolation_scope == 'device'
    p = FdiConfig.paper()  # the paper's explicit set-up
    assert p.noise_std == pytest.approx((4.8481e-6,) * 6, rel=1e-4)
    assert p.tracking_time == 0.0 and not p.motion_model
    assert c.sample_rate == 50.0 and c.method == 'advanced' and c.compensation == 'modified'
    np.testing.assert_allclose(c.geometry().axes, DODECAHEDRON_AXES, atol=1e-3)
    assert c.noise_std_array().shape == (6,)


def test_ros_parameters_round_trip():
    c = FdiConfig.defaults()
    p = c.to_ros_parameters()
    assert len(p['sensor_axes']) == 18 and all(isinstance(v, float) for v in p['sensor_axes'])
    assert isinstance(p['sensor_names'], list) and isinstance(p['max_consecutive_invalid'], int)
    assert FdiConfig.from_mapping(p) == c


def test_one_or_m_values_expand():
    c = FdiConfig.from_mapping(
        {
            'noise_std': 1e-5,
            'sensor_types': ['float64'],
            'sensor_fields': ['x', 'y', 'z', 'x', 'y', 'z'],
        }
    )
    assert c.noise_std == (1e-5,) * 6
    assert c.sensor_types == ('float64',) * 6
    assert c.sensor_fields == ('x', 'y', 'z', 'x', 'y', 'z')


def test_integers_accepted_for_doubles_and_nested_axes():
    c = FdiConfig.from_mapping({'sample_rate': 200, 'sensor_axes': DODECAHEDRON_AXES.tolist()})
    assert c.sample_rate == 200.0 and isinstance(c.sample_rate, float)


def test_other_sensor_count_needs_axes_and_derives_names():
    axes = [1, 0, 0, 0, 1, 0, 0, 0, 1, 0.57735, 0.57735, 0.57735, -0.57735, 0.57735, 0.57735]
    c = FdiConfig.from_mapping({'sensor_axes': axes})
    assert c.m == 5 and c.sensor_names[-1] == 'gyro_5' and c.sensor_topics[-1] == '/gyros/gyro_5'
    with pytest.raises(ConfigError, match='^sensor_axes'):
        FdiConfig.from_mapping({'sensor_names': ['a', 'b', 'c', 'd', 'e']})


@pytest.mark.parametrize(
    'params, name',
    [
        ({'sensor_topics': ['/a'] * 2}, 'sensor_topics'),
        ({'noise_std': [1e-6] * 5}, 'noise_std'),
        ({'sensor_types': ['imu'] * 4}, 'sensor_types'),
        (
            {
                'sensor_names': [f'g{i}' for i in range(6)],
                'sensor_axes': DODECAHEDRON_AXES[:5].ravel().tolist(),
            },
            'sensor_axes',
        ),  # 5 rows for 6 names
        ({'sensor_axes': [1.0, 0, 0] * 6}, 'sensor_axes'),  # rank 1
        ({'sensor_axes': (DODECAHEDRON_AXES * 1.1).ravel().tolist()}, 'sensor_axes'),  # not unit
        ({'sensor_axes': [1.0, 0.0]}, 'sensor_axes'),
        (
            {'sensor_names': ['a', 'b', 'c'], 'sensor_axes': np.eye(3).ravel().tolist()},
            'sensor_names',
        ),
        ({'noise_std': 0.0, 'calibration_time': 0.0}, 'noise_std'),  # nothing to learn it from
        ({'noise_std': -1e-6}, 'noise_std'),
        ({'noise_std': math.nan}, 'noise_std'),
        ({'noise_std': math.inf}, 'noise_std'),
        ({'sample_rate': 0.0}, 'sample_rate'),
        ({'sample_rate': -50.0}, 'sample_rate'),
        ({'sample_rate': 'fast'}, 'sample_rate'),
        ({'sensor_types': 'pose'}, 'sensor_types'),
        ({'sensor_fields': 'w'}, 'sensor_fields'),
        ({'method': 'kalman'}, 'method'),
        ({'compensation': 'full'}, 'compensation'),
        ({'threshold_method': 'magic'}, 'threshold_method'),
        ({'input_qos': 'best'}, 'input_qos'),
        ({'sensor_names': ['g'] * 6}, 'sensor_names'),
        ({'sensor_topics': ['/t'] * 6}, 'sensor_topics'),
        ({'calibration_time': -1.0}, 'calibration_time'),
        ({'sensor_timeout': -0.5}, 'sensor_timeout'),
        ({'sync_wait': -0.1}, 'sync_wait'),
        ({'time_jump_threshold': 0.0}, 'time_jump_threshold'),
        ({'threshold': -5.0}, 'threshold'),
        ({'design_fault_ratio': 2.0}, 'design_fault_ratio'),  # a1/sigma_p = 1.41 <= 1.596
        ({'warn_fraction': 0.0}, 'warn_fraction'),
        ({'warn_fraction': 1.0}, 'warn_fraction'),
        ({'sync_tolerance': 1.5}, 'sync_tolerance'),
        ({'max_consecutive_invalid': 0}, 'max_consecutive_invalid'),
        ({'max_consecutive_invalid': 2.5}, 'max_consecutive_invalid'),
        ({'autostart': 'yes'}, 'autostart'),
        ({'health_decimation': True}, 'health_decimation'),
        ({'unknown_thing': 1}, 'unknown_thing'),
    ],
)
def test_invalid_parameter_is_named(params, name):
    with pytest.raises(ConfigError) as e:
        FdiConfig.from_mapping(params)
    assert e.value.parameter == name
    assert str(e.value).startswith(name)


def test_design_fault_ratio_just_above_the_drift_limit_is_accepted():
    # a1/sigma_p = F/sigma * sqrt(V_kk) = 2.3 * 0.7071 = 1.63 > 1.596 for the dodecahedron
    assert FdiConfig.from_mapping({'design_fault_ratio': 2.3}).design_fault_ratio == 2.3


@pytest.mark.parametrize('key', ['/**', 'redundant_imu_fdi', '/redundant_imu_fdi'])
def test_yaml_keys(tmp_path, key):
    f = tmp_path / 'p.yaml'
    f.write_text(f'{key}:\n  ros__parameters:\n    sample_rate: 100.0\n    noise_std: [1.0e-5]\n')
    c = FdiConfig.from_yaml(f)
    assert c.sample_rate == 100.0 and c.noise_std == (1e-5,) * 6


def test_yaml_node_key_overrides_wildcard(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text(
        '/**:\n  ros__parameters:\n    sample_rate: 100.0\n    method: glt\n'
        'fdi:\n  ros__parameters:\n    sample_rate: 200.0\n'
    )
    c = FdiConfig.from_yaml(f, node_name='fdi')
    assert c.sample_rate == 200.0 and c.method == 'glt'


@pytest.mark.parametrize(
    'text',
    [
        'other_node:\n  ros__parameters:\n    a: 1\n',
        '/**:\n  params: {}\n',
        '[1, 2',
        'just text\n',
    ],
)
def test_bad_yaml_names_the_file(tmp_path, text):
    f = tmp_path / 'bad.yaml'
    f.write_text(text)
    with pytest.raises(ConfigError) as e:
        FdiConfig.from_yaml(f)
    assert str(e.value).startswith(str(f))


def test_missing_file_names_the_file(tmp_path):
    with pytest.raises(ConfigError, match='nope.yaml'):
        FdiConfig.from_yaml(tmp_path / 'nope.yaml')


def test_bad_parameter_in_yaml_is_named(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text('/**:\n  ros__parameters:\n    noise_std: -1.0\n')
    with pytest.raises(ConfigError, match='^noise_std'):
        FdiConfig.from_yaml(f)


def test_project_parameter_file_loads_every_value_it_holds_which_are_the_defaults():
    """config/redundant_imu_fdi.yaml through from_yaml, the path replay and fleet read it by."""
    from pathlib import Path

    import yaml

    path = Path(__file__).resolve().parents[1] / 'config' / 'redundant_imu_fdi.yaml'
    in_file = yaml.safe_load(path.read_text())['/**']['ros__parameters']
    loaded = FdiConfig.from_yaml(path)
    as_params = loaded.to_ros_parameters()
    assert len(in_file) > 40 and set(in_file) <= set(as_params)
    scalars = {k: v for k, v in in_file.items() if not isinstance(v, list)}  # lists: 1|m entries
    assert len(scalars) > 20 and {k: as_params[k] for k in scalars} == scalars
    assert loaded == FdiConfig.from_mapping(in_file) == FdiConfig.defaults()


def test_replace_validates():
    c = FdiConfig.defaults().replace(sample_rate=200.0)
    assert c.sample_rate == 200.0
    with pytest.raises(ConfigError, match='^sample_rate'):
        FdiConfig.defaults().replace(sample_rate=-1.0)
