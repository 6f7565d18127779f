#!/usr/bin/env python3
"""
Write the dashboard layouts: ``python scripts/make_dashboards.py config``.

config/foxglove_layout.json (Foxglove Studio) and config/plotjuggler_layout.xml
(PlotJuggler) show the same things: each test statistic (llr) against the threshold B,
the raw, modified and controlled parity, the fused rate, which sensors are active, the
isolation events and, in Foxglove, the /diagnostics statuses. The topic names are the
node's (``/<namespace>/<node>/health`` ...), which are also the names in the fdi.mcap
that ``redundant-imu-fdi replay`` writes, so one layout serves both the live node and a
replay. test/test_dashboards.py checks every topic and field path against a replay.

For a node with another name, namespace or set of sensors, write layouts of its own:
``--node NAME --namespace /NS --sensors gyro_a,gyro_b,...`` (the defaults are the node's).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys
from typing import NamedTuple
from xml.sax.saxutils import quoteattr

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from redundant_imu_fdi.config import FdiConfig  # noqa: E402
from redundant_imu_fdi.ros.diagnostics import PREFIX  # noqa: E402

FOXGLOVE = 'foxglove_layout.json'
PLOTJUGGLER = 'plotjuggler_layout.xml'
#: matplotlib's tab10, the colours PlotJuggler also starts with
PALETTE = ('#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2',
           '#7f7f7f', '#bcbd22', '#17becf')
B_COLOR = '#000000'


class Series(NamedTuple):
    """One curve: ``fields`` inside ``topic``, e.g. ("llr", 2) for llr[2]."""

    topic: str
    fields: tuple[str | int, ...]
    label: str
    color: str


class Plot(NamedTuple):
    key: str
    title: str
    series: tuple[Series, ...]
    dots: bool = False  # events: one point per message, no line


def plots(ns: str, names: list[str]) -> list[Plot]:
    """Return the plots both layouts show, for the topics under ``ns`` (``/<node>``)."""
    health, fused, events = f'{ns}/health', f'{ns}/fused_imu', f'{ns}/isolation_events'

    def per_sensor(field: str) -> tuple[Series, ...]:
        return tuple(Series(health, (field, i), n, PALETTE[i % len(PALETTE)])
                     for i, n in enumerate(names))

    return [
        Plot('llr', 'Test statistic (LLR) against B',
             per_sensor('llr') + (Series(health, ('threshold',), 'B', B_COLOR),)),
        Plot('fused', 'Fused angular rate (rad/s)',
             tuple(Series(fused, ('angular_velocity', a), a, PALETTE[k])
                   for k, a in enumerate('xyz'))),
        Plot('parity', 'Raw parity p = V m (rad/s)', per_sensor('parity')),
        Plot('modified', 'Modified parity (rad/s)', per_sensor('modified_parity')),
        Plot('controlled', 'Controlled parity (rad/s)', per_sensor('controlled_parity')),
        Plot('active', 'Active sensors (1 = in use)', per_sensor('active')),
        Plot('events', 'Isolation events: sensor index (-1: not isolable)',
             (Series(events, ('sensor_index',), 'sensor_index', PALETTE[3]),), dots=True),
        Plot('event_llr', 'Isolation events: LLR and B at the decision',
             (Series(events, ('llr',), 'llr', PALETTE[0]),
              Series(events, ('threshold',), 'B', B_COLOR)), dots=True),
    ]


# ------------------------------------------------------------------------- Foxglove
def foxglove_path(s: Series) -> str:
    """Return the Foxglove message path: ``/topic.field.sub[2]``."""
    out = s.topic
    for f in s.fields:
        out += f'[{f}]' if isinstance(f, int) else f'.{f}'
    return out


def _split(direction: str, panels: list, sizes: list[float] | None = None):
    """Mosaic tree of ``panels`` side by side (row) or stacked (column)."""
    if len(panels) == 1:
        return panels[0]
    first_share = 100.0 / len(panels) if sizes is None else sizes[0]
    rest = None if sizes is None else [x * 100.0 / (100.0 - sizes[0]) for x in sizes[1:]]
    return {'first': panels[0], 'second': _split(direction, panels[1:], rest),
            'direction': direction, 'splitPercentage': round(first_share, 3)}


def foxglove_layout(ns: str, node: str, names: list[str]) -> dict:
    """Return a Foxglove Studio layout (File > Import layout) for the node's topics."""
    config: dict[str, dict] = {}
    by_key = {p.key: p for p in plots(ns, names)}
    for p in by_key.values():
        if p.key == 'active':
            continue  # booleans: a state-transition row each (below)
        config[f'Plot!{p.key}'] = {
            'foxglovePanelTitle': p.title,
            'paths': [{'value': foxglove_path(s), 'enabled': True, 'label': s.label,
                       'color': s.color, 'timestampMethod': 'receiveTime',
                       **({'showLine': False} if p.dots else {})} for s in p.series],
            'showXAxisLabels': True, 'showYAxisLabels': True, 'showLegend': True,
            'legendDisplay': 'floating', 'showPlotValuesInLegend': True, 'isSynced': True,
            'xAxisVal': 'timestamp', 'sidebarDimension': 240,
        }
    set_status = f'{node}: gyro set'
    states = [{'value': f'{ns}/health.mode', 'label': 'mode', 'timestampMethod': 'receiveTime'},
              {'value': f'/diagnostics.status[:]{{name=="{set_status}"}}.level',
               'label': 'gyro set level', 'timestampMethod': 'receiveTime'}]
    states += [{'value': f'/diagnostics.status[:]{{name=="{node}: {n}"}}.level',
                'label': f'{n} level', 'timestampMethod': 'receiveTime'} for n in names]
    states += [{'value': foxglove_path(s), 'label': f'{s.label} active',
                'timestampMethod': 'receiveTime'} for s in by_key['active'].series]
    config['StateTransitions!fdi'] = {'foxglovePanelTitle': 'Mode, diagnostic levels, active',
                                      'paths': states, 'isSynced': True}
    config['DiagnosticSummary!fdi'] = {'topicToRender': '/diagnostics', 'minLevel': 0,
                                       'pinnedIds': [], 'hardwareIdFilter': '',
                                       'sortByLevel': True}
    config['DiagnosticStatusPanel!fdi'] = {'topicToRender': '/diagnostics',
                                           'selectedHardwareId': node,
                                           'selectedName': set_status,
                                           'collapsedSections': []}
    config['RawMessages!events'] = {'foxglovePanelTitle': 'Isolation events',
                                    'topicPath': f'{ns}/isolation_events',
                                    'diffEnabled': False, 'diffMethod': 'custom',
                                    'diffTopicPath': '', 'showFullMessageForDiff': False}
    config['RawMessages!calibration'] = {
        'foxglovePanelTitle': 'Calibration in force (noise, motion model)',
        'topicPath': f'{ns}/calibration',
        'diffEnabled': False,
        'diffMethod': 'custom',
        'diffTopicPath': '',
        'showFullMessageForDiff': False,
    }
    left = _split(
        'column',
        [
            'DiagnosticSummary!fdi',
            'DiagnosticStatusPanel!fdi',
            'RawMessages!events',
            'RawMessages!calibration',
        ],
        [28.0, 24.0, 24.0, 24.0],
    )
    right = _split('column', [
        _split('row', ['Plot!llr', 'Plot!fused']),
        _split('row', ['Plot!parity', 'Plot!modified', 'Plot!controlled']),
        _split('row', ['StateTransitions!fdi', _split('column', ['Plot!events',
                                                                 'Plot!event_llr'])]),
    ])
    return {'configById': config, 'globalVariables': {}, 'userNodes': {},
            'playbackConfig': {'speed': 1.0}, 'layout': _split('row', [left, right], [28.0])}


