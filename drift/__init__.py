"""drift: a runnable reproduction of *Nonlinear model predictive control for autonomous vehicle drifting*.

The package is laid out by role; imports run one way, from the top of this
list down (SI units and radians throughout):

:mod:`drift.plots`
    Every figure (the only part that imports matplotlib).
:mod:`drift.studies`, :mod:`drift.bench`, :mod:`drift.report`
    The studies of the paper's claims (verdicts, feasibility, readings,
    robustness sweeps), the solve-time benchmark against peers, the
    reproduction report.
:mod:`drift.scenarios`
    The paper's settings (Section 4) and the controllers built from them.
:mod:`drift.simulation`, :mod:`drift.koopman`
    Closed loops on the plant (11), (47); the Koopman path of Section 3.2:
    DMDc (26)-(32), terminal set (C3)-(C5), Problems 2 and 3 (33)-(35) and the
    real-time DAQP path.
:mod:`drift.control`
    Section 3.1: the controller interface, terminal ingredients (21)-(24),
    the NMPC of Problem 1 (18)-(20) with IPOPT and its real-time SQP path.
:mod:`drift.vehicle`
    Section 2: Table 1, the tire (2)-(5), the model (1), (6), (11),
    constraints (12), equilibria (7)-(9), the transformed system (13)-(17),
    the phase plane (Fig. 3).
:mod:`drift.errors`, :mod:`drift.results`
    Exceptions; the results file ``figures/results.json``.

``python -m drift report`` writes ``paper/REPRODUCTION.md``; ``python -m drift
bench`` runs the benchmark.  The names below are the entry points most users
start from.
"""

from .control.base import ControlResult
from .errors import DomainError
from .simulation import ClosedLoopResult, simulate
from .vehicle.equilibria import Equilibrium, find_equilibria, find_equilibrium
from .vehicle.model import VehicleModel
from .vehicle.params import PAPER_PARAMS, VehicleParams
from .vehicle.transformed import TransformedSystem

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
