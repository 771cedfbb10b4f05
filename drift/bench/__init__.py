"""The solve-time benchmark of Section 4.2 against peers (``python -m drift.bench``): :func:`build_cases`,
:func:`run_benchmark`, :func:`format_table`. Speed is promised here, never in a test, each number measured beside its
peers in one run.
"""

from .cases import PAPER_KMPC_MS, PAPER_NMPC_MS, build_cases
from .cli import main
from .timing import BenchmarkResult, format_table, run_benchmark

__all__ = ["build_cases", "run_benchmark", "format_table", "BenchmarkResult", "main", "PAPER_NMPC_MS", "PAPER_KMPC_MS"]
