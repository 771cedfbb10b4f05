"""The numbers each reading produces, and the scores of every family (``readings_record``)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ...control.terminal import TerminalIngredients, alpha_input_set, alpha_state_set, lqr_terminal
from ...control.terminal_region import decrease_margin, estimate_alpha, sample_ellipsoid
from ...koopman.dmdc import fit_dmdc, validate
from ...scenarios import (
    DMDC_VALIDATION_DX0,
    DMDC_VALIDATION_STEPS,
    KOOPMAN_REFERENCE,
    NMPC_REFERENCE,
    PAPER_KAPPA,
    PAPER_Q,
    PAPER_R,
    paper_koopman_data,
    reference_system,
)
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

# --------------------------------------------------------- discretization
__all__ = [
    "discretization_numbers",
    "dmdc_numbers",
    "score_rear_limits",
    "score_discretizations",
    "score_dmdc",
    "score_families",
    "readings_record",
]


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
    """Every number the discretization of (15) affects, under one reading.

    Parameters
    ----------
    discretization : {"rk4", "euler", "zoh"}
        The reading (:class:`drift.vehicle.transformed.TransformedSystem`).
    settings : ReadingSettings
        Seeds and effort.

    Returns
    -------
    dict
        ``"K"`` (2x3, N s/m, N s/rad) and ``"P"`` (3x3) of (40)-(41) at (36); ``"alpha_state_set"``,
        ``"alpha_input_set"`` (closed forms on the symmetric sets (38)), ``"alpha_decrease"`` (sampled,
        :func:`drift.control.terminal_region.estimate_alpha`) and ``"alpha"``, their minimum; ``"K_D"``,
        ``"P_bar"`` of (45)-(46) from the DMDc model fitted to data drawn from this reading's map at (43);
        ``"rmse_percent"`` (42) against this map and ``"rmse_percent_rk4"`` against the RK4 map.

    Raises
    ------
    ValueError
        ``discretization`` is not one of :data:`drift.vehicle.transformed.DISCRETIZATIONS`.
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
        "K_D": tk.K,
        "P_bar": tk.P,
        "rmse_percent": validate(kmpc, model, *val).rmse_percent,
        "rmse_percent_rk4": validate(reference_system(KOOPMAN_REFERENCE), model, *val).rmse_percent,
    }


# ------------------------------------------------------------------- dmdc
def dmdc_numbers(reading: str, settings: ReadingSettings = ReadingSettings(), data: Any = None) -> dict:
    """RMSE (42), K_D (45) and P-bar (46) under one reading of "p~ = 3" (:data:`DMDC_TRUNCATIONS`).

    Parameters
    ----------
    reading : {"input_space", "output_space"}
        The reading.
    settings : ReadingSettings
        ``data_seed`` is used.
    data : SnapshotData, optional
        The data (27); by default :func:`drift.scenarios.paper_koopman_data` at (43) with ``data_seed``.

    Returns
    -------
    dict
        ``"p"``, ``"r"`` (the ranks used), ``"rmse_percent"`` (%), ``"K_D"`` (2x3), ``"P_bar"`` (3x3) and
        ``"controllable"``; K_D and P_bar are None, with the reason in ``"lqr_error"``, if LQR fails.

    Raises
    ------
    ValueError
        ``reading`` is not one of :data:`DMDC_TRUNCATIONS`.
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
    claims : sequence of :class:`drift.report.Claim`
        As loaded by :func:`drift.report.load_claims`.
    settings : ReadingSettings
        ``deltas_deg`` and ``vx_count`` of the count claim.
    readings : sequence of str, optional
        A subset of the family's readings.

    Returns
    -------
    FamilyScore
        Values per reading as :meth:`ReadingScore.as_dict`.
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
    claims : sequence of :class:`drift.report.Claim`
        As loaded by :func:`drift.report.load_claims`.
    settings : ReadingSettings
        Seeds and effort.
    readings : sequence of str, optional
        A subset of the family's readings.

    Returns
    -------
    FamilyScore
    """
    return score_family(DISCRETIZATION_FAMILY, lambda r: discretization_numbers(r, settings), claims, readings)


