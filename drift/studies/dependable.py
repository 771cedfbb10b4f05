"""The dependable variants of the paper's controllers on one scenario (``python -m drift simulate``), and their
comparison on the paper's cases. A settled error is the largest |x_i - x_ref,i| / |x_ref,i| over the last
:data:`SETTLE_WINDOW` samples, of the states or of the tracked outputs; a run has *settled* if it is complete and the
settled error of its judged outputs (:attr:`ScenarioVerdict.judged`) is at most :data:`SETTLE_TOLERANCE`.
ValueError for unknown names and values out of range.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ..control.base import SLACK_TOL, Controller, SoftPenalty
from ..control.offset_free import DRIFT_TRACKED, OffsetFreeMPC
from ..control.offset_free.controller import OffsetFreeHistory
from ..control.offset_free.outputs import tracked_outputs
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
    paper_kmpc,
    paper_koopman_design,
    paper_nmpc,
    reference_system,
)
from ..scenarios.dependable import (
    DEPENDABLE_IPOPT,
    DEPENDABLE_SQP,
    PROVED_ALPHA,
    kmpc_penalty,
    nmpc_penalty,
    variant_alpha,
)
from ..scenarios.specs import lqr_controller
from ..simulation import ClosedLoopResult, perturbed_plant, simulate
from ..vehicle.transformed import TransformedSystem

__all__ = [
    "CONTROLLERS",
    "DEPENDABLE_CASES",
    "SETTLE_WINDOW",
    "SETTLE_TOLERANCE",
    "STATE_OUTPUTS",
    "ScenarioVerdict",
    "ScenarioRun",
    "settled_errors",
    "scenario_system",
    "scenario_controller",
    "run_scenario",
    "case_arguments",
    "dependable_record",
    "variant_penalty",
    "compare_variants",
    "ExactnessCheck",
    "exactness_pair",
    "EXACTNESS_SQP",
    "exactness_check",
    "exactness_states",
]

CONTROLLERS: tuple[str, ...] = ("nmpc", "kmpc", "lqr")
"""Controllers of :func:`run_scenario`: the NMPC of Section 4.1, the Koopman-MPC of Section 4.2, the LQR (40)."""

DEPENDABLE_CASES: tuple[str, ...] = ("nominal", "mu-0.05", "mu+0.05", "C-0.1", "C+0.1", "disturbance")
"""The paper's six cases: nominal, Delta mu = -+0.05, Delta C_x = Delta C_y = -+0.1, and the disturbance (47)."""

SETTLE_WINDOW = 50
"""Samples over which the settled errors are judged (0.5 s)."""

SETTLE_TOLERANCE = 0.05
"""Largest settled error of a settled run (-): 5 %, the relative tolerance of the sweeps' success criterion
(:class:`~drift.studies.sweep.SuccessCriterion`) and of the hold verdict of the independent plant."""

STATE_OUTPUTS: tuple[str, ...] = ("vy", "gamma", "vx")
"""The three states as outputs (:data:`~drift.control.offset_free.outputs.TRACKABLE_OUTPUTS`), judged by the verdict of
the ``"paper"`` and ``"soft"`` variants."""


def settled_errors(
    run: ClosedLoopResult, tracked: Sequence[str] = DRIFT_TRACKED, window: int = SETTLE_WINDOW
) -> tuple[float, float]:
    """(settled error of the states, of the tracked outputs) of ``run`` (-); (inf, inf) for a run that ended early.

    Parameters
    ----------
    run : ClosedLoopResult
    tracked : sequence of 2 str
        Tracked outputs (:data:`drift.control.offset_free.outputs.TRACKABLE_OUTPUTS`).
    window : int
        Last samples judged, >= 1; a shorter run gives (inf, inf).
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
class ScenarioVerdict:
    """Whether a run of :func:`run_scenario` settled, and what it counted (:meth:`ScenarioRun.verdict`)."""

    settled: bool
    """Complete, and the settled error of the ``judged`` outputs at most ``tolerance``."""
    judged: tuple[str, ...]
    """The outputs judged: the tracked ones for ``"offset_free"`` (which holds them without offset and lets v_x settle
    off its reference), else :data:`STATE_OUTPUTS`."""
    error: float
    """Settled error of the judged outputs (-); inf for a run that ended early or is shorter than ``window``."""
    tolerance: float
    """Largest settled error of a settled run (-)."""
    window: int
    """Last samples judged."""
    steps: int
    """Steps that ran."""
    solver_failures: int
    """Steps whose solve failed; the controller's fallback input was applied."""
    reference_fallbacks: int
    """Steps the reference solver answered where the real-time one failed (solved steps)."""
    capped_steps: int
    """Steps answered by a solver's best iterate after its work cap (solved steps)."""
    slack_steps: int
    """Steps whose plan used the slack of a softened constraint."""
    clipped_steps: int
    """Steps whose commanded force the plant saturated at its tires' friction limits (4a), (4b)."""
    flagged_targets: int
    """Steps whose new steady-state target the offset-free controller rejected, keeping the previous one."""
    terminated: str
    """``""`` if all steps ran, else why the plant stopped."""
    reason: str
    """Why the run did not settle (``""`` if it did)."""

    def as_dict(self) -> dict:
        """The fields, JSON-ready (inf becomes None, tuples lists)."""
        out = {k: list(v) if isinstance(v, tuple) else v for k, v in self.__dict__.items()}
        out["error"] = float(self.error) if np.isfinite(self.error) else None
        return out


