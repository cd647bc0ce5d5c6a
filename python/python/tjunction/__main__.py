"""``python -m tjunction ARGS``: the ``tjunction-policies`` command line, in-process."""

import sys

from . import run

try:
    run(sys.argv[1:])
except ValueError as e:
    print(f"error: {e}", file=sys.stderr)
    sys.exit(1)
