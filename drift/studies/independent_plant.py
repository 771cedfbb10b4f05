"""Beyond the paper: the controllers of the fitted car on CommonRoad's STD plant (notebook 10), from the STD drift
moved by :data:`~drift.scenarios.fitted.INDEPENDENT_DX0`; baselines on their own 3-DOF model (:func:`run_on_model`)
and with the STD's effects off one at a time (:func:`effect_cases`). A run has *held* the drift if it is complete, no
solve failed, and over the last :data:`HOLD_WINDOW` samples |beta| > :data:`HOLD_BETA` and the tracked outputs stay
within :data:`HOLD_TOLERANCE` of the drift's; steps answered by a capped solver's best iterate are solved steps,
counted beside the verdict. The window judges the end of a run: a complete run is judged only if a start-up at least
as long as the window precedes it.

Common parameters: ``name`` one of :data:`~drift.scenarios.fitted.INDEPENDENT_CONTROLLERS` (else ValueError), ``setup``
an :class:`~drift.scenarios.fitted.IndependentSetup` (default :func:`~drift.scenarios.independent_setup`), ``steps``
(>= 2), ``penalty`` (:func:`~drift.scenarios.fitted.independent_nmpc_penalty`), ``drive``
(:mod:`drift.plants.actuator`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from ..control.offset_free import DRIFT_TRACKED, OffsetFreeMPC
from ..control.offset_free.controller import OffsetFreeHistory
from ..control.offset_free.outputs import tracked_outputs
from ..plants import EFFECTS, Drive, STDPlant, STDTrace
from ..plants.fit import STDDrift
from ..scenarios import independent_controller, independent_setup
from ..scenarios.fitted import (
    INDEPENDENT_DX0,
    INDEPENDENT_REFERENCE,
    INDEPENDENT_VEHICLE,
    IndependentSetup,
    PenaltyRule,
    independent_initial_state,
)
from ..simulation import ClosedLoopResult, simulate

__all__ = [
    "INDEPENDENT_STEPS",
    "INDEPENDENT_DRIVE",
    "INDEPENDENT_JOBS",
    "HOLD_WINDOW",
    "HOLD_BETA",
    "HOLD_TOLERANCE",
    "PlantCase",
    "HoldVerdict",
    "hold_verdict",
    "IndependentRun",
    "run_controller",
    "run_on_model",
    "run_cases",
    "independent_record",
    "reference_comparison",
    "rear_force_error",
    "effect_cases",
    "effect_summary",
]

INDEPENDENT_STEPS = 500
"""Closed-loop steps of T_s = 10 ms (5 s; the last 2 s are judged)."""

INDEPENDENT_DRIVE: Drive = "traction"
"""Drive rule of the actuator layer: the drive controller realizes F_xr from the measured wheel speed."""

INDEPENDENT_JOBS = 2
"""Processes of :func:`run_cases` (joblib)."""

HOLD_WINDOW = 200
"""Samples of the hold criterion (the last 2 s)."""

HOLD_BETA = float(np.deg2rad(10.0))
"""Smallest |sideslip| of a held drift (rad): 10 deg."""

HOLD_TOLERANCE = 0.05
"""Largest relative deviation of the tracked outputs from the drift's in a held drift (-)."""


@dataclass(frozen=True)
class PlantCase:
    """One closed loop of :func:`run_cases` on the STD plant."""

    name: str
    """The controller."""
    effects_off: tuple[str, ...] = ()
    """Effects of :data:`drift.plants.EFFECTS` switched off."""
    drive: Drive = INDEPENDENT_DRIVE
    """Drive rule of the actuator layer."""
    steps: int = INDEPENDENT_STEPS
    """Closed-loop steps, >= 2 (a verdict needs a start-up before its window)."""
    penalty: PenaltyRule = "terminal_alpha"
    """Penalty rule of the soft NMPCs; ignored by the others."""


