"""The families of readings the paper leaves open, the rules that fix their defaults, and the scores' settings.

Each rule is read from the paper's text and stated before, and independent of, any score
(``docs/readings.md``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from ...scenarios.paper import DMDC_RANK_PAPER
from ...vehicle.model import VehicleModel
from ...vehicle.transformed import TransformedSystem

__all__ = [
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
]


REAR_LIMIT_RULE = (
    '"clip": the paper says that (4c) "is used to calculate the maximum lateral force of the rear tire" '
    "(Section 4.1); the circle gives a maximum, sqrt((mu F_zr)^2 - F_xr^2), that bounds the force of the "
    'Magic Formula (2b). "clip" saturates (2b) at that maximum and leaves it unchanged below; "none" does '
    'not use (4c), and "scale" replaces the peak factor D_sr of (2b) that Table 1 prints.'
)
"""The rule that fixes the default reading of (4c)."""

DISCRETIZATION_RULE = (
    '"rk4": the paper says that the controlled system (11) is obtained from (6) "using the Runge-Kutta '
    'method with the sampling time T_s = 0.01 s" and that the transformed system (15) is obtained "by '
    'discretizing (14) with T_s"; (14) is (6) in the shifted coordinates (13), so the same method is read for '
    "(15), in its classical fourth-order form (the paper names no other), and (22) is the Jacobian of that map."
)
"""The rule that fixes the default discretization of (15) and (22)."""

DMDC_RULE = (
    '"input_space": the paper says that "the truncation value of SVD is defined as p~ = 3, U~ in R^((3+2)x3), '
    'and Sigma~ in R^(3x3)" for the SVD (29) of Psi_D = [X_D; U_D]: the shapes of a rank-3 truncation of the '
    "5-row Psi_D, and (30)-(32) use X'_D without an output basis. Only the input-space reading makes that "
    "sentence consistent; the output-space reading (p = 5, r = 3) would make U~ 5 x 5 and Sigma~ 5 x 5."
)
"""The rule that fixes the default reading of "p~ = 3"."""

DMDC_TRUNCATIONS: dict[str, tuple[int | None, int | None]] = {
    "input_space": (DMDC_RANK_PAPER, None),
    "output_space": (None, DMDC_RANK_PAPER),
}
"""(rank p, output_rank r) of :func:`drift.koopman.dmdc.fit_dmdc` of each DMDc reading; None: no truncation."""

FIG2_STEERING_DEG: tuple[float, ...] = tuple(float(d) for d in range(-8, 9))
"""Steering angles of Fig. 2's count claim (deg), as in notebook 02."""

_ALPHA = "terminal.alpha_certified"


@dataclass(frozen=True)
class Reading:
    """One reading of a detail the paper leaves open."""

    family: str
    """Name of its :class:`ReadingFamily`."""
    name: str
    """Short name, the key of its record (e.g. ``"rk4"``)."""
    description: str
    """What the reading is, in words."""
    affects: tuple[tuple[str, str], ...]
    """The printed numbers it affects: (number, result key of its claim in ``paper/claims.json``)."""


@dataclass(frozen=True)
class ReadingFamily:
    """The readings of one open detail, its default and the rule that fixes it (both among the readings)."""

    name: str
    """``"rear_limit"``, ``"discretization"`` or ``"dmdc"``."""
    question: str
    """The detail the paper leaves open."""
    readings: tuple[Reading, ...]
    """The readings scored."""
    default: str
    """The reading the rule picks."""
    rule: str
    """The rule, from the paper's text; no score enters it."""
    library: str
    """The reading the library's settings implement (may differ from ``default``)."""

    def __post_init__(self) -> None:
        names = [r.name for r in self.readings]
        for which, value in (("default", self.default), ("library", self.library)):
            if value not in names:
                raise ValueError(f"{which} reading {value!r} of family {self.name!r} is not one of {names}")

    @property
    def names(self) -> tuple[str, ...]:
        """The names of the readings, in order."""
        return tuple(r.name for r in self.readings)

    def reading(self, name: str) -> Reading:
        """The reading called ``name``.

        Parameters
        ----------
        name : str
            One of :attr:`names` (else ValueError).
        """
        for r in self.readings:
            if r.name == name:
                return r
        raise ValueError(f"reading must be one of {self.names} for family {self.name!r}, got {name!r}")


def _family(
    name: str, question: str, readings: Mapping[str, str], affects: tuple, default: str, rule: str, library: str
):
    rs = tuple(Reading(name, r, text, affects) for r, text in readings.items())
    return ReadingFamily(name, question, rs, default, rule, library)


_EQUILIBRIUM_NUMBERS = tuple(
    (f"{key}.{part}", f"equilibrium.{key}.{part}") for key in ("vx20", "vx30") for part in ("x_ref", "u_ref")
) + (("count_claim_holds", "equilibria.count_claim_holds"),)

