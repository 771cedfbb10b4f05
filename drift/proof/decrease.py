"""The function m of the decrease condition in ball arithmetic, and its rigorous bounds on boxes.

The pieces of :func:`drift.proof.certificate.prove_decrease`: :class:`DecreaseFunctions` (m = V(f~(dx, K dx)) - V(dx) +
dx'Q* dx in the coordinates z of dx = V z, with its gradient and Hessian), :func:`taylor_box_bound` (m over a box) and
:func:`origin_cube` (a negative-definite Hessian around the origin).
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg as sla

from .arb import ArbEvaluation, ArbFunction, import_flint, lower_double, upper_double

__all__ = ["DecreaseFunctions", "taylor_box_bound", "origin_cube"]


class DecreaseFunctions:
    """m, its gradient and Hessian in the coordinates z of dx = V z, as :class:`~drift.proof.arb.ArbFunction`.

    ValueError for shapes that do not fit, non-finite entries, a ``P`` (or V'PV) not provably positive definite or
    ``precision`` < 53; TypeError if ``system.casadi_step`` is not a :class:`casadi.Function`;
    :class:`~drift.proof.arb.UnsupportedOperation` if f~ has an operation without an interval rule.

    Parameters
    ----------
    system : TransformedSystem or object
        Has ``casadi_step``, a :class:`casadi.Function` f~(dx[n], du[nu]) -> dx+[n] of (15) that accepts SX.
    terminal : TerminalIngredients or object
        Has ``P`` (n, n), ``K`` (nu, n) and ``Q_star`` (n, n) of (23).
    precision : int (bits), >= 53

    Attributes
    ----------
    n : int
    V : ndarray (n, n)
        Generalized eigenvectors of (Q*, P), used exactly: V'PV ~ I, V'Q*V ~ diagonal.
    P, K, Q_star : ndarray
    point, box : ArbFunction
        z -> (m, grad m) at box centres; z -> (m, lower triangle of the Hessian, row by row) over boxes.
    M_bounds : (float, float)
        Rigorous eigenvalue bounds of M = V'PV (z'Mz = dx'P dx), by Gershgorin discs.
    """

    def __init__(self, system: Any, terminal: Any, precision: int = 53) -> None:
        P = np.asarray(getattr(terminal, "P", None), dtype=float)
        K = np.asarray(getattr(terminal, "K", None), dtype=float)
        Qs = np.asarray(getattr(terminal, "Q_star", None), dtype=float)
        if P.ndim != 2 or P.shape[0] != P.shape[1]:
            raise ValueError(f"terminal.P must be a square matrix, got shape {P.shape}")
        n = P.shape[0]
        if Qs.shape != (n, n) or K.ndim != 2 or K.shape[1] != n:
            raise ValueError(f"terminal.Q_star must be ({n}, {n}) and terminal.K (nu, {n}), got {Qs.shape}, {K.shape}")
        for name, a in (("P", P), ("K", K), ("Q_star", Qs)):
            if not np.all(np.isfinite(a)):
                raise ValueError(f"terminal.{name} must be finite, got {a}")
        if not np.allclose(P, P.T, rtol=1e-12, atol=0.0):
            raise ValueError(f"terminal.P must be symmetric, got {P}")
        if np.min(np.linalg.eigvalsh(0.5 * (P + P.T))) <= 0:
            raise ValueError(f"terminal.P must be positive definite, got {P}")
        f = getattr(system, "casadi_step", None)
        if not isinstance(f, ca.Function):
            raise TypeError(f"system.casadi_step must be a casadi.Function f~(dx, du) -> dx+, got {f!r}")
        if not f.is_a("SXFunction"):
            f = f.expand()  # an MX function, inlined into SX operations
        if f.n_in() != 2 or f.nnz_in(0) != n or f.nnz_in(1) != K.shape[0] or f.nnz_out(0) != n:
            raise ValueError(
                f"system.casadi_step must map (dx[{n}], du[{K.shape[0]}]) -> dx+[{n}], got inputs "
                f"{[f.nnz_in(i) for i in range(f.n_in())]} and output {f.nnz_out(0)}"
            )
        _, V = sla.eigh(0.5 * (Qs + Qs.T), 0.5 * (P + P.T))  # V'PV = I, V'Q*V diagonal (up to rounding)
        self.n = n
        self.V = V
        self.P, self.K, self.Q_star = P, K, Qs
        z = ca.SX.sym("z", n)
        dx = ca.mtimes(ca.DM(V), z)
        xn = f(dx, ca.mtimes(ca.DM(K), dx))
        m = ca.bilin(ca.DM(P), xn, xn) - ca.bilin(ca.DM(P), dx, dx) + ca.bilin(ca.DM(Qs), dx, dx)
        g = ca.gradient(m, z)
        H = ca.hessian(m, z)[0]
        tril = ca.vertcat(*[H[i, j] for i in range(n) for j in range(i + 1)])
        # common subexpressions merged (an exact rewriting): fewer instructions to evaluate
        self.point = ArbFunction(ca.Function("m_grad", [z], ca.cse([m, g]), ["z"], ["m", "g"]), precision)
        self.box = ArbFunction(ca.Function("m_hess", [z], ca.cse([m, tril]), ["z"], ["m", "H"]), precision)
        self.precision = int(precision)
        self.M_bounds = self._gershgorin_M()

    def _gershgorin_M(self) -> tuple[float, float]:
        arb = import_flint().arb
        flint = import_flint()
        n = self.n
        with flint.ctx.workprec(self.precision):
            V = [[arb(float(v)) for v in row] for row in self.V]
            P = [[arb(float(v)) for v in row] for row in self.P]
            PV = [[sum((P[i][k] * V[k][j] for k in range(n)), arb(0)) for j in range(n)] for i in range(n)]
            VPV = [[sum((V[k][i] * PV[k][j] for k in range(n)), arb(0)) for j in range(n)] for i in range(n)]
            M = [[(VPV[i][j] + VPV[j][i]) / 2 for j in range(n)] for i in range(n)]  # z'Mz = dx'P dx
            lows, highs = [], []
            for i in range(n):
                off = sum((M[i][j].abs_upper() for j in range(n) if j != i), arb(0))
                lows.append(lower_double(M[i][i] - off))
                highs.append(upper_double(M[i][i] + off))
        lo, hi = min(lows), max(highs)
        if not lo > 0:
            raise ValueError(f"V'PV is not provably positive definite (Gershgorin lower bound {lo}); P = {self.P}")
        return lo, hi

    def hessian(self, ev: ArbEvaluation, k: int) -> list[list[Any]]:
        """The symmetric (n, n) Hessian enclosure of m over box ``k`` of ``ev``, a result of ``self.box.evaluate``.

        Parameters
        ----------
        ev : ArbEvaluation
        k : int
        """
        tri = [row[0] for row in ev.dense(1, k)]
        H: list[list[Any]] = [[None] * self.n for _ in range(self.n)]
        q = 0
        for i in range(self.n):
            for j in range(i + 1):
                H[i][j] = H[j][i] = tri[q]
                q += 1
        return H

    def level_ball(self, z: np.ndarray) -> Any:
        """Ball enclosing dx'P dx at dx = V z, exactly for the doubles V, P and z.

        Parameters
        ----------
        z : ndarray (n,)
        """
        flint = import_flint()
        arb = flint.arb
        n = self.n
        with flint.ctx.workprec(self.precision):
            zb = [arb(float(v)) for v in z]
            dx = [sum((arb(float(self.V[i, j])) * zb[j] for j in range(n)), arb(0)) for i in range(n)]
            return sum((arb(float(self.P[i, j])) * dx[i] * dx[j] for i in range(n) for j in range(n)), arb(0))


# ---------------------------------------------------------------------------- the bound on one box
def _choose_mu(m: Any, g: list, H: list, c: np.ndarray, r: np.ndarray, R2: float) -> float:
    """Multiplier mu >= 0 of the ball constraint about minimizing a float estimate of :func:`taylor_box_bound`."""
    n = len(g)
    gm = [float(v.mid()) for v in g]
    gr = [float(v.rad()) for v in g]
    d = [float(H[i][i].upper()) for i in range(n)]
    off = sum(float(H[i][j].abs_upper()) * r[i] * r[j] for i in range(n) for j in range(i))
    cl, rl = c.tolist(), r.tolist()
    cc = sum(v * v for v in cl)
    if cc == 0.0 or not (all(map(math.isfinite, d)) and math.isfinite(off)):
        return 0.0
    mu0 = sum(a * b for a, b in zip(gm, cl)) / (2 * cc)
    if mu0 <= 0.0:
        return 0.0
    base = float(m.mid()) + off

    def f(mu: float) -> float:
        total = base + mu * (R2 - cc)
        for gi, ri, ci, ra, di in zip(gm, gr, cl, rl, d):
            G = abs(gi - 2 * mu * ci) + ri
            dd = di - 2 * mu
            t = min(ra, G / -dd) if dd < 0 else ra
            total += G * t + 0.5 * dd * t * t
        return total

    a, b = 0.0, 2.0 * mu0
    for _ in range(24):
        x1, x2 = b - 0.618 * (b - a), a + 0.618 * (b - a)
        if f(x1) <= f(x2):
            b = x2
        else:
            a = x1
    mu = 0.5 * (a + b)
    return mu if f(mu) < f(0.0) else 0.0


def taylor_box_bound(m: Any, g: list, H: list, c: np.ndarray, r: np.ndarray, R2: float) -> tuple[Any, np.ndarray]:
    """Upper bound of m over the box c +- r intersected with the ball |z|^2 <= R2, and each coordinate's share.

    For mu >= 0, m(c + h) <= m(c) + g.h + h'Hh / 2 + mu (R2 - |c + h|^2) on the intersection, bounded coordinate by
    coordinate: the diagonal and the gradient exactly (a concave term where H_ii - 2 mu < 0), the off-diagonal terms by
    r_i r_j max|H_ij|. Valid only if m is C^2 on the box (:attr:`~drift.proof.arb.ArbEvaluation.regular`) and ``H``
    encloses its Hessian there. The bound is nan, and the shares inf, when not finite.

    Parameters
    ----------
    m, g : flint.arb, list of flint.arb
        Enclosures of m(c) and grad m(c).
    H : list of lists of flint.arb
        (n, n) enclosure of the Hessian over the box.
    c, r : ndarray (n,)
        Centre and half-widths of the box.
    R2 : float
        Squared radius of a ball containing the set.
    """
    arb = import_flint().arb
    n = len(g)
    mu_f = _choose_mu(m, g, H, c, r, R2)
    mu = arb(mu_f)
    cs = [arb(float(v)) for v in c]
    rs = [arb(float(v)) for v in r]
    u = m.upper()
    if mu_f > 0:
        u += mu * (arb(R2) - sum((v * v for v in cs), arb(0)))
    contrib = np.zeros(n)
    for i in range(n):
        ri = rs[i]
        G = (g[i] - 2 * mu * cs[i]).abs_upper()
        d = H[i][i].upper() - 2 * mu
        if d < 0:  # concave in h_i: max_{0 <= t <= r} G t + d t^2 / 2
            phi = G * ri + d * ri * ri / 2 if G >= -d * ri else G * G / (-2 * d)
        elif d >= 0:
            phi = G * ri + d * ri * ri / 2
        else:  # not finite
            return arb("nan"), np.full(n, np.inf)
        u += phi
        contrib[i] += float(phi.mid())
        for j in range(i):
            t = ri * rs[j] * H[i][j].abs_upper()
            u += t
            share = 0.5 * float(t.mid())
            contrib[i] += share
            contrib[j] += share
    return u.upper(), contrib


def origin_cube(functions: DecreaseFunctions, R: float, max_halvings: int) -> tuple[float, Any] | None:
    """The cube [-rho, rho]^n, rho = R / 2^k, on which the Hessian of m is proved <= -tau I, as (rho, tau), or None.

    The smallest k = 1, ..., ``max_halvings`` at which every branch is decided on the cube and every Gershgorin disc of
    the enclosed Hessian lies left of -tau < 0.

    Parameters
    ----------
    functions : DecreaseFunctions
    R : float
        Twice the half-width of the first cube tried, > 0.
    max_halvings : int, the largest k, >= 1
    """
    fn, k_max = functions, max_halvings
    n = fn.n
    rhos = [math.ldexp(R, -k) for k in range(1, k_max + 1)]
    ev = fn.box.evaluate([np.zeros((k_max, n))], [np.outer(rhos, np.ones(n))])
    arb = import_flint().arb
    for k, rho in enumerate(rhos):
        if not ev.regular[k]:
            continue
        H = fn.hessian(ev, k)
        rows = [H[i][i].upper() + sum((H[i][j].abs_upper() for j in range(n) if j != i), arb(0)) for i in range(n)]
        worst = rows[0]
        for v in rows[1:]:
            worst = worst.max(v)
        if worst < 0:
            return rho, -worst
    return None
