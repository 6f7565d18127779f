"""
Whether a ``ros2 param set`` on the node is taken, and what it changes (the on-set check).

A set is checked by the spec's type, range and choices (NodeParameters.pre_set), then as a
whole: FdiConfig and the topic names with the changes applied. Structural parameters are
refused while active (reason given) and staged otherwise: applied at the next configure, never
to the running pipeline. A set is refused when it makes a valid set of parameters invalid; when
they are invalid already (a configure failed on them) it is accepted if the spec takes the
value, so they can be fixed one at a time. Live parameters must also suit the running config.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from . import conversions as conv
from .names import check_topics
from .parameters import NodeParameters
from ..config import ConfigError, FdiConfig
from ..params_spec import LIVE, SPEC


def changes(params: Sequence[Any]) -> dict[str, Any]:
    """Return name -> value of the spec's parameters among ``params`` (rclpy Parameters)."""
    return {p.name: conv.parameter_value(p.value) for p in params if p.name in SPEC}


def live_and_staged(params: Sequence[Any]) -> tuple[dict[str, Any], list[str]]:
    """Return the live changes (name -> value) and the structural names (sorted) of a set."""
    values = changes(params)
    live = {n: v for n, v in values.items() if SPEC[n].change == LIVE}
    return live, sorted(n for n in values if SPEC[n].change != LIVE)


def set_refusal(declared: NodeParameters, params: Sequence[Any], active: bool,
                running: FdiConfig | None, node_name: str,
                namespace: str) -> ConfigError | str | None:
    """
    Return why the set ``params`` is refused, or None.

    ``running``: the config of the running pipeline (None while unconfigured); ``node_name``
    and ``namespace`` expand relative topic names.
    """
    err = declared.refusal(params)  # the spec's type, range, choices (pre-set)
    if err is not None:
        return err
    new = changes(params)
    structural = sorted(n for n in new if SPEC[n].change != LIVE)
    if structural and active:
        return (f'{structural[0]}: structural parameter, changeable only while unconfigured '
                'or inactive (deactivate first; applied at the next configure)')

    def check(values: dict[str, Any]) -> None:
        cfg = FdiConfig.from_mapping(NodeParameters.given(values))
        check_topics(cfg, node_name, namespace)

    values = declared.values()
    try:
        check({**values, **new})
    except ConfigError as e:
        try:
            check(values)
        except ConfigError:
            return None  # invalid before: to be fixed one parameter at a time
        return e
    live = {n: v for n, v in new.items() if SPEC[n].change == LIVE}
    if live and running is not None:  # what runs, with the live changes
        try:
            running.replace(**live)
        except ConfigError as e:
            return e
    return None
