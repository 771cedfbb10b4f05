"""A computer-assisted proof of the decrease condition on the terminal region Omega_alpha (24), Section 3.1.

The quasi-infinite-horizon scheme needs, for the nonlinear map f~ of (15) under the terminal feedback
dU = K dx (21)-(23), V(dx) = dx'P dx,

    m(dx) = V(f~(dx, K dx)) - V(dx) + dx'Q* dx <= 0   for all dx with dx'P dx <= alpha.

:mod:`drift.control.terminal_region` estimates the largest such alpha by sampling; this module proves the
condition on the whole level set with outward-rounded ball arithmetic (python-flint's ``arb``, through
:class:`~drift.control.arb_function.ArbFunction`), or finds a point where it fails.  The statement proved is
about the exact real-number function that CasADi's expression graph of f~ defines (its constants are the
doubles of the graph, taken exactly), and about the doubles of P, K and Q* as given.

Method (:func:`prove_decrease`):

1. Coordinates.  dx = V z with V'PV ~ I and V'Q*V diagonal (generalized eigenvectors of (Q*, P), so that
   the Hessian of m at the origin, -2(kappa - 1) V'Q*V to first order, is diagonal).  V is a matrix of
   doubles used exactly, and the set covered is exactly Z = {z : z'(V'PV)z <= alpha}: its radius is bounded
   with a rigorous Gershgorin bound of V'PV.
2. Second-order Taylor form on each box B = c +- r of z, intersected with the ball |z|^2 <= R2 that
   contains Z: for every multiplier mu >= 0 and c + h in B and in the ball,
   m(c + h) <= m(c) + mu (R2 - |c|^2) + sum_i phi_i + sum_{i<j} r_i r_j max|H_ij(B)|, with
   phi_i = max_{|h_i| <= r_i} (|g_i - 2 mu c_i| |h_i| + 1/2 (sup H_ii(B) - 2 mu) h_i^2) in closed form (a
   concave term when the coefficient is negative), where m(c) and g = grad m(c) are balls evaluated AT THE
   POINT c and only the Hessian H(B) is enclosed over the box.  mu = 0 is the plain Taylor form; a positive
   mu, chosen per box by a line search, removes the part of a boundary box that lies outside the ball,
   where m grows.  The bound is used only on boxes where every branch of the graph (fmin, fmax,
   comparisons) is decided, so that m is C^2 there; the plain enclosure sup m(B) is used as well.
3. Boxes are bisected where the bound does not close, along the coordinate that contributes most; a child
   first tries its parent's Hessian enclosure (valid on the smaller box) and computes its own only if that
   fails.  Boxes outside Z are dropped and boxes that straddle its boundary are clipped to the bounding box
   of their intersection with the ball that contains Z.
4. The origin.  m(0) = V(f~(0, 0)) and grad m(0) vanish only up to the rounding of the reference
   equilibrium, and the relative margin m / dx'Q*dx is scale-free, so boxes never close at the origin: the
   cube C0 = [-rho, rho]^n around it is closed by proving, with Gershgorin discs of H(C0), that
   H <= -tau I on C0.  Then m(z) <= m(0) + |g(0)| |z| - tau |z|^2 / 2 on C0, which is <= 0 outside a ball of
   radius s* = (|g(0)| + sqrt(|g(0)|^2 + 2 tau m(0)+)) / tau, and <= m(0) + |g(0)|^2 / (2 tau) inside.  That
   tiny ball is reported as ``defect_level``, ``defect_bound``; both are 0 when f~(0, 0) = 0 exactly.
5. A box centre inside Z where m > 0 is proved is a counterexample: the level is not provable, and
   :func:`prove_alpha` uses the counterexample's level as the new upper end of its bisection.

The set conditions of (24), Omega_alpha inside Delta X (38b) and K Omega_alpha inside Delta U (38a), have
closed forms (:func:`drift.control.terminal.alpha_state_set`, :func:`~drift.control.terminal.alpha_input_set`);
:func:`proved_set_levels` evaluates them in ball arithmetic as rigorous lower bounds, and
:func:`certify_alpha` proves all three conditions of the terminal region at one level.

Everything is deterministic: no random numbers, boxes in a fixed order.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..vehicle.constraints import Box
from .arb_function import import_flint, lower_double, upper_double
from .decrease_bounds import DecreaseFunctions, origin_cube, taylor_box_bound
from .terminal import half_widths

__all__ = [
    "PROOF_METHOD",
    "CERTIFICATE_METHOD",
    "CertificateSettings",
    "DecreaseProof",
    "prove_decrease",
    "prove_alpha",
    "proved_set_levels",
    "AlphaCertificate",
    "certify_alpha",
]

PROOF_METHOD = "second-order Taylor form on boxes in arb ball arithmetic; origin cube by Gershgorin discs"
CERTIFICATE_METHOD = (
    "decrease condition: " + PROOF_METHOD + "; Omega in Delta X (38b) and K Omega in Delta U (38a): closed forms "
    "min_i b_i^2 / (e_i' P^-1 e_i) and min_j b_j^2 / (K_j P^-1 K_j') in arb"
)
"""How :func:`certify_alpha` proves the three conditions of the terminal region (24)."""


@dataclass(frozen=True)
class CertificateSettings:
    """Every constant of the proof of :func:`prove_decrease`, one validated field each.

    Frozen: make variants with :func:`dataclasses.replace`.  A bad value raises :class:`ValueError` naming
    the field.
    """

    max_boxes: int = 200_000
    """Boxes evaluated (m and grad m at their centre) before a proof attempt gives up (``reason="budget"``),
    an integer >= 1.  Default: 200 000 (the paper's system needs about 8 000 just below its critical level)."""
    min_half_width: float = 1e-7
    """Smallest half-width of a box, relative to the semi-axes of Omega_alpha (the unit ball of the normalized
    coordinates), below which an unclosed box ends the attempt (``reason="resolution"``), in (0, 1).
    Default: 1e-7."""
    batch_size: int = 4096
    """Boxes evaluated together in one pass over the instruction list (memory grows with it), >= 1.
    Default: 4096."""
    max_origin_halvings: int = 40
    """The origin cube is [-rho, rho]^n with rho = R / 2^k, R the radius of the ball containing Z, for the
    smallest k = 1, 2, ... up to this number at which H(cube) is proved negative definite; >= 1.  Default: 40."""
    precision: int = 53
    """Working precision of the arb balls (bits), >= 53.  Default: 53."""
    inherit_hessian: bool = True
    """A bisected box's children first try the parent's Hessian enclosure before computing their own
    (same proof, fewer Hessians).  Default: True."""
    clip_boxes: bool = True
    """Clip boxes that straddle the boundary of Omega_alpha to the bounding box of their intersection with
    the enclosing ball (smaller boxes, same cover).  Default: True."""

    def __post_init__(self) -> None:
        ints = {"max_boxes": 1, "batch_size": 1, "max_origin_halvings": 1, "precision": 53}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in ("inherit_hessian", "clip_boxes"):
                if not isinstance(v, bool):
                    raise ValueError(f"CertificateSettings.{f.name} must be a bool, got {v!r}")
            elif f.name in ints:
                if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < ints[f.name]:
                    raise ValueError(f"CertificateSettings.{f.name} must be an integer >= {ints[f.name]}, got {v!r}")
        v = self.min_half_width
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < 1:
            raise ValueError(f"CertificateSettings.min_half_width must lie in (0, 1), got {v!r}")


@dataclass(frozen=True)
class DecreaseProof:
    """Outcome of a proof attempt of the decrease condition on Omega_alpha (:func:`prove_decrease`).

    Attributes
    ----------
    method : str
        How the bound was obtained (:data:`PROOF_METHOD`).
    proved : bool
        True: m(dx) <= 0 is proved for every dx with ``defect_level`` <= dx'P dx <= ``alpha``, and
        m(dx) <= ``defect_bound`` for dx'P dx < ``defect_level`` (both 0 when f~(0, 0) = 0 exactly).
        False: not proved (``reason`` says why); nothing is claimed.
    alpha : float
        Level of Omega_alpha = {dx'P dx <= alpha} (24) attempted (same units as dx'P dx).
    reason : str
        "" when proved; otherwise ``"counterexample"`` (m > 0 proved at a point of Omega_alpha),
        ``"budget"`` (``max_boxes`` reached), ``"resolution"`` (a box below ``min_half_width`` did not
        close), ``"origin"`` (no origin cube with a negative-definite Hessian) or ``"defect"`` (the
        equilibrium defect is not small against the origin cube).
    boxes : int
        Boxes closed by a bound (the cover of Omega_alpha outside the origin cube).  For :func:`prove_alpha`
        this and the next two counts are those of the attempt at ``alpha``.
    evaluated : int
        Boxes evaluated (m and grad m at the centre).
    hessians : int
        Hessian enclosures computed (the costly part).
    seconds : float
        Wall time of the attempt (s), or of all attempts for :func:`prove_alpha`.
    worst_upper : float
        Largest upper bound of m over a closed box (<= 0 when proved; -inf if no box closed).
    origin_fraction : float
        Half-width rho of the origin cube relative to the semi-axes of Omega_alpha (nan if none).
    origin_curvature : float
        tau with H_m <= -tau I on the origin cube, in the coordinates z of dx = V z (nan if none).
    defect_level, defect_bound : float
        See ``proved`` (nan if not computed).
    counterexample : ndarray (n,) or None
        dx = V z at the box centre z where m > 0 was proved, rounded to doubles (the exact point is V z).
    counterexample_margin : float or None
        Lower bound of m at that point (> 0).
    counterexample_level : float or None
        Upper bound of dx'P dx at that point (<= alpha): no level >= it can be proved, by any method.
    settings : CertificateSettings
        The settings used.
    attempts : tuple of (float, bool, float)
        :func:`prove_alpha` only: (alpha, proved, seconds) of every attempt, in order; () otherwise.
    alpha_unproved : float or None
        :func:`prove_alpha` only: the upper end of the final bracket, the smallest level that was not proved
        (a failed attempt) or cannot be (a counterexample's level); None otherwise or if ``alpha_max`` was
        proved.
    rtol : float or None
        :func:`prove_alpha` only: relative width of the final bracket [alpha, alpha_unproved] requested.
    """

    method: str
    proved: bool
    alpha: float
    reason: str
    boxes: int
    evaluated: int
    hessians: int
    seconds: float
    worst_upper: float
    origin_fraction: float
    origin_curvature: float
    defect_level: float
    defect_bound: float
    counterexample: np.ndarray | None
    counterexample_margin: float | None
    counterexample_level: float | None
    settings: CertificateSettings
    attempts: tuple = ()
    alpha_unproved: float | None = None
    rtol: float | None = None

    def summary(self) -> str:
        """One line: level, verdict, boxes and time.

        Returns
        -------
        str
            E.g. ``"alpha = 169.5: proved (3851 boxes closed, 7709 evaluated, 6091 Hessians, 6.3 s)"``.
        """
        verdict = "proved" if self.proved else f"not proved ({self.reason})"
        return (
            f"alpha = {self.alpha:.6g}: {verdict} ({self.boxes} boxes closed, {self.evaluated} evaluated, "
            f"{self.hessians} Hessians, {self.seconds:.1f} s)"
        )


def _attempt(fn: DecreaseFunctions, alpha: float, settings: CertificateSettings) -> DecreaseProof:
    """One proof attempt at level alpha (steps 1-5 of the module docstring)."""
    flint = import_flint()
    arb = flint.arb
    t0 = time.perf_counter()
    n = fn.n
    lam_lo, lam_hi = fn.M_bounds
    R2 = float(np.nextafter(np.nextafter(alpha / lam_lo, np.inf), np.inf))  # Z inside {|z|^2 <= R2}
    R = float(np.nextafter(math.sqrt(R2), np.inf)) * (1 + 1e-15)
    scale = math.sqrt(alpha)  # semi-axis of Omega_alpha in z
    stats = {"boxes": 0, "evaluated": 0, "hessians": 0}
    worst = -math.inf

    def result(proved: bool, reason: str, **extra: Any) -> DecreaseProof:
        base = dict(
            method=PROOF_METHOD,
            proved=proved,
            alpha=float(alpha),
            reason=reason,
            worst_upper=worst,
            origin_fraction=math.nan,
            origin_curvature=math.nan,
            defect_level=math.nan,
            defect_bound=math.nan,
            counterexample=None,
            counterexample_margin=None,
            counterexample_level=None,
            settings=settings,
            seconds=time.perf_counter() - t0,
            **stats,
        )
        base.update(extra)
        return DecreaseProof(**base)

    with flint.ctx.workprec(settings.precision):
        cube = origin_cube(fn, R, settings.max_origin_halvings)
        if cube is None:
            return result(False, "origin")
        rho, tau = cube
        origin = {"origin_fraction": rho / scale, "origin_curvature": lower_double(tau)}
        # the equilibrium defect: m <= m0 + G0 s - tau s^2 / 2 on the cube, s = |z|
        ev0 = fn.point.evaluate([np.zeros(n)])
        m0 = ev0.values[0][0][0]
        G0 = sum((g[0] * g[0] for g in ev0.values[1]), arb(0)).upper().sqrt()
        m0p = m0.upper().max(arb(0))
        s_star = ((G0 + (G0 * G0 + 2 * tau * m0p).sqrt()) / tau).upper()
        if s_star == 0:
            origin.update(defect_level=0.0, defect_bound=0.0)
        else:
            origin.update(
                defect_level=upper_double(arb(lam_hi) * s_star * s_star),
                defect_bound=upper_double(m0 + G0 * G0 / (2 * tau)),
            )
            if not s_star * arb(math.sqrt(lam_hi / lam_lo) * (1 + 1e-12)) < arb(rho):
                return result(False, "defect", **origin)

        queue = [(np.full((1, n), -R), np.full((1, n), R), [None])]
        while queue:
            lo, hi, hp = queue.pop(0)
            if len(lo) > settings.batch_size:
                b = settings.batch_size
                queue.insert(0, (lo[b:], hi[b:], hp[b:]))
                lo, hi, hp = lo[:b], hi[:b], hp[:b]
            keep = ~np.all(np.maximum(np.abs(lo), np.abs(hi)) <= rho, axis=1)  # inside the origin cube
            mn2 = np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(lo * lo, hi * hi))
            tot = mn2.sum(axis=1)
            keep &= tot <= R2 * (1 + 1e-12)  # else the box misses the ball |z|^2 <= R2
            if settings.clip_boxes:
                # bounding box of box and ball: |z_i| <= sqrt(R2 - sum_{j != i} min z_j^2); the slacks exceed
                # the rounding errors of these few double operations, so the clipped box still contains it
                ext = np.sqrt(np.maximum(R2 - (tot[:, None] - mn2), 0.0) + 1e-12 * R2) * (1 + 1e-12)
                lo, hi = np.maximum(lo, -ext), np.minimum(hi, ext)
                keep &= np.all(lo <= hi, axis=1)
            idx = np.flatnonzero(keep)
            if not len(idx):
                continue
            lo, hi, hp = lo[idx], hi[idx], [hp[k] for k in idx]
            c = 0.5 * (lo + hi)
            r = np.nextafter(np.maximum(hi - c, c - lo), np.inf)  # c +- r contains [lo, hi]
            if stats["evaluated"] + len(c) > settings.max_boxes:
                return result(False, "budget", **origin)
            stats["evaluated"] += len(c)
            pt = fn.point.evaluate([c])
            ms, gs = pt.values[0][0], pt.values[1]
            bound: list[Any] = [None] * len(c)
            contrib: list[Any] = [None] * len(c)
            need = []
            for k in range(len(c)):
                if hp[k] is not None:
                    bound[k], contrib[k] = taylor_box_bound(ms[k], [g[k] for g in gs], hp[k], c[k], r[k], R2)
                    if bound[k] <= 0:
                        continue
                need.append(k)
            own: dict[int, list] = {}
            if need:
                stats["hessians"] += len(need)
                bx = fn.box.evaluate([c[need]], [r[need]])
                for q, k in enumerate(need):
                    naive = bx.values[0][0][q].upper()
                    if bx.regular[q]:
                        H = fn.hessian(bx, q)
                        own[k] = H
                        tb, contrib[k] = taylor_box_bound(ms[k], [g[k] for g in gs], H, c[k], r[k], R2)
                        bound[k] = naive if naive < tb or not tb.is_finite() else tb
                    else:
                        bound[k], contrib[k] = naive, None
            split_lo, split_hi, split_h = [], [], []
            for k in range(len(c)):
                if bound[k] <= 0:
                    stats["boxes"] += 1
                    worst = max(worst, upper_double(bound[k]))
                    continue
                if ms[k] > 0 and fn.level_ball(c[k]) <= alpha:
                    dx = fn.V @ c[k]
                    return result(
                        False,
                        "counterexample",
                        counterexample=dx,
                        counterexample_margin=lower_double(ms[k]),
                        counterexample_level=upper_double(fn.level_ball(c[k])),
                        **origin,
                    )
                if np.max(r[k]) < settings.min_half_width * scale:
                    return result(False, "resolution", **origin)
                w = contrib[k]
                i = int(np.argmax(r[k])) if w is None or not np.all(np.isfinite(w)) else int(np.argmax(w))
                h1, l2 = hi[k].copy(), lo[k].copy()
                h1[i] = l2[i] = c[k, i]
                split_lo += [lo[k], l2]
                split_hi += [h1, hi[k]]
                H = own.get(k, hp[k])
                split_h += [H, H] if settings.inherit_hessian else [None, None]
            if split_lo:
                queue.append((np.array(split_lo), np.array(split_hi), split_h))
    return result(True, "", **origin)


