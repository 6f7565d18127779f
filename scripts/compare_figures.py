"""
Every figure of docs/results.md and docs/bench.md made by two commits, compared.

    python scripts/compare_figures.py --old SHA --new SHA --work DIR \
        [--results] [--bench core,replay] [--quick] [--reuse] [--rename OLD NEW]... \
        [--out docs/figures_compared.md]

Each commit is checked out with ``git archive SHA | tar -x -C DIR/tree-SHA`` and run with this
tree's venv (PYTHONPATH = the checkout, so the checkout's package is the one imported): the
command of ``make results`` into DIR/out-SHA/results, and each ``make bench`` section asked for
(``--only SECTION``) into DIR/out-SHA/bench, old and new back to back per section (the order
alternating), so the timings of a section see the same minutes of the machine. ``--reuse``
keeps outputs already in DIR. The figures are then parsed (the numbers of results.md, keyed by
heading, table row and column, or by the words before them; the rows of bench.json) and
compared; ``--rename OLD NEW`` pairs the figures under a heading or row label the new tree
words otherwise. ``--compare OLD_DIR NEW_DIR`` compares two output directories without running.

Verdicts: ``equal`` (printed alike), ``within rounding`` (printed to different precisions, and
the finer rounds to the coarser: apart by at most half a unit of the coarser's last digit; an
integer print is a count, never rounded),
``changed``, ``measured`` (a time, rate, ratio of times or memory, which the shared machine
makes: the new / old ratio is given, no verdict), ``old only`` / ``new only``.
"""
from __future__ import annotations

import argparse
import dataclasses
import datetime as dt
import json
import math
import os
from pathlib import Path
import re
import shlex
import subprocess
import sys
from typing import Iterable, Sequence

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / 'shared'

#: a number in prose or a cell: not part of a name (imu5_gx, exp_1, fig4), thousands with commas
NUM = re.compile(r'(?<![\w.\-/])[-−]?\d{1,3}(?:,\d{3})+(?:\.\d+)?(?![\w])'
                 r'|(?<![\w.\-/])[-−]?\d+(?:\.\d+)?(?:e[-+]?\d+)?(?![\w])')
#: units of the bench figures the machine makes (times, rates, ratios of times, CPU, memory)
MEASURED_UNITS = {'us', 'ms', 's', 'epochs/s', 'cores', 'x', 'MB', 'MB per 1M epochs'}


@dataclasses.dataclass
class Figure:
    """One number of a page: where it stands (key), its text and whether the machine makes it."""

    key: str
    text: str
    measured: bool = False

    @property
    def value(self) -> float:
        """Return the number (commas of thousands and the typographic minus read)."""
        return float(self.text.replace(',', '').replace('−', '-'))


@dataclasses.dataclass
class Row:
    """One line of the comparison."""

    key: str
    old: str
    new: str
    diff: str
    verdict: str


# ---------------------------------------------------------------------------- parsing

def _context(text: str, words: int = 4) -> str:
    """Return the last ``words`` words of ``text``, each number and `code` span as '#'."""
    ws = re.sub(r'\d+(?:\.\d+)?', '#', re.sub(r'`[^`]*`', '#', text)).split()
    return ' '.join(ws[-words:])


def _numbers(text: str) -> list[re.Match]:
    """Return the numbers of ``text`` outside `code`."""
    spans = [m.span() for m in re.finditer(r'`[^`]*`', text)]
    return [m for m in NUM.finditer(text)
            if not any(a <= m.start() < b for a, b in spans)]


