"""
Topic names judged by rcl's own rules, before anything subscribes.

A bad ``sensor_topics`` entry is refused at configure (node) and before a replay, with the name and
rcl's reason, instead of an exception out of create_subscription at activate.
"""
from __future__ import annotations

import re

from rclpy.expand_topic_name import expand_topic_name
from rclpy.validate_full_topic_name import validate_full_topic_name

from ..config import ConfigError
from ..interface import NODE_NAME


def _reason(err: Exception) -> str:
    text = ' '.join(str(err).split())
    text = re.sub(r',? at /\S+:\d+\s*$', '', text)  # rcl's source location
    m = re.search(r'is invalid: (.*)$', text) or re.search(r"Invalid topic name: (.*?): '", text)
    return m.group(1) if m else text


def check_topics(cfg, node_name: str = NODE_NAME, namespace: str = '/') -> None:
    """
    Raise ConfigError("sensor_topics", ...) (or "accel_topics") for a topic rcl refuses.

    The first one, after expansion of relative and ``~`` names in ``namespace`` /
    ``node_name``.
    """
    for param, names, topics in (('sensor_topics', cfg.sensor_names, cfg.sensor_topics),
                                 ('accel_topics', cfg.accel_names, cfg.accel_topics)):
        for name, topic in zip(names, topics):
            try:
                validate_full_topic_name(expand_topic_name(topic, node_name, namespace))
            except Exception as e:  # noqa: BLE001 - ValueError or InvalidTopicNameException
                raise ConfigError(
                    param, f'{topic!r} ({name}) is not a valid topic name: {_reason(e)}'
                ) from None