@dataclass(frozen=True)
class ScenarioRun:
    """One closed loop of :func:`run_scenario`."""

    controller: str
    """One of :data:`CONTROLLERS`."""
    variant: str
    """One of :data:`drift.scenarios.VARIANTS`."""
    run: ClosedLoopResult
    """The closed loop on the plant."""
    plant: dict
    """The plant: ``mu``, ``C_x``, ``C_y``, ``d_mu``, ``dC`` (-) and ``disturbance``."""
    tracked: tuple[str, ...]
    """Outputs of the tracked error (:data:`~drift.control.offset_free.DRIFT_TRACKED`)."""
    settled_error: float
    """Settled error of the states."""
    settled_error_tracked: float
    """Settled error of the tracked outputs."""
    flagged_targets: int = 0
    """Steps whose target the offset-free controller rejected (0 for the other variants)."""
    history: OffsetFreeHistory | None = field(default=None, repr=False)
    """The offset-free controller's per-step estimates and targets (None for the other variants)."""

    def __repr__(self) -> str:
        p, r = self.plant, self.run
        return (
            f"ScenarioRun(controller={self.controller!r}, variant={self.variant!r}, mu={p['mu']:.4g}, "
            f"dC={p['dC']:.4g}, disturbance={p['disturbance']}, steps={len(r.du)}, settled={self.verdict().settled}, "
            f"solver_failures={r.solver_failures}, reference_fallbacks={r.reference_fallbacks}, "
            f"capped_steps={r.capped_steps}, slack_steps={r.slack_steps}, clipped_steps={r.clipped_steps}, "
            f"flagged_targets={self.flagged_targets}, terminated={r.terminated!r})"
        )

    def verdict(self, tolerance: float = SETTLE_TOLERANCE) -> ScenarioVerdict:
        """Whether the run settled within ``tolerance``, judged on the tracked outputs for ``"offset_free"`` and on the
        states otherwise, over the last :data:`SETTLE_WINDOW` samples, with the run's counts.

        Parameters
        ----------
        tolerance : float
            Largest settled error (-), > 0. Default: :data:`SETTLE_TOLERANCE`.
        """
        if not (np.isfinite(tolerance) and tolerance > 0):
            raise ValueError(f"tolerance must be a finite number > 0, got {tolerance!r}")
        r, offset_free = self.run, self.variant == "offset_free"
        judged = self.tracked if offset_free else STATE_OUTPUTS
        error = self.settled_error_tracked if offset_free else self.settled_error
        steps = len(r.du)
        if r.terminated:
            reason = r.terminated
        elif not np.isfinite(error):
            reason = f"the run has {steps} steps, too few for a window of {SETTLE_WINDOW} samples"
        elif error > tolerance:
            reason = f"{', '.join(judged)} {100 * error:.3g} % from the reference, above {100 * tolerance:.3g} %"
        else:
            reason = ""
        return ScenarioVerdict(
            settled=not reason,
            judged=tuple(judged),
            error=float(error),
            tolerance=float(tolerance),
            window=SETTLE_WINDOW,
            steps=steps,
            solver_failures=r.solver_failures,
            reference_fallbacks=r.reference_fallbacks,
            capped_steps=r.capped_steps,
            slack_steps=r.slack_steps,
            clipped_steps=r.clipped_steps,
            flagged_targets=self.flagged_targets,
            terminated=r.terminated,
            reason=reason,
        )

    @property
    def max_input_violation(self) -> float:
        """Largest violation of Delta U (17a) or Delta U_D (44a) by the commanded inputs (N)."""
        du = self.run.du
        return float(np.max(self.run.system.input_set.violation(du))) if len(du) else 0.0

    def as_json(self, tolerance: float = SETTLE_TOLERANCE) -> dict:
        """The JSON of ``python -m drift simulate --json``: the fields, the trajectory, the counts and ``verdict``
        (:meth:`ScenarioVerdict.as_dict`).

        Parameters
        ----------
        tolerance : float
            As for :meth:`verdict`.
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
            "capped_steps": r.capped_steps,
            "slack_steps": r.slack_steps,
            "clipped_steps": r.clipped_steps,
            "flagged_targets": self.flagged_targets,
            "max_input_violation": self.max_input_violation,
            "settled_error": finite(self.settled_error),
            "settled_error_tracked": finite(self.settled_error_tracked),
            "terminated": r.terminated,
            "verdict": self.verdict(tolerance).as_dict(),
        }


def scenario_system(controller: str) -> TransformedSystem:
    """The reference system of a controller: (36) for the NMPC and the LQR, (43) for the Koopman-MPC.

    Parameters
    ----------
    controller : str
        One of :data:`CONTROLLERS`.
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"controller must be one of {CONTROLLERS}, got {controller!r}")
    return reference_system(KOOPMAN_REFERENCE if controller == "kmpc" else NMPC_REFERENCE)


