"""A computer-assisted proof of the terminal region Omega_alpha (24) of Section 3.1, in ball arithmetic.

The decrease condition for the map f~ (15) under dU = K dx (21), with V(dx) = dx'P dx (23),

    m(dx) = V(f~(dx, K dx)) - V(dx) + dx'Q* dx <= 0   for all dx with dx'P dx <= alpha,

is proved by :func:`prove_decrease` in python-flint's ``arb`` on the whole level set (boxes closed by the bounds of
:mod:`drift.proof.decrease`), or refuted at a point, for the exact real function of the CasADi graph of f~ and the
doubles of P, K, Q*. :func:`prove_alpha` bisects the level, :func:`proved_set_levels` proves the set conditions (38),
:func:`certify_alpha` all three, for the map it is given and named by (:mod:`drift.proof.models`); all deterministic.
A proof takes seconds to minutes; ``progress`` shows a tqdm bar on stderr of the levels tried and the boxes evaluated
(default None: on when stderr is a terminal, as tqdm's ``disable=None``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from tqdm import tqdm

from ..control.terminal import half_widths
from ..vehicle.constraints import Box
from .arb import import_flint, lower_double, upper_double
from .decrease import DecreaseFunctions, origin_cube, taylor_box_bound
from .models import model_name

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
    """The constants of the proof of :func:`prove_decrease`; a bad value raises :class:`ValueError` naming the field."""

    max_boxes: int = 200_000
    """Boxes evaluated before an attempt gives up (``reason="budget"``), >= 1. Default: 200 000."""
    min_half_width: float = 1e-7
    """Relative half-width (to the semi-axes) at which an unclosed box ends the attempt, in (0, 1). Default: 1e-7."""
    batch_size: int = 4096
    """Boxes evaluated together in one pass over the instruction list (memory grows with it), >= 1. Default: 4096."""
    max_origin_halvings: int = 40
    """Largest k of the origin cube [-rho, rho]^n, rho = R / 2^k (R bounds the set's radius), >= 1. Default: 40."""
    precision: int = 53
    """Working precision of the arb balls (bits), >= 53. Default: 53."""
    inherit_hessian: bool = True
    """A bisected box's children first try its Hessian enclosure (the same proof, fewer Hessians). Default: True."""
    clip_boxes: bool = True
    """Clip a box across the set's boundary to the bounding box of its part in the enclosing ball. Default: True."""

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
    """Outcome of a proof attempt of the decrease condition on Omega_alpha (:func:`prove_decrease`)."""

    method: str
    """How the bound was obtained (:data:`PROOF_METHOD`)."""
    proved: bool
    """m <= 0 is proved for defect_level <= dx'P dx <= alpha, m <= defect_bound below; False claims nothing."""
    alpha: float
    """Level attempted (units of dx'P dx)."""
    reason: str
    """"" if proved, else "counterexample", "budget", "resolution", "origin" (no cube) or "defect" (m(0) too large)."""
    boxes: int
    """Boxes closed by a bound (for :func:`prove_alpha`, this and the next two: of the attempt at ``alpha``)."""
    evaluated: int
    """Boxes evaluated (m and grad m at the centre)."""
    hessians: int
    """Hessian enclosures computed."""
    seconds: float
    """Wall time (s) of the attempt, or of all attempts for :func:`prove_alpha`."""
    worst_upper: float
    """Largest upper bound of m over a closed box (-inf if none closed)."""
    origin_fraction: float
    """Half-width rho of the origin cube relative to the semi-axes of Omega_alpha (nan if none)."""
    origin_curvature: float
    """tau with H_m <= -tau I on the origin cube, in the coordinates z (nan if none)."""
    defect_level: float
    """Level below which only ``defect_bound`` is proved; 0 if f~(0, 0) = 0 exactly (nan if not computed)."""
    defect_bound: float
    """Bound of m below ``defect_level`` (nan if not computed)."""
    counterexample: np.ndarray | None
    """dx (n,) where m > 0 was proved, rounded to doubles, or None."""
    counterexample_margin: float | None
    """Lower bound (> 0) of m at the counterexample, or None."""
    counterexample_level: float | None
    """Upper bound of dx'P dx at the counterexample: no level >= it can be proved by any method."""
    settings: CertificateSettings
    """The settings used."""
    attempts: tuple = ()
    """:func:`prove_alpha` only: (alpha, proved, seconds) of every attempt, in order."""
    alpha_unproved: float | None = None
    """:func:`prove_alpha` only: smallest level not proved (the upper end of the bracket); None if ``alpha_max`` was."""
    rtol: float | None = None
    """:func:`prove_alpha` only: relative width of the bracket requested."""

    def __repr__(self) -> str:
        return (
            f"DecreaseProof(alpha={self.alpha:.6g}, proved={self.proved}, reason={self.reason!r}, boxes={self.boxes}, "
            f"evaluated={self.evaluated}, hessians={self.hessians}, attempts={len(self.attempts)}, "
            f"alpha_unproved={self.alpha_unproved}, seconds={self.seconds:.3g})"
        )

    def summary(self) -> str:
        """One line: level, verdict, boxes closed and evaluated, Hessians and wall time."""
        verdict = "proved" if self.proved else f"not proved ({self.reason})"
        return (
            f"alpha = {self.alpha:.6g}: {verdict} ({self.boxes} boxes closed, {self.evaluated} evaluated, "
            f"{self.hessians} Hessians, {self.seconds:.1f} s)"
        )


def _progress(progress: bool | None) -> tqdm:
    """The bar of the module docstring (boxes evaluated), off for ``progress=False``."""
    return tqdm(desc="proof", unit=" boxes", leave=False, disable=None if progress is None else not progress)


def _attempt(fn: DecreaseFunctions, alpha: float, settings: CertificateSettings, bar: tqdm) -> DecreaseProof:
    """One proof attempt at level ``alpha``, its boxes counted on ``bar``."""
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
            bar.update(len(c))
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
    progress: bool | None = None,
) -> DecreaseProof:
    """Prove m(dx) <= 0 on Omega_alpha = {dx'P dx <= alpha} (the decrease condition of (24)), or fail.

    A proof or an honest failure, never an estimate. ValueError for a bad argument or a ``system`` and ``terminal`` that
    do not fit; otherwise raises as :class:`~drift.proof.decrease.DecreaseFunctions`.

    Parameters
    ----------
    system : TransformedSystem or object
        Has ``casadi_step``, f~(dx[n], du[nu]) -> dx+[n] of (15).
    terminal : TerminalIngredients or object
        Has ``P`` (n, n), ``K`` (nu, n) and ``Q_star`` (n, n) of (23).
    alpha : float, > 0
    settings : CertificateSettings
    functions : DecreaseFunctions, optional
        m and its derivatives built for ``system``, ``terminal`` and ``settings.precision``, to share between levels.
    progress : bool, optional
        Module docstring.
    """
    alpha = _check_level("alpha", alpha)
    settings = _check_settings(settings)
    fn = DecreaseFunctions(system, terminal, settings.precision) if functions is None else functions
    if not isinstance(fn, DecreaseFunctions) or fn.precision != settings.precision:
        raise ValueError(
            f"functions must be a DecreaseFunctions built with precision {settings.precision}, got {functions!r}"
        )
    with _progress(progress) as bar:
        bar.set_description_str(f"proof at alpha = {alpha:.6g}")
        return _attempt(fn, alpha, settings, bar)


