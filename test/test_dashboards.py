"""
The shipped dashboards name only what the node publishes.

config/foxglove_layout.json and config/plotjuggler_layout.xml are parsed as the tools
read them; every topic and field path they name is resolved, with the message
definitions stored in the bag, in every message of its topic in the fdi.mcap of a replay
of bags/bias_fault.mcap (the names are the live node's too: the last tests check it).
config/diagnostic_aggregator.yaml is parsed and its GenericAnalyzer matchers are applied,
as diagnostic_aggregator applies them, to the status names of that replay's /diagnostics.
"""
from __future__ import annotations

import json
from pathlib import Path
import re
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from redundant_imu_fdi.cli.main import main
from redundant_imu_fdi.cli.replay import OUTPUT_TOPICS
from redundant_imu_fdi.ros.diagnostics import PREFIX
from rosbags.highlevel import AnyReader
import yaml

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'
FOXGLOVE = CONFIG / 'foxglove_layout.json'
PLOTJUGGLER = CONFIG / 'plotjuggler_layout.xml'
AGGREGATOR = CONFIG / 'diagnostic_aggregator.yaml'


@pytest.fixture(scope='module')
def bag(tmp_path_factory) -> dict[str, list]:
    """Map each output topic to its messages in a replay's fdi.mcap (the bag's definitions)."""
    out = tmp_path_factory.mktemp('dash')
    assert main(['replay', str(ROOT / 'bags' / 'bias_fault.mcap'), '--out', str(out),
                 '--no-plots']) == 0
    with AnyReader([out / 'fdi.mcap']) as reader:  # types from the bag's own msgdefs
        assert all(c.msgdef.data for c in reader.connections)
        outputs = [c for c in reader.connections if c.topic in OUTPUT_TOPICS]
        messages: dict[str, list] = {c.topic: [] for c in outputs}
        for conn, _, raw in reader.messages(connections=outputs):
            messages[conn.topic].append(reader.deserialize(raw, conn.msgtype))
    return messages


# ----------------------------------------------------------------- path resolution
class PathError(AssertionError):
    pass


_FOX_STEP = re.compile(r'\.(\w+)|\[(-?\d+|:)\]|\{(\w+)==("[^"]*"|-?[\d.]+)\}')


def foxglove_steps(path: str) -> tuple[str, list]:
    """Split a Foxglove message path: ``/topic.a[2]{k=="v"}.b`` -> topic and steps."""
    m = re.match(r'(/[^.\[{]*)', path)
    if not m:
        raise PathError(f'{path}: no topic')
    topic, rest, steps = m.group(1), path[m.end():], []
    while rest:
        s = _FOX_STEP.match(rest)
        if not s:
            raise PathError(f'{path}: cannot parse {rest!r}')
        field, index, key, value = s.groups()
        if field:
            steps.append(('field', field))
        elif index == ':':
            steps.append(('all',))
        elif index is not None:
            steps.append(('index', int(index)))
        else:
            steps.append(('filter', key, json.loads(value)))
        rest = rest[s.end():]
    return topic, steps


def plotjuggler_steps(name: str, topics) -> tuple[str, list]:
    """Split a PlotJuggler series name: ``/topic/a/b[2]`` -> the longest known topic, steps."""
    topic = max((t for t in topics if name == t or name.startswith(t + '/')), key=len,
                default=None)
    if topic is None:
        raise PathError(f'{name}: no topic of the bag is a prefix')
    steps = []
    for part in filter(None, name[len(topic):].split('/')):
        m = re.fullmatch(r'(\w+)((?:\[\d+\])*)', part)
        if not m:
            raise PathError(f'{name}: cannot parse {part!r}')
        steps.append(('field', m.group(1)))
        steps += [('index', int(i)) for i in re.findall(r'\[(\d+)\]', m.group(2))]
    return topic, steps