def scenario_controller(controller: str, variant: str, penalty: SoftPenalty | None = None) -> Controller:
    """A fresh controller of :func:`run_scenario` on its real-time path: :func:`drift.scenarios.dependable_nmpc` (SQP),
    :func:`drift.scenarios.dependable_kmpc` (DAQP), or the LQR (40), which has only the ``"paper"`` variant.

    Parameters
    ----------
    controller, variant : str
        Of :data:`CONTROLLERS` and :data:`drift.scenarios.VARIANTS`.
    penalty : SoftPenalty, optional
        Exact-penalty weights of the soft variants; :func:`variant_penalty` if omitted.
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
    """One closed loop of a controller in a variant, on a plant with friction ``mu`` and C_x, C_y + ``dC``; the
    controller keeps the nominal model (Table 1) and its reference, (36) or (43).

    Parameters
    ----------
    controller, variant : str
        As for :func:`scenario_controller`.
    mu : float, optional
        The plant's mu (-), > 0; Table 1's by default.
    dC : float
        Added to both C_x and C_y of the plant (-), as the paper's Delta C_x = Delta C_y.
    dx0 : 3 floats, optional
        Initial deviation (m/s, rad/s, m/s) in Delta X (17b); the paper's (Section 4.1 or 4.2) by default.
    steps : int
        Steps of T_s = 0.01 s, >= 1.
    disturbance : bool
        Whether to add d(k) of eq. (47).
    penalty : SoftPenalty, optional
        Exact-penalty weights of the soft variants (calibrated if omitted).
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
    """Keyword arguments ``mu``, ``dC``, ``disturbance`` of :func:`run_scenario` for one of :data:`DEPENDABLE_CASES`.

    Parameters
    ----------
    case : str
    """
    if case not in DEPENDABLE_CASES:
        raise ValueError(f"case must be one of {DEPENDABLE_CASES}, got {case!r}")
    if case == "disturbance":
        return {"mu": None, "dC": 0.0, "disturbance": True}
    pert = PAPER_PERTURBATIONS[case]
    mu = None if "d_mu" not in pert else reference_system().model.params.mu + pert["d_mu"]
    return {"mu": mu, "dC": pert.get("d_Cx", 0.0), "disturbance": False}


