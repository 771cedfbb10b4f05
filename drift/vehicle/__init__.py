"""The vehicle of Section 2: Table 1, the tire (2)-(5), the model (1), (6), (11), the constraints (12), the
equilibria (7)-(9), the transformed system (13)-(17) and the phase plane (Fig. 3)."""

from .constraints import Box, input_box, state_box
from .equilibria import Equilibrium, equilibrium_sweep, find_equilibria, find_equilibrium
from .model import SAMPLE_TIME, VehicleModel
from .params import PAPER_PARAMS, VehicleParams
from .phase_plane import phase_trajectories, stability_region
from .transformed import TransformedSystem

__all__ = [
    "VehicleParams",
    "PAPER_PARAMS",
    "VehicleModel",
    "SAMPLE_TIME",
    "Box",
    "state_box",
    "input_box",
    "Equilibrium",
    "find_equilibria",
    "find_equilibrium",
    "equilibrium_sweep",
    "TransformedSystem",
    "phase_trajectories",
    "stability_region",
]
