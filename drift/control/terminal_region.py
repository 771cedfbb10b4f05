"""The terminal region Omega = {dx : dx'P dx <= alpha} of (24): the decrease condition, sampled.

The paper gives alpha = 13 433 without a derivation.  :func:`estimate_alpha` estimates alpha from the three
conditions the theory requires:

1. Omega inside the symmetric state set Delta X of (38b)  -> alpha_X (closed form,
   :func:`drift.control.terminal.alpha_state_set`);
2. K Omega inside the symmetric input set Delta U of (38a) -> alpha_U (closed form,
   :func:`drift.control.terminal.alpha_input_set`);
3. the decrease condition of the quasi-infinite-horizon scheme (Chen and
   Allgoewer, discrete time) for the *nonlinear* map (15) under dU = K dx:
   V(f~(dx, K dx)) - V(dx) <= -dx'Q* dx on Omega, V(dx) = dx'P dx
   -> alpha_dec (seeded sampling plus local maximization, bisection).

alpha = min(alpha_X, alpha_U, alpha_dec).  :func:`check_alpha` verifies the three conditions for any alpha.
Condition 3 is checked here on samples and by a local search: evidence, not a proof.  The proof is
:func:`drift.control.certificate.certify_alpha`, which starts from this estimate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from ..errors import DomainError
from ..vehicle.constraints import Box
from ..vehicle.transformed import TransformedSystem
from .terminal import TerminalIngredients, alpha_input_set, alpha_state_set

__all__ = [
    "decrease_margin",
    "DecreaseCheck",
    "worst_decrease",
    "AlphaEstimate",
    "estimate_alpha",
    "ConditionCheck",
    "check_alpha",
    "sample_ellipsoid",
]


def decrease_margin(system: TransformedSystem, ti: TerminalIngredients, dx: np.ndarray) -> np.ndarray:
    """m(dx) = V(f~(dx, K dx)) - V(dx) + dx'Q* dx; the decrease condition is m <= 0.

    Vectorized over leading axes of ``dx`` (..., 3).  Points whose successor
    leaves the model's domain (v_x <= 0, non-finite) get m = +inf.

    Parameters
    ----------
    system : TransformedSystem
        The map f~ of (15).
    ti : TerminalIngredients
        Terminal gain K, penalty P (V(dx) = dx'P dx) and Q* = Q + K'RK (23).
    dx : array_like (..., 3)
        State deviations (m/s, rad/s, m/s).

    Returns
    -------
    ndarray (...)
        m(dx) of each point; +inf where the model raises :class:`~drift.errors.DomainError`.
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


def sample_ellipsoid(
    P: np.ndarray, alpha: float, n: int, rng: np.random.Generator, surface_fraction: float = 0.5
) -> np.ndarray:
    """Random points of {dx'P dx <= alpha}: a fraction on the surface, the rest at uniform levels.

    Points are sqrt(alpha) r L^-T s with s uniform on the unit sphere,
    P = L L', and r = 1 (surface) or r^2 uniform in (0, 1] (levels).

    Parameters
    ----------
    P : ndarray (3, 3)
        Symmetric positive-definite matrix of the ellipsoid, e.g. the terminal penalty (23).
    alpha : float
        Level of the ellipsoid, as in Omega (24).
    n : int
        Number of points.
    rng : numpy.random.Generator
        Source of the random numbers.
    surface_fraction : float
        Fraction of the points on the surface dx'P dx = alpha (their number is rounded to an integer);
        the first ones returned.  Default: 0.5.

    Returns
    -------
    ndarray (n, 3)
        The points, state deviations (m/s, rad/s, m/s): the surface ones first, then the others.

    Raises
    ------
    numpy.linalg.LinAlgError
        ``P`` is not positive definite (its Cholesky factorization fails).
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


def worst_decrease(
    system: TransformedSystem,
    ti: TerminalIngredients,
    alpha: float,
    n_samples: int = 4000,
    seed: int = 0,
    n_starts: int = 4,
) -> DecreaseCheck:
    """Largest decrease margin m on Omega_alpha: seeded samples, then SLSQP from the worst ones.

    Samples and the local search rank points by the relative margin
    m(dx) / (dx'Q* dx) (the sign is that of m; near the origin it tends to
    -(kappa - 1)); the local search maximizes it over dx = sqrt(alpha) L^-T y,
    |y| <= 1.  The result is the worst point found, not a proven maximum.

    Parameters
    ----------
    system : TransformedSystem
        The map f~ of (15).
    ti : TerminalIngredients
        Terminal gain K, penalty P and Q* of (23).
    alpha : float
        Level of Omega_alpha = {dx'P dx <= alpha} (24); must be > 0.
    n_samples : int
        Number of random points of Omega_alpha (:func:`sample_ellipsoid`, half on the surface).
        Default: 4000.
    seed : int
        Seed of :func:`numpy.random.default_rng` for the samples.  Default: 0.
    n_starts : int
        Number of SLSQP local searches, started from the samples with the largest relative margin
        (none if that margin is not finite).  Default: 4.

    Returns
    -------
    DecreaseCheck
        The point of largest relative margin found, m(dx) there (``worst_margin``) and whether it is
        <= 0 (``holds``).

    Raises
    ------
    ValueError
        ``alpha`` is not > 0.
    numpy.linalg.LinAlgError
        ``ti.P`` is not positive definite.
    """
    if not alpha > 0:
        raise ValueError(f"alpha must be > 0, got {alpha!r}")
    rng = np.random.default_rng(seed)
    pts = sample_ellipsoid(ti.P, alpha, n_samples, rng)
    L = np.linalg.cholesky(ti.P)
    T = np.sqrt(alpha) * np.linalg.inv(L.T)  # dx = T y, |y| <= 1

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
            res = minimize(
                objective,
                y0,
                method="SLSQP",
                constraints=[{"type": "ineq", "fun": lambda y: 1.0 - y @ y}],
                options={"maxiter": 60, "ftol": 1e-12, "workers": objective_map},
            )
            y = res.x / max(1.0, np.linalg.norm(res.x))  # keep the point inside the ellipsoid
            if np.linalg.norm(y) < 1e-6:
                continue  # the relative margin is undefined at the origin
            val = float(relative(T @ y))
            if val > best_rel:
                best_rel, best_dx = val, T @ y
    best_m = float(decrease_margin(system, ti, best_dx))
    return DecreaseCheck(
        alpha=float(alpha),
        worst_margin=best_m,
        worst_relative=best_rel,
        worst_dx=np.asarray(best_dx),
        holds=bool(best_m <= 0.0),
        n_samples=n_samples,
        seed=seed,
    )


# ----------------------------------------------------------------- the sampled level
@dataclass(frozen=True)
class AlphaEstimate:
    """Sampled estimate of the level alpha of the terminal region (24) (:func:`estimate_alpha`).

    Attributes
    ----------
    alpha : float
        min(alpha_state, alpha_input, alpha_decrease) (units of dx'P dx).
    alpha_state, alpha_input : float
        Largest levels with Omega in Delta X (38b) and K Omega in Delta U (38a) (closed forms).
    alpha_decrease : float
        Largest level at which the sampled decrease check held, from a bisection to relative accuracy
        ``rtol``: an estimate (samples and local search), not a proved level.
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


def estimate_alpha(
    system: TransformedSystem,
    ti: TerminalIngredients,
    state_set: Box | None = None,
    input_set: Box | None = None,
    seed: int = 0,
    n_samples: int = 4000,
    rtol: float = 1e-3,
    alpha_max: float | None = None,
) -> AlphaEstimate:
    """Sampled estimate of alpha of (24): the smallest of the three levels of the module docstring.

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
        Seed of the samples of every bisection step.  Default: 0.
    n_samples : int
        Samples per level (:func:`worst_decrease`).  Default: 4000.
    rtol : float
        Relative width at which the bisection on alpha_dec stops, in (0, 1).  Default: 1e-3.
    alpha_max : float, optional
        Upper end of the bisection, > 0; default 100 max(alpha_X, alpha_U).

    Returns
    -------
    AlphaEstimate
        alpha = min(alpha_X, alpha_U, alpha_dec) with the three levels and the decrease check at
        alpha_dec, the largest level of the bisection at which the check held.  If the check already
        holds at the upper end of the bisection (``alpha_max`` or its default), alpha_dec is that upper end.

    Raises
    ------
    ValueError
        ``rtol`` outside (0, 1), ``alpha_max`` not > 0, or a set that is not origin-symmetric or has a
        half-width <= 0.
    RuntimeError
        The decrease check fails on every level tried below the upper end (divided by 10 at each try,
        down to about 1e-9 times it).
    numpy.linalg.LinAlgError
        ``ti.P`` is singular or not positive definite.
    """
    if isinstance(rtol, bool) or not isinstance(rtol, (int, float)) or not 0 < rtol < 1:
        raise ValueError(f"rtol must lie in (0, 1), got {rtol!r}")
    X = system.state_set.symmetric() if state_set is None else state_set
    U = system.input_set.symmetric() if input_set is None else input_set
    a_x = alpha_state_set(ti.P, X)
    a_u = alpha_input_set(ti.P, ti.K, U)
    hi = 100.0 * max(a_x, a_u) if alpha_max is None else float(alpha_max)
    if not hi > 0:
        raise ValueError(f"alpha_max must be > 0, got {alpha_max!r}")
    check = lambda a: worst_decrease(system, ti, a, n_samples=n_samples, seed=seed)  # noqa: E731
    c_hi = check(hi)
    if c_hi.holds:
        return AlphaEstimate(min(a_x, a_u, hi), a_x, a_u, hi, c_hi, seed)
    lo = hi
    c_lo = c_hi
    while not c_lo.holds:  # geometric search down for a level that holds
        lo /= 10.0
        if lo < 1e-9 * hi:
            raise RuntimeError(
                f"decrease condition fails on every level down to {lo:.3g}; worst margin {c_lo.worst_margin:.3g}"
            )
        c_lo = check(lo)
    hi = lo * 10.0
    while hi / lo - 1.0 > rtol:
        mid = np.sqrt(lo * hi)
        c_mid = check(mid)
        if c_mid.holds:
            lo, c_lo = mid, c_mid
        else:
            hi = mid
    return AlphaEstimate(float(min(a_x, a_u, lo)), a_x, a_u, float(lo), c_lo, seed)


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


def check_alpha(
    system: TransformedSystem,
    ti: TerminalIngredients,
    alpha: float,
    state_set: Box | None = None,
    input_set: Box | None = None,
    seed: int = 1,
    n_samples: int = 20000,
) -> ConditionCheck:
    """Verify the three conditions for ``alpha``: closed forms, then samples and local search.

    The set conditions use the exact support functions (as in
    :func:`alpha_state_set`) with a relative slack of 1e-9 for rounding;
    the sampled violations are reported beside them.  The decrease condition
    is checked on samples and by a local search (:func:`worst_decrease`), not proved.

    Parameters
    ----------
    system : TransformedSystem
        The map f~ of (15) whose reference is the terminal equilibrium.
    ti : TerminalIngredients
        Terminal gain K, penalty P and Q* of (23), from :func:`~drift.control.terminal.lqr_terminal`.
    alpha : float
        Level of Omega (24) to check; must be > 0.
    state_set, input_set : Box, optional
        Origin-symmetric sets (38b) (m/s, rad/s, m/s) and (38a) (N); default
        ``system.state_set.symmetric()`` and ``system.input_set.symmetric()``.
    seed : int
        Seed of the samples of the set violations; the decrease check uses ``seed + 1``.  Default: 1.
    n_samples : int
        Number of samples of Omega, for the set violations and for the decrease check.  Default: 20000.

    Returns
    -------
    ConditionCheck
        The three conditions, the sampled set violations and the worst decrease margin found.

    Raises
    ------
    ValueError
        ``alpha`` is not > 0, or a set is not origin-symmetric or has a half-width <= 0.
    numpy.linalg.LinAlgError
        ``ti.P`` is not positive definite.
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
        decrease=dec.holds,
        state_violation=sv,
        input_violation=uv,
        decrease_check=dec,
    )
