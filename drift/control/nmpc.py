"""Quasi-infinite-horizon NMPC, Problem 1, eqs. (18)-(19), with CasADi and IPOPT.

:class:`NMPC` builds the nonlinear program once, with the measured state
deviation dx(k) as a parameter, and solves it at every sampling instant:

* multiple shooting on the RK4 transformed map f~ of (15)
  (:attr:`drift.vehicle.transformed.TransformedSystem.casadi_step`), decision
  variables dx(0..N) and dU(0..N-1), dynamics (18b) and initial condition
  (18c) as equality constraints;
* input constraints (18d) dU in Delta U (17a) and state constraints (18e)
  dx in Delta X (17b) for tau = k..k+N-1, as simple bounds;
* with terminal ingredients (:mod:`drift.control.terminal`): terminal constraint
  (18f) dx(N)'P dx(N) <= alpha and terminal penalty (19c);
* cost (19): sum dx'Q dx + dU'R dU (+ dx(N)'P dx(N)).

Variables are scaled (forces by :data:`~drift.control.base.INPUT_UNIT`, yaw
rates by 0.1 rad/s) so that IPOPT sees O(1) numbers; IPOPT's options are the
fields of :class:`IpoptSettings`.
Each solve is warm-started from the previous plan shifted by one step.

Failure policy (documented, never silent): if IPOPT does not report
success, or the measured state lies outside Delta X, :meth:`NMPC.solve`
returns ``success=False`` with the IPOPT status and applies the **fallback**:
the next input of the last successful plan, shifted by the number of steps
since that plan (``fallback="shifted_plan"``); once that plan is used up, the
LQR input K dx saturated to Delta U (``fallback="lqr_saturated"``), with K
the terminal gain or, without terminal ingredients, the LQR gain of the
linearization (22) for the same Q and R.

"Acceptable" terminations.  IPOPT also stops, and CasADi reports success,
when its looser acceptable tolerances (``ipopt.acceptable_tol`` and the
related options) have held for ``ipopt.acceptable_iter`` consecutive
iterations (15 by default) without ``tol`` being reached; the status is then
:data:`IPOPT_ACCEPTABLE` (``"Solved_To_Acceptable_Level"``) instead of
``"Solve_Succeeded"``.  By default such a solve counts as a success
(:attr:`IpoptSettings.accept_acceptable`); with ``accept_acceptable=False`` it
fails and the fallback is applied.  Either way the status is kept in
:attr:`drift.control.base.ControlResult.status`, so a closed loop can count
those steps (``run.status.count(IPOPT_ACCEPTABLE)`` on a
:class:`~drift.simulation.ClosedLoopResult`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np

from ..vehicle.constraints import Box
from ..vehicle.transformed import TransformedSystem
from .base import INPUT_UNIT, ControlResult
from .terminal import TerminalIngredients, lqr_terminal
from .validation import deviation_vector, require_horizon, require_spd

__all__ = ["NMPC", "IpoptSettings", "IPOPT_ACCEPTABLE"]

_X_SCALE = np.array([1.0, 0.1, 1.0])  # m/s, rad/s, m/s
_U_SCALE = np.array([INPUT_UNIT, INPUT_UNIT])  # N

IPOPT_ACCEPTABLE = "Solved_To_Acceptable_Level"
"""IPOPT's return status for a solve stopped at its acceptable (looser) tolerances, which CasADi reports as
success; see :attr:`IpoptSettings.accept_acceptable`."""


@dataclass(frozen=True)
class IpoptSettings:
    """IPOPT's options for Problem 1 (CasADi's ``nlpsol`` plugin ``"ipopt"``).

    Frozen: make variants with :func:`dataclasses.replace`, e.g.
    ``replace(IpoptSettings(), max_iter=500)``.  Every field is validated on
    construction; a bad value raises :class:`ValueError` naming it.

    Raises
    ------
    ValueError
        ``max_iter`` is not an integer >= 1 (a bool included), ``tol`` is not a finite number > 0,
        ``print_level`` is not an integer in 0..12, ``accept_acceptable`` is not a bool, or ``options``
        are not (name, value) pairs with a string name.
    """

    max_iter: int = 200
    """Largest number of IPOPT iterations per solve (``ipopt.max_iter``), an integer >= 1.  Default: 200."""
    tol: float = 1e-8
    """IPOPT's relative convergence tolerance (``ipopt.tol``), > 0.  Default: 1e-8."""
    print_level: int = 0
    """IPOPT's output level (``ipopt.print_level``), an integer in 0..12; 0 prints nothing.  Default: 0."""
    options: tuple[tuple[str, Any], ...] = ()
    """Further CasADi ``nlpsol`` options as (name, value) pairs, e.g. ``(("ipopt.mu_strategy", "adaptive"),)``;
    they are applied last.  Default: none."""
    accept_acceptable: bool = True
    """Whether an "acceptable" IPOPT termination (status :data:`IPOPT_ACCEPTABLE`,
    ``"Solved_To_Acceptable_Level"``: IPOPT's looser ``acceptable_*`` tolerances met, not ``tol``) counts as
    success, as CasADi reports it.  False: such a solve fails and the NMPC's fallback input is applied.  The
    status stays in :attr:`drift.control.base.ControlResult.status` either way.  Not an IPOPT option: the NMPC
    applies it to IPOPT's return status.  Default: True (the behaviour the figures were made with)."""

    def __post_init__(self) -> None:
        if isinstance(self.max_iter, bool) or not isinstance(self.max_iter, (int, np.integer)) or self.max_iter < 1:
            raise ValueError(f"IpoptSettings.max_iter must be an integer >= 1, got {self.max_iter!r}")
        if not (isinstance(self.tol, (int, float)) and math.isfinite(self.tol) and self.tol > 0):
            raise ValueError(f"IpoptSettings.tol must be a number > 0, got {self.tol!r}")
        if isinstance(self.print_level, bool) or self.print_level not in range(13):
            raise ValueError(f"IpoptSettings.print_level must be an integer in 0..12, got {self.print_level!r}")
        if not isinstance(self.accept_acceptable, bool):
            raise ValueError(f"IpoptSettings.accept_acceptable must be True or False, got {self.accept_acceptable!r}")
        pairs = tuple(tuple(p) for p in self.options)
        if any(len(p) != 2 or not isinstance(p[0], str) for p in pairs):
            raise ValueError(f"IpoptSettings.options must be (name, value) pairs, got {self.options!r}")
        object.__setattr__(self, "options", pairs)

    def casadi_options(self) -> dict[str, Any]:
        """The options dict passed to ``casadi.nlpsol``.

        Returns
        -------
        dict
            IPOPT silenced unless ``print_level`` says otherwise, the IPOPT fields of
            this object (``accept_acceptable`` is not one: the NMPC applies it to the
            returned status), ``record_time`` (IPOPT's own time is
            :attr:`drift.control.base.ControlResult.solver_time`) and ``options``.
        """
        return {
            "ipopt.print_level": int(self.print_level),
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.max_iter": int(self.max_iter),
            "ipopt.tol": float(self.tol),
            "record_time": True,
            **dict(self.options),
        }


