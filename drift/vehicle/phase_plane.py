"""Lateral phase plane v_y-gamma of the car with the steering angle held, Section 2.2, Fig. 3.

The phase plane shows how the *uncontrolled* car moves when the steering angle
delta_f is held: trajectories of eq. (1) with the front force from the tire
(2a), (3a) (the physical car, :meth:`drift.vehicle.model.VehicleModel.car_rates`),
integrated by a fixed-step classical RK4 that is vectorized over all initial
states at once.

Treatment of v_x and F_xr (``longitudinal``)
--------------------------------------------
``"frozen"`` (default)
    The classic 2-state lateral phase plane: v_x is held at v_x^eq and
    dv_x/dt is dropped.  The drive force F_xr is held constant (the value of
    the equilibrium, or a given value); it still enters the lateral dynamics
    through the rear friction circle (4c).
``"free"``
    The full 3-state car with F_xr held constant; v_x starts at v_x^eq and
    evolves; trajectories are projected on the v_y-gamma plane.

With F_xr held at the value of one equilibrium, that equilibrium is a fixed
point of both variants; the other equilibria of eq. (7), each with its own
F_xr^eq, are fixed points of the frozen plane only up to the effect of the
different F_xr on the rear friction circle (:func:`frozen_fixed_point` gives
the fixed point of the plane itself).

Stopping rules.  A trajectory stops (and is never integrated further) when it
leaves the state set X of (12b) or when v_x falls below ``vx_min``; no NaN is
ever produced or stored.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.optimize as so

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
"""Plotted window of Fig. 3: v_y in [-10, 10] m/s, gamma in [-1, 1] rad/s."""


def plane_equilibria(model: VehicleModel, delta: float, vx: float, **kwargs) -> list[Equilibrium]:
    """Equilibria of eq. (7) at (delta_f (rad), v_x (m/s)) drawn in the plane (Fig. 2 markers).

    A thin wrapper of :func:`drift.vehicle.equilibria.find_equilibria`; keyword
    arguments (e.g. ``front_branch="any"``) are passed on.

    Parameters
    ----------
    model : VehicleModel
        The vehicle.
    delta : float
        Steering angle delta_f^eq (rad).
    vx : float
        Longitudinal velocity v_x^eq (m/s), > 0.
    **kwargs
        Passed on to :func:`~drift.vehicle.equilibria.find_equilibria` (``box``, ``front_branch``, ``grid``, ``tol``).

    Returns
    -------
    list of Equilibrium
        Sorted by v_y.

    Raises
    ------
    ValueError
        ``delta`` is not finite, ``vx`` is not > 0, or ``vx`` is outside the v_x
        bounds of the searched box (X of (12b) by default).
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
    """Trajectories of the car with delta_f and F_xr held, in the v_y-gamma plane (Fig. 3).

    Attributes
    ----------
    t : ndarray (n_t,)
        Time (s).
    states : ndarray (n_t, n_traj, 3)
        States [v_y (m/s), gamma (rad/s), v_x (m/s)].  After a trajectory
        stops, its last state (the first one outside X) is repeated; use
        :meth:`trajectory` for the integrated part.  Never NaN.
    exit_step : ndarray (n_traj,) of int
        Index into ``t`` at which a trajectory left X, -1 if it never did.
    exit_reason : tuple of str
        Name of the first component outside X (``"v_y"``, ``"gamma"``,
        ``"v_x"``), ``""`` for trajectories that stayed inside.
    delta : float
        Steering angle delta_f (rad).
    Fxr : float
        Drive force F_xr held (N).
    longitudinal : {"frozen", "free"}
        Treatment of v_x (module docstring).
    """

    t: np.ndarray
    states: np.ndarray
    exit_step: np.ndarray
    exit_reason: tuple[str, ...]
    delta: float
    Fxr: float
    longitudinal: str

    @property
    def left(self) -> np.ndarray:
        """Boolean mask (n_traj,): which trajectories left the state set X."""
        return self.exit_step >= 0

    @property
    def exit_time(self) -> np.ndarray:
        """Time (s) at which each trajectory left X; ``inf`` for those that stayed."""
        return np.where(self.left, self.t[np.maximum(self.exit_step, 0)], np.inf)

    def trajectory(self, j: int) -> np.ndarray:
        """The integrated part (n_j, 3) of trajectory j, up to and including its exit state.

        Parameters
        ----------
        j : int
            Index of the trajectory (second axis of ``states``).

        Returns
        -------
        ndarray (n_j, 3)
            States [v_y (m/s), gamma (rad/s), v_x (m/s)]; n_j = n_t if the trajectory never left X.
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
    """Integrate the car with delta_f and F_xr held from initial lateral states, Fig. 3.

    Parameters
    ----------
    model : VehicleModel
        The vehicle, eq. (1) with tires (2)-(4).
    delta : float
        Steering angle delta_f held (rad).
    vx : float
        Longitudinal velocity v_x^eq (m/s), > 0: held (``"frozen"``) or initial (``"free"``).
    initial_states : array (n, 2)
        Initial [v_y (m/s), gamma (rad/s)].
    t_final : float
        Duration (s), > 0.
    dt : float
        Fixed RK4 step (s), > 0.
    Fxr : float, optional
        Drive force F_xr held (N).  Default: F_xr^eq of the stable equilibrium
        at (delta_f, v_x), else of the equilibrium nearest the origin.
    longitudinal : {"frozen", "free"}
        Treatment of v_x, see the module docstring.
    state_set : Box, optional
        Set X of (12b) whose exit stops a trajectory.
    vx_min : float
        A trajectory whose v_x falls below this (m/s) is stopped too.

    Returns
    -------
    PhaseTrajectories

    Raises
    ------
    ValueError
        ``delta`` is not finite; ``vx``, ``t_final`` or ``dt`` is not a finite
        number > 0; ``dt`` > ``t_final``; ``longitudinal`` is not ``"frozen"`` or
        ``"free"``; ``initial_states`` is not of shape (n, 2), is empty or is not
        finite; ``Fxr`` is not finite; or ``Fxr`` is None and there is no
        equilibrium to take it from (or ``vx`` is outside the v_x bounds of X (12b)).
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
    """Estimated stability region: initial states converging to the stable equilibrium (Fig. 3).

    Attributes
    ----------
    vy : ndarray (n_vy,)
        Grid of initial lateral velocities (m/s).
    r : ndarray (n_r,)
        Grid of initial yaw rates (rad/s).
    mask : ndarray (n_vy, n_r) of bool
        ``mask[i, j]`` is True if the trajectory from (vy[i], r[j]) reached
        the stable equilibrium within ``tol`` before ``t_final``.
    equilibrium : Equilibrium or None
        The stable equilibrium used, stable in the plane (eigenvalues of
        :func:`plane_eigenvalues`); None when there is none (then ``mask`` is
        all False and ``notes`` says why).
    area_fraction : float
        Fraction of the grid inside the region (-).
    left_fraction : float
        Fraction of the grid whose trajectory left X (-).
    undecided_fraction : float
        Fraction that neither converged nor left by ``t_final`` (-).
    delta : float
        Steering angle delta_f (rad).
    vx : float
        v_x^eq (m/s).
    Fxr : float
        Drive force held (N).
    longitudinal : {"frozen", "free"}
        Treatment of v_x.
    t_final, dt : float
        Integration horizon and step (s).
    tol : (float, float)
        Convergence tolerance on |v_y - v_y^eq| (m/s) and |gamma - gamma^eq| (rad/s).
    notes : str
        Method notes, including why the region is empty if it is.
    """

    vy: np.ndarray
    r: np.ndarray
    mask: np.ndarray
    equilibrium: Equilibrium | None
    area_fraction: float
    left_fraction: float
    undecided_fraction: float
    delta: float
    vx: float
    Fxr: float
    longitudinal: str
    t_final: float
    dt: float
    tol: tuple[float, float]
    notes: str

    @property
    def empty(self) -> bool:
        """True if no grid point converges to a stable equilibrium."""
        return not bool(self.mask.any())

    def contains(self, vy: float, r: float) -> bool:
        """Whether the grid cell nearest (v_y (m/s), gamma (rad/s)) is in the region.

        Parameters
        ----------
        vy : float
            Initial lateral velocity v_y (m/s).
        r : float
            Initial yaw rate gamma (rad/s).

        Returns
        -------
        bool
            ``mask`` at the grid point nearest in each coordinate.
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
    """Grid estimate of the stability region of the car with delta_f held, Section 2.2, Fig. 3.

    Every grid point of ``box`` is integrated at once (vectorized RK4 with
    step ``dt``).  A point counts as converged as soon as it is within ``tol``
    of the stable equilibrium; converged points and points that left X are
    dropped from the integration, which stops early when none is left.

    Parameters
    ----------
    model : VehicleModel
        The vehicle.
    delta : float
        Steering angle delta_f held (rad).
    vx : float
        v_x^eq (m/s), > 0.
    grid : (int, int)
        Number of grid points (n_vy, n_r), each >= 2.
    box : Box, optional
        2-D window [v_y (m/s), gamma (rad/s)] of initial states; :data:`DEFAULT_WINDOW`.
    t_final : float
        Longest integration time (s), > 0.
    tol : (float, float)
        Convergence tolerance on v_y (m/s) and gamma (rad/s), > 0.
    dt : float
        RK4 step (s), > 0.
    Fxr : float, optional
        Drive force held (N); default F_xr^eq of the stable equilibrium.  For
        another value the target is the plane's fixed point near it
        (:func:`frozen_fixed_point`).
    longitudinal : {"frozen", "free"}
        Treatment of v_x (module docstring).  In ``"free"`` only v_y and
        gamma are compared with ``tol``.
    front_branch : {"invertible", "any"}
        Which roots of eq. (7) count (see :func:`drift.vehicle.equilibria.find_equilibria`):
        by default the equilibria of system (6), with the front tire on the
        invertible branch of (5).
    state_set : Box, optional
        Set X (12b) whose exit stops a trajectory.
    vx_min : float
        Lowest v_x (m/s) before a trajectory is stopped.

    Returns
    -------
    StabilityRegion

    Raises
    ------
    ValueError
        ``delta`` is not finite; ``vx``, ``t_final`` or ``dt`` is not a finite
        number > 0; ``dt`` > ``t_final``; ``longitudinal`` is not ``"frozen"`` or
        ``"free"``; ``grid`` is not two integers >= 2; ``tol`` is not two finite
        numbers > 0; ``box`` is not 2-D; ``Fxr`` is not finite; ``vx`` is outside
        the v_x bounds of X (12b) searched by :func:`plane_equilibria`; or, for a
        given ``Fxr`` other than F_xr^eq, :func:`frozen_fixed_point` finds no fixed point.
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
    """Fixed point [v_y (m/s), gamma (rad/s)] of the frozen plane nearest ``guess``.

    Solves dv_y/dt = dgamma/dt = 0 of eq. (1) at v_x, delta_f (rad) and F_xr
    (N) held.  Raises :class:`ValueError` if the root finder fails.

    Parameters
    ----------
    model : VehicleModel
        The vehicle.
    delta : float
        Steering angle delta_f held (rad).
    vx : float
        Longitudinal velocity v_x held (m/s), > 0.
    Fxr : float
        Drive force F_xr held (N).
    guess : sequence of 2 floats
        Starting point [v_y (m/s), gamma (rad/s)] of the root finder.

    Returns
    -------
    ndarray (2,)
        Fixed point [v_y (m/s), gamma (rad/s)], residual <= 1e-8.

    Raises
    ------
    ValueError
        ``vx`` is not a finite number > 0, or the root finder fails (not
        converged or residual > 1e-8).
    DomainError
        ``delta`` or ``Fxr`` is not finite (:class:`drift.errors.DomainError`).
    """
    check_positive("longitudinal velocity vx", vx)

    def f(z: np.ndarray) -> np.ndarray:
        return model.car_rates(np.array([z[0], z[1], vx]), delta, Fxr)[:2]

    sol = so.root(f, np.asarray(guess, dtype=float), method="hybr", tol=1e-13)
    if not sol.success or np.max(np.abs(f(sol.x))) > 1e-8:
        raise ValueError(f"no fixed point of the frozen plane found near {guess!r}: {sol.message}")
    return sol.x


