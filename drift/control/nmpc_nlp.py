"""The nonlinear program of Problem 1, eqs. (18)-(19), as IPOPT sees it (for :class:`drift.control.nmpc.NMPC`).

z = [dx(0..N) / :data:`NLP_STATE_SCALE`; dU(0..N-1) / :data:`NLP_INPUT_SCALE`; slacks] (multiple shooting, O(1)
numbers for IPOPT); g = [(18c); (18b) per stage; (18f) as V / alpha <= 1; the soft rows of (18e)]. Hard constraints
bound dx(0..N-1) and dU in z; soft ones (:mod:`drift.control.soft_constraints`) are the rows |dx - c| / h <= 1 + s at
tau = k+1..k+N-1 and V / alpha <= 1 + s_f, priced in the cost. The parameter is dx(k) (3,), or [dx(k); dx_s; dU_s;
d] (11,) for a steady-state target in a separate NLP, so that the paper's NLP keeps its graph and iterates to the bit.
"""

from __future__ import annotations

import hashlib
from collections import Counter
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from ..vehicle.constraints import Box
from .base import INPUT_UNIT, SoftPenalty
from .codegen import compile_function
from .soft_constraints import box_centre_width
from .terminal import TerminalIngredients

__all__ = [
    "NLP_STATE_SCALE",
    "NLP_INPUT_SCALE",
    "DERIVATIVE_FLAGS",
    "Problem1NLP",
    "StageOrder",
    "compiled_derivatives",
    "count_solve",
    "nlp_key",
    "problem1_nlp",
    "stage_order",
]

NLP_STATE_SCALE = np.array([1.0, 0.1, 1.0])
"""State deviations per unit of the NLP's state variables (m/s, rad/s, m/s)."""

NLP_INPUT_SCALE = np.array([INPUT_UNIT, INPUT_UNIT])
"""Input deviations per unit of the NLP's input variables (N)."""

DERIVATIVE_FLAGS = ("-O1", "-fPIC", "-shared")
"""Compiler flags of IPOPT's derivative functions (:func:`compiled_derivatives`)."""


class Problem1NLP(NamedTuple):
    """IPOPT on the NLP of Problem 1 (``solver``, CasADi's ``nlpsol``), the bounds of z (scaled) and of g, and
    ``terminal_row``, the index of (18f) in g (-1 without terminal ingredients)."""

    solver: ca.Function
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    terminal_row: int


