"""Beyond the paper: the controllers designed on a fitted 3-DOF model, run on CommonRoad's STD model.

The setting (:func:`independent_setup`):

* the car is CommonRoad's ``parameters_vehicle2`` (BMW 320i); its 3-DOF model (1) is fitted by
  :func:`drift.plants.fit.fit_vehicle` (the ``"clip"`` reading of (4c), as everywhere in ``drift``);
* the drift reference of the fitted model is its equilibrium at delta_f = -30 deg, v_x = 16 m/s
  (:data:`INDEPENDENT_REFERENCE`): an unstable equilibrium with a sideslip of 35 deg at a speed of 19.6 m/s.  The rule
  that fixed it: among whole degrees of delta_f at v_x = 16 m/s, the smallest |delta_f| whose matching STD
  drift has its front tire on the rising branch of its curve (at 25 and 20 deg it is past the peak), since
  the inverse tire (5) of the actuator layer only commands slip angles on that branch;
* the matching STD drift is the STD's steady state with the same tracked outputs, sideslip and yaw rate
  (:data:`~drift.control.offset_free.DRIFT_TRACKED`), :func:`drift.plants.fit.std_steady_drift`;
* the controllers are designed on the fitted model as the paper designs them (Q, R (39), kappa, N = 15;
  LQR terminal ingredients (21)-(23); DMDc from 200 x 80 snapshots of the fitted model in the paper's boxes),
  the NMPC's terminal level being the level :func:`drift.control.certificate.certify_alpha` proves for the
  fitted car (all three conditions of (24), from :data:`INDEPENDENT_ALPHA_HEADROOM` times the sampled estimate
  of :func:`drift.control.terminal_region.estimate_alpha` down), and the soft and offset-free variants of
  :mod:`drift.scenarios.dependable` built on them (:func:`drift.scenarios.dependable_nmpc` with that level,
  :func:`drift.scenarios.dependable_kmpc`);
* each runs in closed loop on the STD plant (:func:`drift.plants.simulate_std`) for
  :data:`INDEPENDENT_STEPS` steps from the STD drift moved by :data:`INDEPENDENT_DX0` in (v_y, gamma, v_x),
  through the actuator layer with the drive :data:`INDEPENDENT_DRIVE` (``"traction"``: the drive controller
  realizes F_xr from the measured wheel speed; ``"direct"``: a = F_xr / m, see :mod:`drift.plants.actuator`).

The soft NMPC's penalty (:func:`independent_nmpc_penalty`), two rules (:data:`PENALTY_RULES`):
``"terminal_alpha"`` (the default): the state weight is the calibrated one of :func:`drift.scenarios.nmpc_penalty`;
the terminal weight is alpha itself, so that outside Omega the penalty alpha s_f = V(dx_N) - alpha adds the
terminal cost once more.  It is not an exact penalty: with it the plans need V(dx_N) <= alpha only where that is
cheap, and the slack is large on the STD plant.  ``"exact"``: both weights calibrated from the hard problem's
multipliers at the proved level (:func:`drift.scenarios.nmpc_penalty`, terminal weight about 2.8e3), the
exact penalty of the dependable-controllers variants.

Two baselines separate the controller from the plant: :func:`run_on_model` runs a controller on the fitted
3-DOF model itself (no mismatch at all) from the same measured state, and :func:`effect_cases` switches the
STD's effects off one at a time (:data:`drift.plants.EFFECTS`).

"Held" (:func:`hold_verdict`): over the last :data:`HOLD_WINDOW` samples (2 s) the sideslip stays above
:data:`HOLD_BETA` (10 deg) in magnitude, the tracked outputs stay within :data:`HOLD_TOLERANCE` (5 %) of the
STD drift's, and no solve failed.  :func:`run_cases` runs many closed loops in parallel.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Literal, get_args

import numpy as np

from ..control.base import Controller, SoftPenalty
from ..control.certificate import AlphaCertificate, certify_alpha
from ..control.nmpc import IpoptSettings
from ..control.offset_free import DRIFT_TRACKED, OffsetFreeHistory, OffsetFreeMPC, tracked_outputs
from ..control.terminal import TerminalIngredients, lqr_terminal
from ..control.terminal_region import AlphaEstimate, estimate_alpha
from ..koopman.design import KoopmanDesign
from ..plants import EFFECTS, Drive, STDPlant, STDRun, simulate_std, std_parameters, std_state
from ..plants.fit import FittedCar, STDDrift, fit_vehicle, std_steady_drift
from ..scenarios import (
    PAPER_KAPPA,
    PAPER_Q,
    PAPER_R,
    dependable_kmpc,
    dependable_nmpc,
    nmpc_penalty,
    paper_koopman_design,
    paper_nmpc,
)
from ..simulation import ClosedLoopResult, simulate
from ..vehicle.equilibria import Equilibrium, find_equilibrium
from ..vehicle.model import VehicleModel
from ..vehicle.transformed import TransformedSystem

__all__ = [
    "INDEPENDENT_VEHICLE",
    "INDEPENDENT_REFERENCE",
    "INDEPENDENT_DX0",
    "INDEPENDENT_STEPS",
    "INDEPENDENT_DRIVE",
    "INDEPENDENT_JOBS",
    "HOLD_WINDOW",
    "HOLD_BETA",
    "HOLD_TOLERANCE",
    "INDEPENDENT_ALPHA_SEED",
    "INDEPENDENT_ALPHA_HEADROOM",
    "PENALTY_RULES",
    "PenaltyRule",
    "INDEPENDENT_FALLBACK_IPOPT",
    "CONTROLLER_NAMES",
    "RunCase",
    "IndependentSetup",
    "independent_setup",
    "independent_initial_state",
    "independent_nmpc_penalty",
    "independent_controller",
    "HoldVerdict",
    "hold_verdict",
    "IndependentRun",
    "ModelRun",
    "run_controller",
    "run_on_model",
    "run_cases",
    "independent_record",
    "reference_comparison",
    "rear_force_error",
    "effect_cases",
    "effect_summary",
]

INDEPENDENT_VEHICLE = "parameters_vehicle2"
"""The CommonRoad car (BMW 320i)."""

INDEPENDENT_REFERENCE = (float(np.deg2rad(-30.0)), 16.0)
"""(delta_f (rad), v_x (m/s)) of the fitted model's drift reference (the rule is in the module docstring)."""

