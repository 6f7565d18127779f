"""
Write a simulated run as a rosbag2 in the node's input convention, plus the truth.

Inputs (one message per sensor, or per topic when sensors share a topic, per sample):
sensor_msgs/Imu with the rate in angular_velocity.<field>, header.stamp = sampling
instant, frame_id = sensor name, orientation_covariance[0] = linear_acceleration_
covariance[0] = -1, angular_velocity_covariance[diag of field] = noise variance; or
geometry_msgs/Vector3Stamped (.vector.<field>); or std_msgs/Float64 (no stamp).
Truth: /truth/angular_velocity (Vector3Stamped, body rate), /truth/faults and
/truth/info (std_msgs/String, JSON, once at the first stamp). Log time = stamp.

Accelerometers (``accel`` = sim.specific_force.AccelSimResult of the same
instants): each on its topic, in the same message as the gyros of that topic (an Imu:
linear_acceleration.<field>, its covariance diagonal = noise variance) or on one of its
own (Imu, or Vector3Stamped .vector.<field>). Truth: /truth/specific_force
(Vector3Stamped, f_0 at the body origin, m/s^2) and /truth/accel_faults (String, JSON,
as /truth/faults with accelerometer names); /truth/info gets an "accel" entry.
"""
from __future__ import annotations

from collections.abc import Sequence
import dataclasses
import enum
import json
from pathlib import Path
import struct
from typing import Any

import numpy as np

from .typestore import (
    FIELD_INDEX, FLOAT64, IMU, open_writer, STRING, TYPE_ALIASES, typestore, value_offset,
    VECTOR3_STAMPED,
)

TRUTH_RATE_TOPIC = '/truth/angular_velocity'
TRUTH_FAULTS_TOPIC = '/truth/faults'
TRUTH_INFO_TOPIC = '/truth/info'
TRUTH_FORCE_TOPIC = '/truth/specific_force'
TRUTH_ACCEL_FAULTS_TOPIC = '/truth/accel_faults'
#: payload bytes from an Imu's angular_velocity to its linear_acceleration
ACCEL_AFTER_RATE = 96
TRUTH_FRAME = 'base_link'
DEFAULT_STAMP0 = 1700000000.0


def default_names(m: int) -> list[str]:
    return [f'gyro_{i + 1}' for i in range(m)]


def default_topics(names: Sequence[str]) -> list[str]:
    return [f'/gyros/{n}' for n in names]


def _per_sensor(value: str | Sequence[str] | None, m: int, default: str, what: str) -> list[str]:
    if value is None:
        return [default] * m
    values = [value] * m if isinstance(value, str) else list(value)
    if len(values) == 1:
        values *= m
    if len(values) != m:
        raise ValueError(f'{what}: {len(values)} entries for {m} sensors')
    return values


def _json_default(obj: Any) -> Any:
    if isinstance(obj, enum.Enum):
        return obj.value
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if dataclasses.is_dataclass(obj):
        return dataclasses.asdict(obj)
    return str(obj)


def _fault_dict(fault: Any, names: Sequence[str], stamp0: float) -> dict[str, Any]:
    d = dataclasses.asdict(fault) if dataclasses.is_dataclass(fault) else dict(vars(fault))
    d = json.loads(json.dumps(d, default=_json_default))
    d['sensor_name'] = names[int(d['sensor'])]
    d['onset_stamp'] = stamp0 + float(d['onset'])
    if d.get('end') is not None:
        d['end_stamp'] = stamp0 + float(d['end'])
    return d


