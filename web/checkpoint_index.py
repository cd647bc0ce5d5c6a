#!/usr/bin/env python3
"""Prints the index of the checkpoints in DIR that the page fetches
(`dist/checkpoints/index.json`, written by web/build.sh): the names of the
manifests `NAME.json` (not the trainer's resume states, `*.resume.json`) that
have weights `NAME.safetensors` beside them, sorted, as a JSON array.

This is the rule of the viewer's directory scan (`Catalogue::scan` in
app/src/checkpoints.rs); the test `the_python_index_is_the_desktop_scan` in
web/src/shipped.rs checks that the two agree. It is a script, not a Rust
binary, so that building the page compiles no native viewer.

Usage: python3 web/checkpoint_index.py DIR > index.json
"""

import json
import sys
from pathlib import Path

RESUME_SUFFIX = ".resume.json"


def index(directory: Path) -> list[str]:
    names = []
    for path in directory.iterdir():
        name = path.name
        if not name.endswith(".json") or name.endswith(RESUME_SUFFIX):
            continue
        stem = name[: -len(".json")]
        if (directory / f"{stem}.safetensors").is_file():
            names.append(stem)
    # Byte order, as Rust's String sort.
    return sorted(names, key=lambda n: n.encode())


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: checkpoint_index.py DIR", file=sys.stderr)
        return 2
    directory = Path(argv[1])
    try:
        names = index(directory)
    except OSError as e:
        print(f"error: cannot list checkpoint directory {directory}: {e}", file=sys.stderr)
        return 1
    print(json.dumps(names, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