INDEPENDENT_DX0 = (-0.3, 0.03, -0.3)
"""Initial offset from the STD drift in the measured (v_y, gamma, v_x) (m/s, rad/s, m/s); steering angle and
wheel speeds start at the drift's."""

INDEPENDENT_STEPS = 500
"""Closed-loop steps of T_s = 10 ms (5 s; the last 2 s are judged)."""

INDEPENDENT_DRIVE: Drive = "traction"
"""Drive rule of the actuator layer (:mod:`drift.plants.actuator`)."""

INDEPENDENT_JOBS = 2
"""Processes that :func:`run_cases` runs the closed loops in (joblib)."""

HOLD_WINDOW = 200
"""Samples of the hold criterion (the last 2 s)."""

HOLD_BETA = float(np.deg2rad(10.0))
"""Smallest |sideslip| of a held drift (rad)."""

HOLD_TOLERANCE = 0.05
"""Largest relative deviation of the tracked outputs from the STD drift's in a held drift (-)."""

INDEPENDENT_ALPHA_SEED = 0
"""Seed of the sampled terminal level of the NMPC."""

INDEPENDENT_ALPHA_HEADROOM = 1.2
"""The proof of the terminal level starts at this multiple of the sampled estimate (its bisection then comes
down to the largest level it proves, within 1 %)."""

PenaltyRule = Literal["terminal_alpha", "exact"]
"""Penalty rule of the soft NMPCs on the fitted car (module docstring)."""

PENALTY_RULES: tuple[str, ...] = get_args(PenaltyRule)
"""The values of :data:`PenaltyRule`."""