def evaluate(msg, steps) -> list:
    """Return the values ``steps`` select in ``msg`` (a filter or [:] may give several)."""
    values = [msg]
    for step in steps:
        nxt = []
        for v in values:
            if step[0] == 'field':
                if not hasattr(v, '__dataclass_fields__') or step[1] not in v.__dataclass_fields__:
                    raise PathError(f'no field {step[1]!r} in {type(v).__name__}')
                nxt.append(getattr(v, step[1]))
            elif step[0] == 'index':
                if not 0 <= step[1] < len(v):
                    raise PathError(f'index {step[1]} out of range (length {len(v)})')
                nxt.append(v[step[1]])
            elif step[0] == 'all':
                nxt.extend(v)
            elif getattr(v, step[1]) == step[2]:  # filter
                nxt.append(v)
        values = nxt
    return values


def _scalar(v) -> bool:
    return isinstance(v, (bool, int, float, str, np.number, np.bool_))


def _numeric(v) -> bool:
    return isinstance(v, (bool, int, float, np.number, np.bool_))


def check(bag, topic: str, steps, path: str, numeric: bool) -> None:
    """Raise PathError unless ``path`` gives a value in every message of ``topic``."""
    if topic not in bag:
        raise PathError(f'{path}: topic {topic} is not in fdi.mcap')
    if not bag[topic]:
        raise PathError(f'{path}: no message on {topic}')
    for k, msg in enumerate(bag[topic]):
        try:
            values = evaluate(msg, steps)
        except PathError as e:
            raise PathError(f'{path}: message {k}: {e}') from None
        if not values:
            raise PathError(f'{path}: message {k}: selects nothing')
        if steps and not all((_numeric if numeric else _scalar)(v) for v in values):
            raise PathError(f"{path}: message {k}: not a {'number' if numeric else 'scalar'}")


# ------------------------------------------------------------------------ Foxglove
def foxglove_paths(layout: dict) -> list[tuple[str, str, bool]]:
    """(panel id, message path, must be numeric) for every path a panel names."""
    out = []
    for pid, cfg in layout['configById'].items():
        kind = pid.split('!')[0]
        for p in cfg.get('paths', []):
            out.append((pid, p['value'], kind == 'Plot'))
        for key in ('topicPath', 'topicToRender'):
            if key in cfg:
                out.append((pid, cfg[key], False))
    return out