def plane_eigenvalues(
    model: VehicleModel, delta: float, x: Sequence[float], Fxr: float, longitudinal: Longitudinal = "frozen"
) -> np.ndarray:
    """Eigenvalues (1/s) of the car's Jacobian with delta_f (rad) and F_xr (N) held, at state x.

    Unlike A_l of eq. (9), which holds the force input F_yf of system (6), this
    linearizes the physical car of the phase plane, whose front force follows
    the tire (2a), (3a).  ``"frozen"`` gives the 2x2 (v_y, gamma) block,
    ``"free"`` the full 3x3 Jacobian.  Computed by CasADi AD.

    Parameters
    ----------
    model : VehicleModel
        The vehicle; its :meth:`~drift.vehicle.model.VehicleModel.casadi_car_rates` is differentiated.
    delta : float
        Steering angle delta_f held (rad).
    x : sequence of 3 floats
        State [v_y, gamma, v_x] (m/s, rad/s, m/s) at which the Jacobian is taken.
    Fxr : float
        Drive force F_xr held (N).
    longitudinal : {"frozen", "free"}
        Treatment of v_x (module docstring).

    Returns
    -------
    ndarray (2,) or (3,)
        Eigenvalues (1/s) of the 2x2 (``"frozen"``) or 3x3 (``"free"``) Jacobian, as
        returned by :func:`numpy.linalg.eigvals` (complex unless all are real).

    Raises
    ------
    ValueError
        ``longitudinal`` is not ``"frozen"`` or ``"free"``.
    """
    if longitudinal not in LONGITUDINAL:
        raise ValueError(f"longitudinal must be one of {LONGITUDINAL}, got {longitudinal!r}")
    import casadi as ca

    F = model.casadi_car_rates()
    z = ca.SX.sym("z", 3)
    jac = ca.Function("J", [z], [ca.jacobian(F(z, ca.vertcat(float(delta), float(Fxr))), z)])
    J = np.array(jac(np.asarray(x, dtype=float)).full())
    return np.linalg.eigvals(J[:2, :2] if longitudinal == "frozen" else J)
