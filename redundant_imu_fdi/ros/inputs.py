"""
The input side of fdi_node and of the relay, written once.

QoS, one subscription per topic, and the callback of a message. The raw-CDR path and the input
thread (fast_io true) are in ``fast_io``.
"""
from __future__ import annotations

import math

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..config import FdiConfig

#: sensor_data (best effort, volatile) with a queue of at least 100 (input_qos makes it
#: QUEUE_SECONDS of samples). The node can be descheduled on a loaded machine, and
#: sensor_data's keep-last 5 then lost samples at 1000 Hz (make bench). Depth is the
#: subscriber's alone: no QoS mismatch.
SENSOR_INPUT_QOS = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                              reliability=ReliabilityPolicy.BEST_EFFORT,
                              durability=DurabilityPolicy.VOLATILE)
RELIABLE_INPUT_QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE)
#: s of samples the input queues hold at the sample rate: a node descheduled
#: on a busy machine falls behind and catches up by taking what is queued; a queue of
#: 0.1 s at 1000 Hz overflowed (dropped sets) whenever the node lagged 0.1 s.
QUEUE_SECONDS = 1.0


def input_qos(name: str, sample_rate: float = 0.0) -> QoSProfile:
    """
    sensor_data.

    Best effort, volatile (also matches reliable publishers), keep last max(100, QUEUE_SECONDS of
    samples); reliable: keep last max(1000, the same) (bag replay faster than real time).
    """
    base = SENSOR_INPUT_QOS if name == 'sensor_data' else RELIABLE_INPUT_QOS
    depth = max(base.depth, int(math.ceil(QUEUE_SECONDS * sample_rate)))
    if depth == base.depth:
        return base
    return QoSProfile(
        depth=depth, history=base.history, reliability=base.reliability, durability=base.durability
    )


#: An Imu's member holding an accelerometer channel (its field is "linear_acceleration.x")
ACCEL_MEMBER = 'linear_acceleration'


def channel_groups(
    cfg: FdiConfig, accel: bool = True
) -> list[tuple[str, str, list[tuple[int, str]]]]:
    """
    [(topic, type, [(channel index, field), ...])]: one subscription per topic and type.

    Float64 topics are never grouped (one channel per message). Channels: the gyros 0..m-1, then
    (``accel``) the accelerometers m..m+n-1 (FdiPipeline.push's index), on the same
    subscription as the gyros of their topic; an accelerometer's field on an Imu is
    ``linear_acceleration.<x|y|z>``, on a Vector3Stamped the vector's.
    """
    groups: dict[tuple[str, str, int], list[tuple[int, str]]] = {}
    for i, (topic, kind, field) in enumerate(
        zip(cfg.sensor_topics, cfg.sensor_types, cfg.sensor_fields)
    ):
        groups.setdefault((topic, kind, i if kind == 'float64' else -1), []).append((i, field))
    if accel:
        m = cfg.m
        for j, (topic, kind, field) in enumerate(
            zip(cfg.accel_topics, cfg.accel_types, cfg.accel_fields)
        ):
            groups.setdefault((topic, kind, -1), []).append(
                (m + j, f'{ACCEL_MEMBER}.{field}' if kind == 'imu' else field)
            )
    return [(topic, kind, channels) for (topic, kind, _), channels in groups.items()]


def member(kind: str, field: str) -> tuple[str, str]:
    """(message member, component) of a channel's field as channel_groups gives it."""
    if '.' in field:
        name, comp = field.split('.', 1)
        return name, comp
    return ('angular_velocity' if kind == 'imu' else 'vector'), field


def message_callback(kind: str, channels: list[tuple[int, str]], process, clock):
    """
    Return the callback of one input topic's messages.

    ``process(channel, stamp, value)`` per channel (several channels may share a topic: one IMU's
    three axes, and its accelerometers' ``linear_acceleration``; ``channels`` as channel_groups
    gives them). Float64 carries no stamp and is stamped on arrival by ``clock``.
    """
    if kind == 'float64':
        ((i, _),) = channels  # a Float64 carries one channel

        def float_cb(msg):
            process(i, clock.now().nanoseconds * 1e-9, msg.data)
        return float_cb
    members = [(i, *member(kind, field)) for i, field in channels]

    def cb(msg):
        st = msg.header.stamp
        t = st.sec + st.nanosec * 1e-9
        for i, name, comp in members:
            process(i, t, getattr(getattr(msg, name), comp))
    return cb
