"""Beyond the paper: variants of its two controllers that a control engineer would deploy (notebook 11). ``"paper"``: as
published, the NMPC at :data:`~drift.scenarios.paper.PAPER_ALPHA` (not proved: notebook 04; for another system, the
sampled level of :func:`~drift.scenarios.paper.default_alpha`). ``"soft"``: the state (18e)/(33e) and terminal
(18f)/(33f) constraints relaxed by slacks with an exact l1 penalty calibrated from the hard problem's multipliers, the
NMPC at :func:`proved_alpha` (:data:`PROVED_ALPHA` for the reference (36)), proved for the map it predicts with, so a
step without slack is a plan of the hard problem with a proved terminal region. ``"offset_free"``: ``"soft"`` plus a
constant-disturbance observer and target on the drift's sideslip and yaw rate, the terminal ingredients following the
target (certified for targets within :func:`target_margin`; the decrease condition at a moved target is not re-proved).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from ..control.base import SLACK_TOL, Controller, SoftPenalty
from ..control.nmpc import NMPC, IpoptSettings
from ..control.offset_free import OffsetFreeMPC, TargetMargin, TargetSettings, tightened_alpha
from ..control.terminal import lqr_terminal
from ..koopman.daqp_mpc import DaqpKoopmanMPC
from ..koopman.design import KoopmanDesign
from ..koopman.mpc import KoopmanMPC, KoopmanSolver
from ..koopman.offset_free import koopman_offset_free
from ..proof.certificate import AlphaCertificate, certify_alpha
from ..proof.models import PREDICTION_MODEL, prediction_system
from ..realtime.problem1 import Problem1Solver
from ..realtime.rti import RTINMPC, RTIPreparation
from ..realtime.sqp import SQPNMPC, SQPSettings
from ..vehicle.constraints import Box
from ..vehicle.transformed import TransformedSystem
from .paper import (
    NMPC_REFERENCE,
    PAPER_HORIZON,
    PAPER_KAPPA,
    PAPER_Q,
    PAPER_R,
    default_alpha,
    is_paper_reference,
    paper_kmpc,
    paper_koopman_design,
    paper_nmpc,
    problem1_nmpc,
    same_problem,
    system_key,
)
from .paper import reference_system as _reference_system

__all__ = [
    "VARIANTS",
    "Variant",
    "PROVED_ALPHA",
    "PROVED_ALPHA_MODEL",
    "TARGET_MARGIN_FRACTIONS",
    "PENALTY_SEED",
    "PROBE_WEIGHT",
    "DEPENDABLE_SQP",
    "DEPENDABLE_IPOPT",
    "target_margin",
    "border_states",
    "nmpc_penalty",
    "kmpc_penalty",
    "proved_alpha",
    "variant_alpha",
    "dependable_nmpc",
    "dependable_kmpc",
]

Variant = Literal["paper", "soft", "offset_free"]
"""The variants of a controller (module docstring)."""

VARIANTS: tuple[str, ...] = ("paper", "soft", "offset_free")
"""The values of :data:`Variant`."""

PROVED_ALPHA = 151.01
"""Level alpha of the NMPC's Omega (24) at the reference (36) that notebook 04 proves in ball arithmetic (all
three conditions of Section 3.1) for the map the NMPC predicts with (:data:`PROVED_ALPHA_MODEL`,
``terminal.certificate_prediction``), rounded down; tests/test_dependable.py re-proves it."""

PROVED_ALPHA_MODEL = PREDICTION_MODEL
"""The map :data:`PROVED_ALPHA` is proved for (:mod:`drift.proof.models`): the NMPC's prediction, not the plant's
``"clip"`` map."""

TARGET_MARGIN_FRACTIONS = (0.3, 0.4)
"""Fractions (states, inputs) of the half-widths of the symmetric boxes (38) that a target may use
(:func:`target_margin`); the terminal sets keep the remaining room."""

PENALTY_SEED = 7
"""Seed of the calibration directions of :func:`border_states`."""

DEPENDABLE_SQP = SQPSettings(max_iter=8, max_backtracks=6, cap_policy="best_iterate", step_tol=1e-4)
"""SQP settings of the soft NMPC: a capped step is answered by its best iterate (counted by the bench key
``nmpc.capped_steps``)."""

DEPENDABLE_IPOPT = IpoptSettings(max_iter=500, options=(("ipopt.mu_strategy", "adaptive"),))
"""IPOPT settings of the soft NMPC's reference (adaptive barrier update)."""


