"""The cases of the solve-time benchmark, one controller on one closed loop of the paper each, built once outside any
timing (:func:`build_cases`), each with the problem it solves (:class:`Problem`, read off its controller).

Section 4.1's loop runs Problem 1 with soft constraints (from dx0 the paper's hard one has no solution): ``nmpc`` (the
capped SQP), ``nmpc_rti``, ``peers.ipopt_reference`` and the CasADi peers; and the paper's hard Problem 1:
``nmpc_hard`` (the SQP of :func:`~drift.scenarios.paper_nmpc`) and ``peers.do_mpc``. Section 4.2's loop: ``kmpc``
(Problem 3, DAQP), ``peers.cvxpy_clarabel`` (Problem 2) and ``peers.clarabel_problem3``. Full mode adds the perturbed
plants and the disturbance (47); quick mode (notebook 09) runs the peers over fewer steps, and ``nmpc`` and
``nmpc_rti`` once on the other cases for the RTI's cost ratio, outside the pooled statistics.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..control.base import Controller
from ..control.nmpc import NMPC
from ..koopman.daqp_mpc import DaqpKoopmanMPC
from ..koopman.mpc import KoopmanMPC
from ..realtime.rti import RTINMPC
from ..realtime.sqp import SQPNMPC
from ..scenarios import (
    KOOPMAN_DX0,
    NMPC_DX0,
    NMPC_REFERENCE,
    PAPER_CASE_LABELS,
    PAPER_DISTURBANCE,
    PAPER_PERTURBATIONS,
    dependable_nmpc,
    paper_kmpc,
    paper_koopman_design,
    paper_nmpc,
    reference_system,
    same_problem,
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
    "FAST_PATHS",
    "CASADI_PEER_CASES",
    "QUICK_PEER_STEPS",
    "QUICK_SCENARIO_STEPS",
    "BENCH_SQP",
    "MODES",
    "PEER_REPEATS",
    "PEER_STEP_BUDGET_S",
    "Scenario",
    "Problem",
    "problem_label",
    "problem_of",
    "BenchmarkCase",
    "paper_scenarios",
    "build_cases",
]

PAPER_NMPC_MS = 512.0
"""Average NMPC computation time of the paper (ms, MATLAB R2015b, i7-10700)."""

PAPER_KMPC_MS = 4.5
"""Average Koopman-MPC computation time of the paper (ms)."""

NMPC_CASES = ("nmpc", "nmpc_rti", "nmpc_hard", "peers.ipopt_reference", "peers.do_mpc")
"""Cases on the loop of Section 4.1, fast paths first; :func:`build_cases` adds the CasADi peers."""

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
"""Peer -> closed-loop steps of its run in quick mode (at most ``n_steps``): the transient, dearest part of the loop."""

QUICK_SCENARIO_STEPS = 80
"""Steps of the quick-mode runs of ``nmpc`` and ``nmpc_rti`` on the five other cases (the transient)."""

BENCH_SQP = DEPENDABLE_SQP
"""SQP settings of the ``nmpc`` case: the soft NMPC's, :data:`drift.scenarios.dependable.DEPENDABLE_SQP`."""

KOOPMAN_CASES = ("kmpc", "peers.cvxpy_clarabel", "peers.clarabel_problem3")
"""Cases on the closed loop of Section 4.2 (Problems 2 and 3), fast path first."""

CASE_NAMES = NMPC_CASES + KOOPMAN_CASES
"""All cases, in the order of the tables."""

FAST_PATHS = ("nmpc", "nmpc_rti", "nmpc_hard", "kmpc")
"""The project's real-time paths among :data:`CASE_NAMES`, repeated as :data:`MODES` says."""

MODES = {"quick": (3, 3), "full": (5, 5)}
"""Mode -> runs of the fast paths per scenario (NMPC side, Koopman side)."""

PEER_STEP_BUDGET_S = 10.0
"""Seconds a step of a CasADi peer may take before it is recorded as hung (they run in a child process, since fatrop
does not return from some solves)."""