INDEPENDENT_FALLBACK_IPOPT = IpoptSettings(max_iter=20)
"""IPOPT settings of the paper NMPC's reference path, which answers the steps the SQP path cannot: 20
iterations at most, so that a failing step costs milliseconds, not a second (a step it cannot solve either is a
solver failure, counted, with the documented fallback input)."""

CONTROLLER_NAMES: tuple[str, ...] = ("nmpc_paper", "nmpc_soft", "nmpc_offset_free", "kmpc_paper", "kmpc_offset_free")
"""The controllers: the paper's NMPC (Problem 1, hard terminal constraint, SQP path) and Koopman-MPC
(Problem 3, DAQP path) designed on the fitted model, the soft NMPC, and the offset-free variants."""


@dataclass(frozen=True)
class RunCase:
    """One closed loop of :func:`run_cases`: a controller, the plant's effects switched off, the drive.

    Attributes
    ----------
    name : str
        One of :data:`CONTROLLER_NAMES`.
    effects_off : tuple of str
        Effects of :data:`drift.plants.EFFECTS` switched off.
    drive : {"traction", "direct"}
        Drive rule of the actuator layer.
    steps : int
        Closed-loop steps, >= 1.
    penalty : {"terminal_alpha", "exact"}
        Penalty rule of the soft NMPCs (:func:`independent_nmpc_penalty`); ignored by the others.
    """

    name: str
    effects_off: tuple[str, ...] = ()
    drive: Drive = INDEPENDENT_DRIVE
    steps: int = INDEPENDENT_STEPS
    penalty: PenaltyRule = "terminal_alpha"


@dataclass(frozen=True)
class IndependentSetup:
    """The fitted car, its reference, the matching STD drift and the designs (:func:`independent_setup`).

    Attributes
    ----------
    car : FittedCar
        The fitted 3-DOF model and its tire fits.
    equilibrium : Equilibrium
        The fitted model's drift reference at :data:`INDEPENDENT_REFERENCE`.
    system : TransformedSystem
        The transformed system (15) around it.
    drift : STDDrift
        The STD's steady drift with the reference's sideslip and yaw rate.
    terminal : TerminalIngredients
        LQR terminal ingredients (21)-(23) with Q, R (39) and kappa.
    alpha : AlphaEstimate
        Sampled terminal level of (24) (seed :data:`INDEPENDENT_ALPHA_SEED`): evidence, not a proof.
    certificate : AlphaCertificate
        The level of (24) proved in ball arithmetic (:func:`drift.control.certificate.certify_alpha`, from
        :data:`INDEPENDENT_ALPHA_HEADROOM` ``* alpha.alpha`` down).
    design : KoopmanDesign
        The Koopman-MPC of Section 4.2 on the fitted model (DMDc data seed 0).
    """

    car: FittedCar
    equilibrium: Equilibrium
    system: TransformedSystem
    drift: STDDrift
    terminal: TerminalIngredients
    alpha: AlphaEstimate
    certificate: AlphaCertificate
    design: KoopmanDesign

    @property
    def level(self) -> float:
        """The terminal level the NMPCs use: the proved one, or the sampled estimate if the proof failed."""
        return float(self.certificate.alpha if self.certificate.proved else self.alpha.alpha)

    @property
    def level_method(self) -> str:
        """How :attr:`level` was obtained: ``"proved"`` or ``"sampled estimate"``."""
        return "proved" if self.certificate.proved else "sampled estimate"


@lru_cache(maxsize=1)
def independent_setup() -> IndependentSetup:
    """The setting of the module docstring (computed once per process: about 10 s, the proof about 1 s).

    Returns
    -------
    IndependentSetup
    """
    p = std_parameters(INDEPENDENT_VEHICLE)
    car = fit_vehicle(p)
    model = VehicleModel(car.params)
    eq = find_equilibrium(model, *INDEPENDENT_REFERENCE)
    system = TransformedSystem.from_equilibrium(model, eq)
    vy, gamma, vx = system.x_ref
    drift = std_steady_drift(
        p,
        float(np.arctan2(vy, vx)),
        float(gamma),
        INDEPENDENT_REFERENCE[0],
        float(np.hypot(vy, vx)),
        float(eq.u[1]) / p.m,
    )
    ti = lqr_terminal(*system.linearize(), PAPER_Q, PAPER_R, PAPER_KAPPA)
    alpha = estimate_alpha(system, ti, seed=INDEPENDENT_ALPHA_SEED)
    certificate = certify_alpha(system, ti, alpha_max=INDEPENDENT_ALPHA_HEADROOM * alpha.alpha)
    return IndependentSetup(car, eq, system, drift, ti, alpha, certificate, paper_koopman_design(system))