def problem1_nlp(
    f: ca.Function,
    Q: np.ndarray,
    R: np.ndarray,
    horizon: int,
    state_box: Box,
    input_box: Box,
    options: dict[str, Any],
    terminal: TerminalIngredients | None = None,
    alpha: float | None = None,
    penalty: SoftPenalty | None = None,
    with_target: bool = False,
) -> Problem1NLP:
    """Build the NLP of Problem 1 (module docstring) and its IPOPT solver.

    Parameters
    ----------
    f : casadi.Function
        Prediction map ``(dx (3,), du (2,)) -> dx_next (3,)`` of (15).
    Q, R, horizon, state_box, input_box : ndarray, ndarray, int, Box, Box
        Weights of (19b), N >= 1, Delta X (17b) and Delta U (17a) of the NLP.
    options : dict
        CasADi ``nlpsol`` options (:meth:`~drift.control.ipopt_settings.IpoptSettings.casadi_options`).
    terminal, alpha, penalty : TerminalIngredients, float, SoftPenalty, optional
        Terminal penalty (19c), with alpha the terminal constraint (18f); the weights of soft constraints (None: hard).
    with_target : bool
        The parameter is [dx(k); dx_s; dU_s; d] (11,) instead of dx(k) (3,).
    """
    N, soft, has_term = int(horizon), penalty is not None, terminal is not None
    xs, us = ca.DM(NLP_STATE_SCALE), ca.DM(NLP_INPUT_SCALE)
    off = 3 * (N + 1)
    Z = ca.SX.sym("z", off + 2 * N + ((3 * (N - 1) + int(has_term)) if soft else 0))
    if with_target:
        p = ca.SX.sym("p", 3 + 8)
        dx0, x_t, u_t, d = p[:3], p[3:6], p[6:8], p[8:]
    else:
        p = dx0 = ca.SX.sym("dx0", 3)
    X = [xs * Z[3 * k : 3 * k + 3] for k in range(N + 1)]
    U = [us * Z[off + 2 * k : off + 2 * k + 2] for k in range(N)]
    S = Z[off + 2 * N :]  # slacks: Delta X rows of stages 1..N-1, then (18f)
    Qd, Rd = ca.DM(Q), ca.DM(R)
    J = 0
    g = [(X[0] - dx0) / xs]  # (18c)
    for k in range(N):
        ex, eu = (X[k] - x_t, U[k] - u_t) if with_target else (X[k], U[k])
        J += ca.bilin(Qd, ex, ex) + ca.bilin(Rd, eu, eu)  # (19b)
        g.append(((f(X[k], U[k]) + d if with_target else f(X[k], U[k])) - X[k + 1]) / xs)  # (18b)
    lbg = [0.0] * (3 * (N + 1))
    ubg = [0.0] * (3 * (N + 1))
    if has_term:
        P, eN = ca.DM(terminal.P), (X[N] - x_t if with_target else X[N])
        J += ca.bilin(P, eN, eN)  # (19c)
        g.append(ca.bilin(P, eN, eN) / alpha - (S[-1] if soft else 0))  # (18f), scaled to <= 1 (+ s_f)
        lbg.append(-ca.inf)
        ubg.append(1.0)
    if soft:  # (18e) at tau = k+1..k+N-1 in units of the half-widths: |dx - c| / h <= 1 + s
        c, h = (ca.DM(v) for v in box_centre_width(state_box))
        for k in range(1, N):
            r, s = (X[k] - c) / h, S[3 * (k - 1) : 3 * k]
            g += [r - s, r + s]
            lbg += [-ca.inf] * 3 + [-1.0] * 3
            ubg += [1.0] * 3 + [ca.inf] * 3
        J += penalty.state * ca.sum1(S[: 3 * (N - 1)])
        if has_term:
            J += penalty.terminal * S[-1]
    solver = ca.nlpsol("nmpc", "ipopt", {"x": Z, "p": p, "f": J, "g": ca.vertcat(*g)}, options)
    lbx = np.full(Z.shape[0], -np.inf)
    ubx = np.full(Z.shape[0], np.inf)
    if not soft:
        for k in range(N):  # (18e) for tau = k..k+N-1
            lbx[3 * k : 3 * k + 3] = state_box.lb / NLP_STATE_SCALE
            ubx[3 * k : 3 * k + 3] = state_box.ub / NLP_STATE_SCALE
    for k in range(N):  # (18d)
        lbx[off + 2 * k : off + 2 * k + 2] = input_box.lb / NLP_INPUT_SCALE
        ubx[off + 2 * k : off + 2 * k + 2] = input_box.ub / NLP_INPUT_SCALE
    lbx[off + 2 * N :] = 0.0  # slacks >= 0
    return Problem1NLP(solver, lbx, ubx, np.array(lbg), np.array(ubg), off if has_term else -1)


# IPOPT's options for its derivative functions and CasADi's names of the functions it generates for them.
_DERIVATIVES = (("hess_lag", "nlp_hess_l"), ("jac_g", "nlp_jac_g"), ("grad_f", "nlp_grad_f"))

# Content key (nlp_key) -> the compiled derivative functions of that NLP, and -> its IPOPT solves by every NMPC
# (IpoptSettings.compile_after), in this process.
_COMPILED: dict[str, dict[str, ca.Function]] = {}
_SOLVES: Counter[str] = Counter()


