"""Run a command and record its wall time and the CPU time of its process tree.

Usage: ``python tools/timed.py TIMEFILE -- COMMAND [ARG ...]``

Runs COMMAND (its output goes where this script's goes), then writes one line to TIMEFILE:
``<wall seconds> <CPU seconds>``, the CPU time being user + system time of COMMAND and of every
descendant process that was waited for (``getrusage(RUSAGE_CHILDREN)``: a notebook's kernel and the
worker processes of its sweeps, which joblib's executor joins when the kernel exits).  Exits with
COMMAND's exit status.  ``make figures`` prints both numbers per notebook: on a machine with c cores
the notebooks cannot finish in less than their CPU time over c.

``python tools/timed.py --total TIMEFILE ...`` prints the sum of the CPU times of the files.
"""

from __future__ import annotations

import resource
import subprocess
import sys
import time
from pathlib import Path


def _usage() -> int:
    print(__doc__.split("\n\n")[1], file=sys.stderr)
    return 2


def main(argv: list[str]) -> int:
    if len(argv) >= 2 and argv[0] == "--total":
        cpu = sum(float(Path(name).read_text().split()[1]) for name in argv[1:])
        print(f"{cpu:.0f}")
        return 0
    if len(argv) < 3 or argv[1] != "--":
        return _usage()
    start = time.perf_counter()
    code = subprocess.call(argv[2:])
    wall = time.perf_counter() - start
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    Path(argv[0]).write_text(f"{wall:.1f} {usage.ru_utime + usage.ru_stime:.1f}\n")
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