def independent_initial_state(setup: IndependentSetup, dx0: Sequence[float] = INDEPENDENT_DX0) -> np.ndarray:
    """The STD initial state: the STD drift with its measured (v_y, gamma, v_x) moved by ``dx0``.

    Parameters
    ----------
    setup : IndependentSetup
        The setting.
    dx0 : 3 floats
        Offset (m/s, rad/s, m/s).

    Returns
    -------
    ndarray (9,)
        STD state (:data:`drift.plants.STD_STATES`), steering and wheel speeds of the drift.
    """
    d = setup.drift
    return std_state(d.state3 + np.asarray(dx0, dtype=float), d.delta, float(d.x[7]), float(d.x[8]))


def independent_nmpc_penalty(setup: IndependentSetup, rule: PenaltyRule = "terminal_alpha") -> SoftPenalty:
    """Penalty of the soft NMPCs on the fitted car (module docstring).

    Parameters
    ----------
    setup : IndependentSetup
        The setting.
    rule : {"terminal_alpha", "exact"}
        ``"terminal_alpha"``: calibrated state weight, terminal weight alpha; ``"exact"``: both calibrated.

    Returns
    -------
    SoftPenalty

    Raises
    ------
    ValueError
        An unknown rule.
    """
    if rule not in PENALTY_RULES:
        raise ValueError(f"penalty rule must be one of {PENALTY_RULES}, got {rule!r}")
    calibrated = nmpc_penalty(setup.system, setup.level)
    return calibrated if rule == "exact" else replace(calibrated, terminal=setup.level)


def independent_controller(name: str, setup: IndependentSetup, penalty: PenaltyRule = "terminal_alpha") -> Controller:
    """A fresh controller of :data:`CONTROLLER_NAMES` designed on the fitted model.

    Parameters
    ----------
    name : str
        ``"nmpc_paper"``: Problem 1 with the terminal level ``setup.level`` (SQP path, IPOPT reference
        :data:`INDEPENDENT_FALLBACK_IPOPT`); ``"nmpc_soft"`` and ``"nmpc_offset_free"``:
        :func:`drift.scenarios.dependable_nmpc` with that level (tightened for the targets in the
        offset-free variant) and :func:`independent_nmpc_penalty` (SQP path); ``"kmpc_paper"``: Problem 3
        (DAQP path); ``"kmpc_offset_free"``: :func:`drift.scenarios.dependable_kmpc`.
    setup : IndependentSetup
        The setting.
    penalty : {"terminal_alpha", "exact"}
        Penalty rule of the soft NMPCs (:func:`independent_nmpc_penalty`).

    Returns
    -------
    Controller

    Raises
    ------
    ValueError
        An unknown name.
    """
    system = setup.system
    if name == "nmpc_paper":
        return paper_nmpc(system, alpha=setup.level, solver="sqp", ipopt=INDEPENDENT_FALLBACK_IPOPT)
    if name in ("nmpc_soft", "nmpc_offset_free"):
        variant = "soft" if name == "nmpc_soft" else "offset_free"
        weights = independent_nmpc_penalty(setup, penalty)
        return dependable_nmpc(variant, system, "sqp", penalty=weights, alpha=setup.level)
    if name == "kmpc_paper":
        return dependable_kmpc("paper", setup.design)
    if name == "kmpc_offset_free":
        return dependable_kmpc("offset_free", setup.design)
    raise ValueError(f"controller must be one of {CONTROLLER_NAMES}, got {name!r}")