PEER_REPEATS = 1
"""Runs of each scenario per peer, unless ``repeats`` is given."""


@dataclass(frozen=True)
class Scenario:
    """One closed-loop setting of a case."""

    label: str
    """``"nominal"``, a label of :data:`drift.scenarios.PAPER_CASE_LABELS` or ``"disturbance (47)"``."""
    plant: Plant | None = None
    """``plant=`` of :func:`drift.simulation.simulate`; None: the nominal plant."""
    disturbance: Callable[[int], np.ndarray] | None = None
    """Additive state disturbance k -> d(k) (m/s, rad/s, m/s); None: none."""
    n_steps: int | None = None
    """Steps of its runs (>= 1); None: the case's."""
    repeats: int | None = None
    """Its runs (>= 1); None: the case's."""
    pooled: bool = True
    """Whether its runs enter the case's pooled statistics and ratios (else only ``by_scenario`` and the cost ratio)."""

    def __post_init__(self) -> None:
        for name in ("n_steps", "repeats"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or int(v) != v or v < 1):
                raise ValueError(f"Scenario.{name} must be None or an integer >= 1, got {v!r}")


PROBLEM_NAMES = ("Problem 1", "Problem 2", "Problem 3")
"""The paper's problems a case can solve: (18)-(19), (33)-(34) and (35)."""

_PROGRAMS = {"Problem 1": "Problem 1", "Problem 2": "Problems 2-3", "Problem 3": "Problems 2-3"}


@dataclass(frozen=True)
class Problem:
    """The optimal control problem a case solves at each step, beyond what its loop fixes (the system or DMDc model, the
    weights and the sets, shared by the cases of one loop); ValueError for a field out of its range."""

    name: str
    """One of :data:`PROBLEM_NAMES`."""
    constraints: str
    """``"hard"`` (the paper's) or ``"soft"`` (state and terminal constraints relaxed by penalized slacks)."""
    horizon: int
    """N, >= 1."""
    terminal: bool = True
    """With the terminal constraint ((18f), or X_f (33f)) and weight."""
    alpha: float | None = None
    """Level of Omega (24) in (18f) (Problem 1 with its terminal constraint); None otherwise."""
    model: str | None = None
    """Reading of (4c) that Problem 1 predicts with (``rear_limit`` of :class:`~drift.vehicle.model.VehicleModel`);
    None for Problems 2-3 (the DMDc model (26))."""
    penalty: tuple[float, float] | None = None
    """Soft constraints: the weights (state, terminal) of :class:`~drift.control.base.SoftPenalty`; None when hard."""

    def __post_init__(self) -> None:
        if self.name not in PROBLEM_NAMES:
            raise ValueError(f"Problem.name must be one of {PROBLEM_NAMES}, got {self.name!r}")
        if self.constraints not in ("hard", "soft"):
            raise ValueError(f"Problem.constraints must be 'hard' or 'soft', got {self.constraints!r}")
        if isinstance(self.horizon, bool) or int(self.horizon) != self.horizon or self.horizon < 1:
            raise ValueError(f"Problem.horizon must be an integer >= 1, got {self.horizon!r}")
        if (self.penalty is None) != (self.constraints == "hard"):
            raise ValueError(f"Problem.penalty is given with soft constraints only, got {self.penalty!r}")

    @property
    def program(self) -> str:
        """The program solved: ``"Problem 1"``, or ``"Problems 2-3"`` (Problem 3 is Problem 2 condensed into a QP)."""
        return _PROGRAMS[self.name]

    def same_as(self, other: Problem) -> bool:
        """Whether ``other`` is this program with the same constraints and penalty, horizon, terminal constraint,
        alpha and model.

        Parameters
        ----------
        other : Problem
        """
        fields = ("constraints", "horizon", "terminal", "alpha", "model", "penalty")
        return self.program == other.program and all(getattr(self, f) == getattr(other, f) for f in fields)

    def label(self) -> str:
        """:func:`problem_label` of :meth:`as_dict`."""
        return problem_label(self.as_dict())

    def as_dict(self) -> dict:
        """JSON form: ``problem`` (the name), ``program``, ``constraints``, ``horizon``, ``terminal``, ``alpha``,
        ``model`` and ``penalty`` (``{"state", "terminal"}`` or None)."""
        penalty = None if self.penalty is None else dict(zip(("state", "terminal"), self.penalty))
        return {
            "problem": self.name,
            "program": self.program,
            "constraints": self.constraints,
            "horizon": self.horizon,
            "terminal": self.terminal,
            "alpha": self.alpha,
            "model": self.model,
            "penalty": penalty,
        }


