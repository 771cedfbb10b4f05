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
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import casadi as ca
import numpy as np
import scipy.optimize as so

from .constraints import Box, state_box
from .model import VehicleModel
from .tire import peak_slip_angle, slip_angles

__all__ = [
    "Equilibrium",
    "EquilibriumKind",
    "classify",
    "jacobians",
    "find_equilibria",
    "find_equilibrium",
    "equilibrium_sweep",
]

EquilibriumKind = Literal["stable", "saddle", "unstable"]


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

    def as_dict(self) -> dict:
        """JSON-friendly summary (degrees for delta_f, SI otherwise).

        Returns
        -------
        dict
            Keys ``"delta_deg"`` (deg), ``"vx"`` (m/s), ``"x"``, ``"u"`` (lists of float),
            ``"kind"``, ``"eigenvalues_real"`` (real parts, 1/s) and ``"residual"``.
        """
        return {
            "delta_deg": float(np.rad2deg(self.delta)),
            "vx": float(self.x[2]),
            "x": [float(v) for v in self.x],
            "u": [float(v) for v in self.u],
            "kind": self.kind,
            "eigenvalues_real": [float(v) for v in np.real(self.eigenvalues)],
            "residual": self.residual,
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
    grid: tuple[int, int] = (241, 121),
    tol: float = 1e-9,
) -> list[Equilibrium]:
    """All equilibria of the car at steering delta_f (rad) and speed v_x (m/s), eq. (7).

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
        (the equilibria of system (6)), or every root of (1).
    grid : (int, int)
        Grid resolution in (v_y, gamma) for the sign-change search.
    tol : float
        Residual tolerance (m/s^2, rad/s^2) for accepting a root.

    Returns
    -------
    list of Equilibrium
        Sorted by v_y.

    Raises
    ------
    ValueError
        ``delta`` is not finite, ``vx`` is not > 0, or ``vx`` is outside the
        v_x bounds of ``box``.
    """
    box = state_box() if box is None else box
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
    out: list[Equilibrium] = []
    for vy, r in sorted(roots, key=lambda q: q[0]):
        alpha_f, _ = slip_angles(vy, r, vx, delta, model.params)
        if front_branch == "invertible" and abs(alpha_f) > alpha_peak:
            continue
        x = np.array([vy, r, vx])
        Fxr = float(_longitudinal_force(model, np.array(vy), np.array(r), np.array(vx), delta))
        u = np.array([float(model.front_force(x, delta)), Fxr])
        A, B = jacobians(model, x, u)
        eig = np.linalg.eigvals(A)
        res = float(np.max(np.abs(model.car_rates(x, delta, Fxr))))
        out.append(Equilibrium(float(delta), x, u, A, B, eig, classify(eig), res, float(alpha_f)))
    return out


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
        Passed on to :func:`find_equilibria` (``box``, ``front_branch``, ``grid``, ``tol``).

    Returns
    -------
    Equilibrium
        The selected equilibrium.

    Raises
    ------
    ValueError
        No equilibrium (of ``kind``) is found, several are found and ``near``
        is not given, or :func:`find_equilibria` rejects the arguments.
    """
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
        Passed on to :func:`find_equilibria` (``box``, ``front_branch``, ``grid``, ``tol``).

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
