"""drift: a runnable reproduction of *Nonlinear model predictive control for autonomous vehicle drifting*.

Subpackages by role, imports running one way from the first down (SI units and radians throughout): :mod:`drift.plots`
(the only one that imports matplotlib); :mod:`drift.studies`, :mod:`drift.bench`, :mod:`drift.report`;
:mod:`drift.scenarios` (Section 4's settings and controllers); :mod:`drift.plants` (CommonRoad's STD);
:mod:`drift.simulation`, :mod:`drift.koopman` (Section 3.2); :mod:`drift.realtime`, :mod:`drift.proof` (beyond the
paper); :mod:`drift.control` (Section 3.1); :mod:`drift.vehicle` (Section 2); :mod:`drift.errors`, :mod:`drift.results`.
The names below are the entry points; ``python -m drift`` lists the commands.
"""

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .control.base import ControlResult
    from .errors import DomainError
    from .simulation import ClosedLoopResult, simulate
    from .vehicle.equilibria import Equilibrium, find_equilibria, find_equilibrium
    from .vehicle.model import VehicleModel
    from .vehicle.params import PAPER_PARAMS, VehicleParams
    from .vehicle.transformed import TransformedSystem

_ENTRY_POINTS = {
    "ControlResult": ".control.base",
    "DomainError": ".errors",
    "ClosedLoopResult": ".simulation",
    "simulate": ".simulation",
    "Equilibrium": ".vehicle.equilibria",
    "find_equilibria": ".vehicle.equilibria",
    "find_equilibrium": ".vehicle.equilibria",
    "VehicleModel": ".vehicle.model",
    "PAPER_PARAMS": ".vehicle.params",
    "VehicleParams": ".vehicle.params",
    "TransformedSystem": ".vehicle.transformed",
}
"""Entry point -> the module that defines it, imported on first use so that ``import drift`` (and a command line
that refuses its arguments) loads no solver."""


def __getattr__(name: str) -> Any:
    if name in _ENTRY_POINTS:
        value = getattr(import_module(_ENTRY_POINTS[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'drift' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_ENTRY_POINTS))


__version__ = "0.1.0"

__all__ = [
    "VehicleParams",
    "PAPER_PARAMS",
    "VehicleModel",
    "DomainError",
    "Equilibrium",
    "find_equilibria",
    "find_equilibrium",
    "TransformedSystem",
    "ControlResult",
    "ClosedLoopResult",
    "simulate",
    "__version__",
]
