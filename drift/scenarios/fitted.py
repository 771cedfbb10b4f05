"""The fitted car of the independent plant: CommonRoad's BMW 320i with its model (1) fitted to the STD
(:func:`drift.plants.fit.fit_vehicle`), its reference at :data:`INDEPENDENT_REFERENCE`, the STD drift with the same
sideslip and yaw rate, and controllers designed on the fitted model as the paper designs them, the NMPCs at the level
:func:`drift.proof.certificate.certify_alpha` proves for the map they predict with on this car
(:func:`drift.proof.models.prediction_system`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal, get_args

import numpy as np
from tqdm import tqdm

from ..control.base import Controller, SoftPenalty
from ..control.ipopt_settings import IpoptSettings
from ..control.terminal import TerminalIngredients, lqr_terminal
from ..koopman.design import KoopmanDesign
from ..plants import std_parameters, std_state
from ..plants.fit import FittedCar, STDDrift, fit_vehicle, std_steady_drift
from ..proof.certificate import AlphaCertificate, certify_alpha
from ..proof.models import model_name, prediction_system
from ..proof.sampled import AlphaEstimate, estimate_alpha
from ..reprs import short_repr
from ..vehicle.equilibria import Equilibrium, find_equilibrium
from ..vehicle.model import VehicleModel
from ..vehicle.transformed import TransformedSystem
from .dependable import dependable_kmpc, dependable_nmpc, nmpc_penalty
from .paper import PAPER_KAPPA, PAPER_Q, PAPER_R, paper_koopman_design, paper_nmpc

__all__ = [
    "INDEPENDENT_VEHICLE",
    "INDEPENDENT_REFERENCE",
    "INDEPENDENT_DX0",
    "INDEPENDENT_ALPHA_SEED",
    "INDEPENDENT_ALPHA_HEADROOM",
    "INDEPENDENT_FALLBACK_IPOPT",
    "INDEPENDENT_CONTROLLERS",
    "PENALTY_RULES",
    "PenaltyRule",
    "IndependentSetup",
    "independent_setup",
    "independent_initial_state",
    "independent_nmpc_penalty",
    "independent_controller",
]

INDEPENDENT_VEHICLE = "parameters_vehicle2"
"""The CommonRoad car (BMW 320i)."""

INDEPENDENT_REFERENCE = (float(np.deg2rad(-30.0)), 16.0)
"""(delta_f (rad), v_x (m/s)) of the fitted model's drift reference: the smallest |delta_f| in whole degrees whose STD
drift has its front tire on the rising branch, the only one the inverse tire (5) of the actuator layer commands."""

INDEPENDENT_DX0 = (-0.3, 0.03, -0.3)
"""Initial offset from the STD drift in the measured (v_y, gamma, v_x) (m/s, rad/s, m/s); steering and wheel
speeds start at the drift's."""

INDEPENDENT_ALPHA_SEED = 0
"""Seed of the sampled terminal level of the NMPC."""

INDEPENDENT_ALPHA_HEADROOM = 1.2
"""The proof of the terminal level starts at this multiple of the sampled estimate (of the plant's map) and bisects
down."""

PenaltyRule = Literal["terminal_alpha", "exact"]
"""Penalty of the soft NMPCs on the fitted car: ``"terminal_alpha"``, the calibrated state weight and terminal weight
alpha (not an exact penalty), or ``"exact"``, both calibrated (:func:`drift.scenarios.dependable.nmpc_penalty`)."""

PENALTY_RULES: tuple[str, ...] = get_args(PenaltyRule)
"""The values of :data:`PenaltyRule`."""

INDEPENDENT_FALLBACK_IPOPT = IpoptSettings(max_iter=20)
"""IPOPT settings of the paper NMPC's reference on the fitted car."""

INDEPENDENT_CONTROLLERS: tuple[str, ...] = (
    "nmpc_paper",
    "nmpc_soft",
    "nmpc_offset_free",
    "kmpc_paper",
    "kmpc_offset_free",
)
"""The controllers of the fitted car (:func:`independent_controller`)."""


@dataclass(frozen=True)
class IndependentSetup:
    """The fitted car, its reference, the matching STD drift and the designs (:func:`independent_setup`)."""

    __repr__ = short_repr

    car: FittedCar
    """The fitted 3-DOF model and its tire fits."""
    equilibrium: Equilibrium
    """The fitted model's drift reference at :data:`INDEPENDENT_REFERENCE`."""
    system: TransformedSystem
    """The transformed system (15) around it."""
    drift: STDDrift
    """The STD's steady drift with the reference's sideslip and yaw rate."""
    terminal: TerminalIngredients
    """LQR terminal ingredients (21)-(23) with Q, R (39) and kappa."""
    alpha: AlphaEstimate
    """Sampled terminal level of (24) for the plant's map f~ of ``system`` (seed :data:`INDEPENDENT_ALPHA_SEED`):
    evidence, not a proof."""
    certificate: AlphaCertificate
    """The level proved in ball arithmetic for the map the NMPCs predict with (``certificate.model``), from
    :data:`INDEPENDENT_ALPHA_HEADROOM` times the sampled one down."""
    design: KoopmanDesign
    """The Koopman-MPC of Section 4.2 on the fitted model (DMDc data seed 0)."""

    @property
    def level(self) -> float:
        """The NMPCs' terminal level: the proved one, or the sampled estimate if the proof failed."""
        return float(self.certificate.alpha if self.certificate.proved else self.alpha.alpha)

    @property
    def level_method(self) -> str:
        """How :attr:`level` was obtained: ``"proved"`` or ``"sampled estimate"``."""
        return "proved" if self.certificate.proved else "sampled estimate"

    @property
    def level_model(self) -> str:
        """The map :attr:`level` holds for (:func:`drift.proof.models.model_name`)."""
        return self.certificate.model if self.certificate.proved else model_name(self.system)