def parse_results(md: str) -> list[Figure]:
    """
    Return the figures of a results.md page.

    A table cell's numbers are keyed ``heading | row label | column [i]``; a paragraph's by
    ``heading | the paragraph's first words | the four words before the number`` (digits in the
    keys as '#', so that a changed value keeps its key), a repeated key numbered.
    """
    figures: list[Figure] = []
    seen: dict[str, int] = {}
    heading = ''
    header: list[str] = []

    def add(key: str, text: str, measured: bool) -> None:
        n = seen.get(key, 0)
        seen[key] = n + 1
        figures.append(Figure(key if n == 0 else f'{key} #{n + 1}', text, measured))

    for line in md.splitlines():
        s = line.strip()
        if s.startswith('#'):
            heading = s.lstrip('#').strip()
            header = []
            continue
        if not s:
            header = []
            continue
        if s.startswith('![') or line.startswith('    '):
            continue
        if s.startswith('|'):
            cells = [c.strip() for c in s.strip('|').split('|')]
            if all(re.fullmatch(r':?-+:?', c) for c in cells if c):
                continue
            if not header:
                header = cells
                continue
            label = cells[0]
            for col, cell in zip(header[1:], cells[1:]):
                nums = _numbers(cell)
                if not nums:
                    add(f'{heading} | {label} | {col}', cell, False)
                for i, m in enumerate(nums):
                    add(f'{heading} | {label} | {col} [{i + 1}]', m.group(), False)
            continue
        header = []
        lead = _context(' '.join(s.split()[:5]), 5)
        for m in _numbers(s):
            before = s[:m.start()]
            after = s[m.end():]
            # the page's wall times ('Wall time 1101 s ... (Monte Carlo 474 s, ...)', '496 s
            # for this section') are the machine's
            measured = after.startswith(' s') and (
                'wall time' in before.lower() or after.startswith(' s for this section'))
            add(f'{heading} | {lead} | {_context(before)}', m.group(), measured)
    return figures


def _bench_name(name: str) -> str:
    """Return a bench figure's name without the measured values it quotes ('(6.39 / 1.8 ms)')."""
    return re.sub(r'\s*\([\d.]+ / [\d.]+ ms\)', '', name)


def parse_bench(data: dict) -> list[Figure]:
    """Return the figures of a bench.json: ``section | name [unit]``, measured by their unit."""
    out: list[Figure] = []
    seen: dict[str, int] = {}
    for f in data.get('figures', []):
        key = f"{f['section']} | {_bench_name(f['name'])} [{f['unit']}]"
        n = seen.get(key, 0)
        seen[key] = n + 1
        v = f['value']
        text = 'nan' if v is None else f'{v:.4g}'
        out.append(Figure(key if n == 0 else f'{key} #{n + 1}', text, f['unit'] in MEASURED_UNITS))
    return out


# ---------------------------------------------------------------------------- comparing

def _last_digit(text: str) -> float:
    """Return one unit of the last printed digit ('0.397' -> 0.001, '1.13e+05' -> 1e3)."""
    t = text.replace(',', '').replace('−', '-').lower()
    mant, _, exp = t.partition('e')
    dec = len(mant.split('.')[1]) if '.' in mant else 0
    return 10.0 ** (-dec + (int(exp) if exp else 0))


def _rounded(text: str) -> bool:
    """Whether ``text`` is a rounded print (decimals or an exponent), not a count or a 0."""
    return bool(re.search(r'[.eE]', text))


def verdict(old: Figure | None, new: Figure | None) -> Row:
    """Compare one figure of the two trees."""
    if old is None or new is None:
        f = old or new
        return Row(f.key, old.text if old else '', new.text if new else '', '',
                   'old only' if new is None else 'new only')
    try:
        a, b = old.value, new.value
    except ValueError:
        same = old.text == new.text
        return Row(old.key, old.text, new.text, '', 'equal' if same else 'changed')
    if old.measured or new.measured:
        ratio = b / a if a else math.nan
        return Row(old.key, old.text, new.text, f'x{ratio:.3g}', 'measured')
    d = b - a
    if old.text == new.text or a == b:
        v = 'equal'
    elif _rounded(old.text) and _rounded(new.text) and abs(d) <= 0.5 * max(
            _last_digit(old.text), _last_digit(new.text)) * (1 + 1e-9):
        v = 'within rounding'
    else:
        v = 'changed'
    return Row(old.key, old.text, new.text, '' if d == 0 else f'{d:+.4g}', v)


