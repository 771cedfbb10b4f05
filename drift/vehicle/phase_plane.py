"""The lateral phase plane v_y-gamma of the car with delta_f and F_xr held (Section 2.2, Fig. 3).

Trajectories of the car (1), (2a), (3a) by fixed-step RK4, vectorized over the initial states. Throughout, ``delta`` is
the steering angle delta_f held (rad), ``vx`` v_x^eq (m/s, > 0), ``Fxr`` the drive force held (N), and ``longitudinal``
is ``"frozen"`` (default: the classic 2-state plane, v_x held at ``vx``) or ``"free"`` (the 3-state car from ``vx``,
projected on the plane). A trajectory stops when it leaves ``state_set`` (default X of (12b)) or v_x falls below
``vx_min`` (m/s); no NaN is stored.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..reprs import short_repr
from ._plane_integration import (
    LONGITUDINAL,
    VX_MIN,
    check_common,
    check_positive,
    lateral_initial_states,
    leaves,
    outside,
)
from ._plane_integration import rk4_held as _rk4
from .constraints import Box, state_box
from .equilibria import Equilibrium, classify, find_equilibria
from .model import VehicleModel

__all__ = [
    "Longitudinal",
    "PhaseTrajectories",
    "StabilityRegion",
    "DEFAULT_WINDOW",
    "plane_equilibria",
    "phase_trajectories",
    "stability_region",
    "frozen_fixed_point",
    "plane_eigenvalues",
]

Longitudinal = Literal["frozen", "free"]

DEFAULT_WINDOW = Box([-10.0, -1.0], [10.0, 1.0], ["v_y", "gamma"])
"""Window of Fig. 3: v_y in [-10, 10] m/s, gamma in [-1, 1] rad/s."""


def plane_equilibria(model: VehicleModel, delta: float, vx: float, **kwargs) -> list[Equilibrium]:
    """Equilibria (7) at (delta_f, v_x) drawn in the plane: :func:`~drift.vehicle.equilibria.find_equilibria`.

    Parameters
    ----------
    model, delta, vx, **kwargs
        Its arguments.
    """
    return find_equilibria(model, float(delta), float(vx), **kwargs)


def _default_fxr(equilibria: Sequence[Equilibrium], delta: float, vx: float) -> tuple[float, str]:
    """F_xr of the stable equilibrium, else of the equilibrium nearest the origin."""
    stable = [e for e in equilibria if e.kind == "stable"]
    if stable:
        return float(stable[0].u[1]), "stable equilibrium"
    if equilibria:
        e = min(equilibria, key=lambda q: float(np.hypot(q.x[0], q.x[1])))
        return float(e.u[1]), f"{e.kind} equilibrium"
    raise ValueError(
        f"no equilibrium at delta_f = {np.rad2deg(delta):.4g} deg, v_x = {vx:.4g} m/s to take F_xr from; pass Fxr"
    )


@dataclass(frozen=True)
class PhaseTrajectories:
    """Trajectories of the car with delta_f and F_xr held (Fig. 3)."""

    __repr__ = short_repr

    t: np.ndarray
    """Time (s), shape (n_t,)."""
    states: np.ndarray
    """States (n_t, n_traj, 3) (m/s, rad/s, m/s); a stopped trajectory repeats its first state outside X."""
    exit_step: np.ndarray
    """Index into ``t`` at which each trajectory left X, -1 if it never did."""
    exit_reason: tuple[str, ...]
    """First component outside X ("v_y", "gamma", "v_x") of each trajectory, "" if it stayed inside."""
    delta: float
    """Steering angle delta_f (rad)."""
    Fxr: float
    """Drive force F_xr held (N)."""
    longitudinal: str
    """Either "frozen" or "free" (module docstring)."""

    @property
    def left(self) -> np.ndarray:
        """Mask (n_traj,) of the trajectories that left X."""
        return self.exit_step >= 0

    def trajectory(self, j: int) -> np.ndarray:
        """The integrated part (n_j, 3) of trajectory ``j``, up to and including its exit state.

        Parameters
        ----------
        j : int
        """
        n = len(self.t) if self.exit_step[j] < 0 else self.exit_step[j] + 1
        return self.states[:n, j, :]


def phase_trajectories(
    model: VehicleModel,
    delta: float,
    vx: float,
    initial_states: np.ndarray,
    t_final: float,
    dt: float = 0.01,
    Fxr: float | None = None,
    longitudinal: Longitudinal = "frozen",
    *,
    state_set: Box | None = None,
    vx_min: float = VX_MIN,
) -> PhaseTrajectories:
    """Integrate the car from initial lateral states (Fig. 3).

    ValueError for an argument out of range, or if ``Fxr`` is None and no equilibrium gives it.

    Parameters
    ----------
    model : VehicleModel
    delta, vx : float
    initial_states : array (n, 2), finite [v_y, gamma] (m/s, rad/s)
    t_final, dt : float
        Duration and RK4 step (s), 0 < dt <= t_final.
    Fxr : float, optional
        Default: F_xr^eq of the stable equilibrium, else of the one nearest the origin.
    longitudinal : {"frozen", "free"}
    state_set : Box, optional
    vx_min : float
    """
    check_common(delta, vx, t_final, dt, longitudinal)
    box = state_box() if state_set is None else state_set
    x = lateral_initial_states(initial_states, vx)
    if Fxr is None:
        Fxr, _ = _default_fxr(plane_equilibria(model, delta, vx), delta, vx)
    elif not np.isfinite(Fxr):
        raise ValueError(f"F_xr = {Fxr!r} N is not finite")
    frozen = longitudinal == "frozen"
    n_steps = int(round(t_final / dt))
    t = dt * np.arange(n_steps + 1)
    states = np.empty((n_steps + 1, len(x), 3))
    states[0] = x
    where = outside(x, box, vx_min)
    exit_step = np.where(where >= 0, 0, -1)
    reason = np.where(where >= 0, where, -1)
    for k in range(1, n_steps + 1):
        states[k] = states[k - 1]
        active = exit_step < 0
        if not active.any():
            continue
        nxt = _rk4(model, states[k - 1, active], float(delta), float(Fxr), dt, frozen)
        states[k, active] = nxt
        where = outside(nxt, box, vx_min)
        idx = np.flatnonzero(active)[where >= 0]
        exit_step[idx] = k
        reason[idx] = where[where >= 0]
    names = ("v_y", "gamma", "v_x")
    return PhaseTrajectories(
        t=t,
        states=states,
        exit_step=exit_step,
        exit_reason=tuple("" if i < 0 else names[i] for i in reason),
        delta=float(delta),
        Fxr=float(Fxr),
        longitudinal=longitudinal,
    )


# ---------------------------------------------------------------------- stability region
@dataclass(frozen=True)
class StabilityRegion:
    """Estimated stability region: the initial states that reach the stable equilibrium (Fig. 3)."""

    __repr__ = short_repr

    vy: np.ndarray
    """Grid of initial lateral velocities (m/s), shape (n_vy,)."""
    r: np.ndarray
    """Grid of initial yaw rates (rad/s), shape (n_r,)."""
    mask: np.ndarray
    """(n_vy, n_r): whether the trajectory from (vy[i], r[j]) came within ``tol`` of the equilibrium."""
    equilibrium: Equilibrium | None
    """The equilibrium, stable in the plane (:func:`plane_eigenvalues`); None if none is (``notes`` says why)."""
    area_fraction: float
    """Fraction of the grid that converged (-)."""
    left_fraction: float
    """Fraction of the grid that left X (-)."""
    undecided_fraction: float
    """Fraction that did neither by ``t_final`` (-)."""
    delta: float
    """Steering angle delta_f (rad)."""
    vx: float
    """v_x^eq (m/s)."""
    Fxr: float
    """Drive force held (N)."""
    longitudinal: str
    """Either "frozen" or "free"."""
    t_final: float
    """Integration horizon (s)."""
    dt: float
    """RK4 step (s)."""
    tol: tuple[float, float]
    """Convergence tolerance on |v_y - v_y^eq| (m/s) and |gamma - gamma^eq| (rad/s)."""
    notes: str
    """Method notes, and why the region is empty if it is."""

    @property
    def empty(self) -> bool:
        """True if no grid point converges."""
        return not bool(self.mask.any())

    def contains(self, vy: float, r: float) -> bool:
        """Whether the grid point nearest (vy (m/s), r (rad/s)) in each coordinate is in the region.

        Parameters
        ----------
        vy, r : float
        """
        i = int(np.argmin(np.abs(self.vy - vy)))
        j = int(np.argmin(np.abs(self.r - r)))
        return bool(self.mask[i, j])


def stability_region(
    model: VehicleModel,
    delta: float,
    vx: float,
    grid: tuple[int, int] = (200, 200),
    box: Box | None = None,
    t_final: float = 6.0,
    tol: tuple[float, float] = (0.05, 0.005),
    dt: float = 0.02,
    Fxr: float | None = None,
    longitudinal: Longitudinal = "frozen",
    *,
    front_branch: Literal["invertible", "any"] = "invertible",
    state_set: Box | None = None,
    vx_min: float = VX_MIN,
) -> StabilityRegion:
    """Grid estimate of the stability region of the car with delta_f held (Section 2.2, Fig. 3).

    A point has converged once within ``tol`` of the stable equilibrium. ValueError for an argument out of range, a
    ``vx`` outside X, or no fixed point of the plane near the equilibrium for a given ``Fxr``.

    Parameters
    ----------
    model : VehicleModel
    delta, vx : float
    grid : (int, int), grid points (n_vy, n_r), each >= 2
    box : Box, optional
        2-D window [v_y, gamma] of initial states. Default: :data:`DEFAULT_WINDOW`.
    t_final, dt : float
        Longest integration time and RK4 step (s), 0 < dt <= t_final.
    tol : (float, float)
        Convergence tolerance on v_y (m/s) and gamma (rad/s), > 0; "free" compares only these two.
    Fxr : float, optional
        Default: F_xr^eq of the stable equilibrium; for another value the target is the plane's fixed point near it
        (:func:`frozen_fixed_point`), since F_xr acts on the rear friction circle.
    longitudinal : {"frozen", "free"}
    front_branch : {"invertible", "any"}, as in :func:`~drift.vehicle.equilibria.find_equilibria`
    state_set : Box, optional
    vx_min : float
    """
    check_common(delta, vx, t_final, dt, longitudinal)
    grid = tuple(grid)
    if len(grid) != 2 or any(not isinstance(n, (int, np.integer)) or n < 2 for n in grid):
        raise ValueError(f"grid must be two integers >= 2 (n_vy, n_r), got {grid!r}")
    tol = (float(tol[0]), float(tol[1]))
    if not all(np.isfinite(v) and v > 0 for v in tol):
        raise ValueError(f"tol must be two numbers > 0 (m/s, rad/s), got {tol!r}")
    window = DEFAULT_WINDOW if box is None else box
    if window.dim != 2:
        raise ValueError(f"box must be a 2-D window [v_y, gamma], got dimension {window.dim}")
    X = state_box() if state_set is None else state_set
    vy = np.linspace(window.lower[0], window.upper[0], grid[0])
    r = np.linspace(window.lower[1], window.upper[1], grid[1])
    VY, R = np.meshgrid(vy, r, indexing="ij")

    eqs = plane_equilibria(model, delta, vx, front_branch=front_branch)
    # stability in the plane: the car's Jacobian with delta_f and F_xr^eq held, not A_l of (9)
    plane_kinds = [classify(plane_eigenvalues(model, e.delta, e.x, e.u[1])) for e in eqs]
    stable = [e for e, k in zip(eqs, plane_kinds) if k == "stable"]
    kinds = (
        ", ".join(
            f"{k} in the plane ({e.kind} by (9)) at (v_y, gamma) = ({e.x[0]:.3f} m/s, {e.x[1]:.4f} rad/s)"
            for e, k in zip(eqs, plane_kinds)
        )
        or "none"
    )
    base = (
        f"delta_f = {np.rad2deg(delta):.4g} deg, v_x = {vx:.4g} m/s, longitudinal = {longitudinal!r}, "
        f"front_branch = {front_branch!r}; equilibria of (7) in X: {kinds}."
    )
    eq = stable[0] if stable else None
    if Fxr is None and eq is not None:
        Fxr, source = float(eq.u[1]), "stable equilibrium"
    elif Fxr is None:
        try:
            Fxr, source = _default_fxr(eqs, delta, vx)
        except ValueError:
            Fxr, source = 0.0, "no equilibrium, F_xr = 0"
    else:
        if not np.isfinite(Fxr):
            raise ValueError(f"F_xr = {Fxr!r} N is not finite")
        source = "given"
    n = VY.size
    common = dict(
        vy=vy,
        r=r,
        delta=float(delta),
        vx=float(vx),
        Fxr=float(Fxr),
        longitudinal=longitudinal,
        t_final=float(t_final),
        dt=float(dt),
        tol=tol,
    )
    target = None if eq is None else eq.x[:2]
    if eq is not None and Fxr != eq.u[1]:
        # F_xr differs from F_xr^eq: the plane's own fixed point near the equilibrium is the target
        target = frozen_fixed_point(model, delta, vx, Fxr, eq.x[:2])
    x = np.column_stack([VY.ravel(), R.ravel(), np.full(n, vx)])
    status = np.zeros(n, dtype=np.int8)  # 0 running, 1 converged, 2 left X

    def classify_points(idx: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Mark converged (1) and exited (2) points; return the mask of those still running."""
        out = leaves(z, X, vx_min)
        if eq is None:
            near = np.zeros(len(idx), dtype=bool)
        else:
            near = (np.abs(z[:, 0] - target[0]) <= tol[0]) & (np.abs(z[:, 1] - target[1]) <= tol[1])
        status[idx[near]] = 1
        status[idx[out & ~near]] = 2
        return ~(near | out)

    running = classify_points(np.arange(n), x)
    idx, z = np.flatnonzero(running), x[running]  # the running points, integrated as one compact array
    frozen = longitudinal == "frozen"
    n_steps = int(round(t_final / dt))
    for _ in range(n_steps):
        if idx.size == 0:
            break
        z = _rk4(model, z, float(delta), float(Fxr), dt, frozen)
        running = classify_points(idx, z)
        if not running.all():
            idx, z = idx[running], z[running]
    mask = (status == 1).reshape(VY.shape)
    method = f"RK4, dt = {dt:g} s, t_final = {t_final:g} s, F_xr = {Fxr:.1f} N held ({source})."
    if eq is None:
        if front_branch == "invertible":
            why = (
                "no equilibrium of system (6) (front tire on the invertible branch of (5)) is stable "
                "here, so no initial state can converge to one"
            )
        else:
            why = "no root of eq. (7) is stable here, so no initial state can converge to one"
        notes = f"{base} Empty region: {why}. The grid was still integrated to count exits from X; {method}"
    else:
        notes = (
            f"{base} Converged: within tol = ({tol[0]:g} m/s, {tol[1]:g} rad/s) of the stable equilibrium "
            f"({target[0]:.3f} m/s, {target[1]:.4f} rad/s) before t_final; {method}"
        )
    return StabilityRegion(
        mask=mask,
        equilibrium=eq,
        area_fraction=float(mask.mean()),
        left_fraction=float(np.mean(status == 2)),
        undecided_fraction=float(np.mean(status == 0)),
        notes=notes,
        **common,
    )


