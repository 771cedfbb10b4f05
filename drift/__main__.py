"""``python -m drift <command>``: ``report`` (:func:`drift.report.main`), ``bench`` (:func:`drift.bench.cli.main`) or
``simulate`` (:func:`drift.cli.simulate_main`); ``python -m drift <command> --help`` lists a command's options."""

from __future__ import annotations

import sys
from collections.abc import Sequence

__all__ = ["COMMANDS", "main"]

COMMANDS = {
    "report": "write paper/REPRODUCTION.md from paper/claims.json and figures/results.json",
    "bench": "time the real-time controllers against their peers",
    "simulate": "run one closed loop of a controller (paper, soft or offset_free) on a perturbed plant",
}
"""Command -> one-line description."""


def main(argv: Sequence[str] | None = None) -> int:
    """Dispatch ``python -m drift <command> [options]``: the command's exit status, 2 for a missing or unknown one.

    Parameters
    ----------
    argv : sequence of str, optional
        The command and its options. Default: ``sys.argv[1:]``.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print("usage: python -m drift {" + ",".join(COMMANDS) + "} [options]\n")
        for name, text in COMMANDS.items():
            print(f"  {name:8} {text}")
        return 0 if args else 2
    command, rest = args[0], args[1:]
    if command == "report":
        from .report import main as run
    elif command == "bench":
        from .bench.cli import main as run
    elif command == "simulate":
        from .cli import simulate_main as run
    else:
        print(f"python -m drift: unknown command {command!r}; choose from {sorted(COMMANDS)}", file=sys.stderr)
        return 2
    return run(rest, prog=f"python -m drift {command}")


if __name__ == "__main__":
    raise SystemExit(main())
