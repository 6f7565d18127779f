#!/usr/bin/env python3
# Copyright 2026 redundant_imu_fdi contributors
# SPDX-License-Identifier: Apache-2.0
"""
Fix the mechanical ament_flake8 / ament_pep257 findings of Python files in place.

Usage: ``.venv/bin/python scripts/lint_fix.py PATH...`` (files or folders; ``--check``
only lists the files it would change). Deterministic and idempotent: a second run
changes nothing. Each file goes through these passes, in this order:

1. quotes (Q000): inline ``"..."`` becomes ``'...'`` unless the text holds a ``'``
   (flake8-quotes allows that); docstrings and triple-quoted strings keep double quotes;
2. literals (C408): ``dict(a=1)`` becomes ``{'a': 1}``, ``dict()`` / ``list()`` /
   ``tuple()`` become ``{}`` / ``[]`` / ``()``;
3. imports (I100, I101, I201): each run of module-level imports sorted with
   flake8-import-order's own google key, names sorted, one blank line between groups;
4. docstrings (D205, D209, D213, D300, D400, D401, D403, D200): the summary on the line
   after the opening quotes, ending in a period, a blank line after it, closing quotes
   on their own line; a multi-line first paragraph is split after its first sentence
   (or clause) when that fits on one line, else left for a hand fix; long prose
   paragraphs re-wrapped;
5. comments (E501): long comment paragraphs re-wrapped; a trailing comment that makes
   its line too long goes on its own line(s) above;
6. code (E501): black (pinned in requirements.lock) with ``-l 99 -S`` on the long lines
   only (``--line-ranges``), then the slice colons black spaces out (E203) closed up;
7. strings (E501): a long string literal split into adjacent literals at a space.

Behaviour is kept: the file's AST after the passes must equal the one before, up to
docstrings (same words), C408 literals and the order inside each import run; a file
where that fails is left untouched and reported. What the script cannot do (a summary
longer than a line with no sentence end in it, D401 without a suggestion, D402, unused
names, redefinitions) is listed at the end as 'left for a hand fix'.
"""

import argparse
import ast
import io
import os
from pathlib import Path
import re
import subprocess
import sys
import textwrap
import tokenize

from flake8_import_order import ImportVisitor
from flake8_import_order.styles import Google
from flake8_quotes import Token as QuotesToken
from flake8_quotes.docstring_detection import get_docstring_tokens
from pydocstyle.wordlists import IMPERATIVE_BLACKLIST, IMPERATIVE_VERBS, stem

MAX = 99
PRAGMA = re.compile(r'#\s*(noqa|type:|pragma|fmt:|pylint|nosec)', re.I)
ABBREV = ('e.g.', 'i.e.', 'etc.', 'vs.', 'cf.', 'approx.', 'fig.', 'eq.', 'no.', 'resp.')
NOTES = []


def note(path, line, text):
    NOTES.append(f'{path}:{line}: {text}')


# ------------------------------------------------------------------ text helpers

class Edits:
    """Replacements by (line, col) spans, applied from the end."""

    def __init__(self, src):
        self.src = src
        self.starts = [0]
        for line in src.splitlines(keepends=True):
            self.starts.append(self.starts[-1] + len(line))
        self.items = []

    def off(self, pos):
        return self.starts[pos[0] - 1] + pos[1]

    def replace(self, start, end, text):
        self.items.append((self.off(start), self.off(end), text))

    def apply(self):
        out = self.src
        for a, b, text in sorted(self.items, reverse=True):
            out = out[:a] + text + out[b:]
        return out


def tokens(src):
    return list(tokenize.generate_tokens(io.StringIO(src).readline))


def string_parts(text):
    """Split a STRING token into (prefix, quote, body)."""
    i = 0
    while text[i] not in '\'"':
        i += 1
    q = text[i] * 3 if text[i:i + 3] in ('"""', "'''") else text[i]
    return text[:i], q, text[i + len(q):len(text) - len(q)]


def wrap(text, width):
    return textwrap.wrap(text, width, break_long_words=False, break_on_hyphens=False) or ['']


# ------------------------------------------------------------------ 1. quotes