@dataclass(frozen=True)
class HoldVerdict:
    """Whether a run held the STD drift (:func:`hold_verdict`).

    Attributes
    ----------
    held : bool
        |beta| > :data:`HOLD_BETA` and tracked outputs within :data:`HOLD_TOLERANCE` over the last window,
        the run complete, no solver failure.
    held_for : float
        Time from the start during which |beta| stayed above :data:`HOLD_BETA` (s): the run's length if it
        never dropped below.
    settled_error_tracked : float
        Largest |y - y_drift| / |y_drift| of the tracked outputs over the last window (-); inf for a run
        shorter than the window.
    beta_last : ndarray
        Sideslip over the last window (rad).
    solver_failures : int
        Steps whose solve failed.
    reason : str
        Why not held (``""`` if held).
    failures_last_window : int
        Of ``solver_failures``, those in the last window's steps (the rest are start-up failures).
    """

    held: bool
    held_for: float
    settled_error_tracked: float
    beta_last: np.ndarray
    solver_failures: int
    reason: str
    failures_last_window: int = 0


def hold_verdict(
    run: STDRun | ClosedLoopResult, drift: STDDrift | np.ndarray, window: int = HOLD_WINDOW
) -> HoldVerdict:
    """The verdict "held" of the module docstring for a run on the STD plant or on a 3-DOF model.

    Parameters
    ----------
    run : STDRun or ClosedLoopResult
        The closed loop: on the STD plant (:func:`run_controller`) or on the 3-DOF model (:func:`run_on_model`;
        its sideslip is arctan(v_y / v_x), the STD's beta at the centre of gravity).
    drift : STDDrift or ndarray (3,)
        The drift the tracked outputs are compared with: the STD drift, or a state [v_y, gamma, v_x].
    window : int
        Samples judged, >= 1.

    Returns
    -------
    HoldVerdict

    Raises
    ------
    ValueError
        ``window`` < 1.
    """
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window!r}")
    loop = run.run if isinstance(run, STDRun) else run
    x = np.asarray(loop.x, dtype=float)
    beta = run.beta if isinstance(run, STDRun) else np.arctan2(x[:, 0], x[:, 2])
    t = loop.Ts * np.arange(len(beta))
    below = np.flatnonzero(np.abs(beta) <= HOLD_BETA)
    held_for = float(t[below[0]] if len(below) else t[-1])
    failures = loop.solver_failures
    late = int(np.sum(~np.asarray(loop.step_success, dtype=bool)[-window:]))
    if loop.terminated or len(beta) < window + 1:
        reason = loop.terminated or "run shorter than the window"
        return HoldVerdict(False, held_for, float("inf"), beta[-window:], failures, reason, late)
    y = tracked_outputs(x[-window:], DRIFT_TRACKED)
    reference = drift.state3 if isinstance(drift, STDDrift) else np.asarray(drift, dtype=float).reshape(3)
    y_ref = tracked_outputs(reference, DRIFT_TRACKED)
    err = float(np.max(np.abs(y - y_ref) / np.abs(y_ref)))
    reasons = []
    if np.any(np.abs(beta[-window:]) <= HOLD_BETA):
        reasons.append(f"|beta| fell to {np.rad2deg(np.min(np.abs(beta[-window:]))):.1f} deg")
    if err > HOLD_TOLERANCE:
        reasons.append(
            f"tracked outputs {100 * err:.1f} % from the {'STD drift' if isinstance(drift, STDDrift) else 'reference'}"
        )
    if failures:
        reasons.append(f"{failures} solver failures")
    return HoldVerdict(not reasons, held_for, err, beta[-window:], failures, "; ".join(reasons), late)


@dataclass(frozen=True)
class IndependentRun:
    """One controller on the STD plant (:func:`run_controller`).

    Attributes
    ----------
    name : str
        One of :data:`CONTROLLER_NAMES`.
    std : STDRun
        The closed loop.
    verdict : HoldVerdict
        Its verdict.
    offset_free : OffsetFreeHistory or None
        The offset-free variants' observer and target record, one row per step (None for the others).
    """

    name: str
    std: STDRun
    verdict: HoldVerdict
    offset_free: OffsetFreeHistory | None = None


