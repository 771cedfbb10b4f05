"""The cases of the solve-time benchmark :mod:`drift.bench`: controllers, closed loops, scenarios.

Six cases, each one controller on one closed loop of the paper, built once
(outside any timing) by :func:`build_cases`:

* on the loop of Section 4.1 (reference (36), dx0 = [-1.2, 0.2, -2]): ``nmpc``,
  the real-time path :class:`drift.control.sqp.SQPNMPC` of Problem 1;
  ``peers.ipopt_reference``, the same Problem 1 with CasADi + IPOPT
  (:class:`drift.control.nmpc.NMPC`); ``peers.do_mpc``, the same Problem 1 posed in
  do-mpc (:class:`drift.bench.peers.DoMPCPeer`);
* on the loop of Section 4.2 (reference (43), dx0 = [-1, 0.2, -2]): ``kmpc``,
  Problem 3 (35) with DAQP (:mod:`drift.koopman.daqp_mpc`);
  ``peers.cvxpy_clarabel``, Problem 2 (33)-(34) in cvxpy (DPP) with
  Clarabel; ``peers.clarabel_problem3``, Problem 3 with Clarabel, the
  reference path of ``kmpc``.

A case runs one or more :class:`Scenario` s: the nominal loop, and in full
mode also the perturbed plants of Figs. 9-10 and 16-17 and the disturbance
(47) (:func:`paper_scenarios`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..control.base import Controller
from ..scenarios import (
    KOOPMAN_DX0,
    NMPC_DX0,
    NMPC_REFERENCE,
    PAPER_CASE_LABELS,
    PAPER_DISTURBANCE,
    PAPER_PERTURBATIONS,
    paper_koopman_design,
    paper_nmpc,
    reference_system,
)
from ..simulation import Plant, perturbed_plant
from ..vehicle.transformed import TransformedSystem
from .peers import DoMPCPeer

__all__ = [
    "PAPER_NMPC_MS",
    "PAPER_KMPC_MS",
    "NMPC_CASES",
    "KOOPMAN_CASES",
    "CASE_NAMES",
    "MODES",
    "Scenario",
    "BenchmarkCase",
    "paper_scenarios",
    "build_cases",
]

PAPER_NMPC_MS = 512.0
"""Average NMPC computation time of the paper (ms, MATLAB R2015b, i7-10700)."""

PAPER_KMPC_MS = 4.5
"""Average Koopman-MPC computation time of the paper (ms)."""

NMPC_CASES = ("nmpc", "peers.ipopt_reference", "peers.do_mpc")
"""Cases on the closed loop of Section 4.1 (Problem 1), fast path first."""

KOOPMAN_CASES = ("kmpc", "peers.cvxpy_clarabel", "peers.clarabel_problem3")
"""Cases on the closed loop of Section 4.2 (Problems 2 and 3), fast path first."""

CASE_NAMES = NMPC_CASES + KOOPMAN_CASES
"""All cases, in the order of the tables."""

MODES = {"quick": (3, 3), "full": (5, 5)}
"""Mode -> (repeats of the NMPC cases, repeats of the Koopman cases)."""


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
    """

    label: str
    plant: Plant | None = None
    disturbance: Callable[[int], np.ndarray] | None = None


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
    """

    label: str
    system: TransformedSystem
    controller: Controller
    dx0: Sequence[float]
    n_steps: int
    repeats: int
    paper_ms: float
    scenarios: tuple[Scenario, ...] = (Scenario("nominal"),)

    def __post_init__(self) -> None:
        for name in ("n_steps", "repeats"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise ValueError(f"BenchmarkCase.{name} must be an integer >= 1, got {v!r}")
        if not self.scenarios:
            raise ValueError("BenchmarkCase.scenarios must not be empty")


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
    return {
        "nmpc": BenchmarkCase(
            "NMPC, Problem 1, condensed SQP + DAQP", controller=paper_nmpc(system, solver="sqp"), **loop_n
        ),
        "peers.ipopt_reference": BenchmarkCase(
            "NMPC, Problem 1, CasADi + IPOPT (reference)", controller=paper_nmpc(system), **loop_n
        ),
        "peers.do_mpc": BenchmarkCase(
            "NMPC, Problem 1, do-mpc + IPOPT", controller=DoMPCPeer(paper_nmpc(system)), **loop_n
        ),
        "kmpc": BenchmarkCase("Koopman-MPC, Problem 3, DAQP", controller=design.controller(solver="daqp"), **loop_k),
        "peers.cvxpy_clarabel": BenchmarkCase(
            "Koopman-MPC, Problem 2, cvxpy + Clarabel", controller=design.controller(solver="cvxpy"), **loop_k
        ),
        "peers.clarabel_problem3": BenchmarkCase(
            "Koopman-MPC, Problem 3, Clarabel (reference)", controller=design.controller(solver="clarabel"), **loop_k
        ),
    }