def fix_quotes(src):
    toks = tokens(src)
    docs = {t.start for t in get_docstring_tokens([QuotesToken(t) for t in toks])}
    ed = Edits(src)
    for t in toks:
        if t.type != tokenize.STRING or t.start in docs:
            continue
        prefix, q, body = string_parts(t.string)
        if q != '"' or "'" in body:
            continue
        if 'r' not in prefix.lower():
            out, i = [], 0
            while i < len(body):
                if body[i] == '\\' and i + 1 < len(body):
                    out.append('"' if body[i + 1] == '"' else body[i:i + 2])
                    i += 2
                else:
                    out.append(body[i])
                    i += 1
            body = ''.join(out)
        ed.replace(t.start, t.end, f"{prefix}'{body}'")
    return ed.apply()


# ------------------------------------------------------------------ 2. C408 literals

def fix_literals(src):
    tree = ast.parse(src)
    toks = tokens(src)
    src_lines = src.split('\n')
    by_pos = {t.start: i for i, t in enumerate(toks)}
    ed = Edits(src)
    inside = _string_lines(src)
    shift = {}
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)):
            continue
        name = node.func.id
        if name not in ('dict', 'list', 'tuple') or node.args:
            continue
        if name != 'dict' and node.keywords:
            continue
        if any(k.arg is None for k in node.keywords):
            continue
        i = by_pos[(node.func.lineno, node.func.col_offset)]
        if toks[i + 1].string != '(':
            continue
        close = (node.end_lineno, node.end_col_offset - 1)
        opening, closing = {'dict': '{}', 'list': '[]', 'tuple': '()'}[name]
        ed.replace(toks[i].start, toks[i + 1].end, opening)
        ed.replace(close, (node.end_lineno, node.end_col_offset), closing)
        col = node.func.col_offset + len(name) + 1  # continuation lines aligned after '('
        for n in range(node.lineno + 1, node.end_lineno + 1):
            if n not in inside and src_lines[n - 1].startswith(' ' * col):
                shift[n] = shift.get(n, 0) + len(name)
        for k in node.keywords:
            j = by_pos[(k.lineno, k.col_offset)]
            if toks[j + 1].string != '=':
                raise ValueError(f'keyword {k.arg} without =')
            ed.replace(toks[j].start, toks[j + 1].end, f"'{k.arg}': ")
    out = ed.apply().split('\n')
    for n, k in shift.items():
        out[n - 1] = out[n - 1][k:]
    return '\n'.join(out)


# ------------------------------------------------------------------ 3. imports

def _classify(node):
    v = ImportVisitor([], [])
    v.visit(node)
    return v.imports[0]


def _import_text(node, lines):
    """Return the import's source with names sorted (google key), or None to keep it as is."""
    ci = _classify(node)
    if not ci.is_from:
        return None
    names = [(a.name, a.asname) for a in node.names]
    ordered = sorted(names, key=lambda n: Google.name_key(n[0]))
    if ordered == names:
        return None
    seg = '\n'.join(lines[node.lineno - 1:node.end_lineno])
    comment = ''
    if '#' in seg:
        if node.lineno != node.end_lineno:
            return False
        comment = '  ' + seg[seg.index('#'):]
    parts = [n if a is None else f'{n} as {a}' for n, a in ordered]
    head = f"from {'.' * node.level}{node.module or ''} import "
    one = head + ', '.join(parts)
    if len(one + comment) <= MAX:
        return one + comment
    body = wrap(', '.join(parts), MAX - 4)
    return head + '(' + comment + '\n' + '\n'.join('    ' + b for b in body) + ',\n)'