def run_controller(
    name: str,
    setup: IndependentSetup | None = None,
    plant: STDPlant | None = None,
    steps: int = INDEPENDENT_STEPS,
    dx0: Sequence[float] = INDEPENDENT_DX0,
    drive: Drive = INDEPENDENT_DRIVE,
    penalty: PenaltyRule = "terminal_alpha",
) -> IndependentRun:
    """One controller of :data:`CONTROLLER_NAMES` in closed loop on the STD plant, and its verdict.

    Parameters
    ----------
    name : str
        The controller (:func:`independent_controller`).
    setup : IndependentSetup, optional
        :func:`independent_setup` by default.
    plant : STDPlant, optional
        ``STDPlant(INDEPENDENT_VEHICLE)`` (every effect on) by default.
    steps : int
        Closed-loop steps, >= 1.
    dx0 : 3 floats
        Initial offset from the STD drift (:func:`independent_initial_state`).
    drive : {"traction", "direct"}
        Drive rule of the actuator layer.
    penalty : {"terminal_alpha", "exact"}
        Penalty rule of the soft NMPCs (:func:`independent_nmpc_penalty`).

    Returns
    -------
    IndependentRun

    Raises
    ------
    ValueError
        An unknown name, or as :func:`drift.plants.simulate_std`.
    """
    setup = independent_setup() if setup is None else setup
    plant = STDPlant(INDEPENDENT_VEHICLE) if plant is None else plant
    ctrl = independent_controller(name, setup, penalty)
    run = simulate_std(setup.system, ctrl, independent_initial_state(setup, dx0), steps, plant, drive)
    history = ctrl.history if isinstance(ctrl, OffsetFreeMPC) else None
    return IndependentRun(name, run, hold_verdict(run, setup.drift), history)


@dataclass(frozen=True)
class ModelRun:
    """One controller on the fitted 3-DOF model itself (:func:`run_on_model`).

    Attributes
    ----------
    name : str
        One of :data:`CONTROLLER_NAMES`.
    run : ClosedLoopResult
        The closed loop on the fitted model (1) (no mismatch, no actuator layer).
    verdict : HoldVerdict
        Its verdict against the fitted model's reference.
    """

    name: str
    run: ClosedLoopResult
    verdict: HoldVerdict


def run_on_model(
    name: str,
    setup: IndependentSetup | None = None,
    steps: int = INDEPENDENT_STEPS,
    dx0: Sequence[float] = INDEPENDENT_DX0,
    penalty: PenaltyRule = "terminal_alpha",
) -> ModelRun:
    """One controller in closed loop on the fitted 3-DOF model it was designed on: the baseline without mismatch.

    It starts from the same measured state as :func:`run_controller` (the STD drift moved by ``dx0``, in
    (v_y, gamma, v_x)) and is judged by :func:`hold_verdict` against the fitted model's reference.

    Parameters
    ----------
    name : str
        The controller (:func:`independent_controller`).
    setup : IndependentSetup, optional
        :func:`independent_setup` by default.
    steps : int
        Closed-loop steps, >= 1.
    dx0 : 3 floats
        Offset from the STD drift (m/s, rad/s, m/s).
    penalty : {"terminal_alpha", "exact"}
        Penalty rule of the soft NMPCs.

    Returns
    -------
    ModelRun

    Raises
    ------
    ValueError
        An unknown name, or as :func:`drift.simulation.simulate`.
    """
    setup = independent_setup() if setup is None else setup
    ctrl = independent_controller(name, setup, penalty)
    start = setup.drift.state3 + np.asarray(dx0, dtype=float).reshape(3) - setup.system.x_ref
    run = simulate(setup.system, ctrl, start, steps)
    return ModelRun(name, run, hold_verdict(run, setup.system.x_ref))


def _run_case(case: RunCase, setup: IndependentSetup) -> IndependentRun:
    plant = STDPlant(INDEPENDENT_VEHICLE, case.effects_off)
    return run_controller(case.name, setup, plant, case.steps, drive=case.drive, penalty=case.penalty)


