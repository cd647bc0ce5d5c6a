#!/usr/bin/env python3
"""The workspace's layout rules, checked from the sources alone.

- No Rust file under a crate's `src/` over 800 lines (its test module counted);
  `examples/` and `tests/` aside.
- No function in a crate's `src/` over 120 lines (test modules aside).
- No two files that import each other: file A names an item of file B
  (`use crate::..`, `use super::..`, or a `crate::`/`super::` path in the
  code) and B names one of A. A module's `mod.rs`/`lib.rs` declaring and
  re-exporting its children is not an import of them.

Run from anywhere: `python3 scripts/check_layout.py` (exit 1 with the
offenders listed). `--report` also prints the longest files and functions.
"""

from __future__ import annotations

import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
CRATES = ["core", "policies", "app", "web", "python"]
MAX_FILE_LINES = 800
MAX_FN_LINES = 120

FN = re.compile(r"^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?fn\s+([A-Za-z_0-9]+)")
CHAR = re.compile(r"'(\\.|[^\\'])'")


def strip_code(lines: list[str]) -> list[str]:
    """The lines with comments, strings and char literals blanked out."""
    out = []
    block = False
    in_str = False
    raw_hashes = None
    for line in lines:
        keep = []
        i = 0
        while i < len(line):
            c = line[i]
            if block:
                if line.startswith("*/", i):
                    block = False
                    i += 2
                else:
                    i += 1
                continue
            if raw_hashes is not None:
                end = '"' + "#" * raw_hashes
                if line.startswith(end, i):
                    raw_hashes = None
                    i += len(end)
                else:
                    i += 1
                continue
            if in_str:
                if c == "\\":
                    i += 2
                    continue
                if c == '"':
                    in_str = False
                i += 1
                continue
            if line.startswith("//", i):
                break
            if line.startswith("/*", i):
                block = True
                i += 2
                continue
            m = re.match(r'r(#*)"', line[i:])
            if m and (i == 0 or not (line[i - 1].isalnum() or line[i - 1] == "_")):
                raw_hashes = len(m.group(1))
                i += len(m.group(0))
                continue
            if c == '"':
                in_str = True
                i += 1
                continue
            if c == "'":
                m = CHAR.match(line, i)
                if m:
                    i += len(m.group(0))
                    continue
            keep.append(c)
            i += 1
        out.append("".join(keep))
    return out


def test_module_start(code: list[str]) -> int:
    """Index of a trailing `#[cfg(test)] mod tests {` block, or len(code)."""
    for i, line in enumerate(code):
        if line.strip() == "#[cfg(test)]" and i + 1 < len(code) and re.match(r"\s*mod\s+\w+\s*\{", code[i + 1]):
            return i
    return len(code)


def functions(code: list[str]):
    """(length, first line, name) of every function with a body."""
    for i, line in enumerate(code):
        m = FN.match(line)
        if not m:
            continue
        depth = 0
        started = False
        for j in range(i, len(code)):
            s = code[j]
            if not started and ";" in s and "{" not in s:
                break
            for ch in s:
                if ch == "{":
                    depth += 1
                    started = True
                elif ch == "}":
                    depth -= 1
            if started and depth == 0:
                yield j - i + 1, i + 1, m.group(6)
                break


def module_files(src: pathlib.Path) -> dict[tuple[str, ...], pathlib.Path]:
    """Module path (inside the crate) -> file."""
    mods = {}
    for p in src.rglob("*.rs"):
        rel = p.relative_to(src).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "mod":
            parts = parts[:-1]
        if parts in (["lib"], ["main"]):
            parts = []
        mods[tuple(parts)] = p
    return mods


def module_of(src: pathlib.Path, p: pathlib.Path) -> tuple[str, ...]:
    parts = list(p.relative_to(src).with_suffix("").parts)
    if parts[-1] == "mod" or parts in (["lib"], ["main"]):
        parts = parts[:-1]
    return tuple(parts)


USE = re.compile(r"(\bpub(?:\([^)]*\))?\s+)?\buse\s+([^;]+);", re.S)
PATH = re.compile(r"\b((?:crate|super|self)(?:::[A-Za-z_][A-Za-z_0-9]*)+)")


