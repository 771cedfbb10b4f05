"""Terminal ingredients of the quasi-infinite-horizon NMPC, Section 3.1, eqs. (21)-(24), (38)-(41).

* :func:`lqr_terminal` computes the LQR terminal controller dU = K dx of the
  linearization (21)-(22) (paper sign convention, gain (40)), the matrix
  Q* = Q + K'RK and the terminal penalty P of the Lyapunov equation (23).
* :func:`certify_alpha` computes the level alpha of the terminal region
  Omega = {dx : dx'P dx <= alpha} (24) from the three conditions the theory
  requires (the paper gives alpha = 13 433 without a derivation):

  1. Omega inside the symmetric state set Delta X of (38b)  -> alpha_X (closed form);
  2. K Omega inside the symmetric input set Delta U of (38a) -> alpha_U (closed form);
  3. the decrease condition of the quasi-infinite-horizon scheme (Chen and
     Allgoewer, discrete time) for the *nonlinear* map (15) under dU = K dx:
     V(f~(dx, K dx)) - V(dx) <= -dx'Q* dx on Omega, V(dx) = dx'P dx
     -> alpha_dec (seeded sampling plus local maximization, bisection).

  alpha_certified = min(alpha_X, alpha_U, alpha_dec).
  :func:`check_alpha` verifies the three conditions for any alpha.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.optimize import minimize

from .constraints import Box
from .model import DomainError
from .transformed import TransformedSystem

__all__ = [
    "TerminalIngredients",
    "lqr_terminal",
    "alpha_state_set",
    "alpha_input_set",
    "decrease_margin",
    "DecreaseCheck",
    "worst_decrease",
    "AlphaCertificate",
    "certify_alpha",
    "ConditionCheck",
    "check_alpha",
    "sample_ellipsoid",
]


def _require_spd(name: str, M: np.ndarray, n: int) -> np.ndarray:
    M = np.asarray(M, dtype=float)
    if M.shape != (n, n):
        raise ValueError(f"{name} must be {n}x{n}, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError(f"{name} has non-finite entries: {M}")
    if not np.allclose(M, M.T, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(M).max())):
        raise ValueError(f"{name} must be symmetric, got {M}")
    lam = np.linalg.eigvalsh(M)
    if lam[0] <= 0:
        raise ValueError(f"{name} must be positive definite; its smallest eigenvalue is {lam[0]:.6g}")
    return M


@dataclass(frozen=True)
class TerminalIngredients:
    """Terminal controller, penalty and checks of Section 3.1.

    Attributes
    ----------
    K : ndarray (2, 3)
        Terminal LQR gain in the paper's sign, dU = K dx, eq. (40) (N s/m, N s/rad).
    P : ndarray (3, 3)
        Terminal penalty matrix, solution of (23), eq. (41).
    Q, R : ndarray
        Weights of (19b), eq. (39).
    Q_star : ndarray (3, 3)
        Q* = Q + K'RK.
    kappa : float
        Constant kappa > 1 of (23).
    A_k : ndarray (3, 3)
        Closed-loop matrix A^ + B^ K.
    A_hat, B_hat : ndarray
        Linearization (22).
    controllable : bool
        rank [B^, A^B^, A^2 B^] = 3.
    A_hat_unstable : bool
        A^ has an eigenvalue outside the unit circle.
    riccati_residual, lyapunov_residual : float
        Relative residuals (Frobenius norm) of the DARE and of (23).
    """

    K: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    Q_star: np.ndarray
    kappa: float
    A_k: np.ndarray
    A_hat: np.ndarray
    B_hat: np.ndarray
    controllable: bool
    A_hat_unstable: bool
    riccati_residual: float
    lyapunov_residual: float

    def V(self, dx: np.ndarray) -> np.ndarray:
        """Terminal penalty V(dx) = dx' P dx of (19c), vectorized over leading axes."""
        dx = np.asarray(dx, dtype=float)
        return np.einsum("...i,ij,...j->...", dx, self.P, dx)

    def feedback(self, dx: np.ndarray) -> np.ndarray:
        """Terminal control dU = K dx (N), vectorized over leading axes."""
        return np.asarray(dx, dtype=float) @ self.K.T