def problem_label(problem: Mapping) -> str:
    """Short form of a problem's JSON form (:meth:`Problem.as_dict`) for tables, e.g. ``"P1 soft alpha=169.48 N=15"``,
    ``"P3 hard X_f N=15"``, ``"P2-3 hard X_f N=15"`` (Problems 2-3); KeyError if a field is missing.

    Parameters
    ----------
    problem : mapping
    """
    alpha, terminal = problem["alpha"], problem["terminal"]
    end = f" alpha={alpha:g}" if alpha is not None else " X_f" if terminal else " no terminal"
    return f"P{problem['problem'].split(' ', 1)[1]} {problem['constraints']}{end} N={problem['horizon']}"


def problem_of(controller: Controller) -> Problem:
    """The problem ``controller`` solves: Problem 1 of an NMPC (its IPOPT reference for the real-time paths, the
    NMPC do-mpc poses for :class:`~drift.bench.peers.DoMPCPeer`), Problem 2 of a cvxpy Koopman-MPC, Problem 3 of the
    others; ValueError for another controller.

    Parameters
    ----------
    controller : Controller
    """
    nmpc = controller.nmpc if isinstance(controller, DoMPCPeer) else controller
    nmpc = nmpc.reference if isinstance(nmpc, (SQPNMPC, RTINMPC)) else nmpc
    if isinstance(nmpc, NMPC):
        rear = nmpc.system.model.rear_limit
        model = "smooth_clip" if nmpc.smooth_rear_clip and rear == "clip" else rear  # NMPC.prediction_step
        penalty = None if nmpc.penalty is None else (nmpc.penalty.state, nmpc.penalty.terminal)
        return Problem("Problem 1", nmpc.constraints, nmpc.N, nmpc.terminal is not None, nmpc.alpha, model, penalty)
    if isinstance(controller, (KoopmanMPC, DaqpKoopmanMPC)):
        kmpc = controller.reference if isinstance(controller, DaqpKoopmanMPC) else controller
        name = "Problem 2" if isinstance(controller, KoopmanMPC) and controller.solver == "cvxpy" else "Problem 3"
        penalty = None if kmpc.penalty is None else (kmpc.penalty.state, kmpc.penalty.terminal)
        return Problem(name, kmpc.constraints, kmpc.horizon, kmpc.terminal_set is not None, penalty=penalty)
    raise ValueError(f"no problem known for a controller of type {type(controller).__name__}")


