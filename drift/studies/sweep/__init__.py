"""Closed-loop sweeps over plant uncertainty, initial states and disturbances (Section 4 and beyond).

Modules
-------
:mod:`~drift.studies.sweep.cases`
    The runs: :class:`RunCase`, the paper's cases, grids, region-of-attraction grids.
:mod:`~drift.studies.sweep.sampling`
    Seeded random runs: initial states, Monte-Carlo perturbations and disturbance pulses.
:mod:`~drift.studies.sweep.runs`
    One run: :class:`ControllerSpec`, :class:`SuccessCriterion`, :func:`run_case`, :class:`RunResult`.
:mod:`~drift.studies.sweep.parallel`
    Many runs, in joblib processes or on Dask, cached: :func:`run_sweep`, :class:`SweepResult`.
:mod:`~drift.studies.sweep.factories`
    The paper's controllers as factories and specifications (:data:`NMPC_SPEC`, ...).
:mod:`~drift.studies.sweep.cache`
    The on-disk cache, keyed by the inputs and the code.
"""

from .cache import (
    CACHE_FORMAT,
    NON_NUMERICAL_PREFIXES,
    RunCache,
    canonical,
    code_modules,
    code_version,
    default_cache_dir,
    input_key,
)
from .cases import RunCase, paper_cases, roa_cases, uncertainty_grid
from .factories import (
    KMPC_SPEC,
    LQR_SPEC,
    NMPC_SPEC,
    ZERO_SPEC,
    kmpc_controller,
    lqr_controller,
    lqr_gain,
    nmpc_controller,
    zero_controller,
)
from .parallel import SweepResult, run_sweep
from .runs import ControllerSpec, RunResult, SuccessCriterion, build_controller, evaluate, nominal_system, run_case
from .sampling import monte_carlo_cases, random_cases, random_initial_states

__all__ = [
    "code_modules",
    "CACHE_FORMAT",
    "NON_NUMERICAL_PREFIXES",
    "RunCache",
    "canonical",
    "code_version",
    "default_cache_dir",
    "input_key",
    "RunCase",
    "paper_cases",
    "random_cases",
    "monte_carlo_cases",
    "random_initial_states",
    "roa_cases",
    "uncertainty_grid",
    "KMPC_SPEC",
    "LQR_SPEC",
    "NMPC_SPEC",
    "ZERO_SPEC",
    "kmpc_controller",
    "lqr_controller",
    "lqr_gain",
    "nmpc_controller",
    "zero_controller",
    "SweepResult",
    "run_sweep",
    "ControllerSpec",
    "RunResult",
    "SuccessCriterion",
    "build_controller",
    "evaluate",
    "nominal_system",
    "run_case",
]
