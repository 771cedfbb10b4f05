"""Readings of the details the paper leaves open (:data:`FAMILIES`: the rear friction circle (4c), the discretization
of (14) into (15), the DMDc truncation "p~ = 3"), each scored against every printed number it affects. A rule read
from the paper fixes each default; the scores are recorded beside it and never pick it (``docs/readings.md``).
"""

from .families import DISCRETIZATION_RULE, DMDC_RULE, FAMILIES, REAR_LIMIT_RULE, ReadingSettings
from .numbers import readings_record, score_discretizations, score_dmdc, score_rear_limits
from .scoring import FamilyScore

__all__ = [
    "FAMILIES",
    "REAR_LIMIT_RULE",
    "DISCRETIZATION_RULE",
    "DMDC_RULE",
    "ReadingSettings",
    "FamilyScore",
    "score_rear_limits",
    "score_discretizations",
    "score_dmdc",
    "readings_record",
]
