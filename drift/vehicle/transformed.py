"""The transformed (shifted) system, eqs. (13)-(17), and its linearization (21)-(22).

Deviation coordinates put the reference equilibrium at the origin:
dx = x - x_ref, du = u - u_ref (13).  :class:`TransformedSystem` is the
discrete map dx(k+1) = f~(dx(k), du(k)) of (15), obtained by one RK4 step of
length T_s of the controlled system (11).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np

from .constraints import Box, input_box, state_box
from .equilibria import Equilibrium
from .model import SAMPLE_TIME, VehicleModel

__all__ = ["TransformedSystem"]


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

    Raises
    ------
    ValueError
        ``Ts`` is not > 0, ``x_ref`` is outside X of (12b), ``u_ref`` is outside
        U of (12a), or a component of |F(x_ref, u_ref)| exceeds ``equilibrium_tol``.
    DomainError
        ``x_ref`` has v_x = 0, where eq. (6) is not defined (:class:`drift.errors.DomainError`).
    """

    model: VehicleModel
    x_ref: np.ndarray
    u_ref: np.ndarray
    Ts: float = SAMPLE_TIME
    equilibrium_tol: float = 1e-6
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        x_ref = np.asarray(self.x_ref, dtype=float).reshape(3)
        u_ref = np.asarray(self.u_ref, dtype=float).reshape(2)
        object.__setattr__(self, "x_ref", x_ref)
        object.__setattr__(self, "u_ref", u_ref)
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
    def from_equilibrium(cls, model: VehicleModel, eq: Equilibrium, Ts: float = SAMPLE_TIME) -> TransformedSystem:
        """Transformed system around an :class:`~drift.vehicle.equilibria.Equilibrium`.

        Parameters
        ----------
        model : VehicleModel
            Vehicle model of which ``eq`` is an equilibrium.
        eq : Equilibrium
            Reference equilibrium; its ``x`` and ``u`` become ``x_ref`` and ``u_ref``.
        Ts : float
            Sampling time (s), 0.01 in the paper.

        Returns
        -------
        TransformedSystem
            With the default ``equilibrium_tol``.

        Raises
        ------
        ValueError
            As the constructor.
        """
        return cls(model, eq.x, eq.u, Ts)

    # ------------------------------------------------------------------ maps
    def step(self, dx: np.ndarray, du: np.ndarray) -> np.ndarray:
        """dx(k+1) = f~(dx(k), du(k)), eq. (15) (NumPy, vectorized over leading axes).

        Parameters
        ----------
        dx : array (..., 3)
            Deviation states x - x_ref, eq. (13) (m/s, rad/s, m/s).
        du : array (..., 2)
            Deviation inputs u - u_ref, eq. (13) (N).

        Returns
        -------
        ndarray (..., 3)
            Deviation states after one RK4 step of length ``Ts``.

        Raises
        ------
        ValueError, DomainError
            As :meth:`drift.vehicle.model.VehicleModel.step`, e.g. for v_x = v_x^ref + dv_x <= 0.
        """
        return (
            self.model.step(self.x_ref + np.asarray(dx, float), self.u_ref + np.asarray(du, float), self.Ts)
            - self.x_ref
        )

    @cached_property
    def casadi_step(self) -> ca.Function:
        """CasADi function ``f~(dx[3], du[2]) -> dx+[3]`` of eq. (15)."""
        f = self.model.casadi_step(self.Ts)
        dx, du = ca.SX.sym("dx", 3), ca.SX.sym("du", 2)
        return ca.Function(
            "f_tilde", [dx, du], [f(self.x_ref + dx, self.u_ref + du) - self.x_ref], ["dx", "du"], ["dx_next"]
        )

    def linearize(
        self, dx: Sequence[float] | None = None, du: Sequence[float] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Jacobians (A^, B^) of f~ at (dx, du), the origin by default, eq. (22).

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