@dataclass(frozen=True)
class HoldVerdict:
    """Whether a run held the drift (:func:`hold_verdict`)."""

    held: bool
    """Held, as the module docstring defines it."""
    held_for: float
    """Time until |beta| first fell to :data:`HOLD_BETA`, or the run's length (s)."""
    settled_error_tracked: float
    """Largest |y - y_drift| / |y_drift| of the tracked outputs over the window (-); inf if short."""
    beta_last: np.ndarray
    """Sideslip over the window (rad)."""
    solver_failures: int
    """Steps whose solve failed."""
    reason: str
    """Why not held (``""`` if held)."""
    failures_last_window: int = 0
    """Of ``solver_failures``, those in the window (the rest are start-up failures)."""
    capped_steps: int = 0
    """Steps a solver's best iterate answered after a work cap (solved steps)."""
    capped_last_window: int = 0
    """Of ``capped_steps``, those in the window."""
    window: int = HOLD_WINDOW
    """Samples judged."""

    def __repr__(self) -> str:
        return (
            f"HoldVerdict(held={self.held}, window={self.window}, settled_error_tracked="
            f"{self.settled_error_tracked:.4g}, held_for={self.held_for:.4g}, solver_failures={self.solver_failures}, "
            f"failures_last_window={self.failures_last_window}, capped_steps={self.capped_steps}, "
            f"capped_last_window={self.capped_last_window}, reason={self.reason!r})"
        )


def hold_verdict(run: ClosedLoopResult, drift: STDDrift | np.ndarray, window: int = HOLD_WINDOW) -> HoldVerdict:
    """The verdict *held* of a run on the STD plant (beta: :attr:`drift.plants.STDTrace.beta`) or on a 3-DOF model
    (beta = arctan(v_y / v_x)).

    Parameters
    ----------
    run : ClosedLoopResult
    drift : STDDrift or ndarray (3,)
        The drift compared with: the STD drift, or a state [v_y, gamma, v_x].
    window : int
        Samples judged, >= 1. Default: :data:`HOLD_WINDOW`.

    Raises
    ------
    ValueError
        For ``window`` < 1, or a complete run of fewer than 2 ``window`` steps, whose window would judge the start-up
        from dx(0) (a run that stopped early is judged: not held).
    """
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window!r}")
    steps = len(run.du)
    if not run.terminated and steps < 2 * window:
        raise ValueError(
            f"the run has {steps} steps ({steps * run.Ts:g} s), too few for a window of {window} samples "
            f"({window * run.Ts:g} s): the window would judge the start-up from dx(0); run at least {2 * window} steps "
            f"(the window after as long a start-up) or give a window of at most {steps // 2} samples"
        )
    x = np.asarray(run.x, dtype=float)
    beta = run.trace.beta if isinstance(run.trace, STDTrace) else np.arctan2(x[:, 0], x[:, 2])
    t = run.Ts * np.arange(len(beta))
    below = np.flatnonzero(np.abs(beta) <= HOLD_BETA)
    held_for = float(t[below[0]] if len(below) else t[-1])
    failures = run.solver_failures
    late = int(np.sum(~np.asarray(run.step_success, dtype=bool)[-window:]))
    capped = (run.capped_steps, int(np.sum(run.capped[-window:])))
    if run.terminated:
        why = run.terminated
        return HoldVerdict(False, held_for, float("inf"), beta[-window:], failures, why, late, *capped, window)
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
    return HoldVerdict(not reasons, held_for, err, beta[-window:], failures, "; ".join(reasons), late, *capped, window)


@dataclass(frozen=True)
class IndependentRun:
    """One controller of the fitted car in closed loop, and its verdict."""

    name: str
    """The controller."""
    run: ClosedLoopResult
    """On the STD plant (``trace`` an :class:`~drift.plants.STDTrace`) or on the fitted model (``trace`` None)."""
    verdict: HoldVerdict
    """Against the STD drift on the STD plant, against the model's reference on the model."""
    offset_free: OffsetFreeHistory | None = None
    """The offset-free variants' observer and target record (None for the others)."""

    def __repr__(self) -> str:
        r, v = self.run, self.verdict
        plant = r.trace.plant if isinstance(r.trace, STDTrace) else None
        off = "" if plant is None else ", ".join(plant.effects_off) or "-"
        on = "fitted 3-dof model" if plant is None else f"std, {plant.drive}, off: {off}"
        return (
            f"IndependentRun(name={self.name!r}, plant={on!r}, steps={len(r.du)}, held={v.held}, window={v.window}, "
            f"solver_failures={v.solver_failures}, reference_fallbacks={r.reference_fallbacks}, "
            f"capped_steps={v.capped_steps}, reason={v.reason!r})"
        )


