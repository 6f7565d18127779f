"""
The node's ``--params-file`` arguments: checked before rcl reads them, and which apply to it.

rcl parses every parameter file in ``rclpy.init``; a missing file, a file that is not YAML
or a list that mixes a bare ``y`` (a bool to ROS) with strings ends there in an RCLError and
a 13-line traceback. :func:`check_file` finds those first and says what is wrong in one
line naming the file; :func:`rcl_one_line` shortens whatever rcl still refuses.

A file whose sections name another node is valid ROS and applies nothing:
:func:`applied_sections` tells the node which of its files' sections match its fully
qualified name, by rcl's rule (a leading ``/`` is implied, ``/**`` matches any namespace
path and ``/*`` one segment), so configure can say where its parameters came from and warn
about a file that gave it nothing.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
import re

import yaml

#: the plain (unquoted) scalars rcl's YAML parser reads as bools
RCL_BOOLS = frozenset(
    'y Y yes Yes YES true True TRUE on On ON n N no No NO false False FALSE off Off OFF'.split())
PARAMS_KEY = 'ros__parameters'


class ParamFileError(ValueError):
    """A parameter file rcl would refuse; the text names the file and the problem."""

    def __init__(self, path: str, problem: str) -> None:
        super().__init__(f'parameter file {path}: {problem}')
        self.path = path
        self.problem = problem


def ros_arguments(argv: Sequence[str]) -> list[str]:
    """Return the arguments inside ``--ros-args ... [--]`` (every such section)."""
    out: list[str] = []
    inside = False
    for arg in argv:
        if arg == '--ros-args':
            inside = True
        elif arg == '--':
            inside = False
        elif inside:
            out.append(arg)
    return out


def params_files(argv: Sequence[str]) -> list[str]:
    """Return the ``--params-file FILE`` paths of ``argv``, in order."""
    args = ros_arguments(argv)
    return [args[i + 1] for i, a in enumerate(args[:-1]) if a == '--params-file']


def cli_parameters(argv: Sequence[str]) -> list[str]:
    """Return the names set by ``-p NAME:=VALUE`` / ``--param`` in ``argv``."""
    args = ros_arguments(argv)
    return [args[i + 1].split(':=', 1)[0] for i, a in enumerate(args[:-1])
            if a in ('-p', '--param') and ':=' in args[i + 1]]


def _kind(node: yaml.ScalarNode) -> str:
    """Return the type rcl's parser gives a scalar: bool, int, double or string."""
    if node.style:  # quoted
        return 'string'
    text = node.value
    if text in RCL_BOOLS:
        return 'bool'
    if re.fullmatch(r'[-+]?\d+', text):
        return 'int'
    try:
        float(text)
    except ValueError:
        return 'string'
    return 'double'


def _check_lists(node: yaml.Node, where: str, path: str) -> None:
    """Refuse a list of ros__parameters that mixes bare bools with strings (rcl would)."""
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            _check_lists(value, f'{where}.{key.value}' if where else str(key.value), path)
    elif isinstance(node, yaml.SequenceNode):
        scalars = [n for n in node.value if isinstance(n, yaml.ScalarNode)]
        kinds = {_kind(n) for n in scalars}
        if {'bool', 'string'} <= kinds:
            bare = next(n for n in scalars if _kind(n) == 'bool')
            raise ParamFileError(path, (
                f'{where}: a list of strings with a bare {bare.value} at line '
                f'{bare.start_mark.line + 1}, which ROS reads as a bool: quote it '
                f"('{bare.value}')"))


def check_file(path: str) -> None:
    """Raise ParamFileError if ``path`` is missing, unreadable, not YAML, not a parameter file."""
    try:
        text = Path(path).read_text(encoding='utf-8')
    except FileNotFoundError:
        raise ParamFileError(path, 'no such file') from None
    except (OSError, UnicodeDecodeError) as e:
        raise ParamFileError(path, f"cannot read it ({' '.join(str(e).split())})") from None
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as e:
        mark = getattr(e, 'problem_mark', None)
        at = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = getattr(e, 'problem', None) or type(e).__name__
        raise ParamFileError(path, f'not YAML ({problem}{at})') from None
    if root is None:
        return  # an empty file: rcl's to judge
    if not isinstance(root, yaml.MappingNode):
        raise ParamFileError(path, 'not a parameter file (expected NODE_NAME: {ros__parameters: '
                                   '{NAME: VALUE}} at the top)')
    _walk_sections(root, '', path)


