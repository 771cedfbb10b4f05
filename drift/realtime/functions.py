"""The CasADi functions of one SQP iteration of Problem 1 (18)-(19), for :mod:`drift.realtime.sqp`.

Every function but ``step`` takes the parameter theta = [dx_s; dU_s; d] (8,) of a
:class:`~drift.control.base.Target` (``Target.vector``, dU_s in N): the model is f~(dx, dU) + d, the costs and
(18f) are centred on (dx_s, dU_s), and theta = 0 is the paper's problem with the same arithmetic.  Inputs are in kN
(:data:`~drift.control.base.INPUT_UNIT`), states as in (15); every function names its outputs
(:class:`drift.control.codegen.NumericFunction` returns them as a named tuple).
"""

from __future__ import annotations

from typing import NamedTuple

import casadi as ca
import numpy as np

from ..control.base import INPUT_UNIT
from ..control.nmpc import NMPC
from ..control.soft_constraints import box_centre_width
from .dense_qp import DAQP_INF

__all__ = ["MeritTerms", "problem_functions"]

_SX_OPTIONS = {"cse": True}  # common subexpressions: the stage Hessian shares most terms with f~ and its Jacobian


class MeritTerms(NamedTuple):
    """The terms of the l1 merit function of the SQP's line search at a point (X, U), the ``merit`` output.

    Attributes
    ----------
    cost : float
        Cost J of (19) without the stage-0 state term (centred on the target).
    defect_l1, defect_max : float
        l1 norm and largest entry of the defects of (18b) (m/s, rad/s).
    box_l1 : float
        l1 violation of Delta X (18e) at tau = k+1..k+N-1.
    terminal_violation : float
        max(0, V(dx_N - dx_s) - alpha) / alpha of (18f), 0 without terminal ingredients: the slack s_f of a soft (18f).
    box_slack : float
        Sum of max(0, |dx_i - c_i| / h_i - 1) at tau = k+1..k+N-1, the slacks of a soft (18e).
    """

    cost: float
    defect_l1: float
    box_l1: float
    terminal_violation: float
    defect_max: float
    box_slack: float


def _cholesky_sx(H: ca.SX, floor: float) -> ca.SX:
    """Lower Cholesky factor of the symmetric SX matrix H, unrolled; NaN from the first pivot below ``floor`` on."""
    n = H.shape[0]
    L = ca.SX.zeros(n, n)
    for j in range(n):
        d = H[j, j] - ca.sumsqr(L[j, :j]) if j else H[j, j]
        L[j, j] = ca.if_else(d >= floor, ca.sqrt(d), np.nan)
        for i in range(j + 1, n):
            off = H[i, j] - ca.dot(L[i, :j], L[j, :j]) if j else H[i, j]
            L[i, j] = off / L[j, j]
    return L