def fix_imports(src, path):
    tree = ast.parse(src)
    lines = src.split('\n')
    runs, cur = [], []
    for stmt in tree.body:
        if isinstance(stmt, (ast.Import, ast.ImportFrom)):
            cur.append(stmt)
        elif cur:
            runs.append(cur)
            cur = []
    if cur:
        runs.append(cur)
    replacements = []
    for run in runs:
        # chunks: comment lines right above an import travel with it
        chunks, ok, prev_end = [], True, run[0].lineno - 1
        for node in run:
            start = node.lineno
            while start - 1 > prev_end and lines[start - 2].strip().startswith('#'):
                start -= 1
            between = lines[prev_end:start - 1]
            if any(b.strip() for b in between):
                ok = False
            text = _import_text(node, lines)
            if text is False:
                ok = False
            seg = lines[start - 1:node.end_lineno]
            if text:
                seg = lines[start - 1:node.lineno - 1] + text.split('\n')
            if ';' in lines[node.end_lineno - 1].split('#')[0] and len(run) > 1:
                ok = False
            ci = _classify(node)
            ci = ci._replace(names=Google.sorted_names(ci.names))
            chunks.append((Google.import_key(ci), ci, seg, bool(between)))
            prev_end = node.end_lineno
        if not ok:
            note(path, run[0].lineno, 'import run with code or comments inside: order by hand')
            continue
        order = sorted(range(len(chunks)), key=lambda i: chunks[i][0])
        out = []
        for n, i in enumerate(order):
            if n and not Google.same_section(chunks[order[n - 1]][1], chunks[i][1]):
                out.append('')
            out.extend(chunks[i][2])
        first = run[0].lineno
        while first - 1 > 0 and lines[first - 2].strip().startswith('#'):
            first -= 1
        old = lines[first - 1:run[-1].end_lineno]
        # keep the original layout when it already passes (order, names, group breaks)
        same_order = order == list(range(len(chunks)))
        breaks_ok = all(
            Google.same_section(chunks[i - 1][1], chunks[i][1]) or chunks[i][3]
            for i in range(1, len(chunks)))
        names_ok = all(_import_text(n, lines) is None for n in run)
        if same_order and breaks_ok and names_ok:
            continue
        replacements.append((first, run[-1].end_lineno, out if out != old else None))
    for first, last, out in sorted(replacements, reverse=True):
        if out is not None:
            lines[first - 1:last] = out
    return '\n'.join(lines)


# ------------------------------------------------------------------ 4. docstrings

def _sentence_end(text, width):
    """Index just past the first sentence of text if it fits in width, else None."""
    for m in re.finditer(r'[.!?](?=\s|$)', text):
        end = m.end()
        word = text[:end].split()[-1].lower()
        if word in ABBREV or re.fullmatch(r'[a-z]\.', word) or text[:end].endswith('..'):
            continue  # an abbreviation, an initial or an ellipsis (PATH...)
        if text[:end].count('`') % 2:
            continue  # inside ``code``
        return end if end <= width else None
    return None


def _clause_end(text, width):
    m = re.search(r'[;:](?=\s)', text)
    if m and m.start() <= width - 1 and text[m.start() - 1] != ':':
        return m.start()
    return None


def _fix_summary(s, func, room):
    """Period (D400), capital first word (D403), imperative mood (D401) for functions."""
    if func is not None:
        words = s.split(' ', 1)
        first = words[0]
        if first.isalpha() and first.islower():
            first = first.capitalize()
        elif first.isalpha() and first not in (first.capitalize(), first.upper()):
            first = f'``{first}``'  # an identifier (BagFile): D403 skips non-letters
        if not func['property'] and not func['test']:
            w = re.sub(r'\W', '', first).lower()
            forms = IMPERATIVE_VERBS.get(stem(w))
            if w in ('the', 'a', 'an', 'true', 'false') and func['returns'] \
                    and len(s) + 8 <= room:
                first = 'Return ' + (first.lower() if w in ('the', 'a', 'an') else first)
            elif w and w not in IMPERATIVE_BLACKLIST and forms and w not in forms:
                best = max(forms, key=lambda f: len(os.path.commonprefix([w, f])))
                rep = best.capitalize() if first[0].isupper() else best
                first = first.replace(re.sub(r'\W', '', first), rep, 1)
        s = ' '.join([first] + words[1:])
    if not s.endswith('.'):
        if s[-1] in ',;:' and not s.endswith('::'):
            s = s[:-1] + '.'
        elif s[-1] not in '?!':
            s = s + '.'
    return s


