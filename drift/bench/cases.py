"""The cases of the solve-time benchmark :mod:`drift.bench`: controllers, closed loops, scenarios.

The cases, each one controller on one closed loop of the paper, built once
(outside any timing) by :func:`build_cases`:

* on the loop of Section 4.1 (reference (36), dx0 = [-1.2, 0.2, -2]), Problem 1 with the soft
  constraints of :func:`drift.scenarios.dependable_nmpc` (``"soft"``: from dx0 the paper's hard
  Problem 1 has no solution): ``nmpc``, the SQP :class:`drift.control.sqp.SQPNMPC` with its work
  per step capped (:data:`BENCH_SQP`); ``nmpc_rti``, its real-time iteration
  :class:`drift.control.rti.RTINMPC`; ``peers.ipopt_reference``, the same problem with CasADi + IPOPT
  (:class:`drift.control.nmpc.NMPC`, its derivatives compiled: :meth:`~drift.control.nmpc.NMPC.compile_derivatives`);
  the CasADi ``nlpsol`` peers ``peers.casadi_sqp_<qp>`` and
  ``peers.fatrop`` (:func:`drift.bench.peers.casadi_peer`, :data:`CASADI_PEER_CASES`); and
  ``peers.do_mpc``, the paper's hard Problem 1 posed in do-mpc (:class:`drift.bench.peers.DoMPCPeer`,
  which poses hard constraints only);
* on the loop of Section 4.2 (reference (43), dx0 = [-1, 0.2, -2]): ``kmpc``,
  Problem 3 (35) with DAQP (:mod:`drift.koopman.daqp_mpc`);
  ``peers.cvxpy_clarabel``, Problem 2 (33)-(34) in cvxpy (DPP) with
  Clarabel; ``peers.clarabel_problem3``, Problem 3 with Clarabel, the
  reference path of ``kmpc``.

A case runs one or more :class:`Scenario` s: the nominal loop, and in full
mode also the perturbed plants of Figs. 9-10 and 16-17 and the disturbance
(47) (:func:`paper_scenarios`); the fast paths run each scenario several times (:data:`MODES`), the peers
once (:data:`PEER_REPEATS`).  Quick mode, notebook 09's, fits a time budget of tens of
seconds: the fast paths run the nominal loop three times (300 steps), the peers once and over
fewer steps (:data:`QUICK_PEER_STEPS`: they take up to 250 ms per step), and ``nmpc`` and
``nmpc_rti`` also run the five other cases once, over :data:`QUICK_SCENARIO_STEPS` steps, for
the RTI's closed-loop cost ratio on the six cases (those runs are kept out of the pooled
statistics: ``Scenario.pooled``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..control.base import Controller
from ..control.rti import RTINMPC
from ..scenarios import (
    KOOPMAN_DX0,
    NMPC_DX0,
    NMPC_REFERENCE,
    PAPER_CASE_LABELS,
    PAPER_DISTURBANCE,
    PAPER_PERTURBATIONS,
    dependable_nmpc,
    paper_koopman_design,
    paper_nmpc,
    reference_system,
)
from ..scenarios.dependable import DEPENDABLE_SQP
from ..simulation import Plant, perturbed_plant
from ..vehicle.transformed import TransformedSystem
from .peers import CASADI_PEERS, DoMPCPeer, casadi_peer

__all__ = [
    "PAPER_NMPC_MS",
    "PAPER_KMPC_MS",
    "NMPC_CASES",
    "KOOPMAN_CASES",
    "CASE_NAMES",
    "CASADI_PEER_CASES",
    "QUICK_PEER_STEPS",
    "QUICK_SCENARIO_STEPS",
    "BENCH_SQP",
    "MODES",
    "PEER_REPEATS",
    "PEER_STEP_BUDGET_S",
    "Scenario",
    "BenchmarkCase",
    "paper_scenarios",
    "build_cases",
]

PAPER_NMPC_MS = 512.0
"""Average NMPC computation time of the paper (ms, MATLAB R2015b, i7-10700)."""

PAPER_KMPC_MS = 4.5
"""Average Koopman-MPC computation time of the paper (ms)."""

NMPC_CASES = ("nmpc", "nmpc_rti", "peers.ipopt_reference", "peers.do_mpc")
"""Cases on the closed loop of Section 4.1 (Problem 1), fast paths first (the CasADi peers of
:data:`CASADI_PEER_CASES` are added by :func:`build_cases` where they can be set up)."""

CASADI_PEER_CASES = {"quick": tuple(CASADI_PEERS), "full": tuple(CASADI_PEERS)}
"""Mode -> the CasADi ``nlpsol`` peers (:data:`drift.bench.peers.CASADI_PEERS`) timed, as ``peers.<name>``."""

QUICK_PEER_STEPS = {
    "peers.ipopt_reference": 40,
    "peers.do_mpc": 40,
    "peers.cvxpy_clarabel": 100,
    "peers.clarabel_problem3": 100,
    "peers.casadi_sqp_qrqp": 10,
    "peers.casadi_sqp_osqp": 5,
    "peers.casadi_sqp_daqp": 5,
    "peers.casadi_sqp_hpipm": 40,
    "peers.fatrop": 40,
}
"""Peer -> closed-loop steps of its single run in quick mode (at most ``n_steps``).  The first steps are the
transient, the dearest part of the loop; the ratios to the fast paths compare the same steps
(:meth:`drift.bench.timing.BenchmarkResult.ratios`).  IPOPT and do-mpc take 10-40 ms per step there, the
CasADi ``sqpmethod`` peers 30-250 ms; fatrop 10-90 ms and hpipm, which fails in its first iteration, under
1 ms."""

QUICK_SCENARIO_STEPS = 80
"""Steps of the single runs of ``nmpc`` and ``nmpc_rti`` on the five cases besides the nominal one in quick
mode (the RTI's cost ratio by case; the transient, where most of the closed-loop cost accrues)."""

BENCH_SQP = DEPENDABLE_SQP
"""SQP settings of the ``nmpc`` case: the soft NMPC's (:data:`drift.scenarios.DEPENDABLE_SQP`), its work per
step capped (8 iterations, 6 backtracks), the best iterate kept and reported (``"sqp:iteration_cap"``) when a
cap is hit."""

KOOPMAN_CASES = ("kmpc", "peers.cvxpy_clarabel", "peers.clarabel_problem3")
"""Cases on the closed loop of Section 4.2 (Problems 2 and 3), fast path first."""

CASE_NAMES = NMPC_CASES + KOOPMAN_CASES
"""All cases, in the order of the tables."""

MODES = {"quick": (3, 3), "full": (5, 5)}
"""Mode -> (repeats of the fast paths' runs per scenario, NMPC side and Koopman side); the peers run
each scenario once (:data:`PEER_REPEATS`), in quick mode over fewer steps (:data:`QUICK_PEER_STEPS`)."""

PEER_STEP_BUDGET_S = 10.0
"""Seconds a step of a CasADi ``nlpsol`` peer may take before the benchmark records it as hung
(:attr:`BenchmarkCase.watchdog_s`): six times the slowest step measured of these peers (sqpmethod with
osqp, 1.7 s, in a ``--full`` run; the others stay under 0.3 s).  These peers run in a child process because
fatrop, given Problem 1 in stage order, does not return from some solves."""

PEER_REPEATS = 1
"""Runs of each scenario per peer in both modes (unless ``repeats`` is given): a peer's run costs up to
250 ms per step, and the ratios compare medians over the steps both cases timed, which one run per
scenario gives."""


@dataclass(frozen=True)
class Scenario:
    """One closed-loop setting of a case.

    Attributes
    ----------
    label : str
        ``"nominal"``, a label of :data:`drift.scenarios.PAPER_CASE_LABELS`
        or ``"disturbance (47)"``.
    plant : Plant, optional
        Simulated plant (``plant=`` of :func:`drift.simulation.simulate`);
        None is the nominal plant.
    disturbance : callable k -> ndarray (3,), optional
        Additive state disturbance (m/s, rad/s, m/s).
    n_steps : int, optional
        Closed-loop steps of its runs (>= 1); None: the case's ``n_steps``.
    repeats : int, optional
        Its runs (>= 1); None: the case's ``repeats``.
    pooled : bool
        Whether its runs enter the case's pooled statistics (:class:`drift.bench.timing.TimingStats`, the
        ratios and the per-step times); False: only its own ``by_scenario`` entry and the RTI's cost ratio.
    """

    label: str
    plant: Plant | None = None
    disturbance: Callable[[int], np.ndarray] | None = None
    n_steps: int | None = None
    repeats: int | None = None
    pooled: bool = True

    def __post_init__(self) -> None:
        for name in ("n_steps", "repeats"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or int(v) != v or v < 1):
                raise ValueError(f"Scenario.{name} must be None or an integer >= 1, got {v!r}")


@dataclass(frozen=True)
class BenchmarkCase:
    """One controller on its closed loop.

    Attributes
    ----------
    label : str
        Readable description (controller, problem, solver).
    system : TransformedSystem
        Nominal system: reference and constraints of the loop.
    controller : Controller
        Built once, outside the timing.
    dx0 : sequence of 3 floats
        Initial deviation (m/s, rad/s, m/s).
    n_steps : int
        Closed-loop steps per run (>= 1).
    repeats : int
        Runs of each scenario (>= 1).
    paper_ms : float
        The paper's average time of this controller class (ms).
    scenarios : tuple of Scenario
        Settings run in each repeat; the first is the nominal loop used by :func:`agreement`.
    setup_error : str
        Why the controller could not be built (a peer that refuses the problem); ``""`` if it was.  Such a
        case is recorded with its error and not timed.
    watchdog_s : float, optional
        Run the closed loops in a child process (:func:`drift.bench.isolation.simulate_watched`), a step
        that has not returned after this many seconds recorded as hung; None: in the benchmark's process.
    """

    label: str
    system: TransformedSystem
    controller: Controller
    dx0: Sequence[float]
    n_steps: int
    repeats: int
    paper_ms: float
    scenarios: tuple[Scenario, ...] = (Scenario("nominal"),)
    setup_error: str = ""
    watchdog_s: float | None = None

    def __post_init__(self) -> None:
        for name in ("n_steps", "repeats"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise ValueError(f"BenchmarkCase.{name} must be an integer >= 1, got {v!r}")
        if not self.scenarios:
            raise ValueError("BenchmarkCase.scenarios must not be empty")
        if self.watchdog_s is not None and not self.watchdog_s > 0:
            raise ValueError(f"BenchmarkCase.watchdog_s must be None or > 0, got {self.watchdog_s!r}")


def paper_scenarios(system: TransformedSystem, n_steps: int) -> tuple[Scenario, ...]:
    """Nominal loop, the perturbed plants of Figs. 9-10 / 16-17 and the disturbance (47) on the nominal plant.

    Parameters
    ----------
    system : TransformedSystem
        The nominal system of the loop.
    n_steps : int
        Steps per run (length of the disturbance sequence).

    Returns
    -------
    tuple of Scenario
        Nominal first, then the cases of :data:`drift.scenarios.PAPER_CASE_LABELS`, then the disturbance.
    """
    out = [
        Scenario(label)
        if label == "nominal"
        else Scenario(label, perturbed_plant(system, **PAPER_PERTURBATIONS[label]))
        for label in PAPER_CASE_LABELS
    ]
    out.append(Scenario("disturbance (47)", None, PAPER_DISTURBANCE.function(0, n_steps)))
    return tuple(out)


def build_cases(mode: str = "quick", n_steps: int = 300, repeats: int | None = None) -> dict[str, BenchmarkCase]:
    """The six cases of the module docstring, built once.

    Parameters
    ----------
    mode : {"quick", "full"}
        See :data:`MODES`; ``"full"`` adds the scenarios of :func:`paper_scenarios`.
    n_steps : int
        Closed-loop steps per run (300 = 3 s in the paper).
    repeats : int, optional
        Runs of each scenario for every case, instead of the mode's.

    Raises
    ------
    ValueError
        Unknown mode, or ``n_steps`` / ``repeats`` not a positive integer.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {sorted(MODES)}, got {mode!r}")
    for name, v in (("n_steps", n_steps), ("repeats", repeats)):
        if v is not None and (isinstance(v, bool) or int(v) != v or v < 1):
            raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
    rep_nmpc, rep_kmpc = MODES[mode] if repeats is None else (int(repeats), int(repeats))
    system = reference_system(NMPC_REFERENCE)
    design = paper_koopman_design()
    sides = {}
    for side, sys_ in (("nmpc", system), ("kmpc", design.system)):
        sides[side] = paper_scenarios(sys_, n_steps) if mode == "full" else (Scenario("nominal"),)
    loop_n = dict(
        system=system,
        dx0=NMPC_DX0,
        n_steps=int(n_steps),
        repeats=rep_nmpc,
        paper_ms=PAPER_NMPC_MS,
        scenarios=sides["nmpc"],
    )
    loop_k = dict(
        system=design.system,
        dx0=KOOPMAN_DX0,
        n_steps=int(n_steps),
        repeats=rep_kmpc,
        paper_ms=PAPER_KMPC_MS,
        scenarios=sides["kmpc"],
    )
    quick = mode == "quick"
    if quick:  # the five other cases once each, for the RTI's cost ratio (outside the pooled statistics)
        steps = min(int(n_steps), QUICK_SCENARIO_STEPS)
        extra = tuple(replace(sc, n_steps=steps, repeats=1, pooled=False) for sc in paper_scenarios(system, steps))
        fast_n = dict(loop_n, scenarios=loop_n["scenarios"] + extra[1:])
    else:
        fast_n = loop_n
    soft_sqp = dependable_nmpc("soft", system, sqp=BENCH_SQP)
    soft_ref = soft_sqp.reference
    soft_ref.compile_derivatives()  # IPOPT's derivatives compiled before any timing (the reference at its fastest)
    cases = {
        "nmpc": BenchmarkCase("NMPC, Problem 1 (soft), condensed SQP + DAQP, capped", controller=soft_sqp, **fast_n),
        "nmpc_rti": BenchmarkCase(
            "NMPC, Problem 1 (soft), real-time iteration", controller=RTINMPC(soft_ref, DEPENDABLE_SQP), **fast_n
        ),
        "peers.ipopt_reference": BenchmarkCase(
            "NMPC, Problem 1 (soft), CasADi + IPOPT (reference)", controller=soft_ref, **loop_n
        ),
        "peers.do_mpc": BenchmarkCase(
            "NMPC, Problem 1 (hard, the paper's), do-mpc + IPOPT", controller=DoMPCPeer(paper_nmpc(system)), **loop_n
        ),
        "kmpc": BenchmarkCase("Koopman-MPC, Problem 3, DAQP", controller=design.controller(solver="daqp"), **loop_k),
        "peers.cvxpy_clarabel": BenchmarkCase(
            "Koopman-MPC, Problem 2, cvxpy + Clarabel", controller=design.controller(solver="cvxpy"), **loop_k
        ),
        "peers.clarabel_problem3": BenchmarkCase(
            "Koopman-MPC, Problem 3, Clarabel (reference)", controller=design.controller(solver="clarabel"), **loop_k
        ),
    }
    for name in CASADI_PEER_CASES[mode]:
        peer = CASADI_PEERS[name]
        try:
            ctrl, error = casadi_peer(soft_ref, *peer), ""
        except RuntimeError as exc:
            lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
            ctrl, error = soft_ref, next((ln for ln in lines if "Assertion" in ln), lines[-1] if lines else "")[:300]
        cases[f"peers.{name}"] = BenchmarkCase(
            f"NMPC, Problem 1 (soft), CasADi {peer.plugin} {peer.options.get('qpsol', '')}".strip()
            + (", stage-wise NLP" if peer.layout == "stage_wise" else ""),
            controller=ctrl,
            setup_error=error,
            watchdog_s=PEER_STEP_BUDGET_S,
            **loop_n,
        )
    for name in [n for n in cases if n.startswith("peers.")]:  # once per scenario; quick: over fewer steps
        once = {} if repeats is not None else {"repeats": PEER_REPEATS}
        steps = {"n_steps": min(int(n_steps), QUICK_PEER_STEPS[name])} if quick else {}
        cases[name] = replace(cases[name], **steps, **once)
    return cases