def _half_widths(box: Box) -> np.ndarray:
    return np.minimum(-np.asarray(box.lb, float), np.asarray(box.ub, float))


def target_margin(state_set: Box, input_set: Box) -> TargetMargin:
    """The margins of the targets: :data:`TARGET_MARGIN_FRACTIONS` of the half-widths min(-lb, ub) of the state and
    input boxes, (17) or (44); ValueError if a box's interior does not contain the origin.

    Parameters
    ----------
    state_set, input_set : Box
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
    """States (M, 3) at 0.5, 0.9 and 0.99 of the largest feasible scale along ``n_directions`` seeded directions to
    the edge of the box ``box``: the scale is doubled while ``feasible`` holds (at most ``max_doublings`` times), then
    bisected, at most ``n_directions (max_doublings + 1 + bisections)`` calls of ``feasible``. ValueError for an
    argument out of range.

    Parameters
    ----------
    feasible : callable dx (3,) -> bool
    n_directions, seed, bisections, max_doublings : int
        n_directions, bisections >= 1; max_doublings >= 0.
    box : 3 floats (m/s, rad/s, m/s)
        Half-widths, > 0.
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
"""Penalty weight of the soft problem that probes feasibility: above the hard multipliers (notebook 11), so its slack
is zero exactly where the hard problem is feasible."""


_PENALTIES: dict[tuple, SoftPenalty] = {}  # this process's calibrations, by the problem's content
_CERTIFICATES: dict[tuple, AlphaCertificate] = {}  # this process's proved levels, by the system's content


def proved_alpha(system: TransformedSystem, progress: bool | None = None) -> float:
    """Level alpha of the NMPC's Omega (24) proved in ball arithmetic for the map it predicts with:
    :data:`PROVED_ALPHA` for the reference (36) (:func:`~drift.scenarios.paper.is_paper_reference`), else
    :func:`drift.proof.certificate.certify_alpha` of :func:`drift.proof.models.prediction_system` with the terminal
    ingredients (21)-(23) of Q, R (39) and kappa, from min(alpha_X, alpha_U) down: minutes, once per process and
    system. RuntimeError if no level is proved.

    Parameters
    ----------
    system : TransformedSystem
    progress : bool, optional
        The proof's progress bar on stderr. Default: on when stderr is a terminal.
    """
    if is_paper_reference(system):
        return float(PROVED_ALPHA)
    key = system_key(system)
    if key not in _CERTIFICATES:
        ti = lqr_terminal(*system.linearize(), PAPER_Q, PAPER_R, PAPER_KAPPA)
        _CERTIFICATES[key] = certify_alpha(prediction_system(system), ti, progress=progress)
    cert = _CERTIFICATES[key]
    if not cert.proved:
        raise RuntimeError(
            f"no terminal level is proved for this system's prediction map ({cert.decrease.reason} at alpha = "
            f"{cert.alpha:.6g}); give a level with alpha="
        )
    return float(cert.alpha)


