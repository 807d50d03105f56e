"""The ``fourbar`` console script's first frame. The command line's modules take about 1.5 s to
load (numpy, scipy, numba, matplotlib); a Ctrl-C then ends like any other interrupt of a command,
with one line and exit status 130, not a traceback of the import in progress."""

from __future__ import annotations

import os
import sys


def entry() -> None:
    try:
        from compare.cli import entry as command_line
    except KeyboardInterrupt:
        print("fourbar: interrupted", file=sys.stderr)
        sys.stderr.flush()
        os._exit(130)
    command_line()
