"""
The node's parameters, one :class:`Param` entry each: the table everything else derives.

In the spirit of generate_parameter_library, each entry gives the ROS type, the default,
the unit, a description, a range or choices, and when a change takes effect. Derived
from the entries (nothing else lists parameters):

- ``FdiConfig``'s fields, defaults and per-parameter checks (config.py); the checks
  that involve several parameters stay code there, each naming its parameter;
- the typed ROS declarations, descriptors with ranges (ros/parameters.py);
- config/redundant_imu_fdi.yaml and the parameter tables of README.md and
  docs/architecture.md (params_docs.py; ``make params`` rewrites them, a test checks
  they are current).

Types are ROS parameter types: bool, int, double, string, double[] and string[]. An
integer is accepted for a double (and in a double[]), as rcl's YAML and ``ros2 param
set`` give integers for ``50``; a bool is never a number.

Array sizes (``size``): ``'m'`` one value per sensor, ``'1|m'`` one value for every
sensor or one per sensor, ``'3m'`` three per sensor, row by row (ROS has no nested
arrays), ``''`` any length. The letter names a count: the parameter with ``counts='m'``
(sensor_names) sets m. Another group of sensors takes another letter: an entry with
``counts='n'`` and entries sized ``'n'``, ``'1|n'`` or ``'3n'``.

``change``: ``live`` parameters apply at once, in any state; ``structural`` ones are
refused while active and staged while unconfigured or inactive, applied at the next
configure; ``read_only`` ones are fixed for the life of the process (the ROS
descriptor's read_only).

Ranges are written as intervals, ``'[0.05, 60]'``, ``'(0, 1)'``, ``'[0, inf)'``; every
double must be finite. ROS ranges are closed: an open end is declared closed and
refused by :meth:`Param.check`. A range that depends on other parameters (sync_wait <=
sensor_timeout) is code in FdiConfig; ``note`` says why a range is what it is.

Where a core model has the same default (the detector's design, the Monitor's
timeouts, the filter's bias walk), the entry takes the core's: nothing is copied.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
import inspect
import math
import re
from typing import Any

import numpy as np

from .core.assembly import SampleSetAssembler
from .core.geometry import DODECAHEDRON_AXES
from .core.kalman import KalmanConfig
from .core.methods import DetectorParams, METHODS
from .core.monitor import COMPENSATIONS, MonitorConfig, SCOPES
from .core.threshold import THRESHOLD_METHODS

LIVE = 'live'
STRUCTURAL = 'structural'
READ_ONLY = 'read_only'
TYPES = ('bool', 'int', 'double', 'string', 'double[]', 'string[]')
_PY = {'bool': bool, 'int': int, 'double': float, 'string': str}
_ANNOTATION = {'bool': 'bool', 'int': 'int', 'double': 'float', 'string': 'str'}
_SIZE = re.compile(r'(?:|([a-z])|1\|([a-z])|3([a-z]))\Z')
_RANGE = re.compile(r'([\[(])\s*([^,]+),\s*([^\])]+)([\])])\Z')
SENSOR_TYPES = ('imu', 'vector3_stamped', 'float64')
SENSOR_FIELDS = ('x', 'y', 'z')
#: accelerometer message types: the ones with a specific force
ACCEL_TYPES = ('imu', 'vector3_stamped')
#: m: an accelerometer further than this from the body origin is a unit mistake (mm?)
MAX_LEVER_ARM = 100.0
INPUT_QOS = ('sensor_data', 'reliable')
#: design_fault_ratio's upper bound (also threshold --a1-ratio's): a larger design fault
#: only detects faults far beyond any gyro error the test is for.
MAX_DESIGN_FAULT_RATIO = 100.0


class ConfigError(ValueError):
    """A bad parameter; the message starts with the parameter's name."""

    def __init__(self, parameter: str, reason: str):
        super().__init__(f'{parameter}: {reason}')
        self.parameter = parameter
        self.reason = reason


def _defaults(cls) -> dict[str, Any]:
    return {f.name: f.default for f in fields(cls)}


_DETECTOR = _defaults(DetectorParams)
_MONITOR = _defaults(MonitorConfig)
_KALMAN = _defaults(KalmanConfig)
#: the assembler's keyword defaults (sync_tolerance, sync_wait, ...): the core's, not copies
_ASSEMBLER = {name: p.default for name, p in
              inspect.signature(SampleSetAssembler.__init__).parameters.items()
              if p.default is not inspect.Parameter.empty}


