"""
launch/redundant_imu_fdi.launch.py: the lifecycle node it starts and the transitions it wires.

The launch description is loaded for real when launch and launch_ros are installed (a Jazzy
workspace); the pinned venv has neither, so the file is also read as Python source: the
LifecycleNode's package, executable, name and parameters, the launch arguments and their
defaults, and configure on process start, then activate once configuring reached inactive,
each under the ``autostart`` condition.
"""
from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

from lifecycle_msgs.msg import Transition
import pytest
from redundant_imu_fdi.params_spec import PARAMS
from redundant_imu_fdi.ros.names import NODE_NAME
from script_loader import load_script

LAUNCH = Path(__file__).resolve().parents[1] / 'launch' / 'redundant_imu_fdi.launch.py'
PACKAGE = 'redundant_imu_fdi'
EXECUTABLE = 'fdi_node'  # setup.py's console script


def _tree() -> ast.Module:
    source = LAUNCH.read_text()
    compile(source, str(LAUNCH), 'exec')  # a syntax error fails here with its line
    return ast.parse(source)


def _calls(tree: ast.AST, name: str) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, 'id', getattr(n.func, 'attr', None)) == name]


def _kw(call: ast.Call) -> dict[str, ast.expr]:
    return {k.arg: k.value for k in call.keywords}


def _const(node: ast.expr):
    return ast.literal_eval(node)


def _assigned(tree: ast.AST) -> dict[str, ast.expr]:
    return {t.id: n.value for n in ast.walk(tree) if isinstance(n, ast.Assign)
            for t in n.targets if isinstance(t, ast.Name)}


def _transition(call: ast.Call) -> int:
    """Transition id of an EmitEvent(event=ChangeState(..., transition_id=Transition.X))."""
    (change,) = _calls(call, 'ChangeState')
    tid = _kw(change)['transition_id']
    assert isinstance(tid, ast.Attribute) and tid.value.id == 'Transition', ast.dump(tid)
    return getattr(Transition, tid.attr)


def test_source_starts_the_fdi_node_unconfigured_with_the_params_file():
    tree = _tree()
    (gen,) = [n for n in tree.body if isinstance(n, ast.FunctionDef)
              and n.name == 'generate_launch_description']
    (node,) = _calls(gen, 'LifecycleNode')
    kw = _kw(node)
    assert {k: _const(kw[k]) for k in ('package', 'executable', 'name')} == {
        'package': PACKAGE, 'executable': EXECUTABLE, 'name': NODE_NAME}
    params = kw['parameters']
    assert isinstance(params, ast.List) and len(params.elts) == 2
    first, override = params.elts
    # the file of the params_file argument, then the node's own autostart off
    assert isinstance(first, ast.Name)
    (config,) = _calls(_assigned(gen)[first.id], 'LaunchConfiguration')
    assert _const(config.args[0]) == 'params_file'
    assert _const(override) == {'autostart': False}
    assert set(_const(override)) <= {p.name for p in PARAMS}
    declared = {_const(c.args[0]): _kw(c) for c in _calls(gen, 'DeclareLaunchArgument')}
    assert set(declared) == {'params_file', 'autostart'}
    assert _const(declared['autostart']['default_value']) == 'true'
    default = declared['params_file']['default_value']
    assert isinstance(default, ast.Name)  # the package's config/redundant_imu_fdi.yaml
    assert 'redundant_imu_fdi.yaml' in ast.dump(_assigned(gen)[default.id])


def test_source_configures_on_start_and_activates_after_configuring_if_autostart():
    gen = _tree()
    handlers = _calls(gen, 'RegisterEventHandler')
    assert len(handlers) == 2
    by_kind = {}
    for h in handlers:
        (cond,) = _calls(h, 'IfCondition')
        (arg,) = cond.args
        assert isinstance(arg, ast.Name)
        (config,) = _calls(_assigned(gen)[arg.id], 'LaunchConfiguration')
        assert _const(config.args[0]) == 'autostart'
        (on,) = _calls(h, 'OnProcessStart') + _calls(h, 'OnStateTransition')
        (emit,) = _calls(on, 'EmitEvent')
        by_kind[on.func.id] = (_kw(on), _transition(emit))
    start_kw, start_transition = by_kind['OnProcessStart']
    assert start_kw['target_action'].id == 'node'
    assert start_transition == Transition.TRANSITION_CONFIGURE
    state_kw, state_transition = by_kind['OnStateTransition']
    assert state_kw['target_lifecycle_node'].id == 'node'
    assert (_const(state_kw['start_state']), _const(state_kw['goal_state'])) == (
        'configuring', 'inactive')
    assert state_transition == Transition.TRANSITION_ACTIVATE
    (ret,) = [n for n in ast.walk(gen) if isinstance(n, ast.Return)]
    (desc,) = _calls(ret, 'LaunchDescription')
    names = [e.id for e in desc.args[0].elts if isinstance(e, ast.Name)]
    assert names == ['node', 'configure', 'activate']


def _launch_installed() -> bool:
    return all(importlib.util.find_spec(m) is not None and
               importlib.util.find_spec(m).origin is not None
               for m in ('launch', 'launch_ros'))


@pytest.mark.skipif(not _launch_installed(),
                    reason='launch / launch_ros not installed (the pinned venv has neither)')
def test_launch_description_loads_with_the_lifecycle_node_and_two_handlers():
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, RegisterEventHandler
    from launch_ros.actions import LifecycleNode

    module = load_script(LAUNCH, 'fdi_launch')
    desc = module.generate_launch_description()
    assert isinstance(desc, LaunchDescription)
    entities = desc.entities
    args = [e.name for e in entities if isinstance(e, DeclareLaunchArgument)]
    assert args == ['params_file', 'autostart']
    (node,) = [e for e in entities if isinstance(e, LifecycleNode)]
    assert node.node_package == PACKAGE and node.node_executable == EXECUTABLE
    assert sum(isinstance(e, RegisterEventHandler) for e in entities) == 2
