"""The dependable variants of the paper's controllers on one scenario, and the comparison on the paper's cases.

:func:`run_scenario` runs one closed loop of a controller (``"nmpc"``, ``"kmpc"``, ``"lqr"``) in one variant
(:data:`drift.scenarios.VARIANTS`) on a plant whose friction coefficient mu and air-resistance coefficients
C_x, C_y may differ from the controller's model (Table 1), from an initial state, optionally with the
disturbance (47): it is what ``python -m drift simulate`` prints.  :func:`dependable_record` turns a run
into the record ``dependable.<variant>.<case>.<controller>`` of ``figures/results.json``; the cases are
:data:`DEPENDABLE_CASES`, the paper's six (Figs. 9, 10, 16, 17 and (47)).

Settled errors are judged on the last ``window`` = 50 samples: ``settled_error`` is the largest of
|x_i - x_ref,i| / |x_ref,i| over those samples and the three states, ``settled_error_tracked`` the same over
the two tracked outputs (:data:`drift.control.offset_free.DRIFT_TRACKED`: sideslip and yaw rate).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..control.base import Controller, SoftPenalty
from ..control.offset_free import DRIFT_TRACKED, OffsetFreeHistory, OffsetFreeMPC, tracked_outputs
from ..scenarios import (
    KOOPMAN_DX0,
    KOOPMAN_REFERENCE,
    NMPC_DX0,
    NMPC_REFERENCE,
    PAPER_DISTURBANCE,
    PAPER_PERTURBATIONS,
    VARIANTS,
    dependable_kmpc,
    dependable_nmpc,
    paper_koopman_design,
    reference_system,
)
from ..simulation import ClosedLoopResult, perturbed_plant, simulate
from ..vehicle.transformed import TransformedSystem
from .sweep.factories import lqr_controller

__all__ = [
    "CONTROLLERS",
    "DEPENDABLE_CASES",
    "SETTLE_WINDOW",
    "ScenarioRun",
    "settled_errors",
    "scenario_system",
    "scenario_controller",
    "run_scenario",
    "case_arguments",
    "dependable_record",
]

CONTROLLERS: tuple[str, ...] = ("nmpc", "kmpc", "lqr")
"""Controllers of :func:`run_scenario`: the NMPC of Section 4.1, the Koopman-MPC of Section 4.2, the LQR (40)."""

DEPENDABLE_CASES: tuple[str, ...] = ("nominal", "mu-0.05", "mu+0.05", "C-0.1", "C+0.1", "disturbance")
"""The paper's six cases: nominal, Delta mu = -+0.05, Delta C_x = Delta C_y = -+0.1, and the disturbance (47)."""

SETTLE_WINDOW = 50
"""Samples over which the settled errors are judged (0.5 s)."""


def settled_errors(
    run: ClosedLoopResult, tracked: Sequence[str] = DRIFT_TRACKED, window: int = SETTLE_WINDOW
) -> tuple[float, float]:
    """(settled_error, settled_error_tracked) of ``run`` (module docstring), or (inf, inf) for a short run.

    Parameters
    ----------
    run : ClosedLoopResult
        The closed loop (absolute states from ``run.x``).
    tracked : sequence of 2 str
        The tracked outputs (:data:`drift.control.offset_free.TRACKABLE_OUTPUTS`).
    window : int
        Last samples judged, >= 1.

    Returns
    -------
    (float, float)
        Largest relative deviation of the states and of the tracked outputs over the window (-); inf if the
        run ended early or has fewer than ``window`` samples.

    Raises
    ------
    ValueError
        ``window`` < 1, or bad tracked names.
    """
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window!r}")
    if run.terminated or len(run.dx) < window:
        return float("inf"), float("inf")
    x, x_ref = run.x[-window:], run.system.x_ref
    e = float(np.max(np.abs(x - x_ref) / np.abs(x_ref)))
    y, y_ref = tracked_outputs(x, tracked), tracked_outputs(x_ref, tracked)
    return e, float(np.max(np.abs(y - y_ref) / np.abs(y_ref)))


