"""
One parameter spec: everything else is derived from params_spec.

FdiConfig's fields and defaults, the committed parameter file and the README /
architecture tables come from the spec; a new entry (a per-sensor list, a double[3n]
array of another group of sensors) is all a new parameter takes.
"""
from __future__ import annotations

from dataclasses import fields
import math
from pathlib import Path
import subprocess
import sys

import pytest
from redundant_imu_fdi import param_yaml, params_docs
from redundant_imu_fdi.config import ConfigError, FdiConfig
from redundant_imu_fdi.core.kalman import KalmanConfig
from redundant_imu_fdi.core.methods import DetectorParams
from redundant_imu_fdi.core.monitor import MonitorConfig
from redundant_imu_fdi.params_spec import Param, PARAMS, SPEC
import yaml

ROOT = Path(__file__).resolve().parents[1]


def test_fdiconfig_fields_are_the_spec_in_order():
    assert [f.name for f in fields(FdiConfig)] == [p.name for p in PARAMS]
    cfg = FdiConfig()
    for p in PARAMS:
        assert getattr(cfg, p.name) == p.field_default(), p.name
        assert FdiConfig.from_mapping({p.name: p.default}) == cfg, p.name
    assert FdiConfig.defaults().to_ros_parameters()['sensor_types'] == ['imu'] * 6


def test_defaults_shared_with_core_models_are_the_cores():
    """The detector, Monitor and filter defaults the node shares are taken, not copied."""
    det = FdiConfig.defaults().detector_params()
    assert det == DetectorParams(sample_rate=det.sample_rate)
    mon = MonitorConfig(names=('a',) * 4, noise_std=[1.0] * 4, sample_rate=50.0)
    for name in ('sensor_timeout', 'max_consecutive_invalid', 'isolation_scope',
                 'cascade_window', 'compensation'):
        assert getattr(FdiConfig.defaults(), name) == getattr(mon, name), name
    assert FdiConfig.defaults().kf_bias_walk == KalmanConfig().bias_walk


@pytest.mark.parametrize('path', sorted(params_docs.generated()), ids=lambda p: p.name)
def test_generated_files_are_current(path):
    """config/redundant_imu_fdi.yaml and the tables: `make params` regenerates them."""
    assert path.read_text(encoding='utf-8') == params_docs.generated()[path], \
        f'{path} is stale: run make params'


def test_parameter_file_is_the_defaults_as_rcl_and_yaml11_read_it():
    text = (ROOT / params_docs.YAML_PATH).read_text()
    rcl = param_yaml.load(text)['/**']['ros__parameters']
    assert rcl == yaml.safe_load(text)['/**']['ros__parameters']
    # every parameter but the empty-list ones (rcl cannot type []), each at its default
    assert set(rcl) == {p.name for p in PARAMS if not (p.is_array and not p.default)}
    assert all(rcl[n] == SPEC[n].default for n in rcl)
    assert FdiConfig.from_yaml(ROOT / params_docs.YAML_PATH) == FdiConfig.defaults()


@pytest.mark.parametrize('v', [0.0, 5e-4, 4.8481e-6, 1e12, 9.4608e7, 2.592e6, 0.1, 50.0,
                               -0.3035, math.radians(7.0), 1e-300, 123456789.125])
def test_doubles_written_read_back_exactly_by_rcl_and_yaml11(v):
    text = params_docs.yaml_double(v)
    assert param_yaml.rcl_scalar(text) == v and isinstance(param_yaml.rcl_scalar(text), float)
    assert yaml.safe_load(text) == v, text


@pytest.mark.parametrize('s', ['base_link', 'y', 'off', '', '1e-6', '~', 'a b', "it's", '0x10',
                               '~/.ros/x.yaml', 'null'])
def test_strings_written_read_back_as_strings(s):
    text = params_docs.yaml_string(s)
    assert param_yaml.load(f'k: {text}')['k'] == s
    assert yaml.safe_load(f'k: {text}')['k'] == s


def test_table_has_a_row_per_parameter_with_type_default_and_change():
    rows = {r.split(' | ')[0].strip('| `'): r for r in params_docs.table().splitlines()[2:]}
    assert list(rows) == [p.name for p in PARAMS]
    assert '| live |' in rows['warn_fraction'] and '(0, 1)' in rows['warn_fraction']
    assert '| read-only |' in rows['autostart']
    assert r'double[] (1\|m)' in rows['noise_std'] and '| rad/s |' in rows['noise_std']
    assert 'advanced, modified, glt, px4, nikiforov' in rows['method']


