"""Controllers by name for the sweeps: a :class:`ControllerSpec` names a factory ``f(system, **options) -> Controller``
that builds the controller for the nominal system (15) in a worker process, on its real-time path by default.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..control.base import Controller, LinearFeedback, SoftPenalty
from ..control.terminal import lqr_terminal
from ..koopman.mpc import KoopmanSolver
from ..realtime.problem1 import Problem1Solver
from ..realtime.sqp import SQPSettings
from ..vehicle.transformed import TransformedSystem
from .dependable import Variant, dependable_kmpc, dependable_nmpc
from .paper import (
    KOOPMAN_REFERENCE,
    NMPC_REFERENCE,
    PAPER_HORIZON,
    PAPER_KAPPA,
    PAPER_Q,
    PAPER_R,
    paper_kmpc,
    paper_koopman_design,
    paper_nmpc,
)

__all__ = [
    "ControllerSpec",
    "lqr_gain",
    "lqr_controller",
    "nmpc_controller",
    "kmpc_controller",
    "NMPC_SPEC",
    "KMPC_SPEC",
    "LQR_SPEC",
]


@dataclass(frozen=True)
class ControllerSpec:
    """Picklable name of a controller and its reference, built in the worker; ValueError for a bad field."""

    name: str
    """Label in the results (e.g. ``"nmpc"``)."""
    factory: str
    """Dotted path ``"module:function"`` of the factory, e.g. ``"drift.scenarios.specs:nmpc_controller"``."""
    reference: tuple[float, float] = NMPC_REFERENCE
    """(delta_f^ref (rad), v_x^ref (m/s)), e.g. (36) or (43)."""
    rear_limit: str = "clip"
    """Reading of the friction circle (4c) of the nominal model and of the plant."""
    options: tuple[tuple[str, Any], ...] = ()
    """Keywords of the factory (they enter the cache key): numbers, strings, tuples or frozen dataclasses."""

    def __post_init__(self) -> None:
        if ":" not in self.factory:
            raise ValueError(f"factory must be 'module:function', got {self.factory!r}")
        ref = tuple(float(v) for v in self.reference)
        if len(ref) != 2 or not all(np.isfinite(ref)):
            raise ValueError(f"reference must be (delta_f (rad), v_x (m/s)), got {self.reference!r}")
        object.__setattr__(self, "reference", ref)
        object.__setattr__(self, "options", tuple(sorted((str(k), v) for k, v in dict(self.options).items())))

    def with_options(self, **options: Any) -> ControllerSpec:
        """Copy with ``options`` merged over the current ones.

        Parameters
        ----------
        **options
        """
        return replace(self, options=tuple({**dict(self.options), **options}.items()))


def _diag(name: str, values: Sequence[float] | None, default: np.ndarray) -> np.ndarray:
    if values is None:
        return default
    d = np.asarray(values, dtype=float)
    if d.shape != (default.shape[0],):
        raise ValueError(f"{name} must hold {default.shape[0]} diagonal entries, got {values!r}")
    return np.diag(d)


def lqr_gain(
    system: TransformedSystem, q_diag: Sequence[float] | None = None, r_diag: Sequence[float] | None = None
) -> np.ndarray:
    """Discrete LQR gain K (2, 3) of (22), du = K dx (the sign of (40)); ValueError for diagonals of the wrong length.

    Parameters
    ----------
    system : TransformedSystem
    q_diag, r_diag : sequence of float, optional
        Diagonals (3), (2) of Q and R. Default: the paper's (39).
    """
    Q, R = _diag("q_diag", q_diag, PAPER_Q), _diag("r_diag", r_diag, PAPER_R)
    return lqr_terminal(*system.linearize(), Q, R).K


def lqr_controller(
    system: TransformedSystem, q_diag: Sequence[float] | None = None, r_diag: Sequence[float] | None = None
) -> LinearFeedback:
    """Factory of the unconstrained LQR du = K dx (:func:`lqr_gain`).

    Parameters
    ----------
    system, q_diag, r_diag
        As for :func:`lqr_gain`.
    """
    return LinearFeedback(lqr_gain(system, q_diag, r_diag))


def nmpc_controller(
    system: TransformedSystem,
    horizon: int = PAPER_HORIZON,
    kappa: float = PAPER_KAPPA,
    alpha: float | None = None,
    terminal: bool = True,
    solver: Problem1Solver = "sqp",
    sqp: SQPSettings = SQPSettings(),
    variant: Variant = "paper",
    penalty: SoftPenalty | None = None,
) -> Controller:
    """Factory of the NMPC of Problem 1: :func:`~drift.scenarios.paper.paper_nmpc`, or a variant of
    :func:`~drift.scenarios.dependable.dependable_nmpc`, which fixes the other settings (ValueError if they are given).

    Parameters
    ----------
    system, horizon, kappa, alpha, terminal, solver, sqp
        As for :func:`~drift.scenarios.paper.paper_nmpc`.
    variant : {"paper", "soft", "offset_free"}
    penalty : SoftPenalty, optional
        Default: calibrated in the worker.
    """
    if variant != "paper":
        defaults = (PAPER_HORIZON, PAPER_KAPPA, None, True, SQPSettings())
        if (horizon, kappa, alpha, bool(terminal), sqp) != defaults:
            raise ValueError(f"variant {variant!r} fixes its own horizon, kappa, alpha, terminal set and SQP settings")
        return dependable_nmpc(variant, system, solver=solver, penalty=penalty)
    return paper_nmpc(
        system,
        terminal=bool(terminal),
        alpha=None if alpha is None else float(alpha),
        horizon=int(horizon),
        kappa=float(kappa),
        solver=solver,
        sqp=sqp,
    )


def kmpc_controller(
    system: TransformedSystem,
    seed: int = 0,
    terminal: bool = True,
    solver: KoopmanSolver = "daqp",
    variant: Variant = "paper",
    penalty: SoftPenalty | None = None,
) -> Controller:
    """Factory of the Koopman-MPC of :func:`~drift.scenarios.paper.paper_koopman_design`, or a variant of
    :func:`~drift.scenarios.dependable.dependable_kmpc` (ValueError for one without terminal ingredients).

    Parameters
    ----------
    system : TransformedSystem
    seed : int
        Seed of the DMDc data.
    terminal, solver
        As for :func:`~drift.scenarios.paper.paper_kmpc`.
    variant : {"paper", "soft", "offset_free"}
    penalty : SoftPenalty, optional
        Default: calibrated in the worker.
    """
    design = paper_koopman_design(system, seed=int(seed))
    if variant != "paper":
        if not terminal:
            raise ValueError(f"variant {variant!r} keeps the terminal ingredients (terminal=True)")
        return dependable_kmpc(variant, design, solver=solver, penalty=penalty)
    return paper_kmpc(design, terminal=bool(terminal), solver=solver)


NMPC_SPEC = ControllerSpec("nmpc", "drift.scenarios.specs:nmpc_controller", reference=NMPC_REFERENCE)
"""The NMPC of Section 4.1 at the v_x = 20 m/s reference (36)."""
KMPC_SPEC = ControllerSpec("kmpc", "drift.scenarios.specs:kmpc_controller", reference=KOOPMAN_REFERENCE)
"""The Koopman-MPC of Section 4.2 at the v_x = 30 m/s reference (43)."""
LQR_SPEC = ControllerSpec("lqr", "drift.scenarios.specs:lqr_controller", reference=NMPC_REFERENCE)
"""The unconstrained LQR (40) at the v_x = 20 m/s reference."""