def prove_alpha(
    system: Any,
    terminal: Any,
    alpha_max: float,
    rtol: float = 1e-3,
    alpha_min: float | None = None,
    settings: CertificateSettings = CertificateSettings(),
    progress: bool | None = None,
) -> DecreaseProof:
    """Largest level alpha <= ``alpha_max`` at which :func:`prove_decrease` proves the decrease condition.

    Tries ``alpha_max``, then lower levels until a proof succeeds, then bisects (geometric mean) until the bracket's
    ratio is below 1 + ``rtol``; a counterexample's level becomes the upper end. Returns the proof at the largest proved
    level, or the last failed attempt if none down to ``alpha_min`` is. ValueError for an argument out of range.

    Parameters
    ----------
    system, terminal
        As in :func:`prove_decrease`.
    alpha_max : float, the largest level tried, > 0
    rtol : float
        Relative width alpha_unproved / alpha - 1 of the final bracket, in (0, 1). Default: 1e-3.
    alpha_min : float, optional
        Smallest level tried, in (0, alpha_max]. Default: 1e-6 ``alpha_max``.
    settings : CertificateSettings
    progress : bool, optional
        Module docstring.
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
    with _progress(progress) as bar:
        return _bisect(fn, alpha_max, rtol, alpha_min, settings, bar, t0)


def _bisect(
    fn: DecreaseFunctions,
    alpha_max: float,
    rtol: float,
    alpha_min: float,
    settings: CertificateSettings,
    bar: tqdm,
    t0: float,
) -> DecreaseProof:
    """:func:`prove_alpha` on checked arguments from time ``t0``, each attempt shown on ``bar``."""
    attempts: list[tuple[float, bool, float]] = []
    bracket = {}  # the largest level proved and the smallest not proved so far, shown on the bar

    def attempt(a: float) -> DecreaseProof:
        known = "".join(f", {k} {bracket[k]:.6g}" for k in ("proved", "not proved") if k in bracket)
        bar.set_description_str(f"proof {len(attempts) + 1}: alpha = {a:.6g}{known}")
        p = _attempt(fn, a, settings, bar)
        attempts.append((float(a), p.proved, p.seconds))
        bracket["proved" if p.proved else "not proved"] = a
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
    """Rigorous lower bounds (alpha_X, alpha_U) of the set levels of the terminal region (24).

    alpha_X = min_i b_i^2 / (P^-1)_ii (Omega_alpha in the state box (38b)) and alpha_U = min_j c_j^2 / (K_j P^-1 K_j')
    (K Omega_alpha in the input box (38a)), as :func:`drift.control.terminal.alpha_state_set` and
    :func:`~drift.control.terminal.alpha_input_set` but in arb and rounded down. ValueError for shapes that do not fit,
    ``precision`` < 53, a box not origin-symmetric or a ``P`` not provably positive definite.

    Parameters
    ----------
    P : ndarray (n, n), the terminal penalty of (23)
    K : ndarray (m, n), the terminal gain of (21)
    state_set, input_set : Box
        Origin-symmetric boxes (38b), (38a), e.g. ``system.state_set.symmetric()``.
    precision : int (bits), >= 53, default 53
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
    """A level alpha of the terminal region (24) with its three conditions proved (:func:`certify_alpha`)."""

    alpha: float
    """The proved level, <= min(alpha_state, alpha_input), or the level attempted last if not ``proved``."""
    proved: bool
    """Omega_alpha in Delta X (38b), K Omega_alpha in Delta U (38a) and m <= 0 on it are all proved."""
    alpha_state: float
    """Rigorous lower bound of the state-set level (:func:`proved_set_levels`)."""
    alpha_input: float
    """Rigorous lower bound of the input-set level."""
    alpha_max: float
    """Largest level tried: min(alpha_state, alpha_input, the caller's ``alpha_max``)."""
    decrease: DecreaseProof
    """The proof of the decrease condition (:func:`prove_alpha`)."""
    model: str
    """The map the level is proved for (:func:`drift.proof.models.model_name`); it holds for no other."""
    method: str = CERTIFICATE_METHOD
    """:data:`CERTIFICATE_METHOD`."""

    def __repr__(self) -> str:
        return (
            f"AlphaCertificate(alpha={self.alpha:.6g}, proved={self.proved}, model={self.model!r}, alpha_state="
            f"{self.alpha_state:.6g}, alpha_input={self.alpha_input:.6g}, alpha_max={self.alpha_max:.6g}, "
            f"decrease={self.decrease.summary()!r})"
        )

    def record(self) -> dict[str, Any]:
        """The certificate as recorded in results.json (``terminal.certificate``), ``seconds`` of all attempts."""
        d = self.decrease
        return {
            "method": self.method,
            "model": self.model,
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
    model: str | None = None,
    progress: bool | None = None,
) -> AlphaCertificate:
    """Largest level alpha at which the three conditions of the terminal region (24) are proved for ``system``'s map.

    The set levels by :func:`proved_set_levels`, the decrease condition by :func:`prove_alpha` from min(alpha_X,
    alpha_U, ``alpha_max``) down: seconds to minutes, shown by ``progress``. Raises :class:`ValueError` as those two
    functions and :func:`~drift.proof.models.model_name`.

    Parameters
    ----------
    system : TransformedSystem or ModelMap
        The map f~ of (15) and its sets, e.g. :func:`drift.proof.models.prediction_system` for an NMPC's prediction.
    terminal : TerminalIngredients, with ``P``, ``K``, ``Q_star`` of (23)
    state_set, input_set : Box, optional
        Origin-symmetric sets (38b), (38a). Default: ``system.state_set.symmetric()``, ``system.input_set.symmetric()``.
    alpha_max : float, optional
        Largest level tried, > 0. Default: min(alpha_X, alpha_U).
    rtol : float
        Relative width of the bracket of :func:`prove_alpha`, in (0, 1). Default: 1e-2.
    settings : CertificateSettings
    model : str, optional
        Name of the map in the record. Default: :func:`~drift.proof.models.model_name` of ``system``.
    progress : bool, optional
        A tqdm bar on stderr of the levels tried and the boxes evaluated. Default: on when stderr is a terminal.
    """
    settings = _check_settings(settings)
    name = model_name(system) if model is None else str(model)
    X = system.state_set.symmetric() if state_set is None else state_set
    U = system.input_set.symmetric() if input_set is None else input_set
    a_x, a_u = proved_set_levels(terminal.P, terminal.K, X, U, settings.precision)
    top = min(a_x, a_u) if alpha_max is None else min(a_x, a_u, _check_level("alpha_max", alpha_max))
    proof = prove_alpha(system, terminal, top, rtol=rtol, settings=settings, progress=progress)
    levels = {"alpha_state": a_x, "alpha_input": a_u, "alpha_max": top}
    return AlphaCertificate(alpha=proof.alpha, proved=proof.proved, decrease=proof, model=name, **levels)