def lqr_terminal(A_hat: np.ndarray, B_hat: np.ndarray, Q: np.ndarray, R: np.ndarray,
                 kappa: float = 1.02) -> TerminalIngredients:
    """LQR terminal gain and terminal penalty, eqs. (21)-(23).

    Parameters
    ----------
    A_hat : ndarray (3, 3)
        State Jacobian of (15) at the origin, eq. (22).
    B_hat : ndarray (3, 2)
        Input Jacobian of (15) at the origin, eq. (22) ((m/s)/N per step).
    Q, R : ndarray (3, 3), (2, 2)
        Symmetric positive-definite weights of (19b), e.g. (39).
    kappa : float
        Constant of (23); must be > 1.

    Returns
    -------
    TerminalIngredients
        K in the paper's sign (python-control's ``dlqr`` returns -K).

    Raises
    ------
    ValueError
        Bad shapes, non-PD weights, kappa <= 1, an uncontrollable pair or a
        closed loop A^ + B^K that is not Schur stable.
    """
    A = np.asarray(A_hat, dtype=float)
    B = np.asarray(B_hat, dtype=float)
    if A.shape != (3, 3) or B.shape != (3, 2):
        raise ValueError(f"A_hat must be 3x3 and B_hat 3x2, got {A.shape} and {B.shape}")
    Q = _require_spd("Q", Q, 3)
    R = _require_spd("R", R, 2)
    if not (np.isfinite(kappa) and kappa > 1):
        raise ValueError(f"kappa must be > 1 (eq. (23)), got {kappa!r}")
    ctrb = np.hstack([B, A @ B, A @ A @ B])
    controllable = bool(np.linalg.matrix_rank(ctrb) == 3)
    if not controllable:
        raise ValueError(f"(A_hat, B_hat) is not controllable: rank [B AB A^2B] = {np.linalg.matrix_rank(ctrb)} < 3")
    import control  # here, not at module level: importing python-control takes ~1 s

    K_ctrl, S, _ = control.dlqr(A, B, Q, R)
    K = -np.asarray(K_ctrl, dtype=float)
    S = np.asarray(S, dtype=float)
    # DARE residual A'SA - S - A'SB (R + B'SB)^-1 B'SA + Q = 0
    G = R + B.T @ S @ B
    dare = A.T @ S @ A - S - A.T @ S @ B @ np.linalg.solve(G, B.T @ S @ A) + Q
    riccati_residual = float(np.linalg.norm(dare) / np.linalg.norm(S))
    A_k = A + B @ K
    rho = float(np.max(np.abs(np.linalg.eigvals(A_k))))
    if rho >= 1:
        raise ValueError(f"A_hat + B_hat K is not Schur stable (spectral radius {rho:.6g})")
    Q_star = Q + K.T @ R @ K
    # solve_discrete_lyapunov(a, q) solves a X a' - X + q = 0; with a = A_k' this is (23).
    P = sla.solve_discrete_lyapunov(A_k.T, kappa * Q_star)
    P = 0.5 * (P + P.T)
    lyap = A_k.T @ P @ A_k - P + kappa * Q_star
    lyapunov_residual = float(np.linalg.norm(lyap) / np.linalg.norm(P))
    _require_spd("P (solution of (23))", P, 3)
    return TerminalIngredients(
        K=K, P=P, Q=Q, R=R, Q_star=Q_star, kappa=float(kappa), A_k=A_k, A_hat=A, B_hat=B,
        controllable=controllable,
        A_hat_unstable=bool(np.max(np.abs(np.linalg.eigvals(A))) > 1.0),
        riccati_residual=riccati_residual, lyapunov_residual=lyapunov_residual,
    )


# ----------------------------------------------------------- closed-form levels
def alpha_state_set(P: np.ndarray, box: Box) -> float:
    """Largest alpha with {dx'P dx <= alpha} inside the symmetric box (38b).

    max over the ellipsoid of |e_i' dx| is sqrt(alpha e_i' P^-1 e_i), so
    alpha_X = min_i b_i^2 / (P^-1)_ii.
    """
    b = _half_widths(box)
    Pinv = np.linalg.inv(np.asarray(P, dtype=float))
    return float(np.min(b**2 / np.diag(Pinv)))


def alpha_input_set(P: np.ndarray, K: np.ndarray, box: Box) -> float:
    """Largest alpha with K {dx'P dx <= alpha} inside the symmetric box (38a).

    alpha_U = min_j b_j^2 / (K_j P^-1 K_j').
    """
    b = _half_widths(box)
    K = np.asarray(K, dtype=float)
    Pinv = np.linalg.inv(np.asarray(P, dtype=float))
    return float(np.min(b**2 / np.einsum("ji,ik,jk->j", K, Pinv, K)))