@dataclass(frozen=True)
class ScenarioRun:
    """One closed loop of :func:`run_scenario`.

    Attributes
    ----------
    controller : str
        ``"nmpc"``, ``"kmpc"`` or ``"lqr"``.
    variant : str
        ``"paper"``, ``"soft"`` or ``"offset_free"``.
    run : ClosedLoopResult
        The closed loop on the plant.
    plant : dict
        The plant's parameters: ``mu``, ``C_x``, ``C_y`` (-), ``d_mu``, ``dC`` and ``disturbance`` (bool).
    tracked : tuple of str
        The outputs the errors are judged on (:data:`~drift.control.offset_free.DRIFT_TRACKED`).
    settled_error, settled_error_tracked : float
        :func:`settled_errors` of the run.
    flagged_targets : int
        Steps whose target the offset-free controller rejected (0 for the other variants).
    history : OffsetFreeHistory or None
        The offset-free controller's per-step estimates and targets (None for the other variants).
    """

    controller: str
    variant: str
    run: ClosedLoopResult
    plant: dict
    tracked: tuple[str, ...]
    settled_error: float
    settled_error_tracked: float
    flagged_targets: int = 0
    history: OffsetFreeHistory | None = field(default=None, repr=False)

    @property
    def max_input_violation(self) -> float:
        """Largest violation of the input set Delta U (17a) / Delta U_D (44a) by the commanded inputs (N)."""
        du = self.run.du
        return float(np.max(self.run.system.input_set.violation(du))) if len(du) else 0.0

    def as_json(self) -> dict:
        """The JSON of ``python -m drift simulate --json``.

        Returns
        -------
        dict
            ``controller``, ``variant``, ``plant``, ``x`` (N+1 absolute states), ``u_applied`` (N absolute
            inputs the plant received), ``u_commanded``, ``tracked``, ``solver_failures``,
            ``reference_fallbacks``, ``slack_steps``, ``clipped_steps``, ``flagged_targets``,
            ``max_input_violation``, ``settled_error``, ``settled_error_tracked`` (None if the run ended
            early), ``terminated`` and ``Ts``.
        """
        r = self.run

        def finite(v: float) -> float | None:
            return float(v) if np.isfinite(v) else None

        return {
            "controller": self.controller,
            "variant": self.variant,
            "plant": self.plant,
            "Ts": r.Ts,
            "x": r.x.tolist(),
            "u_applied": r.u_applied.tolist(),
            "u_commanded": r.u.tolist(),
            "tracked": list(self.tracked),
            "solver_failures": r.solver_failures,
            "reference_fallbacks": r.reference_fallbacks,
            "slack_steps": r.slack_steps,
            "clipped_steps": r.clipped_steps,
            "flagged_targets": self.flagged_targets,
            "max_input_violation": self.max_input_violation,
            "settled_error": finite(self.settled_error),
            "settled_error_tracked": finite(self.settled_error_tracked),
            "terminated": r.terminated,
        }


