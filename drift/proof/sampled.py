"""The terminal region Omega = {dx : dx'P dx <= alpha} of (24), estimated on samples.

The paper gives alpha = 13 433 without a derivation. :func:`estimate_alpha` takes alpha = min(alpha_X, alpha_U,
alpha_dec) of the three conditions of the quasi-infinite-horizon scheme (Chen and Allgoewer, discrete time): Omega in
Delta X (38b) and K Omega in Delta U (38a) in closed form (:mod:`drift.control.terminal`), and the decrease condition
V(f~(dx, K dx)) - V(dx) <= -dx'Q* dx on Omega by seeded samples, local maximization and bisection: evidence, not a
proof (:func:`drift.proof.certificate.certify_alpha` proves one). :func:`check_alpha` checks the three at any alpha.

Throughout, ``system`` is the map f~ (15) around the terminal equilibrium (a
:class:`~drift.vehicle.transformed.TransformedSystem`, or a :class:`~drift.proof.models.ModelMap` such as the NMPC's
prediction, :func:`~drift.proof.models.prediction_system`), ``ti`` its terminal ingredients K, P and
Q* = Q + K'RK (23), P positive definite (else :class:`numpy.linalg.LinAlgError`), and ``state_set``, ``input_set`` the
origin-symmetric sets (38b), (38a), by default ``system.state_set.symmetric()`` and ``system.input_set.symmetric()``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from ..control.terminal import TerminalIngredients, alpha_input_set, alpha_state_set
from ..errors import DomainError
from ..vehicle.constraints import Box
from ..vehicle.transformed import TransformedSystem
from .models import ModelMap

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


def decrease_margin(system: TransformedSystem | ModelMap, ti: TerminalIngredients, dx: np.ndarray) -> np.ndarray:
    """m(dx) = V(f~(dx, K dx)) - V(dx) + dx'Q* dx of points dx (..., 3) (m/s, rad/s, m/s); the condition is m <= 0.

    Points whose successor leaves the model's domain (:class:`~drift.errors.DomainError`) get m = +inf.

    Parameters
    ----------
    system, ti : TransformedSystem or ModelMap, TerminalIngredients
    dx : array_like (..., 3)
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


def _rowwise_margin(system: TransformedSystem | ModelMap, ti: TerminalIngredients, dx: np.ndarray) -> np.ndarray:
    """:func:`decrease_margin` of a stack (k, 3), each row bitwise equal to its own evaluation."""
    q = np.einsum("...i,ij,...j->...", dx, ti.Q_star, dx)
    du = np.array([ti.feedback(row) for row in dx])
    try:
        return ti.V(system.step(dx, du)) - ti.V(dx) + q
    except DomainError:
        return np.array([decrease_margin(system, ti, row) for row in dx])


def sample_ellipsoid(
    P: np.ndarray, alpha: float, n: int, rng: np.random.Generator, surface_fraction: float = 0.5
) -> np.ndarray:
    """``n`` random points (n, 3) of {dx'P dx <= alpha}: sqrt(alpha) r L^-T s, P = L L', s uniform on the sphere.

    The first round(``surface_fraction`` n) lie on the surface (r = 1), the others at levels r^2 uniform in (0, 1].

    Parameters
    ----------
    P : ndarray (3, 3), symmetric positive definite, e.g. the terminal penalty (23)
    alpha, surface_fraction : float
    n : int
    rng : numpy.random.Generator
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
    """Worst case of the decrease condition found on one level (:func:`worst_decrease`)."""

    alpha: float
    """Level checked."""
    worst_margin: float
    """m(dx) at the worst point found."""
    worst_relative: float
    """Largest relative margin m / dx'Q* dx found, at ``worst_dx`` (tends to -(kappa - 1) at the origin)."""
    worst_dx: np.ndarray
    """Where it was found, (3,)."""
    holds: bool
    """``worst_margin <= 0``."""
    n_samples: int
    """Number of samples."""
    seed: int
    """Seed of the samples."""


