"""Offset-free Koopman-MPC: the observer and the target of :mod:`drift.control.offset_free` on the DMDc model (26).

The Koopman-MPC predicts with the linear DMDc model dx+ = A_D dx + B_D du; offset-free, it predicts with
A_D dx + B_D du + d and regulates to the steady state of that model whose tracked outputs equal those of the
reference (43).  The observer's gain and prediction, and the target equations, use (A_D, B_D); the target
boxes are the MPC's Delta X_D (44b), Delta U_D (44a).
"""

from __future__ import annotations

from collections.abc import Sequence

from ..control.offset_free import (
    DRIFT_TRACKED,
    ObserverTuning,
    OffsetFreeMPC,
    TargetController,
    TargetSettings,
)
from .design import KoopmanDesign

__all__ = ["koopman_offset_free"]


def koopman_offset_free(
    design: KoopmanDesign,
    inner: TargetController | None = None,
    tracked: Sequence[str] = DRIFT_TRACKED,
    tuning: ObserverTuning | None = None,
    settings: TargetSettings | None = None,
) -> OffsetFreeMPC:
    """The offset-free Koopman-MPC of ``design``: observer and target on (A_D, B_D), sets (44).

    Parameters
    ----------
    design : KoopmanDesign
        The Koopman-MPC design (DMDc model, sets, reference system (43)).
    inner : TargetController, optional
        The MPC to wrap; ``design.controller()`` (Problem 2 with X_f and P_bar) by default.  It must accept
        ``solve(dx, target)``.
    tracked : sequence of 2 str
        Outputs held without offset; :data:`~drift.control.offset_free.outputs.DRIFT_TRACKED` by default.
    tuning : ObserverTuning, optional
        Noise levels of the observer gain; ``ObserverTuning()`` by default.
    settings : TargetSettings, optional
        Target solver settings; a ``margin`` should match the one the terminal set X_f was built for.

    Returns
    -------
    OffsetFreeMPC

    Raises
    ------
    ValueError
        From the observer or the target solver (bad tracked outputs, a singular target problem).
    """
    return OffsetFreeMPC.from_linear(
        design.dmdc.A_D,
        design.dmdc.B_D,
        design.system.x_ref,
        design.state_set,
        design.input_set,
        design.controller() if inner is None else inner,
        tracked,
        tuning,
        settings,
    )
