"""Plants that nobody here wrote: CommonRoad's single-track drift model (STD) behind an actuator layer
(:class:`STDPlant`), its effects switched off one at a time, and the 3-DOF model (1) fitted to it.
"""

from .actuator import Drive, TractionSettings
from .effects import EFFECTS
from .fit import fit_vehicle, std_steady_drift
from .plant import STDPlant, STDTrace
from .std import measured_state, std_parameters, std_replay, std_state

__all__ = [
    "STDPlant",
    "STDTrace",
    "Drive",
    "TractionSettings",
    "EFFECTS",
    "std_parameters",
    "std_state",
    "measured_state",
    "std_replay",
    "fit_vehicle",
    "std_steady_drift",
]