def dependable_record(scenario: ScenarioRun) -> dict:
    """The record ``dependable.<variant>.<case>.<controller>`` of one run: failures, reference fallbacks, capped,
    slack and clipped steps, input violation (N), settled error, steps; for ``"offset_free"`` also the tracked
    outputs, their settled error and the flagged targets.

    Parameters
    ----------
    scenario : ScenarioRun
    """
    r = scenario.run
    out = {
        "solver_failures": r.solver_failures,
        "reference_fallbacks": r.reference_fallbacks,
        "capped_steps": r.capped_steps,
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


def variant_penalty(controller: str, variant: str) -> SoftPenalty | None:
    """The exact-penalty weights of a soft variant: :func:`drift.scenarios.dependable.nmpc_penalty` at the variant's
    terminal level, or :func:`drift.scenarios.dependable.kmpc_penalty` of the design (with the target margin for
    ``"offset_free"``); None for ``"paper"`` and the LQR.

    Parameters
    ----------
    controller, variant : str
        As for :func:`scenario_controller`.
    """
    system = scenario_system(controller)
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    if variant == "paper" or controller == "lqr":
        return None
    if controller == "nmpc":
        return nmpc_penalty(system, variant_alpha(variant, system))
    return kmpc_penalty(paper_koopman_design(system), target_margin_on=variant == "offset_free")


def _case_run(controller: str, variant: str, case: str, steps: int, penalty: SoftPenalty | None) -> ScenarioRun:
    return run_scenario(controller, variant, steps=steps, penalty=penalty, **case_arguments(case))


def compare_variants(
    variants: Sequence[str] = VARIANTS,
    controllers: Sequence[str] = ("nmpc", "kmpc"),
    cases: Sequence[str] = DEPENDABLE_CASES,
    steps: int | Mapping[str, int] = 500,
    n_jobs: int = 1,
) -> dict[str, dict[str, dict[str, ScenarioRun]]]:
    """Every controller in every variant on every case, as variant -> case -> controller -> ScenarioRun; the
    penalties are calibrated once (:func:`variant_penalty`).

    Parameters
    ----------
    variants, controllers, cases : sequence of str
        Of :data:`drift.scenarios.VARIANTS`, :data:`CONTROLLERS` (the LQR only with ``"paper"``) and
        :data:`DEPENDABLE_CASES`.
    steps : int or mapping controller -> int
        Steps of each run (of each controller's runs), >= 1.
    n_jobs : int
        joblib processes, >= 1; 1 runs here.
    """
    for case in cases:
        case_arguments(case)
    if isinstance(n_jobs, bool) or int(n_jobs) != n_jobs or n_jobs < 1:
        raise ValueError(f"n_jobs must be an integer >= 1, got {n_jobs!r}")
    n = {c: int(steps[c] if isinstance(steps, Mapping) else steps) for c in controllers}
    penalties = {(c, v): variant_penalty(c, v) for v in variants for c in controllers}
    tasks = [(c, v, case) for c in controllers for v in variants for case in cases]  # slowest (NMPC) first
    if n_jobs == 1:
        runs = [_case_run(c, v, case, n[c], penalties[c, v]) for c, v, case in tasks]
    else:
        from joblib import Parallel, delayed

        runs = Parallel(n_jobs=int(n_jobs), backend="loky")(
            delayed(_case_run)(c, v, case, n[c], penalties[c, v]) for c, v, case in tasks
        )
    out: dict[str, dict[str, dict[str, ScenarioRun]]] = {v: {case: {} for case in cases} for v in variants}
    for (c, v, case), run in zip(tasks, runs, strict=True):
        out[v][case][c] = run
    return out


@dataclass(frozen=True)
class ExactnessCheck:
    """The hard against the soft problem on seeded states (:func:`exactness_check`)."""

    n_states: int
    """States solved."""
    n_feasible: int
    """States whose hard problem was solved."""
    max_input_difference: float
    """Largest |du_soft - du_hard| over the feasible states (N); nan if none."""
    soft_slack_where_feasible: int
    """Feasible states where the soft problem used a slack above :data:`~drift.control.base.SLACK_TOL`."""
    n_infeasible: int
    """States whose hard problem failed."""
    soft_solved_where_infeasible: int
    """Of those, the states the soft problem solved."""
    min_slack_where_infeasible: float
    """Smallest total slack of the soft solutions there (-); nan if none."""
    seed: int
    """Seed of the states."""

    def as_dict(self) -> dict:
        """The fields, JSON-ready (nan becomes None)."""
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in self.__dict__.items()}


EXACTNESS_SQP = replace(DEPENDABLE_SQP, max_iter=100, cap_policy="reference")
"""The SQP of :func:`exactness_pair`: run to convergence, since exactness is a statement about solutions."""