def _reflow_rest(rest, path, line):
    """Re-wrap the paragraphs of rest that hold a line over MAX, when they are plain prose."""
    out, para = [], []

    def flush():
        if any(len(p) > MAX for p in para):
            ind = re.match(r'\s*', para[0]).group()
            plain = all(re.match(r'\s*', p).group() == ind for p in para) and not any(
                re.match(r'\s*([-*+|>]|\d+[.)]\s|\.\. |::)', p) or '  ' in p.strip()
                for p in para)
            if plain:
                out.extend(ind + w for w in wrap(' '.join(p.strip() for p in para),
                                                 MAX - len(ind)))
            else:
                out.extend(para)
                note(path, line, 'long line in a docstring that is not plain prose')
        else:
            out.extend(para)
        para.clear()

    for r in rest:
        if r.strip():
            para.append(r)
        else:
            flush()
            out.append(r)
    flush()
    return out


def _returns_value(func):
    """Return True if func (not a generator) has a ``return <value>`` of its own."""
    found = False
    todo = list(func.body)
    while todo:
        n = todo.pop()
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            continue
        if isinstance(n, (ast.Yield, ast.YieldFrom)):
            return False
        if isinstance(n, ast.Return) and n.value is not None and not (
                isinstance(n.value, ast.Constant) and n.value.value is None):
            found = True
        todo.extend(ast.iter_child_nodes(n))
    return found


def _docstring_nodes(tree):
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                func = None
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    decos = [ast.unparse(d) for d in node.decorator_list]
                    func = {'property': any(d.split('.')[-1] in ('property', 'setter',
                                                                 'cached_property')
                                            or d.endswith('.setter') for d in decos),
                            'test': node.name.startswith('test') or node.name == 'runTest',
                            'returns': _returns_value(node)}
                yield body[0].value, func


def fix_docstrings(src, path):
    tree = ast.parse(src)
    toks = {t.start: t for t in tokens(src) if t.type == tokenize.STRING}
    src_lines = src.split('\n')
    ed = Edits(src)
    for const, func in _docstring_nodes(tree):
        t = toks.get((const.lineno, const.col_offset))
        if t is None or t.end != (const.end_lineno, const.end_col_offset):
            continue  # implicit concatenation: leave it
        if src_lines[t.start[0] - 1][:t.start[1]].strip():
            continue  # docstring not at the start of its line
        prefix, q, body = string_parts(t.string)
        if q != '"""':
            if '"' in body or '\\\n' in body or body.endswith('\\'):
                note(path, t.start[0], 'docstring quotes (D300)')
                continue
            q = '"""'
        indent = ' ' * t.start[1]
        lines = body.split('\n')
        first = lines[0].strip()
        if len(lines) == 1:
            content = [first] if first else []
        else:
            content = ([first] if first else []) + lines[1:]
            if not content[-1].strip():
                content = content[:-1]
            else:
                content[-1] = content[-1].rstrip()
        while content and not content[0].strip():
            content = content[1:]
        if not content:
            continue
        n = next((i for i, c in enumerate(content) if not c.strip()), len(content))
        para, rest = content[:n], content[n:]
        text = ' '.join(p.strip() for p in para)
        width = MAX - len(indent)
        desc = []
        # a summary alone must fit a one-line docstring (D200), quotes included
        fit = width - 6 if not rest else width
        if len(para) > 1 or len(text) > fit:
            if len(text) <= fit:
                summary = text
            else:
                end = _sentence_end(text, width)
                if end is None:
                    end = _clause_end(text, width)
                    if end is not None:
                        summary, remainder = text[:end] + '.', text[end + 1:].strip()
                        word = remainder.split(' ', 1)[0]
                        if word.isalpha() and word.islower():  # a sentence of its own now
                            remainder = remainder[0].upper() + remainder[1:]
                else:
                    summary, remainder = text[:end], text[end:].strip()
                if end is None and len(text) <= width:
                    summary, remainder, end = text, '', len(text)  # D200: noted below
                if end is None:
                    note(path, t.start[0], 'summary longer than one line with no sentence end '
                                           'in it (D205/D400)')
                    summary, desc = para[0].strip(), [p.strip() for p in para[1:]]
                    desc = ['\0'] + desc  # marker: keep lines, no blank (hand fix)
                else:
                    desc = wrap(remainder, width) if remainder else []
        else:
            summary = text
        if desc[:1] != ['\0']:
            one_line = not desc and not rest
            summary = _fix_summary(summary, func, width - (6 if one_line else 0))
            if summary[-1] in '?!':
                note(path, t.start[0], 'summary ends in ?/! (D400)')
            if func and re.sub(r'\W', '', summary.split()[0]).lower() in IMPERATIVE_BLACKLIST:
                note(path, t.start[0], f'D401 first word {summary.split()[0]!r}: rephrase')
        rest = _reflow_rest(rest, path, t.start[0])
        if not desc and not rest and len(indent) + 6 + len(summary) <= MAX:
            new = f'{prefix}{q}{summary}{q}'
        else:
            if not desc and not rest:
                note(path, t.start[0], 'summary too long for a one-line docstring (D200)')
            out = ['', indent + summary]
            if desc[:1] == ['\0']:
                out += [indent + d for d in desc[1:]]
            elif desc:
                out += [''] + [indent + d for d in desc]
            out += rest
            out.append(indent)
            new = prefix + q + '\n'.join(out) + q
        if new != t.string:
            ed.replace(t.start, t.end, new)
    return ed.apply()


