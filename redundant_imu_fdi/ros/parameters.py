"""
The spec's parameters on an rclpy node: typed declarations, checked overrides, sets.

Derived from params_spec.SPEC: each parameter is declared with its ROS type and a
ParameterDescriptor (description with unit and when a change applies, the range as
FloatingPointRange / IntegerRange where ROS can express one, the sizes and choices in
additional_constraints, read_only for read-only parameters); no dynamic typing.

What rclpy would refuse but a parameter file may well say is normalised first, by the
spec (:meth:`params_spec.Param.parse`), as FdiConfig reads the same file for replay:
an integer for a double (``sample_rate: 100``, ``ros2 param set ... 100``), one value
for a 1|m array (``noise_std: 1.0e-5``), integers in a double array. This happens to
the overrides before the declaration and to every later set in the pre-set callback.

An override the spec refuses (a string for a double, a value out of range) does not
stop the node at construction, as rclpy would: the parameter is declared with its
default and the refusal is kept (:attr:`NodeParameters.errors`), so configure fails
naming the parameter. A refused set keeps its reason too: the pre-set
callback puts the current value in its place (rclpy's type and range checks then pass)
and :meth:`NodeParameters.refusal` gives the on-set callback the reason, which names
the parameter, as every refusal of FdiConfig does.
"""
from __future__ import annotations

import sys
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from .conversions import parameter_value
from ..params_spec import ConfigError, COUNTERS, LIVE, Param, PARAMS, READ_ONLY, SPEC

_TYPES = {
    'bool': Parameter.Type.BOOL, 'int': Parameter.Type.INTEGER,
    'double': Parameter.Type.DOUBLE, 'string': Parameter.Type.STRING,
    'double[]': Parameter.Type.DOUBLE_ARRAY, 'string[]': Parameter.Type.STRING_ARRAY,
}
_INT64_MAX = 2 ** 63 - 1


def parameter_type(p: Param) -> Parameter.Type:
    return _TYPES[p.type]


def descriptor(p: Param) -> ParameterDescriptor:
    """Return the typed ParameterDescriptor of a spec entry."""
    d = ParameterDescriptor(name=p.name, type=parameter_type(p).value,
                            description=description(p), read_only=p.change == READ_ONLY,
                            additional_constraints=constraints(p))
    lo, hi, _, _ = p.bounds
    if p.range and p.type == 'double':  # closed in ROS: an open end is the spec's check
        d.floating_point_range = [FloatingPointRange(
            from_value=max(lo, -sys.float_info.max), to_value=min(hi, sys.float_info.max),
            step=0.0)]
    elif p.range and p.type == 'int':
        d.integer_range = [IntegerRange(
            from_value=int(lo) if lo > -_INT64_MAX else -_INT64_MAX,
            to_value=int(hi) if hi < _INT64_MAX else _INT64_MAX, step=1)]
    return d


def description(p: Param) -> str:
    """Return what ``ros2 param describe`` shows: description, unit, when it applies."""
    unit = f' [{p.unit}]' if p.unit else ''
    when = {LIVE: 'live: applied at once',
            READ_ONLY: 'read-only: fixed at start'}.get(
                p.change, 'structural: set while unconfigured or inactive, applied at the next '
                          'configure')
    return f'{p.description}{unit} ({when})'


def constraints(p: Param) -> str:
    """Sizes, choices and the range in words (ParameterDescriptor.additional_constraints)."""
    out = []
    if p.per:
        counter = COUNTERS[p.per]
        out.append({'1|': f'1 value for all or 1 per entry of {counter}',
                    '3': f'3 per entry of {counter}, row by row'}.get(
                        p.size[:2] if p.broadcast else p.size[:1],
                        f'1 per entry of {counter}'))
    if p.counts:
        out.append(f'its length is {p.counts}')
    if p.choices:
        out.append('one of ' + ', '.join(p.choices))
    if p.range:
        out.append(f'{"each " if p.is_array else ""}in {p.range}'.replace('inf', '+inf'))
    if p.note:
        out.append(p.note)
    return '; '.join(out)


def ros_value(p: Param, value: Any) -> Parameter:
    """Return a value the spec accepts as a Parameter of the declared type (or raise)."""
    return Parameter(p.name, parameter_type(p), p.accept(value))


class NodeParameters:
    """
    The spec's parameters declared on ``node``; overrides checked, sets normalised.

    ``errors``: name -> ConfigError of an override refused at start (its default
    declared in its place) or cleared by a later accepted set.
    """

    def __init__(self, node: Node) -> None:
        self._node = node
        self.errors: dict[str, ConfigError] = {}
        self._refused: dict[str, ConfigError] = {}
        overrides = node._parameter_overrides  # rclpy's: name -> Parameter (file, -p)
        for p in PARAMS:
            value = p.default
            if p.name in overrides:
                try:
                    value = p.accept(parameter_value(overrides[p.name].value))
                except ConfigError as e:
                    self.errors[p.name] = e
            self._declare(p, value)

    def _declare(self, p: Param, value: Any) -> None:
        node, kind = self._node, parameter_type(p)
        if p.is_array and not value:
            # rclpy cannot type an empty list ([] looks like a byte array): declare the
            # type, then set the empty value
            node.declare_parameter(p.name, kind, descriptor(p), ignore_override=True)
            node.set_parameters([Parameter(p.name, kind, [])])
        else:
            node.declare_parameter(p.name, value, descriptor(p), ignore_override=True)

    def values(self) -> dict[str, Any]:
        """Return name -> value, arrays as lists."""
        return {p.name: parameter_value(self._node.get_parameter(p.name).value) for p in PARAMS}

    @staticmethod
    def given(values: dict[str, Any]) -> dict[str, Any]:
        """
        Return the values that differ from their defaults: what FdiConfig is given.

        So a default that follows other parameters (sensor_topics from sensor_names, m
        from sensor_axes) comes out as in replay (a file lists only what it changes).
        """
        return {n: v for n, v in values.items() if v != SPEC[n].default}

    def mapping(self) -> dict[str, Any]:
        """
        Return the node's parameters as FdiConfig.from_mapping takes them.

        Raises the ConfigError of an override refused at start (its default stands in
        its place and must not configure silently).
        """
        for e in self.errors.values():
            raise e
        return self.given(self.values())

    # ------------------------------------------------------------ set callbacks
    def pre_set(self, params: list[Parameter]) -> list[Parameter]:
        """
        Normalise each spec parameter to its declared type (rclpy's pre-set callback).

        A refused one is replaced by its current value and its reason kept for
        :meth:`refusal`.
        """
        self._refused = {}
        out = []
        for param in params:
            p = SPEC.get(param.name)
            if p is None:
                out.append(param)
                continue
            try:
                out.append(ros_value(p, parameter_value(param.value)))
            except ConfigError as e:
                self._refused[p.name] = e
                out.append(self._node.get_parameter(p.name))
        return out

    def refusal(self, params: list[Parameter]) -> ConfigError | None:
        """Return the pre-set callback's refusal of one of ``params``, if any."""
        return next((self._refused[p.name] for p in params if p.name in self._refused), None)

    def accepted(self, params: list[Parameter]) -> None:
        """Forget the start-up refusal of parameters set since (a set went through)."""
        for p in params:
            self.errors.pop(p.name, None)