def compare(old: Iterable[Figure], new: Iterable[Figure]) -> list[Row]:
    """Pair the figures by key (old order, then the new-only ones) and give each a verdict."""
    o = {f.key: f for f in old}
    n = {f.key: f for f in new}
    rows = [verdict(f, n.get(k)) for k, f in o.items()]
    rows += [verdict(None, f) for k, f in n.items() if k not in o]
    return rows


def renamed(figures: Iterable[Figure], renames: Sequence[tuple[str, str]]) -> list[Figure]:
    """
    Return ``figures`` with each ``(old, new)`` text of ``renames`` replaced in their keys.

    A heading or row label reworded between the trees (the old page's words, the new page's
    words) would otherwise leave every figure under it unpaired: old only and new only.
    """
    out = []
    for f in figures:
        key = f.key
        for a, b in renames:
            key = key.replace(a, b)
        out.append(dataclasses.replace(f, key=key))
    return out


def counts(rows: Sequence[Row]) -> dict[str, int]:
    """Return the number of rows per verdict."""
    c: dict[str, int] = {}
    for r in rows:
        c[r.verdict] = c.get(r.verdict, 0) + 1
    return c


# ---------------------------------------------------------------------------- running

def _checkout(sha: str, work: Path) -> Path:
    """Return the tree of commit ``sha`` under ``work`` (``git archive``; kept if present)."""
    tree = work / f'tree-{sha}'
    if not (tree / 'redundant_imu_fdi').is_dir():
        tree.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(['git', '-C', str(REPO), 'archive', sha], check=True,
                                 capture_output=True).stdout
        subprocess.run(['tar', '-x', '-C', str(tree)], input=archive, check=True)
    return tree


def _env(tree: Path) -> dict[str, str]:
    """Return the environment of a run of ``tree``: its package first on the path."""
    env = dict(os.environ)
    env['PYTHONPATH'] = str(tree)
    return env


def _load() -> str:
    """Return the 1-min load average."""
    return f'{os.getloadavg()[0]:.1f}'


def _run(cmd: list[str], tree: Path, log: Path, nice: int) -> dict:
    """Run ``cmd`` in ``tree`` (niced), its output to ``log``; return its times and loads."""
    t0 = dt.datetime.now(dt.timezone.utc)
    l0 = _load()
    before = os.times()
    with open(log, 'w') as fh:
        rc = subprocess.run(['nice', '-n', str(nice), *cmd], cwd=tree, env=_env(tree),
                            stdout=fh, stderr=subprocess.STDOUT).returncode
    after = os.times()
    wall = (dt.datetime.now(dt.timezone.utc) - t0).total_seconds()
    cpu = (after.children_user - before.children_user
           + after.children_system - before.children_system)
    info = {'cmd': ' '.join(cmd), 'tree': str(tree), 'rc': rc, 'start': f'{t0:%H:%M:%S}',
            'wall_s': round(wall, 1), 'cpu_s': round(cpu, 1), 'load': f'{l0} -> {_load()}'}
    print(json.dumps(info), flush=True)
    return info


def bench_sections(tree: Path) -> tuple[str, ...]:
    """Return the bench sections ``tree`` has (its report's SECTIONS; () if it has none)."""
    src = (tree / 'redundant_imu_fdi' / 'bench' / 'report.py').read_text()
    m = re.search(r'^SECTIONS = \(([^)]*)\)', src, re.M)
    return tuple(re.findall(r"'(\w+)'", m.group(1))) if m else ()


