"""The 3-DOF model (1) of a CommonRoad car, and the steady drifts of its STD model; ``p`` is a CommonRoad parameter set.

:func:`fit_vehicle` takes m, I_z, l_f = a, l_r = b from ``p`` and fits the Magic Formula (2) by least squares to the
STD's pure-slip lateral force (camber 0) at each axle's static load; mu is the mean of the axles' -D / F_z, and C_x =
C_y = 0 (the STD has no air resistance). :func:`std_steady_drift` solves for (delta, v, omega_f, omega_r, a) with zero
derivatives of v, psi_dot, beta, omega_f, omega_r at a given sideslip and yaw rate (Powell's hybrid method from several
starts), keeping the root nearest the guess inside the STD's limits with v >= 1 m/s and wheel speeds >= 0.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.optimize as so
from vehiclemodels.utils.tire_model import formula_lateral

from ..vehicle.params import PAPER_PARAMS, VehicleParams
from .std import GRAVITY, measured_state, std_rates

__all__ = [
    "FIT_SLIP_RANGE",
    "FIT_POINTS",
    "TireFit",
    "FittedCar",
    "fit_lateral_tire",
    "fit_vehicle",
    "STDDrift",
    "std_steady_drift",
]

FIT_SLIP_RANGE = 0.6
"""Half-width of the slip-angle range of the tire fit (rad): it holds the rear slip angles of the drifts studied
and the front tire's peak."""

FIT_POINTS = 241
"""Slip angles of the tire fit, evenly spread over the range."""

_DRIFT_EQUATIONS = (3, 5, 6, 7, 8)  # the derivatives that vanish in a steady drift: v, psi_dot, beta, omega_f, omega_r
_MIN_SPEED = 1.0  # m/s: below it the STD blends into its kinematic model
_WHEEL_SCALE = 100.0  # divides the wheel-speed residuals (rad/s^2) to weigh them like the others
# starts around the guess: steering offsets (rad), speed factors, rear spin ratios omega_r R_w / (v cos beta)
_DRIFT_STARTS = tuple(
    (float(np.deg2rad(dd)), fv, spin)
    for dd in (0.0, 5.0, -5.0, 10.0, -10.0)
    for fv in (1.0, 0.8, 1.2)
    for spin in (1.4,)
)


@dataclass(frozen=True)
class TireFit:
    """Least-squares fit of the Magic Formula (2) to one axle's pure-slip Pacejka curve; forces in N.

    Attributes
    ----------
    axle, load
        ``"front"`` or ``"rear"``; its static vertical load F_z.
    B, C, D, mu : float
        Stiffness (1/rad), shape (-) and peak (negative as in Table 1) factors; mu = -D / F_z.
    rms_error, max_error, slip_range : float
        Root-mean-square and largest abs(fit - Pacejka) over the fitted slip angles; their half-width (rad).
    """

    axle: str
    load: float
    B: float
    C: float
    D: float
    mu: float
    rms_error: float
    max_error: float
    slip_range: float

    @property
    def relative_max_error(self) -> float:
        """max_error / abs(D) (-)."""
        return self.max_error / abs(self.D)

    def as_dict(self) -> dict:
        """The fit as recorded in results.json (SI units)."""
        return {
            "load": self.load,
            "B": self.B,
            "C": self.C,
            "D": self.D,
            "mu": self.mu,
            "rms_error": self.rms_error,
            "max_error": self.max_error,
            "relative_max_error": self.relative_max_error,
            "slip_range": self.slip_range,
        }


def _pacejka_lateral(alpha: np.ndarray, load: float, p: Any) -> np.ndarray:
    return np.array([formula_lateral(float(a), 0.0, load, p.tire)[0] for a in alpha])


def fit_lateral_tire(
    p: Any, load: float, axle: str, slip_range: float = FIT_SLIP_RANGE, n_points: int = FIT_POINTS
) -> TireFit:
    """Fit B, C, D of (2) to the STD's pure-slip lateral force at the vertical load ``load`` (N, > 0) on ``n_points``
    (>= 3) slip angles within +-``slip_range`` (rad, > 0), ``axle`` naming the result; ValueError for an argument out of
    its range, RuntimeError if the least-squares solver did not converge.

    Parameters
    ----------
    p : VehicleParameters
    load, slip_range : float
    axle : str
    n_points : int
    """
    if not load > 0 or not slip_range > 0:
        raise ValueError(f"load and slip_range must be > 0, got {load!r} and {slip_range!r}")
    if int(n_points) != n_points or n_points < 3:
        raise ValueError(f"n_points must be an integer >= 3, got {n_points!r}")
    alpha = np.linspace(-slip_range, slip_range, int(n_points))
    force = _pacejka_lateral(alpha, load, p)

    def residual(z: np.ndarray) -> np.ndarray:
        B, C, D = z
        return D * np.sin(C * np.arctan(B * alpha)) - force

    sol = so.least_squares(residual, [10.0, 1.5, -load], x_scale=[10.0, 1.0, load])
    if not sol.success:
        raise RuntimeError(f"tire fit of the {axle} axle did not converge: {sol.message}")
    B, C, D = (float(v) for v in sol.x)
    err = np.abs(sol.fun)
    return TireFit(axle, float(load), B, C, D, -D / load, float(np.sqrt(np.mean(err**2))), float(err.max()), slip_range)


@dataclass(frozen=True)
class FittedCar:
    """The 3-DOF model of a CommonRoad car (:func:`fit_vehicle`).

    Attributes
    ----------
    params : VehicleParams
    front, rear : TireFit
        The axles' fits at their static loads.
    """

    params: VehicleParams
    front: TireFit
    rear: TireFit

    def as_dict(self) -> dict:
        """The fit as recorded in results.json: the model's parameters and both axles' fits."""
        p = self.params
        return {
            "m": p.m,
            "Iz": p.Iz,
            "lf": p.lf,
            "lr": p.lr,
            "mu": p.mu,
            "front": self.front.as_dict(),
            "rear": self.rear.as_dict(),
        }