def _judged_window(steps: int) -> int:
    """The window of a run of the study: :data:`HOLD_WINDOW`, or the second half of a shorter run."""
    return max(1, min(HOLD_WINDOW, int(steps) // 2))


def run_controller(
    name: str,
    setup: IndependentSetup | None = None,
    plant: STDPlant | None = None,
    steps: int = INDEPENDENT_STEPS,
    dx0: Sequence[float] = INDEPENDENT_DX0,
    penalty: PenaltyRule = "terminal_alpha",
) -> IndependentRun:
    """One controller in closed loop on the STD plant, and its verdict against the STD drift over the last
    :data:`HOLD_WINDOW` samples, or the second half of a run of fewer than 2 :data:`HOLD_WINDOW` steps
    (``verdict.window``).

    Parameters
    ----------
    name, setup, steps, penalty
        As in the module docstring.
    plant : STDPlant, optional
        Default: ``STDPlant(INDEPENDENT_VEHICLE, drive=INDEPENDENT_DRIVE)``.
    dx0 : 3 floats
        Initial offset from the STD drift (m/s, rad/s, m/s).
    """
    setup = independent_setup() if setup is None else setup
    plant = STDPlant(INDEPENDENT_VEHICLE, drive=INDEPENDENT_DRIVE) if plant is None else plant
    ctrl = independent_controller(name, setup, penalty)
    run = simulate(setup.system, ctrl, independent_initial_state(setup, dx0), steps, plant=plant)
    history = ctrl.history if isinstance(ctrl, OffsetFreeMPC) else None
    return IndependentRun(name, run, hold_verdict(run, setup.drift, _judged_window(steps)), history)


def run_on_model(
    name: str,
    setup: IndependentSetup | None = None,
    steps: int = INDEPENDENT_STEPS,
    dx0: Sequence[float] = INDEPENDENT_DX0,
    penalty: PenaltyRule = "terminal_alpha",
) -> IndependentRun:
    """One controller on the fitted 3-DOF model it was designed on (no mismatch), from the measured state of
    :func:`run_controller`, judged as there against the model's reference.

    Parameters
    ----------
    name, setup, steps, penalty
        As in the module docstring.
    dx0 : 3 floats
        Offset from the STD drift (m/s, rad/s, m/s).
    """
    setup = independent_setup() if setup is None else setup
    ctrl = independent_controller(name, setup, penalty)
    start = setup.drift.state3 + np.asarray(dx0, dtype=float).reshape(3) - setup.system.x_ref
    run = simulate(setup.system, ctrl, start, steps)
    history = ctrl.history if isinstance(ctrl, OffsetFreeMPC) else None
    return IndependentRun(name, run, hold_verdict(run, setup.system.x_ref, _judged_window(steps)), history)


def _run_case(case: PlantCase, setup: IndependentSetup) -> IndependentRun:
    plant = STDPlant(INDEPENDENT_VEHICLE, case.effects_off, drive=case.drive)
    return run_controller(case.name, setup, plant, case.steps, penalty=case.penalty)


def _cost(case: PlantCase) -> float:
    """Rough cost of a case (s), to run the costliest first."""
    per_step = {"nmpc_paper": 0.013, "nmpc_soft": 0.008, "nmpc_offset_free": 0.004, "kmpc_offset_free": 0.002}
    plant = 0.006 if "wheel_spin" in case.effects_off else 0.001
    return case.steps * (per_step.get(case.name, 0.0005) + plant)


def run_cases(
    cases: Sequence[PlantCase],
    setup: IndependentSetup | None = None,
    n_jobs: int = INDEPENDENT_JOBS,
    progress: bool | None = None,
) -> list[IndependentRun]:
    """Closed loops on the STD plant in ``n_jobs`` processes, in the order of ``cases``; each run is deterministic, so
    the results do not depend on ``n_jobs``. A run takes seconds.

    Parameters
    ----------
    cases : sequence of PlantCase
    setup : IndependentSetup, optional
        Sent to the workers, which do not recompute it.
    n_jobs : int
        Processes, >= 1 (1: in this process).
    progress : bool, optional
        A tqdm bar on stderr of the runs done. Default: on when stderr is a terminal.
    """
    setup = independent_setup(progress) if setup is None else setup
    order = list(range(len(cases)))
    if n_jobs == 1 or len(cases) < 2:
        runs = (_run_case(c, setup) for c in cases)
    else:
        from joblib import Parallel, delayed

        order.sort(key=lambda i: -_cost(cases[i]))
        jobs = (delayed(_run_case)(cases[i], setup) for i in order)
        runs = Parallel(n_jobs=int(n_jobs), batch_size=1, return_as="generator")(jobs)
    out = {}
    disable = None if progress is None else not progress
    with tqdm(total=len(cases), desc="STD runs", unit=" runs", leave=False, disable=disable) as bar:
        for i, run in zip(order, runs):
            out[i] = run
            bar.update()
    return [out[i] for i in range(len(cases))]


def independent_record(result: IndependentRun) -> dict:
    """The record ``independent_plant.<controller>`` of a run of :func:`run_controller`: plant, verdict, failures,
    reference fallbacks, capped and limited steps, ``rear_force_rms_error`` (N) and ``trajectory`` (STD states and
    inputs, the last 2 s of beta).

    Parameters
    ----------
    result : IndependentRun
    """
    r, v = result.run, result.verdict
    trace, plant = r.trace, r.trace.plant
    return {
        "plant": "commonroad std",
        "vehicle": plant.vehicle,
        "integrator": "rk4",
        "drive": plant.drive,
        "effects_off": list(plant.effects_off),
        "held": v.held,
        "held_for": v.held_for,
        "settled_error_tracked": v.settled_error_tracked if np.isfinite(v.settled_error_tracked) else None,
        "solver_failures": v.solver_failures,
        "failures_last_2s": v.failures_last_window,
        "reference_fallbacks": r.reference_fallbacks,
        "capped_steps": v.capped_steps,
        "capped_last_2s": v.capped_last_window,
        "rate_limited_steps": int(np.sum(trace.rate_limited)),
        "acceleration_limited_steps": int(np.sum(trace.acceleration_limited)),
        "drive_limited_steps": int(np.sum(trace.drive_limited)),
        "reason": v.reason,
        "rear_force_rms_error": rear_force_error(r),
        "trajectory": {
            "dt": plant.Ts,
            "n_sub": int(plant.n_sub),
            "x0": trace.x_std[0],
            "u": trace.u_std,
            "x_final": trace.x_std[-1],
            "beta_last_2s": v.beta_last,
        },
    }


def reference_comparison(setup: IndependentSetup) -> dict:
    """The fitted model's drift reference (``fitted``) beside the matching STD drift (``std``), and ``difference``
    STD minus fitted of ``delta``, ``speed``, ``drive_force`` and ``vx``.

    Parameters
    ----------
    setup : IndependentSetup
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


def rear_force_error(run: ClosedLoopResult, window: int = HOLD_WINDOW) -> float:
    """RMS of the commanded minus the STD's rear longitudinal force over the last ``window`` steps (N).

    Parameters
    ----------
    run : ClosedLoopResult
        A closed loop on the STD plant (else ValueError).
    window : int
        Steps, >= 1; the whole run if it is shorter.
    """
    if not isinstance(run.trace, STDTrace):
        raise ValueError("rear_force_error needs a closed loop on the STD plant")
    gap = (run.u[:, 1] - run.trace.rear_force)[-int(window) :]
    return float(np.sqrt(np.mean(gap**2))) if len(gap) else float("nan")


def effect_cases(
    name: str,
    effects: Sequence[str] = EFFECTS,
    drive: Drive = INDEPENDENT_DRIVE,
    steps: int = INDEPENDENT_STEPS,
    penalty: PenaltyRule = "terminal_alpha",
) -> list[PlantCase]:
    """The cases of one controller with every effect on, then with each of ``effects`` off in turn (all judged against
    the full model's STD drift).

    Parameters
    ----------
    name, drive, steps, penalty
        As in the module docstring.
    effects : sequence of str
        Effects of :data:`drift.plants.EFFECTS`.
    """
    return [PlantCase(name, effects_off, drive, steps, penalty) for effects_off in [(), *((e,) for e in effects)]]


def effect_summary(result: IndependentRun) -> dict:
    """One row of the effect table: the effects off, the drive, the verdict, the failures, reference fallbacks and
    capped steps, and the rear-force error.

    Parameters
    ----------
    result : IndependentRun
        A run of :func:`effect_cases`.
    """
    v, plant = result.verdict, result.run.trace.plant
    return {
        "effects_off": list(plant.effects_off),
        "drive": plant.drive,
        "held": v.held,
        "held_for": v.held_for,
        "solver_failures": v.solver_failures,
        "failures_last_2s": v.failures_last_window,
        "reference_fallbacks": result.run.reference_fallbacks,
        "capped_steps": v.capped_steps,
        "capped_last_2s": v.capped_last_window,
        "settled_error_tracked": v.settled_error_tracked if np.isfinite(v.settled_error_tracked) else None,
        "rear_force_rms_error": rear_force_error(result.run),
        "reason": v.reason,
    }