@dataclass(frozen=True)
class Param:
    """One parameter: what ROS declares, FdiConfig stores and the docs show."""

    name: str
    type: str  # noqa: A003 - generate_parameter_library's word
    default: Any  # as declared in ROS: a list for an array ('1|m': one value)
    description: str  # one line, what it is: the ROS description, the tables
    unit: str = ''  # SI unit of the value (of each element)
    group: str = ''  # section of the parameter file
    change: str = STRUCTURAL
    size: str = ''  # arrays: '', 'm', '1|m', '3m' (see the module docstring)
    counts: str = ''  # the count this parameter's length sets ('m')
    range: str = ''  # noqa: A003 - '[lo, hi]', '(lo, hi)', mixed; of each element
    choices: tuple[str, ...] = ()  # of each element
    note: str = ''  # why the range: in the refusal and the docs
    details: str = ''  # more for the parameter file's comment
    shown: str = ''  # the default as the tables show it, where a list is too long
    example: str = ''  # a value for the file's comment, where the default cannot be written

    def __post_init__(self) -> None:
        if self.type not in TYPES:
            raise ValueError(f'{self.name}: unknown type {self.type!r}')
        if self.change not in (LIVE, STRUCTURAL, READ_ONLY):
            raise ValueError(f'{self.name}: unknown change {self.change!r}')
        if not _SIZE.match(self.size) or (self.size and not self.is_array):
            raise ValueError(f'{self.name}: bad size {self.size!r} for a {self.type}')
        if self.range and not _RANGE.match(self.range):
            raise ValueError(f'{self.name}: bad range {self.range!r}')
        self.check(self.default)

    # ------------------------------------------------------------- shape
    @property
    def is_array(self) -> bool:
        return self.type.endswith('[]')

    @property
    def element(self) -> str:
        """Return the type of the value, or of each element of an array."""
        return self.type[:-2] if self.is_array else self.type

    @property
    def per(self) -> str:
        """Return the count letter the size refers to ('' for a scalar or a free list)."""
        m = _SIZE.match(self.size)
        return next((g for g in m.groups() if g), '') if m else ''

    @property
    def width(self) -> int:
        """Values per counted item: 3 for '3m', else 1."""
        return 3 if self.size.startswith('3') else 1

    @property
    def broadcast(self) -> bool:
        """'1|m': one value stands for every item."""
        return self.size.startswith('1|')

    @property
    def bounds(self) -> tuple[float, float, bool, bool]:
        """(lo, hi, lo included, hi included); (-inf, inf, True, True) without a range."""
        if not self.range:
            return -math.inf, math.inf, True, True
        left, lo, hi, right = _RANGE.match(self.range).groups()
        return float(lo), float(hi), left == '[', right == ']'

    @property
    def annotation(self) -> str:
        """Return the type of FdiConfig's field (arrays as tuples, '3m' as rows)."""
        el = _ANNOTATION[self.element]
        if not self.is_array:
            return el
        if self.width == 3:
            return f'tuple[tuple[{el}, {el}, {el}], ...]'
        return f'tuple[{el}, ...]'

    # ------------------------------------------------------------ values
    def parse(self, value: Any) -> Any:
        """
        Return a ROS-style value (scalar, or a list) of this parameter's type.

        Integers become doubles; for '1|m' one scalar becomes a one-value list; for '3m'
        rows (a Python caller's m x 3 list) are flattened. Raises ConfigError.
        """
        if not self.is_array:
            return self._element(value, '')
        if self.broadcast and not _is_list(value):
            value = [value]
        if not _is_list(value):
            raise ConfigError(self.name, f'expected a list ({self.type}), got {value!r}')
        value = list(value)
        if self.width == 3 and value and all(_is_list(r) for r in value):
            if any(len(r) != 3 for r in value):
                raise ConfigError(self.name, 'each row must have 3 components')
            value = [x for r in value for x in r]
        many = len(value) > 1
        return [self._element(x, f'entry {i}: ' if many else '') for i, x in enumerate(value)]

    def _element(self, v: Any, where: str) -> Any:
        kind = self.element
        if kind == 'bool':
            if isinstance(v, bool):
                return v
            raise ConfigError(self.name, f'{where}expected a bool, got {v!r}')
        if kind == 'string':
            if isinstance(v, str):
                return v
            hint = (' (a bare y, n, yes, no, on or off is a bool to ROS: quote it)'
                    if isinstance(v, bool) else '')
            raise ConfigError(self.name, f'{where}expected a string, got {v!r}{hint}')
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            article = 'an integer' if kind == 'int' else 'a double'
            raise ConfigError(self.name, f'{where}expected {article}, got {v!r}')
        f = float(v)
        if kind == 'int':
            if not f.is_integer():
                raise ConfigError(self.name, f'{where}expected an integer, got {v!r}')
            return int(f)
        return f

    def check(self, value: Any) -> None:
        """Refuse (ConfigError) a parsed value outside the type, range or choices."""
        values = value if self.is_array else [value]
        if self.is_array and not _is_list(value):
            raise ConfigError(self.name, f'expected a list ({self.type}), got {value!r}')
        for i, v in enumerate(values):
            where = f'entry {i}: ' if self.is_array and len(values) > 1 else ''
            v = self._element(v, where)
            if self.choices and v not in self.choices:
                raise ConfigError(self.name, f'{where}unknown value {v!r}; expected one of '
                                             f'{", ".join(self.choices)}')
            if self.element == 'double' and not math.isfinite(v):
                raise ConfigError(self.name, f'{where}must be finite, got {v}')
            if self.element in ('int', 'double') and not self.within(v):
                raise ConfigError(self.name, f'{where}{self.range_text(v)}')

    def within(self, v: float) -> bool:
        lo, hi, lo_in, hi_in = self.bounds
        return (lo < v or (lo_in and v == lo)) and (v < hi or (hi_in and v == hi))

    def range_text(self, got: float | None = None) -> str:
        """'must be in [0.05, 60] s, got 1e-06: why', '>= 0' for a one-sided range."""
        lo, hi, lo_in, hi_in = self.bounds
        unit = f' {self.unit}' if self.unit and self.unit != '1' else ''
        if math.isinf(hi):
            text = f'must be {">=" if lo_in else ">"} {lo:.6g}{unit}'
        elif math.isinf(lo):
            text = f'must be {"<=" if hi_in else "<"} {hi:.6g}{unit}'
        else:
            text = (f'must be in {"[" if lo_in else "("}{lo:.6g}, {hi:.6g}'
                    f'{"]" if hi_in else ")"}{unit}')
        if got is not None:
            text += f', got {got:.4g}'
        return f'{text}: {self.note}' if self.note and got is not None else text

    def accept(self, value: Any) -> Any:
        """Parse, then check: return the value as ROS holds it, or raise ConfigError."""
        value = self.parse(value)
        self.check(value)
        return value

    # ---------------------------------------------------- FdiConfig's form
    def to_field(self, value: Any, count: int | None) -> Any:
        """
        Return FdiConfig's field for a parsed value.

        Arrays become tuples, '1|m' expanded to ``count``, '3m' as rows; the lengths
        are checked by FdiConfig (which knows every count).
        """
        if not self.is_array:
            return value
        if self.broadcast:
            if len(value) == 1 and count is not None:
                value = value * count
            elif count is not None and len(value) != count:
                raise ConfigError(self.name, f'{len(value)} entries: expected 1 or {count} '
                                             f'(one per {self.per_what})')
        if self.width == 3:
            if len(value) % 3:
                raise ConfigError(self.name, f'{len(value)} values: expected 3 per '
                                             f'{self.per_what} ({self.type[:-2]}[3{self.per}])')
            return tuple(tuple(value[i:i + 3]) for i in range(0, len(value), 3))
        return tuple(value)

    def to_ros(self, field_value: Any) -> Any:
        """Return the ROS value of FdiConfig's field (lists, '3m' flat)."""
        if not self.is_array:
            return field_value
        if self.width == 3:
            return [float(x) for row in field_value for x in row]
        return list(field_value)

    @property
    def per_what(self) -> str:
        """Name one counted item: 'sensor' for m (sensor_names), else '<counter> entry'."""
        counter = COUNTERS.get(self.per, '')
        return 'sensor' if counter == 'sensor_names' else f'{counter} entry'

    def items(self, count: int) -> str:
        """Return '6 sensors', '3 accel_names entries'."""
        what = self.per_what
        return f'{count} {what[:-1]}ies' if what.endswith('entry') else f'{count} {what}s'

    def default_count(self) -> int | None:
        counter = COUNTERS.get(self.per)
        return len(SPEC[counter].default) if counter else None

    def field_default(self) -> Any:
        return self.to_field(list(self.default) if self.is_array else self.default,
                             self.default_count())


