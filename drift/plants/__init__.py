"""Plants that nobody here wrote: CommonRoad's single-track drift model, and the 3-DOF model fitted to it.

:mod:`~drift.plants.std`
    The STD model of ``commonroad-vehicle-models``: its state, fixed-step RK4, replay, its rear tire.
:mod:`~drift.plants.effects`
    Its effects (load transfer, combined slip, wheel spin, steering-rate and acceleration limits) switched
    off one at a time.
:mod:`~drift.plants.actuator`
    The actuator layer from the forces [F_yf, F_xr] to its steering velocity and acceleration: steering
    servo and drive controller (the ``"traction"`` drive realizes F_xr from the measured wheel speed).
:mod:`~drift.plants.closed_loop`
    A ``drift`` controller in closed loop on it (:func:`simulate_std`).
:mod:`~drift.plants.fit`
    The 3-DOF model (1) of a CommonRoad car (Magic Formula (2) fitted to its Pacejka tire) and the steady
    drifts of the STD model.
"""

from .actuator import (
    DRIVES,
    ActuatorCommand,
    ActuatorLayer,
    Drive,
    TractionSettings,
)
from .closed_loop import (
    STDPlant,
    STDRun,
    simulate_std,
)
from .effects import (
    EFFECTS,
    UNLIMITED_ACCELERATION,
    UNLIMITED_RATE,
    WHEEL_INERTIA_FACTOR,
    without_effect,
)
from .fit import (
    FIT_POINTS,
    FIT_SLIP_RANGE,
    FittedCar,
    STDDrift,
    TireFit,
    fit_lateral_tire,
    fit_vehicle,
    std_steady_drift,
)
from .std import (
    GRAVITY,
    STD_INPUTS,
    STD_STATES,
    STD_SUBSTEPS,
    VEHICLES,
    RearTire,
    longitudinal_forces,
    measured_state,
    rear_longitudinal_force,
    std_parameters,
    std_rates,
    std_rear_tire,
    std_replay,
    std_state,
    std_step,
)

__all__ = [
    "Drive",
    "DRIVES",
    "TractionSettings",
    "ActuatorCommand",
    "ActuatorLayer",
    "STDPlant",
    "STDRun",
    "simulate_std",
    "EFFECTS",
    "WHEEL_INERTIA_FACTOR",
    "UNLIMITED_RATE",
    "UNLIMITED_ACCELERATION",
    "without_effect",
    "FIT_SLIP_RANGE",
    "FIT_POINTS",
    "TireFit",
    "FittedCar",
    "fit_lateral_tire",
    "fit_vehicle",
    "STDDrift",
    "std_steady_drift",
    "STD_STATES",
    "STD_INPUTS",
    "STD_SUBSTEPS",
    "GRAVITY",
    "VEHICLES",
    "std_parameters",
    "std_rates",
    "std_step",
    "std_replay",
    "measured_state",
    "std_state",
    "RearTire",
    "std_rear_tire",
    "rear_longitudinal_force",
    "longitudinal_forces",
]
