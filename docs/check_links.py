#!/usr/bin/env python3
"""Fails on broken internal links of the book: every relative Markdown link or
image in docs/src must name a file that exists, and a `#fragment` must match a heading
of that file (mdBook's anchor rule: lower case, spaces to hyphens, other
punctuation dropped). Links to the web and to `mailto:` are not checked. A link of a book page must
also stay inside docs/src (the repository's folders it needs are linked in:
`reports`, `checkpoints`, `record`, `screenshots`), or `mdbook serve` cannot show it.

Usage: python3 docs/check_links.py [docs/src] [MORE.md ...]   (e.g. README.md too)
"""

import os
import re
import sys
from pathlib import Path

# Links and images alike: an image's file must exist too.
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
HEADING = re.compile(r"^#{1,6}\s+(.*?)\s*#*\s*$")
FENCE = re.compile(r"^\s*(```|~~~)")


def anchors(path: Path) -> set[str]:
    """The heading anchors mdBook gives `path`'s headings."""
    out, seen, fenced = set(), {}, False
    for line in path.read_text(encoding="utf-8").splitlines():
        if FENCE.match(line):
            fenced = not fenced
            continue
        m = None if fenced else HEADING.match(line)
        if not m:
            continue
        # `_` is emphasis only at a word boundary; inside a word (ego_ours) it stays.
        text = re.sub(r"`|\*|(?<!\w)_(?=\w)|(?<=\w)_(?!\w)", "", m.group(1))
        slug = "".join(c for c in text.lower().replace(" ", "-") if c.isalnum() or c in "-_")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def links(path: Path):
    """(line number, target) of every link outside code blocks and spans."""
    fenced = False
    for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if fenced:
            continue
        for m in LINK.finditer(re.sub(r"`[^`]*`", "", line)):
            yield k, m.group(1)


def main() -> int:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).parent / "src")
    # rglob does not enter linked folders; the record's pages are chapters too.
    book = sorted(root.rglob("*.md")) + sorted((root / "record").rglob("*.md"))
    pages = book + [Path(f) for f in sys.argv[2:]]
    if not pages:
        print(f"no pages under {root}", file=sys.stderr)
        return 1
    broken = []
    for page in pages:
        for line, target in links(page):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target):
                continue
            file, _, frag = target.partition("#")
            dest = (page.parent / file).resolve() if file else page
            inside = os.path.normpath(page.parent / file) if file else str(page)
            if page in book and os.path.relpath(inside, root).startswith(".."):
                broken.append(f"{page}:{line}: {target}: leaves {root}, which `mdbook serve` cannot show")
            elif not dest.is_file():
                broken.append(f"{page}:{line}: {target}: no file {dest}")
            elif frag and dest.suffix == ".md" and frag not in anchors(dest):
                broken.append(f"{page}:{line}: {target}: no heading #{frag} in {dest.name}")
    for b in broken:
        print(b, file=sys.stderr)
    print(f"{len(pages)} pages, {len(broken)} broken internal links")
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