def _is_list(v: Any) -> bool:
    return isinstance(v, (list, tuple)) or (isinstance(v, np.ndarray) and v.ndim >= 1)


PARAMS: tuple[Param, ...] = (
    # ---------------------------------------------------------------- the gyros
    Param('sensor_names', 'string[]', [f'gyro_{i}' for i in range(1, 7)],
          'one name per gyro; the order is the sensor index of every output array',
          group='the gyros', counts='m', shown='gyro_1 .. gyro_6',
          details='Their number is m (at least 4); without it, m = len(sensor_axes) / 3, '
                  'and the names are gyro_1 .. gyro_m.'),
    Param('sensor_topics', 'string[]', [f'/gyros/gyro_{i}' for i in range(1, 7)],
          'input topic per gyro; channels of one IMU share its topic', group='the gyros',
          size='m', shown='/gyros/<name>',
          details='Without it, /gyros/<name> for each name. Channels that share a topic are '
                  'one device (IMU).'),
    Param('sensor_types', 'string[]', ['imu'],
          'message type per topic: imu (sensor_msgs/Imu, angular_velocity.<field>), '
          'vector3_stamped (geometry_msgs/Vector3Stamped, vector.<field>) or float64 '
          '(std_msgs/Float64, stamped on arrival: the weakest, transport jitter enters)',
          group='the gyros', size='1|m', choices=SENSOR_TYPES),
    Param('sensor_fields', 'string[]', ['x'],
          "component carrying the gyro's rate (two 3-axis IMUs = six channels)",
          group='the gyros', size='1|m', choices=SENSOR_FIELDS,
          details="Quote y in a list: a bare y is a bool to ROS ('x', 'y', 'z')."),
    Param('sensor_axes', 'double[]', [float(v) for v in DODECAHEDRON_AXES.ravel()],
          'body-frame unit sensitive axis of each gyro, row by row', group='the gyros',
          size='3m', shown='dodecahedron (Fig. 3)',
          details='The default is the dodecahedron of Kim, Yang, Shim (ICCAS 2003), Fig. 3, '
                  'for 6 gyros; other m need their axes. Rank 3, at least 4 rows.'),
    Param('noise_std', 'double[]', [0.0],
          'white noise std per sample; 0 = estimated from data during calibration',
          unit='rad/s', group='the gyros', size='1|m', range='[0, inf)',
          details='A configured value is checked against the data (off by > 2x: a WARN) and '
                  "the test never runs below what the data show. The paper's tactical "
                  'gyros: 4.8481e-6 rad/s = 1 deg/h.'),
    Param('quantization', 'double[]', [0.0],
          'quantization step (per LSB), floor of the noise estimate; 0 = unknown',
          unit='rad/s', group='the gyros', size='1|m', range='[0, inf)'),
    Param('misalignment_std', 'double', 5.0e-4,
          'misalignment std of the error budget in the covariance of ~/fused_imu',
          unit='rad', group='the gyros', range='[0, inf)',
          details="The sensor error budget (the paper's Table 1): the part of these errors in "
                  'the rate space is not observable from parity and stays in the fused rate. '
                  '0 for all three = noise-only covariance.'),
    Param('scale_factor_std', 'double', 5.0e-6,
          'scale-factor std of the error budget (5e-6 = 5 ppm)', unit='1', group='the gyros',
          range='[0, inf)'),
    Param('bias_std', 'double', 4.8481e-6,
          'bias std of the error budget (4.8481e-6 rad/s = 1 deg/h)', unit='rad/s',
          group='the gyros', range='[0, inf)'),
    Param('sample_rate', 'double', 50.0, 'nominal sample rate of every gyro', unit='Hz',
          group='the gyros', range='[1, 10000]', note='the rates of vehicle gyros'),
    Param('input_qos', 'string', 'sensor_data',
          'input QoS: sensor_data (best effort, keep last 100, volatile; also receives from '
          'reliable publishers) or reliable (keep last 1000; for bag replay faster than '
          'real time)', group='the gyros', choices=INPUT_QOS),
    Param('fast_io', 'bool', True,
          'raw-CDR inputs on an input thread of their own and template serializers '
          '(ros/fast_io.py); false = plain rclpy subscriptions and messages, same outputs',
          group='the gyros', change=READ_ONLY),
    Param('compiled', 'bool', True,
          "the gyro and accelerometer Monitors' common epoch compiled (numba, "
          'redundant_imu_fdi/fast) where it covers the method; false = the pure-Python core '
          '(the reference), same results to 1e-12', group='the gyros', change=READ_ONLY),
    Param('device_names', 'string[]', [],
          'one name per device (topic), in order of first appearance; [] = the topics',
          group='the gyros', shown='[] (the topics)', example='[imu_a, imu_b]',
          details='A parameter file cannot hold the empty default (an empty list has no type '
                  'in rcl), so it is commented out.'),
    Param('isolation_scope', 'string', _MONITOR['isolation_scope'],
          'what an isolation takes out: the whole device (IMU) or the channel',
          group='the gyros', choices=SCOPES),
    # ------------------------------------------------------- the accelerometers
    Param('accel_names', 'string[]', [],
          'one name per accelerometer ([] = gyros only); the order is the accelerometer index '
          'of the accel_* outputs', group='the accelerometers', counts='n',
          shown='[] (gyros only)',
          example='[imu1_ax, imu1_ay, imu1_az, imu2_ax, imu2_ay, imu2_az, ...]',
          details='Their number is n (none, or at least 4); names are unique over gyros and '
                  "accelerometers. An accelerometer on a gyro's Imu topic is read from the same "
                  "message (linear_acceleration.<field>) and is that gyro's device: the device "
                  'logic (isolation scope, clock) applies to both. A parameter file cannot hold '
                  'an empty list: the names, topics, axes and positions are commented out.'),
    Param('accel_topics', 'string[]', [],
          "input topic per accelerometer (a gyro's Imu topic: the same subscription)",
          group='the accelerometers', size='n', shown='/accels/<name>',
          example='[/imu_1/data, /imu_1/data, /imu_1/data, ...]',
          details='Without it, /accels/<name> for each name.'),
    Param('accel_types', 'string[]', ['imu'],
          'message type per accelerometer topic: imu (sensor_msgs/Imu, '
          'linear_acceleration.<field>) or vector3_stamped (geometry_msgs/Vector3Stamped, '
          "vector.<field>; not a gyro's topic: its one vector is the rate)",
          group='the accelerometers', size='1|n', choices=ACCEL_TYPES),
    Param('accel_fields', 'string[]', ['x'],
          "component carrying the accelerometer's specific force", group='the accelerometers',
          size='1|n', choices=SENSOR_FIELDS,
          details="Quote y in a list: a bare y is a bool to ROS ('x', 'y', 'z')."),
    Param('accel_axes', 'double[]', [],
          'body-frame unit sensitive axis of each accelerometer, row by row; required with '
          'accelerometers', group='the accelerometers', size='3n', shown='required',
          example='[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, ...]',
          details='Rank 3, unit rows (within 1e-3).'),
    Param('accel_positions', 'double[]', [],
          'where each accelerometer sits (body frame), row by row; required with accelerometers',
          unit='m', group='the accelerometers', size='3n', shown='required',
          range=f'[{-MAX_LEVER_ARM:g}, {MAX_LEVER_ARM:g}]',
          note='further than that from the body origin is a unit mistake',
          example='[0.0065, 0.0065, 0.0, 0.0065, 0.0065, 0.0, ...]',
          details='The lever arms: f_k = f_0 + w_dot x r_k + w x (w x r_k) is compensated '
                  'with the fused gyro rate.'),
    Param('accel_noise_std', 'double[]', [0.0],
          'accelerometer white noise std per sample; 0 = estimated from data during '
          'calibration', unit='m/s^2', group='the accelerometers', size='1|n', range='[0, inf)'),
    Param('accel_quantization', 'double[]', [0.0],
          'accelerometer quantization step (per LSB), floor of the noise estimate; 0 = unknown',
          unit='m/s^2', group='the accelerometers', size='1|n', range='[0, inf)'),
    Param('accel_saturation_limit', 'double', 0.0,
          '|specific force| >= this is rejected as saturated; 0 = off', unit='m/s^2',
          group='the accelerometers', range='[0, inf)'),
    Param('accel_bias_std', 'double', 0.0098,
          "accelerometers' bias std of the fused specific force's error budget (1 mg)",
          unit='m/s^2', group='the accelerometers', range='[0, inf)'),
    Param('accel_kf_x_std', 'double', 0.005,
          "accelerometers' two-stage KF: prior std of the misalignment / scale-factor entries",
          unit='1', group='the accelerometers', range='(0, inf)',
          note='a wide prior lets slow bias drift at rest, against the tilt jitter of a '
               '"still" pose, teach X values that explode in the next turn '
               '(docs/architecture.md)'),
    Param('accel_kf_bias_std', 'double', 1.5,
          "accelerometers' two-stage KF: prior bias std (consumer MEMS zero-g offsets are up "
          'to 80-150 mg); its random walk is 0', unit='m/s^2', group='the accelerometers',
          range='(0, inf)'),
    Param('accel_block_time', 'double', 0.0,
          "accelerometers, methods advanced / modified: block_time's low-frequency test on "
          "the accelerometers' Monitor (block means of the parity, their spread measured in "
          "calibration, the false-alarm budget in halves), set apart from the gyros' because "
          'their vibration differs; 0 = off', unit='s', group='the accelerometers',
          range='[0, 60]',
          details='With accelerometers, 0 or at least two periods. In flight the '
                  "accelerometers' per-sample spread is vibration of 1.5-4 m/s^2 whose 0.5 s "
                  'means have a std of at most 0.1-0.32 m/s^2: a bias of a few m/s^2 is below '
                  "the per-sample test's reach and many block stds. 0.5 s: no healthy IMU "
                  'isolated on the 27 quadrotor flights nor on the MIMU4444 array, and 5 m/s^2 '
                  'on one axis within 2.02 s on 25 of the flights (docs/results.md "The '
                  'accelerometers in flight"). Its block noise is measured in calibration; after '
                  "the gyros' calibration at rest the test runs on it while the body's rotation "
                  "stays as calibration's (a calm hover), and from the first turn beyond it "
                  'holds no evidence and measures its block noise again over as many blocks (an '
                  "unconfigured lever arm's term is then in it). Off by default (a fault in that "
                  'window waits for its end). A calibration shorter than 4 blocks or a stored '
                  'calibration leaves it off.'),
    Param('accel_px4_rate_threshold', 'double', 1.0,
          'method px4, accelerometers: inconsistency threshold (EKF2_SEL_IMU_ACC)',
          unit='m/s^2', group='the accelerometers', range='(0, inf)'),
    Param('accel_px4_angle_threshold', 'double', 0.5,
          'method px4, accelerometers: accumulated inconsistency threshold (EKF2_SEL_IMU_VEL)',
          unit='m/s', group='the accelerometers', range='(0, inf)'),
    # ----------------------------------------------------------------- outputs
    Param('body_frame_id', 'string', 'base_link', 'the frame_id of ~/fused_imu and ~/health',
          group='outputs', change=LIVE),
    Param('health_decimation', 'int', 1, 'publish ~/health every N epochs', group='outputs',
          change=LIVE, range='[1, inf)',
          details='At least one ~/health per minute: N <= 60 x sample_rate.'),
    Param('diagnostics_period', 'double', 1.0,
          'period of /diagnostics; also published at once on an isolation or a mode change',
          unit='s', group='outputs', change=LIVE, range='[0.05, 60]',
          note='/diagnostics is read at about 1 Hz; faster floods the topic, slower hides '
               'changes'),
    Param('stale_timeout', 'double', 1.0,
          "node-clock time without a message before a gyro's diagnostics go STALE", unit='s',
          group='outputs', change=LIVE, range='[0.1, 60]',
          note='node-clock silence before a gyro shows STALE'),
    Param('warn_fraction', 'double', 0.5,
          "diagnostics WARN when a gyro's statistic exceeds this fraction of the threshold",
          group='outputs', change=LIVE, range='(0, 1)'),
    # --------------------------------------------------------------- detection
    Param('method', 'string', _DETECTOR['method'],
          'detector: advanced (Advanced SPRT, controlled parity), modified (Modified SPRT), '
          'glt (generalized likelihood test), px4 (PX4 EKF2 selector), nikiforov',
          group='detection', choices=METHODS),
    Param('compensation', 'string', _MONITOR['compensation'],
          'parity fed to the detector: modified (eq. 21, the two-stage KF removes '
          'misalignment, scale factor and bias), compensated (eq. 20), none (raw parity)',
          group='detection', choices=COMPENSATIONS),
    Param('calibration_time', 'double', 30.0,
          'CALIBRATING time (Kalman filter converging, no decisions) after start and ~/reset',
          unit='s', group='detection', range='[0, 3600]',
          note='no decision is taken while calibrating',
          details='30 s: the two-stage filter needs motion and time to tell misalignment from '
                  'bias (over 10 s of smooth motion they are confounded and the modified '
                  'parity keeps a mean of up to 0.4 sigma; 30 s brings it under 0.1 sigma). '
                  'Calibrate while the vehicle moves: at rest the misalignment is not learned. '
                  '0 needs every noise_std configured (> 0).'),
    Param('design_fault_ratio', 'double', _DETECTOR['design_fault_ratio'],
          'design bias fault F in units of noise_std (sets the CUSUM drift a1 = F V_kk)',
          group='detection', range=f'(0, {MAX_DESIGN_FAULT_RATIO:g}]',
          note='a larger design fault only detects faults far beyond any gyro error',
          details='Also at least what keeps the CUSUM from drifting up with no fault '
                  '(a1 / sigma_p > 1.596).'),
    Param('false_alarm_mtbf', 'double', _DETECTOR['false_alarm_mtbf'],
          'target mean time between false alarms of the whole set (9.4608e7 s = 3 years)',
          unit='s', group='detection', range='[1, inf)',
          details='And m x false_alarm_mtbf x sample_rate <= 1e13 samples: the run lengths '
                  'the threshold design resolves.'),
    Param('threshold', 'double', 0.0,
          'decision threshold B; 0 = designed from false_alarm_mtbf for each geometry (again '
          'after every isolation)', group='detection', range='[0, inf)'),
    Param('threshold_method', 'string', _DETECTOR['threshold_method'],
          "threshold design: arl (run length of the CUSUM actually run) or eq7 (the paper's "
          'eq. 7)', group='detection', choices=THRESHOLD_METHODS),
    Param('kf_tau', 'double', 1.0e12,
          'two-stage KF: correlation time of x (eq. 17)', unit='s', group='detection',
          range='(0, inf)',
          details='The priors (kf_x_std, kf_bias_std) fit consumer MEMS (mounting off by '
                  'degrees, 1-3 % scale, biases of a few deg/s) and cost tactical gyros '
                  'nothing once the data have been seen; tau is long enough that the wide '
                  "prior's Markov drift stays below 0.1 sigma_p: (17) drifts x by about "
                  'x_std sqrt(2 t / tau), and 1e9 s let X wander by 1.2e-5 in 30 s (15 % of '
                  'sensitivity at 10 deg/s on tactical gyros). FdiConfig.paper() keeps the '
                  'Table 1-sized priors of core.kalman.KalmanConfig.'),
    Param('kf_x_std', 'double', 0.05,
          'two-stage KF: prior std of the misalignment / scale-factor entries', unit='1',
          group='detection', range='(0, inf)'),
    Param('kf_bias_std', 'double', 0.1,
          'two-stage KF: prior bias std (0.1 rad/s ~ 6 deg/s)', unit='rad/s', group='detection',
          range='(0, inf)'),
    Param('kf_bias_walk', 'double', _KALMAN['bias_walk'],
          'two-stage KF: bias random walk (eq. 18); 0 = constant bias', unit='rad/s/sqrt(s)',
          group='detection', range='[0, inf)'),
    Param('kf_robust', 'bool', _KALMAN['robust'],
          'two-stage KF in calibration, and while it learns X after a calibration at rest: an '
          'epoch whose innovation lies beyond its 1 - 1e-4 chi2 quantile is weighed as one at '
          'it (at rest a heavy-tailed sample or a burst otherwise teaches X its own direction, '
          'and the take-off isolates a healthy IMU; the learning robust too, else a jerk '
          'after a calibration that down-weighed the first motion is taught to X at full '
          'gain); false = the Gaussian update (the paper)', group='detection'),
    Param('tracking_time', 'double', 60.0,
          'after calibration: time constant of the tracking of X and b; 0 = frozen (the paper)',
          unit='s', group='detection', range='[0, inf)'),
    Param('evidence_time', 'double', 0.5,
          'methods advanced / modified: the least time of evidence that carries a statistic '
          'from 0 to B (one epoch adds at most B / (n - 1/8), n = evidence_time * '
          'sample_rate, the 1/8 keeping B off the values capped steps reach, and takes back '
          'at most a quarter of that; a sample 20 sigma out adds at most B / 3 more, out of a '
          'credit that refills at B / n per epoch): a burst of heavy-tailed samples '
          'shorter than it (a third of it if gross) isolates nothing, and a fault costs at '
          'least that; 0 = unbounded (the paper)', unit='s', group='detection',
          range='[0, 60]'),
    Param('settle_time', 'double', 2.0,
          'after calibration the sensitivity rises linearly from 0 to 1 over this time (the '
          'estimates meet data they were not calibrated on: a calibration in flight ends '
          'without a step, and the test never starts high); 0 = at once (the paper)',
          unit='s', group='detection', range='[0, 600]'),
    Param('block_time', 'double', 0.5,
          'gyros, methods advanced / modified: > 0 adds the low-frequency test beside the '
          "per-sample one: a CUSUM per sensor on the parity's means over blocks of this time, "
          'scaled by their spread measured in calibration (a small bias under a vibration that '
          'is mostly high-frequency; after a calibration at rest the test waits and measures '
          'that spread again over as many blocks in motion); the false-alarm budget is split in '
          'halves between the two tests; at least 4 blocks of evidence carry it to B; 0 = off '
          '(the paper). 0.5 s (the default): a 10 deg/s bias isolated within 5 s in 5 of 7 '
          'development flight runs and 21 of 37 held out (0: 2 and 10), no healthy isolation '
          'on the 27 flights (docs/results.md, the issue 18 items); '
          "the accelerometers': accel_block_time", unit='s',
          group='detection', range='[0, 60]',
          details='Under two sample periods (sample_rate below 4 Hz for 0.5 s) the test is '
                  'off, with a warning at configure naming block_time and sample_rate.'),
    Param('block_window_trial', 'bool', False,
          'gyros and accelerometers, with a low-frequency test, opt-in: while its block noise '
          'is measured again in motion (the window after a calibration at rest or an '
          "isolation) the test already decides, each block weighed against the window's "
          'blocks before every run of evidence under way (their upper-bounded spread, never '
          "below calibration's); false = it holds until the window's end (with it the "
          "window's epochs run in the core Monitor, not the compiled one)", group='detection'),
    Param('motion_model', 'bool', True,
          'the motion-aware variance model (lowers sensitivity in violent motion, not at rest)',
          group='detection'),
    Param('motion_average_time', 'double', 0.0,
          'gyros: > 0 makes the motion-aware variance the mean over this time of its one-epoch '
          'unbiased estimate, per group of parity components (co-aligned IMUs: per axis), '
          'instead of the envelope of one estimate for all (which runs several times above '
          'what the healthy parity shows in rough flight); runs in the core Monitor, not the '
          'compiled one; 0 = the envelope', unit='s', group='detection', range='[0, 60]'),
    Param('lag_model', 'bool', False,
          "gyros: learn each sensor's apparent delay on the angular acceleration (own clocks, "
          'filters) and remove it from the parity before the test; the motion-aware variance '
          'then charges only what it leaves (runs in the core Monitor, not the compiled one)',
          group='detection'),
    Param('learn_lag_time', 'double', 0.0,
          'gyros, after a calibration at rest: > 0 makes the KF that then learns the '
          "misalignment in motion weigh each epoch's lag budget (the motion-aware variance's 2 ms "
          'times the angular acceleration) as an error correlated over this time, so that '
          'unsynchronised '
          'IMUs at a take-off do not teach it their lag as misalignment; it learns over longer '
          'motion instead; 0 = the noise alone (the epochs it steps on run in the core Monitor '
          'either way)', unit='s', group='detection', range='[0, 60]'),
    Param('learn_lag', 'bool', False,
          'gyros, after a calibration that left the misalignment unseen (at rest): the KF that '
          "then learns it in motion also learns each sensor's clock lag (own clocks, filters; "
          'its regressor the angular acceleration, a prior std of 20 ms), so that it does not '
          'take the lag for misalignment at a take-off (the epochs it steps on run in the core '
          'Monitor)', group='detection'),
    Param('learn_rise', 'bool', False,
          'gyros, after a calibration at rest: the KF that then learns the misalignment in '
          'motion drops an epoch waiting for it when some statistic rose by one capped SPRT '
          'step since that epoch, not while one stands over that level; an X error it took '
          '(a take-off jerk) then no longer holds a statistic up and shuts out the turns that '
          'would correct it (the epochs it steps on run in the core Monitor)',
          group='detection'),
    Param('remeasure_noise', 'bool', True,
          'gyros, after a stored calibration is loaded: the noise is measured again over the '
          'first calibration_time s of monitoring (deviations from a 0.125 s running mean, the '
          'quieter half by angular acceleration) and the test runs on the larger of the stored '
          'noise and that estimate raised to its upper confidence bound (3 standard errors) for '
          'the epochs counted, from the end on the larger of the stored noise and the estimate; '
          "a vehicle's vibration changes from flight to flight (those epochs run in the core "
          'Monitor); false = the stored noise stands',
          group='detection'),
    Param('learn_model_error', 'bool', False,
          'gyros, after a calibration at rest: the KF that then learns the misalignment in '
          'motion adds to its R the model error its innovations show beyond its own covariance '
          '(their mean square over its last 32 steps less H P H^T + R: covariance matching), '
          'so that a first motion whose parity holds more than X w (lags, skew, vibration) does '
          'not leave it surer of X than it is (the epochs it steps on run in the core Monitor)',
          group='detection'),
    Param('cascade_window', 'double', _MONITOR['cascade_window'],
          'an alarm on another device this soon after an isolation is a cascade: one '
          '"inconsistent" event, nothing isolated (unless a quiet window shows the parity one '
          "device's fault: a second fault, isolated)", unit='s', group='detection',
          range='[0, inf)'),
    Param('px4_rate_threshold', 'double', _DETECTOR['px4_rate_threshold'],
          'method px4: inconsistency rate threshold (7 deg/s, EKF2_SEL_IMU_RAT)', unit='rad/s',
          group='detection', range='(0, inf)'),
    Param('px4_angle_threshold', 'double', _DETECTOR['px4_angle_threshold'],
          'method px4: accumulated inconsistency threshold (15 deg, EKF2_SEL_IMU_ANG)',
          unit='rad', group='detection', range='(0, inf)'),
    Param('glt_persistence', 'int', _DETECTOR['glt_persistence'],
          'method glt: consecutive alarms before isolating', group='detection',
          range='[1, inf)'),
    # ------------------------------------------------------- bad data and time
    Param('sensor_timeout', 'double', _MONITOR['sensor_timeout'],
          'stamp time without a valid sample from a gyro -> isolated (reason timeout)',
          unit='s', group='bad data and time', range='(0, 10]',
          note='below two periods a gyro times out on ordinary jitter; above 10 s a dead gyro '
               'stays counted active',
          details='And at least two periods (2 / sample_rate).'),
    Param('max_consecutive_invalid', 'int', _MONITOR['max_consecutive_invalid'],
          'consecutive invalid (non-finite, saturated) samples -> isolated (reason '
          'invalid_data)', group='bad data and time', range='[1, inf)'),
    Param('saturation_limit', 'double', _ASSEMBLER['saturation_limit'],
          '|rate| >= this is rejected as saturated; 0 = off', unit='rad/s',
          group='bad data and time', range='[0, inf)'),
    Param('sync_tolerance', 'double', _ASSEMBLER['tolerance'],
          'stamps within this fraction of the period belong to the same sample-set',
          group='bad data and time', range='(0, 1)'),
    Param('sync_wait', 'double', _ASSEMBLER['wait'],
          'stamp time to wait for a late gyro before emitting an incomplete sample-set; also '
          'the sync window of clock faults (how far off the other gyros)', unit='s',
          group='bad data and time', range='[0, 1]',
          note='every dropout holds the fused rate back by sync_wait; at most 1 s and at most '
               'sensor_timeout',
          details='And at most sensor_timeout.'),
    Param('time_jump_threshold', 'double', _ASSEMBLER['time_jump_threshold'],
          'most gyros this far back at once resets the assembly (bag loop, sim clock reset) '
          'with a warning and no isolation', unit='s', group='bad data and time',
          range='(0, 60]',
          note='below sync_wait (or two periods) a late sample resets the assembly; above 60 s '
               'a real jump back goes unseen and every later sample is refused as out of order',
          details='And at least max(sync_wait, two periods).'),
    # ------------------------------------------------ persistence and start-up
    Param('event_log', 'string', '~/.ros/redundant_imu_fdi/events.jsonl',
          'JSON-lines log of every isolation event, written before the event is published '
          '(fsynced right after, off the data path); "" = off', group='persistence and start-up',
          details='"~" is the user\'s home.'),
    Param('persist_isolations', 'bool', False,
          're-isolate at configure the gyros logged as isolated since the last ~/reset',
          group='persistence and start-up'),
    Param('calibration_file', 'string', '~/.ros/redundant_imu_fdi/calibration.yaml',
          'stored calibration, written at each end of calibration and read at configure; '
          '"" = off', group='persistence and start-up',
          details='Noise, misalignment, scale, bias and motion model, written atomically. When '
                  'it matches (sensor names, axes, sample_rate) the node monitors from its '
                  'first sample; a corrupt, mismatching or stale file gives a WARN and a fresh '
                  'calibration.'),
    Param('calibration_max_age', 'double', 2.592e6,
          'wall-clock age after which a stored calibration is stale (2.592e6 s = 30 days); '
          '0 = never', unit='s', group='persistence and start-up', range='[0, inf)'),
    Param('autostart', 'bool', True,
          'configure and activate at start (false: wait for lifecycle transitions)',
          group='persistence and start-up', change=READ_ONLY),
)

#: name -> Param, in the order of the parameter file
SPEC: dict[str, Param] = {p.name: p for p in PARAMS}
#: count letter -> the parameter whose length it is
COUNTERS: dict[str, str] = {p.counts: p.name for p in PARAMS if p.counts}


def _check_spec() -> None:
    """Check the entries agree (sizes name a count, defaults have its length)."""
    if len(SPEC) != len(PARAMS):
        raise ValueError('duplicate parameter names')
    for p in PARAMS:
        if p.per and p.per not in COUNTERS:
            raise ValueError(f'{p.name}: size {p.size!r} names no count')
        n = p.default_count()
        if n is not None and not p.broadcast and len(p.default) != p.width * n:
            raise ValueError(f'{p.name}: default of {len(p.default)} values for {n} items')


_check_spec()
