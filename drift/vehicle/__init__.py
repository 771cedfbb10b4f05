"""The vehicle, Section 2: Table 1, the tire (2)-(5), the model (1), (6), (11), its equilibria and phase plane.

Modules
-------
:mod:`~drift.vehicle.params`
    Table 1 as a frozen, validated dataclass.
:mod:`~drift.vehicle.tire`
    Magic Formula (2), slip angles (3), friction limits (4), inverse front tire (5).
:mod:`~drift.vehicle.model`
    The 3-DOF model (1), the controlled system (6) and its RK4 discretization (11).
:mod:`~drift.vehicle.constraints`
    The boxes U and X of (12) and their shifted forms (17), (38).
:mod:`~drift.vehicle.equilibria`
    Equilibria (7), their Jacobians (8)-(9) and kinds (Fig. 2).
:mod:`~drift.vehicle.transformed`
    The transformed system (13)-(17) and its linearization (22).
:mod:`~drift.vehicle.phase_plane`
    Phase portraits and stability regions with the steering angle held (Fig. 3).
:mod:`~drift.vehicle.pose`
    Position and heading from the velocity states (Fig. 8).
"""

from .constraints import Box, input_box, state_box
from .equilibria import (
    EQUILIBRIUM_INPUTS,
    EQUILIBRIUM_KINDS,
    FRONT_BRANCHES,
    Equilibrium,
    EquilibriumKind,
    classify,
    equilibrium_sweep,
    find_equilibria,
    find_equilibrium,
    jacobians,
)
from .model import SAMPLE_TIME, VehicleModel, rk4_step
from .params import PAPER_PARAMS, VehicleParams
from .phase_plane import (
    DEFAULT_WINDOW,
    Longitudinal,
    PhaseTrajectories,
    StabilityRegion,
    frozen_fixed_point,
    phase_trajectories,
    plane_eigenvalues,
    plane_equilibria,
    stability_region,
)
from .pose import CAR_LENGTH, CAR_WIDTH, Pose, car_outline, integrate_pose
from .tire import (
    REAR_LIMITS,
    SMOOTH_CLIP_WIDTH,
    RearLimit,
    front_lateral_force,
    front_slip_from_force,
    magic_formula,
    peak_slip_angle,
    rear_lateral_force,
    rear_lateral_force_limit,
    slip_angles,
    steering_from_front_force,
)
from .transformed import DISCRETIZATIONS, ZOH_SUBSTEPS, Discretization, TransformedSystem

__all__ = [
    "Box",
    "input_box",
    "state_box",
    "EQUILIBRIUM_INPUTS",
    "EQUILIBRIUM_KINDS",
    "FRONT_BRANCHES",
    "Equilibrium",
    "EquilibriumKind",
    "classify",
    "equilibrium_sweep",
    "find_equilibria",
    "find_equilibrium",
    "jacobians",
    "SAMPLE_TIME",
    "VehicleModel",
    "rk4_step",
    "PAPER_PARAMS",
    "VehicleParams",
    "DEFAULT_WINDOW",
    "Longitudinal",
    "PhaseTrajectories",
    "StabilityRegion",
    "frozen_fixed_point",
    "phase_trajectories",
    "plane_eigenvalues",
    "plane_equilibria",
    "stability_region",
    "CAR_LENGTH",
    "CAR_WIDTH",
    "Pose",
    "car_outline",
    "integrate_pose",
    "REAR_LIMITS",
    "SMOOTH_CLIP_WIDTH",
    "RearLimit",
    "front_lateral_force",
    "front_slip_from_force",
    "magic_formula",
    "peak_slip_angle",
    "rear_lateral_force",
    "rear_lateral_force_limit",
    "slip_angles",
    "steering_from_front_force",
    "DISCRETIZATIONS",
    "ZOH_SUBSTEPS",
    "Discretization",
    "TransformedSystem",
]