def _template(msgtype: str, frame_id: str, variances: dict[int, float],
              accel_variances: dict[int, float] | None = None) -> bytes:
    """
    rosbags-serialized message with zero stamp and values; patched per sample.

    ``accel_variances`` (Imu): the linear_acceleration covariance diagonal (else covariance[0] =
    -1, not provided).
    """
    store = typestore()
    T = store.types
    Time, Header, Vector3 = (T['builtin_interfaces/msg/Time'], T['std_msgs/msg/Header'],
                             T['geometry_msgs/msg/Vector3'])
    header = Header(stamp=Time(sec=0, nanosec=0), frame_id=frame_id)
    zero3 = Vector3(x=0.0, y=0.0, z=0.0)
    if msgtype == IMU:
        cov_o, cov_w, cov_a = np.zeros(9), np.zeros(9), np.zeros(9)
        cov_o[0] = cov_a[0] = -1.0
        for i, var in variances.items():
            cov_w[4 * i] = var
        if accel_variances:
            cov_a[0] = 0.0
            for i, var in accel_variances.items():
                cov_a[4 * i] = var
        msg = T[IMU](header=header,
                     orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
                     orientation_covariance=cov_o, angular_velocity=zero3,
                     angular_velocity_covariance=cov_w, linear_acceleration=zero3,
                     linear_acceleration_covariance=cov_a)
    elif msgtype == VECTOR3_STAMPED:
        msg = T[VECTOR3_STAMPED](header=header, vector=zero3)
    else:
        msg = T[FLOAT64](data=0.0)
    return bytes(store.serialize_cdr(msg, msgtype))


def _string_msg(text: str) -> bytes:
    store = typestore()
    return bytes(store.serialize_cdr(store.types[STRING](data=text), STRING))


def write_sim_bag(
    path: str | Path,
    result: Any,
    names: Sequence[str] | None = None,
    topics: Sequence[str] | None = None,
    storage: str = 'mcap',
    msg_type: str | Sequence[str] = 'imu',
    stamp0: float = DEFAULT_STAMP0,
    extra: dict | None = None,
    fields: str | Sequence[str] | None = None,
    overwrite: bool = False,
    accel: Any = None,
    accel_names: Sequence[str] | None = None,
    accel_topics: Sequence[str] | None = None,
    accel_fields: str | Sequence[str] | None = None,
    accel_msg_type: str | Sequence[str] = 'imu',
) -> Path:
    """
    Write `result` (sim.SimResult) as a rosbag2 at `path` (.mcap / .db3 file or a dir).

    names/topics/msg_type/fields: one per sensor (or one for all; msg_type an alias imu,
    vector3_stamped, float64). Sensors listed on the same topic share one message per
    sample (e.g. two 3-axis IMUs, fields x/y/z), which must have one msg_type and
    distinct fields; its frame_id is the topic without its leading '/' (with '/' -> '_')
    and a component whose sensor is missing at that sample is written as NaN (the
    message is skipped only when every sensor on it is missing). A NaN measurement that
    is not `missing` is written as NaN: that is the 'nan' fault. Stamps are
    stamp0 + t in integer nanoseconds.

    ``accel`` (AccelSimResult, the same instants as ``result``): its channels named
    ``accel_names`` (default accel_<k>) on ``accel_topics`` (default /accels/<name>),
    ``accel_fields`` and ``accel_msg_type`` (imu or vector3_stamped) per channel, one for
    all or one each; on a gyro's topic they share its message (module docstring).
    """
    ch = _channels(result, names, topics, msg_type, fields, accel,
                   _accel_channels(accel, np.asarray(result.t, dtype=float), accel_names,
                                   accel_topics, accel_fields, accel_msg_type))
    t = np.asarray(result.t, dtype=float)
    stamp_ns = np.int64(round(stamp0 * 1e9)) + np.rint(t * 1e9).astype(np.int64)
    docs = _truth_documents(result, accel, ch, stamp0, extra)
    store = typestore()
    with open_writer(path, storage, overwrite=overwrite) as writer:
        plans = _sample_plans(writer, store, ch)
        truth = _TruthWriter(writer, store, accel if ch.a_names else None)
        if stamp_ns.size:
            truth.documents(int(stamp_ns[0]), docs)
        _write_samples(writer, plans, truth, ch, stamp_ns, np.asarray(result.true_rate, float))
    return Path(path)


