"""Equilibria of the vehicle model, eq. (7), their Jacobians (8)-(9) and kinds.

For a steering angle delta_f and a longitudinal velocity v_x set in advance
(Section 2.2), an equilibrium is a root (v_y, gamma, F_xr) of eq. (1) with the
front force given by the tire (2a), (3a).  The longitudinal equation is linear
in F_xr, so F_xr(v_y, gamma) is eliminated; the two lateral equations are
then solved on a grid over the state box X (12b) followed by Newton polishing,
which finds **all** roots in the box, not only the one nearest a guess.

Front-tire branch.  The controlled system (6) takes the front force as its
input and recovers the steering angle with the inverse tire (5), which exists
only on the rising branch of the Magic Formula, |alpha_f| <= alpha_peak.  A
root with the front tire past its peak cannot be written as an equilibrium
(x^eq, u^eq) of (6); :func:`find_equilibria` drops such roots unless
``front_branch="any"`` is passed.

Input limits.  An equilibrium of (6) is an admissible operating point only if
its input lies in U (12a): |F_yf^eq| <= mu F_zf (4a) and |F_xr^eq| <= mu F_zr
(4b).  (4a) holds for every root, since the Magic Formula (2a) never exceeds
its peak |D_sf| = mu F_zf.  (4b) does not: F_xr^eq is whatever balances the
longitudinal equation of (1), and it exceeds mu F_zr for some roots far past
the front peak: with ``rear_limit="none"`` and ``front_branch="any"`` at
v_x = 20 m/s, one root at each whole degree of delta_f in [-20, -15] and
[14, 21] deg.  (With the friction-circle
readings of (4c) a rear tire driving at |F_xr| >= mu F_zr has no lateral force
left, which removes such roots.)  :attr:`Equilibrium.admissible` records
whether u^eq lies in U; :func:`find_equilibria` keeps only admissible roots
unless ``inputs="any"`` is passed.  For the equilibria the project uses (the
sweep of Fig. 2, delta_f in [-8, 8] deg at v_x = 20 m/s, and delta_f = -10 deg
at 20 and 30 m/s, for every reading of (4c) and either front branch) every
root is admissible (the largest |F_xr^eq| is 0.86 mu F_zr), so the default
changes none of them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import casadi as ca
import numpy as np
import scipy.optimize as so

from .constraints import Box, input_box, state_box
from .model import VehicleModel
from .tire import peak_slip_angle, slip_angles

__all__ = [
    "EQUILIBRIUM_KINDS",
    "EQUILIBRIUM_INPUTS",
    "FRONT_BRANCHES",
    "Equilibrium",
    "EquilibriumKind",
    "classify",
    "jacobians",
    "find_equilibria",
    "find_equilibrium",
    "equilibrium_sweep",
]

EquilibriumKind = Literal["stable", "saddle", "unstable"]
EQUILIBRIUM_KINDS: tuple[str, ...] = ("stable", "saddle", "unstable")
"""The kinds of :func:`classify`, the choices of ``kind`` in :func:`find_equilibrium`."""

FRONT_BRANCHES: tuple[str, ...] = ("invertible", "any")
"""Choices of ``front_branch`` in :func:`find_equilibria`: roots with the front tire on the invertible
branch of (5) only, or every root of (1)."""

EQUILIBRIUM_INPUTS: tuple[str, ...] = ("admissible", "any")
"""Choices of ``inputs`` in :func:`find_equilibria`: roots whose u^eq lies in U (12a) only, or every root."""


def classify(eigenvalues: Sequence[complex], tol: float = 1e-9) -> EquilibriumKind:
    """Kind of an equilibrium from the eigenvalues of A_l, eq. (9).

    ``"stable"`` if every eigenvalue has a negative real part, ``"unstable"``
    if every one has a positive real part, ``"saddle"`` otherwise.  Real parts
    within ``tol`` of zero count as neither and give ``"saddle"``.

    Parameters
    ----------
    eigenvalues : sequence of complex
        Eigenvalues of A_l, eq. (9) (1/s).
    tol : float
        Half-width of the band of real parts around zero (1/s).

    Returns
    -------
    {"stable", "saddle", "unstable"}
        Kind of the equilibrium.
    """
    re = np.real(np.asarray(eigenvalues))
    if np.all(re < -tol):
        return "stable"
    if np.all(re > tol):
        return "unstable"
    return "saddle"


def jacobians(model: VehicleModel, x: Sequence[float], u: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians A_l = dF/dx (3x3) and B_l = dF/du (3x2) of system (6), eq. (9).

    Computed by CasADi's automatic differentiation at state x (m/s, rad/s,
    m/s) and input u = [F_yf, F_xr] (N).

    Parameters
    ----------
    model : VehicleModel
        The vehicle; its :meth:`~drift.vehicle.model.VehicleModel.casadi_rates` is differentiated.
    x : sequence of 3 floats
        State [v_y, gamma, v_x] (m/s, rad/s, m/s).
    u : sequence of 2 floats
        Input [F_yf, F_xr] (N).

    Returns
    -------
    A_l : ndarray (3, 3)
        dF/dx at (x, u).
    B_l : ndarray (3, 2)
        dF/du at (x, u).
    """
    return _jacobian_function(model)(np.asarray(x, float), np.asarray(u, float))