def fit_vehicle(p: Any, slip_range: float = FIT_SLIP_RANGE) -> FittedCar:
    """The 3-DOF model (1) of a CommonRoad car (module docstring), its tires fitted over +-``slip_range`` (rad);
    ValueError if the fit fails :class:`~drift.vehicle.params.VehicleParams` (e.g. C outside (1, 2)).

    Parameters
    ----------
    p : VehicleParameters
    slip_range : float
    """
    wheelbase = p.a + p.b
    front = fit_lateral_tire(p, p.m * GRAVITY * p.b / wheelbase, "front", slip_range)
    rear = fit_lateral_tire(p, p.m * GRAVITY * p.a / wheelbase, "rear", slip_range)
    params = replace(
        PAPER_PARAMS,
        m=float(p.m),
        Iz=float(p.I_z),
        lf=float(p.a),
        lr=float(p.b),
        g=GRAVITY,
        mu=0.5 * (front.mu + rear.mu),
        B_sf=front.B,
        B_sr=rear.B,
        C_sf=front.C,
        C_sr=rear.C,
        C_x=0.0,
        C_y=0.0,
    )
    return FittedCar(params, front, rear)


@dataclass(frozen=True)
class STDDrift:
    """A steady drift of the STD (:func:`std_steady_drift`)."""

    x: np.ndarray
    """The STD state (9,), at X = Y = psi = 0."""
    acceleration: float
    """The constant acceleration input a (m/s^2); the steering velocity is 0."""
    residual: float
    """Largest abs(derivative) of v, psi_dot, beta (SI per s) and omega_f, omega_r (rad/s^2) at the solution."""

    @property
    def u(self) -> np.ndarray:
        """The STD input [0, a] that holds the drift (rad/s, m/s^2)."""
        return np.array([0.0, self.acceleration])

    @property
    def delta(self) -> float:
        """Front steering angle (rad)."""
        return float(self.x[2])

    @property
    def speed(self) -> float:
        """Speed at the centre of gravity (m/s)."""
        return float(self.x[3])

    @property
    def beta(self) -> float:
        """Sideslip at the centre of gravity (rad)."""
        return float(self.x[6])

    @property
    def state3(self) -> np.ndarray:
        """The 3-DOF state [v_y, gamma, v_x] (m/s, rad/s, m/s) of the drift."""
        return measured_state(self.x)

    def as_dict(self, mass: float) -> dict:
        """The drift as recorded in results.json, the acceleration also as the drive force m a (N).

        Parameters
        ----------
        mass : float
            Vehicle mass m (kg).
        """
        return {
            "x_std": self.x,
            "state": self.state3,
            "beta": self.beta,
            "delta": self.delta,
            "speed": self.speed,
            "acceleration": self.acceleration,
            "drive_force": mass * self.acceleration,
            "residual": self.residual,
        }


def _drift_residual(z: np.ndarray, beta: float, gamma: float, p: Any) -> np.ndarray:
    delta, v, omega_f, omega_r, a = z
    d = std_rates([0.0, 0.0, delta, v, 0.0, gamma, beta, omega_f, omega_r], [0.0, a], p)[list(_DRIFT_EQUATIONS)]
    return d / np.array([1.0, 1.0, 1.0, _WHEEL_SCALE, _WHEEL_SCALE])


def std_steady_drift(
    p: Any, beta: float, gamma: float, delta: float, speed: float, acceleration: float, tol: float = 1e-6
) -> STDDrift:
    """The steady drift of the STD with sideslip ``beta`` and yaw rate ``gamma`` (module docstring); ValueError for
    ``speed`` or ``tol`` not > 0, RuntimeError if no start gives a root within ``tol`` inside the limits.

    Parameters
    ----------
    p : VehicleParameters
    beta, gamma : float (rad, rad/s)
    delta, speed, acceleration : float (rad, m/s, m/s^2)
        The guess.
    tol : float
        Largest residual (SI per s).
    """
    if not speed > 0 or not tol > 0:
        raise ValueError(f"speed and tol must be > 0, got {speed!r} and {tol!r}")
    st, lon = p.steering, p.longitudinal
    found = []
    for d_delta, f_speed, spin in _DRIFT_STARTS:
        v0 = speed * f_speed
        rolling = v0 * np.cos(beta) / p.R_w
        z0 = np.array([delta + d_delta, v0, rolling, spin * rolling, acceleration], dtype=float)
        sol = so.root(_drift_residual, z0, args=(float(beta), float(gamma), p), method="hybr", options={"xtol": 1e-14})
        d, v, wf, wr, a = (float(c) for c in sol.x)
        res = float(np.max(np.abs(_drift_residual(sol.x, beta, gamma, p) * [1, 1, 1, _WHEEL_SCALE, _WHEEL_SCALE])))
        physical = st.min <= d <= st.max and v >= _MIN_SPEED and wf >= 0 and wr >= 0 and abs(a) <= lon.a_max
        if res <= tol and physical:
            found.append((abs(d - delta) + abs(v - speed) / speed, d, v, wf, wr, a, res))
    if not found:
        raise RuntimeError(
            f"no steady drift at beta = {beta!r} rad, gamma = {gamma!r} rad/s near delta = {delta!r} rad, "
            f"v = {speed!r} m/s within the residual {tol!r} (module docstring)"
        )
    _, d, v, wf, wr, a, res = min(found)
    x = np.array([0.0, 0.0, d, v, 0.0, float(gamma), float(beta), wf, wr])
    return STDDrift(x, a, res)