def frozen_fixed_point(model: VehicleModel, delta: float, vx: float, Fxr: float, guess: Sequence[float]) -> np.ndarray:
    """Fixed point [v_y (m/s), gamma (rad/s)] of the frozen plane nearest ``guess``: dv_y/dt = dgamma/dt = 0 of (1).

    ValueError if ``vx`` <= 0 or the root finder fails (residual > 1e-8); :class:`~drift.errors.DomainError` if
    ``delta`` or ``Fxr`` is not finite.

    Parameters
    ----------
    model : VehicleModel
    delta, vx, Fxr : float
    guess : 2 floats, the root finder's start [v_y, gamma]
    """
    check_positive("longitudinal velocity vx", vx)

    def f(z: np.ndarray) -> np.ndarray:
        return model.car_rates(np.array([z[0], z[1], vx]), delta, Fxr)[:2]

    from scipy.optimize import root  # on first use: slow to import

    sol = root(f, np.asarray(guess, dtype=float), method="hybr", tol=1e-13)
    if not sol.success or np.max(np.abs(f(sol.x))) > 1e-8:
        raise ValueError(f"no fixed point of the frozen plane found near {guess!r}: {sol.message}")
    return sol.x


def plane_eigenvalues(
    model: VehicleModel, delta: float, x: Sequence[float], Fxr: float, longitudinal: Longitudinal = "frozen"
) -> np.ndarray:
    """Eigenvalues (1/s) of the car's Jacobian at state x with delta_f and F_xr held, by CasADi AD.

    Unlike A_l of (9), which holds the force input F_yf of (6), this linearizes the car of the phase plane: its (v_y,
    gamma) block for "frozen", the whole 3x3 Jacobian for "free".

    Parameters
    ----------
    model : VehicleModel
    delta, Fxr : float
    x : 3 floats [v_y, gamma, v_x] (m/s, rad/s, m/s)
    longitudinal : {"frozen", "free"}
    """
    if longitudinal not in LONGITUDINAL:
        raise ValueError(f"longitudinal must be one of {LONGITUDINAL}, got {longitudinal!r}")
    import casadi as ca

    F = model.casadi_car_rates()
    z = ca.SX.sym("z", 3)
    jac = ca.Function("J", [z], [ca.jacobian(F(z, ca.vertcat(float(delta), float(Fxr))), z)])
    J = np.array(jac(np.asarray(x, dtype=float)).full())
    return np.linalg.eigvals(J[:2, :2] if longitudinal == "frozen" else J)