def run_trees(shas: Sequence[str], work: Path, results: Sequence[str], bench: Sequence[str],
              quick: bool, reuse: bool, nice: int) -> list[dict]:
    """Run the results (of the trees in ``results``) and the bench sections; return the runs."""
    py = sys.executable
    trees = [_checkout(s, work) for s in shas]
    runs: list[dict] = []
    for tree in trees:
        # the numba kernels compiled into the tree's own cache before anything is timed
        warm = _run([py, '-m', 'redundant_imu_fdi.fast.warm'], tree,
                    work / f'warm-{tree.name}.log', nice)
        if warm['rc']:
            raise SystemExit(f'{tree}: the kernels did not compile (see its warm log)')
    if results:
        # the new tree first: its page is the one the docs must reproduce
        for sha, tree in reversed(list(zip(shas, trees))):
            if sha not in results:
                continue
            out = work / f'out-{sha}' / 'results'
            if reuse and (out / 'results.md').is_file():
                continue
            out.mkdir(parents=True, exist_ok=True)
            cmd = [py, '-m', 'redundant_imu_fdi.cli.results', '--out', str(out),
                   '--realdata', str(SHARED / 'realdata' / 'mimu4444')]
            if "'--flights'" in (tree / 'redundant_imu_fdi' / 'cli' / 'results.py').read_text():
                # the flights section (hours; absent from the older tree) skipped: no flights
                cmd += ['--flights', str(work / 'no-flights')]
            runs.append(_run(cmd + (['--quick'] if quick else []), tree,
                             work / f'results-{sha}.log', nice))
    for i, section in enumerate(bench):
        pairs = list(zip(shas, trees))
        for sha, tree in pairs if i % 2 == 0 else pairs[::-1]:
            out = work / f'out-{sha}' / 'bench'
            done = out / f'.{section}-done'
            if (reuse and done.is_file()) or section not in bench_sections(tree):
                continue  # done, or a section the tree has not (its figures: one side only)
            out.mkdir(parents=True, exist_ok=True)
            cmd = [py, '-m', 'redundant_imu_fdi.bench.report', '--out', str(out),
                   '--only', section] + (['--quick'] if quick else [])
            r = _run(cmd, tree, work / f'bench-{section}-{sha}.log', nice)
            r['section'] = section
            runs.append(r)
            if r['rc'] == 0:
                done.write_text(json.dumps(r) + '\n')
    return runs


#: the Real recordings section of results.md run with parameters over the defaults (where a run
#: of the section sets none of its own): argv = parameters (JSON), recordings, output directory
REAL_WITH = """
import json, sys
from pathlib import Path
from redundant_imu_fdi.cli import realdata, results_real
over, src, out = json.loads(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3])
evaluate = realdata.evaluate
realdata.evaluate = lambda path, extra=None, *a, **k: evaluate(path, {**over, **(extra or {})},
                                                                *a, **k)
(out / 'figures').mkdir(parents=True, exist_ok=True)
(out / 'results.md').write_text(results_real.section(src, out / 'figures'))
"""


def run_real_with(sha: str, work: Path, settings: dict, label: str, source: Path, reuse: bool,
                  nice: int) -> list[dict]:
    """Run the Real recordings section in tree ``sha`` with ``settings``; return the run."""
    out = work / f'out-{sha}-{label}' / 'results'
    if reuse and (out / 'results.md').is_file():
        return []
    tree = _checkout(sha, work)
    cmd = [sys.executable, '-c', REAL_WITH, json.dumps(settings), str(source), str(out)]
    r = _run(cmd, tree, work / f'real-{label}-{sha}.log', nice)
    r['cmd'] = (f'results_real.section({source}) with {json.dumps(settings)} over the defaults '
                '(scripts/compare_figures.py REAL_WITH)')
    return [r]


# ---------------------------------------------------------------------------- the page

def _cell(s: str) -> str:
    return s.replace('|', '\\|')


def _table(rows: Sequence[Row]) -> list[str]:
    """Return the markdown table of ``rows``."""
    return ['| figure | old | new | diff | verdict |', '|---|---|---|---|---|',
            *(f'| {_cell(r.key)} | {_cell(r.old)} | {_cell(r.new)} | {r.diff} | {r.verdict} |'
              for r in rows), '']


def _figures(results: Path, bench: Path) -> tuple[list[Figure], list[Figure]]:
    """Return the figures of a results.md and of a bench.json (none where a file is absent)."""
    r = parse_results(results.read_text()) if results.is_file() else []
    b = parse_bench(json.loads(bench.read_text())) if bench.is_file() else []
    return r, b


