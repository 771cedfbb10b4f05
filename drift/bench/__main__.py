"""``python -m drift.bench``: run the solve-time benchmark (:func:`drift.bench.cli.main`)."""

from .cli import main

__all__: list[str] = []

if __name__ == "__main__":
    raise SystemExit(main())
