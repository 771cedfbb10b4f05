"""Problem 3 of the Koopman-MPC: the condensed QP (35) of Problem 2 (33)-(34), and its DAQP form.

:func:`condensed_qp` eliminates the predicted states of Problem 2 with the
linear model (26) and returns the matrices H_QP, G_QP, C_QP, b_QP of (35) as a
:class:`CondensedQP`.  :func:`daqp_form` rewrites it once for the dense
active-set solver DAQP (:class:`DaqpQP`):

* the decision variable is V = U / :data:`~drift.control.base.INPUT_UNIT` (kN),
  so that the Hessian 2 s^2 H_QP and the linear term f = -s G_x dx are well scaled;
* the input box (33d) becomes DAQP's simple bounds lb <= V <= ub (constant);
* the other rows of C_QP U >= b_QP(dx) (state box (33e) at k+1..k+N-1 and the
  terminal set X_f (33f)) are normalized to unit length, and opposite rows
  a'V >= l, -a'V >= l' are merged into one two-sided row l <= a'V <= -l'.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.base import INPUT_UNIT
from ..control.daqp_solver import DAQP_INF
from ..control.validation import require_horizon, require_matrix
from ..vehicle.constraints import Box
from .terminal_set import Polytope, box_polytope

__all__ = ["CondensedQP", "condensed_qp", "DaqpQP", "daqp_form"]


@dataclass(frozen=True)
class CondensedQP:
    """Problem 3, eq. (35): minimize U'H U - G(dx)'U subject to C U >= b(dx).

    U stacks the N inputs du(k), ..., du(k+N-1) (N each).  With the stacked
    prediction X = S_x dx + S_u U of (26) (X = [dx(k+1); ...; dx(k+N)]),

    * H = S_u' Q_bar S_u + R_bar,             (Q_bar = diag(Q,...,Q,P), R_bar = diag(R,...,R))
    * G(dx) = G_x dx,  G_x = -2 S_u' Q_bar S_x,
    * C U >= b(dx) = b_0 + b_x dx collects the input box (33d), the state box
      (33e) at k+1..k+N-1 and the terminal set (33f).

    The constant term dx'(Q + S_x' Q_bar S_x) dx is ``cost_x``; the cost of
    Problem 2 equals U'HU - G'U + dx' cost_x dx.  The state constraint at
    tau = k is on dx itself: ``state_set`` is kept to check it.

    With n states, m inputs and horizon N (n = 3, m = 2 in the paper), U has N m entries.

    Attributes
    ----------
    H : ndarray (N m, N m)
        Hessian H_QP of (35a), symmetric (per N^2).
    G_x : ndarray (N m, n)
        G_x = -2 S_u' Q_bar S_x, so that G_QP(k+1|k) = G_x dx (35a).
    C : ndarray (p, N m)
        Constraint matrix C_QP of (35b): the rows of (33d) for each input, then (33e) at
        tau = k+1..k+N-1, then (33f) if there is a terminal set.
    b_0 : ndarray (p,)
        Constant part of b_QP(k+1|k) (35b).
    b_x : ndarray (p, n)
        Dependence of b_QP(k+1|k) on dx, b(dx) = b_0 + b_x dx (zero on the rows of (33d)).
    S_x : ndarray (N n, n)
        Free response of (26): [A_D; A_D^2; ...; A_D^N].
    S_u : ndarray (N n, N m)
        Forced response of (26), block lower triangular with blocks A_D^(i-1-j) B_D.
    cost_x : ndarray (n, n)
        Q + S_x' Q_bar S_x, the weight of the constant term dx' cost_x dx.
    horizon : int
        Prediction horizon N >= 1.
    state_set : Box
        Delta X_D of (44b) (m/s, rad/s, m/s), for the state constraint at tau = k.
    """

    H: np.ndarray
    G_x: np.ndarray
    C: np.ndarray
    b_0: np.ndarray
    b_x: np.ndarray
    S_x: np.ndarray
    S_u: np.ndarray
    cost_x: np.ndarray
    horizon: int
    state_set: Box

    def G(self, dx: np.ndarray) -> np.ndarray:
        """G_QP(k+1|k) of (35a) for the measured deviation dx (3,).

        Parameters
        ----------
        dx : array_like (n,)
            Measured state deviation dx_D(k) (m/s, rad/s, m/s).

        Returns
        -------
        ndarray (N m,)
            G_x dx.
        """
        return self.G_x @ np.asarray(dx, float)

    def b(self, dx: np.ndarray) -> np.ndarray:
        """b_QP(k+1|k) of (35b) for the measured deviation dx (3,).

        Parameters
        ----------
        dx : array_like (n,)
            Measured state deviation dx_D(k) (m/s, rad/s, m/s).

        Returns
        -------
        ndarray (p,)
            b_0 + b_x dx, the right-hand side of C U >= b.
        """
        return self.b_0 + self.b_x @ np.asarray(dx, float)

    def cost(self, U: np.ndarray, dx: np.ndarray) -> float:
        """Cost (34a) of the stacked input U for the initial deviation dx.

        Parameters
        ----------
        U : array_like (N m,) or (N, m)
            Stacked input deviations du(k), ..., du(k+N-1) (N); flattened row by row.
        dx : array_like (n,)
            Initial state deviation dx_D(k) (m/s, rad/s, m/s).

        Returns
        -------
        float
            U'HU - G(dx)'U + dx' cost_x dx.
        """
        U, dx = np.asarray(U, float).reshape(-1), np.asarray(dx, float)
        return float(U @ self.H @ U - self.G(dx) @ U + dx @ self.cost_x @ dx)


def condensed_qp(
    A_D: np.ndarray,
    B_D: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    horizon: int,
    state_set: Box,
    input_set: Box,
    terminal_set: Polytope | None = None,
    P: np.ndarray | None = None,
) -> CondensedQP:
    """Matrices H_QP, G_QP, C_QP, b_QP of Problem 3 (35), derived from Problem 2 (33)-(34).

    Parameters
    ----------
    A_D : ndarray (n, n)
        State matrix of the DMDc model (26).
    B_D : ndarray (n, m)
        Input matrix of (26) (per N).
    Q : ndarray (n, n)
        Stage state weight Q_bar of (34b).
    R : ndarray (m, m)
        Stage input weight R_bar of (34b) (per N^2).
    horizon : int
        Prediction horizon N >= 1.
    state_set : Box
        Delta X_D of (44b), imposed at tau = k+1..k+N-1 (33e).
    input_set : Box
        Delta U_D of (44a), imposed on every input (33d) (N).
    terminal_set : Polytope, optional
        X_f of (33f); None drops (33f).
    P : ndarray (n, n), optional
        Terminal weight P_bar of (34c); None drops (34c).

    Returns
    -------
    CondensedQP

    Raises
    ------
    ValueError
        A matrix of the wrong shape or not finite, a horizon < 1, or a terminal
        set of the wrong dimension.
    """
    n, m = np.asarray(A_D).shape[0], np.asarray(B_D).shape[1]
    A = require_matrix("A_D", A_D, (n, n))
    B = require_matrix("B_D", B_D, (n, m))
    Q = require_matrix("Q", Q, (n, n))
    R = require_matrix("R", R, (m, m))
    N = require_horizon(horizon)
    P = np.zeros((n, n)) if P is None else require_matrix("P", P, (n, n))
    # prediction dx(k+i) = A^i dx + sum_{j<i} A^(i-1-j) B du(k+j), i = 1..N
    powers = [np.eye(n)]
    for _ in range(N):
        powers.append(A @ powers[-1])
    S_x = np.vstack(powers[1:])
    S_u = np.zeros((N * n, N * m))
    for i in range(1, N + 1):
        for j in range(i):
            S_u[(i - 1) * n : i * n, j * m : (j + 1) * m] = powers[i - 1 - j] @ B
    Q_bar = np.kron(np.eye(N), Q)
    Q_bar[-n:, -n:] = P
    R_bar = np.kron(np.eye(N), R)
    H = S_u.T @ Q_bar @ S_u + R_bar
    H = 0.5 * (H + H.T)
    G_x = -2.0 * S_u.T @ Q_bar @ S_x
    cost_x = Q + S_x.T @ Q_bar @ S_x
    # constraints in the form C U >= b_0 + b_x dx
    rows_C, rows_b0, rows_bx = [], [], []
    U_poly = box_polytope(input_set)  # Hu du <= bu for each stage
    rows_C.append(-np.kron(np.eye(N), U_poly.H))
    rows_b0.append(-np.tile(U_poly.b, N))
    rows_bx.append(np.zeros((N * len(U_poly.b), n)))
    X_poly = box_polytope(state_set)
    for i in range(1, N):  # (33e) at tau = k+1 .. k+N-1
        Si_x, Si_u = S_x[(i - 1) * n : i * n], S_u[(i - 1) * n : i * n]
        rows_C.append(-X_poly.H @ Si_u)
        rows_b0.append(-X_poly.b)
        rows_bx.append(X_poly.H @ Si_x)
    if terminal_set is not None:  # (33f)
        if terminal_set.dim != n:
            raise ValueError(f"terminal set has dimension {terminal_set.dim}, expected {n}")
        SN_x, SN_u = S_x[-n:], S_u[-n:]
        rows_C.append(-terminal_set.H @ SN_u)
        rows_b0.append(-terminal_set.b)
        rows_bx.append(terminal_set.H @ SN_x)
    return CondensedQP(
        H=H,
        G_x=G_x,
        C=np.vstack(rows_C),
        b_0=np.concatenate(rows_b0),
        b_x=np.vstack(rows_bx),
        S_x=S_x,
        S_u=S_u,
        cost_x=cost_x,
        horizon=N,
        state_set=state_set,
    )


@dataclass(frozen=True)
class DaqpQP:
    """Problem 3 (35) in DAQP's form, in the scaled variable V = U / s (kN).

    minimize 0.5 V'H V + f(dx)'V subject to lb <= V <= ub (33d) and
    lower(dx) <= A V <= upper(dx) ((33e) at k+1..k+N-1, (33f)), with
    f(dx) = f_x dx, lower(dx) = lower_0 + lower_x dx, upper(dx) = upper_0 + upper_x dx.
    Its cost equals that of (35) in N: 0.5 V'HV + f'V = U'H_QP U - G_QP'U.

    Attributes
    ----------
    H : ndarray (n, n)
        2 s^2 H_QP (per kN^2).
    f_x : ndarray (n, 3)
        -s G_x.
    lb, ub : ndarray (n,)
        Simple bounds on V (kN) from (33d); +-``DAQP_INF`` where there is none.
    A : ndarray (m, n)
        General rows, unit norm.
    lower_0, upper_0 : ndarray (m,)
        Constant parts of the row bounds (+-``DAQP_INF`` for a one-sided row).
    lower_x, upper_x : ndarray (m, 3)
        Their dependence on dx.
    scale : float
        s, newtons per unit of V.
    """

    H: np.ndarray
    f_x: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    A: np.ndarray
    lower_0: np.ndarray
    lower_x: np.ndarray
    upper_0: np.ndarray
    upper_x: np.ndarray
    scale: float


def _simple_bounds(C: np.ndarray, b_0: np.ndarray, simple: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds lb <= V <= ub from the rows C_i V >= b_i that have a single non-zero entry."""
    n = C.shape[1]
    lb, ub = np.full(n, -DAQP_INF), np.full(n, DAQP_INF)
    for i in np.flatnonzero(simple):
        j = int(np.flatnonzero(C[i])[0])
        v = b_0[i] / C[i, j]
        if C[i, j] > 0:
            lb[j] = max(lb[j], v)
        else:
            ub[j] = min(ub[j], v)
    return lb, ub


