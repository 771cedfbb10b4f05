"""``python -m drift.bench``: run the solve-time benchmark (:func:`drift.bench.cli.main`)."""

from .cli import main

if __name__ == "__main__":
    raise SystemExit(main())
