"""
The figure comparison of two trees' outputs (scripts/compare_figures.py).

Two small synthetic outputs (a results.md and a bench.json each) where every verdict occurs once
at a known place: the parser must key the same figure alike in both (a table cell by heading,
row and column; a paragraph's number by the words before it, digits not part of the key), and
each pair must get the verdict its two printed values call for.
"""
from __future__ import annotations

import json
from pathlib import Path

from script_loader import load_script

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / 'scripts' / 'compare_figures.py'

OLD_MD = """# Results

Size of this run: **full**. Wall time 1101 s on this machine (Monte Carlo 474 s).

## Figs. 4-9

Fig. 5 - LLR of the uncompensated parity: it crosses B at t = 11.94 s and reaches 1.13e+05.

Fig. 7 - LLR of the modified parity: at most 0.397 B over the whole run (`make results 3`).

| method | F/N 2: correct / false | max LLR / B |
|---|---|---|
| advanced | 2.1 / 0.0 | 0.536 |
| modified | 3.4 / 0.0 | 0.485 |
| px4 | 0.0 / 0.0 | – |

| channel | exp_1 |
|---|---|
| imu1_gx | 0.155 |
| imu1_gy | 0.215 |
| imu9_gz | 1,898 |
"""

NEW_MD = """# Results

Size of this run: **full**. Wall time 2202 s on this machine (Monte Carlo 948 s).

## Figs. 4-9

Fig. 5 - LLR of the uncompensated parity: it crosses B at t = 11.96 s and reaches 1.13e+05.

Fig. 7 - LLR of the modified parity: at most 0.4 B over the whole run (`make results 4`).

| method | F/N 2: correct / false | max LLR / B |
|---|---|---|
| advanced | 2.1 / 0.0 | 0.536 |
| modified | 3.5 / 0.0 | 0.49 |
| px4 | 0.0 / 0.0 | 0.000 |

| channel | exp_1 |
|---|---|
| imu1_gx | 0.155 |
| imu2_gx | 0.134 |
| imu9_gz | 1,898 |
"""


def _bench(p99: float, dropped: int, extra: bool) -> dict:
    figs = [
        {'section': 'core', 'name': 'Monitor.update, median', 'value': 50.0, 'unit': 'us'},
        {'section': 'dds', 'name': 'fdi 1000 Hz: dropped sets of 60000', 'value': dropped,
         'unit': 'count'},
        {'section': 'dds', 'name': f'event after the deciding sample / relay p99 ({p99:.3g} / '
         '1.8 ms)', 'value': p99 / 1.8, 'unit': 'x'},
        {'section': 'soak', 'name': 'isolations in 6 h nominal', 'value': 0, 'unit': 'count'},
    ]
    if extra:
        figs.append({'section': 'dds_faults', 'name': 'SPRT isolations of the 2 faults',
                     'value': 2, 'unit': 'count'})
    return {'figures': figs}


def _script():
    return load_script(SCRIPT, 'compare_figures')


def _verdicts(rows) -> dict[str, tuple[str, str, str]]:
    return {r.key: (r.old, r.new, r.verdict) for r in rows}


def test_results_verdicts():
    """Each figure of the two pages paired by its place, with the verdict its values give."""
    cf = _script()
    rows = cf.compare(cf.parse_results(OLD_MD), cf.parse_results(NEW_MD))
    v = _verdicts(rows)
    fig = 'Figs. 4-9 | Fig. # - LLR of'
    # a paragraph's numbers keyed by the words before them (numbers as '#'): 11.94 -> 11.96
    # changed (same precision, different print); 0.397 -> 0.4 within rounding (0.397 rounds to
    # 0.4); a number in `code` is no figure
    assert v[f'{fig} | B at t ='] == ('11.94', '11.96', 'changed')
    assert v[f'{fig} | # s and reaches'] == ('1.13e+05', '1.13e+05', 'equal')
    assert v[f'{fig} | modified parity: at most'] == ('0.397', '0.4', 'within rounding')
    assert not any('`' in k or r[0] in ('3', '4') for k, r in v.items())
    # table cells: heading | row | column [number in the cell]
    assert v['Figs. 4-9 | advanced | F/N 2: correct / false [1]'][2] == 'equal'
    # 3.4 -> 3.5: one unit of the same last digit is a change, not rounding
    assert v['Figs. 4-9 | modified | F/N 2: correct / false [1]'] == ('3.4', '3.5', 'changed')
    # 0.485 -> 0.49: 0.485 printed to two digits is 0.49 (half a unit of the coarser print)
    assert v['Figs. 4-9 | modified | max LLR / B [1]'] == ('0.485', '0.49', 'within rounding')
    # a dash where the new page has a number: the cell's text compared, so changed / new only
    assert v['Figs. 4-9 | px4 | max LLR / B'] == ('–', '', 'old only')
    assert v['Figs. 4-9 | px4 | max LLR / B [1]'] == ('', '0.000', 'new only')
    # rows present in one page only; a thousands separator read as one number
    assert v['Figs. 4-9 | imu1_gy | exp_1 [1]'][2] == 'old only'
    assert v['Figs. 4-9 | imu2_gx | exp_1 [1]'][2] == 'new only'
    assert v['Figs. 4-9 | imu9_gz | exp_1 [1]'] == ('1,898', '1,898', 'equal')
    # the wall times are the machine's: a ratio, no verdict
    wall = 'Results | Size of this run: **full**. | run: **full**. Wall time'
    assert v[wall][2] == 'measured'
    assert next(r for r in rows if r.key == wall).diff == 'x2'
    # an integer print is a count or an exact 0, never a rounding of 0.000135
    assert cf.verdict(cf.Figure('k', '0'), cf.Figure('k', '0.000135')).verdict == 'changed'
    assert cf.counts(rows) == {'equal': 11, 'changed': 2, 'within rounding': 2, 'measured': 2,
                               'old only': 2, 'new only': 2}


