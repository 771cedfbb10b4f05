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

Two extensions, both off by default (then the NLP is the paper's):

* **soft constraints** (``constraints="soft"``, :mod:`drift.control.soft_constraints`): the rows of
  (18e) at tau = k+1..k+N-1 and (18f) get slacks s >= 0 in relative units with the exact l1 penalty
  :class:`~drift.control.base.SoftPenalty`; the input box (18d) stays hard, and the measured state,
  fixed by (18c), is not checked against Delta X.  :meth:`NMPC.exact_penalty` calibrates the weights
  from the hard problem's multipliers;
* **a steady-state target** (:class:`~drift.control.base.Target`, ``solve(dx, target)``, for offset-free
  MPC): the prediction model f~(dx, dU) + d, the stage cost (dx - dx_s)'Q(dx - dx_s) +
  (dU - dU_s)'R(dU - dU_s), the terminal penalty and (18f) centred on dx_s; Delta X and Delta U stay the
  design reference's.  The NLP's parameter is p = [dx(k); dx_s; dU_s; d] (11,); ``Target()`` is the
  paper's problem.

The NLP itself, its variables, their scaling (forces by
:data:`~drift.control.base.INPUT_UNIT`, yaw rates by 0.1 rad/s, so that IPOPT
sees O(1) numbers) and its constraint rows are those of
:mod:`drift.control.nmpc_nlp`; IPOPT's options are the fields of
:class:`~drift.control.ipopt_settings.IpoptSettings`.
Each solve is warm-started from the previous plan shifted by one step.

Failure policy (documented, never silent): if IPOPT does not report
success, or the measured state lies outside Delta X, :meth:`NMPC.solve`
returns ``success=False`` with the IPOPT status and applies the **fallback**:
the next input of the last successful plan, shifted by the number of steps
since that plan (``fallback="shifted_plan"``); once that plan is used up, the
LQR input K (dx - dx_s) + dU_s saturated to Delta U (``fallback="lqr_saturated"``;
K dx for the paper's zero target), with K the terminal gain or, without
terminal ingredients, the LQR gain of the linearization (22) for the same Q
and R.  With soft constraints a measured state outside Delta X is solved, not
rejected.

"Acceptable" terminations (:mod:`drift.control.ipopt_settings`): a status
:data:`IPOPT_ACCEPTABLE` counts as a success unless
:attr:`IpoptSettings.accept_acceptable` is False, when the fallback is applied.
Either way the status is kept in :attr:`drift.control.base.ControlResult.status`,
so a closed loop can count those steps (``run.status.count(IPOPT_ACCEPTABLE)``
on a :class:`~drift.simulation.ClosedLoopResult`).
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

__all__ = ["NMPC", "require_target"]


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
    constraints : {"hard", "soft"}
        :data:`~drift.control.base.ConstraintMode`: the state box (18e) and the terminal constraint (18f)
        as the paper imposes them (``"hard"``), or relaxed with slacks and the exact l1 ``penalty``
        (``"soft"``, module docstring and :mod:`drift.control.soft_constraints`).  Default: ``"hard"``.
    penalty : SoftPenalty, optional
        Weights of the slacks; required with ``constraints="soft"`` (calibrate them with
        :meth:`exact_penalty` on the hard problem), refused with ``"hard"``.

    Raises
    ------
    ValueError
        ``system`` is not a :class:`TransformedSystem`, horizon is not an integer >= 1, Q or R of the
        wrong shape, with non-finite entries, not symmetric or not positive definite, ``ipopt`` is not
        :class:`IpoptSettings`, ``terminal`` without ``alpha`` (or the reverse), alpha <= 0 or not
        finite, ``input_margin`` outside [0, 0.1); ``constraints`` not ``"hard"`` or ``"soft"``,
        ``"soft"`` without a :class:`~drift.control.base.SoftPenalty` or a penalty with ``"hard"``, soft
        constraints on a state box without finite bounds; without ``terminal``, also the errors of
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
        self._nlp = self._problem(with_target=False)
        self._nlp_target: Problem1NLP | None = None  # built on the first nonzero Target
        self._keys: dict[bool, str] = {}  # content key of each NLP (nmpc_nlp.nlp_key), on its first solve
        self._compiled = {False: False, True: False}
        self._compile_all = False  # compile_derivatives was called
        self._off = 3 * (self.N + 1)

    def _hot(self, with_target: bool) -> Problem1NLP:
        """The NLP of this solve, with compiled derivatives from the ``IpoptSettings.compile_after``-th solve of
        its content in this process on (by any NMPC), or at once if the process holds them already (never with
        ``compile_after=None``, unless :meth:`compile_derivatives` was called)."""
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
        """A reset shallow copy that solves the paper's NLP with ``solver`` (another CasADi solver on the same
        bounds: the benchmark's peers); the derivatives are then that solver's own, never compiled here."""
        peer = copy.copy(self)
        peer._nlp = self._nlp._replace(solver=solver)
        peer._keys = {}  # its own (the peer never counts its solves: nothing of it is compiled here)
        peer._compiled = {False: True, True: True}  # nothing for compile_derivatives to replace
        peer.reset()
        return peer

    def compile_derivatives(self) -> None:
        """Evaluate IPOPT's derivatives as compiled C from now on, whatever ``IpoptSettings.compile_after`` says.

        Compiles them for the NLP of the paper's problem at once, and for the NLP of a nonzero
        :class:`~drift.control.base.Target` when it is built (or at once, if it is): a caller that times
        solves (the benchmark) moves the compilation out of the timed steps.  The answers do not change
        (:func:`~drift.control.nmpc_nlp.compiled_derivatives`).
        """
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
        return np.minimum(np.maximum(du, self._U_nlp.lb), self._U_nlp.ub)  # np.clip's result, without its overhead

    def feedback(self, dx: np.ndarray, target: Target | None = None) -> np.ndarray:
        """The saturated LQR input K (dx - dx_s) + dU_s of the warm starts and of the ``"lqr_saturated"`` fallback.

        Parameters
        ----------
        dx : ndarray (3,)
            State deviation (m/s, rad/s, m/s).
        target : Target, optional
            Steady-state target (dx_s, dU_s); ``None`` is ``Target()``, for which this is K dx saturated.

        Returns
        -------
        ndarray (2,)
            The input deviation (N), clipped to :attr:`input_box`.
        """
        t = require_target(target)
        return self.saturate(self.K @ (dx - t.dx) + t.du)

    def initial_guess(self, dx: np.ndarray, target: Target | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Cold-start plan (dx (N+1, 3), dU (N, 2) in N): the saturated LQR feedback simulated from dx.

        The feedback is :meth:`feedback`, the model f~(dx, dU) + d with the target's disturbance d.
        Where a step of the model fails, is not finite or leaves Delta X (17b), the state is held.

        Parameters
        ----------
        dx : array_like (3,)
            Initial state deviation dx(k) (m/s, rad/s, m/s).
        target : Target, optional
            Steady-state target and disturbance; ``None`` is ``Target()`` (the paper's problem).

        Returns
        -------
        dx_pred : ndarray (N+1, 3)
            Simulated states (m/s, rad/s, m/s), starting with ``dx``.
        du_pred : ndarray (N, 2)
            Inputs K (dx - dx_s) + dU_s saturated to :attr:`input_box` (N).
        """
        return self._unpack(self._rollout_guess(np.asarray(dx, dtype=float), require_target(target)))

    def set_plan(self, dx_pred: np.ndarray, du_pred: np.ndarray, age: int = 0, shift: bool = True) -> None:
        """Adopt a plan (dx (N+1, 3), dU (N, 2) in N) as if this controller had found it.

        It becomes the warm start of the next :meth:`solve` and the plan of the
        ``"shifted_plan"`` fallback; used by solvers that share this problem
        (:mod:`drift.control.sqp`).  ``age`` is the number of sampling instants
        between the plan and the previous one of the next solve (0: the plan
        was made at the previous instant).  With ``shift=False`` the next solve
        starts from the plan itself, unshifted (a solve at the same instant,
        e.g. to check that the plan is a local solution).  With soft
        constraints the slacks of the warm start are those the plan needs.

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
        """The largest slack a plan needs in the soft constraints (relative units, module docstring).

        Parameters
        ----------
        dx_pred : ndarray (N+1, 3)
            Predicted state deviations dx(k..k+N) (m/s, rad/s, m/s).
        target : Target, optional
            The target the plan was made for (centre of (18f)); ``None`` is ``Target()``.

        Returns
        -------
        float
            The largest of max(0, |dx_i - c_i| / h_i - 1) over the rows of Delta X (17b) at
            tau = k+1..k+N-1 and max(0, V(dx_N - dx_s) / alpha - 1) of (18f); 0.0 with hard constraints
            (:attr:`~drift.control.base.ControlResult.slack`).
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
        target : Target, optional
            Steady-state target of the LQR fallback; ``None`` is ``Target()``.

        Returns
        -------
        du : ndarray (2,)
            ``plan[age]``, or K (dx - dx_s) + dU_s saturated to :attr:`input_box` (:meth:`feedback`) (N).
        name : str
            ``"shifted_plan"`` or ``"lqr_saturated"``.
        """
        if plan is not None and age < len(plan):
            return plan[age].copy(), "shifted_plan"
        return self.feedback(dx, target), "lqr_saturated"

    def outside_state_set(
        self, dx: np.ndarray, plan: np.ndarray | None, age: int, target: Target | None = None
    ) -> ControlResult | None:
        """The failure result for a measured dx outside Delta X (with the fallback of ``plan``), else None.

        Parameters
        ----------
        dx : ndarray (3,)
            Measured state deviation dx(k) (m/s, rad/s, m/s).
        plan : ndarray (N, 2) or None
            Input deviations of the last successful plan (N), as in :meth:`fallback_input`.
        age : int
            Sampling instants since ``plan`` was made.
        target : Target, optional
            Steady-state target of the LQR fallback; ``None`` is ``Target()``.

        Returns
        -------
        ControlResult or None
            None if dx lies in Delta X (17b) or the constraints are soft (the state is solved for); else
            ``success=False``, status ``"initial_state_outside_state_set"``, zero solve time and
            iterations, and the input of :meth:`fallback_input`.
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
        """Solve Problem 1 for the measured deviation dx(k) (m/s, rad/s, m/s).

        Parameters
        ----------
        dx : array_like (3,)
            Measured state deviation dx(k) = x(k) - x_ref (m/s, rad/s, m/s), the initial condition (18c).
        target : Target, optional
            Steady-state target (dx_s, dU_s) and model disturbance d (module docstring); ``None`` is
            ``Target()``, the paper's problem.  Not checked for being a steady state of f~ + d (the
            caller's job, e.g. an offset-free estimator).

        Returns
        -------
        ControlResult
            The first optimal input dU*(k) (N) with the predicted trajectories,
            IPOPT status, iteration count, wall-clock solve time (s) and cost
            (with soft constraints, the penalty included); ``slack`` is
            :meth:`plan_slack` of the plan.  On failure ``success=False`` and
            the fallback input of the module docstring.  A status
            :data:`IPOPT_ACCEPTABLE` is a success unless
            :attr:`IpoptSettings.accept_acceptable` is False.

        Raises
        ------
        ValueError
            dx is not a finite 3-vector, or ``target`` is not a :class:`~drift.control.base.Target`.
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
        """Weights of an exact l1 penalty for the soft version of this (hard) problem, from its multipliers.

        The hard problem is solved cold (from :meth:`initial_guess`; the warm start and plan of this
        controller are left alone) at each state; of every feasible solve, IPOPT's multipliers of the
        state-box bounds at tau = k+1..k+N-1 (``lam_x``, per unit of the scaled variable dx / s, s =
        :attr:`variable_scaling`) become |lam| h / s per unit half-width h
        (:func:`~drift.control.soft_constraints.relative_box_multipliers`) and that of (18f), scaled as
        V / alpha <= 1 in the NLP (``lam_g``), is already per unit of s_f.  The largest of each are
        passed to :meth:`SoftPenalty.from_multipliers <drift.control.base.SoftPenalty.from_multipliers>`.

        Exactness (the exact-penalty theorem for an l1 penalty: a weight above the dual norm, here the
        largest absolute multiplier, of the constraint it prices): at every state whose hard problem has a
        KKT point with multipliers below the weights, that point is a KKT point of the soft problem with
        zero slacks, so the soft NMPC returns the hard solution.  The weights are only as good as the
        sample: states whose hard multipliers exceed them (near the border of the feasible set the
        multipliers grow without bound) may get a nonzero slack though the hard problem is feasible.

        Parameters
        ----------
        states : array_like (M, 3)
            State deviations to sample (m/s, rad/s, m/s); states outside Delta X (17b) are skipped.
        factor : float
            Safety factor > 1 on the largest multipliers.  Default: 2.
        floor : float
            Smallest multiplier assumed (cost units), > 0.  Default: 1.
        target : Target, optional
            The target of the solves; ``None`` is ``Target()``.

        Returns
        -------
        SoftPenalty
            ``factor * max(largest multiplier, floor)`` for the state rows and for (18f) (the terminal
            weight is ``factor * floor`` without terminal ingredients).

        Raises
        ------
        ValueError
            This NMPC has soft constraints; ``states`` is not a finite (M, 3) array with M >= 1; ``factor``
            or ``floor`` out of range; the hard problem was feasible at none of the states.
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
    """The target of a solve: ``None`` is ``Target()`` (the paper's problem).

    Parameters
    ----------
    target : Target or None
        Steady-state target and disturbance (:class:`~drift.control.base.Target`).

    Returns
    -------
    Target
        ``target``, or for None the read-only :meth:`Target.zero() <drift.control.base.Target.zero>`
        (one instance: a solve asks for it every step).

    Raises
    ------
    ValueError
        ``target`` is neither None nor a :class:`~drift.control.base.Target`.
    """
    if target is None:
        return _ZERO_TARGET
    if not isinstance(target, Target):
        raise ValueError(f"target must be a drift.control.base.Target or None, got {type(target).__name__}")
    return target