def daqp_form(qp: CondensedQP, scale: float = INPUT_UNIT) -> DaqpQP:
    """Problem 3 (35) of ``qp`` in DAQP's form: scaled, simple bounds split off, rows normalized and paired.

    Parameters
    ----------
    qp : CondensedQP
        From :func:`condensed_qp`.
    scale : float
        s (N per unit of V), default :data:`~drift.control.base.INPUT_UNIT` (kN).

    Returns
    -------
    DaqpQP
        The same problem in V = U / s: Hessian 2 s^2 H_QP, simple bounds from the rows with a single
        non-zero entry and no dependence on dx (the input box (33d)), the other rows normalized to unit
        length and opposite ones paired.

    Raises
    ------
    ValueError
        ``scale`` is not positive and finite, or a row of C_QP is zero (a constraint without decision
        variables).
    """
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be positive and finite, got {scale}")
    s = float(scale)
    C = s * qp.C
    simple = (np.count_nonzero(C, axis=1) == 1) & ~np.any(qp.b_x, axis=1)  # the input box (33d)
    lb, ub = _simple_bounds(C, qp.b_0, simple)
    G, b_0, b_x = C[~simple], qp.b_0[~simple], qp.b_x[~simple]
    norms = np.linalg.norm(G, axis=1)
    if np.any(norms == 0):
        raise ValueError("the condensed QP has a constraint row without decision variables")
    G, b_0, b_x = G / norms[:, None], b_0 / norms, b_x / norms[:, None]
    # merge opposite rows a'V >= l_i, -a'V >= l_j (both sides of a state bound) into l_i <= a'V <= -l_j
    rows, lo0, lox, up0, upx, used = [], [], [], [], [], np.zeros(len(b_0), dtype=bool)
    for i in range(len(b_0)):
        if used[i]:
            continue
        used[i] = True
        opposite = np.flatnonzero(~used & (np.max(np.abs(G + G[i]), axis=1) <= 1e-12))
        rows.append(G[i])
        lo0.append(b_0[i])
        lox.append(b_x[i])
        if len(opposite):
            j = opposite[0]
            used[j] = True
            up0.append(-b_0[j])
            upx.append(-b_x[j])
        else:
            up0.append(DAQP_INF)
            upx.append(np.zeros(3))
    n = C.shape[1]
    return DaqpQP(
        H=2.0 * s * s * qp.H,
        f_x=-s * qp.G_x,
        lb=lb,
        ub=ub,
        A=np.array(rows).reshape(-1, n),
        lower_0=np.array(lo0),
        lower_x=np.array(lox).reshape(-1, 3),
        upper_0=np.array(up0),
        upper_x=np.array(upx).reshape(-1, 3),
        scale=s,
    )