def nmpc_penalty(system: TransformedSystem, alpha: float | None = None, horizon: int = PAPER_HORIZON) -> SoftPenalty:
    """Exact-penalty weights of the soft NMPC: :meth:`~drift.control.nmpc.NMPC.exact_penalty` of the hard IPOPT NMPC at
    its :func:`border_states`, once per process and problem (seconds: IPOPT solves at the border states).

    Parameters
    ----------
    system : TransformedSystem
    alpha : float, optional
        Terminal level of the hard problem. Default: :func:`proved_alpha`.
    horizon : int
    """
    alpha = proved_alpha(system) if alpha is None else alpha
    key = ("nmpc", system_key(system), float(alpha), int(horizon))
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
    """Exact-penalty weights of the soft Koopman-MPC: :meth:`~drift.koopman.mpc.KoopmanMPC.exact_penalty` of the hard
    Problem 3 at its :func:`border_states`, once per process and design (QP solves at the border states).

    Parameters
    ----------
    design : KoopmanDesign
    target_margin_on : bool
        The problem whose X_f is built for :func:`target_margin` (the offset-free variant).
    """
    key = (
        "kmpc",
        system_key(design.system),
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


def variant_alpha(variant: Variant, system: TransformedSystem, progress: bool | None = None) -> float:
    """Level alpha of the NMPC's Omega (24): :func:`~drift.scenarios.paper.default_alpha` (``"paper"``: the paper's
    for the reference (36), else sampled, with a warning), :func:`proved_alpha` (``"soft"``), or that tightened for
    targets within :func:`target_margin` (``"offset_free"``, :func:`drift.control.offset_free.tightened_alpha`);
    ValueError for an unknown variant. For a system other than (36), the proof of a soft level takes minutes.

    Parameters
    ----------
    variant : {"paper", "soft", "offset_free"}
    system : TransformedSystem
    progress : bool, optional
        As for :func:`proved_alpha`.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    if variant == "paper":
        return default_alpha(system)
    level = proved_alpha(system, progress)
    if variant == "soft":
        return level
    ti = lqr_terminal(*system.linearize(), PAPER_Q, PAPER_R, PAPER_KAPPA)
    margin = target_margin(system.state_set, system.input_set)
    return float(tightened_alpha(ti.P, ti.K, system.state_set, system.input_set, margin, level).alpha)


def dependable_nmpc(
    variant: Variant = "soft",
    system: TransformedSystem | None = None,
    solver: Problem1Solver = "sqp",
    sqp: SQPSettings | None = None,
    penalty: SoftPenalty | None = None,
    alpha: float | None = None,
    preparation: RTIPreparation = "advanced_step",
    progress: bool | None = None,
) -> NMPC | SQPNMPC | RTINMPC | OffsetFreeMPC:
    """The NMPC of Section 4.1 in a variant; ValueError for an unknown variant or solver. For a system other than the
    reference (36), a soft variant first proves its level (:func:`proved_alpha`, minutes) and calibrates its penalty
    (:func:`nmpc_penalty`, seconds), once per process and system.

    Parameters
    ----------
    variant : {"paper", "soft", "offset_free"}
    system : TransformedSystem, optional
        Default: the reference (36).
    solver, preparation
        As for :func:`~drift.scenarios.paper.problem1_nmpc`.
    sqp : SQPSettings, optional
        Default: ``SQPSettings()`` for ``"paper"``, :data:`DEPENDABLE_SQP` otherwise.
    penalty : SoftPenalty, optional
        Default: :func:`nmpc_penalty` of the problem.
    alpha : float, optional
        Replaces :func:`variant_alpha` (tightened for ``"offset_free"``), with no proof.
    progress : bool, optional
        As for :func:`proved_alpha`.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    system = _reference_system(NMPC_REFERENCE) if system is None else system
    if variant == "paper":
        sqp = SQPSettings() if sqp is None else sqp
        return paper_nmpc(system, alpha=alpha, solver=solver, sqp=sqp, preparation=preparation)
    ti = lqr_terminal(*system.linearize(), PAPER_Q, PAPER_R, PAPER_KAPPA)
    settings = None
    if variant == "offset_free":
        settings = TargetSettings(margin=target_margin(system.state_set, system.input_set))
    if alpha is None:
        alpha = variant_alpha(variant, system, progress)
    elif variant == "offset_free":
        alpha = float(tightened_alpha(ti.P, ti.K, system.state_set, system.input_set, settings.margin, alpha).alpha)
    controller = problem1_nmpc(
        system,
        PAPER_Q,
        PAPER_R,
        PAPER_HORIZON,
        ti,
        alpha,
        solver,
        DEPENDABLE_IPOPT,
        DEPENDABLE_SQP if sqp is None else sqp,
        preparation,
        constraints="soft",
        penalty=nmpc_penalty(system, alpha) if penalty is None else penalty,
    )
    if variant == "soft":
        return controller
    step = same_problem(controller, "ipopt").prediction_step()
    return OffsetFreeMPC.from_system(system, controller, settings=settings, step=step)


def dependable_kmpc(
    variant: Variant = "soft",
    design: KoopmanDesign | None = None,
    solver: KoopmanSolver = "daqp",
    penalty: SoftPenalty | None = None,
) -> Controller:
    """The Koopman-MPC of Section 4.2 in a variant; ValueError for an unknown variant or solver.

    Parameters
    ----------
    variant : {"paper", "soft", "offset_free"}
    design : KoopmanDesign, optional
        Default: :func:`~drift.scenarios.paper.paper_koopman_design` (seed 0).
    solver
        As for :func:`~drift.scenarios.paper.paper_kmpc`.
    penalty : SoftPenalty, optional
        Default: :func:`kmpc_penalty` of the design.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    design = paper_koopman_design() if design is None else design
    if variant == "paper":
        return paper_kmpc(design, solver=solver)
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