def _walk_sections(node: yaml.MappingNode, prefix: str, path: str) -> None:
    for key, value in node.value:
        name = f'{prefix}/{key.value}' if prefix else str(key.value)
        if key.value == PARAMS_KEY:
            if not isinstance(value, yaml.MappingNode):
                raise ParamFileError(path, f'{prefix}: {PARAMS_KEY} is not a mapping of '
                                           'NAME: VALUE')
            _check_lists(value, '', path)
        elif isinstance(value, yaml.MappingNode):
            _walk_sections(value, name, path)
        else:
            raise ParamFileError(path, (
                f'{name}: a value outside {PARAMS_KEY} (line {key.start_mark.line + 1}; expected '
                f'NODE_NAME: {{{PARAMS_KEY}: {{NAME: VALUE}}}})'))


def sections(path: str) -> list[str]:
    """Return the node names of the sections of a parameter file (nested namespaces: a/b)."""
    try:
        doc = yaml.safe_load(Path(path).read_text(encoding='utf-8'))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return []
    out: list[str] = []

    def walk(mapping: dict, prefix: str) -> None:
        for key, value in mapping.items():
            if key == PARAMS_KEY:
                out.append(prefix)
            elif isinstance(value, dict):
                walk(value, f'{prefix}/{key}' if prefix else str(key))
    if isinstance(doc, dict):
        walk(doc, '')
    return out


def matches(section: str, fqn: str) -> bool:
    """Return whether a section's node name applies to the node ``fqn`` (rcl's wildcards)."""
    name = section if section.startswith('/') else '/' + section
    pattern = re.escape(name).replace(r'/\*\*', r'(/\w+)*').replace(r'/\*', r'(/\w+)')
    return re.fullmatch(pattern, fqn) is not None


def applied_sections(fqn: str, files: Sequence[str]) -> list[tuple[str, list[str]]]:
    """Return, per file, the sections that apply to ``fqn`` (an empty list: none does)."""
    return [(f, [s for s in sections(f) if matches(s, fqn)]) for f in files]


def rcl_one_line(err: BaseException) -> str:
    """Return rcl's error text on one line, without its C source locations."""
    text = ' '.join(str(err).split())
    text = re.sub(r', at [^,]*\.c:\d+', '', text)
    return text.replace('failed to initialize rcl: ', '')


def sources_report(fqn: str, argv: Sequence[str] | None,
                   n_overrides: int) -> list[tuple[str, str]]:
    """
    Return the configure report, ``[(level, text)]``: which files and ``-p`` gave ``fqn``'s values.

    INFO: the sections that applied, from which files; WARN: a file with none for ``fqn``.
    ROS applies a file's sections for other node names to nothing, silently: a node that
    monitors safety says which name it looked for. ``argv`` None (a node built in-process
    without its arguments): only the count of ``n_overrides``.
    """
    if argv is None:
        return [('info', f'parameters for {fqn}: {n_overrides} given (the process arguments '
                         'were not passed to FdiNode)')]
    files = params_files(argv)
    applied = applied_sections(fqn, files)
    used = [f"{f} ({', '.join(s)})" for f, s in applied if s]
    cli = cli_parameters(argv)
    parts = ([f"from {'; '.join(used)}"] if used else []) + (
        [f"-p {', '.join(cli)}"] if cli else [])
    report = [('info', f"parameters for {fqn}: {', '.join(parts) or 'defaults'}"
                       + ('' if files else ' (no --params-file)'))]
    for f, s in applied:
        if not s:
            found = ', '.join(sections(f)) or 'none'
            report.append(('warning', f'--params-file {f} has no section for {fqn} (its '
                                      f'sections: {found}; none is /**): none of its '
                                      'parameters apply to this node'))
    return report