@dataclasses.dataclass
class _Channels:
    """
    The channels of a sim bag: gyros 0..m-1, then accelerometers m.. (write_sim_bag).

    Per channel its topic, message type, field, noise and ``member`` (1: an Imu's
    linear_acceleration); ``groups``: topic -> its channels, in first-appearance order.
    """

    names: list[str]
    topics: list[str]
    types: list[str]
    fields: list[str]
    noise: np.ndarray  # the gyros'
    a_names: list[str]
    acc: list[tuple[str, str, str, str]]  # per accelerometer (topic, msgtype, field, name)
    acc_noise: np.ndarray
    meas: np.ndarray  # (n, m + k), gyros then accelerometers
    missing: np.ndarray
    member: list[int]
    groups: dict[str, list[int]]

    @property
    def all_names(self) -> list[str]:
        return self.names + self.a_names

    @property
    def all_types(self) -> list[str]:
        return self.types + [c[1] for c in self.acc]

    @property
    def all_fields(self) -> list[str]:
        return self.fields + [c[2] for c in self.acc]

    @property
    def all_noise(self) -> np.ndarray:
        return np.concatenate([self.noise, self.acc_noise])


def _channels(result: Any, names, topics, msg_type, fields, accel: Any,
              acc_channels: tuple[list, np.ndarray]) -> _Channels:
    """Check the gyros' names, topics, types and fields; join the accelerometers' channels."""
    acc, acc_noise = acc_channels
    meas = np.asarray(result.measurements, dtype=float)
    n, m = meas.shape
    missing = np.asarray(getattr(result, 'missing', np.zeros((n, m), bool)), dtype=bool)
    names = list(names) if names is not None else default_names(m)
    topics = list(topics) if topics is not None else default_topics(names)
    if len(names) != m or len(topics) != m:
        raise ValueError(f'names/topics: need {m} entries, got {len(names)}/{len(topics)}')
    types = [TYPE_ALIASES.get(x, x) for x in _per_sensor(msg_type, m, 'imu', 'msg_type')]
    fields = _per_sensor(fields, m, 'x', 'fields')
    for i, (mt, f) in enumerate(zip(types, fields)):
        if mt not in (IMU, VECTOR3_STAMPED, FLOAT64):
            raise ValueError(
                f'msg_type: {mt!r} (sensor {names[i]}) is not imu, vector3_stamped or float64'
            )
        if f not in FIELD_INDEX:
            raise ValueError(f'fields: {f!r} (sensor {names[i]}) is not x, y or z')
    noise = np.broadcast_to(np.asarray(result.noise_std, dtype=float), (m,))
    if acc:
        meas = np.concatenate([meas, np.asarray(accel.measurements, dtype=float)], axis=1)
        missing = np.concatenate([missing, np.asarray(accel.missing, dtype=bool)], axis=1)
    if any(tp in topics for tp, mt, _, _ in acc if mt != IMU):
        raise ValueError(
            "accel_topics: a Vector3Stamped accelerometer cannot share a gyro's topic"
        )
    ch = _Channels(names, topics, types, fields, noise, [c[3] for c in acc], acc, acc_noise,
                   meas, missing, [0] * m + [int(c[1] == IMU) for c in acc], {})
    for i, topic in enumerate(topics + [c[0] for c in acc]):
        ch.groups.setdefault(topic, []).append(i)
    types_all, fields_all = ch.all_types, ch.all_fields
    for topic, idx in ch.groups.items():
        slots = {(ch.member[i], fields_all[i]) for i in idx}
        if len({types_all[i] for i in idx}) > 1 or len(slots) < len(idx):  # noqa: SIM102
            raise ValueError(f'topics: sensors on {topic} need one msg_type and distinct fields')
        if types_all[idx[0]] == FLOAT64 and len(idx) > 1:
            raise ValueError(f'topics: {topic} is Float64 and cannot carry several sensors')
    return ch


