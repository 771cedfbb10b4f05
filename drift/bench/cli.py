"""Solve-time benchmark of Section 4.2 (last paragraph): ``python -m drift.bench`` (or ``python -m drift bench``)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from ..arguments import bounded
from .cases import build_cases
from .timing import format_table, run_benchmark

__all__ = ["main"]


def main(argv: Sequence[str] | None = None, prog: str = "python -m drift.bench") -> int:
    """``python -m drift.bench [--full] [--json] [--output PATH] [--steps N] [--repeats N]``; exit status 0 (argparse
    exits with 2 on bad arguments).

    Parameters
    ----------
    argv : sequence of str, optional
        Default: ``sys.argv[1:]``.
    prog : str
        Program name in the usage text.
    """
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument(
        "--full",
        action="store_true",
        help="the paper's six cases, 5 runs of each for the fast paths, one per peer (tens of minutes)",
    )
    parser.add_argument("--json", action="store_true", help="print the JSON form instead of the table")
    parser.add_argument("--output", type=Path, help="also write the JSON form to this file")
    parser.add_argument("--steps", type=bounded(1, integer=True), default=300, help="closed-loop steps per run (300)")
    parser.add_argument("--repeats", type=bounded(1, integer=True), help="runs of each scenario, instead of the mode's")
    args = parser.parse_args(argv)
    if args.output is not None and args.output.is_dir():
        parser.error(f"--output {args.output} is a directory")
    mode = "full" if args.full else "quick"
    result = run_benchmark(build_cases(mode, args.steps, args.repeats), mode)
    data = result.as_dict()
    text = json.dumps(data, indent=1, sort_keys=True)
    if args.output is not None:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(text + "\n")
    print(text if args.json else format_table(result), file=sys.stdout)
    return 0
