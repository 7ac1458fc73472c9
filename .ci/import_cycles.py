#!/usr/bin/env python3
"""Import circles between the files of src/ (docs/architecture.md §2: dependencies run one way).

An edge a -> b is a path `crate::…`, `super::…` or `self::…` in file a (test modules excluded)
that resolves to file b, or, in a mod.rs/lib.rs, a child module named in code (a `pub use`
re-export is the module's facade, not a dependency). Finds the strongly connected components;
exits 1 and prints each circle's edges when there is one. `--edges` lists every edge.
Usage: python3 .ci/import_cycles.py [src] [--edges]"""
import os, re, sys
args = [a for a in sys.argv[1:] if not a.startswith('--')]
root = args[0] if args else 'src'
files = {}
for d, _, fs in os.walk(root):
    for f in fs:
        if f.endswith('.rs'):
            p = os.path.join(d, f)
            rel = os.path.relpath(p, root)[:-3]
            parts = rel.split(os.sep)
            if parts[-1] in ('mod', 'lib', 'main'):
                parts = parts[:-1]
            files[tuple(parts)] = p
def strip_tests(text):
    # drop `#[cfg(test)] mod tests { … }` (test code may import freely)
    i = text.find('#[cfg(test)]\nmod tests')
    return text if i < 0 else text[:i]
def resolve(path):
    # longest prefix of path that is a file module
    for n in range(len(path), 0, -1):
        if tuple(path[:n]) in files:
            return tuple(path[:n])
    return None
edges = {}
for mod, p in files.items():
    text = strip_tests(open(p).read())
    text = re.sub(r'//[^\n]*', '', text)
    deps = set()
    # expand `use a::{b, c::{d}}` roughly: collect crate:: and super:: paths
    for m in re.finditer(r'\b(crate|super|self)((?:::\{[^;]*?\}|::[A-Za-z_][A-Za-z0-9_]*)+)', text):
        head, tail = m.group(1), m.group(2)
        base = list(mod) if files[mod].endswith(('mod.rs','lib.rs')) else list(mod[:-1]) + [mod[-1]]
        if head == 'crate': start = []
        elif head == 'self': start = list(mod)
        else:
            start = list(mod[:-1])
        # split braces: take the segments before '{' and each first ident inside braces
        pre = tail.split('{')[0]
        segs = [s for s in pre.split('::') if s]
        inner = []
        if '{' in tail:
            body = tail[tail.index('{')+1:]
            for item in re.split(r',', body):
                item = item.strip().strip('{}').strip()
                if item:
                    inner.append([s for s in re.split(r'::', item.split(' ')[0]) if s and s != '{'])
        cands = [segs + i[:2] for i in inner] if inner else [segs]
        for c in cands:
            c = [s for s in c if re.match(r'^[A-Za-z_]\w*$', s)]
            t = resolve(start + c)
            if t is not None and t != mod and t != ():
                deps.add(t)
    # A parent (mod.rs/lib.rs) names its children bare (`fk::ForwardKinematics`); a `pub use`
    # re-export is the module's facade, not a dependency of its code.
    if p.endswith(('mod.rs', 'lib.rs')):
        children = re.findall(r'^\s*(?:pub(?:\([^)]*\))?\s+)?mod\s+(\w+)\s*;', text, re.M)
        code = '\n'.join(l for l in text.split('\n') if not re.match(r'\s*pub(\([^)]*\))?\s+use\b', l) and not re.match(r'\s*(pub(\([^)]*\))?\s+)?mod\s', l))
        for ch in children:
            if re.search(r'(?<![\w:])' + ch + r'::', code) and tuple(list(mod) + [ch]) in files:
                deps.add(tuple(list(mod) + [ch]))
    edges[mod] = deps
def name(m): return '::'.join(m) or 'crate'
if '--edges' in sys.argv:
    for m in sorted(edges):
        for d in sorted(edges[m]):
            print(f'{name(m)} -> {name(d)}')
# Tarjan SCC
idx, low, st, on, out, c = {}, {}, [], set(), [], [0]
def sc(v):
    idx[v] = low[v] = c[0]; c[0] += 1; st.append(v); on.add(v)
    for w in edges.get(v, ()):
        if w not in idx: sc(w); low[v] = min(low[v], low[w])
        elif w in on: low[v] = min(low[v], idx[w])
    if low[v] == idx[v]:
        comp = []
        while True:
            w = st.pop(); on.discard(w); comp.append(w)
            if w == v: break
        if len(comp) > 1: out.append(comp)
sys.setrecursionlimit(10000)
for v in list(edges):
    if v not in idx: sc(v)
for comp in out:
    print('cycle:', ', '.join(sorted(name(m) for m in comp)))
    for m in comp:
        for d in edges[m]:
            if d in comp: print(f'   {name(m)} -> {name(d)}')
print(f'{len(files)} files, {sum(len(v) for v in edges.values())} edges, {len(out)} cycles')
sys.exit(1 if out else 0)