def _half_widths(box: Box) -> np.ndarray:
    if not np.allclose(-box.lb, box.ub):
        raise ValueError(f"box must be origin-symmetric (use Box.symmetric(), eq. (38)), got {box}")
    if np.any(box.ub <= 0):
        raise ValueError(f"box must have positive half-widths, got {box.ub}")
    return box.ub


# ----------------------------------------------------------- decrease condition
def decrease_margin(system: TransformedSystem, ti: TerminalIngredients, dx: np.ndarray) -> np.ndarray:
    """m(dx) = V(f~(dx, K dx)) - V(dx) + dx'Q* dx; the decrease condition is m <= 0.

    Vectorized over leading axes of ``dx`` (..., 3).  Points whose successor
    leaves the model's domain (v_x <= 0, non-finite) get m = +inf.
    """
    dx = np.asarray(dx, dtype=float)
    q = np.einsum("...i,ij,...j->...", dx, ti.Q_star, dx)
    try:
        return ti.V(system.step(dx, ti.feedback(dx))) - ti.V(dx) + q
    except DomainError:
        pass
    flat = dx.reshape(-1, 3)
    out = np.full(len(flat), np.inf)
    for j, row in enumerate(flat):  # slow path: find the points outside the domain
        try:
            out[j] = ti.V(system.step(row, ti.feedback(row))) - ti.V(row) + row @ ti.Q_star @ row
        except DomainError:
            pass
    return out.reshape(dx.shape[:-1])


def _rowwise_margin(system: TransformedSystem, ti: TerminalIngredients, dx: np.ndarray) -> np.ndarray:
    """:func:`decrease_margin` of a stack of points (k, 3), each row bitwise equal to its own evaluation."""
    q = np.einsum("...i,ij,...j->...", dx, ti.Q_star, dx)
    du = np.array([ti.feedback(row) for row in dx])
    try:
        return ti.V(system.step(dx, du)) - ti.V(dx) + q
    except DomainError:
        return np.array([decrease_margin(system, ti, row) for row in dx])


def sample_ellipsoid(P: np.ndarray, alpha: float, n: int, rng: np.random.Generator,
                     surface_fraction: float = 0.5) -> np.ndarray:
    """Random points of {dx'P dx <= alpha}: a fraction on the surface, the rest at uniform levels.

    Points are sqrt(alpha) r L^-T s with s uniform on the unit sphere,
    P = L L', and r = 1 (surface) or r^2 uniform in (0, 1] (levels).
    """
    s = rng.standard_normal((n, 3))
    s /= np.linalg.norm(s, axis=1, keepdims=True)
    n_surf = int(round(surface_fraction * n))
    r = np.ones(n)
    r[n_surf:] = np.sqrt(rng.uniform(0.0, 1.0, n - n_surf))
    L = np.linalg.cholesky(np.asarray(P, dtype=float))
    return np.sqrt(alpha) * r[:, None] * np.linalg.solve(L.T, s.T).T


@dataclass(frozen=True)
class DecreaseCheck:
    """Worst case of the decrease condition on one ellipsoid level.

    Attributes
    ----------
    alpha : float
        Level checked.
    worst_margin : float
        m(dx) at the worst point found (<= 0 means the condition holds at every
        point tried).
    worst_relative : float
        Largest relative margin m / dx'Q* dx found, attained at ``worst_dx``
        (-(kappa - 1) near the origin); same sign as ``worst_margin``.
    worst_dx : ndarray (3,)
        Where it was found.
    holds : bool
        worst_margin <= 0.
    n_samples, seed : int
        Sampling effort and seed.
    """

    alpha: float
    worst_margin: float
    worst_relative: float
    worst_dx: np.ndarray
    holds: bool
    n_samples: int
    seed: int


