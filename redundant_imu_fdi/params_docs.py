"""
The parameter file and the parameter tables, generated from params_spec.SPEC.

``python -m redundant_imu_fdi.params_docs`` (``make params``) writes
config/redundant_imu_fdi.yaml and the tables of README.md and docs/architecture.md
(between the markers); ``--check`` only says which are stale (exit 1).
test/test_params_spec.py checks the committed files are current.

Values are written so that rcl (param_yaml) and a YAML 1.1 reader (PyYAML) read the
same: doubles with a point and a signed exponent (``5.0e-04``), strings quoted where a
plain scalar would be read as something else (``'y'``, ``''``).
"""
from __future__ import annotations

import argparse
from pathlib import Path
import re
import sys
import textwrap
from typing import Any

import yaml

from . import param_yaml
from .params_spec import LIVE, Param, PARAMS, READ_ONLY

ROOT = Path(__file__).resolve().parents[1]
YAML_PATH = Path('config') / 'redundant_imu_fdi.yaml'
TABLES = (Path('README.md'), Path('docs') / 'architecture.md')
BEGIN = ('<!-- parameters: generated from redundant_imu_fdi/params_spec.py by `make params`'
         ' (do not edit here) -->')
END = '<!-- end of parameters -->'
WIDTH = 92
_PLAIN = re.compile(r'[A-Za-z0-9_/~.\-]+\Z')

HEADER = """\
# Parameters of the redundant_imu_fdi node (every value here is the default).
# Generated from redundant_imu_fdi/params_spec.py by `make params`: edit the spec, not
# this file.
#   fdi_node --ros-args --params-file config/redundant_imu_fdi.yaml
# Units are SI: rad/s, s, Hz. "(1|m)": one value for all sensors or one per sensor;
# "(m)": one per sensor; "(3m)": three per sensor, row by row. "(live)": may be changed
# at runtime (ros2 param set), applied at once; "(read-only)": fixed at start. The others
# are structural: refused while active, staged while unconfigured or inactive and
# applied at the next configure.
/**:
  ros__parameters:
"""


# ------------------------------------------------------------------ values
def yaml_double(v: float) -> str:
    """Write a double so that both rcl and YAML 1.1 read it back exactly."""
    r = repr(float(v))
    if v == 0 or 1e-3 <= abs(v) < 1e6:
        return r if ('.' in r or 'e' in r) else r + '.0'
    for digits in range(1, 18):
        mantissa, exp = f'{v:.{digits}e}'.split('e')
        text = f'{mantissa.rstrip("0")}'
        text = (text + '0' if text.endswith('.') else text) + f'e{exp}'
        if float(text) == v:
            return text
    return r


def yaml_string(s: str) -> str:
    """Write a string plain where rcl and YAML 1.1 both read it back, else quoted."""
    if _PLAIN.match(s) and param_yaml.rcl_scalar(s) == s and yaml.safe_load(s) == s:
        return s
    return "'" + s.replace("'", "''") + "'"


def yaml_value(p: Param, value: Any) -> str:
    if isinstance(value, list):
        return '[' + ', '.join(yaml_value(p, v) for v in value) + ']'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if p.element == 'double':
        return yaml_double(value)
    if p.element == 'int':
        return str(value)
    return yaml_string(value)


def _marks(p: Param) -> tuple[str, str]:
    size = f'({p.size}) ' if p.per else ''
    change = {LIVE: ' (live)', READ_ONLY: ' (read-only)'}.get(p.change, '')
    return size, change


def _sentence(text: str) -> str:
    text = text[0].upper() + text[1:]
    return text if text.endswith('.') else text + '.'


def yaml_comment(p: Param) -> list[str]:
    """Return the comment lines above a parameter: description, unit, range, details."""
    size, change = _marks(p)
    unit = f' [{p.unit}]' if p.unit and p.unit != '1' else ''
    text = size + _sentence(f'{p.description}{unit}{change}')
    if p.choices and not all(c in p.description for c in p.choices):
        text += f' One of: {", ".join(p.choices)}.'
    if p.range:
        text += ' ' + _sentence(p.range_text())
    if p.details:
        text += ' ' + _sentence(p.details)
    return textwrap.wrap(text, WIDTH - 6, break_on_hyphens=False)