def _mosaic_leaves(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert node['direction'] in ('row', 'column')
    return _mosaic_leaves(node['first']) + _mosaic_leaves(node['second'])


def test_foxglove_layout_is_a_layout_of_known_panels():
    layout = json.loads(FOXGLOVE.read_text(encoding='utf-8'))
    keys = {'configById', 'layout', 'globalVariables', 'userNodes', 'playbackConfig'}
    assert keys <= set(layout)
    leaves = _mosaic_leaves(layout['layout'])
    assert sorted(leaves) == sorted(layout['configById']), 'panels placed = panels configured'
    kinds = {pid.split('!')[0] for pid in leaves}
    assert {'DiagnosticSummary', 'DiagnosticStatusPanel', 'Plot', 'StateTransitions',
            'RawMessages'} == kinds


def test_every_foxglove_path_exists_in_a_replays_fdi_mcap(bag):
    layout = json.loads(FOXGLOVE.read_text(encoding='utf-8'))
    paths = foxglove_paths(layout)
    assert len(paths) > 40
    for pid, path, numeric in paths:
        topic, steps = foxglove_steps(path)
        check(bag, topic, steps, f'{pid}: {path}', numeric)


def test_foxglove_plots_every_statistic_against_b_and_the_fused_rate():
    layout = json.loads(FOXGLOVE.read_text(encoding='utf-8'))
    plotted = {p['value'] for pid, c in layout['configById'].items() if pid.startswith('Plot!')
               for p in c['paths']}
    health = '/redundant_imu_fdi/health'
    for field in ('llr', 'parity', 'modified_parity', 'controlled_parity'):
        assert {f'{health}.{field}[{i}]' for i in range(6)} <= plotted, field
    assert f'{health}.threshold' in plotted
    assert {f'/redundant_imu_fdi/fused_imu.angular_velocity.{a}' for a in 'xyz'} <= plotted


def test_foxglove_diagnostics_panel_selects_a_status_the_node_publishes(bag):
    layout = json.loads(FOXGLOVE.read_text(encoding='utf-8'))
    panel = layout['configById']['DiagnosticStatusPanel!fdi']
    published = {(s.hardware_id, s.name) for arr in bag['/diagnostics'] for s in arr.status}
    assert (panel['selectedHardwareId'], panel['selectedName']) in published


@pytest.mark.parametrize('path', [
    '/redundant_imu_fdi/health.llr[6]',                          # 6 sensors: no 7th
    '/redundant_imu_fdi/health.llr_max',                         # no such field
    '/diagnostics.status[:]{name=="redundant_imu_fdi: gyro_9"}.level',  # no such status
    '/redundant_imu_fdi/fused.angular_velocity.x',               # no such topic
    '/redundant_imu_fdi/health.names',                           # an array, not a number
])
def test_the_foxglove_check_refuses_a_path_the_bag_lacks(bag, path):
    topic, steps = foxglove_steps(path)
    with pytest.raises(PathError):
        check(bag, topic, steps, path, numeric=True)


# --------------------------------------------------------------------- PlotJuggler
def _splitter_ok(el) -> None:
    if el.tag == 'DockSplitter':
        children = [c for c in el if c.tag in ('DockSplitter', 'DockArea')]
        assert int(el.get('count')) == len(children) == len(el.get('sizes').split(';'))
    for c in el:
        _splitter_ok(c)


def test_every_plotjuggler_curve_and_topic_exists_in_a_replays_fdi_mcap(bag):
    root = ET.parse(PLOTJUGGLER).getroot()
    assert root.tag == 'root' and root.find('tabbed_widget') is not None
    _splitter_ok(root)
    curves = [c.get('name') for c in root.iter('curve')]
    assert len(set(curves)) == len(curves)
    health = '/redundant_imu_fdi/health'
    for field in ('llr', 'parity', 'modified_parity', 'controlled_parity', 'active'):
        assert {f'{health}/{field}[{i}]' for i in range(6)} <= set(curves), field
    assert {f'{health}/threshold', '/redundant_imu_fdi/isolation_events/sensor_index'} \
        | {f'/redundant_imu_fdi/fused_imu/angular_velocity/{a}' for a in 'xyz'} <= set(curves)
    for name in curves:
        topic, steps = plotjuggler_steps(name, bag)
        check(bag, topic, steps, name, numeric=True)
    selected = root.find("Plugins/plugin[@ID='ROS2 Topic Subscriber']/selected_topics")
    topics = selected.get('value').split(';')
    assert set(topics) == {plotjuggler_steps(n, bag)[0] for n in curves}
    assert set(topics) <= set(bag)


def test_the_plotjuggler_check_refuses_a_name_the_bag_lacks(bag):
    for name in ('/redundant_imu_fdi/health/llr[6]', '/redundant_imu_fdi/health/llr',
                 '/redundant_imu_fdi/fused_imu/angular_velocity/w', '/nowhere/x'):
        with pytest.raises(PathError):
            topic, steps = plotjuggler_steps(name, bag)
            check(bag, topic, steps, name, numeric=True)


# -------------------------------------------------- the node's names, the generator
def test_layout_topics_are_the_live_nodes_and_the_replays_topics():
    from redundant_imu_fdi.ros.fdi_node import NODE_NAME

    node_topics = {
        f'/{NODE_NAME}/{t}' for t in ('health', 'fused_imu', 'isolation_events', 'calibration')
    }
    node_topics.add('/diagnostics')
    assert node_topics == set(OUTPUT_TOPICS)
    layout = json.loads(FOXGLOVE.read_text(encoding='utf-8'))
    named = {foxglove_steps(p)[0] for _, p, _ in foxglove_paths(layout)}
    root = ET.parse(PLOTJUGGLER).getroot()
    named |= {plotjuggler_steps(c.get('name'), node_topics)[0] for c in root.iter('curve')}
    assert named == node_topics


def test_committed_layouts_are_what_the_script_writes(tmp_path):
    subprocess.run([sys.executable, str(ROOT / 'scripts' / 'make_dashboards.py'), str(tmp_path)],
                   check=True, capture_output=True, cwd=ROOT)
    for f in (FOXGLOVE, PLOTJUGGLER):
        assert (tmp_path / f.name).read_text(encoding='utf-8') == f.read_text(encoding='utf-8'), \
            f'{f.name}: run python scripts/make_dashboards.py config'


# -------------------------------------------------------------- diagnostic_aggregator
def generic_analyzers(node: dict, path: str = '') -> dict[str, dict]:
    """Analyzer path -> GenericAnalyzer parameters, through AnalyzerGroups."""
    out = {}
    for name, a in node.items():
        if not isinstance(a, dict):
            continue
        assert 'type' in a and 'path' in a, f'{name}: an analyzer needs type and path'
        here = f"{path}/{a['path']}"
        if a['type'] == 'diagnostic_aggregator/AnalyzerGroup':
            out.update(generic_analyzers(a['analyzers'], here))
        else:
            assert a['type'] == 'diagnostic_aggregator/GenericAnalyzer', a['type']
            matchers = ('startswith', 'name', 'contains', 'expected', 'regex')
            assert any(a.get(k) for k in matchers), f'{name}: no matcher (aggregator refuses it)'
            out[here] = a
    return out


def matches(analyzer: dict, name: str) -> bool:
    """GenericAnalyzer::match: regex (whole name), expected, name, startswith, contains."""
    return (any(re.fullmatch(r, name) for r in analyzer.get('regex', []))
            or name in analyzer.get('expected', []) or name in analyzer.get('name', [])
            or any(name.startswith(s) for s in analyzer.get('startswith', []))
            or any(s in name for s in analyzer.get('contains', [])))


def _analyzers() -> dict[str, dict]:
    doc = yaml.safe_load(AGGREGATOR.read_text(encoding='utf-8'))
    params = doc['analyzers']['ros__parameters']
    assert isinstance(params['path'], str)
    return generic_analyzers({k: v for k, v in params.items() if k != 'path'})


def test_aggregator_matches_each_status_of_the_node_exactly_once(bag):
    analyzers = _analyzers()
    names = {s.name for arr in bag['/diagnostics'] for s in arr.status}
    devices = {f'{PREFIX}: device /gyros/gyro_{i}' for i in range(1, 7)}  # one topic each
    assert (
        names == {f'{PREFIX}: gyro_{i}' for i in range(1, 7)} | {f'{PREFIX}: gyro set'} | devices
    )
    by = {name: [p for p, a in analyzers.items() if matches(a, name)] for name in names}
    assert by[f'{PREFIX}: gyro set'] == ['/Redundant IMU FDI/Gyro set']
    for i in range(1, 7):
        assert by[f'{PREFIX}: gyro_{i}'] == ['/Redundant IMU FDI/Gyros']
    for name in devices:
        assert by[name] == ['/Redundant IMU FDI/Devices']


@pytest.mark.parametrize('device', ['imu_left', 'mimu4444 0', 'gyro_rack'])
def test_aggregator_puts_device_statuses_in_devices(device):
    """Per-device statuses are named "<node name>: device <name>" (device_names)."""
    analyzers = _analyzers()
    name = f'{PREFIX}: device {device}'
    assert [p for p, a in analyzers.items() if matches(a, name)] == ['/Redundant IMU FDI/Devices']


def test_aggregator_groups_the_accel_set_once():
    """With accelerometers the node adds "<node name>: accel set"."""
    analyzers = _analyzers()
    name = f'{PREFIX}: accel set'
    assert [p for p, a in analyzers.items() if matches(a, name)] == [
        '/Redundant IMU FDI/Accelerometer set'
    ]
    assert not any(matches(a, 'other_fdi: accel set') for a in analyzers.values())


def test_aggregator_leaves_other_nodes_statuses_alone():
    analyzers = _analyzers()
    for name in ('fdi_relay: gyro_1', 'other_fdi: gyro set', 'redundant_imu_fdi_2: gyro_1'):
        assert not any(matches(a, name) for a in analyzers.values()), name