def _outputs(out: Path) -> tuple[list[Figure], list[Figure]]:
    """Return the results and bench figures of one run's output directory."""
    return _figures(out / 'results' / 'results.md', out / 'bench' / 'bench.json')


def render(old_name: str, new_name: str, parts: dict[str, list[Row]], command: str,
           runs: Sequence[dict], notes: str = '') -> str:
    """Return the comparison page."""
    L = [f'# Figures compared: {old_name} against {new_name}\n',
         f'Generated by `{command}` on {dt.datetime.now(dt.timezone.utc):%Y-%m-%d %H:%M} UTC '
         '(scripts/compare_figures.py). Verdicts: equal (printed alike), within rounding (the '
         "finer print rounds to the coarser: apart by at most half a unit of the coarser's last "
         'digit), changed, measured (a time, rate, ratio '
         'of times or memory on a shared machine: the new / old ratio, no verdict), old only / '
         'new only.\n']
    if notes:
        L.append(notes.rstrip() + '\n')
    if runs:
        L += ['## Runs\n', '| tree | command | start (UTC) | wall s | CPU s | 1-min load |',
              '|---|---|---|---|---|---|']
        for r in runs:
            if r['cmd'].endswith('redundant_imu_fdi.fast.warm'):
                continue  # the kernels' compile (or a cache check) before the runs
            cmd = r['cmd'].replace(sys.executable, 'python')
            L.append(f"| {Path(r['tree']).name} | `{_cell(cmd)}` | {r['start']} | {r['wall_s']} "
                     f"| {r['cpu_s']} | {r['load']} |")
        L.append('')
    for title, rows in parts.items():
        L += _part(title, rows)
    return '\n'.join(L)


def unpaired_headings(rows: Sequence[Row]) -> dict[str, tuple[str, int]]:
    """
    Return the headings none of whose figures is paired: heading -> (its one verdict, count).

    A section one tree's run did not make (or has not) is all 'old only' or all 'new only': a
    count says that, where a row per figure would only repeat the verdict.
    """
    by: dict[str, set[str]] = {}
    n: dict[str, int] = {}
    for r in rows:
        h = r.key.split(' | ')[0]
        by.setdefault(h, set()).add(r.verdict)
        n[h] = n.get(h, 0) + 1
    return {h: (next(iter(v)), n[h]) for h, v in by.items()
            if len(v) == 1 and v <= {'old only', 'new only'}}


def _part(title: str, rows: Sequence[Row]) -> list[str]:
    """Return one part of the page: its counts, each figure once (one-sided headings counted)."""
    c = counts(rows)
    L = [f'## {title}\n', ', '.join(f'{k}: {v}' for k, v in sorted(c.items())) + '\n']
    alone = unpaired_headings(rows)
    if alone:
        L += ['Headings none of whose figures is in the other run (counted, not listed):\n',
              '| heading | verdict | figures |', '|---|---|---|',
              *(f'| {_cell(h) or "(before the first heading)"} | {v} | {k} |'
                for h, (v, k) in alone.items()), '']
    listed = [r for r in rows if r.key.split(' | ')[0] not in alone]
    rest = [r for r in listed if r.verdict != 'equal']
    if rest:
        L.append('Every other figure not equal:\n' if alone else 'Every figure not equal:\n')
        L += _table(rest)
    same = [r for r in listed if r.verdict == 'equal']
    if same:
        L += ['<details><summary>every figure equal in this part</summary>\n', *_table(same),
              '</details>\n']
    return L


def _sections(figures: Iterable[Figure]) -> list[str]:
    """Return the bench sections of ``figures`` in their order."""
    return list(dict.fromkeys(f.key.split(' | ')[0] for f in figures))


