"""The transformed (shifted) system, eqs. (13)-(17), and its linearization (21)-(22).

Deviation coordinates put the reference equilibrium at the origin:
dx = x - x_ref, du = u - u_ref (13).  :class:`TransformedSystem` is the
discrete map dx(k+1) = f~(dx(k), du(k)) of (15), obtained by discretizing
(14), dx' = F~(dx, du) = F(x_ref + dx, u_ref + du), with the sampling time T_s.

The paper says that (11) is obtained from (6) "using the Runge-Kutta method",
but not how (14) is discretized into (15) nor how (22) is computed.  The
readings (``discretization``, :data:`DISCRETIZATIONS`):

``"rk4"`` (the default)
    One classical RK4 step of length T_s, the map of (11) shifted by the
    reference; (22) is its Jacobian (CasADi's automatic differentiation).
``"euler"``
    Explicit Euler on (14): f~(dx, du) = dx + T_s F~(dx, du); its Jacobians are
    A^ = I + T_s A_c, B^ = T_s B_c, with (A_c, B_c) the Jacobians of F~.
``"zoh"``
    The exact flow of (14) over T_s with the input held (zero-order hold),
    integrated by :data:`ZOH_SUBSTEPS` classical RK4 sub-steps of length
    T_s / :data:`ZOH_SUBSTEPS`, one CasADi expression that :meth:`TransformedSystem.step`
    evaluates too (with domain checks on the state, the input and the result).
    Against scipy's DOP853 at rtol = atol = 1e-13 (150 random points at each
    of the references (36) and (43)), the largest deviation of a state
    component (m/s, rad/s) is 4e-15 in the DMDc data box of Section 4.2 (one
    RK4 step: 5.5e-11), and 3.5e-13 over |dx| <= (5 m/s, 0.5 rad/s, 5 m/s),
    |du| <= 1400 N where the right-hand side is smooth over the step (one
    RK4 step: 2.3e-8).  On the few steps over which the rear force crosses the
    saturation of the ``"clip"`` reading of (4c), a corner of the right-hand
    side, the sub-steps lose the order of RK4: up to 4e-8 there (one RK4
    step: 3.5e-5).  Its linearization at the
    origin is the exact ZOH discretization of the continuous linearization,
    A^ = expm(A_c T_s), B^ = int_0^T_s expm(A_c s) ds B_c, from the matrix
    exponential of the augmented matrix [[A_c, B_c], [0, 0]] T_s (the origin
    is an equilibrium, so this is the Jacobian of the exact flow there).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Literal

import casadi as ca
import numpy as np
import scipy.linalg as sla

from ..errors import DomainError
from .constraints import Box, input_box, state_box
from .equilibria import Equilibrium
from .model import SAMPLE_TIME, VehicleModel, rk4_step

__all__ = ["Discretization", "DISCRETIZATIONS", "ZOH_SUBSTEPS", "TransformedSystem"]

Discretization = Literal["rk4", "euler", "zoh"]
"""How (14) is discretized into (15): one RK4 step, explicit Euler, or the exact flow with the input held."""

DISCRETIZATIONS: tuple[str, ...] = ("rk4", "euler", "zoh")
"""The values of :data:`Discretization`."""

ZOH_SUBSTEPS = 16
"""RK4 sub-steps per sampling interval of the ``"zoh"`` map (its accuracy is in the module docstring)."""


@dataclass(frozen=True)
class TransformedSystem:
    """Discrete transformed system f~ of eq. (15) around a reference equilibrium.

    Parameters
    ----------
    model : VehicleModel
        Vehicle model whose equilibrium is the reference.
    x_ref : sequence of 3 floats
        Reference state [v_y, gamma, v_x] (m/s, rad/s, m/s).
    u_ref : sequence of 2 floats
        Reference input [F_yf, F_xr] (N).
    Ts : float
        Sampling time (s), 0.01 in the paper.
    equilibrium_tol : float
        Largest accepted |F(x_ref, u_ref)| (m/s^2, rad/s^2); a reference that
        is not an equilibrium raises :class:`ValueError`.
    discretization : {"rk4", "euler", "zoh"}
        How (14) is discretized into (15) and (22) computed (module docstring).
        Default ``"rk4"``: one RK4 step, as the paper says of (11).

    Raises
    ------
    ValueError
        ``Ts`` is not > 0, ``x_ref`` is outside X of (12b), ``u_ref`` is outside
        U of (12a), a component of |F(x_ref, u_ref)| exceeds ``equilibrium_tol``,
        or ``discretization`` is not one of :data:`DISCRETIZATIONS`.
    DomainError
        ``x_ref`` has v_x = 0, where eq. (6) is not defined (:class:`drift.errors.DomainError`).
    """

    model: VehicleModel
    x_ref: np.ndarray
    u_ref: np.ndarray
    Ts: float = SAMPLE_TIME
    equilibrium_tol: float = 1e-6
    discretization: Discretization = "rk4"
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        x_ref = np.asarray(self.x_ref, dtype=float).reshape(3)
        u_ref = np.asarray(self.u_ref, dtype=float).reshape(2)
        object.__setattr__(self, "x_ref", x_ref)
        object.__setattr__(self, "u_ref", u_ref)
        if self.discretization not in DISCRETIZATIONS:
            raise ValueError(f"discretization must be one of {DISCRETIZATIONS}, got {self.discretization!r}")
        if not self.Ts > 0:
            raise ValueError(f"sampling time Ts must be > 0, got {self.Ts!r}")
        state_box().require(x_ref, "reference state x_ref")
        input_box(self.model.params).require(u_ref, "reference input u_ref")
        res = np.abs(self.model.rates(x_ref, u_ref))
        if np.max(res) > self.equilibrium_tol:
            raise ValueError(
                f"reference (x_ref={x_ref}, u_ref={u_ref}) is not an equilibrium of the model: "
                f"|F(x_ref, u_ref)| = {res} exceeds {self.equilibrium_tol}"
            )

    @classmethod
    def from_equilibrium(
        cls, model: VehicleModel, eq: Equilibrium, Ts: float = SAMPLE_TIME, discretization: Discretization = "rk4"
    ) -> TransformedSystem:
        """Transformed system around an :class:`~drift.vehicle.equilibria.Equilibrium`.

        Parameters
        ----------
        model : VehicleModel
            Vehicle model of which ``eq`` is an equilibrium.
        eq : Equilibrium
            Reference equilibrium; its ``x`` and ``u`` become ``x_ref`` and ``u_ref``.
        Ts : float
            Sampling time (s), 0.01 in the paper.
        discretization : {"rk4", "euler", "zoh"}
            Reading of the discretization of (15); default ``"rk4"``.

        Returns
        -------
        TransformedSystem
            With the default ``equilibrium_tol``.

        Raises
        ------
        ValueError
            As the constructor.
        """
        return cls(model, eq.x, eq.u, Ts, discretization=discretization)

    # ------------------------------------------------------------------ maps
    def _continuous(self, dx: Any, du: Any) -> Any:
        """F~(dx, du) of (14) on NumPy arrays (..., 3), (..., 2)."""
        return self.model.rates(self.x_ref + dx, self.u_ref + du)

    def step(self, dx: np.ndarray, du: np.ndarray) -> np.ndarray:
        """dx(k+1) = f~(dx(k), du(k)), eq. (15) (NumPy, vectorized over leading axes).

        Parameters
        ----------
        dx : array (..., 3)
            Deviation states x - x_ref, eq. (13) (m/s, rad/s, m/s).
        du : array (..., 2)
            Deviation inputs u - u_ref, eq. (13) (N), held over the step.

        Returns
        -------
        ndarray (..., 3)
            Deviation states after one sampling interval ``Ts`` of the map of ``discretization``.

        Raises
        ------
        ValueError, DomainError
            As :meth:`drift.vehicle.model.VehicleModel.step`, e.g. for v_x = v_x^ref + dv_x <= 0.
        """
        if self.discretization == "rk4":
            return (
                self.model.step(self.x_ref + np.asarray(dx, float), self.u_ref + np.asarray(du, float), self.Ts)
                - self.x_ref
            )
        dx, du = np.asarray(dx, float), np.asarray(du, float)
        if self.discretization == "euler":
            return dx + self.Ts * self._continuous(dx, du)
        # "zoh": the sub-stepped flow of casadi_step, evaluated by CasADi (in NumPy it would take 4 ZOH_SUBSTEPS
        # array calls of the model per step, ~10x slower); the model checks the state and the input, the result is
        # checked for v_x > 0 and finiteness (the intermediate stages are not checked).
        self._continuous(dx, du)
        lead = np.broadcast_shapes(dx.shape[:-1], du.shape[:-1])
        a = np.broadcast_to(dx, lead + (3,)).reshape(-1, 3).T
        b = np.broadcast_to(du, lead + (2,)).reshape(-1, 2).T
        n = a.shape[1]
        if ("map", n) not in self._cache:
            self._cache[("map", n)] = self.casadi_step if n == 1 else self.casadi_step.map(n)
        out = np.array(self._cache[("map", n)](a, b).full()).T.reshape(lead + (3,))
        x = self.x_ref + out
        if not (np.all(np.isfinite(x)) and np.all(x[..., 2] > 0)):
            raise DomainError(f"the zero-order-hold step leaves the model's domain (v_x > 0, finite): {x}")
        return out

    @cached_property
    def casadi_step(self) -> ca.Function:
        """CasADi function ``f~(dx[3], du[2]) -> dx+[3]`` of eq. (15), the map of ``discretization``."""
        dx, du = ca.SX.sym("dx", 3), ca.SX.sym("du", 2)
        if self.discretization == "rk4":
            f = self.model.casadi_step(self.Ts)
            nxt = f(self.x_ref + dx, self.u_ref + du) - self.x_ref
        else:
            F = self.model.casadi_rates()
            xr, ur = ca.DM(self.x_ref), ca.DM(self.u_ref)
            rhs = lambda a, b: F(xr + a, ur + b)  # noqa: E731
            if self.discretization == "euler":
                nxt = dx + self.Ts * rhs(dx, du)
            else:
                nxt, h = dx, self.Ts / ZOH_SUBSTEPS
                for _ in range(ZOH_SUBSTEPS):
                    nxt = rk4_step(rhs, nxt, du, h)
        return ca.Function("f_tilde", [dx, du], [nxt], ["dx", "du"], ["dx_next"])

    def continuous_linearization(
        self, dx: Sequence[float] | None = None, du: Sequence[float] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Jacobians (A_c, B_c) of F~ of the continuous system (14) at (dx, du), the origin by default.

        Parameters
        ----------
        dx : sequence of 3 floats, optional
            Deviation state (m/s, rad/s, m/s); zero by default.
        du : sequence of 2 floats, optional
            Deviation input (N); zero by default.

        Returns
        -------
        A_c : ndarray (3, 3)
            d F~ / d dx (1/s, ...).
        B_c : ndarray (3, 2)
            d F~ / d du (m/s^2 per N, ...).
        """
        dx = np.zeros(3) if dx is None else np.asarray(dx, float)
        du = np.zeros(2) if du is None else np.asarray(du, float)
        if "jac_c" not in self._cache:
            F = self.model.casadi_rates()
            a, b = ca.SX.sym("a", 3), ca.SX.sym("b", 2)
            y = F(ca.DM(self.x_ref) + a, ca.DM(self.u_ref) + b)
            self._cache["jac_c"] = ca.Function("linearization_14", [a, b], [ca.jacobian(y, a), ca.jacobian(y, b)])
        A, B = self._cache["jac_c"](dx, du)
        return np.array(A.full()), np.array(B.full())

    def linearize(
        self, dx: Sequence[float] | None = None, du: Sequence[float] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Jacobians (A^, B^) of f~ at (dx, du), the origin by default, eq. (22).

        For ``"rk4"`` and ``"euler"``, the Jacobians of :attr:`casadi_step` (for
        ``"euler"``: I + T_s A_c and T_s B_c).  For ``"zoh"`` at the origin, the
        exact ZOH discretization of :meth:`continuous_linearization`:
        A^ = expm(A_c T_s), B^ = int_0^T_s expm(A_c s) ds B_c; elsewhere, the
        Jacobians of :attr:`casadi_step` (the sub-stepped flow, which away from
        an equilibrium is not the ZOH discretization of the local linearization).

        Parameters
        ----------
        dx : sequence of 3 floats, optional
            Deviation state (m/s, rad/s, m/s); zero by default.
        du : sequence of 2 floats, optional
            Deviation input (N); zero by default.

        Returns
        -------
        A : ndarray (3, 3)
            d f~ / d dx, A^ of eq. (22).
        B : ndarray (3, 2)
            d f~ / d du, B^ of eq. (22).
        """
        dx = np.zeros(3) if dx is None else np.asarray(dx, float)
        du = np.zeros(2) if du is None else np.asarray(du, float)
        if self.discretization == "zoh" and not (np.any(dx) or np.any(du)):
            A_c, B_c = self.continuous_linearization()
            M = np.zeros((5, 5))
            M[:3, :3], M[:3, 3:] = A_c, B_c
            E = sla.expm(M * self.Ts)  # [[expm(A_c Ts), int_0^Ts expm(A_c s) ds B_c], [0, I]]
            return E[:3, :3], E[:3, 3:]
        if "jac" not in self._cache:
            a, b = ca.SX.sym("a", 3), ca.SX.sym("b", 2)
            y = self.casadi_step(a, b)
            self._cache["jac"] = ca.Function("linearization_22", [a, b], [ca.jacobian(y, a), ca.jacobian(y, b)])
        A, B = self._cache["jac"](dx, du)
        return np.array(A.full()), np.array(B.full())

    # ----------------------------------------------------------- constraints
    @property
    def state_set(self) -> Box:
        """Delta X of eq. (17b): X of (12b) shifted by x_ref."""
        return state_box().shifted(self.x_ref)

    @property
    def input_set(self) -> Box:
        """Delta U of eq. (17a): U of (12a) shifted by u_ref."""
        return input_box(self.model.params).shifted(self.u_ref)