def exactness_pair(controller: str, realtime: bool = True) -> tuple[Controller, Controller]:
    """(hard, soft) problems for :func:`exactness_check`: the NMPC's Problem 1 at
    :data:`~drift.scenarios.dependable.PROVED_ALPHA`, hard and with the soft constraints of :func:`variant_penalty`,
    with :data:`EXACTNESS_SQP` (the hard one falling back to IPOPT where its QP is infeasible) or IPOPT; or the
    Koopman-MPC's Problem 3 with DAQP or Clarabel.

    Parameters
    ----------
    controller : {"nmpc", "kmpc"}
    realtime : bool
        The real-time paths (SQP, DAQP) or the reference solvers (IPOPT, Clarabel).
    """
    if controller not in ("nmpc", "kmpc"):
        raise ValueError(f"controller must be 'nmpc' or 'kmpc', got {controller!r}")
    system = scenario_system(controller)
    penalty = variant_penalty(controller, "soft")
    if controller == "nmpc":
        solver = "sqp" if realtime else "ipopt"
        common = dict(alpha=PROVED_ALPHA, solver=solver, ipopt=DEPENDABLE_IPOPT, sqp=EXACTNESS_SQP)
        soft = dependable_nmpc("soft", system, solver=solver, sqp=EXACTNESS_SQP, penalty=penalty)
        return paper_nmpc(system, **common), soft
    design = paper_koopman_design(system)
    solver = "daqp" if realtime else "clarabel"
    return paper_kmpc(design, solver=solver), dependable_kmpc("soft", design, solver=solver, penalty=penalty)


def exactness_states(
    controller: str, n: int = 24, seed: int = 11, scale: tuple[float, float] = (0.0, 1.5)
) -> np.ndarray:
    """n seeded states c * dx0 (n, 3) along the paper's initial deviation, c uniform in ``scale``, each component
    perturbed by up to 5 %; the default scale puts states on both sides of the hard problem's feasible set's border.

    Parameters
    ----------
    controller : {"nmpc", "kmpc"}
        Whose dx0: Delta x_0 (Section 4.1) or Delta x_D(0) (Section 4.2).
    n, seed : int
        Number of states (>= 1) and seed (>= 0).
    scale : (float, float)
        Range of c, low <= high.
    """
    if controller not in ("nmpc", "kmpc"):
        raise ValueError(f"controller must be 'nmpc' or 'kmpc', got {controller!r}")
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    low, high = (float(v) for v in scale)
    if not (np.isfinite(low) and np.isfinite(high) and low <= high):
        raise ValueError(f"scale must be (low, high) with low <= high, got {scale!r}")
    dx0 = np.asarray(KOOPMAN_DX0 if controller == "kmpc" else NMPC_DX0, dtype=float)
    rng = np.random.default_rng(int(seed))
    return dx0 * rng.uniform(low, high, (int(n), 1)) * rng.uniform(0.95, 1.05, (int(n), 3))


def exactness_check(
    hard: Controller, soft: Controller, states: Sequence[Sequence[float]], seed: int = -1
) -> ExactnessCheck:
    """Solve the hard and the soft problem, each cold, at every state, and compare them.

    Parameters
    ----------
    hard, soft : Controller
        The hard problem and its soft version (:func:`exactness_pair`).
    states : array_like (M, 3)
        Finite state deviations (m/s, rad/s, m/s), M >= 1.
    seed : int
        The seed the states were drawn with (recorded; -1 if none).
    """
    states = np.asarray(states, dtype=float)
    if states.ndim != 2 or states.shape[1] != 3 or len(states) == 0 or not np.all(np.isfinite(states)):
        raise ValueError(f"states must be a finite (M, 3) array with M >= 1, got shape {states.shape}")
    diffs, slack_feasible, slacks_infeasible, n_infeasible = [], 0, [], 0
    for dx in states:
        hard.reset()
        soft.reset()
        h, s = hard.solve(dx), soft.solve(dx)
        if h.success:
            diffs.append(float(np.max(np.abs(np.asarray(s.du) - np.asarray(h.du)))))
            slack_feasible += int(s.slack > SLACK_TOL)
        else:
            n_infeasible += 1
            if s.success:
                slacks_infeasible.append(float(s.slack))
    return ExactnessCheck(
        n_states=len(states),
        n_feasible=len(diffs),
        max_input_difference=max(diffs) if diffs else float("nan"),
        soft_slack_where_feasible=slack_feasible,
        n_infeasible=n_infeasible,
        soft_solved_where_infeasible=len(slacks_infeasible),
        min_slack_where_infeasible=min(slacks_infeasible) if slacks_infeasible else float("nan"),
        seed=int(seed),
    )