def _truth_documents(result: Any, accel: Any, ch: _Channels, stamp0: float,
                     extra: dict | None) -> tuple[list, list, dict]:
    """Return /truth/faults, /truth/accel_faults and /truth/info (as JSON-able values)."""
    faults = [_fault_dict(f, ch.names, stamp0) for f in getattr(result, 'faults', ())]
    accel_faults = (
        [_fault_dict(f, ch.a_names, stamp0) for f in getattr(accel, 'faults', ())]
        if ch.acc
        else []
    )
    geometry = getattr(result, 'geometry', None)
    info = {
        'seed': getattr(result, 'seed', None),
        'sample_rate': float(getattr(result, 'sample_rate', 0.0) or 0.0),
        'noise_std': ch.noise.tolist(),
        'axes': np.asarray(geometry.axes).tolist() if geometry is not None else None,
        'trajectory': getattr(result, 'trajectory', None),
        'names': ch.names, 'topics': ch.topics, 'fields': ch.fields, 'types': ch.types,
        'stamp0': stamp0, 'samples': int(ch.meas.shape[0]),
    }
    if ch.acc:
        info['accel'] = {
            'names': ch.a_names,
            'topics': [c[0] for c in ch.acc],
            'fields': [c[2] for c in ch.acc],
            'types': [c[1] for c in ch.acc],
            'noise_std': ch.acc_noise.tolist(),
            'axes': np.asarray(accel.geometry.axes).tolist(),
            'positions': np.asarray(accel.positions).tolist(),
        }
    info.update(extra or {})
    return faults, accel_faults, info


def _sample_plans(writer, store, ch: _Channels) -> list[tuple]:
    """
    Add one connection per input topic; its message template and where each channel goes.

    [(connection, template, stamped, [(channel, byte offset of its value)])].
    """
    plans = []
    all_names, types_all, fields_all = ch.all_names, ch.all_types, ch.all_fields
    noise_all, member = ch.all_noise, ch.member
    for topic, idx in ch.groups.items():
        mt = types_all[idx[0]]
        frame = all_names[idx[0]] if len(idx) == 1 else topic.strip('/').replace('/', '_')
        tpl = _template(
            mt,
            frame,
            {FIELD_INDEX[fields_all[i]]: float(noise_all[i]) ** 2 for i in idx if not member[i]},
            {FIELD_INDEX[fields_all[i]]: float(noise_all[i]) ** 2 for i in idx if member[i]},
        )
        base = value_offset(tpl, mt)
        conn = writer.add_connection(topic, mt, typestore=store)
        stride = 0 if mt == FLOAT64 else 8  # Float64 has one value: fields do not apply
        slots = [(i, base + ACCEL_AFTER_RATE * member[i] + stride * FIELD_INDEX[fields_all[i]])
                 for i in idx]
        plans.append((conn, tpl, mt != FLOAT64, slots))
    return plans


class _TruthWriter:
    """The truth topics of a sim bag: their connections, the documents, a sample's vectors."""

    def __init__(self, writer, store, accel: Any) -> None:
        self.writer = writer
        self.rate = writer.add_connection(TRUTH_RATE_TOPIC, VECTOR3_STAMPED, typestore=store)
        self.faults = writer.add_connection(TRUTH_FAULTS_TOPIC, STRING, typestore=store)
        self.info = writer.add_connection(TRUTH_INFO_TOPIC, STRING, typestore=store)
        self.template = _template(VECTOR3_STAMPED, TRUTH_FRAME, {})
        self.offset = value_offset(self.template, VECTOR3_STAMPED)
        self.force = self.accel_faults = None
        self.specific_force = None
        if accel is not None:
            self.force = writer.add_connection(TRUTH_FORCE_TOPIC, VECTOR3_STAMPED,
                                               typestore=store)
            self.accel_faults = writer.add_connection(TRUTH_ACCEL_FAULTS_TOPIC, STRING,
                                                      typestore=store)
            self.specific_force = np.asarray(accel.specific_force, dtype=float)

    def documents(self, log_ns: int, docs: tuple[list, list, dict]) -> None:
        """Write /truth/faults, /truth/info (and /truth/accel_faults) once, at ``log_ns``."""
        faults, accel_faults, info = docs
        write = self.writer.write
        write(self.faults, log_ns, _string_msg(json.dumps(faults, default=_json_default)))
        write(self.info, log_ns, _string_msg(json.dumps(info, default=_json_default)))
        if self.force is not None:
            write(self.accel_faults, log_ns,
                  _string_msg(json.dumps(accel_faults, default=_json_default)))


