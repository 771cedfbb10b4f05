"""Equilibria (7) of the vehicle, their Jacobians (8)-(9) and kinds (Fig. 2).

At delta_f and v_x set in advance (Section 2.2), an equilibrium is a root (v_y, gamma, F_xr) of (1) with the front
force of (2a), (3a): F_xr is eliminated (the longitudinal equation is linear in it), the lateral equations are solved on
a grid over X (12b) with Newton polishing. A root is an equilibrium of (6) only with its front tire on the invertible
branch of (5) (``front_branch``), an admissible operating point only with u^eq in U (12a) (``inputs``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import casadi as ca
import numpy as np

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
"""The kinds of :func:`classify`."""

FRONT_BRANCHES: tuple[str, ...] = ("invertible", "any")
"""Choices of ``front_branch`` in :func:`find_equilibria`."""

EQUILIBRIUM_INPUTS: tuple[str, ...] = ("admissible", "any")
"""Choices of ``inputs`` in :func:`find_equilibria`."""


def classify(eigenvalues: Sequence[complex], tol: float = 1e-9) -> EquilibriumKind:
    """Kind by the eigenvalues of A_l (9): "stable" if all real parts < -tol, "unstable" if all > tol, else "saddle".

    Parameters
    ----------
    eigenvalues : sequence of complex
    tol : float (1/s), default 1e-9
    """
    re = np.real(np.asarray(eigenvalues))
    if np.all(re < -tol):
        return "stable"
    if np.all(re > tol):
        return "unstable"
    return "saddle"


def jacobians(model: VehicleModel, x: Sequence[float], u: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians A_l = dF/dx (3, 3) and B_l = dF/du (3, 2) of system (6) at (x, u), eq. (9), by CasADi AD.

    Parameters
    ----------
    model : VehicleModel
    x : 3 floats [v_y, gamma, v_x] (m/s, rad/s, m/s)
    u : 2 floats [F_yf, F_xr] (N)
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
    """An equilibrium (x^eq, u^eq) of system (6), eq. (7)."""

    delta: float
    """Steering angle delta_f^eq (rad)."""
    x: np.ndarray
    """State [v_y, gamma, v_x] (m/s, rad/s, m/s)."""
    u: np.ndarray
    """Input [F_yf, F_xr] (N)."""
    A: np.ndarray = field(repr=False)
    """Jacobian A_l (3, 3) of (9)."""
    B: np.ndarray = field(repr=False)
    """Jacobian B_l (3, 2) of (9)."""
    eigenvalues: np.ndarray = field(repr=False)
    """Eigenvalues of A (1/s)."""
    kind: EquilibriumKind
    """From :func:`classify`."""
    residual: float
    """Infinity norm of F(x, u) (m/s^2, rad/s^2)."""
    front_slip: float
    """Front slip angle alpha_f (rad)."""
    admissible: bool
    """Whether u lies in U (12a), without tolerance."""

    def as_dict(self) -> dict:
        """JSON summary of the fields, ``delta_deg`` in deg and ``eigenvalues_real`` the real parts (1/s)."""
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
    """All equilibria (7) of the car at delta_f and v_x, sorted by v_y; ValueError for an argument out of range.

    Parameters
    ----------
    model : VehicleModel
    delta : float (rad)
    vx : float (m/s), > 0 and inside ``box``
    box : Box, optional, the state domain searched, default X of (12b)
    front_branch : {"invertible", "any"}, default "invertible"
        Keep only roots with the front tire on the invertible branch of (5), or every root of (1).
    inputs : {"admissible", "any"}, default "admissible"
        Keep only roots with u^eq in U (12a), or also those with |F_xr^eq| > mu F_zr.
    grid : (int, int), default (241, 121)
        Grid (n_vy, n_gamma) of the sign-change search, each >= 2; the default has steps of 1/6 m/s and 1/60 rad/s on X.
    tol : float (m/s^2, rad/s^2), default 1e-9
        Largest residual of an accepted root, > 0.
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
        from scipy.optimize import root  # on first use: slow to import

        sol = root(residual, z0, method="hybr", tol=1e-13)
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
    """``grid`` as two ints >= 2, else a ValueError naming it."""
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
    """The single equilibrium (7) at (delta_f, v_x) of ``kind``, or the one nearest ``near``: e.g. a reference.

    ValueError if none is left, if several are and ``near`` is not given, or as :func:`find_equilibria`.

    Parameters
    ----------
    model : VehicleModel
    delta, vx : float (rad, m/s)
    kind : {"stable", "saddle", "unstable"}, optional
    near : 2 floats [v_y, gamma] (m/s, rad/s), optional
    **kwargs
        Passed to :func:`find_equilibria`.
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
    """The equilibria of each steering angle of ``deltas`` (rad) at speed ``vx`` (m/s), in that order (Fig. 2).

    Parameters
    ----------
    deltas : sequence of float
    model, vx, **kwargs
        As in :func:`find_equilibria`.
    """
    out: list[Equilibrium] = []
    for delta in deltas:
        out.extend(find_equilibria(model, float(delta), vx, **kwargs))
    return out