def _check_level(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number > 0, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return float(value)


def _check_settings(settings: Any) -> CertificateSettings:
    if not isinstance(settings, CertificateSettings):
        raise ValueError(f"settings must be a CertificateSettings, got {settings!r}")
    return settings


def prove_decrease(
    system: Any,
    terminal: Any,
    alpha: float,
    settings: CertificateSettings = CertificateSettings(),
    functions: DecreaseFunctions | None = None,
) -> DecreaseProof:
    """Prove m(dx) = V(f~(dx, K dx)) - V(dx) + dx'Q* dx <= 0 on Omega_alpha = {dx'P dx <= alpha}, or fail.

    The decrease condition of the terminal region (24) for the nonlinear map f~ (15) under the terminal
    feedback (21), V(dx) = dx'P dx of (23); the method is in the module docstring.  The answer is a proof
    or an honest failure, never an estimate: ``proved=True`` only when every box of a cover of Omega_alpha
    closed with a rigorous bound, the origin cube included.  Near the origin the statement is the one of
    :attr:`DecreaseProof.proved`: m(0) = V(f~(0, 0)) is zero only if the reference is an exact equilibrium
    of the graph's doubles, so a ball of level ``defect_level`` (about 2e-17 for the paper's system, where
    m(0) ~ 4e-30 > 0) is bounded by ``defect_bound`` instead of 0.

    Parameters
    ----------
    system : TransformedSystem or object
        Has ``casadi_step``, the CasADi function f~(dx[n], du[nu]) -> dx+[n] of (15) (m/s, rad/s, m/s;
        N), e.g. :class:`drift.vehicle.transformed.TransformedSystem`.
    terminal : TerminalIngredients or object
        Has ``P`` (n, n), ``K`` (nu, n) (N s/m, N s/rad) and ``Q_star`` (n, n) of (23), e.g. from
        :func:`drift.control.terminal.lqr_terminal`.
    alpha : float
        Level of Omega_alpha (24), > 0 (units of dx'P dx).
    settings : CertificateSettings
        Budget, resolution and precision of the proof.  Default: ``CertificateSettings()``.
    functions : DecreaseFunctions, optional
        m and its derivatives already built for this ``system`` and ``terminal`` with
        ``settings.precision`` (saves a fraction of a second per level when proving several); built here by
        default.

    Returns
    -------
    DecreaseProof
        ``proved``, the cover's size and time, the origin cube and the equilibrium defect, or a
        counterexample.

    Raises
    ------
    ValueError
        ``alpha`` is not finite and > 0, ``settings`` is not a :class:`CertificateSettings`, ``functions``
        is not a :class:`DecreaseFunctions` of that precision, or ``system`` and ``terminal`` do not fit
        (see :class:`DecreaseFunctions`).
    TypeError
        ``system.casadi_step`` is not a CasADi function.
    UnsupportedOperation
        f~ contains an operation without an interval rule
        (:class:`drift.control.arb_function.UnsupportedOperation`).
    """
    alpha = _check_level("alpha", alpha)
    settings = _check_settings(settings)
    fn = DecreaseFunctions(system, terminal, settings.precision) if functions is None else functions
    if not isinstance(fn, DecreaseFunctions) or fn.precision != settings.precision:
        raise ValueError(
            f"functions must be a DecreaseFunctions built with precision {settings.precision}, got {functions!r}"
        )
    return _attempt(fn, alpha, settings)


def prove_alpha(
    system: Any,
    terminal: Any,
    alpha_max: float,
    rtol: float = 1e-3,
    alpha_min: float | None = None,
    settings: CertificateSettings = CertificateSettings(),
) -> DecreaseProof:
    """Largest level alpha <= alpha_max at which :func:`prove_decrease` proves the decrease condition.

    Tries ``alpha_max``; if that is not proved, halves the level until a proof succeeds, then bisects
    (geometric mean) between the largest proved level and the smallest level not proved until their ratio
    is below 1 + ``rtol``.  A counterexample at level v (m > 0 proved at a point with dx'P dx <= v) makes v
    the new upper end: no level >= v can be proved by any method.

    Parameters
    ----------
    system : TransformedSystem or object
        As in :func:`prove_decrease`.
    terminal : TerminalIngredients or object
        As in :func:`prove_decrease`.
    alpha_max : float
        Largest level tried, > 0, e.g. min(alpha_X, alpha_U) of :func:`drift.control.terminal.alpha_state_set`
        and :func:`drift.control.terminal.alpha_input_set`.
    rtol : float
        Relative width of the final bracket, alpha_unproved / alpha - 1 <= rtol, in (0, 1).  Default: 1e-3.
    alpha_min : float, optional
        Smallest level tried while halving, in (0, alpha_max]; default 1e-6 alpha_max.
    settings : CertificateSettings
        Settings of every attempt.  Default: ``CertificateSettings()``.

    Returns
    -------
    DecreaseProof
        The proof at the largest proved level, with ``attempts``, ``alpha_unproved`` and ``rtol`` filled in
        and ``seconds`` the total time; if no level down to ``alpha_min`` is proved, the last failed attempt
        (``proved=False``).

    Raises
    ------
    ValueError
        ``alpha_max`` or ``alpha_min`` not finite and > 0, ``alpha_min > alpha_max``, ``rtol`` outside
        (0, 1), or as :func:`prove_decrease`.
    """
    alpha_max = _check_level("alpha_max", alpha_max)
    alpha_min = 1e-6 * alpha_max if alpha_min is None else _check_level("alpha_min", alpha_min)
    if alpha_min > alpha_max:
        raise ValueError(f"alpha_min must be <= alpha_max = {alpha_max!r}, got {alpha_min!r}")
    if isinstance(rtol, bool) or not isinstance(rtol, (int, float)) or not 0 < rtol < 1:
        raise ValueError(f"rtol must lie in (0, 1), got {rtol!r}")
    settings = _check_settings(settings)
    t0 = time.perf_counter()
    fn = DecreaseFunctions(system, terminal, settings.precision)
    attempts: list[tuple[float, bool, float]] = []

    def attempt(a: float) -> DecreaseProof:
        p = _attempt(fn, a, settings)
        attempts.append((float(a), p.proved, p.seconds))
        return p

    def upper_end(p: DecreaseProof, a: float) -> float:
        return a if p.counterexample_level is None else min(a, p.counterexample_level)

    def done(p: DecreaseProof, hi: float | None) -> DecreaseProof:
        extra = dict(attempts=tuple(attempts), alpha_unproved=hi, rtol=float(rtol), seconds=time.perf_counter() - t0)
        return dataclasses.replace(p, **extra)

    best = attempt(alpha_max)
    if best.proved:
        return done(best, None)
    hi = upper_end(best, alpha_max)
    # a lower end: just below the upper one first (a counterexample is usually close to the critical level),
    # then further down, the step doubling, and by halving once the step passes 1/2
    step, lo = 0.02, hi
    while True:
        lo = hi * (1 - step) if step < 0.5 else lo / 2
        step *= 2
        if lo < alpha_min:
            return done(best, hi)
        p = attempt(lo)
        if p.proved:
            best = p
            break
        hi = upper_end(p, lo)
    while hi / lo - 1 > rtol:
        mid = math.sqrt(lo * hi)
        p = attempt(mid)
        if p.proved:
            lo, best = mid, p
        else:
            hi = max(lo, upper_end(p, mid))
    return done(best, hi)


def proved_set_levels(
    P: np.ndarray, K: np.ndarray, state_set: Box, input_set: Box, precision: int = 53
) -> tuple[float, float]:
    """Rigorous lower bounds of alpha_X and alpha_U, the set levels of the terminal region (24).

    alpha_X = min_i b_i^2 / (P^-1)_ii (Omega_alpha inside the state box (38b)) and
    alpha_U = min_j c_j^2 / (K_j P^-1 K_j') (K Omega_alpha inside the input box (38a)), as in
    :func:`drift.control.terminal.alpha_state_set` and :func:`~drift.control.terminal.alpha_input_set`, but
    evaluated in arb ball arithmetic (P^-1 by an enclosing matrix inverse) and rounded down: for every level
    up to the returned ones the inclusions hold exactly, for the doubles of P, K and the half-widths as given.

    Parameters
    ----------
    P : ndarray (n, n)
        Symmetric positive-definite terminal penalty of (23), e.g. (41).
    K : ndarray (m, n)
        Terminal gain of (21) (N s/m, N s/rad), e.g. (40).
    state_set, input_set : Box
        Origin-symmetric boxes (38b) (m/s, rad/s, m/s) and (38a) (N), e.g. ``system.state_set.symmetric()``.
    precision : int
        Working precision of the balls (bits), >= 53.  Default: 53.

    Returns
    -------
    (float, float)
        Lower bounds of alpha_X and alpha_U (units of dx'P dx).

    Raises
    ------
    ValueError
        Shapes that do not match, a box that is not origin-symmetric or has a half-width <= 0, ``precision``
        below 53, or a ``P`` whose inverse cannot be enclosed with positive diagonal quadratic forms (singular
        or not positive definite to working precision).
    """
    P = np.asarray(P, dtype=float)
    K = np.atleast_2d(np.asarray(K, dtype=float))
    if P.ndim != 2 or P.shape[0] != P.shape[1] or K.shape[1] != P.shape[0]:
        raise ValueError(f"P must be (n, n) and K (m, n), got shapes {P.shape} and {K.shape}")
    b, c = half_widths(state_set), half_widths(input_set)
    if b.shape != (P.shape[0],) or c.shape != (K.shape[0],):
        raise ValueError(f"state_set must have {P.shape[0]} and input_set {K.shape[0]} components")
    if isinstance(precision, bool) or not isinstance(precision, (int, np.integer)) or precision < 53:
        raise ValueError(f"precision must be an integer >= 53, got {precision!r}")
    flint = import_flint()
    with flint.ctx.workprec(int(precision)):
        try:
            Pinv = flint.arb_mat(P.tolist()).inv()
        except ZeroDivisionError as exc:
            raise ValueError(f"P is singular to working precision: {P}") from exc
        levels = []
        for rows, half in ((np.eye(P.shape[0]), b), (K, c)):
            bounds = []
            for row, h in zip(rows, half):
                v = flint.arb_mat([[float(x)] for x in row])
                q = (v.transpose() * Pinv * v)[0, 0]
                if not q > 0:
                    raise ValueError(f"P is not provably positive definite: quadratic form {q} along {row}")
                bounds.append(lower_double(flint.arb(float(h)) ** 2 / q))
            levels.append(min(bounds))
    return levels[0], levels[1]


@dataclass(frozen=True)
class AlphaCertificate:
    """A proved level alpha of the terminal region (24): all three conditions of Section 3.1 (:func:`certify_alpha`).

    Attributes
    ----------
    alpha : float
        The level of Omega_alpha = {dx'P dx <= alpha} at which every condition is proved when ``proved``,
        <= min(alpha_state, alpha_input); the level attempted last otherwise (units of dx'P dx).
    proved : bool
        True: Omega_alpha inside Delta X (38b), K Omega_alpha inside Delta U (38a) and the decrease condition
        m <= 0 on Omega_alpha (in the sense of :attr:`DecreaseProof.proved`), all proved.
    alpha_state, alpha_input : float
        Rigorous lower bounds of the set levels (:func:`proved_set_levels`).
    alpha_max : float
        The largest level tried: min(alpha_state, alpha_input, the caller's ``alpha_max``).
    decrease : DecreaseProof
        The proof of the decrease condition from :func:`prove_alpha` (its ``alpha_unproved`` is the upper end
        of the bracket, ``counterexample_level`` a level that no method can prove).
    method : str
        :data:`CERTIFICATE_METHOD`.
    """

    alpha: float
    proved: bool
    alpha_state: float
    alpha_input: float
    alpha_max: float
    decrease: DecreaseProof
    method: str = CERTIFICATE_METHOD

    def record(self) -> dict[str, Any]:
        """The certificate as recorded in results.json (``terminal.certificate``).

        Returns
        -------
        dict
            ``method``, ``proved``, ``alpha``, ``boxes``, ``seconds`` (the whole bisection of
            :func:`prove_alpha`), ``evaluated``, ``hessians`` (of the attempt at ``alpha``),
            ``alpha_state_set``, ``alpha_input_set``, ``alpha_max``, ``alpha_unproved`` (the smallest level
            found not provable; None if ``alpha_max`` was proved), ``counterexample_level`` (None if no
            counterexample was found), ``defect_level``, ``defect_bound``, ``attempts`` (list of
            ``[alpha, proved, seconds]``) and ``reason`` ("" when proved).
        """
        d = self.decrease
        return {
            "method": self.method,
            "proved": self.proved,
            "alpha": self.alpha,
            "boxes": d.boxes,
            "seconds": d.seconds,
            "evaluated": d.evaluated,
            "hessians": d.hessians,
            "alpha_state_set": self.alpha_state,
            "alpha_input_set": self.alpha_input,
            "alpha_max": self.alpha_max,
            "alpha_unproved": d.alpha_unproved,
            "counterexample_level": d.counterexample_level,
            "defect_level": d.defect_level,
            "defect_bound": d.defect_bound,
            "attempts": [list(a) for a in d.attempts],
            "reason": d.reason,
        }


def certify_alpha(
    system: Any,
    terminal: Any,
    state_set: Box | None = None,
    input_set: Box | None = None,
    alpha_max: float | None = None,
    rtol: float = 1e-2,
    settings: CertificateSettings = CertificateSettings(),
) -> AlphaCertificate:
    """Largest level alpha at which the three conditions of the terminal region (24) are proved.

    The set levels are proved by :func:`proved_set_levels`; the decrease condition by :func:`prove_alpha`
    from alpha_max = min(alpha_X, alpha_U, ``alpha_max``) down.  A good ``alpha_max`` is the sampled estimate
    of :func:`drift.control.terminal_region.estimate_alpha` (or a little above it): the proof then starts
    near the critical level and its counterexamples bound the bracket from above.

    Parameters
    ----------
    system : TransformedSystem
        The map f~ of (15) (``casadi_step``) and its sets (``state_set``, ``input_set``, (37)).
    terminal : TerminalIngredients
        ``P``, ``K``, ``Q_star`` of (23), from :func:`drift.control.terminal.lqr_terminal`.
    state_set, input_set : Box, optional
        Origin-symmetric sets (38b), (38a); default ``system.state_set.symmetric()`` and
        ``system.input_set.symmetric()``.
    alpha_max : float, optional
        Largest level tried, > 0; default min(alpha_X, alpha_U).
    rtol : float
        Relative width of the bracket of :func:`prove_alpha`, in (0, 1).  Default: 1e-2.
    settings : CertificateSettings
        Budget, resolution and precision of every proof attempt.  Default: ``CertificateSettings()``.

    Returns
    -------
    AlphaCertificate
        The proved level (``proved``), the set levels and the decrease proof with its bracket.

    Raises
    ------
    ValueError
        ``alpha_max`` not finite and > 0, ``rtol`` outside (0, 1), sets that are not origin-symmetric, or as
        :func:`proved_set_levels` and :func:`prove_alpha`.
    """
    settings = _check_settings(settings)
    X = system.state_set.symmetric() if state_set is None else state_set
    U = system.input_set.symmetric() if input_set is None else input_set
    a_x, a_u = proved_set_levels(terminal.P, terminal.K, X, U, settings.precision)
    top = min(a_x, a_u) if alpha_max is None else min(a_x, a_u, _check_level("alpha_max", alpha_max))
    proof = prove_alpha(system, terminal, top, rtol=rtol, settings=settings)
    return AlphaCertificate(
        alpha=proof.alpha, proved=proof.proved, alpha_state=a_x, alpha_input=a_u, alpha_max=top, decrease=proof
    )
