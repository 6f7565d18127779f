"""
The test layers of conftest.py: what makes a test dds, the slow list, the unit layer's guard.

The layer of every collected test is given at collection (conftest.layer); these tests check the
rules on functions made here and that the slow list names tests that exist.
"""
from __future__ import annotations

import ast
from pathlib import Path

import conftest
import pytest
import ros_helpers

TEST_DIR = Path(__file__).resolve().parent


def _plain_helper():
    return sum(range(3))


def _imports_rclpy():
    import rclpy  # noqa: F401


class _Driver:
    def start(self):
        _imports_rclpy()


def _through_a_class():
    return _Driver().start()


def _names_the_fixture(ros_node):
    return ros_node


@pytest.mark.parametrize('fn, dds', [
    (_plain_helper, False),
    (_imports_rclpy, True),
    (_through_a_class, True),
    (_names_the_fixture, True),
])
def test_what_reaches_dds(fn, dds):
    assert conftest._reaches_dds(fn, set()) is dds


def test_a_call_of_an_entry_by_its_imported_name_is_dds():
    g = {'ensure_rclpy': ros_helpers.ensure_rclpy}
    code = compile('def f():\n    ensure_rclpy()\n', 'made_here', 'exec')
    exec(code, g)  # a function whose globals hold the entry
    assert conftest._reaches_dds(g['f'], set())


def test_every_slow_serial_and_worker_entry_names_a_module_and_test_that_exist():
    for key in {**conftest.SLOW, **conftest.SERIAL, **conftest.ON_WORKERS}:
        module, _, test = key.partition('::')
        path = TEST_DIR / module
        assert path.is_file(), key
        if test:
            name = test.split('[', 1)[0]
            defs = {n.name for n in ast.walk(ast.parse(path.read_text()))
                    if isinstance(n, ast.FunctionDef)}
            assert name in defs, key


def test_this_test_is_unit_and_may_not_start_rclpy(request):
    """It names the entries as attributes of ros_helpers: the classification does not follow."""
    assert request.node.get_closest_marker('unit')
    assert conftest.DDS_ENTRIES == (
        ros_helpers.ensure_rclpy, ros_helpers.start_process, ros_helpers.ros_env)
    assert ros_helpers.UNIT_TEST == request.node.nodeid
    with pytest.raises(RuntimeError, match='classified it unit'):
        ros_helpers.ensure_rclpy()
    with pytest.raises(RuntimeError, match='starts fdi_node'):
        ros_helpers.start_process(['fdi_node'])
    with pytest.raises(RuntimeError, match='makes a ROS process environment'):
        ros_helpers.ros_env()


class _Item:
    def __init__(self, module: str):
        self.fspath = TEST_DIR / module


def test_the_modules_of_the_slow_list_start_first_in_its_order():
    """--dist loadfile hands modules out in collection order: the long ones go first."""
    slow = list(dict.fromkeys(k.split('::')[0] for k in conftest.SLOW))
    names = ['test_a.py', slow[-1], 'test_b.py', slow[0], slow[1]]
    ordered = sorted((_Item(n) for n in names), key=conftest.start_order)
    assert [i.fspath.name for i in ordered] == [slow[0], slow[1], slow[-1],
                                                'test_a.py', 'test_b.py']
