#!/usr/bin/env python3
"""Module cycles in the workspace's crates: a module may not import from one that imports from
it, directly or through others.

    tests/scripts/module_cycles.py [--skip DIR:PREFIX ...] [CRATE_SRC_DIR ...]

Default: `src/` and every `crates/*/src/`. `--skip src:drive` leaves out a cycle all of whose
modules lie under `drive` in the crate of `src`. A module is a source file (`a.rs`, `a/mod.rs`,
`a/b.rs`); its imports are the `crate::`, `super::` and `self::` paths of its code outside
comments and outside its `#[cfg(test)]` module. A path is resolved to the deepest module it
names, and a name re-exported by a module (`pub use x::Name`) to the module it comes from.
Declaring a child module (`mod x;`) is no import. Prints every cycle and exits 1 when there is
one, else prints one line and exits 0.
"""
import re
import sys
from pathlib import Path


def strip(text):
    """The code without comments, string and character literals, and the test module."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            i = n if j < 0 else j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            i = n if j < 0 else j + 2
        elif c == "r" and re.match(r'r#*"', text[i:]) and not (i and (text[i - 1].isalnum() or text[i - 1] == "_")):
            hashes = re.match(r"r(#*)\"", text[i:]).group(1)
            j = text.find('"' + hashes, i + 2 + len(hashes))
            out.append('""')
            i = n if j < 0 else j + 1 + len(hashes)
        elif c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            out.append('""')
            i = j + 1
        elif c == "'":
            m = re.match(r"'(\\.[^']*|[^'\\])'", text[i:])
            if m:
                out.append("' '")
                i += m.end()
            else:
                out.append(c)
                i += 1
        else:
            out.append(c)
            i += 1
    code = "".join(out)
    m = re.search(r"#\[cfg\(test\)\]\s*(pub\s+)?mod\s+\w+\s*\{", code)
    return code[: m.start()] if m else code


def modules(src):
    """{module path tuple: file} of the crate rooted at `src` (lib.rs or main.rs is ())."""
    out = {}
    for f in src.rglob("*.rs"):
        rel = f.relative_to(src).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "mod":
            parts = parts[:-1]
        if parts in (["lib"], ["main"]):
            parts = []
        out.setdefault(tuple(parts), f)
    return out


def expand_use(body):
    """`a::{b, c::{d, e}}` → ['a::b', 'a::c::d', 'a::c::e']."""
    body = body.strip()
    m = re.match(r"^(.*?)\{(.*)\}$", body, flags=re.S)
    if not m:
        return [re.sub(r"\s+as\s+\w+$", "", body)]
    prefix, inner = m.group(1), m.group(2)
    items, depth, cur = [], 0, ""
    for ch in inner:
        if ch == "{":
            depth += 1
        elif ch == "}":
            depth -= 1
        if ch == "," and depth == 0:
            items.append(cur)
            cur = ""
        else:
            cur += ch
    items.append(cur)
    out = []
    for it in items:
        if it.strip():
            out.extend(prefix + p for p in expand_use(it))
    return out


def paths(code):
    """Every path of `code` that starts at crate, super or self, as segment lists, and the
    names re-exported by its `pub use` statements ({name: path})."""
    found, reexports = [], {}
    for m in re.finditer(r"\b(pub(?:\([^)]*\))?\s+)?use\s+([^;]+);", code):
        for p in expand_use(m.group(2)):
            segs = [s.strip() for s in p.split("::") if s.strip()]
            if segs and segs[0] in ("crate", "super", "self"):
                found.append(segs)
                if m.group(1) and segs[-1] not in ("*", "self"):
                    reexports[segs[-1]] = segs
    code = re.sub(r"\buse\s+[^;]+;", "", code)
    for m in re.finditer(r"\b(?:crate|super|self)(?:\s*::\s*\w+)+", code):
        found.append([s.strip() for s in m.group(0).split("::")])
    return found, reexports


def resolve(mods, reexports, here, segs, is_dir):
    """The module a path used in module `here` names."""
    base = list(here)
    i = 0
    while i < len(segs) and segs[i] in ("crate", "super", "self"):
        if segs[i] == "crate":
            base = []
        elif segs[i] == "super":
            base = base[:-1]
        i += 1
    target = tuple(base)
    for s in segs[i:]:
        if target + (s,) in mods:
            target = target + (s,)
            continue
        # A name re-exported by `target`: follow it to its source (at most a few hops).
        seen = 0
        while s in reexports.get(target, {}) and seen < 8:
            src = reexports[target][s]
            nxt = resolve(mods, reexports, target, src, is_dir)
            if nxt == target:
                break
            target = nxt
            seen += 1
        break
    return target


def crate_cycles(src):
    mods = modules(src)
    code = {m: strip(f.read_text()) for m, f in mods.items()}
    parsed = {m: paths(c) for m, c in code.items()}
    reexports = {m: p[1] for m, p in parsed.items()}
    edges = {m: set() for m in mods}
    for m, (found, _) in parsed.items():
        is_dir = mods[m].name in ("mod.rs", "lib.rs", "main.rs")
        for segs in found:
            # `super` of a non-directory module file is its parent module; of mod.rs too.
            t = resolve(mods, reexports, m, segs, is_dir)
            if t != m and t in mods:
                edges[m].add(t)
    # Tarjan's strongly connected components.
    index, low, stack, on, comps = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(comp)

    sys.setrecursionlimit(10000)
    for v in sorted(mods):
        if v not in index:
            visit(v)
    name = lambda m: "::".join(m) or "(crate root)"
    out = []
    for comp in comps:
        members = sorted(comp)
        lines = [
            f"  {name(a)} -> {name(b)}"
            for a in members
            for b in sorted(edges[a])
            if b in comp
        ]
        out.append((src, [name(m) for m in members], lines))
    return out


def main():
    root = Path(__file__).resolve().parents[2]
    args, skips = sys.argv[1:], []
    while args and args[0] == "--skip":
        crate, prefix = args[1].split(":", 1)
        skips.append(((root / crate).resolve(), prefix))
        args = args[2:]
    dirs = [Path(a) for a in args] or [root / "src"] + sorted(root.glob("crates/*/src"))
    found = []
    for d in dirs:
        for src, members, lines in crate_cycles(d):
            skipped = any(
                Path(src).resolve() == crate
                and all(m == prefix or m.startswith(prefix + "::") for m in members)
                for crate, prefix in skips
            )
            if skipped:
                print(f"skipped: cycle in {src}: {', '.join(members)} (--skip)")
            else:
                found.append((src, members, lines))
    for src, members, lines in found:
        print(f"cycle in {src}: {', '.join(members)}")
        print("\n".join(lines))
    if found:
        sys.exit(1)
    print(f"no module cycles in {len(dirs)} crates")


if __name__ == "__main__":
    main()
