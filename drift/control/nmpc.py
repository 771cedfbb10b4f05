"""Quasi-infinite-horizon NMPC of Problem 1, eqs. (18)-(19), with CasADi and IPOPT.

:class:`NMPC` builds the NLP of :mod:`drift.control.nmpc_nlp` once and solves it at every sampling instant from the
previous plan shifted by one step; soft constraints (:mod:`drift.control.soft_constraints`) and a steady-state target
(model f~ + d, costs and (18f) centred on (dx_s, dU_s)) are options. If IPOPT fails (a status
:data:`~drift.control.ipopt_settings.IPOPT_ACCEPTABLE` succeeds unless ``IpoptSettings.accept_acceptable`` is False)
or, with hard constraints, dx is outside Delta X (17b), :meth:`NMPC.solve` returns ``success=False`` and the next
input of the last successful plan (``"shifted_plan"``) while it lasts, then K (dx - dx_s) + dU_s saturated to Delta U
(``"lqr_saturated"``), K the terminal gain or the LQR gain of (22). ``dx`` is a state deviation (3,) (m/s, rad/s,
m/s), ``target`` a :class:`~drift.control.base.Target` (None: ``Target()``); bad arguments raise ValueError.
"""

from __future__ import annotations

import copy
import time
from dataclasses import replace
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from ..vehicle.constraints import Box
from ..vehicle.transformed import TransformedSystem
from .base import ConstraintMode, ControlResult, SoftPenalty, Target
from .ipopt_settings import IPOPT_ACCEPTABLE, IpoptSettings
from .nmpc_nlp import (
    NLP_INPUT_SCALE,
    NLP_STATE_SCALE,
    Problem1NLP,
    compiled_derivatives,
    count_solve,
    nlp_key,
    problem1_nlp,
)
from .soft_constraints import box_centre_width, box_slacks, relative_box_multipliers, require_constraints
from .terminal import TerminalIngredients, lqr_terminal
from .validation import deviation_vector, require_horizon, require_spd

__all__ = ["NMPC", "require_target", "smooths_prediction", "prediction_map"]


def smooths_prediction(system: TransformedSystem, smooth_rear_clip: bool = True) -> bool:
    """Whether an NMPC on ``system`` predicts with ``"smooth_clip"``: its model reads (4c) as ``"clip"`` and
    ``smooth_rear_clip`` (of :class:`NMPC`) is on.

    Parameters
    ----------
    system : TransformedSystem
    smooth_rear_clip : bool, default True
    """
    return bool(smooth_rear_clip) and system.model.rear_limit == "clip"


def prediction_map(system: TransformedSystem, smooth_rear_clip: bool = True) -> ca.Function:
    """CasADi map ``(dx, du) -> dx_next`` of (15) that an NMPC on ``system`` predicts with: ``system.casadi_step``,
    or, if :func:`smooths_prediction`, one RK4 step of the ``"smooth_clip"`` model shifted so that f~(0, 0) = 0 (A1).

    Parameters
    ----------
    system : TransformedSystem
    smooth_rear_clip : bool, default True
    """
    if not smooths_prediction(system, smooth_rear_clip):
        return system.casadi_step
    F = replace(system.model, rear_limit="smooth_clip").casadi_step(system.Ts)
    xr, ur = ca.DM(system.x_ref), ca.DM(system.u_ref)
    dx, du = ca.SX.sym("dx", 3), ca.SX.sym("du", 2)
    offset = F(xr, ur)  # = x_ref up to the rounding of the corner
    return ca.Function("f_tilde_pred", [dx, du], [F(xr + dx, ur + du) - offset], ["dx", "du"], ["dx_next"])