REAR_LIMIT_FAMILY = _family(
    "rear_limit",
    "how the rear friction circle (4c) limits the rear lateral force",
    {
        "none": "(4c) not applied: the Magic Formula (2b) as it is",
        "scale": "peak factor of (2b) replaced by -sqrt((mu F_zr)^2 - F_xr^2) (friction-circle derating)",
        "clip": "(2b) saturated at +-sqrt((mu F_zr)^2 - F_xr^2)",
    },
    _EQUILIBRIUM_NUMBERS,
    "clip",
    REAR_LIMIT_RULE,
    VehicleModel().rear_limit,
)
"""The readings of (4c) (:mod:`drift.vehicle.tire`), scored against (36), (43) and Fig. 2's count."""

DISCRETIZATION_FAMILY = _family(
    "discretization",
    "how (14) is discretized into (15) and (22) linearized",
    {
        "rk4": "one classical RK4 step of length T_s; (22) its Jacobian",
        "euler": "explicit Euler dx + T_s F~(dx, du); (22) = (I + T_s A_c, T_s B_c)",
        "zoh": "exact flow of (14) over T_s with the input held; (22) = (expm(A_c T_s), int_0^T_s expm(A_c s) ds B_c)",
    },
    (
        ("K", "terminal.K"),
        ("P", "terminal.P"),
        ("alpha_state_set", _ALPHA),
        ("alpha_input_set", _ALPHA),
        ("alpha_decrease", _ALPHA),
        ("alpha", _ALPHA),
        ("K_D", "kmpc.K_D"),
        ("P_bar", "kmpc.P_bar"),
        ("rmse_percent", "dmdc.rmse_percent"),
        ("rmse_percent_rk4", "dmdc.rmse_percent"),
    ),
    "rk4",
    DISCRETIZATION_RULE,
    TransformedSystem.__dataclass_fields__["discretization"].default,
)
"""The discretizations of (15), scored against (40), (41), the level alpha of Section 4.1, (45), (46) and (42)."""

DMDC_FAMILY = _family(
    "dmdc",
    'what the DMDc truncation "p~ = 3" truncates',
    {
        "input_space": f"input space p~ = {DMDC_RANK_PAPER}: SVD of Psi_D truncated to p = {DMDC_RANK_PAPER}, r = 3",
        "output_space": f"output space p~ = {DMDC_RANK_PAPER}: p = 5 (no truncation of Psi_D), X'_D truncated to r = "
        f"{DMDC_RANK_PAPER}",
    },
    (("rmse_percent", "dmdc.rmse_percent"), ("K_D", "kmpc.K_D"), ("P_bar", "kmpc.P_bar")),
    "input_space",
    DMDC_RULE,
    "output_space",
)
"""The readings of "p~ = 3", scored against (42), (45) and (46); the library's design fits without truncation, the
output-space reading."""

FAMILIES: dict[str, ReadingFamily] = {f.name: f for f in (REAR_LIMIT_FAMILY, DISCRETIZATION_FAMILY, DMDC_FAMILY)}
"""Every family of readings, by name."""


@dataclass(frozen=True)
class ReadingSettings:
    """Effort and seeds of the scores; ValueError for a field out of range."""

    data_seed: int = 0
    """Seed of the DMDc data (:func:`drift.scenarios.paper_koopman_data`); 0 as in notebooks 06-07."""
    alpha_seed: int = 0
    """Seed of the samples of the decrease level (:func:`drift.proof.sampled.estimate_alpha`)."""
    n_samples: int = 200
    """Samples per level of the decrease check, >= 1."""
    alpha_rtol: float = 0.05
    """Relative width at which the bisection on the sampled decrease level stops, in (0, 1): ``alpha_decrease`` is the
    lower end of a bracket this wide (coarser than notebook 04's sampled and proved levels)."""
    decrease: bool = True
    """Compute the decrease level (the slow part); False records None for it and for alpha."""
    deltas_deg: tuple[float, ...] = FIG2_STEERING_DEG
    """Steering angles of Fig. 2's count claim (deg)."""
    vx_count: float = 20.0
    """Longitudinal velocity of the count claim (m/s), > 0."""

    def __post_init__(self) -> None:
        if not int(self.n_samples) >= 1:
            raise ValueError(f"n_samples must be >= 1, got {self.n_samples!r}")
        if not 0.0 < self.alpha_rtol < 1.0:
            raise ValueError(f"alpha_rtol must lie in (0, 1), got {self.alpha_rtol!r}")
        if not self.vx_count > 0:
            raise ValueError(f"vx_count must be > 0, got {self.vx_count!r}")
