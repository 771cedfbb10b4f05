"""Offset-free MPC (Pannocchia & Rawlings 2003; Maeder, Borrelli & Morari 2009): disturbance observer, target, wrapper.

The paper's MPCs settle with a steady offset when the plant's friction or air resistance differ from the
prediction model.  Offset-free MPC augments the model with a constant disturbance d, estimates it, and
recomputes a steady-state target each step so that two tracked outputs reach their reference values.

Modules
-------
:mod:`~drift.control.offset_free.outputs`
    The tracked outputs (:data:`DRIFT_TRACKED` = (beta, gamma)) and their map.
:mod:`~drift.control.offset_free.gain`
    The augmented model, its detectability and the Kalman gain (python-control's ``dlqe``).
:mod:`~drift.control.offset_free.observer`
    :class:`DisturbanceObserver`, the constant-gain filter on the (nonlinear) prediction model.
:mod:`~drift.control.offset_free.target`
    :class:`SteadyStateTarget`, Newton's method on the 5 target equations.
:mod:`~drift.control.offset_free.margin`
    :class:`TargetMargin` and the terminal level for targets inside it (:func:`tightened_alpha`).
:mod:`~drift.control.offset_free.controller`
    :class:`OffsetFreeMPC`, the Controller that ties them together.
"""

from .controller import OffsetFreeHistory, OffsetFreeMPC, TargetController
from .gain import (
    Detectability,
    ObserverGain,
    ObserverTuning,
    augmented_model,
    design_observer_gain,
    detectability,
)
from .margin import TargetMargin, TightenedAlpha, tightened_alpha, tightened_boxes
from .observer import DisturbanceObserver, ObserverEstimate, Prediction
from .outputs import DRIFT_TRACKED, TRACKABLE_OUTPUTS, require_tracked, tracked_outputs
from .target import TARGET_FLAGS, SteadyStateTarget, TargetSettings, TargetSolution

__all__ = [
    "OffsetFreeHistory",
    "OffsetFreeMPC",
    "TargetController",
    "Detectability",
    "ObserverGain",
    "ObserverTuning",
    "augmented_model",
    "design_observer_gain",
    "detectability",
    "TargetMargin",
    "TightenedAlpha",
    "tightened_alpha",
    "tightened_boxes",
    "DisturbanceObserver",
    "ObserverEstimate",
    "Prediction",
    "DRIFT_TRACKED",
    "TRACKABLE_OUTPUTS",
    "require_tracked",
    "tracked_outputs",
    "TARGET_FLAGS",
    "SteadyStateTarget",
    "TargetSettings",
    "TargetSolution",
]