class NMPC:
    """NMPC of Problem 1 for any equilibrium, horizon and weights; ValueError for an argument outside the ranges below
    and, without ``terminal``, the errors of :func:`~drift.control.terminal.lqr_terminal` for (22).

    Parameters
    ----------
    system : TransformedSystem
        Prediction model f~ (15), its reference and the sets Delta X, Delta U.
    Q, R : ndarray (3, 3), (2, 2)
        Weights of (19b), symmetric positive definite (R per N^2).
    horizon : int >= 1
    terminal, alpha : TerminalIngredients, float, optional
        Terminal penalty P (19c), gain K and level alpha > 0 of (18f), given together. Default: none.
    ipopt : IpoptSettings, default IpoptSettings()
    warm_start : bool
        Warm-start from the plan shifted by one step (else, and after a failure, :meth:`initial_guess`). Default: True.
    input_margin : float
        Relative tightening in [0, 0.1) of U (12a) in the NLP, which keeps the derivatives of (5a) and (4c), infinite
        at the friction limits, finite. Default: 1e-3.
    smooth_rear_clip : bool
        Predict a ``"clip"`` model of (4c) with ``"smooth_clip"``, f~(0, 0) = 0 kept (the plant is unchanged):
        IPOPT's Newton steps stall on the kink of the exact clip. Default: True.
    constraints : {"hard", "soft"}
        (18e) and (18f) as the paper imposes them, or relaxed with ``penalty``. Default: "hard".
    penalty : SoftPenalty, optional
        Weights of the slacks: required with "soft" (calibrate them with :meth:`exact_penalty`), refused with "hard".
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
        constraints: ConstraintMode = "hard",
        penalty: SoftPenalty | None = None,
    ) -> None:
        if not isinstance(system, TransformedSystem):
            raise ValueError(f"system must be a TransformedSystem, got {type(system).__name__}")
        self.constraints, self.penalty = require_constraints(constraints, penalty)
        if self.constraints == "soft":
            box_centre_width(system.state_set)  # relative units need a finite box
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
        return NLP_STATE_SCALE.copy(), NLP_INPUT_SCALE.copy()

    def prediction_step(self) -> ca.Function:
        """CasADi map ``(dx, du) -> dx_next`` of (15) that the NLP predicts with (:func:`prediction_map`)."""
        return prediction_map(self.system, self.smooth_rear_clip)

    def _build(self) -> None:
        self._nlp = self._problem(with_target=False)
        self._nlp_target: Problem1NLP | None = None  # built on the first nonzero Target
        self._keys: dict[bool, str] = {}  # content key of each NLP (nmpc_nlp.nlp_key), on its first solve
        self._compiled = {False: False, True: False}
        self._compile_all = False  # compile_derivatives was called
        self._off = 3 * (self.N + 1)

    def _hot(self, with_target: bool) -> Problem1NLP:
        """The NLP of this solve, its derivatives compiled when ``IpoptSettings.compile_after`` says so."""
        if not self._compiled[with_target]:
            key = self._key(with_target)
            n, held = count_solve(key)
            after = self.ipopt.compile_after
            if self._compile_all or (after is not None and (n >= after or held)):
                self._compile(with_target)
        return self._nlp_target if with_target else self._nlp

    def _key(self, with_target: bool) -> str:
        if with_target not in self._keys:
            self._keys[with_target] = nlp_key(self._nlp_target if with_target else self._nlp, self.options)
        return self._keys[with_target]

    def _compile(self, with_target: bool) -> None:
        key = self._key(with_target)
        if with_target:
            self._nlp_target = compiled_derivatives(self._nlp_target, self.options, key)
        else:
            self._nlp = compiled_derivatives(self._nlp, self.options, key)
        self._compiled[with_target] = True

    def _with_solver(self, solver: Any) -> NMPC:
        """A reset copy that solves the paper's NLP with another CasADi ``solver`` (the bench's peers)."""
        peer = copy.copy(self)
        peer._nlp = self._nlp._replace(solver=solver)
        peer._keys = {}  # its own (the peer never counts its solves: nothing of it is compiled here)
        peer._compiled = {False: True, True: True}  # nothing for compile_derivatives to replace
        peer.reset()
        return peer

    def compile_derivatives(self) -> None:
        """Evaluate IPOPT's derivatives as compiled C from now on, whatever ``IpoptSettings.compile_after`` says (the
        bench moves the compilation out of its timed steps); the answers do not change."""
        self._compile_all = True
        for with_target in (False, True):
            built = self._nlp_target is not None or not with_target
            if built and not self._compiled[with_target]:
                self._compile(with_target)

    def _problem(self, with_target: bool) -> Problem1NLP:
        return problem1_nlp(
            self.prediction_step(),
            self.Q,
            self.R,
            self.N,
            self._X,
            self._U_nlp,
            self.options,
            self.terminal,
            self.alpha,
            self.penalty,
            with_target,
        )

    # ------------------------------------------------------------ interface
    def reset(self) -> None:
        """Forget the warm start and the last successful plan."""
        self._z = None
        self._z_shift = True
        self._plan: np.ndarray | None = None
        self._plan_age = 0
        self._target = Target()

    def saturate(self, du: np.ndarray) -> np.ndarray:
        """``du`` clipped elementwise to :attr:`input_box`.

        Parameters
        ----------
        du : ndarray (2,)
        """
        return np.minimum(np.maximum(du, self._U_nlp.lb), self._U_nlp.ub)  # np.clip's result, without its overhead

    def feedback(self, dx: np.ndarray, target: Target | None = None) -> np.ndarray:
        """The saturated LQR input K (dx - dx_s) + dU_s of the warm starts and of the ``"lqr_saturated"`` fallback.

        Parameters
        ----------
        dx, target : ndarray (3,), Target or None
        """
        t = require_target(target)
        return self.saturate(self.K @ (dx - t.dx) + t.du)

    def initial_guess(self, dx: np.ndarray, target: Target | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Cold-start plan (dx (N+1, 3), dU (N, 2)) from dx(k) = ``dx``: :meth:`feedback` simulated on f~ + d, the state
        held where a step fails or leaves Delta X.

        Parameters
        ----------
        dx, target : ndarray (3,), Target or None
        """
        return self._unpack(self._rollout_guess(np.asarray(dx, dtype=float), require_target(target)))

    def set_plan(self, dx_pred: np.ndarray, du_pred: np.ndarray, age: int = 0, shift: bool = True) -> None:
        """Adopt a plan as if this controller had found it (for :mod:`drift.realtime.sqp`): the next warm start, with
        the slacks it needs when soft, and the ``"shifted_plan"`` fallback.

        Parameters
        ----------
        dx_pred, du_pred : ndarray (N+1, 3), (N, 2)
            Planned dx(k..k+N), dU(k..k+N-1).
        age : int
            Sampling instants between the plan and the previous instant of the next solve (0: made at that instant).
        shift : bool
            Start the next solve from the plan shifted by one step, or (False) from the plan itself: a solve at the
            same instant, e.g. to check that the plan is a local solution. Default: True.
        """
        dxs, dus = np.asarray(dx_pred, dtype=float), np.asarray(du_pred, dtype=float)
        if dxs.shape != (self.N + 1, 3) or dus.shape != (self.N, 2):
            raise ValueError(f"plan must have shapes ({self.N + 1}, 3) and ({self.N}, 2), got {dxs.shape}, {dus.shape}")
        self._z = self._pack(dxs, dus, self._target)
        self._z_shift = bool(shift)
        self._plan, self._plan_age = dus.copy(), int(age) - (0 if shift else 1)

    def _rollout_guess(self, dx: np.ndarray, target: Target) -> np.ndarray:
        """Cold start: the saturated LQR feedback simulated over the horizon."""
        xs, us = [dx], []
        for _ in range(self.N):
            du = self.feedback(xs[-1], target)
            try:
                nxt = self.system.step(xs[-1], du) + target.d
            except ValueError:
                nxt = xs[-1]
            if not np.all(np.isfinite(nxt)) or not np.all(self._X.contains(nxt)):
                nxt = xs[-1]
            us.append(du)
            xs.append(nxt)
        return self._pack(np.array(xs), np.array(us), target)

    def _pack(self, dxs: np.ndarray, dus: np.ndarray, target: Target) -> np.ndarray:
        z = np.concatenate([(dxs / NLP_STATE_SCALE).ravel(), (dus / NLP_INPUT_SCALE).ravel()])
        if self.constraints == "hard":
            return z
        slacks = [box_slacks(dxs[1 : self.N], self._X).ravel()]
        if self.terminal is not None:
            slacks.append([self._terminal_slack(dxs[-1], target)])
        return np.concatenate([z, *slacks])

    def _unpack(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dxs = z[: self._off].reshape(self.N + 1, 3) * NLP_STATE_SCALE
        dus = z[self._off : self._off + 2 * self.N].reshape(self.N, 2) * NLP_INPUT_SCALE
        return dxs, dus

    def _terminal_slack(self, dx_N: np.ndarray, target: Target) -> float:
        return max(0.0, float(self.terminal.V(dx_N - target.dx)) / self.alpha - 1.0)

    def plan_slack(self, dx_pred: np.ndarray, target: Target | None = None) -> float:
        """The largest slack a plan needs: max(0, |dx_i - c_i| / h_i - 1) over Delta X at tau = k+1..k+N-1 and
        max(0, V(dx_N - dx_s) / alpha - 1); 0.0 with hard constraints.

        Parameters
        ----------
        dx_pred, target : ndarray (N+1, 3), Target or None
        """
        if self.constraints == "hard":
            return 0.0
        dxs = np.asarray(dx_pred, dtype=float)
        s = float(box_slacks(dxs[1 : self.N], self._X).max(initial=0.0))
        if self.terminal is not None:
            s = max(s, self._terminal_slack(dxs[-1], require_target(target)))
        return s

    def _shifted_guess(self, dx: np.ndarray, target: Target) -> np.ndarray:
        dxs, dus = self._unpack(self._z)
        last_u = self.feedback(dxs[-1], target) if self.terminal is not None else dus[-1]
        try:
            last_x = self.system.step(dxs[-1], last_u) + target.d
        except ValueError:
            last_x = dxs[-1]
        new_x = np.vstack([dx, dxs[2:], last_x])
        new_u = np.vstack([dus[1:], last_u])
        return self._pack(new_x, new_u, target)

    def fallback_input(
        self, dx: np.ndarray, plan: np.ndarray | None, age: int, target: Target | None = None
    ) -> tuple[np.ndarray, str]:
        """The fallback for ``dx``: ``(plan[age], "shifted_plan")`` while ``age < N``, else ``(du, "lqr_saturated")``.

        Parameters
        ----------
        dx, target : ndarray (3,), Target or None
        plan, age : ndarray (N, 2) or None, int
            Input deviations of the last successful plan, if any, and the sampling instants since it was made.
        """
        if plan is not None and age < len(plan):
            return plan[age].copy(), "shifted_plan"
        return self.feedback(dx, target), "lqr_saturated"

    def outside_state_set(
        self, dx: np.ndarray, plan: np.ndarray | None, age: int, target: Target | None = None
    ) -> ControlResult | None:
        """For a ``dx`` outside Delta X with hard constraints, the failure result (status
        ``"initial_state_outside_state_set"``, input of :meth:`fallback_input`); else None.

        Parameters
        ----------
        dx, plan, age, target
            As in :meth:`fallback_input`.
        """
        if self.constraints == "soft" or bool(self._X.contains(dx)):
            return None
        du, fb = self.fallback_input(dx, plan, age, target)
        return ControlResult.failed(du, fb, "initial_state_outside_state_set", solve_time=0.0)

    def _run(self, z0: np.ndarray, dx: np.ndarray, target: Target) -> _IpoptRun:
        """One IPOPT solve from z0 for the parameter [dx; target]."""
        if target.is_zero:
            nlp, p = self._hot(False), dx
        else:
            if self._nlp_target is None:
                self._nlp_target = self._problem(with_target=True)
            nlp, p = self._hot(True), np.concatenate([dx, target.vector])
        solver = nlp.solver
        t0 = time.perf_counter()
        try:
            sol = solver(x0=z0, p=p, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
            error = ""
        except RuntimeError as exc:  # CasADi raises on evaluation errors (NaN in the model)
            sol, error = None, str(exc)
        solve_time = time.perf_counter() - t0
        stats = solver.stats()
        inner = stats.get("t_wall_total")
        inner = float(inner) if inner is not None and np.isfinite(inner) else None
        status = str(stats.get("return_status", error or "unknown"))
        ok = sol is not None and bool(stats.get("success", False))
        if ok and status == IPOPT_ACCEPTABLE and not self.ipopt.accept_acceptable:
            ok = False  # an "acceptable" termination, refused by IpoptSettings.accept_acceptable
        z = np.asarray(sol["x"]).ravel() if ok else None
        ok = ok and bool(np.all(np.isfinite(z)))
        return _IpoptRun(sol, z, ok, status, int(stats.get("iter_count", 0)), solve_time, inner)

    def solve(self, dx: np.ndarray, target: Target | None = None) -> ControlResult:
        """Solve Problem 1 for the measured deviation dx(k) (18c): dU*(k), the plan, the cost (penalty included) and
        :meth:`plan_slack`, or the fallback. The target is not checked for being a steady state of f~ + d.

        Parameters
        ----------
        dx, target : ndarray (3,), Target or None
        """
        dx = deviation_vector(dx)
        target = require_target(target)
        self._target = target
        self._plan_age += 1
        outside = self.outside_state_set(dx, self._plan, self._plan_age, target)
        if outside is not None:
            return outside
        if self.warm_start and self._z is not None:
            z0 = self._shifted_guess(dx, target) if self._z_shift else self._z
            self._z_shift = True
        else:
            z0 = self._rollout_guess(dx, target)
        run = self._run(z0, dx, target)
        if not run.ok:
            du, fb = self._fallback(dx, target)
            self._z = None  # do not warm-start from a failed iterate
            return ControlResult.failed(du, fb, run.status, run.solve_time, run.iterations, run.solver_time)
        self._z = run.z
        dxs, dus = self._unpack(run.z)
        self._plan, self._plan_age = dus, 0
        return ControlResult(
            du=dus[0].copy(),
            success=True,
            status=run.status,
            solve_time=run.solve_time,
            iterations=run.iterations,
            fallback="",
            dx_pred=dxs,
            du_pred=dus,
            cost=float(run.sol["f"]),
            solver_time=run.solver_time,
            slack=self.plan_slack(dxs, target),
        )

    def _fallback(self, dx: np.ndarray, target: Target) -> tuple[np.ndarray, str]:
        return self.fallback_input(dx, self._plan, self._plan_age, target)

    def exact_penalty(
        self, states: np.ndarray, factor: float = 2.0, floor: float = 1.0, target: Target | None = None
    ) -> SoftPenalty:
        """Weights of an exact l1 penalty for the soft version of this hard problem, from its multipliers: the hard
        problem is solved cold at each state (warm start and plan left alone), and the largest multipliers of the state
        box at tau = k+1..k+N-1 in relative units and of (18f) go to
        :meth:`~drift.control.base.SoftPenalty.from_multipliers`. Near the border of the feasible set the multipliers
        grow without bound: the weights are only as good as the sample. ValueError also for a soft NMPC or a hard
        problem feasible at none of the states.

        Parameters
        ----------
        states : array_like (M, 3)
            State deviations, M >= 1; those outside Delta X are skipped.
        factor, floor, target : float, float, Target or None
            As in :meth:`~drift.control.base.SoftPenalty.from_multipliers` (defaults 2 and 1); the target of the solves.
        """
        if self.constraints != "hard":
            raise ValueError(
                f"exact_penalty needs the hard problem (constraints='hard'), this NMPC has "
                f"constraints={self.constraints!r}"
            )
        pts = np.asarray(states, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0 or not np.all(np.isfinite(pts)):
            raise ValueError(f"states must be a finite (M, 3) array with M >= 1, got shape {pts.shape}: {states!r}")
        SoftPenalty.from_multipliers(0.0, 0.0, factor, floor)  # check factor and floor before solving
        target = require_target(target)
        N, lam_box, lam_term, statuses, n_feasible = self.N, 0.0, 0.0, [], 0
        for dx in pts:
            if not bool(self._X.contains(dx)):
                statuses.append("initial_state_outside_state_set")
                continue
            run = self._run(self._rollout_guess(dx, target), dx, target)
            statuses.append(run.status)
            if not run.ok:
                continue
            n_feasible += 1
            lam_x = np.asarray(run.sol["lam_x"]).ravel()[3 : 3 * N].reshape(N - 1, 3)  # stages 1..N-1
            lam_box = max(lam_box, float(relative_box_multipliers(lam_x, self._X, NLP_STATE_SCALE).max(initial=0.0)))
            if self.terminal is not None:
                lam_term = max(lam_term, abs(float(run.sol["lam_g"][self._nlp.terminal_row])))
        if n_feasible == 0:
            counts = {s: statuses.count(s) for s in dict.fromkeys(statuses)}
            raise ValueError(f"exact_penalty: the hard problem was feasible at none of the {len(pts)} states: {counts}")
        return SoftPenalty.from_multipliers(lam_box, lam_term, factor, floor)

    def __repr__(self) -> str:
        term = "none" if self.terminal is None else f"alpha={self.alpha:g}"
        soft = "" if self.constraints == "hard" else f", constraints='soft', penalty={self.penalty!r}"
        return f"NMPC(N={self.N}, terminal={term}, ipopt={self.ipopt!r}{soft})"


class _IpoptRun(NamedTuple):
    """One IPOPT solve: CasADi's solution dict, the scaled solution z, success, status, iterations, times."""

    sol: dict | None
    z: np.ndarray | None
    ok: bool
    status: str
    iterations: int
    solve_time: float
    solver_time: float | None


_ZERO_TARGET = Target.zero()


def require_target(target: Target | None) -> Target:
    """``target``, or for None the shared read-only ``Target.zero()``; ValueError for anything else.

    Parameters
    ----------
    target : Target or None
    """
    if target is None:
        return _ZERO_TARGET
    if not isinstance(target, Target):
        raise ValueError(f"target must be a drift.control.base.Target or None, got {type(target).__name__}")
    return target