_JAC_CACHE: dict[VehicleModel, object] = {}


def _jacobian_function(model: VehicleModel):
    if model not in _JAC_CACHE:
        F = model.casadi_rates()
        x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
        f = F(x, u)
        fun = ca.Function("jacobians_9", [x, u], [ca.jacobian(f, x), ca.jacobian(f, u)])
        _JAC_CACHE[model] = lambda xv, uv: tuple(np.array(m.full()) for m in fun(xv, uv))
    return _JAC_CACHE[model]


@dataclass(frozen=True)
class Equilibrium:
    """An equilibrium (x^eq, u^eq) of system (6), eq. (7).

    Attributes
    ----------
    delta : float
        Steering angle delta_f^eq (rad).
    x : ndarray (3,)
        State [v_y, gamma, v_x] (m/s, rad/s, m/s).
    u : ndarray (2,)
        Input [F_yf, F_xr] (N).
    A, B : ndarray
        Jacobians A_l (3, 3) and B_l (3, 2) of eq. (9) of system (6) at the equilibrium.
    eigenvalues : ndarray (3,)
        Eigenvalues of A (1/s).
    kind : {"stable", "saddle", "unstable"}
        From :func:`classify`.
    residual : float
        Infinity norm of F(x, u) at the equilibrium (m/s^2, rad/s^2).
    front_slip : float
        Front slip angle alpha_f (rad).
    admissible : bool
        Whether u^eq lies in U (12a): |F_yf| <= mu F_zf (4a) and |F_xr| <= mu F_zr (4b), without
        tolerance (see the module docstring; (4a) holds for every root).
    """

    delta: float
    x: np.ndarray
    u: np.ndarray
    A: np.ndarray = field(repr=False)
    B: np.ndarray = field(repr=False)
    eigenvalues: np.ndarray = field(repr=False)
    kind: EquilibriumKind
    residual: float
    front_slip: float
    admissible: bool

    def as_dict(self) -> dict:
        """JSON-friendly summary (degrees for delta_f, SI otherwise).

        Returns
        -------
        dict
            Keys ``"delta_deg"`` (deg), ``"vx"`` (m/s), ``"x"``, ``"u"`` (lists of float),
            ``"kind"``, ``"eigenvalues_real"`` (real parts, 1/s), ``"residual"`` and ``"admissible"``.
        """
        return {
            "delta_deg": float(np.rad2deg(self.delta)),
            "vx": float(self.x[2]),
            "x": [float(v) for v in self.x],
            "u": [float(v) for v in self.u],
            "kind": self.kind,
            "eigenvalues_real": [float(v) for v in np.real(self.eigenvalues)],
            "residual": self.residual,
            "admissible": self.admissible,
        }


def _longitudinal_force(model: VehicleModel, vy, r, vx, delta):
    """F_xr that zeroes dv_x/dt of eq. (1) at (v_y, gamma, v_x, delta_f) (N)."""
    p = model.params
    Fyf = model.front_force(np.stack(np.broadcast_arrays(vy, r, vx), axis=-1), delta)
    air = p.air_factor * (vx**2 + vy**2)
    return Fyf * np.sin(delta) + p.C_x * air - p.m * vy * r


def _lateral_residual(model: VehicleModel, vy, r, vx, delta):
    """Scaled lateral residuals (dv_y/dt, dgamma/dt) with F_xr eliminated."""
    Fxr = _longitudinal_force(model, vy, r, vx, delta)
    x = np.stack(np.broadcast_arrays(vy, r, vx), axis=-1)
    rates = model.car_rates(x, delta, Fxr)
    return rates[..., 0], rates[..., 1]