def also_parts(work: Path, old: str, new: str,
               renames: Sequence[tuple[str, str]]) -> dict[str, list[Row]]:
    """
    Return the parts of a comparison run earlier in its own ``work`` directory.

    Its bench sections (old against new), its results where both trees ran them, and the
    committed docs/bench.json of its new tree against that run (the sections run).
    """
    (ro, bo), (rn, bn) = _outputs(work / f'out-{old}'), _outputs(work / f'out-{new}')
    parts: dict[str, list[Row]] = {}
    if ro and rn:
        parts[f'docs/results.md: {old} against {new}, this run'] = compare(
            renamed(ro, renames), rn)
    if bo or bn:
        ran = _sections(bo + bn)
        parts[f"docs/bench.md (bench.json rows, sections {', '.join(ran)}): {old} against "
              f'{new}, this run'] = compare(renamed(bo, renames), bn)
        bd = _figures(Path(), work / f'tree-{new}' / 'docs' / 'bench.json')[1]
        done = set(_sections(bn))
        parts[f'the committed docs/bench.json of {new} against this run of it (sections '
              f"{', '.join(_sections(bn))})"] = compare(
            [f for f in bd if f.key.split(' | ')[0] in done], bn)
    return parts


def _logged_runs(work: Path) -> list[dict]:
    """Return the runs logged in ``work``/runs.jsonl (none if absent)."""
    log = work / 'runs.jsonl'
    if not log.is_file():
        return []
    return [json.loads(x) for x in log.read_text().splitlines() if x.strip()]


