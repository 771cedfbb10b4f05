"""The Koopman path, Sections 3.2 and 4.2: DMDc model (26)-(32), terminal set (C3)-(C5), Problems 2 and 3 (33)-(35).

From data to controller: :func:`generate_snapshots` (27), :func:`fit_dmdc`, :func:`validate` (42), and
:func:`design_koopman_mpc`, whose :class:`KoopmanDesign` builds a :class:`KoopmanMPC` (Problem 2 in cvxpy or
Problem 3 with Clarabel) or a :class:`DaqpKoopmanMPC` (Problem 3 with DAQP, the real-time path).
"""

from .daqp_mpc import DaqpKoopmanMPC
from .design import KoopmanDesign, design_koopman_mpc
from .dmdc import fit_dmdc, generate_snapshots, validate
from .mpc import KoopmanMPC
from .offset_free import koopman_offset_free
from .terminal_set import Polytope, check_terminal_set, maximal_admissible_set

__all__ = [
    "DaqpKoopmanMPC",
    "KoopmanDesign",
    "design_koopman_mpc",
    "fit_dmdc",
    "generate_snapshots",
    "validate",
    "KoopmanMPC",
    "koopman_offset_free",
    "Polytope",
    "check_terminal_set",
    "maximal_admissible_set",
]
