"""The solve-time benchmark of Section 4.2 against peers: ``python -m drift.bench``.

Modules
-------
:mod:`~drift.bench.cases`
    The six cases: the real-time paths and the peers that solve the same problems.
:mod:`~drift.bench.peers`
    :class:`DoMPCPeer`: Problem 1 posed in do-mpc; :func:`casadi_peer`: its NLP solved by other CasADi plugins.
:mod:`~drift.bench.isolation`
    :func:`simulate_watched`: a peer's closed loop in a child process, a solve that never returns recorded.
:mod:`~drift.bench.timing`
    Interleaved runs, per-step statistics, ratios, agreement (:func:`run_benchmark`).
:mod:`~drift.bench.cli`
    The command line.

Speed is promised here, never in a test: every number is measured in one run,
beside its peers.
"""

from .cases import (
    BENCH_SQP,
    CASADI_PEER_CASES,
    CASE_NAMES,
    KOOPMAN_CASES,
    MODES,
    NMPC_CASES,
    PAPER_KMPC_MS,
    PAPER_NMPC_MS,
    PEER_REPEATS,
    PEER_STEP_BUDGET_S,
    QUICK_PEER_STEPS,
    QUICK_SCENARIO_STEPS,
    BenchmarkCase,
    Scenario,
    build_cases,
    paper_scenarios,
)
from .cli import main
from .isolation import WatchedRun, simulate_watched
from .peers import CASADI_PEERS, PEER_LAYOUTS, CasadiPeer, DoMPCPeer, PeerLayout, StageWiseSolver, casadi_peer
from .timing import (
    BENCH_BLAS_THREADS,
    MEAN_RATIOS,
    RATIOS,
    RTI_COST_TOLERANCE,
    TARGET_RATIOS,
    TARGETS_MAX_MS,
    TARGETS_MS,
    BenchmarkResult,
    TimingStats,
    agreement,
    closed_loop_cost,
    format_table,
    machine_info,
    repeat_floor,
    run_benchmark,
)

__all__ = [
    "BENCH_SQP",
    "CASADI_PEER_CASES",
    "QUICK_PEER_STEPS",
    "QUICK_SCENARIO_STEPS",
    "CASADI_PEERS",
    "PEER_LAYOUTS",
    "PEER_REPEATS",
    "PEER_STEP_BUDGET_S",
    "CasadiPeer",
    "PeerLayout",
    "StageWiseSolver",
    "WatchedRun",
    "casadi_peer",
    "simulate_watched",
    "RTI_COST_TOLERANCE",
    "TARGETS_MAX_MS",
    "TARGET_RATIOS",
    "closed_loop_cost",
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
    "BENCH_BLAS_THREADS",
    "MEAN_RATIOS",
    "RATIOS",
    "TARGETS_MS",
    "BenchmarkResult",
    "TimingStats",
    "agreement",
    "format_table",
    "machine_info",
    "repeat_floor",
    "run_benchmark",
]