def problem_functions(nmpc: NMPC, hessian_floor: float) -> dict[str, ca.Function]:
    """CasADi functions of one SQP iteration of Problem 1, by name; LinAlgError if 2P is not positive definite.

    X is 3 x (N+1) (dx_0..dx_N), U 2 x N (kN), lam 3 x N (lam_k multiplies the defect x_{k+1} - f~(x_k, u_k) - d),
    mu the multiplier of (18f) per unit of V, theta the target (module docstring).

    * ``linearize`` (X, U, lam, mu, theta): the condensing matrix G (dx_1..dx_N = G [dU; 1]); the general rows of
      the condensed QP (Delta X at tau = k+1..k+N-1, the linearized (18f) scaled by 1/alpha) and their bounds;
      the square root S of the condensed Hessian (H = S'S from the stage blocks' Cholesky factors, NaN if a pivot
      is below ``hessian_floor``); the condensed gradient; the stage Jacobians [A_k B_k] and blocks; the merit
      terms at (X, U);
    * ``recover`` (X, G, dU, nu, mu_t, mu, jac, blocks, theta): the state step and the dynamics multipliers of
      the QP solution (backward recursion of its KKT conditions);
    * ``merit`` (X, U, theta): the :class:`MeritTerms`;
    * ``step``: f~ itself (without d), for the shifted warm start;
    * ``rollout`` (dx_0, U, theta): the states of U simulated from dx_0 and their merit terms (the line search's
      second-order correction).

    Parameters
    ----------
    nmpc : NMPC
        The IPOPT controller whose problem is taken: N, Q and R of (19b), P (19c) and alpha of (18f) if any,
        Delta X (:attr:`NMPC.state_box`) and f~ (:meth:`NMPC.prediction_step`).
    hessian_floor : float
        Smallest admissible Cholesky pivot of a 5 x 5 stage block of the Hessian of the Lagrangian.
    """
    N, f = nmpc.N, nmpc.prediction_step()
    n = 2 * N
    Q, R = ca.DM(nmpc.Q), ca.DM(nmpc.R * INPUT_UNIT**2)
    has_term = nmpc.terminal is not None
    P = ca.DM(nmpc.terminal.P) if has_term else ca.DM.zeros(3, 3)
    LP = ca.DM(np.linalg.cholesky(2.0 * nmpc.terminal.P)) if has_term else ca.DM.zeros(3, 3)
    alpha = float(nmpc.alpha) if has_term else 1.0
    lbX, ubX = ca.DM(nmpc.state_box.lb), ca.DM(nmpc.state_box.ub)
    cX, hX = (ca.DM(v) for v in _centre_width(nmpc))
    H0 = ca.diagcat(2 * Q, 2 * R)
    # stage functions, SX, mapped over the horizon
    x, v, lam = ca.SX.sym("dx", 3), ca.SX.sym("du_kN", 2), ca.SX.sym("lam", 3)
    fx = f(x, INPUT_UNIT * v)
    z = ca.vertcat(x, v)
    Hk = H0 + ca.hessian(ca.dot(lam, fx), z)[0]
    stage = ca.Function(
        "stage",
        [x, v, lam],
        [fx, ca.densify(ca.jacobian(fx, z)), ca.densify(Hk), ca.densify(_cholesky_sx(Hk, hessian_floor))],
        _SX_OPTIONS,
    )
    stage_map = stage.map("stage_map", "serial", N, [], [])
    step = ca.Function("drift_nmpc_step", [x, v], [fx], ["dx", "du_kN"], ["dx_next"], _SX_OPTIONS)
    dyn_map = ca.Function("dyn", [x, v], [fx], _SX_OPTIONS).map("dyn_map", "serial", N, [], [])

    # condensing, merit terms and recovery: SX (flat, sparse-aware C); the stage map stays a call
    Xs, Us, mu = ca.SX.sym("X", 3, N + 1), ca.SX.sym("U", 2, N), ca.SX.sym("mu")
    Fs, Js, Lbs = ca.SX.sym("F", 3, N), ca.SX.sym("jac", 3, 5 * N), ca.SX.sym("L", 5, 5 * N)
    th = ca.SX.sym("theta", 8)
    x_t, v_t, d_t = th[:3], th[3:5] / INPUT_UNIT, th[5:]
    Ex, Eu = Xs - ca.repmat(x_t, 1, N + 1), Us - ca.repmat(v_t, 1, N)  # deviations from the target
    Fd = Fs + ca.repmat(d_t, 1, N)  # f~ + d

    def merit_terms(F):
        J = ca.sumsqr(ca.mtimes(ca.DM(np.linalg.cholesky(nmpc.Q).T), Ex[:, 1:N])) + ca.sumsqr(
            ca.mtimes(ca.DM(np.linalg.cholesky(nmpc.R * INPUT_UNIT**2).T), Eu)
        )
        tv = ca.SX(0)
        if has_term:
            VN = ca.bilin(P, Ex[:, N], Ex[:, N])
            J += VN
            tv = ca.fmax(0, VN - alpha) / alpha
        Xi = Xs[:, 1:N]
        box = ca.sum1(ca.sum2(ca.fmax(Xi - ca.repmat(ubX, 1, N - 1), 0) + ca.fmax(ca.repmat(lbX, 1, N - 1) - Xi, 0)))
        rel = ca.fmax(ca.fabs(Xi - ca.repmat(cX, 1, N - 1)) / ca.repmat(hX, 1, N - 1) - 1, 0)
        defect = F - Xs[:, 1:]
        return ca.vertcat(
            J, ca.sum1(ca.sum2(ca.fabs(defect))), box, tv, ca.mmax(ca.fabs(defect)), ca.sum1(ca.sum2(rel))
        )

    G = [ca.SX(3, n + 1)]
    S, qaug = [], ca.SX(n + 1, 1)
    for k in range(N):
        A_k, B_k = Js[:, 5 * k : 5 * k + 3], Js[:, 5 * k + 3 : 5 * k + 5]
        E_k = ca.DM(2, n + 1)
        E_k[:, 2 * k : 2 * k + 2] = ca.DM.eye(2)
        Lt = Lbs[:, 5 * k : 5 * k + 5].T
        S.append(ca.mtimes(Lt[:, :3], G[k]) + ca.mtimes(Lt[:, 3:], E_k) if k else ca.mtimes(Lt[:, 3:], E_k))
        qaug += ca.mtimes(E_k.T, 2 * ca.mtimes(R, Eu[:, k])) + (
            ca.mtimes(G[k].T, 2 * ca.mtimes(Q, Ex[:, k])) if k else 0
        )
        G.append(ca.mtimes(A_k, G[k]) + ca.mtimes(B_k, E_k) + ca.horzcat(ca.SX(3, n), Fd[:, k] - Xs[:, k + 1]))
    eN = Ex[:, N]
    gN = 2 * ca.mtimes(P, eN)
    Gst = ca.vertcat(*G[1:])  # 3N x (2N+1)
    rows = [Gst[: 3 * (N - 1), :n]]
    x_lin = ca.vec(Xs[:, 1:N]) + Gst[: 3 * (N - 1), n]
    lo = [ca.repmat(lbX, N - 1, 1) - x_lin]
    hi = [ca.repmat(ubX, N - 1, 1) - x_lin]
    if has_term:
        S.append(ca.sqrt(1 + mu) * ca.mtimes(LP.T, G[N]))
        qaug += ca.mtimes(G[N].T, gN)
        VN = ca.bilin(P, eN, eN)
        rows.append(ca.mtimes(gN.T, G[N][:, :n]) / alpha)
        lo.append(ca.SX(-DAQP_INF))
        hi.append((alpha - VN - ca.mtimes(gN.T, G[N][:, n])) / alpha)
    d = ca.densify
    condense = ca.Function(
        "condense",
        [Fs, Js, Lbs, Xs, Us, mu, th],
        [
            d(Gst),
            d(ca.vertcat(*rows)),
            d(ca.vertcat(*lo)),
            d(ca.vertcat(*hi)),
            d(ca.vertcat(*S)),
            d(qaug),
            merit_terms(Fd),
        ],
        _SX_OPTIONS,
    )
    Xm, Um, Lm, mum = ca.MX.sym("X", 3, N + 1), ca.MX.sym("U", 2, N), ca.MX.sym("lam", 3, N), ca.MX.sym("mu")
    thm = ca.MX.sym("theta", 8)
    F, Jac, Hb, Lb = stage_map(Xm[:, :N], Um, Lm)
    Gm, Am, lom, him, Sm, qm, mm = condense(F, Jac, Lb, Xm, Um, mum, thm)
    linearize = ca.Function(
        "drift_nmpc_linearize",
        [Xm, Um, Lm, mum, thm],
        [Gm, Am, lom, him, Sm, qm, Jac, Hb, mm],
        ["X", "U", "lam", "mu", "theta"],
        ["G", "A", "lo", "hi", "S", "q", "jac", "blocks", "merit"],
    )
    merit_sx = ca.Function("merit_terms", [Fs, Xs, Us, th], [merit_terms(Fs)], _SX_OPTIONS)  # Fs: f~ + d here
    dmap = dyn_map(Xm[:, :N], Um) + ca.repmat(thm[5:], 1, N)
    merit = ca.Function(
        "drift_nmpc_merit", [Xm, Um, thm], [merit_sx(dmap, Xm, Um, thm)], ["X", "U", "theta"], ["merit"]
    )
    # rollout of the inputs from dx_0 (the second-order correction of the line search) and its merit terms
    x0m, xs_roll = ca.MX.sym("dx0", 3), []
    xk = x0m
    for k in range(N):
        xs_roll.append(xk)
        xk = step(xk, Um[:, k]) + thm[5:]
    xs_roll.append(xk)
    Xr = ca.horzcat(*xs_roll)
    rollout = ca.Function(
        "drift_nmpc_rollout",
        [x0m, Um, thm],
        [Xr, merit_sx(Xr[:, 1:], Xr, Um, thm)],
        ["dx0", "U", "theta"],
        ["X", "merit"],
    )
    # state step and multipliers of the QP solution
    Gi, dU = ca.SX.sym("G", 3 * N, n + 1), ca.SX.sym("dU", n)
    nu, mu_t = ca.SX.sym("nu", 3, N - 1), ca.SX.sym("mu_t")
    HI = ca.SX.sym("blocks", 5, 5 * N)
    dX = ca.reshape(ca.mtimes(Gi[:, :n], dU) + Gi[:, n], 3, N)
    dUm = ca.reshape(dU, 2, N)
    HN = 2 * (1 + mu) * P
    lam_out = [None] * N
    lam_out[N - 1] = ca.mtimes(HN, dX[:, N - 1]) + (1 + mu_t) * gN
    for k in range(N - 1, 0, -1):
        Hz = ca.mtimes(HI[:, 5 * k : 5 * k + 5], ca.vertcat(dX[:, k - 1], dUm[:, k]))
        lam_out[k - 1] = (
            Hz[:3] + 2 * ca.mtimes(Q, Ex[:, k]) + ca.mtimes(Js[:, 5 * k : 5 * k + 3].T, lam_out[k]) + nu[:, k - 1]
        )
    recover = ca.Function(
        "drift_nmpc_recover",
        [Xs, Gi, dU, nu, mu_t, mu, Js, HI, th],
        [d(dX), d(ca.horzcat(*lam_out))],
        ["X", "G", "dU", "nu", "mu_trial", "mu", "jac", "blocks", "theta"],
        ["dX", "lam"],
        _SX_OPTIONS,
    )
    return {"linearize": linearize, "recover": recover, "merit": merit, "step": step, "rollout": rollout}


def _centre_width(nmpc: NMPC) -> tuple[np.ndarray, np.ndarray]:
    """Centre and half-width of Delta X (relative units of the soft rows); ones if the box has no finite width."""
    box = nmpc.state_box
    try:
        return box_centre_width(box)
    except ValueError:  # a hard problem on an unbounded box: the relative term is not used
        return np.zeros(3), np.ones(3)
