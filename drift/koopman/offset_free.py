"""Offset-free Koopman-MPC: the observer and target of :mod:`drift.control.offset_free` on the DMDc model (26).

It predicts with A_D dx + B_D du + d and regulates to the steady state of that model whose tracked outputs equal
those of the reference (43), within the MPC's boxes Delta X_D (44b) and Delta U_D (44a).
"""

from __future__ import annotations

from collections.abc import Sequence

from ..control.offset_free import DRIFT_TRACKED, ObserverTuning, OffsetFreeMPC, TargetSettings
from ..control.offset_free.controller import TargetController
from .design import KoopmanDesign

__all__ = ["koopman_offset_free"]


def koopman_offset_free(
    design: KoopmanDesign,
    inner: TargetController | None = None,
    tracked: Sequence[str] = DRIFT_TRACKED,
    tuning: ObserverTuning | None = None,
    settings: TargetSettings | None = None,
) -> OffsetFreeMPC:
    """The offset-free Koopman-MPC of ``design``; ValueError from the observer or target (bad outputs, singular target).

    Parameters
    ----------
    design : KoopmanDesign
    inner : TargetController, optional
        The MPC to wrap.  Default: ``design.controller()``.
    tracked : sequence of 2 str
        Outputs held without offset.  Default: :data:`~drift.control.offset_free.outputs.DRIFT_TRACKED`.
    tuning, settings : ObserverTuning, TargetSettings, optional
        Observer noise levels and target settings (a ``margin`` should match that of X_f); None: their defaults.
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