def parameter_file() -> str:
    """config/redundant_imu_fdi.yaml: every parameter with its default, commented."""
    out = [HEADER]
    group = None
    for p in PARAMS:
        if p.group != group:
            group = p.group
            if out[-1] != HEADER:
                out.append('\n')
            out.append(f'    # --- {group} '.ljust(WIDTH, '-') + '\n')
        out.extend(f'    # {line}\n' for line in yaml_comment(p))
        if p.is_array and not p.default:  # rcl cannot type an empty list
            example = p.example or '[...]'
            out.append(f'    # {p.name}: {example}\n')
        elif p.width == 3:
            lead = f'    {p.name}: ['
            rows = [', '.join(yaml_double(v) for v in p.default[i:i + 3])
                    for i in range(0, len(p.default), 3)]
            out.append(lead + (',\n' + ' ' * len(lead)).join(rows) + ']\n')
        else:
            out.append(f'    {p.name}: {yaml_value(p, p.default)}\n')
    return ''.join(out)


# ------------------------------------------------------------------ tables
def _cell(text: str) -> str:
    """Escape a table cell: | and <name> (not to be read as an HTML tag)."""
    return text.replace('|', r'\|').replace('<', '&lt;').replace('>', '&gt;')


def _default_text(p: Param) -> str:
    if p.shown:
        return p.shown
    values = p.default if p.is_array else [p.default]
    shown = [('true' if v else 'false') if isinstance(v, bool) else
             f'{v:.6g}' if isinstance(v, float) else f'"{v}"' if v == '' else str(v)
             for v in values]
    if p.is_array and not values:
        return '[]'
    return ', '.join(shown) if len(shown) <= 3 else f'{shown[0]} .. {shown[-1]}'


def _type_text(p: Param) -> str:
    if p.width == 3:
        return f'{p.element}[{p.size}]'
    return f'{p.type} ({p.size})' if p.per else p.type


def _range_text(p: Param) -> str:
    if p.choices:
        return ', '.join(p.choices)
    return p.range


def table() -> str:
    """Return the Markdown table of every parameter."""
    rows = ['| parameter | type | default | unit | range / choices | changes | meaning |',
            '|---|---|---|---|---|---|---|']
    for p in PARAMS:
        change = {LIVE: 'live', READ_ONLY: 'read-only'}.get(p.change, 'structural')
        meaning = p.description + (f' ({p.note})' if p.note else '')
        unit = '' if p.unit == '1' else p.unit
        cells = (f'`{p.name}`', _type_text(p), _default_text(p), unit, _range_text(p), change,
                 meaning)
        rows.append('| ' + ' | '.join(_cell(c) for c in cells) + ' |')
    return '\n'.join(rows) + '\n'


def with_table(text: str, path: Path | str = '') -> str:
    """Return ``text`` with the table between the markers replaced by the current one."""
    start, end = text.find(BEGIN), text.find(END)
    if start < 0 or end < start:
        raise ValueError(f'{path}: no parameter table markers ({BEGIN} ... {END})')
    return text[:start + len(BEGIN)] + '\n' + table() + text[end:]


def generated(root: Path = ROOT) -> dict[Path, str]:
    """Return path -> the text it should have."""
    out = {root / YAML_PATH: parameter_file()}
    for rel in TABLES:
        path = root / rel
        out[path] = with_table(path.read_text(encoding='utf-8'), path)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='python -m redundant_imu_fdi.params_docs',
                                 description=__doc__.strip().splitlines()[0])
    ap.add_argument('--root', type=Path, default=ROOT,
                    help='the source tree (default: %(default)s)')
    ap.add_argument('--check', action='store_true', help='only report stale files (exit 1)')
    args = ap.parse_args(argv)
    stale = []
    for path, text in generated(args.root).items():
        current = path.read_text(encoding='utf-8') if path.exists() else None
        if current != text:
            stale.append(path)
            if not args.check:
                path.write_text(text, encoding='utf-8')
    for path in stale:
        print(f'{"stale" if args.check else "written"}: {path}')
    return 1 if stale and args.check else 0


if __name__ == '__main__':
    sys.exit(main())
