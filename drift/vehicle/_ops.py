"""Array back-ends on which every equation of the vehicle is written once: NumPy, CasADi and Python floats."""

from __future__ import annotations

import math
from types import SimpleNamespace

import casadi as ca
import numpy as np

__all__ = ["NUMPY", "CASADI", "MATH", "ops_for"]

NUMPY = SimpleNamespace(
    name="numpy",
    sin=np.sin,
    cos=np.cos,
    tan=np.tan,
    arctan=np.arctan,
    arcsin=np.arcsin,
    sqrt=np.sqrt,
    sign=np.sign,
    fabs=np.abs,
    fmin=np.minimum,
    fmax=np.maximum,
    where=np.where,
)
"""Element-wise NumPy operations (broadcasting over any shape)."""

CASADI = SimpleNamespace(
    name="casadi",
    sin=ca.sin,
    cos=ca.cos,
    tan=ca.tan,
    arctan=ca.atan,
    arcsin=ca.asin,
    sqrt=ca.sqrt,
    sign=ca.sign,
    fabs=ca.fabs,
    fmin=ca.fmin,
    fmax=ca.fmax,
    where=lambda cond, a, b: ca.if_else(cond, a, b),
)
"""Symbolic CasADi operations (SX or MX), for automatic differentiation and the NMPC."""

MATH = SimpleNamespace(
    name="math",
    sin=math.sin,
    cos=math.cos,
    tan=math.tan,
    arctan=math.atan,
    arcsin=math.asin,
    sqrt=math.sqrt,
    sign=lambda a: math.copysign(1.0, a) if a else 0.0,
    fabs=math.fabs,
    fmin=min,
    fmax=max,
    where=lambda cond, a, b: a if cond else b,
)
"""Scalar operations on Python floats, for the plant's single-state step."""

_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)
_FLOAT_TYPES = frozenset({float, np.float64})


def ops_for(*values: object) -> SimpleNamespace:
    """The back-end of ``values``: CASADI if one is symbolic, MATH if all are Python floats, else NUMPY."""
    kinds = set(map(type, values))
    if kinds <= _FLOAT_TYPES:
        return MATH
    for v in values:
        if isinstance(v, _CASADI_TYPES):
            return CASADI
    return NUMPY
