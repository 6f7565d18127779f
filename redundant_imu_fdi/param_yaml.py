"""
ROS 2 parameter files read the way rcl reads them.

So ``replay --params`` and the node take the same file to the same values. No
ROS import: PyYAML underneath.

PyYAML resolves plain scalars by YAML 1.1, rcl_yaml_param_parser (parse.c, get_value)
by its own rules; they differ where a tuning file is most likely to use them:

==============  ==================  ===========================
plain scalar    PyYAML (YAML 1.1)   rcl (what the node gets)
==============  ==================  ===========================
``1e-6``        str '1e-6'          double 1e-06
``1.0e9``       str '1.0e9'         double 1e9
``inf``/``nan`` str                 double
``1_000``       int 1000            str '1_000'
``1:30``        int 90              str '1:30'
``y`` / ``n``   str                 bool
``~``/``null``  None                str
``010``         int 8               int 8
==============  ==================  ===========================

So every plain scalar goes through :func:`rcl_scalar` (the order of get_value: bool
words, then a C ``strtol(.., 0)`` integer, then a C ``strtod`` double incl. ``.inf`` /
``.nan``, else a string); quoted scalars and ``!!str`` stay strings; other tags are
ignored, as rcl ignores them. rcl refuses, and so does :func:`load`: an empty value,
nested sequences, sequences of mixed types. Nested mappings under ``ros__parameters``
are parameter namespaces: ``a: {b: 1}`` is the parameter ``a.b``.
"""
from __future__ import annotations

import math
import re
import sys
from typing import Any

import yaml

_TRUE = frozenset('Y y yes Yes YES true True TRUE on On ON'.split())
_FALSE = frozenset('N n no No NO false False FALSE off Off OFF'.split())
# rcl's own list (YAML 1.2 core schema words), beside what strtod takes
_SPECIAL = {'.nan': math.nan, '.NaN': math.nan, '.NAN': math.nan}
for _w in ('.inf', '.Inf', '.INF'):
    _SPECIAL.update({_w: math.inf, '+' + _w: math.inf, '-' + _w: -math.inf})
# C strtol(s, &end, 0) consuming the whole text: sign, then 0x-hex, 0-octal or decimal
_INT = re.compile(r'[+-]?(?:0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)\Z')
# C strtod consuming the whole text (no underscores, no trailing blanks, unlike float())
_DEC = re.compile(r'[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z')
_HEX = re.compile(
    r'[+-]?0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][+-]?[0-9]+)?\Z'
)
_INFNAN = re.compile(r'[+-]?(?:inf(?:inity)?|nan(?:\([0-9A-Za-z_]*\))?)\Z', re.IGNORECASE)
_INT64 = (-(2**63), 2**63 - 1)
_PLAIN = 'tag:redundant_imu_fdi,2024:rcl-plain'


def rcl_scalar(text: str) -> bool | int | float | str:
    """Return the value rcl gives a plain scalar (get_value in rcl_yaml_param_parser/parse.c)."""
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    if _INT.match(text):
        digits = text.lstrip('+-')
        base = 16 if digits[:2] in ('0x', '0X') else 8 if digits[:1] == '0' else 10
        v = int(text, base)
        if _INT64[0] <= v <= _INT64[1]:
            return v
        # ERANGE: strtol gives up, strtod takes it
    if text in _SPECIAL:
        return _SPECIAL[text]
    if _INFNAN.match(text):
        return float(text.split('(')[0])
    if _DEC.match(text):
        v = float(text)
    elif _HEX.match(text):
        v = float.fromhex(text)
    else:
        return text
    # strtod sets ERANGE on overflow and on underflow; rcl then keeps the text as a string
    mantissa = re.split(r'[eEpP]', text.lstrip('+-'))[0]
    nonzero = any(c not in '0.xX' for c in mantissa)
    if math.isinf(v) or (nonzero and abs(v) < sys.float_info.min):
        return text
    return v


class _Loader(yaml.SafeLoader):
    """SafeLoader with rcl's scalar rules (see the module docstring)."""


# no YAML 1.1 resolvers: every plain scalar, empty or not, gets the rcl tag
_Loader.yaml_implicit_resolvers = {}
_Loader.add_implicit_resolver(_PLAIN, re.compile(r'.*', re.DOTALL), None)


def _construct_plain(loader: _Loader, node: yaml.ScalarNode) -> Any:
    text = loader.construct_scalar(node)
    if text == '':
        raise yaml.constructor.ConstructorError(
            None, None, 'no value (rcl refuses an empty parameter value)', node.start_mark)
    return rcl_scalar(text)


def _construct_mapping(loader: _Loader, node: yaml.MappingNode) -> dict:
    # keys are names, always strings for rcl (a key 'y' is not the bool True)
    loader.flatten_mapping(node)
    out = {}
    for k, v in node.value:
        if not isinstance(k, yaml.ScalarNode):
            raise yaml.constructor.ConstructorError(
                None, None, 'a key must be a name', k.start_mark
            )
        out[str(k.value)] = loader.construct_object(v, deep=True)
    return out


_Loader.add_constructor(_PLAIN, _construct_plain)
for _tag in ('int', 'float', 'bool', 'null', 'timestamp'):  # tags rcl ignores: the text decides
    _Loader.add_constructor(f'tag:yaml.org,2002:{_tag}', _construct_plain)
_Loader.add_constructor('tag:yaml.org,2002:map', _construct_mapping)


class ParamFileError(ValueError):
    """A file rcl would refuse; names the parameter when one is to blame, else the line."""

    def __init__(self, reason: str, parameter: str = '') -> None:
        super().__init__(f'{parameter}: {reason}' if parameter else reason)
        self.parameter = parameter
        self.reason = reason


def load(stream) -> Any:
    """Return the YAML document of ``stream`` (a str or a file) with rcl's scalar values."""
    try:
        return yaml.load(stream, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as e:
        raise ParamFileError(' '.join(str(e).split())) from None


def flatten(params: dict[str, Any], prefix: str = '') -> dict[str, Any]:
    """
    ros__parameters -> {name.

    value}, nested mappings as dotted names; values checked as rcl checks them (no nested or
    mixed-type sequences).
    """
    out: dict[str, Any] = {}
    for key, v in params.items():
        name = f'{prefix}{key}'
        if isinstance(v, dict):
            out.update(flatten(v, name + '.'))
            continue
        if isinstance(v, list):
            if any(isinstance(x, (list, dict)) for x in v):
                raise ParamFileError(
                    'nested lists are not ROS 2 parameters (rcl refuses the file); write '
                    'arrays flat (sensor_axes as double[3m], row by row)',
                    name,
                )
            kinds = {type(x).__name__ for x in v}
            if len(kinds) > 1:
                hint = (
                    'quote the strings: a bare y, n, yes, no, on or off is a bool to rcl'
                    if 'bool' in kinds
                    else 'write 1.0, not 1, in a list of doubles'
                )
                raise ParamFileError(
                    f"a list of mixed types ({', '.join(sorted(kinds))}); rcl refuses it ({hint})",
                    name,
                )
        out[name] = v
    return out