def worst_decrease(system: TransformedSystem, ti: TerminalIngredients, alpha: float, n_samples: int = 4000,
                   seed: int = 0, n_starts: int = 4) -> DecreaseCheck:
    """Largest decrease margin m on Omega_alpha: seeded samples, then SLSQP from the worst ones.

    Samples and the local search rank points by the relative margin
    m(dx) / (dx'Q* dx) (the sign is that of m; near the origin it tends to
    -(kappa - 1)); the local search maximizes it over dx = sqrt(alpha) L^-T y,
    |y| <= 1.
    """
    if not alpha > 0:
        raise ValueError(f"alpha must be > 0, got {alpha!r}")
    rng = np.random.default_rng(seed)
    pts = sample_ellipsoid(ti.P, alpha, n_samples, rng)
    L = np.linalg.cholesky(ti.P)
    T = np.sqrt(alpha) * np.linalg.inv(L.T)   # dx = T y, |y| <= 1

    def relative(dx: np.ndarray, margin=decrease_margin) -> np.ndarray:
        # m / (dx'Q*dx): bounded near the origin (-> -(kappa - 1)), unlike m itself (-> 0).
        q = np.einsum("...i,ij,...j->...", dx, ti.Q_star, dx)
        tiny = q <= 1e-12 * alpha
        out = margin(system, ti, dx) / np.where(tiny, 1.0, q)
        return np.where(tiny, -(ti.kappa - 1.0), out)  # the linear limit at the origin

    def objective(y: np.ndarray) -> float:
        return -float(np.nan_to_num(relative(T @ y), posinf=1e6))

    def objective_map(_, ys) -> list[np.ndarray]:
        # SLSQP's finite-difference points, evaluated in one vectorized call; the
        # products T y and K dx are taken row by row, so each value is bitwise
        # objective(y) (a matrix product of a stack rounds differently).
        dxs = np.array([T @ y for y in ys])
        vals = np.nan_to_num(relative(dxs, _rowwise_margin), posinf=1e6)
        return [np.atleast_1d(-float(v)) for v in vals]

    rel = relative(pts)
    i_best = int(np.argmax(rel))
    best_rel, best_dx = float(rel[i_best]), pts[i_best]
    if np.isfinite(best_rel):
        for i in np.argsort(rel)[::-1][:n_starts]:
            y0 = np.linalg.solve(T, pts[i])
            res = minimize(objective, y0, method="SLSQP", constraints=[{"type": "ineq", "fun": lambda y: 1.0 - y @ y}],
                           options={"maxiter": 60, "ftol": 1e-12, "workers": objective_map})
            y = res.x / max(1.0, np.linalg.norm(res.x))  # keep the point inside the ellipsoid
            if np.linalg.norm(y) < 1e-6:
                continue  # the relative margin is undefined at the origin
            val = float(relative(T @ y))
            if val > best_rel:
                best_rel, best_dx = val, T @ y
    best_m = float(decrease_margin(system, ti, best_dx))
    return DecreaseCheck(alpha=float(alpha), worst_margin=best_m, worst_relative=best_rel, worst_dx=np.asarray(best_dx),
                         holds=bool(best_m <= 0.0), n_samples=n_samples, seed=seed)


# ----------------------------------------------------------------- certification
@dataclass(frozen=True)
class AlphaCertificate:
    """Certified level alpha of the terminal region (24).

    Attributes
    ----------
    alpha : float
        min(alpha_state, alpha_input, alpha_decrease).
    alpha_state, alpha_input, alpha_decrease : float
        Largest level for each condition (the decrease one from bisection,
        to relative accuracy ``rtol``).
    decrease : DecreaseCheck
        Decrease check at ``alpha_decrease``.
    seed : int
        Seed of the samples.
    """

    alpha: float
    alpha_state: float
    alpha_input: float
    alpha_decrease: float
    decrease: DecreaseCheck
    seed: int

    def components(self) -> dict[str, float]:
        """``{"state_set", "input_set", "decrease"}`` as recorded in results.json."""
        return {"state_set": self.alpha_state, "input_set": self.alpha_input, "decrease": self.alpha_decrease}


