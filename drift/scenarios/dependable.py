"""Beyond the paper: the variants of its two controllers that a control engineer would deploy.

Three variants of each controller, compared on the same cases (notebook 11, ``python -m drift simulate``):

* ``"paper"``: exactly as published (Sections 4.1 and 4.2): hard state and terminal constraints, the
  paper's alpha = 13 433 for the NMPC (not a proved terminal region, notebook 04), X_f (33f) for the
  Koopman-MPC.
* ``"soft"``: the state constraints (18e)/(33e) and the terminal constraints (18f)/(33f) relaxed by slack
  variables with an exact l1 penalty (:class:`~drift.control.base.SoftPenalty`), its weights calibrated
  from the multipliers of the hard problem (:func:`nmpc_penalty`, :func:`kmpc_penalty`); the input
  constraints stay hard (the tires' friction limits).  The NMPC uses the terminal level proved in
  notebook 04 (:data:`PROVED_ALPHA`): whenever a step's slack is zero, its plan is a plan of the hard
  problem with a proved terminal region, so from the first such step on the nominal closed loop keeps the
  quasi-infinite-horizon guarantee (recursive feasibility of the hard problem follows from the shifted plan).
* ``"offset_free"``: ``"soft"`` plus a constant-disturbance observer and a steady-state target each step
  (:mod:`drift.control.offset_free`), holding the drift's sideslip and yaw rate
  (:data:`~drift.control.offset_free.DRIFT_TRACKED`) without offset; the terminal ingredients follow the
  target, certified for targets inside :func:`target_margin` (the NMPC's level recomputed for the
  tightened boxes, :func:`~drift.control.offset_free.tightened_alpha`; the Koopman-MPC's X_f built for them,
  :meth:`~drift.koopman.design.KoopmanDesign.controller` ``target_margin``).  The decrease condition at a
  moved target is not re-proved.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from ..control.base import SLACK_TOL, Controller, SoftPenalty
from ..control.nmpc import NMPC, IpoptSettings
from ..control.offset_free import OffsetFreeMPC, TargetMargin, TargetSettings, tightened_alpha
from ..control.sqp import SQPNMPC, Problem1Solver, SQPSettings, problem1_controller
from ..control.terminal import lqr_terminal
from ..koopman.daqp_mpc import DaqpKoopmanMPC
from ..koopman.design import KoopmanDesign
from ..koopman.mpc import KoopmanMPC, KoopmanSolver
from ..koopman.offset_free import koopman_offset_free
from ..vehicle.constraints import Box
from ..vehicle.transformed import TransformedSystem
from .paper import (
    NMPC_REFERENCE,
    PAPER_ALPHA,
    PAPER_HORIZON,
    PAPER_KAPPA,
    PAPER_Q,
    PAPER_R,
    paper_koopman_design,
    paper_nmpc,
)
from .paper import reference_system as _reference_system

__all__ = [
    "VARIANTS",
    "Variant",
    "PROVED_ALPHA",
    "TARGET_MARGIN_FRACTIONS",
    "PENALTY_SEED",
    "PROBE_WEIGHT",
    "DEPENDABLE_SQP",
    "DEPENDABLE_IPOPT",
    "target_margin",
    "border_states",
    "nmpc_penalty",
    "kmpc_penalty",
    "variant_alpha",
    "dependable_nmpc",
    "dependable_kmpc",
]

Variant = Literal["paper", "soft", "offset_free"]
"""The variants of a controller (module docstring)."""

VARIANTS: tuple[str, ...] = ("paper", "soft", "offset_free")
"""The values of :data:`Variant`."""

PROVED_ALPHA = 169.48
"""Level alpha of the NMPC's terminal region (24) at the reference (36) at which notebook 04 proves all three
conditions of Section 3.1 in ball arithmetic (``terminal.alpha_certified`` = 169.486, rounded down here: the
condition on a level set implies it on every smaller one).  A computed value kept as a constant because the
proof takes seconds; tests/test_dependable.py re-proves it."""

TARGET_MARGIN_FRACTIONS = (0.3, 0.4)
"""Fractions of the half-widths of the symmetric state and input boxes (38) that a target may use: the
rule fixing :func:`target_margin`, stated before any run.  A target may move the states by up to 30 % and
the inputs by up to 40 % of the room to the nearest bound; the terminal sets keep the remaining room."""

PENALTY_SEED = 7
"""Seed of the calibration directions of :func:`border_states`."""

DEPENDABLE_SQP = SQPSettings(max_iter=8, max_backtracks=6, cap_policy="best_iterate", step_tol=1e-4)
"""SQP settings of the soft NMPC: its work per step capped at 8 iterations and 6 backtracks; a step that hits
a cap returns the best iterate (a feasible plan of the soft problem, status ``"sqp:iteration_cap"`` or
``"sqp:backtrack_cap"``), not the IPOPT reference.  A cold start far outside the proved terminal region (the
paper's Delta x_0 has V = 35 462, 209 alpha) needs 29 iterations to converge (42 with the blockwise
convexification, :attr:`~drift.control.sqp.SQPSettings.convexification`); the shifted warm
start converges within the cap on most later steps (notebook 09 counts the capped steps and their cost).