_SETUP: dict[str, IndependentSetup] = {}  # this process's setup


def independent_setup(progress: bool | None = None) -> IndependentSetup:
    """The setting of the module docstring, computed once per process: seconds (the tire fits, the sampled level, its
    proof and the DMDc design).

    Parameters
    ----------
    progress : bool, optional
        A tqdm bar on stderr of these stages and of the proof. Default: on when stderr is a terminal.
    """
    if "setup" not in _SETUP:
        with tqdm(total=4, desc="fitted car", leave=False, disable=None if progress is None else not progress) as bar:
            _SETUP["setup"] = _setup(bar, progress)
    return _SETUP["setup"]


def _setup(bar: tqdm, progress: bool | None) -> IndependentSetup:
    """:func:`independent_setup`, its stages counted on ``bar``."""
    p = std_parameters(INDEPENDENT_VEHICLE)
    bar.set_postfix_str("tire fits")
    car = fit_vehicle(p)
    bar.update()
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
    bar.set_postfix_str("sampled level")
    alpha = estimate_alpha(system, ti, seed=INDEPENDENT_ALPHA_SEED)
    bar.update()
    bar.set_postfix_str("proof of the level")
    prediction = prediction_system(system)  # the map of every NMPC of independent_controller
    top = INDEPENDENT_ALPHA_HEADROOM * alpha.alpha
    certificate = certify_alpha(prediction, ti, alpha_max=top, progress=progress)
    bar.update()
    bar.set_postfix_str("DMDc design")
    design = paper_koopman_design(system)
    bar.update()
    return IndependentSetup(car, eq, system, drift, ti, alpha, certificate, design)


def independent_initial_state(setup: IndependentSetup, dx0: Sequence[float] = INDEPENDENT_DX0) -> np.ndarray:
    """The STD initial state (9,): the STD drift of ``setup`` with its measured (v_y, gamma, v_x) moved by ``dx0``.

    Parameters
    ----------
    setup : IndependentSetup
    dx0 : 3 floats (m/s, rad/s, m/s)
    """
    d = setup.drift
    return std_state(d.state3 + np.asarray(dx0, dtype=float), d.delta, float(d.x[7]), float(d.x[8]))


def independent_nmpc_penalty(setup: IndependentSetup, rule: PenaltyRule = "terminal_alpha") -> SoftPenalty:
    """Penalty of the soft NMPCs on the fitted car by ``rule`` (:data:`PenaltyRule`); ValueError for an unknown rule.

    Parameters
    ----------
    setup : IndependentSetup
    rule : {"terminal_alpha", "exact"}
    """
    if rule not in PENALTY_RULES:
        raise ValueError(f"penalty rule must be one of {PENALTY_RULES}, got {rule!r}")
    calibrated = nmpc_penalty(setup.system, setup.level)
    return calibrated if rule == "exact" else replace(calibrated, terminal=setup.level)


def independent_controller(name: str, setup: IndependentSetup, penalty: PenaltyRule = "terminal_alpha") -> Controller:
    """A fresh controller ``name`` of :data:`INDEPENDENT_CONTROLLERS` designed on the fitted model, the NMPCs at
    ``setup.level`` on the SQP path, the Koopman-MPCs with DAQP; ValueError for an unknown name.

    Parameters
    ----------
    name : str
    setup : IndependentSetup
    penalty : {"terminal_alpha", "exact"}
    """
    system = setup.system
    if name == "nmpc_paper":
        return paper_nmpc(system, alpha=setup.level, solver="sqp", ipopt=INDEPENDENT_FALLBACK_IPOPT)
    if name in ("nmpc_soft", "nmpc_offset_free"):
        variant = "soft" if name == "nmpc_soft" else "offset_free"
        weights = independent_nmpc_penalty(setup, penalty)
        return dependable_nmpc(variant, system, "sqp", penalty=weights, alpha=setup.level)
    if name == "kmpc_paper":
        return dependable_kmpc("paper", setup.design, "daqp")
    if name == "kmpc_offset_free":
        return dependable_kmpc("offset_free", setup.design, "daqp")
    raise ValueError(f"controller must be one of {INDEPENDENT_CONTROLLERS}, got {name!r}")