_PACK_STAMP = struct.Struct('<iI').pack_into
_PACK_D = struct.Struct('<d').pack_into
_PACK_3D = struct.Struct('<3d').pack_into


def _write_samples(writer, plans: list[tuple], truth: _TruthWriter, ch: _Channels,
                   stamp_ns: np.ndarray, true_rate: np.ndarray) -> None:
    """Write each sample's input messages (NaN for a missing member) and its truth vectors."""
    sec = (stamp_ns // 1_000_000_000).astype(np.int64)
    nsec = (stamp_ns % 1_000_000_000).astype(np.int64)
    pack_stamp, pack_d, pack_3d = _PACK_STAMP, _PACK_D, _PACK_3D
    tpl_truth, off_truth, force = truth.template, truth.offset, truth.specific_force
    meas_l, miss_l = ch.meas.tolist(), ch.missing.tolist()
    for k in range(stamp_ns.shape[0]):
        ts, s, ns = int(stamp_ns[k]), int(sec[k]), int(nsec[k])
        row, miss = meas_l[k], miss_l[k]
        for conn, tpl, stamped, slots in plans:
            if all(miss[i] for i, _ in slots):
                continue
            buf = bytearray(tpl)
            if stamped:
                pack_stamp(buf, 4, s, ns)
            for i, off in slots:
                pack_d(buf, off, float('nan') if miss[i] else row[i])
            writer.write(conn, ts, bytes(buf))
        buf = bytearray(tpl_truth)
        pack_stamp(buf, 4, s, ns)
        pack_3d(buf, off_truth, *true_rate[k])
        writer.write(truth.rate, ts, bytes(buf))
        if truth.force is not None:
            buf = bytearray(tpl_truth)
            pack_stamp(buf, 4, s, ns)
            pack_3d(buf, off_truth, *force[k])
            writer.write(truth.force, ts, bytes(buf))


def _accel_channels(accel: Any, t: np.ndarray, names, topics, fields,
                    msg_type) -> tuple[list[tuple[str, str, str, str]], np.ndarray]:
    """Give [(topic, msgtype, field, name)] per accelerometer channel, their noise (sim bag)."""
    if accel is None:
        return [], np.zeros(0)
    at = np.asarray(accel.t, dtype=float)
    if at.shape != t.shape or not np.allclose(at, t, rtol=0.0, atol=1e-9):
        raise ValueError(
            "accel: its instants are not the gyros' (simulate both with one duration, rate and t0)"
        )
    k = int(np.asarray(accel.measurements).shape[1])
    names = list(names) if names is not None else [f'accel_{j + 1}' for j in range(k)]
    topics = list(topics) if topics is not None else [f'/accels/{a}' for a in names]
    if len(names) != k or len(topics) != k:
        raise ValueError(
            f'accel_names/accel_topics: need {k} entries, got {len(names)}/{len(topics)}'
        )
    types = [TYPE_ALIASES.get(x, x) for x in _per_sensor(msg_type, k, 'imu', 'accel_msg_type')]
    fields = _per_sensor(fields, k, 'x', 'accel_fields')
    for j, (mt, f) in enumerate(zip(types, fields)):
        if mt not in (IMU, VECTOR3_STAMPED):
            raise ValueError(f'accel_msg_type: {mt!r} ({names[j]}) is not imu or vector3_stamped')
        if f not in FIELD_INDEX:
            raise ValueError(f'accel_fields: {f!r} ({names[j]}) is not x, y or z')
    noise = np.broadcast_to(np.asarray(accel.noise_std, dtype=float), (k,)).astype(float)
    return list(zip(topics, types, fields, names)), noise