def test_bench_verdicts_and_page(tmp_path):
    """bench.json rows keyed by section and name (its quoted values left out), then the page."""
    cf = _script()
    old, new = tmp_path / 'old', tmp_path / 'new'
    for d, md, bench in ((old, OLD_MD, _bench(6.39, 0, False)),
                         (new, NEW_MD, _bench(5.14, 38331, True))):
        (d / 'results').mkdir(parents=True)
        (d / 'bench').mkdir()
        (d / 'results' / 'results.md').write_text(md)
        (d / 'bench' / 'bench.json').write_text(json.dumps(bench))
    rows = cf.compare(cf.parse_bench(_bench(6.39, 0, False)), cf.parse_bench(
        _bench(5.14, 38331, True)))
    v = _verdicts(rows)
    assert v['core | Monitor.update, median [us]'] == ('50', '50', 'measured')
    assert v['dds | fdi 1000 Hz: dropped sets of 60000 [count]'] == ('0', '3.833e+04', 'changed')
    # the ratio's name quotes its two values: keyed without them, so the two runs pair
    assert v['dds | event after the deciding sample / relay p99 [x]'][2] == 'measured'
    assert v['soak | isolations in 6 h nominal [count]'][2] == 'equal'
    assert v['dds_faults | SPRT isolations of the 2 faults [count]'][2] == 'new only'
    out = tmp_path / 'cmp.md'
    assert cf.main(['--compare', str(old), str(new), '--docs', str(old / 'results'),
                    '--out', str(out)]) == 0
    page = out.read_text()
    assert '| dds \\| fdi 1000 Hz: dropped sets of 60000 [count] | 0 | 3.833e+04 | +3.833e+04 | ' \
        'changed |' in page
    # the results part: its counts line, and the committed page against the new run
    assert 'changed: 2, equal: 11, measured: 2, new only: 2, old only: 2, within rounding: 2' \
        in page
    assert '## the committed docs/results.md against this run of new' in page


def test_renamed_heading_pairs(tmp_path):
    """A heading reworded in the new tree: unpaired without --rename, paired (and only it) with."""
    cf = _script()
    old_md = '## Real recordings (MIMU4444, issue 9)\n\n| rec | B |\n|---|---|\n| exp_1 | 25.3 |\n'
    new_md = '## Real recordings: gyros (MIMU4444)\n\n| rec | B |\n|---|---|\n| exp_1 | 25.3 |\n'
    plain = cf.counts(cf.compare(cf.parse_results(old_md), cf.parse_results(new_md)))
    assert plain == {'old only': 1, 'new only': 1}
    pair = ('Real recordings (MIMU4444, issue 9)', 'Real recordings: gyros (MIMU4444)')
    rows = cf.compare(cf.renamed(cf.parse_results(old_md), [pair]), cf.parse_results(new_md))
    assert _verdicts(rows) == {'Real recordings: gyros (MIMU4444) | exp_1 | B [1]':
                               ('25.3', '25.3', 'equal')}
    # through the command line: the page's header quotes the command as a shell would take it
    for d, md in (('old', old_md), ('new', new_md)):
        (tmp_path / d / 'results').mkdir(parents=True)
        (tmp_path / d / 'results' / 'results.md').write_text(md)
    out = tmp_path / 'cmp.md'
    # --docs: a committed page made by an older run, in the older words, is renamed alike
    assert cf.main(['--compare', str(tmp_path / 'old'), str(tmp_path / 'new'), '--rename',
                    *pair, '--docs', str(tmp_path / 'old' / 'results'), '--out', str(out)]) == 0
    page = out.read_text()
    assert page.count('equal: 1\n') == 2
    assert "--rename 'Real recordings (MIMU4444, issue 9)' 'Real recordings: gyros (MIMU4444)'" \
        in page