@dataclass(frozen=True)
class BenchmarkCase:
    """One controller on its closed loop."""

    label: str
    """Readable description (controller, problem, solver)."""
    system: TransformedSystem
    """Nominal system of the loop."""
    controller: Controller
    """Built once, outside the timing."""
    dx0: Sequence[float]
    """Initial deviation (m/s, rad/s, m/s)."""
    n_steps: int
    """Closed-loop steps per run, >= 1."""
    repeats: int
    """Runs of each scenario, >= 1."""
    paper_ms: float
    """The paper's average time of this controller class (ms)."""
    problem: Problem
    """What ``controller`` solves at each step (:func:`problem_of`)."""
    scenarios: tuple[Scenario, ...] = (Scenario("nominal"),)
    """Settings run in each repeat; the first is the nominal loop of :func:`~drift.bench.timing.agreement`."""
    setup_error: str = ""
    """Why the controller could not be built (``""`` if it was); such a case is recorded, not timed."""
    watchdog_s: float | None = None
    """Run the loops in a child process (:func:`drift.bench.isolation.simulate_watched`), a step slower than this (s)
    recorded as hung; None: in this process."""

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
    """The nominal loop, the perturbed plants of Figs. 9-10 / 16-17 and the disturbance (47) of the nominal ``system``,
    in that order, the disturbance ``n_steps`` long.

    Parameters
    ----------
    system : TransformedSystem
    n_steps : int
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
    """The cases of the module docstring; ValueError for an unknown mode or a count that is not a positive integer.

    Parameters
    ----------
    mode : {"quick", "full"}
    n_steps : int
        Closed-loop steps per run.
    repeats : int, optional
        Runs of each scenario for every case. Default: the mode's (:data:`MODES`, :data:`PEER_REPEATS`).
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
    hard_sqp = paper_nmpc(system, solver="sqp")  # the paper's hard problem, the problem do-mpc poses
    hard_sqp.reference.compile_derivatives()  # its IPOPT fallback, compiled like the soft reference

    def case(label: str, controller: Controller, **loop) -> BenchmarkCase:
        return BenchmarkCase(label, controller=controller, problem=problem_of(controller), **loop)

    cases = {
        "nmpc": case("NMPC, Problem 1 (soft), condensed SQP + DAQP, capped", soft_sqp, **fast_n),
        "nmpc_rti": case(
            "NMPC, Problem 1 (soft), real-time iteration", same_problem(soft_sqp, "rti", DEPENDABLE_SQP), **fast_n
        ),
        "nmpc_hard": case("NMPC, Problem 1 (hard, the paper's), condensed SQP + DAQP", hard_sqp, **loop_n),
        "peers.ipopt_reference": case("NMPC, Problem 1 (soft), CasADi + IPOPT (reference)", soft_ref, **loop_n),
        "peers.do_mpc": case(
            "NMPC, Problem 1 (hard, the paper's), do-mpc + IPOPT",
            DoMPCPeer(paper_nmpc(system, solver="ipopt")),
            **loop_n,
        ),
        "kmpc": case("Koopman-MPC, Problem 3, DAQP", paper_kmpc(design, solver="daqp"), **loop_k),
        "peers.cvxpy_clarabel": case(
            "Koopman-MPC, Problem 2, cvxpy + Clarabel", paper_kmpc(design, solver="cvxpy"), **loop_k
        ),
        "peers.clarabel_problem3": case(
            "Koopman-MPC, Problem 3, Clarabel (reference)", paper_kmpc(design, solver="clarabel"), **loop_k
        ),
    }
    for name in CASADI_PEER_CASES[mode]:
        peer = CASADI_PEERS[name]
        try:
            ctrl, error = casadi_peer(soft_ref, *peer), ""
        except RuntimeError as exc:
            lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
            ctrl, error = soft_ref, next((ln for ln in lines if "Assertion" in ln), lines[-1] if lines else "")[:300]
        cases[f"peers.{name}"] = case(
            f"NMPC, Problem 1 (soft), CasADi {peer.plugin} {peer.options.get('qpsol', '')}".strip()
            + (", stage-wise NLP" if peer.layout == "stage_wise" else ""),
            ctrl,
            setup_error=error,
            watchdog_s=PEER_STEP_BUDGET_S,
            **loop_n,
        )
    for name in [n for n in cases if n.startswith("peers.")]:  # once per scenario; quick: over fewer steps
        once = {} if repeats is not None else {"repeats": PEER_REPEATS}
        steps = {"n_steps": min(int(n_steps), QUICK_PEER_STEPS[name])} if quick else {}
        cases[name] = replace(cases[name], **steps, **once)
    return cases