# ------------------------------------------------------------------ 5. comments

def fix_comments(src, path):
    lines = src.split('\n')
    toks = tokens(src)
    comments = {t.start[0]: t for t in toks if t.type == tokenize.COMMENT}
    full = {n for n, t in comments.items() if not lines[n - 1][:t.start[1]].strip()}
    done, inserts = set(), {}
    for n, t in sorted(comments.items()):
        line = lines[n - 1]
        if n in done or len(line) <= MAX:
            continue
        col = t.start[1]
        if n in full:
            # the paragraph: neighbouring full-line comments at the same column
            def plain(k):
                c = lines[k - 1][col:]
                return (k in full and comments[k].start[1] == col and re.match(r'# \S', c)
                        and not PRAGMA.match(c) and not re.match(r'# ?[-=*#~]{3,}', c))
            if not plain(n):
                note(path, n, 'long comment that is not prose (banner, pragma)')
                continue
            a = b = n
            while plain(a - 1):
                a -= 1
            while plain(b + 1):
                b += 1
            words = ' '.join(lines[k - 1][col + 2:].strip() for k in range(a, b + 1))
            new = [' ' * col + '# ' + w for w in wrap(words, MAX - col - 2)]
            for k in range(a, b + 1):
                done.add(k)
                lines[k - 1] = None
            lines[a - 1] = '\n'.join(new)
            continue
        code = line[:col].rstrip()
        if len(code) > MAX:
            continue  # black first
        if PRAGMA.search(t.string):
            note(path, n, 'long line with a pragma comment')
            continue
        if n > 1 and lines[n - 2] is not None and lines[n - 2].rstrip().endswith('\\'):
            note(path, n, 'long trailing comment on a backslash continuation')
            continue
        ind = re.match(r'\s*', line).group()
        text = t.string.lstrip('#').strip()
        inserts[n] = [ind + '# ' + w for w in wrap(text, MAX - len(ind) - 2)]
        lines[n - 1] = code
    out = []
    for n, line in enumerate(lines, 1):
        out.extend(inserts.get(n, []))
        if line is not None:
            out.append(line)
    return '\n'.join(out)


# ------------------------------------------------------------------ 6. black + E203

def _string_lines(src):
    """Lines inside docstrings or multi-line strings (black is not asked about those)."""
    inside = set()
    for t in tokens(src):
        if t.type == tokenize.STRING and t.start[0] != t.end[0]:
            inside.update(range(t.start[0] + 1, t.end[0] + 1))
    return inside