def _cost(case: RunCase) -> float:
    """Rough cost of a case (s), for the order of :func:`run_cases` (measured per step on a 2-core Xeon: the
    paper NMPC's IPOPT answers carry it, and with ``"wheel_spin"`` off the plant takes ten times the sub-steps)."""
    per_step = {"nmpc_paper": 0.013, "nmpc_soft": 0.008, "nmpc_offset_free": 0.004, "kmpc_offset_free": 0.002}
    plant = 0.006 if "wheel_spin" in case.effects_off else 0.001
    return case.steps * (per_step.get(case.name, 0.0005) + plant)


def run_cases(
    cases: Sequence[RunCase], setup: IndependentSetup | None = None, n_jobs: int = INDEPENDENT_JOBS
) -> list[IndependentRun]:
    """Several closed loops on the STD plant, in ``n_jobs`` processes (joblib); the results in order.

    The cases are handed out one at a time, the costliest first (:func:`_cost`), to whichever process is free.

    Parameters
    ----------
    cases : sequence of RunCase
        The closed loops.
    setup : IndependentSetup, optional
        :func:`independent_setup` by default; sent to the worker processes, which do not recompute it.
    n_jobs : int
        Processes, >= 1 (1: in this process).

    Returns
    -------
    list of IndependentRun
        One per case, in the order of ``cases``; the same runs whatever ``n_jobs`` (each run builds its own
        controller and is deterministic).
    """
    setup = independent_setup() if setup is None else setup
    if n_jobs == 1 or len(cases) < 2:
        return [_run_case(c, setup) for c in cases]
    from joblib import Parallel, delayed

    order = sorted(range(len(cases)), key=lambda i: -_cost(cases[i]))
    done = Parallel(n_jobs=int(n_jobs), batch_size=1)(delayed(_run_case)(cases[i], setup) for i in order)
    out = dict(zip(order, done))
    return [out[i] for i in range(len(cases))]


def independent_record(result: IndependentRun) -> dict:
    """The record ``independent_plant.<controller>`` of ``figures/results.json``.

    Parameters
    ----------
    result : IndependentRun
        From :func:`run_controller`.

    Returns
    -------
    dict
        ``plant``, ``vehicle``, ``integrator``, ``drive``, ``effects_off``, ``held``, ``held_for`` (s),
        ``settled_error_tracked`` (None if the run ended early), ``solver_failures``, ``failures_last_2s``
        (of them, those in the last window), ``reference_fallbacks``,
        ``rate_limited_steps``, ``acceleration_limited_steps``, ``drive_limited_steps``, ``reason``,
        ``rear_force_rms_error`` (N, commanded minus the STD's rear force over the last window), and
        ``trajectory``: ``dt`` (s),
        ``n_sub``, ``x0`` and ``x_final`` (the STD states), ``u`` (the STD inputs applied, one row a step) and
        ``beta_last_2s`` (rad).
    """
    r, v = result.std, result.verdict
    return {
        "plant": "commonroad std",
        "vehicle": r.plant.vehicle,
        "integrator": "rk4",
        "drive": r.drive,
        "effects_off": list(r.plant.effects_off),
        "held": v.held,
        "held_for": v.held_for,
        "settled_error_tracked": v.settled_error_tracked if np.isfinite(v.settled_error_tracked) else None,
        "solver_failures": v.solver_failures,
        "failures_last_2s": v.failures_last_window,
        "reference_fallbacks": r.run.reference_fallbacks,
        "rate_limited_steps": int(np.sum(r.rate_limited)),
        "acceleration_limited_steps": int(np.sum(r.acceleration_limited)),
        "drive_limited_steps": int(np.sum(r.drive_limited)),
        "reason": v.reason,
        "rear_force_rms_error": rear_force_error(r),
        "trajectory": {
            "dt": r.plant.Ts,
            "n_sub": int(r.plant.n_sub),
            "x0": r.x_std[0],
            "u": r.u_std,
            "x_final": r.x_std[-1],
            "beta_last_2s": v.beta_last,
        },
    }