def nlp_key(nlp: Problem1NLP, options: dict[str, Any]) -> str:
    """A key of the NLP's content (64 hex digits): the SHA-256 of the serialized expression graph, the ``nlpsol``
    options, the CasADi version and :data:`DERIVATIVE_FLAGS`; equal keys, equal derivative functions.

    Parameters
    ----------
    nlp, options
        The NLP and the ``nlpsol`` options it was built with.
    """
    parts = [ca.__version__, *DERIVATIVE_FLAGS, repr(sorted(options.items())), nlp.solver.oracle().serialize()]
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def count_solve(key: str) -> tuple[int, bool]:
    """Count a solve of the NLP ``key`` in this process: (solves counted before, by any NMPC; compiled code held).

    Parameters
    ----------
    key : str (:func:`nlp_key`)
    """
    n = _SOLVES[key]
    _SOLVES[key] = n + 1
    return n, key in _COMPILED


def compiled_derivatives(nlp: Problem1NLP, options: dict[str, Any], key: str | None = None) -> Problem1NLP:
    """``nlp`` with an IPOPT whose Hessian of the Lagrangian, constraint Jacobian and cost gradient run compiled C:
    CasADi's own functions for ``nlp.solver`` compiled with :data:`DERIVATIVE_FLAGS` (interpreted, with a warning,
    without a compiler), the same expression graph, the same iterates.

    Parameters
    ----------
    nlp, options
        The NLP (:func:`problem1_nlp`) and the ``nlpsol`` options it was built with.
    key : str, optional
        ``nlp_key(nlp, options)``; the compiled functions are kept under it for every NLP of the same content.
    """
    solver = nlp.solver
    key = nlp_key(nlp, options) if key is None else key
    derivatives = _COMPILED.get(key)
    if derivatives is None:
        derivatives = {
            option: compile_function(solver.get_function(name), DERIVATIVE_FLAGS).function
            for option, name in _DERIVATIVES
        }
        _COMPILED[key] = derivatives
    compiled = ca.nlpsol(solver.name(), "ipopt", solver.oracle(), {**options, **derivatives})
    return nlp._replace(solver=compiled)


class StageOrder(NamedTuple):
    """The NLP of Problem 1 reordered stage by stage (:func:`stage_order`): w = z[variables], rows g[constraints]
    times ``signs`` (-1 on the dynamics rows (18b), to the form dx(tau+1) - f~(dx(tau), dU(tau)) = 0)."""

    variables: np.ndarray
    constraints: np.ndarray
    signs: np.ndarray


def stage_order(horizon: int, soft: bool, terminal: bool) -> StageOrder:
    """The permutation that gives the NLP of :func:`problem1_nlp` the stage-wise layout of an optimal-control problem
    that structure-exploiting solvers (fatrop, HPIPM) need: w = [dx(0), dU(0), dx(1), dU(1), s(1), ..., dx(N), s_f],
    and for tau = 0..N-1 the dynamics (18b), then (18c) (tau = 0) or the soft rows of (18e) (tau >= 1); last (18f).

    Parameters
    ----------
    horizon : int >= 1
    soft, terminal : bool
        The NLP has the slacks of soft constraints; the terminal row (18f).
    """
    N = int(horizon)
    if N < 1 or N != horizon:
        raise ValueError(f"horizon must be an integer >= 1, got {horizon!r}")
    soft, terminal = bool(soft), bool(terminal)
    off = 3 * (N + 1)  # first input in z; first general row after the dynamics in g
    slack0 = off + 2 * N
    box0 = off + int(terminal)  # first soft row of (18e) in g
    var: list[int] = []
    rows: list[int] = []
    signs: list[float] = []
    for k in range(N):
        var += list(range(3 * k, 3 * k + 3)) + list(range(off + 2 * k, off + 2 * k + 2))
        rows += list(range(3 * (k + 1), 3 * (k + 2)))
        signs += [-1.0] * 3
        if k == 0:
            rows += [0, 1, 2]
            signs += [1.0] * 3
        elif soft:
            var += list(range(slack0 + 3 * (k - 1), slack0 + 3 * k))
            rows += list(range(box0 + 6 * (k - 1), box0 + 6 * k))
            signs += [1.0] * 6
    var += list(range(3 * N, 3 * N + 3))
    if soft and terminal:
        var.append(slack0 + 3 * (N - 1))
    if terminal:
        rows.append(off)
        signs.append(1.0)
    return StageOrder(np.array(var), np.array(rows), np.array(signs))