def fix_code(src, path):
    skip = _string_lines(src)
    long_lines = [n for n, line in enumerate(src.split('\n'), 1)
                  if len(line) > MAX and n not in skip and not PRAGMA.search(line)]
    if not long_lines:
        return src
    cmd = [sys.executable, '-m', 'black', '-q', '-S', '-l', str(MAX), '-t', 'py311']
    for n in long_lines:
        cmd += ['--line-ranges', f'{n}-{n}']
    res = subprocess.run(cmd + ['-'], input=src, capture_output=True, text=True)
    if res.returncode != 0:
        note(path, long_lines[0], f'black failed: {res.stderr.strip()[:200]}')
        return src
    return fix_slices(res.stdout)


def fix_slices(src):
    """Close up the ' : ' of complex slices (E203; black writes them so)."""
    toks = tokens(src)
    ed = Edits(src)
    stack = []
    for i, t in enumerate(toks):
        if t.type == tokenize.OP and t.string in '([{':
            stack.append(t.string)
        elif t.type == tokenize.OP and t.string in ')]}':
            stack.pop()
        elif (t.type == tokenize.OP and t.string == ':' and stack and stack[-1] == '['
              ):
            p, nx = toks[i - 1], toks[i + 1]
            if p.end[0] == t.start[0] and p.end[1] < t.start[1] and p.string not in ',[':
                ed.replace(p.end, t.start, '')
                if nx.start[0] == t.end[0] and nx.start[1] > t.end[1] and nx.string not in ']':
                    ed.replace(t.end, nx.start, '')
    return ed.apply()


# ------------------------------------------------------------------ 7. long strings

def _split_at(f, body, room):
    """Index in body to split at (after a space, outside f-string fields), or None."""
    depth, best, i = 0, None, 0
    while i < len(body) and i <= room:
        c = body[i]
        if c == '\\':
            i += 2
            continue
        if f and c in '{}':
            if body[i:i + 2] in ('{{', '}}'):
                i += 2
                continue
            depth += 1 if c == '{' else -1
        elif c == ' ' and depth == 0 and i + 1 < len(body) and i + 1 <= room:
            best = i + 1
        i += 1
    return best if best and best > 10 else None


def _reflow_group(group, lines, depth):
    """
    Return new source for a run of adjacent string literals, re-wrapped at spaces, or None.

    The literals are joined (same value: adjacent literals concatenate) and cut again so
    that every line fits; a piece holding a single quote keeps double quotes (an escaped
    quote means the same under either quote).
    """
    parts = [string_parts(t.string) for t in group]
    if any(len(q) == 3 or p.lower() not in ('', 'f') for p, q, body in parts):
        return None
    f = any(p for p, _, _ in parts)
    if f and any(not p and re.search(r'[{}]', body) for p, _, body in parts):
        return None
    text = ''.join(body for _, _, body in parts)
    last = group[-1]
    trailing = len(lines[last.end[0] - 1]) - last.end[1]
    col = group[0].start[1] + (0 if depth else 1)
    pieces = []
    while text:
        room = MAX - col - 3
        if len(text) <= room - trailing:
            pieces.append(text)
            break
        at = _split_at(f, text, room)
        if at is None:
            return None
        pieces.append(text[:at])
        text = text[at:]
    out = []
    for piece in pieces:
        if "'" in piece and '"' in piece:
            return None
        q = '"' if "'" in piece else "'"
        out.append(('f' if f and re.search(r'[{}]', piece) else '') + q + piece + q)
    new = ('\n' + ' ' * col).join(out)
    return new if depth else '(' + new + ')'


def fix_strings(src, path):
    lines = src.split('\n')
    skip = _string_lines(src)
    toks = tokens(src)
    depth, groups, cur = 0, [], []
    for t in toks:
        if t.type == tokenize.STRING and t.start[0] == t.end[0] and t.start[0] not in skip:
            if cur and (cur[-1].end[0] + 1 != t.start[0] or cur[-1].start[1] != t.start[1]
                        or lines[t.start[0] - 1][:t.start[1]].strip()):
                groups.append((cur, depth))
                cur = []
            cur.append(t)
            continue
        if t.type == tokenize.NL and cur:
            continue
        if cur:
            groups.append((cur, depth))
            cur = []
        if t.type == tokenize.OP and t.string in '([{':
            depth += 1
        elif t.type == tokenize.OP and t.string in ')]}':
            depth -= 1
    ed = Edits(src)
    for group, d in groups:
        if not any(len(lines[t.start[0] - 1]) > MAX for t in group):
            continue
        if d == 0 and len(group) > 1:
            continue
        new = _reflow_group(group, lines, d)
        if new is None:
            note(path, group[0].start[0], 'long string with no split point')
            continue
        ed.replace(group[0].start, group[-1].end, new)
    return ed.apply()


