"""Checks and Jacobians of a CasADi prediction map f(dx[3], du[2]) -> dx+[3], shared by the observer and the target."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ..codegen import compile_function

__all__ = ["require_step", "step_jacobians", "numpy_step"]


def require_step(step: Any) -> ca.Function:
    """``step`` if it is a casadi.Function (dx[3], du[2]) -> dx+[3]; else ValueError naming it."""
    ok = (
        isinstance(step, ca.Function)
        and step.n_in() == 2
        and step.n_out() >= 1
        and (step.numel_in(0), step.numel_in(1), step.numel_out(0)) == (3, 2, 3)
    )
    if not ok:
        raise ValueError(f"step must be a casadi.Function f(dx[3], du[2]) -> dx+[3], got {step!r}")
    return step


def step_jacobians(step: ca.Function) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) = (df/ddx, df/ddu) of ``step`` at the origin (3x3, 3x2)."""
    dx, du = ca.SX.sym("dx", 3), ca.SX.sym("du", 2)
    y = step(dx, du)
    J = ca.Function("step_jacobians", [dx, du], [ca.jacobian(y, dx), ca.jacobian(y, du)])
    A, B = J(np.zeros(3), np.zeros(2))
    return np.array(A.full()), np.array(B.full())


def numpy_step(step: ca.Function):
    """``step`` as a compiled NumPy callable (dx (3,), du (2,)) -> dx+ (3,), a new array per call."""
    fn = compile_function(step).numeric
    return lambda dx, du: fn(dx, du)[0].copy()