def expand(tree: str) -> list[str]:
    """`a::{b, c::{d, e}}` -> [a::b, a::c::d, a::c::e]."""
    tree = re.sub(r"\s+", "", tree)
    depth = 0
    for i, ch in enumerate(tree):
        if ch == "{":
            if depth == 0:
                prefix = tree[:i]
                inner = tree[i + 1 : tree.rindex("}")]
                parts, d, start = [], 0, 0
                for k, c in enumerate(inner):
                    if c == "{":
                        d += 1
                    elif c == "}":
                        d -= 1
                    elif c == "," and d == 0:
                        parts.append(inner[start:k])
                        start = k + 1
                parts.append(inner[start:])
                out = []
                for part in parts:
                    if part:
                        out.extend(prefix + x for x in expand(part))
                return out
            depth += 1
    return [tree.split(" as ")[0]]


def imported_files(src, mods, p, code) -> set[pathlib.Path]:
    here = module_of(src, p)
    text = "\n".join(code)
    paths = []
    # A re-export (`pub use`) is not an import: it names the item for others.
    for m in USE.finditer(text):
        if not m.group(1):
            paths.extend(expand(m.group(2)))
    text = USE.sub(" ", text)
    paths.extend(m.group(1) for m in PATH.finditer(text))
    # Paths relative to this module: `child::item`, after `mod child;`.
    children = {k[-1] for k in mods if len(k) == len(here) + 1 and k[: len(here)] == here}
    if children:
        rel = re.compile(r"(?<![:\w])((?:" + "|".join(sorted(children)) + r")(?:::[A-Za-z_][A-Za-z_0-9]*)+)")
        paths.extend("self::" + m.group(1) for m in rel.finditer(text))
    found = set()
    for path in paths:
        segs = path.split("::")
        if segs[0] == "crate":
            base, rest = [], segs[1:]
        elif segs[0] in ("super", "self"):
            base = list(here)
            rest = segs
            while rest and rest[0] in ("super", "self"):
                if rest[0] == "super" and base:
                    base.pop()
                rest = rest[1:]
        else:
            continue
        # The deepest module the path names is the file it imports from.
        best = None
        for k in range(len(rest), -1, -1):
            key = tuple(base + rest[:k])
            if key in mods:
                best = mods[key]
                break
        if best is None or best == p:
            continue
        # A parent declaring its children is not an import; a child naming
        # its parent module is (it names the parent's own items).
        found.add(best)
    return found


def main() -> int:
    report = "--report" in sys.argv
    problems = []
    all_files = []
    all_fns = []
    for crate in CRATES:
        src = ROOT / crate / "src"
        if not src.is_dir():
            continue
        mods = module_files(src)
        imports = {}
        for p in sorted(src.rglob("*.rs")):
            lines = p.read_text().splitlines()
            code = strip_code(lines)
            rel = p.relative_to(ROOT)
            all_files.append((len(lines), str(rel)))
            if len(lines) > MAX_FILE_LINES:
                problems.append(f"{rel}: {len(lines)} lines (at most {MAX_FILE_LINES})")
            body = code[: test_module_start(code)]
            for n, line, name in functions(body):
                all_fns.append((n, f"{rel}:{line}", name))
                if n > MAX_FN_LINES:
                    problems.append(f"{rel}:{line}: fn {name} is {n} lines (at most {MAX_FN_LINES})")
            imports[p] = imported_files(src, mods, p, body)
        for a, targets in imports.items():
            for b in targets:
                if a < b and a in imports.get(b, ()):
                    problems.append(f"{a.relative_to(ROOT)} <-> {b.relative_to(ROOT)}: the two files import each other")
    if report:
        print("longest files:")
        for n, f in sorted(all_files, reverse=True)[:8]:
            print(f"  {n:5} {f}")
        print("longest functions:")
        for n, at, name in sorted(all_fns, reverse=True)[:8]:
            print(f"  {n:5} {name} ({at})")
    for line in problems:
        print(line)
    if problems:
        print(f"check_layout: {len(problems)} problem(s)")
        return 1
    print(f"check_layout: {len(all_files)} files, {len(all_fns)} functions: none too long, no two files importing each other")
    return 0


if __name__ == "__main__":
    sys.exit(main())
