"""Problem 3 of the Koopman-MPC: the condensed QP (35) of Problem 2 (33)-(34), and its DAQP form.

:func:`condensed_qp` eliminates the predicted states of Problem 2 with the linear model (26) and returns H_QP, G_QP,
C_QP, b_QP of (35) as a :class:`~drift.koopman.condensed.CondensedQP`, affine in dx and in a steady-state target.
:func:`daqp_form` rewrites a QP once for DAQP (:class:`DaqpQP`): the variable V = U / ``INPUT_UNIT`` (kN; slacks
unscaled) so that the Hessian is well scaled, the input box (33d) (and slack >= 0) as simple bounds, and the other
rows of C_QP U >= b_QP ((33e) at k+1..k+N-1, (33f)) normalized to unit length in U, opposite rows merged into one
two-sided row.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.base import INPUT_UNIT
from ..control.validation import require_horizon, require_matrix
from ..realtime.dense_qp import DAQP_INF
from ..vehicle.constraints import Box
from .condensed import CondensedQP
from .prediction import stacked_prediction
from .terminal_set import Polytope, box_polytope

__all__ = ["condensed_qp", "DaqpQP", "daqp_form"]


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
    """Matrices H_QP, G_QP, C_QP, b_QP of the hard Problem 3 (35), derived from Problem 2 (33)-(34), with the
    target terms ``G_t``, ``b_t``, ``cost_theta`` (for n = 3, m = 2); ValueError for bad arguments.

    Parameters
    ----------
    A_D, B_D : ndarray (n, n), (n, m)
        State and input (per N) matrices of the DMDc model (26).
    Q, R : ndarray (n, n), (m, m)
        Stage weights Q_bar and R_bar (per N^2) of (34b).
    horizon : int >= 1
    state_set, input_set : Box
        Delta X_D (44b) at tau = k+1..k+N-1 (33e) and Delta U_D (44a) on every input (33d) (N).
    terminal_set : Polytope, optional
        X_f of (33f), with the origin in its interior (its right-hand sides are the rows' units); None drops (33f).
    P : ndarray (n, n), optional
        Terminal weight P_bar of (34c); None drops (34c).
    """
    n, m = np.asarray(A_D).shape[0], np.asarray(B_D).shape[1]
    A = require_matrix("A_D", A_D, (n, n))
    B = require_matrix("B_D", B_D, (n, m))
    Q = require_matrix("Q", Q, (n, n))
    R = require_matrix("R", R, (m, m))
    N = require_horizon(horizon)
    P = np.zeros((n, n)) if P is None else require_matrix("P", P, (n, n))
    pred = stacked_prediction(A, B, N)
    S_x, S_u, S_d = pred.S_x, pred.S_u, pred.S_d
    Q_bar = np.kron(np.eye(N), Q)
    Q_bar[-n:, -n:] = P
    R_bar = np.kron(np.eye(N), R)
    H = S_u.T @ Q_bar @ S_u + R_bar
    H = 0.5 * (H + H.T)
    G_x = -2.0 * S_u.T @ Q_bar @ S_x
    cost_x = Q + S_x.T @ Q_bar @ S_x
    # the target: theta = [dx; dx_s; du_s; d];  X - 1 (x) dx_s = S_u U + E theta,  U - 1 (x) du_s = U - F theta
    T_x, T_u = np.tile(np.eye(n), (N, 1)), np.tile(np.eye(m), (N, 1))
    E = np.hstack([S_x, -T_x, np.zeros((N * n, m)), S_d])
    F = np.hstack([np.zeros((N * m, 2 * n)), T_u, np.zeros((N * m, n))])
    E_0 = np.hstack([np.eye(n), -np.eye(n), np.zeros((n, m + n))])
    G_theta = -2.0 * (S_u.T @ Q_bar @ E - R_bar @ F)
    cost_theta = E_0.T @ Q @ E_0 + E.T @ Q_bar @ E + F.T @ R_bar @ F
    # constraints in the form C U >= b_0 + b_x dx + b_t t
    rows_C, rows_b0, rows_bx, rows_bt, units = [], [], [], [], []
    U_poly = box_polytope(input_set)  # Hu du <= bu for each stage
    rows_C.append(-np.kron(np.eye(N), U_poly.H))
    rows_b0.append(-np.tile(U_poly.b, N))
    rows_bx.append(np.zeros((N * len(U_poly.b), n)))
    rows_bt.append(np.zeros((N * len(U_poly.b), 2 * n + m)))
    units.append(np.tile(_half_widths(input_set), N))
    X_poly = box_polytope(state_set)
    for i in range(1, N):  # (33e) at tau = k+1 .. k+N-1
        Si_x, Si_u, Si_d = (M[(i - 1) * n : i * n] for M in (S_x, S_u, S_d))
        rows_C.append(-X_poly.H @ Si_u)
        rows_b0.append(-X_poly.b)
        rows_bx.append(X_poly.H @ Si_x)
        rows_bt.append(np.hstack([np.zeros((2 * n, n + m)), X_poly.H @ Si_d]))
        units.append(_half_widths(state_set))
    n_terminal = 0
    if terminal_set is not None:  # (33f), centred on dx_s
        if terminal_set.dim != n:
            raise ValueError(f"terminal set has dimension {terminal_set.dim}, expected {n}")
        if np.any(terminal_set.b <= 0):
            raise ValueError(
                f"terminal set must contain the origin in its interior, got min b_i = {terminal_set.b.min()}"
            )
        SN_x, SN_u, SN_d = S_x[-n:], S_u[-n:], S_d[-n:]
        Hf = terminal_set.H
        rows_C.append(-Hf @ SN_u)
        rows_b0.append(-terminal_set.b)
        rows_bx.append(Hf @ SN_x)
        rows_bt.append(np.hstack([-Hf, np.zeros((len(Hf), m)), Hf @ SN_d]))
        units.append(terminal_set.b)
        n_terminal = len(Hf)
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
        G_t=G_theta[:, n:],
        b_t=np.vstack(rows_bt),
        S_d=S_d,
        cost_theta=cost_theta,
        G_0=np.zeros(N * m),
        n_input_rows=2 * m * N,
        n_state_rows=2 * n * (N - 1),
        n_terminal_rows=n_terminal,
        row_unit=np.concatenate(units),
        terminal_set=terminal_set,
    )


def _half_widths(box: Box) -> np.ndarray:
    """(ub - lb) / 2 of each row of ``box_polytope(box)`` (upper rows, then lower rows)."""
    half = 0.5 * (box.ub - box.lb)
    return np.concatenate([half, half])


@dataclass(frozen=True)
class DaqpQP:
    """Problem 3 (35) in DAQP's form, in the scaled variable V = D^-1 z (U in kN, slacks unscaled).

    minimize 0.5 V'H V + f(theta)'V subject to lb <= V <= ub ((33d), slack >= 0) and lower(theta) <= A V <= upper(theta)
    ((33e) at k+1..k+N-1, (33f)), with f = f_0 + f_x dx + f_t t, lower = lower_0 + lower_x dx + lower_t t, upper
    likewise (t = ``Target.vector``, zero for the paper).  Its cost equals that of (35) in N: 0.5 V'HV + f'V =
    z'H_QP z - G_QP'z.  Below, n variables and m general rows.
    """

    H: np.ndarray
    """2 D H_QP D (n, n) (per kN^2 on the inputs), D = diag(s, ..., s, 1, ..., 1)."""
    f_x: np.ndarray
    """-D G_x (n, 3)."""
    lb: np.ndarray
    """Simple lower bounds (n,) on V (kN) from (33d) (and 0 <= slack); -``DAQP_INF`` where there is none."""
    ub: np.ndarray
    """Simple upper bounds (n,), likewise."""
    A: np.ndarray
    """General rows (m, n), unit norm in their input entries."""
    lower_0: np.ndarray
    """Constant part (m,) of the rows' lower bounds (-``DAQP_INF`` where there is none)."""
    lower_x: np.ndarray
    """Dependence (m, 3) of the lower bounds on dx."""
    upper_0: np.ndarray
    """Constant part (m,) of the upper bounds (``DAQP_INF`` for a one-sided row)."""
    upper_x: np.ndarray
    """Dependence (m, 3) of the upper bounds on dx."""
    scale: float
    """s, newtons per unit of V's inputs."""
    f_0: np.ndarray
    """Constant part (n,) of f: the slacks' penalty weights of a soft QP, else zero."""
    f_t: np.ndarray
    """Dependence (n, 8) of f on t."""
    lower_t: np.ndarray
    """Dependence (m, 8) of the lower bounds on t."""
    upper_t: np.ndarray
    """Dependence (m, 8) of the upper bounds on t."""
    row_source: np.ndarray
    """The rows (m, 2) of C_QP behind the lower and the upper bound of each row (-1: none)."""
    row_norm: np.ndarray
    """The norm (m,) of each row of s C_QP (in its input entries) that was divided out."""
    n_rows: int
    """Rows p of C_QP."""
    n_slack: int
    """Slack variables, the last entries of V (0 for the hard problem)."""

    def row_multipliers(self, lam: np.ndarray) -> np.ndarray:
        """Multipliers of the rows C_i z >= b_i of the condensed QP from DAQP's ``lam``: DAQP's multiplier of a general
        row, negative at its lower bound and positive at its upper bound, becomes the nonnegative multiplier of its row
        of C_QP per unit of C_i z (e.g. cost per m/s); the rows that became simple bounds get zero.

        Parameters
        ----------
        lam : ndarray (n + m,)
            DAQP's multipliers: simple bounds first, then the general rows.
        """
        rows = np.asarray(lam, float)[len(self.lb) :] / self.row_norm
        out = np.zeros(self.n_rows)
        lower, upper = rows < 0, (rows > 0) & (self.row_source[:, 1] >= 0)
        out[self.row_source[lower, 0]] = -rows[lower]
        out[self.row_source[upper, 1]] = rows[upper]
        return out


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
    """Problem 3 (35) of ``qp`` in DAQP's form (module docstring), in V = D^-1 z: the simple bounds are the rows with a
    single non-zero entry and no dependence on dx or the target (the input box (33d), slack >= 0); rows with slacks
    are never opposite.  ValueError for a ``scale`` not positive and finite or a row of C_QP without input entries.

    Parameters
    ----------
    qp : CondensedQP
        From :func:`condensed_qp`, or soft from :func:`drift.koopman.soft.soften` (positive definite, as DAQP
        requires).
    scale : float
        s (N per unit of V).  Default: :data:`~drift.control.base.INPUT_UNIT` (kN).
    """
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be positive and finite, got {scale}")
    s, nu = float(scale), qp.n_inputs
    D = np.concatenate([np.full(nu, s), np.ones(qp.n_slack)])
    C = qp.C * D
    simple = (np.count_nonzero(C, axis=1) == 1) & ~np.any(qp.b_x, axis=1) & ~np.any(qp.b_t, axis=1)
    lb, ub = _simple_bounds(C, qp.b_0, simple)
    source = np.flatnonzero(~simple)
    G, b_0, b_x, b_t = C[~simple], qp.b_0[~simple], qp.b_x[~simple], qp.b_t[~simple]
    norms = np.linalg.norm(G[:, :nu], axis=1)
    if np.any(norms == 0):
        raise ValueError("the condensed QP has a constraint row without decision variables")
    G, b_0, b_x, b_t = G / norms[:, None], b_0 / norms, b_x / norms[:, None], b_t / norms[:, None]
    # merge opposite rows a'V >= l_i, -a'V >= l_j (both sides of a state bound) into l_i <= a'V <= -l_j
    rows, lo, up, src, local, used = [], [], [], [], [], np.zeros(len(b_0), dtype=bool)
    theta = np.hstack([b_0[:, None], b_x, b_t])  # [constant | dx | t] of each row's bound
    for i in range(len(b_0)):
        if used[i]:
            continue
        used[i] = True
        opposite = np.flatnonzero(~used & (np.max(np.abs(G + G[i]), axis=1) <= 1e-12))
        rows.append(G[i])
        lo.append(theta[i])
        local.append(i)
        if len(opposite):
            j = opposite[0]
            used[j] = True
            up.append(-theta[j])
            src.append((source[i], source[j]))
        else:
            up.append(np.r_[DAQP_INF, np.zeros(theta.shape[1] - 1)])
            src.append((source[i], -1))
    n, nx = C.shape[1], qp.b_x.shape[1]
    lo, up = np.array(lo).reshape(-1, theta.shape[1]), np.array(up).reshape(-1, theta.shape[1])
    return DaqpQP(
        H=2.0 * np.outer(D, D) * qp.H,
        f_x=-D[:, None] * qp.G_x,
        lb=lb,
        ub=ub,
        A=np.array(rows).reshape(-1, n),
        lower_0=lo[:, 0].copy(),
        lower_x=lo[:, 1 : 1 + nx].copy(),
        upper_0=up[:, 0].copy(),
        upper_x=up[:, 1 : 1 + nx].copy(),
        scale=s,
        f_0=-D * qp.G_0,
        f_t=-D[:, None] * qp.G_t,
        lower_t=lo[:, 1 + nx :].copy(),
        upper_t=up[:, 1 + nx :].copy(),
        row_source=np.array(src, dtype=int).reshape(-1, 2),
        row_norm=norms[np.array(local, dtype=int)],
        n_rows=len(qp.b_0),
        n_slack=qp.n_slack,
    )