def reference_comparison(setup: IndependentSetup) -> dict:
    """The fitted model's drift reference beside the matching STD drift, and their differences.

    Parameters
    ----------
    setup : IndependentSetup
        The setting.

    Returns
    -------
    dict
        ``fitted``: ``x`` ([v_y, gamma, v_x]), ``u`` ([F_yf, F_xr], N), ``delta``, ``beta`` (rad), ``speed``
        (m/s), ``kind``, ``eigenvalues_real`` (1/s); ``std``: :meth:`~drift.plants.fit.STDDrift.as_dict`;
        ``difference``: STD minus fitted of ``delta``, ``speed``, ``drive_force`` (N) and ``v_x``.
    """
    eq, d, m = setup.equilibrium, setup.drift, setup.car.params.m
    vy, gamma, vx = eq.x
    fitted = {
        "x": eq.x,
        "u": eq.u,
        "delta": INDEPENDENT_REFERENCE[0],
        "beta": float(np.arctan2(vy, vx)),
        "speed": float(np.hypot(vy, vx)),
        "kind": eq.kind,
        "eigenvalues_real": eq.as_dict()["eigenvalues_real"],
    }
    std = d.as_dict(m)
    difference = {
        "delta": std["delta"] - fitted["delta"],
        "speed": std["speed"] - fitted["speed"],
        "drive_force": std["drive_force"] - float(eq.u[1]),
        "vx": float(d.state3[2] - vx),
    }
    return {"fitted": fitted, "std": std, "difference": difference}


def rear_force_error(run: STDRun, window: int = HOLD_WINDOW) -> float:
    """RMS of the commanded minus the STD's rear longitudinal force over the last ``window`` steps (N).

    Parameters
    ----------
    run : STDRun
        The closed loop.
    window : int
        Steps, >= 1.

    Returns
    -------
    float
        The RMS (N); over the whole run if it is shorter.
    """
    gap = (run.rear_force_command - run.rear_force)[-int(window) :]
    return float(np.sqrt(np.mean(gap**2))) if len(gap) else float("nan")


def effect_cases(
    name: str,
    effects: Sequence[str] = EFFECTS,
    drive: Drive = INDEPENDENT_DRIVE,
    steps: int = INDEPENDENT_STEPS,
    penalty: PenaltyRule = "terminal_alpha",
) -> list[RunCase]:
    """The cases of one controller with every effect on and with each of ``effects`` switched off in turn.

    Parameters
    ----------
    name : str
        One of :data:`CONTROLLER_NAMES`.
    effects : sequence of str
        Effects of :data:`drift.plants.EFFECTS`.
    drive : {"traction", "direct"}
        Drive rule of the actuator layer.
    steps : int
        Closed-loop steps per run.
    penalty : {"terminal_alpha", "exact"}
        Penalty rule of the soft NMPCs (:func:`independent_nmpc_penalty`).

    Returns
    -------
    list of RunCase
        Every effect on first, then one case per effect.  Their verdicts compare with the matching STD drift
        of the full model, the drift the controller is asked to hold.
    """
    return [RunCase(name, (), drive, steps, penalty)] + [RunCase(name, (e,), drive, steps, penalty) for e in effects]


def effect_summary(result: IndependentRun) -> dict:
    """One row of the effect table: ``effects_off``, ``drive``, ``held``, ``held_for`` (s), ``solver_failures``,
    ``failures_last_2s``, ``settled_error_tracked`` (None if the run ended early), ``rear_force_rms_error`` (N)
    and ``reason``.

    Parameters
    ----------
    result : IndependentRun
        A run of :func:`effect_cases`.

    Returns
    -------
    dict
    """
    v = result.verdict
    return {
        "effects_off": list(result.std.plant.effects_off),
        "drive": result.std.drive,
        "held": v.held,
        "held_for": v.held_for,
        "solver_failures": v.solver_failures,
        "failures_last_2s": v.failures_last_window,
        "settled_error_tracked": v.settled_error_tracked if np.isfinite(v.settled_error_tracked) else None,
        "rear_force_rms_error": rear_force_error(result.std),
        "reason": v.reason,
    }