# ---------------------------------------------------------------------- PlotJuggler
def plotjuggler_name(s: Series) -> str:
    """Return the PlotJuggler series name (ROS 2 parser): ``/topic/field/sub[2]``."""
    out = s.topic
    for f in s.fields:
        out += f'[{f}]' if isinstance(f, int) else f'/{f}'
    return out


def plotjuggler_layout(ns: str, names: list[str]) -> str:
    """Return a PlotJuggler layout (File > Load layout) for the node's topics."""
    rows = [plots(ns, names)[k:k + 2] for k in range(0, 8, 2)]
    topics = sorted({s.topic for p in plots(ns, names) for s in p.series})
    x = [' <tabbed_widget name="Main Window" parent="main_window">',
         '  <Tab tab_name="FDI" containers="1">', '   <Container>',
         f'    <DockSplitter orientation="-" count="{len(rows)}" '
         f"sizes=\"{';'.join([f'{1 / len(rows):g}'] * len(rows))}\">"]
    for row in rows:
        x.append(f'     <DockSplitter orientation="|" count="{len(row)}" '
                 f"sizes=\"{';'.join([f'{1 / len(row):g}'] * len(row))}\">")
        for p in row:
            style = 'Dots' if p.dots else 'Lines'
            x += [f'      <DockArea name={quoteattr(p.title)}>',
                  f'       <plot mode="TimeSeries" style="{style}" flip_x="false" '
                  'flip_y="false">',
                  '        <range left="0" right="1" bottom="0" top="1"/>',
                  '        <limitY/>']
            x += [f'        <curve name={quoteattr(plotjuggler_name(s))} color="{s.color}"/>'
                  for s in p.series]
            x += ['       </plot>', '      </DockArea>']
        x.append('     </DockSplitter>')
    x += ['    </DockSplitter>', '   </Container>', '  </Tab>',
          '  <currentTabIndex index="0"/>', ' </tabbed_widget>',
          ' <use_relative_time_offset enabled="1"/>', ' <Plugins>',
          '  <plugin ID="DataLoad MCAP"/>',
          '  <plugin ID="ROS2 Topic Subscriber">',
          '   <use_header_stamp value="false"/>',
          '   <discard_large_arrays value="true"/>',
          '   <max_array_size value="100"/>',
          '   <boolean_strings_to_number value="true"/>',
          '   <remove_suffix_from_strings value="true"/>',
          f"   <selected_topics value={quoteattr(';'.join(topics))}/>",
          '  </plugin>', ' </Plugins>', ' <previouslyLoaded_Datafiles/>',
          ' <previouslyLoaded_Streamer name="ROS2 Topic Subscriber"/>',
          ' <customMathEquations/>', ' <snippets/>']
    return "<?xml version='1.0' encoding='UTF-8'?>\n<root>\n" + '\n'.join(x) + '\n</root>\n'


def write(out: Path, node: str = PREFIX, namespace: str = '',
          names: list[str] | None = None) -> list[Path]:
    """Write both layouts into ``out``; return their paths."""
    names = list(names or FdiConfig.defaults().sensor_names)
    ns = f"{namespace.rstrip('/')}/{node}"
    out.mkdir(parents=True, exist_ok=True)
    fox, pj = out / FOXGLOVE, out / PLOTJUGGLER
    fox.write_text(json.dumps(foxglove_layout(ns, node, names), indent=2) + '\n',
                   encoding='utf-8')
    pj.write_text(plotjuggler_layout(ns, names), encoding='utf-8')
    return [fox, pj]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument('out', type=Path, help='output directory (config for the committed files)')
    ap.add_argument('--node', default=PREFIX, help=f'node name (default {PREFIX})')
    ap.add_argument('--namespace', default='', help='node namespace (default none)')
    ap.add_argument('--sensors', default=None,
                    help="comma-separated sensor_names (default the node's)")
    args = ap.parse_args()
    names = [n.strip() for n in args.sensors.split(',')] if args.sensors else None
    for path in write(args.out, args.node, args.namespace, names):
        print(f'wrote {path}')


if __name__ == '__main__':
    main()