@pytest.mark.parametrize('name, value, reason', [
    ('sample_rate', 'fast', "expected a double, got 'fast'"),
    ('sample_rate', True, 'expected a double, got True'),
    ('sample_rate', 0.5, 'must be in [1, 10000] Hz, got 0.5: the rates of vehicle gyros'),
    ('warn_fraction', 1.0, 'must be in (0, 1), got 1'),
    ('noise_std', [1e-3, -1e-3], 'entry 1: must be >= 0 rad/s, got -0.001'),
    ('noise_std', [math.nan], 'must be finite, got nan'),
    ('health_decimation', 2.5, 'expected an integer, got 2.5'),
    ('sensor_fields', ['x', 'w'], "entry 1: unknown value 'w'; expected one of x, y, z"),
    ('method', 'kalman', "unknown value 'kalman'; expected one of advanced"),
    ('sensor_names', 'gyro_1', "expected a list (string[]), got 'gyro_1'"),
])
def test_the_spec_refuses_naming_the_parameter(name, value, reason):
    with pytest.raises(ConfigError) as e:
        SPEC[name].accept(value)
    assert e.value.parameter == name and str(e.value).startswith(f'{name}: {reason}')


def test_the_spec_normalises_what_a_file_may_say():
    assert SPEC['sample_rate'].accept(100) == 100.0
    assert isinstance(SPEC['sample_rate'].accept(100), float)
    assert SPEC['noise_std'].accept(1e-5) == [1e-5]  # 1|m: one value for all
    assert SPEC['sensor_axes'].accept([[1, 0, 0], [0, 1, 0]]) == [1.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    assert SPEC['health_decimation'].accept(3.0) == 3


def test_an_entry_is_checked_when_written():
    with pytest.raises(ValueError, match='bad size'):
        Param('x', 'double', 1.0, 'x', size='1|m')
    with pytest.raises(ConfigError, match='must be in'):
        Param('x', 'double', 5.0, 'x', range='[0, 1]')
    with pytest.raises(ValueError, match='unknown type'):
        Param('x', 'float', 1.0, 'x')


#: What the accelerometer issue adds, as entries only (a second group of sensors, count n).
NEW_ENTRIES = """
import redundant_imu_fdi.params_spec as s
s.PARAMS += (
    s.Param('mag_names', 'string[]', [], 'one name per magnetometer', group='magnetometers',
            counts='k'),
    s.Param('mag_noise_std', 'double[]', [0.0], 'white noise std per sample', unit='T',
            group='magnetometers', size='1|k', range='[0, inf)'),
    s.Param('mag_positions', 'double[]', [], 'where each magnetometer sits', unit='m',
            group='magnetometers', size='3k'),
)
s.SPEC.clear(); s.SPEC.update({p.name: p for p in s.PARAMS})
s.COUNTERS.clear(); s.COUNTERS.update({p.counts: p.name for p in s.PARAMS if p.counts})
from redundant_imu_fdi import params_docs
from redundant_imu_fdi.config import ConfigError, FdiConfig
from redundant_imu_fdi.ros.parameters import descriptor
c = FdiConfig()
assert c.mag_names == () and c.mag_noise_std == () and c.mag_positions == ()
c = FdiConfig.from_mapping({'mag_names': ['a', 'b'], 'mag_noise_std': 0.01,
                            'mag_positions': [[0, 0, 0.1], [0, 0, -0.1]]})
assert c.mag_noise_std == (0.01, 0.01), c.mag_noise_std
assert c.mag_positions == ((0.0, 0.0, 0.1), (0.0, 0.0, -0.1))
assert FdiConfig.from_mapping(c.to_ros_parameters()) == c
for bad, name in (({'mag_names': ['a'], 'mag_positions': [0.0] * 6}, 'mag_positions'),
                  ({'mag_names': ['a', 'b'], 'mag_noise_std': [1.0] * 3}, 'mag_noise_std'),
                  ({'mag_names': ['a'], 'mag_noise_std': -1.0}, 'mag_noise_std'),
                  ({'mag_names': ['a']}, 'mag_positions')):  # no default for k = 1
    try:
        FdiConfig.from_mapping(bad)
        raise SystemExit(f'accepted {bad}')
    except ConfigError as e:
        assert e.parameter == name, (bad, e)
assert descriptor(s.SPEC['mag_noise_std']).type == 8  # PARAMETER_DOUBLE_ARRAY
text = params_docs.parameter_file()
assert '# --- magnetometers' in text and 'mag_noise_std: [0.0]' in text
assert '# mag_names: [...]' in text
assert '| `mag_positions` | double[3k] |' in params_docs.table()
print('ok')
"""


def test_a_new_parameter_is_one_entry():
    """
    Add entries of another group of sensors.

    They reach everything (a made-up group, magnetometers, with its own count letter: the
    accelerometers are in the spec now).

    FdiConfig (fields, 1|n expansion, 3n rows, sizes checked), the ROS descriptor, the
    parameter file and the table; in a process of its own (the spec is module state).
    """
    out = subprocess.run([sys.executable, '-c', NEW_ENTRIES], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == 'ok', out.stderr[-3000:]