def score_dmdc(
    claims: Sequence, settings: ReadingSettings = ReadingSettings(), readings: Sequence[str] | None = None
) -> FamilyScore:
    """Score the readings of "p~ = 3" (:data:`DMDC_FAMILY`) with :func:`dmdc_numbers`, on one data set.

    Parameters
    ----------
    claims : sequence of :class:`drift.report.Claim`
        As loaded by :func:`drift.report.load_claims`.
    settings : ReadingSettings
        ``data_seed`` is used.
    readings : sequence of str, optional
        A subset of the family's readings.

    Returns
    -------
    FamilyScore
        The time to draw the data is in the first reading's ``seconds``.
    """
    data: list = []

    def compute(r: str) -> dict:
        if not data:
            data.append(paper_koopman_data(reference_system(KOOPMAN_REFERENCE), seed=settings.data_seed))
        return dmdc_numbers(r, settings, data[0])

    return score_family(DMDC_FAMILY, compute, claims, readings)


_SCORERS = {"rear_limit": score_rear_limits, "discretization": score_discretizations, "dmdc": score_dmdc}


def score_families(
    claims: Sequence, settings: ReadingSettings = ReadingSettings(), families: Sequence[str] | None = None
) -> dict[str, FamilyScore]:
    """:class:`FamilyScore` of each family in ``families`` (all of :data:`FAMILIES` by default).

    Parameters
    ----------
    claims : sequence of :class:`drift.report.Claim`
        As loaded by :func:`drift.report.load_claims`.
    settings : ReadingSettings
        Seeds and effort.
    families : sequence of str, optional
        Names of families of :data:`FAMILIES`.

    Returns
    -------
    dict str -> FamilyScore

    Raises
    ------
    ValueError
        An unknown family.
    """
    names = tuple(FAMILIES) if families is None else tuple(families)
    for name in names:
        if name not in FAMILIES:
            raise ValueError(f"family must be one of {tuple(FAMILIES)}, got {name!r}")
    return {name: _SCORERS[name](claims, settings) for name in names}


def readings_record(
    claims: Sequence, settings: ReadingSettings = ReadingSettings(), families: Sequence[str] | None = None
) -> dict:
    """The JSON-ready record ``readings.<family>.<reading>`` of every family, with its default and rule.

    ``readings.discretization.<rk4|euler|zoh>`` = {"K", "P", "alpha_state_set", "alpha_input_set",
    "alpha_decrease", "alpha", "K_D", "P_bar", "rmse_percent", "rmse_percent_rk4", "relative_error"};
    ``readings.dmdc.<input_space|output_space>`` = {"p", "r", "rmse_percent", "K_D", "P_bar", "controllable",
    "relative_error"}; ``readings.rear_limit.<none|scale|clip>`` = {"vx20", "vx30", "count_claim_holds",
    "mean_rel_error", "relative_error"}; each family also has "default", "rule", "library" and "paper"
    (:meth:`FamilyScore.record`).  Every reading also has "relative_error_norm".

    Runtime on the 2-core development machine, from a fresh process: about 18 s with the default
    settings (rear_limit 3 s, dmdc 0.2-2 s, discretization 15 s, of which the three decrease levels
    take about 12 s), about 6 s with ``ReadingSettings(decrease=False)``.

    Parameters
    ----------
    claims : sequence of :class:`drift.report.Claim`
        As loaded by :func:`drift.report.load_claims`.
    settings : ReadingSettings
        Seeds and effort.
    families : sequence of str, optional
        Names of families of :data:`FAMILIES`; all by default.

    Returns
    -------
    dict
        ``{family: FamilyScore.record()}``.

    Raises
    ------
    ValueError
        An unknown family.
    """
    return {name: score.record() for name, score in score_families(claims, settings, families).items()}
