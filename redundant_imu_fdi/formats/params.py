"""
The node's parameter file for an imported recording.

What the recording itself tells (channels, topics, mounting, rate, saturation), nothing tuned.

Every gyro axis of every IMU is one channel (imu1_gx, imu1_gy, imu1_gz, imu2_gx, ...), on
the IMU's topic /<imu>/data (sensor_msgs/Imu, angular_velocity.<axis>); its sensitive
axis in the board frame is the row of the IMU's mounting for that axis. sample_rate is
the measured median rate; saturation_limit the smallest gyro limit of the IMUs.
Parameters the recording determines but this version's FdiConfig does not know yet
(:data:`OPTIONAL`) are written as comments, and become parameters by themselves once
config.py has them. No noise or Kalman tuning goes in: the defaults have to fit.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from .recording import AXES, ImuRecording

#: determined by the recording, written only when FdiConfig knows them (the
#: accelerometers, when every IMU has them and its position)
OPTIONAL = (
    'quantization',
    'device_names',
    'accel_names',
    'accel_topics',
    'accel_types',
    'accel_fields',
    'accel_axes',
    'accel_positions',
    'accel_quantization',
    'accel_saturation_limit',
)


_UNITS = {'sample_rate': 'Hz, the measured median rate',
          'saturation_limit': 'rad/s: |rate| >= this is rejected as saturated',
          'quantization': 'rad/s per LSB', 'device_names': 'one per IMU (topic), in channel order',
          'accel_quantization': 'm/s^2 per LSB',
          'accel_saturation_limit': 'm/s^2: |specific force| >= this is rejected as saturated'}


def params_path(bag: str | Path) -> Path:
    """OUT.mcap -> OUT.params.yaml (beside the bag; a bag directory OUT -> OUT.params.yaml)."""
    p = Path(bag)
    stem = p.with_suffix('') if p.suffix in ('.mcap', '.db3') else p
    return stem.parent / f'{stem.name}.params.yaml'


def known_parameters() -> frozenset[str]:
    from redundant_imu_fdi.config import FdiConfig

    return frozenset(f.name for f in dataclasses.fields(FdiConfig))


def _one_or_list(values: list[float]) -> float | list[float]:
    return values[0] if len(set(values)) == 1 else values


def node_parameters(rec: ImuRecording) -> dict[str, Any]:
    """
    Every parameter the recording determines (ROS 2 values), known to FdiConfig or not.

    :func:`split_known` separates them. Extend here for new recording-given parameters.
    """
    names, topics, fields, axes, quant = [], [], [], [], []
    for imu in rec.imus:
        rot = np.asarray(imu.rotation, float)
        for c, axis in enumerate(AXES):
            names.append(imu.channel_names[c])
            topics.append(imu.topic)
            fields.append(axis)
            axes.extend(float(v) + 0.0 for v in rot[c])  # + 0.0: no -0.0 in the file
            quant.append(float(imu.gyro_quantization))
    params: dict[str, Any] = {
        'sensor_names': names,
        'sensor_topics': topics,
        'sensor_types': ['imu'],
        'sensor_fields': fields,
        'sensor_axes': axes,
        'sample_rate': float(f'{rec.sample_rate():.6g}'),
    }
    limits = [imu.gyro_saturation_limit for imu in rec.imus if imu.gyro_saturation_limit > 0]
    if limits:
        params['saturation_limit'] = float(min(limits))
    if all(q > 0 for q in quant):
        params['quantization'] = _one_or_list(quant)
    params['device_names'] = [imu.name for imu in rec.imus]
    params.update(_accel_parameters(rec))
    return params


def _accel_parameters(rec: ImuRecording) -> dict[str, Any]:
    """
    Return the accelerometers when every IMU has them and its position.

    Channels imu1_ax ... on the IMU's topic (linear_acceleration.<axis>), the same mounting rows as
    its gyros, the IMU's position for its three channels. Else none (a lever arm is not guessed:
    the notes say the accelerometers are there).
    """
    if not rec.imus or any(imu.accel is None or imu.position is None for imu in rec.imus):
        return {}
    names, topics, fields, axes, pos, quant = [], [], [], [], [], []
    for imu in rec.imus:
        rot = np.asarray(imu.rotation, float)
        for c, axis in enumerate(AXES):
            names.append(imu.accel_channel_names[c])
            topics.append(imu.topic)
            fields.append(axis)
            axes.extend(float(v) + 0.0 for v in rot[c])
            pos.extend(float(v) + 0.0 for v in imu.position)
            quant.append(float(imu.accel_quantization))
    out: dict[str, Any] = {'accel_names': names, 'accel_topics': topics, 'accel_types': ['imu'],
                           'accel_fields': fields, 'accel_axes': axes, 'accel_positions': pos}
    limits = [imu.accel_saturation_limit for imu in rec.imus if imu.accel_saturation_limit > 0]
    if limits:
        out['accel_saturation_limit'] = float(min(limits))
    if all(q > 0 for q in quant):
        out['accel_quantization'] = _one_or_list(quant)
    return out


def split_known(params: dict[str, Any], known: frozenset[str] | None = None) -> tuple[dict, dict]:
    """(parameters FdiConfig knows, the others)."""
    known = known_parameters() if known is None else known
    return (
        {k: v for k, v in params.items() if k in known},
        {k: v for k, v in params.items() if k not in known},
    )


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return '[' + ', '.join(_value(x) for x in v) + ']'
    v = str(v)
    # rcl reads a bare y / n / on / off / yes / no (and numbers, null) as other types: the
    # y of sensor_fields would be a bool and the list refused
    if v.lower() in _NOT_STRINGS or _looks_numeric(v):
        return f'"{v}"'
    return v


_NOT_STRINGS = frozenset({'y', 'n', 'yes', 'no', 'on', 'off', 'true', 'false', 'null', '~', ''})


def _looks_numeric(v: str) -> bool:
    try:
        float(v)
    except ValueError:
        return False
    return True


def _line(
    name: str, v: Any, indent: str, group: int = 0, labels: list[str] | None = None
) -> list[str]:
    """
    Return the ``name: value`` line(s) of one parameter.

    A list of more than ``group`` items is wrapped ``group`` per line (one IMU), each wrapped
    line commented with its ``labels`` entry.
    """
    if not isinstance(v, (list, tuple)) or group <= 0 or len(v) <= group:
        return [f'{indent}{name}: {_value(v)}']
    rows = [', '.join(_value(x) for x in v[i: i + group]) for i in range(0, len(v), group)]
    pad = ' ' * (len(indent) + len(name) + 3)
    lines = [f'{indent}{name}: [{rows[0]}'] + [f'{pad}{r}' for r in rows[1:]]
    lines = [ln + (',' if k < len(lines) - 1 else ']') for k, ln in enumerate(lines)]
    if labels:
        width = max(len(ln) for ln in lines)
        lines = [f'{ln:<{width}}  # {lab}' for ln, lab in zip(lines, labels)]
    return lines


def params_yaml(
    rec: ImuRecording, bag: str | Path | None = None, known: frozenset[str] | None = None
) -> str:
    """Return the parameter file's text (``/**: ros__parameters:``)."""
    params, pending = split_known(node_parameters(rec), known)
    src = '/'.join(Path(rec.source).parts[-2:]) if rec.source else '?'
    window = rec.info.get('window')
    if window:
        src += f', {window[0]:g} to {window[1]:g} s'
    bag_name = Path(bag).name if bag is not None else 'BAG'
    out = [
        f'# Parameters of redundant_imu_fdi for {bag_name}, imported from {src} ({rec.format}):',
        f"# {len(rec.imus)} IMUs, {len(params['sensor_names'])} gyro channels; sensor_axes in the "
        'board frame',
        "# (each IMU's mounting). Only what the recording gives: channels, topics, mounting,",
        '# rate and saturation; every other parameter keeps its default.',
        f'#   redundant-imu-fdi replay {bag_name} --params {params_path(bag_name).name}',
        f'#   fdi_node --ros-args --params-file {params_path(bag_name).name}',
        '/**:',
        '  ros__parameters:',
    ]
    n_imu = {len(imu.channel_names) for imu in rec.imus}
    per_imu = n_imu.pop() if len(n_imu) == 1 else 0
    for name, v in params.items():
        if name == 'sensor_axes':  # one channel per line
            out += _line(name, v, '    ', 3, params['sensor_names'])
        elif name in ('accel_axes', 'accel_positions'):
            out += _line(name, v, '    ', 3, params['accel_names'])
        else:
            lines = _line(name, v, '    ', per_imu)
            if len(lines) == 1 and name in _UNITS:
                lines[0] += f'  # {_UNITS[name]}'
            out += lines
    if pending:
        out.append('    # Given by the recording, not parameters of this version (yet):')
        for name, v in pending.items():
            unit = _UNITS.get(name)
            out.append(f"    # {_line(name, v, '')[0]}" + (f'  # {unit}' if unit else ''))
    out += _notes(rec)
    return '\n'.join(out) + '\n'