def scenario_system(controller: str) -> TransformedSystem:
    """The reference system of a controller: (36) for the NMPC and the LQR, (43) for the Koopman-MPC.

    Parameters
    ----------
    controller : {"nmpc", "kmpc", "lqr"}
        The controller.

    Returns
    -------
    TransformedSystem

    Raises
    ------
    ValueError
        An unknown controller.
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"controller must be one of {CONTROLLERS}, got {controller!r}")
    return reference_system(KOOPMAN_REFERENCE if controller == "kmpc" else NMPC_REFERENCE)


def scenario_controller(controller: str, variant: str, penalty: SoftPenalty | None = None) -> Controller:
    """A fresh controller of :func:`run_scenario` on its real-time path.

    Parameters
    ----------
    controller : {"nmpc", "kmpc", "lqr"}
        The NMPC (:func:`drift.scenarios.dependable_nmpc`, SQP path), the Koopman-MPC
        (:func:`drift.scenarios.dependable_kmpc`, DAQP path) or the LQR (40) (``"paper"`` variant only: it has
        no constraints to soften and no model to augment).
    variant : {"paper", "soft", "offset_free"}
        The variant.
    penalty : SoftPenalty, optional
        Exact-penalty weights of the soft variants; calibrated (:func:`drift.scenarios.nmpc_penalty`,
        :func:`drift.scenarios.kmpc_penalty`) if omitted.

    Returns
    -------
    Controller

    Raises
    ------
    ValueError
        An unknown controller or variant, or the LQR in a variant other than ``"paper"``.
    """
    system = scenario_system(controller)
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    if controller == "lqr":
        if variant != "paper":
            raise ValueError(f"the LQR has only the 'paper' variant (no constraints, no model), got {variant!r}")
        return lqr_controller(system)
    if controller == "nmpc":
        return dependable_nmpc(variant, system, penalty=penalty)
    return dependable_kmpc(variant, paper_koopman_design(system), penalty=penalty)


def run_scenario(
    controller: str,
    variant: str = "paper",
    mu: float | None = None,
    dC: float = 0.0,
    dx0: Sequence[float] | None = None,
    steps: int = 500,
    disturbance: bool = False,
    penalty: SoftPenalty | None = None,
) -> ScenarioRun:
    """One closed loop of a controller in a variant, on a plant with friction ``mu`` and C + ``dC``.

    The controller keeps the nominal model (Table 1) and its reference: (36) for the NMPC and the LQR, (43)
    for the Koopman-MPC.

    Parameters
    ----------
    controller : {"nmpc", "kmpc", "lqr"}
        The controller (:func:`scenario_controller`).
    variant : {"paper", "soft", "offset_free"}
        The variant.
    mu : float, optional
        The plant's friction coefficient mu (-), > 0; Table 1's by default.
    dC : float
        Added to both air-resistance coefficients C_x and C_y of the plant (-), as the paper's Delta C_x =
        Delta C_y; the plant's parameters are validated by :class:`~drift.vehicle.params.VehicleParams`.
    dx0 : 3 floats, optional
        Initial deviation from the reference (m/s, rad/s, m/s), inside Delta X (17b); the paper's
        Delta x_0 (Section 4.1) or Delta x_D(0) (Section 4.2) by default.
    steps : int
        Closed-loop steps of T_s = 0.01 s, >= 1.
    disturbance : bool
        Add the disturbance d(k) of eq. (47).
    penalty : SoftPenalty, optional
        Exact-penalty weights of the soft variants (calibrated if omitted).

    Returns
    -------
    ScenarioRun

    Raises
    ------
    ValueError
        A bad controller, variant, ``mu`` <= 0, a ``dC`` that is not finite or that the plant's parameters
        reject, a ``dx0`` that is not 3 finite numbers or lies outside Delta X (17b), or ``steps`` < 1.
    """
    system = scenario_system(controller)
    params = system.model.params
    if mu is not None and not (np.isfinite(mu) and mu > 0):
        raise ValueError(f"mu must be a friction coefficient > 0, got {mu!r}")
    if not np.isfinite(dC):
        raise ValueError(f"dC must be finite, got {dC!r}")
    if isinstance(steps, bool) or int(steps) != steps or steps < 1:
        raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
    if dx0 is None:
        dx0 = KOOPMAN_DX0 if controller == "kmpc" else NMPC_DX0
    dx0 = np.asarray(dx0, dtype=float)
    if dx0.shape != (3,) or not np.all(np.isfinite(dx0)):
        raise ValueError(f"dx0 must be 3 finite numbers (m/s, rad/s, m/s), got {dx0.tolist()!r}")
    system.state_set.require(dx0, "initial deviation dx0")
    d_mu = 0.0 if mu is None else float(mu) - params.mu
    ctrl = scenario_controller(controller, variant, penalty)
    plant = perturbed_plant(system, d_mu=d_mu, d_Cx=float(dC), d_Cy=float(dC))
    dist = PAPER_DISTURBANCE.function(0, int(steps)) if disturbance else None
    run = simulate(system, ctrl, dx0, int(steps), plant=plant, disturbance=dist)
    e, et = settled_errors(run)
    pp = plant.model.params
    history = ctrl.history if isinstance(ctrl, OffsetFreeMPC) else None
    return ScenarioRun(
        controller=controller,
        variant=variant,
        run=run,
        plant={"mu": pp.mu, "C_x": pp.C_x, "C_y": pp.C_y, "d_mu": d_mu, "dC": float(dC), "disturbance": disturbance},
        tracked=tuple(DRIFT_TRACKED),
        settled_error=e,
        settled_error_tracked=et,
        flagged_targets=0 if history is None else history.flagged_steps,
        history=history,
    )


def case_arguments(case: str) -> dict:
    """Keyword arguments of :func:`run_scenario` for one of :data:`DEPENDABLE_CASES`.

    Parameters
    ----------
    case : str
        One of :data:`DEPENDABLE_CASES`.

    Returns
    -------
    dict
        ``mu`` (None for the nominal value), ``dC`` and ``disturbance``.

    Raises
    ------
    ValueError
        An unknown case.
    """
    if case not in DEPENDABLE_CASES:
        raise ValueError(f"case must be one of {DEPENDABLE_CASES}, got {case!r}")
    if case == "disturbance":
        return {"mu": None, "dC": 0.0, "disturbance": True}
    pert = PAPER_PERTURBATIONS[case]
    mu = None if "d_mu" not in pert else reference_system().model.params.mu + pert["d_mu"]
    return {"mu": mu, "dC": pert.get("d_Cx", 0.0), "disturbance": False}


def dependable_record(scenario: ScenarioRun) -> dict:
    """The record ``dependable.<variant>.<case>.<controller>`` of one run.

    Parameters
    ----------
    scenario : ScenarioRun
        From :func:`run_scenario`.

    Returns
    -------
    dict
        ``solver_failures``, ``reference_fallbacks``, ``slack_steps``, ``max_input_violation`` (N),
        ``settled_error`` (-); for the ``"offset_free"`` variant also ``tracked`` and
        ``settled_error_tracked``, and ``flagged_targets``; ``clipped_steps`` and ``steps`` beside.
    """
    r = scenario.run
    out = {
        "solver_failures": r.solver_failures,
        "reference_fallbacks": r.reference_fallbacks,
        "slack_steps": r.slack_steps,
        "max_input_violation": scenario.max_input_violation,
        "settled_error": scenario.settled_error if np.isfinite(scenario.settled_error) else None,
        "clipped_steps": r.clipped_steps,
        "steps": int(len(r.du)),
    }
    if scenario.variant == "offset_free":
        et = scenario.settled_error_tracked
        out.update(
            tracked=list(scenario.tracked),
            settled_error_tracked=et if np.isfinite(et) else None,
            flagged_targets=scenario.flagged_targets,
        )
    return out