# ------------------------------------------------------------------ behaviour check

class _Norm(ast.NodeTransformer):
    """AST with docstrings blanked, C408 calls as literals, import runs sorted."""

    def __init__(self):
        self.docs = []

    def _doc(self, node):
        body = node.body
        if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                and isinstance(body[0].value.value, str):
            words = re.findall(r'\w+', body[0].value.value.lower())
            if words[:1] in (['return'], ['returns']):
                words = words[1:]  # D401: 'Returns x' -> 'Return x', 'The x' -> 'Return the x'
            self.docs.append(words[1:])
            body[0].value.value = ''
        self.generic_visit(node)
        if isinstance(node, ast.Module):
            out, run = [], []
            for s in node.body + [None]:
                if isinstance(s, (ast.Import, ast.ImportFrom)):
                    if isinstance(s, ast.ImportFrom):
                        s.names.sort(key=lambda a: a.name)
                    run.append(s)
                    continue
                out.extend(sorted(run, key=ast.dump))
                run = []
                if s is not None:
                    out.append(s)
            node.body = out
        return node

    visit_Module = visit_ClassDef = visit_FunctionDef = visit_AsyncFunctionDef = _doc

    def visit_Call(self, node):
        self.generic_visit(node)
        if isinstance(node.func, ast.Name) and not node.args:
            if node.func.id == 'dict' and all(k.arg for k in node.keywords):
                return ast.Dict([ast.Constant(k.arg) for k in node.keywords],
                                [k.value for k in node.keywords])
            if node.func.id == 'list' and not node.keywords:
                return ast.List([], ast.Load())
            if node.func.id == 'tuple' and not node.keywords:
                return ast.Tuple([], ast.Load())
        return node


def normal(src):
    n = _Norm()
    tree = n.visit(ast.parse(src))
    return ast.dump(tree), n.docs


# ------------------------------------------------------------------ driver

def fix_source(src, path):
    for step in (fix_quotes, fix_literals, fix_slices):
        src = step(src)
    for step in (fix_imports, fix_docstrings, fix_comments, fix_code, fix_strings):
        src = step(src, path)
    return fix_quotes(src)


def python_files(paths):
    for p in map(Path, paths):
        if p.is_dir():
            yield from sorted(q for q in p.rglob('*.py') if '.venv' not in q.parts)
        elif p.suffix == '.py':
            yield p


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument('paths', nargs='+', help='files or folders (their *.py, recursively)')
    ap.add_argument('--check', action='store_true', help='list the files it would change')
    args = ap.parse_args(argv)
    changed = failed = 0
    for path in python_files(args.paths):
        old = path.read_text()
        start = len(NOTES)
        try:
            new = fix_source(old, str(path))
            if new.strip() and not new.endswith('\n'):
                new += '\n'
            if normal(new) != normal(old):
                raise ValueError('the AST changed (beyond docstrings, C408, import order)')
        except Exception as err:  # noqa: B902 - any failure leaves the file as it was
            del NOTES[start:]
            note(path, 1, f'NOT CHANGED: {err}')
            failed += 1
            continue
        if new != old:
            changed += 1
            if '__doc__' in new:
                note(path, 1, 'uses __doc__: check it copes with the new docstring layout')
            if not args.check:
                path.write_text(new)
            print(f'{"would fix" if args.check else "fixed"} {path}')
    if NOTES:
        print('\nleft for a hand fix:')
        print('\n'.join(NOTES))
    print(f'\n{changed} file(s) {"to change" if args.check else "changed"}, {failed} refused')
    return 1 if failed or (args.check and changed) else 0


if __name__ == '__main__':
    sys.exit(main())
