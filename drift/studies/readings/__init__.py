"""Readings of the details the paper leaves open, scored against every printed number they affect.

Three details of the paper can be read in more than one way; each is a
*family* of readings (:class:`ReadingFamily`, one :class:`Reading` each):

``rear_limit``: the rear friction circle (4c)
    The paper says that (4c) "is used to calculate the maximum lateral force
    of the rear tire" without saying how (readings ``"none"``, ``"scale"``,
    ``"clip"`` of :mod:`drift.vehicle.tire`).  Scored against the references
    (36) and (43) and Fig. 2's count of equilibria, "three for delta_f in
    [-3, 3] deg, otherwise only one" (v_x = 20 m/s).
``discretization``: how (14) becomes (15) and how (22) is computed
    ``"rk4"``, ``"euler"``, ``"zoh"`` of :mod:`drift.vehicle.transformed`.
    Scored against K (40), P (41), the terminal level alpha of Section 4.1
    (each of the three levels of :mod:`drift.control.terminal_region` and
    their minimum against the one printed alpha), K_D (45), P-bar (46) and
    the RMSE (42) of Fig. 11 (the DMDc data drawn from that reading's map;
    validated against that map and against the RK4 map).
``dmdc``: what "p~ = 3" truncates
    DMDc truncates the input space Psi_D (rank p) and the output space X'_D
    (rank r) separately (:mod:`drift.koopman.dmdc`).  ``"input_space"``:
    p = p~, r = n = 3; ``"output_space"``: p = n + m = 5, r = p~ (with three
    states no truncation at all).  Scored against the RMSE (42), K_D (45) and
    P-bar (46).

Each family is scored with the other details at the library's settings
(``rear_limit="clip"``, ``discretization="rk4"``, DMDc without truncation as in
:func:`drift.scenarios.paper_koopman_design`, data seed 0 as in notebooks 06-07).

The default of each family is fixed by a rule read from the paper's text,
stated here before any score (:data:`REAR_LIMIT_RULE`, :data:`DISCRETIZATION_RULE`,
:data:`DMDC_RULE`); the scores are recorded beside the rule and never pick
the default.

* rear_limit -> ``"clip"``: (4c) gives a *maximum* lateral force,
  sqrt((mu F_zr)^2 - F_xr^2), which bounds the force (2b); clipping (2b) at it
  is the reading that uses (4c) as a maximum and keeps (2b) with Table 1's
  D_sr below it.
* discretization -> ``"rk4"``: (11) is discretized "using the Runge-Kutta
  method" and (15) is "(14) discretized with T_s", (14) being (6) shifted, so
  the same method is read for (15), and (22) is the Jacobian of that map.
* dmdc -> ``"input_space"``: the paper's sentence "the truncation value of SVD
  is defined as p~ = 3, U~ in R^((3+2)x3), Sigma~ in R^(3x3)" gives the shapes
  of a rank-3 truncation of the SVD (29) of the 5-row Psi_D, and (30)-(32)
  have no output basis; the output-space reading would make U~ 5 x 5.

:func:`readings_record` returns everything as one JSON-ready dict, the
printed numbers read from ``paper/claims.json`` (passed in as loaded by
:func:`drift.report.load_claims`), so that they are typed in one place only.
"""

from .families import (
    DISCRETIZATION_FAMILY,
    DISCRETIZATION_RULE,
    DMDC_FAMILY,
    DMDC_RULE,
    DMDC_TRUNCATIONS,
    FAMILIES,
    FIG2_STEERING_DEG,
    REAR_LIMIT_FAMILY,
    REAR_LIMIT_RULE,
    Reading,
    ReadingFamily,
    ReadingSettings,
)
from .numbers import (
    discretization_numbers,
    dmdc_numbers,
    readings_record,
    score_discretizations,
    score_dmdc,
    score_families,
    score_rear_limits,
)
from .rear_limit import (
    REFERENCE_STEERING,
    ReadingScore,
    Target,
    best_reading,
    count_claim_holds,
    equilibrium_counts,
    paper_references,
    reference_record,
    relative_errors,
    score_reading,
)
from .scoring import (
    FamilyScore,
    NumberScore,
    printed_value,
    relative_error,
    score_family,
)

__all__ = [
    "REFERENCE_STEERING",
    "Target",
    "paper_references",
    "reference_record",
    "equilibrium_counts",
    "count_claim_holds",
    "relative_errors",
    "ReadingScore",
    "score_reading",
    "best_reading",
    "REAR_LIMIT_RULE",
    "DISCRETIZATION_RULE",
    "DMDC_RULE",
    "DMDC_TRUNCATIONS",
    "FIG2_STEERING_DEG",
    "Reading",
    "ReadingFamily",
    "REAR_LIMIT_FAMILY",
    "DISCRETIZATION_FAMILY",
    "DMDC_FAMILY",
    "FAMILIES",
    "ReadingSettings",
    "printed_value",
    "relative_error",
    "NumberScore",
    "FamilyScore",
    "score_family",
    "discretization_numbers",
    "dmdc_numbers",
    "score_rear_limits",
    "score_discretizations",
    "score_dmdc",
    "score_families",
    "readings_record",
]