def find_equilibria(
    model: VehicleModel,
    delta: float,
    vx: float,
    box: Box | None = None,
    *,
    front_branch: Literal["invertible", "any"] = "invertible",
    inputs: Literal["admissible", "any"] = "admissible",
    grid: tuple[int, int] = (241, 121),
    tol: float = 1e-9,
) -> list[Equilibrium]:
    """All equilibria of the car at steering delta_f (rad) and speed v_x (m/s), eq. (7).

    By default an equilibrium is a root of (1) that is an equilibrium (x^eq, u^eq) of system (6)
    with u^eq in U (12a): front tire on the invertible branch of (5) and |F_xr^eq| <= mu F_zr (4b)
    (module docstring).  ``front_branch="any"`` and ``inputs="any"`` drop either condition.

    Parameters
    ----------
    model : VehicleModel
        The vehicle.
    delta : float
        Steering angle delta_f^eq (rad).
    vx : float
        Longitudinal velocity v_x^eq (m/s), > 0 and inside ``box``.
    box : Box, optional
        State domain searched, X of (12b) by default.
    front_branch : {"invertible", "any"}
        Keep only roots whose front tire is on the invertible branch of (5)
        (the equilibria of system (6)), or every root of (1) (:data:`FRONT_BRANCHES`).
        Default ``"invertible"``.
    inputs : {"admissible", "any"}
        Keep only roots whose input u^eq = [F_yf^eq, F_xr^eq] lies in U (12a), i.e. satisfies the
        friction limits (4a) and (4b), or also those with |F_xr^eq| > mu F_zr
        (:data:`EQUILIBRIUM_INPUTS`); :attr:`Equilibrium.admissible` tells them apart.
        Default ``"admissible"``.
    grid : (int, int)
        Grid resolution (n_vy, n_gamma) in (v_y, gamma) for the sign-change search, two integers >= 2.
        Default (241, 121): steps of 1/6 m/s and 1/60 rad/s over X (12b).
    tol : float
        Residual tolerance (m/s^2, rad/s^2) for accepting a root, a finite number > 0.  Default 1e-9.

    Returns
    -------
    list of Equilibrium
        Sorted by v_y.

    Raises
    ------
    ValueError
        ``delta`` is not finite, ``vx`` is not > 0, ``vx`` is outside the
        v_x bounds of ``box``, ``front_branch`` or ``inputs`` is not one of its
        choices, ``grid`` is not two integers >= 2, or ``tol`` is not a finite number > 0.
    """
    box = state_box() if box is None else box
    _check_choice("front_branch", front_branch, FRONT_BRANCHES)
    _check_choice("inputs", inputs, EQUILIBRIUM_INPUTS)
    grid = _check_grid(grid)
    real = isinstance(tol, (int, float, np.integer, np.floating)) and not isinstance(tol, bool)
    if not (real and np.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be a finite number > 0 (m/s^2, rad/s^2), got {tol!r}")
    if not np.isfinite(delta):
        raise ValueError(f"steering angle delta_f = {delta!r} rad is not finite")
    if not vx > 0:
        raise ValueError(f"longitudinal velocity v_x = {vx!r} m/s must be > 0")
    if not box.lower[2] <= vx <= box.upper[2]:
        raise ValueError(f"v_x = {vx!r} m/s is outside the state box [{box.lower[2]}, {box.upper[2]}]")
    vy_grid = np.linspace(box.lower[0], box.upper[0], grid[0])
    r_grid = np.linspace(box.lower[1], box.upper[1], grid[1])
    VY, R = np.meshgrid(vy_grid, r_grid, indexing="ij")
    g1, g2 = _lateral_residual(model, VY, R, np.full_like(VY, vx), delta)

    def changes(g):  # a sign change of g somewhere on the cell's corners
        c = np.stack([g[:-1, :-1], g[1:, :-1], g[:-1, 1:], g[1:, 1:]])
        return (c.min(axis=0) <= 0) & (c.max(axis=0) >= 0)

    cells = np.argwhere(changes(g1) & changes(g2))

    def residual(z):
        a, b = _lateral_residual(model, np.array(z[0]), np.array(z[1]), np.array(vx), delta)
        return [float(a), float(b)]

    roots: list[np.ndarray] = []
    for i, j in cells:
        z0 = [0.5 * (vy_grid[i] + vy_grid[i + 1]), 0.5 * (r_grid[j] + r_grid[j + 1])]
        sol = so.root(residual, z0, method="hybr", tol=1e-13)
        if not sol.success or np.max(np.abs(residual(sol.x))) > tol:
            continue
        z = sol.x
        if not (box.lower[0] <= z[0] <= box.upper[0] and box.lower[1] <= z[1] <= box.upper[1]):
            continue
        if any(np.allclose(z, q, rtol=0, atol=1e-6) for q in roots):
            continue
        roots.append(z)

    alpha_peak = peak_slip_angle(model.params.B_sf, model.params.C_sf)
    U = input_box(model.params)
    out: list[Equilibrium] = []
    for vy, r in sorted(roots, key=lambda q: q[0]):
        alpha_f, _ = slip_angles(vy, r, vx, delta, model.params)
        if front_branch == "invertible" and abs(alpha_f) > alpha_peak:
            continue
        x = np.array([vy, r, vx])
        Fxr = float(_longitudinal_force(model, np.array(vy), np.array(r), np.array(vx), delta))
        u = np.array([float(model.front_force(x, delta)), Fxr])
        admissible = bool(U.contains(u))  # u^eq in U (12a): (4a) and (4b)
        if inputs == "admissible" and not admissible:
            continue
        A, B = jacobians(model, x, u)
        eig = np.linalg.eigvals(A)
        res = float(np.max(np.abs(model.car_rates(x, delta, Fxr))))
        out.append(Equilibrium(float(delta), x, u, A, B, eig, classify(eig), res, float(alpha_f), admissible))
    return out


def _check_choice(name: str, value: object, choices: tuple[str, ...]) -> None:
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}")


