"""The transformed system (13)-(17) and its linearization (22).

Deviations dx = x - x_ref, du = u - u_ref (13) put the reference equilibrium at the origin; :class:`TransformedSystem`
is the map dx(k+1) = f~(dx(k), du(k)) of (15) from (14), dx' = F~(dx, du) = F(x_ref + dx, u_ref + du). The paper does
not say how (14) becomes (15); the readings ``discretization`` are ``"rk4"`` (default: one RK4 step of length T_s, the
map (11) shifted), ``"euler"`` (dx + T_s F~) and ``"zoh"`` (the flow of (14) over T_s with du held, by
:data:`ZOH_SUBSTEPS` RK4 sub-steps, which lose the order of RK4 on steps across the corner of the ``"clip"`` reading of
(4c); at the origin (22) is then the exact ZOH discretization, A^ = expm(A_c T_s)).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Literal

import casadi as ca
import numpy as np

from ..errors import DomainError
from .constraints import Box, input_box, state_box
from .equilibria import Equilibrium
from .model import SAMPLE_TIME, VehicleModel, rk4_step

__all__ = ["Discretization", "DISCRETIZATIONS", "ZOH_SUBSTEPS", "TransformedSystem"]

Discretization = Literal["rk4", "euler", "zoh"]
"""How (14) is discretized into (15) (module docstring)."""

DISCRETIZATIONS: tuple[str, ...] = ("rk4", "euler", "zoh")
"""The values of :data:`Discretization`."""

ZOH_SUBSTEPS = 16
"""RK4 sub-steps per sampling interval of the ``"zoh"`` map."""


@dataclass(frozen=True)
class TransformedSystem:
    """Discrete transformed system f~ of eq. (15) around a reference equilibrium.

    ValueError if ``Ts`` <= 0, ``x_ref`` is outside X (12b), ``u_ref`` outside U (12a), |F(x_ref, u_ref)| exceeds
    ``equilibrium_tol`` or ``discretization`` is unknown; :class:`~drift.errors.DomainError` if v_x^ref = 0.
    """

    model: VehicleModel
    """Vehicle model whose equilibrium is the reference."""
    x_ref: np.ndarray
    """Reference state [v_y, gamma, v_x] (m/s, rad/s, m/s), (3,)."""
    u_ref: np.ndarray
    """Reference input [F_yf, F_xr] (N), (2,)."""
    Ts: float = SAMPLE_TIME
    """Sampling time T_s (s)."""
    equilibrium_tol: float = 1e-6
    """Largest accepted component of |F(x_ref, u_ref)| (m/s^2, rad/s^2)."""
    discretization: Discretization = "rk4"
    """One of :data:`DISCRETIZATIONS` (module docstring). Default: "rk4", as the paper says of (11)."""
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
        """Transformed system around ``eq``, an equilibrium of ``model``; raises as the constructor.

        Parameters
        ----------
        model : VehicleModel
        eq : Equilibrium
        Ts : float (s), default :data:`~drift.vehicle.model.SAMPLE_TIME`
        discretization : {"rk4", "euler", "zoh"}
        """
        return cls(model, eq.x, eq.u, Ts, discretization=discretization)

    # ------------------------------------------------------------------ maps
    def _continuous(self, dx: Any, du: Any) -> Any:
        """F~(dx, du) of (14) on NumPy arrays (..., 3), (..., 2)."""
        return self.model.rates(self.x_ref + dx, self.u_ref + du)

    def step(self, dx: np.ndarray, du: np.ndarray) -> np.ndarray:
        """dx(k+1) = f~(dx(k), du(k)), eq. (15), vectorized over leading axes; raises as :meth:`VehicleModel.step`.

        Parameters
        ----------
        dx : ndarray (..., 3) (m/s, rad/s, m/s)
        du : ndarray (..., 2) (N)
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
        # array calls of the model per step); the model checks the state and the input, the result is checked for
        # v_x > 0 and finiteness (the intermediate stages are not checked).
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
        """CasADi function ``f~(dx[3], du[2]) -> dx_next[3]`` of eq. (15)."""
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
        """Jacobians A_c (3, 3) and B_c (3, 2) of F~ of (14) at (dx, du).

        Parameters
        ----------
        dx, du : 3 and 2 floats, optional, default the origin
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
        """Jacobians A^ (3, 3) and B^ (3, 2) of f~ at (dx, du), eq. (22).

        The Jacobians of :attr:`casadi_step`, except for ``"zoh"`` at the origin: there the exact ZOH discretization of
        :meth:`continuous_linearization`.

        Parameters
        ----------
        dx, du : 3 and 2 floats, optional, default the origin
        """
        dx = np.zeros(3) if dx is None else np.asarray(dx, float)
        du = np.zeros(2) if du is None else np.asarray(du, float)
        if self.discretization == "zoh" and not (np.any(dx) or np.any(du)):
            A_c, B_c = self.continuous_linearization()
            M = np.zeros((5, 5))
            M[:3, :3], M[:3, 3:] = A_c, B_c
            from scipy.linalg import expm  # on first use: slow to import

            E = expm(M * self.Ts)  # [[expm(A_c Ts), int_0^Ts expm(A_c s) ds B_c], [0, I]]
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
