"""Every controller the project runs, composed from the paper's settings (Section 4) so that each default is set once:
the paper's (:mod:`~drift.scenarios.paper`), their dependable variants, the fitted car's and, by name, the sweeps'.
"""

from .dependable import VARIANTS, Variant, dependable_kmpc, dependable_nmpc
from .fitted import independent_controller, independent_setup
from .paper import (
    KOOPMAN_DX0,
    KOOPMAN_REFERENCE,
    NMPC_DX0,
    NMPC_REFERENCE,
    PAPER_ALPHA,
    PAPER_CASE_LABELS,
    PAPER_DISTURBANCE,
    PAPER_HORIZON,
    PAPER_KAPPA,
    PAPER_PERTURBATIONS,
    PAPER_Q,
    PAPER_R,
    paper_kmpc,
    paper_koopman_data,
    paper_koopman_design,
    paper_nmpc,
    problem1_nmpc,
    reference_system,
    same_problem,
)
from .specs import KMPC_SPEC, LQR_SPEC, NMPC_SPEC, ControllerSpec

__all__ = [
    "PAPER_Q",
    "PAPER_R",
    "PAPER_KAPPA",
    "PAPER_HORIZON",
    "PAPER_ALPHA",
    "NMPC_REFERENCE",
    "KOOPMAN_REFERENCE",
    "NMPC_DX0",
    "KOOPMAN_DX0",
    "PAPER_DISTURBANCE",
    "PAPER_CASE_LABELS",
    "PAPER_PERTURBATIONS",
    "reference_system",
    "problem1_nmpc",
    "same_problem",
    "paper_nmpc",
    "paper_koopman_data",
    "paper_koopman_design",
    "paper_kmpc",
    "Variant",
    "VARIANTS",
    "dependable_nmpc",
    "dependable_kmpc",
    "independent_setup",
    "independent_controller",
    "ControllerSpec",
    "NMPC_SPEC",
    "KMPC_SPEC",
    "LQR_SPEC",
]
