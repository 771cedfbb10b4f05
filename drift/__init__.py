"""drift: a runnable reproduction of *Nonlinear model predictive control for autonomous vehicle drifting*.

Modules, in the paper's order (SI units and radians throughout):

Section 2 -- the vehicle and its equilibria
    :mod:`drift.params` (Table 1), :mod:`drift.tire` (2)-(5), :mod:`drift.model` (1), (6), (11),
    :mod:`drift.constraints` (12), :mod:`drift.equilibria` (7)-(9), :mod:`drift.reading_comparison`,
    :mod:`drift.phase_plane` (Fig. 3).
Section 3.1 -- NMPC with guaranteed stability
    :mod:`drift.transformed` (13)-(17), (21)-(22), :mod:`drift.terminal` (23)-(24), :mod:`drift.nmpc` (18)-(20),
    and its real-time path :mod:`drift.nmpc_sqp` (with :mod:`drift.nmpc_sqp_functions`, :mod:`drift.codegen`).
Section 3.2 -- Koopman-based MPC
    :mod:`drift.dmdc` (26)-(32), :mod:`drift.terminal_set` (C3)-(C5), :mod:`drift.kmpc` (33)-(35),
    and its real-time path :mod:`drift.kmpc_daqp`.
Section 4 -- simulations
    :mod:`drift.scenarios` (the paper's settings), :mod:`drift.simulation` (closed loop, (47)),
    :mod:`drift.vehicle_motion` (Fig. 8), :mod:`drift.sweep` and :mod:`drift.robustness` (Figs. 9, 10, 16, 17
    and beyond), :mod:`drift.bench` (computation time against peers, :mod:`drift.peers`).
Record and figures
    :mod:`drift.results`, :mod:`drift.report`, :mod:`drift.plotting`, :mod:`drift.closed_loop_plots`,
    :mod:`drift.section2_plots`.

The names below are the entry points most users start from.
"""

from .equilibria import Equilibrium, find_equilibria, find_equilibrium
from .model import DomainError, VehicleModel
from .params import PAPER_PARAMS, VehicleParams
from .simulation import ClosedLoopResult, ControlResult, simulate
from .transformed import TransformedSystem

__version__ = "0.1.0"

__all__ = [
    "VehicleParams", "PAPER_PARAMS", "VehicleModel", "DomainError", "Equilibrium", "find_equilibria",
    "find_equilibrium", "TransformedSystem", "ControlResult", "ClosedLoopResult", "simulate", "__version__",
]