It stops at a step of 1e-4 (0.1 N on the inputs), not the default 1e-5.  Near the solution the SQP converges
quadratically, so the point after a step of 0.1 N is far closer than 0.1 N to the solution; with the default
the steps of a settled loop on a perturbed plant end 1.5e-5, 7e-12, and the last iteration only confirms
convergence.  Measured on the bench's six cases (300 steps each, the SQP run to 1e-5): where a step below 1e-4
was followed by further iterations, they moved the point by at most 9.3e-6 (kN, m/s, rad/s), below the default
tolerance itself.  On the perturbed plant mu - 0.05 the settled inputs are a cold-started IPOPT's at the
measured state to 2e-8 N, as with the default (tests/test_sqp_rti.py)."""

DEPENDABLE_IPOPT = IpoptSettings(max_iter=500, options=(("ipopt.mu_strategy", "adaptive"),))
"""IPOPT settings of the soft NMPC's reference: with the monotone barrier update IPOPT needs more than 500
iterations on the first step from Delta x_0 with the calibrated weights, with the adaptive one about 250."""


def _half_widths(box: Box) -> np.ndarray:
    return np.minimum(-np.asarray(box.lb, float), np.asarray(box.ub, float))


def target_margin(state_set: Box, input_set: Box) -> TargetMargin:
    """The margins of the targets (:data:`TARGET_MARGIN_FRACTIONS` of the symmetric half-widths).

    Parameters
    ----------
    state_set : Box
        Delta X (17b) or Delta X_D (44b) (m/s, rad/s, m/s), containing the origin.
    input_set : Box
        Delta U (17a) or Delta U_D (44a) (N), containing the origin.

    Returns
    -------
    TargetMargin
        x = 0.3 min(-lb, ub) of the state box, u = 0.4 min(-lb, ub) of the input box.

    Raises
    ------
    ValueError
        A box whose interior does not contain the origin.
    """
    bx, bu = _half_widths(state_set), _half_widths(input_set)
    if np.any(bx <= 0) or np.any(bu <= 0):
        raise ValueError(f"the boxes must contain the origin in their interior, got {state_set} and {input_set}")
    fx, fu = TARGET_MARGIN_FRACTIONS
    return TargetMargin(tuple(fx * bx), tuple(fu * bu))


def border_states(
    feasible,
    n_directions: int = 8,
    seed: int = PENALTY_SEED,
    box=(1.0, 0.1, 2.0),
    bisections: int = 5,
    max_doublings: int = 3,
) -> np.ndarray:
    """States just inside the border of the hard problem's feasible set, along seeded random directions.

    The multipliers of the hard problem grow towards the border of its feasible set, so the weights of an
    exact penalty (:meth:`drift.control.nmpc.NMPC.exact_penalty`) must be calibrated there.  Along each
    direction (uniform in ``box``, scaled to the box's edge) the scale is doubled while the problem stays
    feasible (at most ``max_doublings`` times), then the largest feasible scale is bracketed by bisection,
    and the states at 0.5, 0.9 and 0.99 of it are returned.

    Parameters
    ----------
    feasible : callable dx (3,) -> bool
        Whether the hard problem is feasible from dx (e.g. its soft version with large weights needs no
        slack there).
    n_directions : int
        Number of directions, >= 1.
    seed : int
        Seed of the directions, >= 0.
    box : 3 floats
        Half-widths of the box the directions point into (m/s, rad/s, m/s), > 0.
    bisections : int
        Bisection steps per direction, >= 1.
    max_doublings : int
        Doublings of the scale beyond the box, >= 0.

    Returns
    -------
    ndarray (M, 3)
        The calibration states (m/s, rad/s, m/s); directions with no feasible scale contribute none, and a
        direction feasible at every scale tried contributes the states below its largest scale.

    Raises
    ------
    ValueError
        ``n_directions`` or ``bisections`` < 1, ``max_doublings`` < 0, or a half-width <= 0.
    """
    if n_directions < 1 or bisections < 1 or max_doublings < 0:
        raise ValueError(
            f"n_directions and bisections must be >= 1 and max_doublings >= 0, got {n_directions!r}, "
            f"{bisections!r}, {max_doublings!r}"
        )
    hw = np.asarray(box, float)
    if hw.shape != (3,) or np.any(hw <= 0):
        raise ValueError(f"box must hold 3 half-widths > 0, got {box!r}")
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_directions):
        d = rng.uniform(-1.0, 1.0, 3)
        d = d / np.max(np.abs(d)) * hw  # to the edge of the box
        lo, hi = 0.0, 1.0
        while feasible(hi * d):
            lo = hi
            if hi >= 2.0**max_doublings:
                break
            hi *= 2.0
        if lo < hi:
            for _ in range(bisections):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if feasible(mid * d) else (lo, mid)
        if lo > 0:
            out.extend(f * lo * d for f in (0.5, 0.9, 0.99))
    return np.array(out).reshape(-1, 3)


PROBE_WEIGHT = 1e6
"""Weight of the soft problem used as a feasibility probe by the calibrations: where the hard problem is
feasible its slack is zero (the hard multipliers of these problems stay below 1e6, see the calibrated
weights in notebook 11), so "no slack" marks the hard feasible set without solving infeasible problems."""


_PENALTIES: dict[tuple, SoftPenalty] = {}
"""Calibrated penalties of this process, by the content of the problem they were calibrated for."""


def _system_key(system: TransformedSystem) -> tuple:
    return (repr(system.model), system.x_ref.tobytes(), system.u_ref.tobytes(), system.Ts, system.discretization)


def nmpc_penalty(system: TransformedSystem, alpha: float = PROVED_ALPHA, horizon: int = PAPER_HORIZON) -> SoftPenalty:
    """Exact-penalty weights of the soft NMPC, from the hard problem's multipliers near its feasible border.

    Parameters
    ----------
    system : TransformedSystem
        Prediction model and reference.
    alpha : float
        Terminal level of the hard problem.
    horizon : int
        N.

    Returns
    -------
    SoftPenalty
        :meth:`~drift.control.nmpc.NMPC.exact_penalty` at the :func:`border_states` of the hard IPOPT NMPC
        (computed once per process and problem: about 2 s).
    """
    key = ("nmpc", _system_key(system), float(alpha), int(horizon))
    if key in _PENALTIES:
        return _PENALTIES[key]
    hard = paper_nmpc(system, alpha=float(alpha), horizon=int(horizon), solver="ipopt")
    probe = paper_nmpc(
        system,
        alpha=float(alpha),
        horizon=int(horizon),
        solver="ipopt",
        constraints="soft",
        penalty=SoftPenalty(PROBE_WEIGHT, PROBE_WEIGHT),
    )

    def feasible(dx: np.ndarray) -> bool:
        probe.reset()
        res = probe.solve(dx)
        return bool(res.success and res.slack <= SLACK_TOL)

    states = border_states(feasible)
    hard.reset()
    _PENALTIES[key] = hard.exact_penalty(states)
    return _PENALTIES[key]


def kmpc_penalty(design: KoopmanDesign, target_margin_on: bool = False) -> SoftPenalty:
    """Exact-penalty weights of the soft Koopman-MPC, from the hard Problem 3's multipliers near its border.

    Parameters
    ----------
    design : KoopmanDesign
        The Koopman-MPC design.
    target_margin_on : bool
        Calibrate the problem whose X_f is built for the :func:`target_margin` (the offset-free variant).

    Returns
    -------
    SoftPenalty
        :meth:`~drift.koopman.mpc.KoopmanMPC.exact_penalty` at the :func:`border_states` of the hard
        Problem 3 (Clarabel) (computed once per process and design).
    """
    key = (
        "kmpc",
        _system_key(design.system),
        design.dmdc.A_D.tobytes(),
        design.dmdc.B_D.tobytes(),
        design.horizon,
        bool(target_margin_on),
    )
    if key in _PENALTIES:
        return _PENALTIES[key]
    margin = _kmpc_margin(design) if target_margin_on else None
    hard = design.controller(solver="clarabel", target_margin=margin)
    probe = design.controller(
        solver="clarabel",
        target_margin=margin,
        constraints="soft",
        penalty=SoftPenalty(PROBE_WEIGHT, PROBE_WEIGHT),
    )

    def feasible(dx: np.ndarray) -> bool:
        res = probe.solve(dx)
        return bool(res.success and res.slack <= SLACK_TOL)

    hard.reset()
    _PENALTIES[key] = hard.exact_penalty(border_states(feasible))
    return _PENALTIES[key]


def _kmpc_margin(design: KoopmanDesign) -> tuple[tuple[float, ...], tuple[float, ...]]:
    m = target_margin(design.state_set, design.input_set)
    return m.x, m.u


def variant_alpha(variant: Variant, system: TransformedSystem) -> float:
    """Level of the terminal region Omega (24) of the NMPC in a variant.

    Parameters
    ----------
    variant : {"paper", "soft", "offset_free"}
        ``"paper"``: the paper's alpha (41), an input; ``"soft"``: :data:`PROVED_ALPHA`; ``"offset_free"``:
        :data:`PROVED_ALPHA` tightened so that Omega, moved to any target within :func:`target_margin`,
        stays inside the constraints (:func:`drift.control.offset_free.tightened_alpha`).
    system : TransformedSystem
        Prediction model and reference.

    Returns
    -------
    float
        alpha (-), the level of dx^T P dx.

    Raises
    ------
    ValueError
        An unknown variant.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    if variant == "paper":
        return float(PAPER_ALPHA)
    if variant == "soft":
        return float(PROVED_ALPHA)
    ti = lqr_terminal(*system.linearize(), PAPER_Q, PAPER_R, PAPER_KAPPA)
    margin = target_margin(system.state_set, system.input_set)
    return float(tightened_alpha(ti.P, ti.K, system.state_set, system.input_set, margin, PROVED_ALPHA).alpha)


def dependable_nmpc(
    variant: Variant = "soft",
    system: TransformedSystem | None = None,
    solver: Problem1Solver = "sqp",
    sqp: SQPSettings | None = None,
    penalty: SoftPenalty | None = None,
    alpha: float | None = None,
) -> NMPC | SQPNMPC | OffsetFreeMPC:
    """The NMPC of Section 4.1 in one of the :data:`VARIANTS` (module docstring).

    Parameters
    ----------
    variant : {"paper", "soft", "offset_free"}
        Which variant.
    system : TransformedSystem, optional
        Prediction model and reference; the reference (36) by default.
    solver : {"ipopt", "sqp"}
        IPOPT or the real-time SQP path (with IPOPT as its reference) for Problem 1.
    sqp : SQPSettings, optional
        The SQP's settings; ``SQPSettings()`` for ``"paper"``, :data:`DEPENDABLE_SQP` for the others by
        default.
    penalty : SoftPenalty, optional
        Exact-penalty weights of the soft variants; :func:`nmpc_penalty` of the problem by default.
    alpha : float, optional
        Level of the terminal region Omega (24) in place of the variant's (:func:`variant_alpha`), e.g. a
        level estimated for another car; ``"offset_free"`` tightens it for the target margins as it
        tightens :data:`PROVED_ALPHA`.  A level given here carries no proof.

    Returns
    -------
    NMPC, SQPNMPC or OffsetFreeMPC

    Raises
    ------
    ValueError
        An unknown variant or solver.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    system = _reference_system(NMPC_REFERENCE) if system is None else system
    if variant == "paper":
        level = PAPER_ALPHA if alpha is None else float(alpha)
        return paper_nmpc(system, alpha=level, solver=solver, sqp=SQPSettings() if sqp is None else sqp)
    ti = lqr_terminal(*system.linearize(), PAPER_Q, PAPER_R, PAPER_KAPPA)
    settings = None
    if variant == "offset_free":
        settings = TargetSettings(margin=target_margin(system.state_set, system.input_set))
    if alpha is None:
        alpha = variant_alpha(variant, system)
    elif variant == "offset_free":
        alpha = float(tightened_alpha(ti.P, ti.K, system.state_set, system.input_set, settings.margin, alpha).alpha)
    reference = NMPC(
        system,
        PAPER_Q,
        PAPER_R,
        PAPER_HORIZON,
        terminal=ti,
        alpha=alpha,
        ipopt=DEPENDABLE_IPOPT,
        constraints="soft",
        penalty=nmpc_penalty(system, alpha) if penalty is None else penalty,
    )
    controller = problem1_controller(reference, solver, DEPENDABLE_SQP if sqp is None else sqp)
    if variant == "soft":
        return controller
    return OffsetFreeMPC.from_system(system, controller, settings=settings, step=reference.prediction_step())


def dependable_kmpc(
    variant: Variant = "soft",
    design: KoopmanDesign | None = None,
    solver: KoopmanSolver = "daqp",
    penalty: SoftPenalty | None = None,
) -> Controller:
    """The Koopman-MPC of Section 4.2 in one of the :data:`VARIANTS` (module docstring).

    Parameters
    ----------
    variant : {"paper", "soft", "offset_free"}
        Which variant.
    design : KoopmanDesign, optional
        The design; :func:`drift.scenarios.paper_koopman_design` (seed 0) by default.
    solver : {"cvxpy", "clarabel", "daqp"}
        Problem 2 in cvxpy, Problem 3 with Clarabel, or Problem 3 with DAQP (Clarabel as its reference).
    penalty : SoftPenalty, optional
        Exact-penalty weights of the soft variants; :func:`kmpc_penalty` of the design by default.

    Returns
    -------
    KoopmanMPC, DaqpKoopmanMPC or OffsetFreeMPC

    Raises
    ------
    ValueError
        An unknown variant or solver.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    design = paper_koopman_design() if design is None else design
    if variant == "paper":
        return design.controller(solver=solver)
    margin = _kmpc_margin(design) if variant == "offset_free" else None
    mpc: KoopmanMPC | DaqpKoopmanMPC = design.controller(
        solver=solver,
        constraints="soft",
        penalty=kmpc_penalty(design, variant == "offset_free") if penalty is None else penalty,
        target_margin=margin,
    )
    if variant == "soft":
        return mpc
    m = target_margin(design.state_set, design.input_set)
    return koopman_offset_free(design, inner=mpc, settings=TargetSettings(margin=m))