def worst_decrease(
    system: TransformedSystem | ModelMap,
    ti: TerminalIngredients,
    alpha: float,
    n_samples: int = 4000,
    seed: int = 0,
    n_starts: int = 4,
) -> DecreaseCheck:
    """Largest relative decrease margin m / dx'Q* dx on Omega_alpha: seeded samples, then SLSQP from the worst.

    The local search maximizes it over dx = sqrt(alpha) L^-T y, |y| <= 1; the result is the worst point found, not a
    proven maximum. Raises :class:`ValueError` if ``alpha`` is not > 0.

    Parameters
    ----------
    system, ti : TransformedSystem or ModelMap, TerminalIngredients
    alpha : float
    n_samples : int
        Points of :func:`sample_ellipsoid`.
    seed : int, of :func:`numpy.random.default_rng`
    n_starts : int
        SLSQP searches, from the samples of largest relative margin (none if it is not finite).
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
    """Sampled estimate of the level alpha of the terminal region (24) (:func:`estimate_alpha`)."""

    alpha: float
    """min(alpha_state, alpha_input, alpha_decrease) (units of dx'P dx)."""
    alpha_state: float
    """Largest level with Omega in Delta X (38b) (closed form)."""
    alpha_input: float
    """Largest level with K Omega in Delta U (38a) (closed form)."""
    alpha_decrease: float
    """Largest level of the bisection at which the sampled decrease check held (an estimate)."""
    decrease: DecreaseCheck
    """The check at ``alpha_decrease``."""
    seed: int
    """Seed of the samples."""

    def components(self) -> dict[str, float]:
        """``{"state_set", "input_set", "decrease"}`` as recorded in results.json."""
        return {"state_set": self.alpha_state, "input_set": self.alpha_input, "decrease": self.alpha_decrease}


def estimate_alpha(
    system: TransformedSystem | ModelMap,
    ti: TerminalIngredients,
    state_set: Box | None = None,
    input_set: Box | None = None,
    seed: int = 0,
    n_samples: int = 4000,
    rtol: float = 1e-3,
    alpha_max: float | None = None,
) -> AlphaEstimate:
    """Sampled estimate of alpha of (24): the smallest of the three levels of the module docstring.

    alpha_dec is bisected down from ``alpha_max`` (itself, if the check holds there). Raises :class:`ValueError` for
    ``rtol`` outside (0, 1), ``alpha_max`` not > 0 or a set that is not origin-symmetric, and :class:`RuntimeError` if
    the check fails down to 1e-9 ``alpha_max``.

    Parameters
    ----------
    system, ti : TransformedSystem or ModelMap, TerminalIngredients
    state_set, input_set : Box, optional
    seed, n_samples : int
        Seed and number of the samples of every level.
    rtol : float
        Relative width at which the bisection stops.
    alpha_max : float, optional
        Upper end of the bisection. Default: 100 max(alpha_X, alpha_U).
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
    """Which conditions of (24) a given alpha satisfies (:func:`check_alpha`)."""

    alpha: float
    """Level checked."""
    state_set: bool
    """Omega in Delta X (38b)."""
    input_set: bool
    """K Omega in Delta U (38a)."""
    decrease: bool
    """The sampled decrease check held."""
    state_violation: float
    """Largest violation of Delta X by sampled points of Omega (m/s, rad/s)."""
    input_violation: float
    """Largest violation of Delta U by K times sampled points of Omega (N)."""
    decrease_check: DecreaseCheck
    """The worst decrease margin found."""

    def as_dict(self) -> dict[str, bool]:
        """``{"state_set", "input_set", "decrease"}`` as recorded in results.json."""
        return {"state_set": self.state_set, "input_set": self.input_set, "decrease": self.decrease}


def check_alpha(
    system: TransformedSystem | ModelMap,
    ti: TerminalIngredients,
    alpha: float,
    state_set: Box | None = None,
    input_set: Box | None = None,
    seed: int = 1,
    n_samples: int = 20000,
) -> ConditionCheck:
    """Check the three conditions of (24) at ``alpha``: closed forms, then samples and a local search.

    The set conditions use the closed forms with a relative slack of 1e-9 for rounding, the sampled violations reported
    beside them; the decrease condition is checked by :func:`worst_decrease`, not proved. Raises :class:`ValueError` if
    ``alpha`` is not > 0 or a set is not origin-symmetric.

    Parameters
    ----------
    system, ti : TransformedSystem or ModelMap, TerminalIngredients
    alpha : float
    state_set, input_set : Box, optional
    seed, n_samples : int
        Seed of the set samples (the decrease check uses ``seed + 1``) and samples of Omega per check.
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
