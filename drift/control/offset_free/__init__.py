"""Offset-free MPC (Pannocchia & Rawlings 2003; Maeder, Borrelli & Morari 2009): disturbance observer, target, wrapper.

The model is augmented with a constant disturbance d that an observer estimates; each step a steady-state target
holds two tracked outputs at their reference values, inside a margin.
"""

from .controller import OffsetFreeMPC
from .gain import ObserverTuning
from .margin import TargetMargin, tightened_alpha
from .outputs import DRIFT_TRACKED
from .target import TargetSettings

__all__ = ["OffsetFreeMPC", "ObserverTuning", "TargetMargin", "TargetSettings", "DRIFT_TRACKED", "tightened_alpha"]