def test_one_sided_heading_counted_each_figure_once(tmp_path):
    """A heading the other run has not: one count row; every other figure listed exactly once."""
    cf = _script()
    old_md = ('## Shared\n\n| rec | B | c |\n|---|---|---|\n| exp_1 | 25.3 | 0.5 |\n\n'
              '## Not run\n\n| flight | x |\n|---|---|\n| a | 1 |\n| b | 2 |\n| c | 3 |\n')
    new_md = '## Shared\n\n| rec | B | c |\n|---|---|---|\n| exp_1 | 25.3 | 0.6 |\n'
    rows = cf.compare(cf.parse_results(old_md), cf.parse_results(new_md))
    assert cf.unpaired_headings(rows) == {'Not run': ('old only', 3)}
    # a heading with one figure paired is not one-sided: its unpaired figures are listed
    mixed = cf.compare(cf.parse_results(old_md.replace('## Not run', '')),
                       cf.parse_results(new_md))
    assert cf.unpaired_headings(mixed) == {}
    page = '\n'.join(cf._part('t', rows))
    assert '| Not run | old only | 3 |' in page
    assert 'Not run |' not in page.replace('| Not run | old only | 3 |', '')
    for r in rows[:2]:  # the paired figures: the changed one above, the equal one below, once
        assert page.count(f'| {cf._cell(r.key)} |') == 1


def test_section_a_tree_has_not_and_an_earlier_work(tmp_path):
    """A bench section read from the tree's SECTIONS; --also adds another work's bench parts."""
    cf = _script()
    for sha, sections in (('old', "'core', 'dds'"), ('new', "'core', 'dds', 'dds_faults'")):
        (tmp_path / f'tree-{sha}' / 'redundant_imu_fdi' / 'bench').mkdir(parents=True)
        (tmp_path / f'tree-{sha}' / 'redundant_imu_fdi' / 'bench' / 'report.py').write_text(
            f'x = 1\nSECTIONS = ({sections})\n')
    assert cf.bench_sections(tmp_path / 'tree-old') == ('core', 'dds')
    assert 'dds_faults' in cf.bench_sections(tmp_path / 'tree-new')
    # the earlier work: dds of both trees, dds_faults of the new one only; the new tree's docs
    for sha, bench in (('old', _bench(6.39, 0, False)), ('new', _bench(5.14, 0, True))):
        (tmp_path / f'out-{sha}' / 'bench').mkdir(parents=True)
        (tmp_path / f'out-{sha}' / 'bench' / 'bench.json').write_text(json.dumps(bench))
    (tmp_path / 'tree-new' / 'docs').mkdir()
    (tmp_path / 'tree-new' / 'docs' / 'bench.json').write_text(json.dumps(_bench(5.5, 1, True)))
    (tmp_path / 'runs.jsonl').write_text(json.dumps(
        {'cmd': 'python -m redundant_imu_fdi.bench.report --only dds', 'tree': 'tree-new',
         'rc': 0, 'start': '05:00:00', 'wall_s': 1.0, 'cpu_s': 1.0, 'load': '1.0 -> 1.1'}) + '\n')
    parts = cf.also_parts(tmp_path, 'old', 'new', [])
    assert list(parts) == ['docs/bench.md (bench.json rows, sections core, dds, soak, '
                           'dds_faults): old against new, this run',
                           'the committed docs/bench.json of new against this run of it '
                           '(sections core, dds, soak, dds_faults)']
    first, docs = parts.values()
    faults = 'dds_faults | SPRT isolations of the 2 faults [count]'
    assert _verdicts(first)[faults][2] == 'new only'
    assert _verdicts(docs)['dds | fdi 1000 Hz: dropped sets of 60000 [count]'] == (
        '1', '0', 'changed')
    # through the command line: the parts and the earlier work's runs on the page
    d = tmp_path / 'cmp'
    for sub in ('a', 'b'):
        (d / sub / 'results').mkdir(parents=True)
        (d / sub / 'results' / 'results.md').write_text(OLD_MD)
    out = tmp_path / 'cmp.md'
    assert cf.main(['--compare', str(d / 'a'), str(d / 'b'), '--also', str(tmp_path), 'old',
                    'new', '--out', str(out)]) == 0
    page = out.read_text()
    assert '# Figures compared: a against b; old against new' in page
    assert '## the committed docs/bench.json of new against this run of it' in page
    assert '| tree-new | `python -m redundant_imu_fdi.bench.report --only dds` | 05:00:00 |' \
        in page