class NMPC:
    """NMPC of Problem 1 for any equilibrium, horizon and weights.

    Parameters
    ----------
    system : TransformedSystem
        Prediction model f~ (15), its reference and its sets Delta X, Delta U.
    Q : ndarray (3, 3)
        State weight of (19b), symmetric positive definite.
    R : ndarray (2, 2)
        Input weight of (19b) (1/N^2 units), symmetric positive definite.
    horizon : int
        Prediction horizon N >= 1.
    terminal : TerminalIngredients, optional
        Terminal penalty P (19c) and gain K; if given, ``alpha`` is required
        and the terminal constraint (18f) is imposed.
    alpha : float, optional
        Level of the terminal region Omega (24); only with ``terminal``.
    ipopt : IpoptSettings
        IPOPT's options (iterations, tolerance, output).
    warm_start : bool
        Start each solve from the previous plan shifted by one step (primal
        warm start; the last input is K dx(N) with terminal ingredients, else
        repeated).  After a failed solve the next one starts cold, from the
        saturated LQR feedback simulated over the horizon.
    input_margin : float
        Relative tightening of U (12a) in the NLP: |F_yf| <= (1 - margin) mu F_zf
        and |F_xr| <= (1 - margin) mu F_zr.  At the friction limits the inverse
        tire (5a) and the friction circle (4c) have infinite derivatives, which
        IPOPT cannot use; 1e-3 (7 N and 6 N) keeps them finite.  Applies to
        symmetric U centred at 0, as (12a).
    smooth_rear_clip : bool
        If the system's model uses the ``"clip"`` reading of (4c), predict
        with ``"smooth_clip"`` (corners rounded over 100 N, see
        :mod:`drift.vehicle.tire`): IPOPT's Newton steps stall on the kink of the
        exact clip (measured: no convergence in 1000 iterations from the
        paper's initial state, while the smooth one mostly converges in < 30).  The
        prediction map is shifted so that f~(0, 0) = 0 exactly (A1); the
        plant and the reference are unchanged.

    Raises
    ------
    ValueError
        ``system`` is not a :class:`TransformedSystem`, horizon is not an integer >= 1, Q or R of the
        wrong shape, with non-finite entries, not symmetric or not positive definite, ``ipopt`` is not
        :class:`IpoptSettings`, ``terminal`` without ``alpha`` (or the reverse), alpha <= 0 or not
        finite, ``input_margin`` outside [0, 0.1); without ``terminal``, also the errors of
        :func:`~drift.control.terminal.lqr_terminal` for the linearization (22) (e.g. not Schur stable).
    """

    def __init__(
        self,
        system: TransformedSystem,
        Q: np.ndarray,
        R: np.ndarray,
        horizon: int,
        terminal: TerminalIngredients | None = None,
        alpha: float | None = None,
        ipopt: IpoptSettings = IpoptSettings(),
        warm_start: bool = True,
        input_margin: float = 1e-3,
        smooth_rear_clip: bool = True,
    ) -> None:
        if not isinstance(system, TransformedSystem):
            raise ValueError(f"system must be a TransformedSystem, got {type(system).__name__}")
        self.N = require_horizon(horizon)
        self.system = system
        self.Q = require_spd("Q", Q, 3)
        self.R = require_spd("R", R, 2)
        if not isinstance(ipopt, IpoptSettings):
            raise ValueError(f"ipopt must be IpoptSettings, got {type(ipopt).__name__}")
        if (terminal is None) != (alpha is None):
            raise ValueError(
                f"terminal ingredients and alpha go together: got terminal={terminal is not None}, alpha={alpha!r}"
            )
        if alpha is not None and not (np.isfinite(alpha) and alpha > 0):
            raise ValueError(f"alpha must be > 0, got {alpha!r}")
        self.terminal = terminal
        self.alpha = None if alpha is None else float(alpha)
        self.ipopt = ipopt
        self.options = ipopt.casadi_options()
        self.warm_start = bool(warm_start)
        self.smooth_rear_clip = bool(smooth_rear_clip)
        if not 0.0 <= input_margin < 0.1:
            raise ValueError(f"input_margin must lie in [0, 0.1), got {input_margin!r}")
        self.input_margin = float(input_margin)
        self._X = system.state_set
        self._U = system.input_set
        # Delta U (17a) of the NLP: U shrunk by input_margin around its centre, then shifted.
        shrink = 1.0 - input_margin
        u_abs = Box(shrink * (self._U.lb + system.u_ref), shrink * (self._U.ub + system.u_ref), self._U.names)
        self._U_nlp = u_abs.shifted(system.u_ref)
        if terminal is not None:
            self.K = np.asarray(terminal.K, dtype=float)
        else:
            A, B = system.linearize()
            self.K = lqr_terminal(A, B, self.Q, self.R).K
        self._build()
        self.reset()

    # ----------------------------------------------------------------- NLP
    @property
    def state_box(self) -> Box:
        """Delta X (17b) imposed on dx(k..k+N-1) (m/s, rad/s, m/s)."""
        return self._X

    @property
    def input_box(self) -> Box:
        """Delta U (17a) of the NLP, tightened by ``input_margin`` (N)."""
        return self._U_nlp

    @property
    def variable_scaling(self) -> tuple[np.ndarray, np.ndarray]:
        """Scales of the NLP variables: states (m/s, rad/s, m/s) and inputs (N) per unit."""
        return _X_SCALE.copy(), _U_SCALE.copy()

    def prediction_step(self) -> ca.Function:
        """CasADi function dx_next = f~(dx, du) of (15) used in the NLP (smoothed clip if requested).

        Deviations in (m/s, rad/s, m/s) and N; f~(0, 0) = 0 (A1).

        Returns
        -------
        casadi.Function
            ``(dx (3,), du (2,)) -> dx_next (3,)``: the system's
            :attr:`~drift.vehicle.transformed.TransformedSystem.casadi_step` itself, or, with
            ``smooth_rear_clip`` and a ``"clip"`` model, the RK4 map of the ``"smooth_clip"`` model
            shifted so that f~(0, 0) = 0 (``"f_tilde_pred"``).
        """
        model = self.system.model
        if not (self.smooth_rear_clip and model.rear_limit == "clip"):
            return self.system.casadi_step
        F = replace(model, rear_limit="smooth_clip").casadi_step(self.system.Ts)
        xr, ur = ca.DM(self.system.x_ref), ca.DM(self.system.u_ref)
        dx, du = ca.SX.sym("dx", 3), ca.SX.sym("du", 2)
        offset = F(xr, ur)  # = x_ref up to the rounding of the corner (< 1e-6 m/s at the paper's reference)
        return ca.Function("f_tilde_pred", [dx, du], [F(xr + dx, ur + du) - offset], ["dx", "du"], ["dx_next"])

    def _build(self) -> None:
        N, f = self.N, self.prediction_step()
        xs, us = ca.DM(_X_SCALE), ca.DM(_U_SCALE)
        Z = ca.SX.sym("z", 3 * (N + 1) + 2 * N)
        p = ca.SX.sym("dx0", 3)
        X = [xs * Z[3 * k : 3 * k + 3] for k in range(N + 1)]
        off = 3 * (N + 1)
        U = [us * Z[off + 2 * k : off + 2 * k + 2] for k in range(N)]
        Q, R = ca.DM(self.Q), ca.DM(self.R)
        J = 0
        g = [(X[0] - p) / xs]  # (18c)
        for k in range(N):
            J += ca.bilin(Q, X[k], X[k]) + ca.bilin(R, U[k], U[k])  # (19b)
            g.append((f(X[k], U[k]) - X[k + 1]) / xs)  # (18b)
        lbg = [0.0] * (3 * (N + 1))
        ubg = [0.0] * (3 * (N + 1))
        if self.terminal is not None:
            P = ca.DM(self.terminal.P)
            J += ca.bilin(P, X[N], X[N])  # (19c)
            g.append(ca.bilin(P, X[N], X[N]) / self.alpha)  # (18f), scaled to <= 1
            lbg.append(-ca.inf)
            ubg.append(1.0)
        nlp = {"x": Z, "p": p, "f": J, "g": ca.vertcat(*g)}
        self._solver = ca.nlpsol("nmpc", "ipopt", nlp, self.options)
        lbx = np.full(Z.shape[0], -np.inf)
        ubx = np.full(Z.shape[0], np.inf)
        for k in range(N):  # (18e) for tau = k..k+N-1
            lbx[3 * k : 3 * k + 3] = self._X.lb / _X_SCALE
            ubx[3 * k : 3 * k + 3] = self._X.ub / _X_SCALE
        for k in range(N):  # (18d)
            lbx[off + 2 * k : off + 2 * k + 2] = self._U_nlp.lb / _U_SCALE
            ubx[off + 2 * k : off + 2 * k + 2] = self._U_nlp.ub / _U_SCALE
        self._lbx, self._ubx = lbx, ubx
        self._lbg, self._ubg = np.array(lbg), np.array(ubg)
        self._off = off

    # ------------------------------------------------------------ interface
    def reset(self) -> None:
        """Forget the warm start and the last successful plan."""
        self._z = None
        self._z_shift = True
        self._plan: np.ndarray | None = None
        self._plan_age = 0

    def saturate(self, du: np.ndarray) -> np.ndarray:
        """``du`` (N) clipped to the input box of the NLP.

        Parameters
        ----------
        du : ndarray (2,)
            Input deviation [dF_yf, dF_xr] (N).

        Returns
        -------
        ndarray (2,)
            ``du`` clipped elementwise to :attr:`input_box`, Delta U (17a) tightened by ``input_margin`` (N).
        """
        return np.clip(du, self._U_nlp.lb, self._U_nlp.ub)

    def initial_guess(self, dx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cold-start plan (dx (N+1, 3), dU (N, 2) in N): the saturated LQR feedback simulated from dx.

        Where a step of the model fails, is not finite or leaves Delta X (17b), the state is held.

        Parameters
        ----------
        dx : array_like (3,)
            Initial state deviation dx(k) (m/s, rad/s, m/s).

        Returns
        -------
        dx_pred : ndarray (N+1, 3)
            Simulated states (m/s, rad/s, m/s), starting with ``dx``.
        du_pred : ndarray (N, 2)
            Inputs K dx saturated to :attr:`input_box` (N).
        """
        return self._unpack(self._rollout_guess(np.asarray(dx, dtype=float)))

    def set_plan(self, dx_pred: np.ndarray, du_pred: np.ndarray, age: int = 0, shift: bool = True) -> None:
        """Adopt a plan (dx (N+1, 3), dU (N, 2) in N) as if this controller had found it.

        It becomes the warm start of the next :meth:`solve` and the plan of the
        ``"shifted_plan"`` fallback; used by solvers that share this problem
        (:mod:`drift.control.sqp`).  ``age`` is the number of sampling instants
        between the plan and the previous one of the next solve (0: the plan
        was made at the previous instant).  With ``shift=False`` the next solve
        starts from the plan itself, unshifted (a solve at the same instant,
        e.g. to check that the plan is a local solution).

        Parameters
        ----------
        dx_pred : ndarray (N+1, 3)
            Planned state deviations dx(k..k+N) (m/s, rad/s, m/s).
        du_pred : ndarray (N, 2)
            Planned input deviations dU(k..k+N-1) (N).
        age : int
            Sampling instants between the plan and the previous instant of the next solve (0: made at the
            previous instant).
        shift : bool
            Whether the next solve starts from the plan shifted by one step (True) or from the plan itself
            (False).

        Raises
        ------
        ValueError
            ``dx_pred`` or ``du_pred`` does not have the shape (N+1, 3) or (N, 2).
        """
        dxs, dus = np.asarray(dx_pred, dtype=float), np.asarray(du_pred, dtype=float)
        if dxs.shape != (self.N + 1, 3) or dus.shape != (self.N, 2):
            raise ValueError(f"plan must have shapes ({self.N + 1}, 3) and ({self.N}, 2), got {dxs.shape}, {dus.shape}")
        self._z = self._pack(dxs, dus)
        self._z_shift = bool(shift)
        self._plan, self._plan_age = dus.copy(), int(age) - (0 if shift else 1)

    def _rollout_guess(self, dx: np.ndarray) -> np.ndarray:
        """Cold start: the saturated LQR feedback simulated over the horizon."""
        xs, us = [dx], []
        for _ in range(self.N):
            du = self.saturate(self.K @ xs[-1])
            try:
                nxt = self.system.step(xs[-1], du)
            except ValueError:
                nxt = xs[-1]
            if not np.all(np.isfinite(nxt)) or not np.all(self._X.contains(nxt)):
                nxt = xs[-1]
            us.append(du)
            xs.append(nxt)
        return self._pack(np.array(xs), np.array(us))

    def _pack(self, dxs: np.ndarray, dus: np.ndarray) -> np.ndarray:
        return np.concatenate([(dxs / _X_SCALE).ravel(), (dus / _U_SCALE).ravel()])

    def _unpack(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dxs = z[: self._off].reshape(self.N + 1, 3) * _X_SCALE
        dus = z[self._off :].reshape(self.N, 2) * _U_SCALE
        return dxs, dus

    def _shifted_guess(self, dx: np.ndarray) -> np.ndarray:
        dxs, dus = self._unpack(self._z)
        last_u = self.saturate(self.K @ dxs[-1]) if self.terminal is not None else dus[-1]
        try:
            last_x = self.system.step(dxs[-1], last_u)
        except ValueError:
            last_x = dxs[-1]
        new_x = np.vstack([dx, dxs[2:], last_x])
        new_u = np.vstack([dus[1:], last_u])
        return self._pack(new_x, new_u)

    def fallback_input(self, dx: np.ndarray, plan: np.ndarray | None, age: int) -> tuple[np.ndarray, str]:
        """The documented fallback (module docstring) for dx, given the last plan (N, 2) made ``age`` steps ago.

        Returns the input (N) and its name, ``"shifted_plan"`` or ``"lqr_saturated"``;
        shared by the solvers of this problem (:mod:`drift.control.sqp`, :mod:`drift.bench.peers`).

        Parameters
        ----------
        dx : ndarray (3,)
            Measured state deviation dx(k) (m/s, rad/s, m/s), used by the LQR fallback.
        plan : ndarray (N, 2) or None
            Input deviations of the last successful plan (N); None if there is none.
        age : int
            Sampling instants since ``plan`` was made; ``plan[age]`` is applied while ``age < N``.

        Returns
        -------
        du : ndarray (2,)
            ``plan[age]``, or K dx saturated to :attr:`input_box` (N).
        name : str
            ``"shifted_plan"`` or ``"lqr_saturated"``.
        """
        if plan is not None and age < len(plan):
            return plan[age].copy(), "shifted_plan"
        return self.saturate(self.K @ dx), "lqr_saturated"

    def _fallback(self, dx: np.ndarray) -> tuple[np.ndarray, str]:
        return self.fallback_input(dx, self._plan, self._plan_age)

    def outside_state_set(self, dx: np.ndarray, plan: np.ndarray | None, age: int) -> ControlResult | None:
        """The failure result for a measured dx outside Delta X (with the fallback of ``plan``), else None.

        Parameters
        ----------
        dx : ndarray (3,)
            Measured state deviation dx(k) (m/s, rad/s, m/s).
        plan : ndarray (N, 2) or None
            Input deviations of the last successful plan (N), as in :meth:`fallback_input`.
        age : int
            Sampling instants since ``plan`` was made.

        Returns
        -------
        ControlResult or None
            None if dx lies in Delta X (17b); else ``success=False``, status
            ``"initial_state_outside_state_set"``, zero solve time and iterations, and the input of
            :meth:`fallback_input`.
        """
        if bool(self._X.contains(dx)):
            return None
        du, fb = self.fallback_input(dx, plan, age)
        return ControlResult.failed(du, fb, "initial_state_outside_state_set", solve_time=0.0)

    def solve(self, dx: np.ndarray) -> ControlResult:
        """Solve Problem 1 for the measured deviation dx(k) (m/s, rad/s, m/s).

        Parameters
        ----------
        dx : array_like (3,)
            Measured state deviation dx(k) = x(k) - x_ref (m/s, rad/s, m/s), the initial condition (18c).

        Returns
        -------
        ControlResult
            The first optimal input dU*(k) (N) with the predicted trajectories,
            IPOPT status, iteration count, wall-clock solve time (s) and cost;
            on failure ``success=False`` and the fallback input of the module
            docstring.  A status :data:`IPOPT_ACCEPTABLE` is a success unless
            :attr:`IpoptSettings.accept_acceptable` is False.

        Raises
        ------
        ValueError
            dx is not a finite 3-vector.
        """
        dx = deviation_vector(dx)
        self._plan_age += 1
        outside = self.outside_state_set(dx, self._plan, self._plan_age)
        if outside is not None:
            return outside
        if self.warm_start and self._z is not None:
            z0 = self._shifted_guess(dx) if self._z_shift else self._z
            self._z_shift = True
        else:
            z0 = self._rollout_guess(dx)
        args = dict(x0=z0, p=dx, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg)
        t0 = time.perf_counter()
        try:
            sol = self._solver(**args)
            error = ""
        except RuntimeError as exc:  # CasADi raises on evaluation errors (NaN in the model)
            sol, error = None, str(exc)
        solve_time = time.perf_counter() - t0
        stats = self._solver.stats()
        inner = stats.get("t_wall_total")
        inner = float(inner) if inner is not None and np.isfinite(inner) else None
        status = str(stats.get("return_status", error or "unknown"))
        iters = int(stats.get("iter_count", 0))
        ok = sol is not None and bool(stats.get("success", False))
        if ok and status == IPOPT_ACCEPTABLE and not self.ipopt.accept_acceptable:
            ok = False  # an "acceptable" termination, refused by IpoptSettings.accept_acceptable
        if ok:
            z = np.asarray(sol["x"]).ravel()
            ok = bool(np.all(np.isfinite(z)))
        if not ok:
            du, fb = self._fallback(dx)
            self._z = None  # do not warm-start from a failed iterate
            return ControlResult.failed(du, fb, status, solve_time, iters, inner)
        self._z = z
        dxs, dus = self._unpack(z)
        self._plan, self._plan_age = dus, 0
        return ControlResult(
            du=dus[0].copy(),
            success=True,
            status=status,
            solve_time=solve_time,
            iterations=iters,
            fallback="",
            dx_pred=dxs,
            du_pred=dus,
            cost=float(sol["f"]),
            solver_time=inner,
        )

    def __repr__(self) -> str:
        term = "none" if self.terminal is None else f"alpha={self.alpha:g}"
        return f"NMPC(N={self.N}, terminal={term}, ipopt={self.ipopt!r})"