def _check_grid(grid: object) -> tuple[int, int]:
    """``grid`` as two ints >= 2 (n_vy, n_gamma), else a ValueError naming it."""
    try:
        values = tuple(grid)  # type: ignore[arg-type]
    except TypeError:
        values = ()
    if len(values) != 2 or any(isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2 for n in values):
        raise ValueError(f"grid must be two integers >= 2 (n_vy, n_gamma), got {grid!r}")
    return int(values[0]), int(values[1])


def find_equilibrium(
    model: VehicleModel,
    delta: float,
    vx: float,
    kind: EquilibriumKind | None = None,
    near: Sequence[float] | None = None,
    **kwargs,
) -> Equilibrium:
    """The single equilibrium at (delta_f, v_x), e.g. a reference for control, eq. (7).

    Among the roots of :func:`find_equilibria` keep those of ``kind`` (if
    given) and return the unique one, or the one nearest ``near`` =
    [v_y, gamma] (m/s, rad/s).  Raises :class:`ValueError` if none is left, or
    if several are left and ``near`` is not given.

    Parameters
    ----------
    model : VehicleModel
        The vehicle.
    delta : float
        Steering angle delta_f^eq (rad).
    vx : float
        Longitudinal velocity v_x^eq (m/s).
    kind : {"stable", "saddle", "unstable"}, optional
        Keep only equilibria of this kind (:func:`classify`).
    near : sequence of 2 floats, optional
        [v_y (m/s), gamma (rad/s)]; among several equilibria, return the one
        nearest it (Euclidean distance).
    **kwargs
        Passed on to :func:`find_equilibria` (``box``, ``front_branch``, ``inputs``, ``grid``, ``tol``).

    Returns
    -------
    Equilibrium
        The selected equilibrium.

    Raises
    ------
    ValueError
        ``kind`` is not one of :data:`EQUILIBRIUM_KINDS`, no equilibrium (of ``kind``) is found,
        several are found and ``near`` is not given, or :func:`find_equilibria` rejects the arguments.
    """
    if kind is not None:
        _check_choice("kind", kind, EQUILIBRIUM_KINDS)
    found = find_equilibria(model, delta, vx, **kwargs)
    if kind is not None:
        found = [e for e in found if e.kind == kind]
    if not found:
        raise ValueError(
            f"no equilibrium{'' if kind is None else ' of kind ' + kind} at delta_f = "
            f"{np.rad2deg(delta):.4g} deg, v_x = {vx:.4g} m/s inside the state box"
        )
    if len(found) > 1 and near is None:
        listing = "; ".join(f"v_y={e.x[0]:.3f}, gamma={e.x[1]:.3f} ({e.kind})" for e in found)
        raise ValueError(
            f"{len(found)} equilibria at delta_f = {np.rad2deg(delta):.4g} deg: {listing}; pass near=[v_y, gamma]"
        )
    if near is not None:
        target = np.asarray(near, float)
        return min(found, key=lambda e: float(np.linalg.norm(e.x[:2] - target)))
    return found[0]


def equilibrium_sweep(model: VehicleModel, deltas: Sequence[float], vx: float, **kwargs) -> list[Equilibrium]:
    """All equilibria for each steering angle in ``deltas`` (rad) at speed v_x (m/s) (Fig. 2).

    Parameters
    ----------
    model : VehicleModel
        The vehicle.
    deltas : sequence of float
        Steering angles delta_f^eq (rad).
    vx : float
        Longitudinal velocity v_x^eq (m/s).
    **kwargs
        Passed on to :func:`find_equilibria` (``box``, ``front_branch``, ``inputs``, ``grid``, ``tol``).

    Returns
    -------
    list of Equilibrium
        The equilibria of each angle in the order of ``deltas``, each group sorted by v_y.

    Raises
    ------
    ValueError
        :func:`find_equilibria` rejects an angle or ``vx``.
    """
    out: list[Equilibrium] = []
    for delta in deltas:
        out.extend(find_equilibria(model, float(delta), vx, **kwargs))
    return out
