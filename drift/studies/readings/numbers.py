"""The numbers each reading produces, and the score of each family against the printed numbers. ``claims`` are those
of :func:`drift.report.load_claims`, ``settings`` a :class:`~drift.studies.readings.families.ReadingSettings`,
``readings`` a subset of a family's readings (default: all).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ...control.terminal import TerminalIngredients, alpha_input_set, alpha_state_set, lqr_terminal
from ...koopman.dmdc import fit_dmdc, validate
from ...proof.sampled import decrease_margin, estimate_alpha, sample_ellipsoid
from ...scenarios import (
    KOOPMAN_REFERENCE,
    NMPC_REFERENCE,
    PAPER_KAPPA,
    PAPER_Q,
    PAPER_R,
    paper_koopman_data,
    reference_system,
)
from ...scenarios.paper import DMDC_VALIDATION_DX0, DMDC_VALIDATION_STEPS
from ...vehicle.constraints import Box
from ...vehicle.model import VehicleModel
from ...vehicle.transformed import TransformedSystem
from .families import (
    DISCRETIZATION_FAMILY,
    DMDC_FAMILY,
    DMDC_TRUNCATIONS,
    FAMILIES,
    REAR_LIMIT_FAMILY,
    ReadingSettings,
)
from .rear_limit import paper_references, score_reading
from .scoring import FamilyScore, score_family

__all__ = [
    "decrease_level_method",
    "discretization_numbers",
    "dmdc_numbers",
    "score_rear_limits",
    "score_discretizations",
    "score_dmdc",
    "readings_record",
]


def decrease_level_method(settings: ReadingSettings = ReadingSettings()) -> str:
    """How :func:`discretization_numbers` obtains ``alpha_decrease``, with the tolerance and effort of ``settings``.

    Parameters
    ----------
    settings : ReadingSettings
    """
    return (
        f"sampled, not proved: the lower end lo of a bisection [lo, hi], hi / lo - 1 <= {settings.alpha_rtol:g}, of "
        f"the decrease check of drift.proof.sampled.estimate_alpha ({settings.n_samples} seeded samples per level, "
        f'seed {settings.alpha_seed}, and local searches) on the reading\'s map f~ of the "clip" model: the check '
        "held at lo and failed at hi"
    )


def _decrease_level(
    system: TransformedSystem, ti: TerminalIngredients, X: Box, U: Box, settings: ReadingSettings
) -> float:
    """alpha_dec of :func:`estimate_alpha` (sampled), bracketed first by the samples alone (no local search)."""
    unit = sample_ellipsoid(ti.P, 1.0, settings.n_samples, np.random.default_rng(settings.alpha_seed))
    top = 100.0 * max(alpha_state_set(ti.P, X), alpha_input_set(ti.P, ti.K, U))  # estimate_alpha's upper end
    level = top
    while not np.max(decrease_margin(system, ti, np.sqrt(level) * unit)) <= 0.0:
        level /= 2.0
        if level < 1e-9 * top:
            raise RuntimeError(f"decrease condition fails on the samples of every level down to {level:.3g}")
    hi = 2.0 * level
    for _ in range(6):  # estimate_alpha returns its upper end if the check holds there: widen and retry
        cert = estimate_alpha(
            system,
            ti,
            X,
            U,
            seed=settings.alpha_seed,
            n_samples=settings.n_samples,
            rtol=settings.alpha_rtol,
            alpha_max=hi,
        )
        if cert.alpha_decrease < hi:
            break
        hi *= 10.0
    return float(cert.alpha_decrease)


def discretization_numbers(discretization: str, settings: ReadingSettings = ReadingSettings()) -> dict:
    """Every number the discretization of (15) affects: ``K``, ``P`` (40)-(41) at (36); ``alpha_state_set``,
    ``alpha_input_set`` (on the symmetric sets (38)), ``alpha_decrease`` (sampled, :func:`decrease_level_method`,
    recorded as ``alpha_method`` with ``alpha_rtol``) and their minimum ``alpha``; ``K_D``, ``P_bar`` (45)-(46) of the
    DMDc model of data from this map at (43); the RMSE (42) against this map and against RK4 (``rmse_percent``,
    ``rmse_percent_rk4``).

    Parameters
    ----------
    discretization : {"rk4", "euler", "zoh"}
        Else ValueError.
    settings : ReadingSettings
    """
    nmpc = replace(reference_system(NMPC_REFERENCE), discretization=discretization)
    kmpc = replace(reference_system(KOOPMAN_REFERENCE), discretization=discretization)
    ti = lqr_terminal(*nmpc.linearize(), PAPER_Q, PAPER_R, PAPER_KAPPA)
    X, U = nmpc.state_set.symmetric(), nmpc.input_set.symmetric()
    a_x, a_u = alpha_state_set(ti.P, X), alpha_input_set(ti.P, ti.K, U)
    a_d = _decrease_level(nmpc, ti, X, U, settings) if settings.decrease else None
    data = paper_koopman_data(kmpc, seed=settings.data_seed)
    model = fit_dmdc(data.X, data.Xp, data.U)
    tk = lqr_terminal(model.A_D, model.B_D, PAPER_Q, PAPER_R, PAPER_KAPPA)
    val = (DMDC_VALIDATION_DX0, DMDC_VALIDATION_STEPS)
    return {
        "K": ti.K,
        "P": ti.P,
        "alpha_state_set": a_x,
        "alpha_input_set": a_u,
        "alpha_decrease": a_d,
        "alpha": None if a_d is None else min(a_x, a_u, a_d),
        "alpha_method": decrease_level_method(settings) if settings.decrease else None,
        "alpha_rtol": settings.alpha_rtol if settings.decrease else None,
        "K_D": tk.K,
        "P_bar": tk.P,
        "rmse_percent": validate(kmpc, model, *val).rmse_percent,
        "rmse_percent_rk4": validate(reference_system(KOOPMAN_REFERENCE), model, *val).rmse_percent,
    }


# ------------------------------------------------------------------- dmdc
def dmdc_numbers(reading: str, settings: ReadingSettings = ReadingSettings(), data: Any = None) -> dict:
    """RMSE (42) (%), K_D (45), P-bar (46), the ranks ``p``, ``r`` and ``controllable`` under one reading of "p~ = 3"
    (:data:`DMDC_TRUNCATIONS`); K_D and P_bar None, the reason in ``lqr_error``, if the LQR fails.

    Parameters
    ----------
    reading : {"input_space", "output_space"}
        Else ValueError.
    settings : ReadingSettings
    data : SnapshotData, optional
        The data (27). Default: :func:`drift.scenarios.paper_koopman_data` at (43) with ``settings.data_seed``.
    """
    if reading not in DMDC_TRUNCATIONS:
        raise ValueError(f"reading must be one of {tuple(DMDC_TRUNCATIONS)}, got {reading!r}")
    system = reference_system(KOOPMAN_REFERENCE)
    data = paper_koopman_data(system, seed=settings.data_seed) if data is None else data
    rank, output_rank = DMDC_TRUNCATIONS[reading]
    model = fit_dmdc(data.X, data.Xp, data.U, rank=rank, output_rank=output_rank)
    out: dict[str, Any] = {
        "p": model.rank,
        "r": data.X.shape[0] if model.output_rank is None else model.output_rank,
        "rmse_percent": validate(system, model, DMDC_VALIDATION_DX0, DMDC_VALIDATION_STEPS).rmse_percent,
        "controllable": model.controllability_rank() == data.X.shape[0],
        "K_D": None,
        "P_bar": None,
    }
    try:
        tk = lqr_terminal(model.A_D, model.B_D, PAPER_Q, PAPER_R, PAPER_KAPPA)
        out.update(K_D=tk.K, P_bar=tk.P)
    except ValueError as exc:
        out["lqr_error"] = str(exc)
    return out


# ---------------------------------------------------------------- families
def score_rear_limits(
    claims: Sequence, settings: ReadingSettings = ReadingSettings(), readings: Sequence[str] | None = None
) -> FamilyScore:
    """Score the readings of (4c) (:data:`REAR_LIMIT_FAMILY`) with :func:`score_reading`.

    Parameters
    ----------
    claims, settings, readings
        As in the module docstring; ``deltas_deg`` and ``vx_count`` of the settings are used.
    """
    targets = paper_references(claims)
    compute = lambda r: score_reading(  # noqa: E731
        VehicleModel(rear_limit=r), targets, settings.deltas_deg, settings.vx_count
    ).as_dict()
    return score_family(REAR_LIMIT_FAMILY, compute, claims, readings)


def score_discretizations(
    claims: Sequence, settings: ReadingSettings = ReadingSettings(), readings: Sequence[str] | None = None
) -> FamilyScore:
    """Score the discretizations of (15) (:data:`DISCRETIZATION_FAMILY`) with :func:`discretization_numbers`.

    Parameters
    ----------
    claims, settings, readings
        As in the module docstring.
    """
    return score_family(DISCRETIZATION_FAMILY, lambda r: discretization_numbers(r, settings), claims, readings)


def score_dmdc(
    claims: Sequence, settings: ReadingSettings = ReadingSettings(), readings: Sequence[str] | None = None
) -> FamilyScore:
    """Score the readings of "p~ = 3" (:data:`DMDC_FAMILY`) with :func:`dmdc_numbers`, on one data set.

    Parameters
    ----------
    claims, settings, readings
        As in the module docstring; ``data_seed`` of the settings is used.
    """
    data: list = []

    def compute(r: str) -> dict:
        if not data:
            data.append(paper_koopman_data(reference_system(KOOPMAN_REFERENCE), seed=settings.data_seed))
        return dmdc_numbers(r, settings, data[0])

    return score_family(DMDC_FAMILY, compute, claims, readings)


_SCORERS = {"rear_limit": score_rear_limits, "discretization": score_discretizations, "dmdc": score_dmdc}


def readings_record(
    claims: Sequence, settings: ReadingSettings = ReadingSettings(), families: Sequence[str] | None = None
) -> dict:
    """The JSON-ready record ``readings.<family>`` (:meth:`FamilyScore.record`) of every family.

    Parameters
    ----------
    claims, settings
        As in the module docstring.
    families : sequence of str, optional
        Names of :data:`FAMILIES` (else ValueError). Default: all.
    """
    names = tuple(FAMILIES) if families is None else tuple(families)
    for name in names:
        if name not in FAMILIES:
            raise ValueError(f"family must be one of {tuple(FAMILIES)}, got {name!r}")
    scores = {name: _SCORERS[name](claims, settings) for name in names}
    return {name: score.record() for name, score in scores.items()}