def certify_alpha(system: TransformedSystem, ti: TerminalIngredients, state_set: Box | None = None,
                  input_set: Box | None = None, seed: int = 0, n_samples: int = 4000, rtol: float = 1e-3,
                  alpha_max: float | None = None, backoff: float = 0.98) -> AlphaCertificate:
    """Certified alpha of (24): the smallest of the three levels of the module docstring.

    Parameters
    ----------
    system : TransformedSystem
        The map f~ of (15) whose reference is the terminal equilibrium.
    ti : TerminalIngredients
        From :func:`lqr_terminal`.
    state_set, input_set : Box, optional
        Symmetric sets (38b), (38a); default ``system.state_set.symmetric()``
        and ``system.input_set.symmetric()``.
    seed : int
        Seed of the samples of every bisection step.
    n_samples : int
        Samples per level.
    rtol : float
        Relative width at which the bisection on alpha_dec stops.
    alpha_max : float, optional
        Upper end of the bisection; default 100 max(alpha_X, alpha_U).
    backoff : float
        alpha_dec is ``backoff`` times the largest level that passed the
        bisection: at that level the worst margin found is ~0 (relative
        -3e-6 for the paper's case), so points the samples missed could
        violate it; 0.98 leaves a clear negative margin that fresh samples
        confirm (tests/test_terminal.py).
    """
    if not 0.5 <= backoff <= 1.0:
        raise ValueError(f"backoff must lie in [0.5, 1], got {backoff!r}")
    X = system.state_set.symmetric() if state_set is None else state_set
    U = system.input_set.symmetric() if input_set is None else input_set
    a_x = alpha_state_set(ti.P, X)
    a_u = alpha_input_set(ti.P, ti.K, U)
    hi = 100.0 * max(a_x, a_u) if alpha_max is None else float(alpha_max)
    check = lambda a: worst_decrease(system, ti, a, n_samples=n_samples, seed=seed)  # noqa: E731
    c_hi = check(hi)
    if c_hi.holds:
        return AlphaCertificate(min(a_x, a_u, hi), a_x, a_u, hi, c_hi, seed)
    lo = hi
    c_lo = c_hi
    while not c_lo.holds:  # geometric search down for a level that holds
        lo /= 10.0
        if lo < 1e-9 * hi:
            raise RuntimeError(f"decrease condition fails on every level down to {lo:.3g}; "
                               f"worst margin {c_lo.worst_margin:.3g}")
        c_lo = check(lo)
    hi = lo * 10.0
    while hi / lo - 1.0 > rtol:
        mid = np.sqrt(lo * hi)
        c_mid = check(mid)
        if c_mid.holds:
            lo, c_lo = mid, c_mid
        else:
            hi = mid
    a_dec = backoff * lo
    c_dec = check(a_dec)
    if not c_dec.holds:
        raise RuntimeError(f"decrease condition fails at the backed-off level {a_dec:.6g}: "
                           f"worst margin {c_dec.worst_margin:.3g}")
    return AlphaCertificate(float(min(a_x, a_u, a_dec)), a_x, a_u, float(a_dec), c_dec, seed)


@dataclass(frozen=True)
class ConditionCheck:
    """Which conditions of (24) a given alpha satisfies.

    Attributes
    ----------
    alpha : float
        Level checked.
    state_set, input_set, decrease : bool
        Omega in Delta X (38b); K Omega in Delta U (38a); decrease condition.
    state_violation, input_violation : float
        Largest box violation by sampled points of Omega and K Omega (m/s, rad/s; N).
    decrease_check : DecreaseCheck
        Worst decrease margin found.
    """

    alpha: float
    state_set: bool
    input_set: bool
    decrease: bool
    state_violation: float
    input_violation: float
    decrease_check: DecreaseCheck

    def as_dict(self) -> dict[str, bool]:
        """``{"state_set", "input_set", "decrease"}`` as recorded in results.json."""
        return {"state_set": self.state_set, "input_set": self.input_set, "decrease": self.decrease}


def check_alpha(system: TransformedSystem, ti: TerminalIngredients, alpha: float, state_set: Box | None = None,
                input_set: Box | None = None, seed: int = 1, n_samples: int = 20000) -> ConditionCheck:
    """Verify the three conditions for ``alpha``: closed forms, then samples and local search.

    The set conditions use the exact support functions (as in
    :func:`alpha_state_set`) with a relative slack of 1e-9 for rounding;
    the sampled violations are reported beside them.
    """
    X = system.state_set.symmetric() if state_set is None else state_set
    U = system.input_set.symmetric() if input_set is None else input_set
    rng = np.random.default_rng(seed)
    pts = sample_ellipsoid(ti.P, alpha, n_samples, rng)
    sv = float(np.max(X.violation(pts)))
    uv = float(np.max(U.violation(ti.feedback(pts))))
    dec = worst_decrease(system, ti, alpha, n_samples=n_samples, seed=seed + 1)
    rel = 1.0 + 1e-9  # rounding slack of the closed forms only
    return ConditionCheck(
        alpha=float(alpha),
        state_set=bool(alpha <= rel * alpha_state_set(ti.P, X)),
        input_set=bool(alpha <= rel * alpha_input_set(ti.P, ti.K, U)),
        decrease=dec.holds, state_violation=sv, input_violation=uv, decrease_check=dec,
    )