def _parser() -> argparse.ArgumentParser:
    """Return the command line's parser."""
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument('--old', help='the commit before (git SHA)')
    ap.add_argument('--new', help='the commit after (git SHA)')
    ap.add_argument('--work', type=Path, default=Path('/tmp/compare_figures'),
                    help='checkouts and outputs')
    ap.add_argument('--results', nargs='?', const='both', choices=('both', 'old', 'new'),
                    help="run make results' command (in both trees, or only in one: a long run "
                    'done in parts with --reuse)')
    ap.add_argument('--bench', default='', help='bench sections to run, comma-separated')
    ap.add_argument('--quick', action='store_true', help='the small sizes (--quick of both)')
    ap.add_argument('--reuse', action='store_true', help='keep outputs already in --work')
    ap.add_argument('--nice', type=int, default=10)
    ap.add_argument('--compare', nargs=2, type=Path, metavar=('OLD_DIR', 'NEW_DIR'),
                    help='compare two output directories (results/results.md, bench/bench.json)')
    ap.add_argument('--docs', type=Path,
                    help='a docs directory (results.md, bench.json) to check the new run against '
                    "(default with --old/--new: the new tree's committed docs)")
    ap.add_argument('--real-with', action='append', default=[], metavar='NAME=YAML',
                    help="also the new tree's Real recordings section with this parameter over "
                    'the defaults (repeatable; e.g. the old defaults evidence_time=0)')
    ap.add_argument('--real-source', type=Path, default=SHARED / 'realdata' / 'mimu4444',
                    help='the recordings of --real-with (a directory of exp_*/data.bin: a '
                    'subset of them is a shorter run)')
    ap.add_argument('--rename', nargs=2, action='append', default=[], metavar=('OLD', 'NEW'),
                    help="words of the old pages' keys (a heading or row label; the old tree's "
                    "and the committed docs') as the new tree words them, replaced before the "
                    'figures are paired (repeatable)')
    ap.add_argument('--also', nargs=3, action='append', default=[],
                    metavar=('WORK', 'OLD', 'NEW'),
                    help='a comparison run earlier with its own --work (e.g. bench sections '
                    'run later against a later tree): its parts and runs added to the page')
    ap.add_argument('--notes', type=Path, help='markdown put under the page header')
    ap.add_argument('--out', type=Path, default=REPO / 'docs' / 'figures_compared.md')
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Run (or reuse) both trees' outputs and write the comparison page."""
    ap = _parser()
    args = ap.parse_args(argv)
    runs: list[dict] = []
    if args.compare:
        old_dir, new_dir = args.compare
        old_name, new_name = old_dir.name, new_dir.name
    else:
        if not (args.old and args.new):
            ap.error('--old and --new (or --compare OLD_DIR NEW_DIR)')
        args.work.mkdir(parents=True, exist_ok=True)
        bench = [s for s in args.bench.split(',') if s]
        which = {'both': [args.old, args.new], 'old': [args.old], 'new': [args.new],
                 None: []}[args.results]
        runs = run_trees([args.old, args.new], args.work, which, bench, args.quick,
                         args.reuse, args.nice)
        settings = {k: json.loads(v) for k, _, v in (x.partition('=') for x in args.real_with)}
        label = '-'.join(f'{k}{v}' for k, v in settings.items())
        if settings:
            runs += run_real_with(args.new, args.work, settings, label, args.real_source,
                                  args.reuse, args.nice)
        log = args.work / 'runs.jsonl'
        with open(log, 'a') as fh:
            fh.writelines(json.dumps(r) + '\n' for r in runs)
        old_dir, new_dir = args.work / f'out-{args.old}', args.work / f'out-{args.new}'
        old_name, new_name = args.old, args.new
        runs = _logged_runs(args.work)
        args.docs = args.docs or args.work / f'tree-{args.new}' / 'docs'
    (ro, bo), (rn, bn) = _outputs(old_dir), _outputs(new_dir)
    old_page = f'{old_name}, this run'
    if not ro and not args.compare:
        # the old tree's results not (yet) run: its committed page, said so in the titles
        ro = _figures(args.work / f'tree-{args.old}' / 'docs' / 'results.md', Path())[0]
        old_page = f'the committed docs/results.md of {old_name}'
    ro, bo = renamed(ro, args.rename), renamed(bo, args.rename)
    bench_pages = f'{old_name} against {new_name}, this run'
    bench_ran = bool(bn)
    if not (bo or bn) and not args.compare:
        # no bench section run: the two trees' committed bench.json (each row from its own run)
        bo, bn = (_figures(Path(), args.work / f'tree-{sha}' / 'docs' / 'bench.json')[1]
                  for sha in (args.old, args.new))
        bench_pages = (f'the committed docs/bench.json of {old_name} against that of '
                       f'{new_name} (no section run here: each row from its own run and date)')
    parts = {f'docs/results.md: {old_page} against {new_name}, this run': compare(ro, rn),
             f'docs/bench.md (bench.json rows): {bench_pages}': compare(bo, bn)}
    if args.docs:
        rd, bd = _figures(args.docs / 'results.md', args.docs / 'bench.json')
        rd, bd = renamed(rd, args.rename), renamed(bd, args.rename)  # older runs' words
        ran = {f.key.split(' | ')[0] for f in bn}
        parts[f'the committed docs/results.md against this run of {new_name}'] = compare(rd, rn)
        if bench_ran:
            parts[f'the committed docs/bench.json against this run of {new_name} (sections '
                  'run)'] = compare([f for f in bd if f.key.split(' | ')[0] in ran], bn)
    if not args.compare and settings:
        rw = _figures(args.work / f'out-{args.new}-{label}' / 'results' / 'results.md',
                      Path())[0]
        keys = {f.key for f in rw}  # the recordings run (a subset: only theirs compared)
        parts[f'Real recordings ({args.real_source.name}): {old_page} against {new_name} with '
              f"{', '.join(args.real_with)} over its defaults"] = compare(
            [f for f in ro if f.key in keys], rw)
    for work, old_sha, new_sha in args.also:
        parts.update(also_parts(Path(work), old_sha, new_sha, args.rename))
        runs += _logged_runs(Path(work))
        new_name += f'; {old_sha} against {new_sha}'
    command = 'python scripts/compare_figures.py ' + shlex.join(
        sys.argv[1:] if argv is None else argv)
    notes = args.notes.read_text() if args.notes else ''
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(render(old_name, new_name, parts, command, runs, notes))
    for title, rows in parts.items():
        print(title, counts(rows))
    print(f'written: {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