def _notes(rec: ImuRecording) -> list[str]:
    """
    Return what else the recording says (no parameter reads it).

    Mounting source, frame, the reader's warnings, accelerometers, positions.
    """
    out = []
    for key in ('mounting', 'frame'):
        if rec.info.get(key):
            out.append(f'    # {key.capitalize()}: {rec.info[key]}.')
    out += [f'    # Warning: {w}.' for w in rec.info.get('warnings', [])]
    a = [imu for imu in rec.imus if imu.accel is not None]
    if a:
        q, lim = a[0].accel_quantization, a[0].accel_saturation_limit
        out.append(
            '    # Accelerometers: linear_acceleration of the same topics (m/s^2, IMU axes)'
            + (f', {q:.6g} m/s^2 per LSB' if q > 0 else '')
            + (f', saturated at {lim:.6g} m/s^2' if lim > 0 else '')
            + '.'
        )
    pos = [imu for imu in rec.imus if imu.position is not None]
    if pos:
        out.append('    # IMU positions (m, board frame):')
        out += [
            f"    #   {imu.name}: [{', '.join(f'{float(v):.6g}' for v in imu.position)}]"
            for imu in pos
        ]
    return out


def write_params(path: str | Path, rec: ImuRecording, bag: str | Path | None = None) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(params_yaml(rec, bag), encoding='utf-8')
    return p
