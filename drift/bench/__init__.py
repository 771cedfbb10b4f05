"""The solve-time benchmark of Section 4.2 against peers: ``python -m drift.bench``.

Modules
-------
:mod:`~drift.bench.cases`
    The six cases: the real-time paths and the peers that solve the same problems.
:mod:`~drift.bench.peers`
    :class:`DoMPCPeer`: Problem 1 posed in do-mpc.
:mod:`~drift.bench.timing`
    Interleaved runs, per-step statistics, ratios, agreement (:func:`run_benchmark`).
:mod:`~drift.bench.cli`
    The command line.

Speed is promised here, never in a test: every number is measured in one run,
beside its peers.
"""

from .cases import (
    CASE_NAMES,
    KOOPMAN_CASES,
    MODES,
    NMPC_CASES,
    PAPER_KMPC_MS,
    PAPER_NMPC_MS,
    BenchmarkCase,
    Scenario,
    build_cases,
    paper_scenarios,
)
from .cli import main
from .peers import DoMPCPeer
from .timing import (
    MEAN_RATIOS,
    RATIOS,
    TARGETS_MS,
    BenchmarkResult,
    TimingStats,
    agreement,
    format_table,
    machine_info,
    run_benchmark,
)

__all__ = [
    "CASE_NAMES",
    "KOOPMAN_CASES",
    "MODES",
    "NMPC_CASES",
    "PAPER_KMPC_MS",
    "PAPER_NMPC_MS",
    "BenchmarkCase",
    "Scenario",
    "build_cases",
    "paper_scenarios",
    "main",
    "DoMPCPeer",
    "MEAN_RATIOS",
    "RATIOS",
    "TARGETS_MS",
    "BenchmarkResult",
    "TimingStats",
    "agreement",
    "format_table",
    "machine_info",
    "run_benchmark",
]
