"""Peers of the reference NMPC (Problem 1, (18)-(19)) for the benchmark: :class:`DoMPCPeer` poses the same problem in
do-mpc, built from the :class:`~drift.control.nmpc.NMPC` so that it is the same by construction (its prediction map f~
(15), cost, bounds, terminal constraint (18f), scaling and IPOPT options); :func:`casadi_peer` solves the NMPC's own NLP
by another CasADi ``nlpsol`` plugin (:data:`CASADI_PEERS`). The peers differ from the NMPC in their warm and cold
starts, so their iterates and times differ while their solutions agree to IPOPT's tolerance.
"""

from __future__ import annotations

import contextlib
import io
import time
import warnings
from typing import Any, Literal, NamedTuple, get_args

import casadi as ca
import numpy as np

from ..control.base import ControlResult
from ..control.nmpc import NMPC, IpoptSettings
from ..control.nmpc_nlp import StageOrder, stage_order
from ..control.validation import deviation_vector

__all__ = ["CASADI_PEERS", "PEER_LAYOUTS", "PeerLayout", "CasadiPeer", "DoMPCPeer", "StageWiseSolver", "casadi_peer"]

_SQP_OPTIONS = {
    "print_header": False,
    "print_iteration": False,
    "print_status": False,
    "max_iter": 100,
    "convexify_strategy": "eigen-reflect",
}


PeerLayout = Literal["nmpc", "stage_wise"]
"""Order of the NLP handed to a CasADi peer (:func:`casadi_peer`)."""

PEER_LAYOUTS: tuple[str, ...] = get_args(PeerLayout)
"""The layouts of :data:`PeerLayout`."""


class CasadiPeer(NamedTuple):
    """A CasADi ``nlpsol`` peer of the NMPC: plugin, options and the layout of the NLP it is given."""

    plugin: str
    options: dict[str, Any]
    layout: PeerLayout = "nmpc"


def _sqpmethod(qpsol: str, qp_options: dict[str, Any], layout: PeerLayout = "nmpc") -> CasadiPeer:
    options = {**_SQP_OPTIONS, "qpsol": qpsol, "qpsol_options": {"error_on_fail": False, **qp_options}}
    return CasadiPeer("sqpmethod", options, layout)


CASADI_PEERS: dict[str, CasadiPeer] = {
    "casadi_sqp_qrqp": _sqpmethod("qrqp", {"print_iter": False, "print_header": False, "print_info": False}),
    "casadi_sqp_osqp": _sqpmethod("osqp", {"osqp": {"verbose": False}}),
    "casadi_sqp_daqp": _sqpmethod("daqp", {}),
    "casadi_sqp_hpipm": _sqpmethod("hpipm", {}, "stage_wise"),
    "fatrop": CasadiPeer(
        "fatrop", {"structure_detection": "auto", "fatrop.print_level": 0, "fatrop.max_iter": 200}, "stage_wise"
    ),
}
"""Peer name -> :class:`CasadiPeer`: CasADi's ``sqpmethod`` (exact Hessian reflected to convexity) with the QP plugins
of the casadi wheel, and fatrop; hpipm and fatrop get the NLP in stage order, since both refuse the NMPC's at setup."""


class StageWiseSolver:
    """An ``nlpsol`` on the NLP of Problem 1 in stage order, called and answering in the NMPC's order (all states, then
    all inputs, then the slacks).

    Parameters
    ----------
    oracle : casadi.Function
        The NMPC's NLP ``(x, p) -> (f, g)``.
    order : StageOrder
    plugin : str
    options : dict
        For fatrop ``"equality"`` is derived from ``lbg``, ``ubg`` unless given.
    lbg, ubg : ndarray (n_g,)
    """

    def __init__(
        self,
        oracle: ca.Function,
        order: StageOrder,
        plugin: str,
        options: dict[str, Any],
        lbg: np.ndarray,
        ubg: np.ndarray,
    ) -> None:
        self.order = order
        self._inverse = np.argsort(order.variables)
        w = ca.SX.sym("w", len(order.variables))
        p = ca.SX.sym("p", oracle.size1_in(1))
        f, g = oracle.call([w[self._inverse.tolist()], p])[:2]
        g = ca.diag(ca.DM(order.signs)) @ g[order.constraints.tolist()]
        lo, hi = self._g_bounds(lbg, ubg)
        if plugin == "fatrop" and "equality" not in options:
            options = {**options, "equality": [bool(a == b) for a, b in zip(lo, hi)]}
        self.solver = ca.nlpsol(f"peer_{plugin}_stage_wise", plugin, {"x": w, "p": p, "f": f, "g": g}, options)

    def _g_bounds(self, lbg: Any, ubg: Any) -> tuple[np.ndarray, np.ndarray]:
        o = self.order
        lo, hi = np.asarray(lbg, dtype=float)[o.constraints], np.asarray(ubg, dtype=float)[o.constraints]
        return np.where(o.signs > 0, lo, -hi), np.where(o.signs > 0, hi, -lo)

    def __call__(self, *, x0: Any, p: Any, lbx: Any, ubx: Any, lbg: Any, ubg: Any) -> dict[str, ca.DM]:
        """Solve; the arguments and the solution (``x``, ``f``, ``g``, ``lam_x``, ``lam_g``) in the NMPC's order."""
        v = self.order.variables
        lo, hi = self._g_bounds(lbg, ubg)
        x0, lbx, ubx = (np.asarray(a, dtype=float).ravel()[v] for a in (x0, lbx, ubx))
        sol = self.solver(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=lo, ubg=hi)
        out = dict(sol)
        for key in ("x", "lam_x"):
            out[key] = ca.DM(np.asarray(sol[key]).ravel()[self._inverse])
        for key in ("g", "lam_g"):
            back = np.empty(len(self.order.constraints))
            back[self.order.constraints] = np.asarray(sol[key]).ravel() * self.order.signs
            out[key] = ca.DM(back)
        return out

    def stats(self) -> dict[str, Any]:
        """The plugin's statistics; a numeric ``return_status`` (fatrop's) is replaced by CasADi's unified status."""
        stats = dict(self.solver.stats())
        if not isinstance(stats.get("return_status"), str):
            code = stats.get("return_status")
            stats["return_status"] = f"{stats.get('unified_return_status', 'unknown')} ({code})"
        return stats


def casadi_peer(nmpc: NMPC, plugin: str, options: dict[str, Any], layout: PeerLayout = "nmpc") -> NMPC:
    """A copy of ``nmpc`` (reset) whose NLP is solved by the CasADi ``nlpsol`` ``plugin`` with ``options``, in the
    NMPC's order or in stage order (:class:`StageWiseSolver`); ValueError for an argument of the wrong kind,
    RuntimeError (CasADi's) if the plugin cannot be set up on this NLP.

    Parameters
    ----------
    nmpc : NMPC
    plugin : str
    options : dict
    layout : {"nmpc", "stage_wise"}
    """
    if not isinstance(nmpc, NMPC):
        raise ValueError(f"nmpc must be a drift.control.nmpc.NMPC, got {type(nmpc).__name__}")
    if layout not in PEER_LAYOUTS:
        raise ValueError(f"layout must be one of {PEER_LAYOUTS}, got {layout!r}")
    nlp = nmpc._nlp
    opts = {"print_time": False, "record_time": True, "show_eval_warnings": False, **options}
    with contextlib.redirect_stderr(io.StringIO()):  # a refused NLP: CasADi's warnings, then its error
        if layout == "stage_wise":
            order = stage_order(nmpc.N, nmpc.constraints == "soft", nmpc.terminal is not None)
            solver = StageWiseSolver(nlp.solver.oracle(), order, plugin, opts, nlp.lbg, nlp.ubg)
        else:
            if plugin == "fatrop" and "equality" not in opts:
                opts["equality"] = [bool(lo == hi) for lo, hi in zip(nlp.lbg, nlp.ubg)]
            solver = ca.nlpsol(f"peer_{plugin}", plugin, nlp.solver.oracle(), opts)
    return nmpc._with_solver(solver)


def _import_do_mpc() -> Any:
    """Import do-mpc without its notices about optional features (ONNX, OPC UA, PyTorch)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        try:
            import do_mpc
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("DoMPCPeer needs do-mpc: pip install do-mpc==5.1.2") from exc
    return do_mpc


class DoMPCPeer:
    """Problem 1 of ``nmpc`` solved with do-mpc (module docstring), with IPOPT's options ``ipopt`` (default: the
    NMPC's); ValueError for arguments of another type, ImportError without do-mpc.

    Parameters
    ----------
    nmpc : NMPC
    ipopt : IpoptSettings, optional
    """

    def __init__(self, nmpc: NMPC, ipopt: IpoptSettings | None = None) -> None:
        if not isinstance(nmpc, NMPC):
            raise ValueError(f"nmpc must be a drift.control.nmpc.NMPC, got {type(nmpc).__name__}")
        if ipopt is not None and not isinstance(ipopt, IpoptSettings):
            raise ValueError(f"ipopt must be IpoptSettings, got {type(ipopt).__name__}")
        self.nmpc = nmpc
        self.N = nmpc.N
        self.options: dict[str, Any] = (nmpc.ipopt if ipopt is None else ipopt).casadi_options()
        self._build(_import_do_mpc())
        self.reset()

    # ----------------------------------------------------------------- NLP
    def _build(self, do_mpc: Any) -> None:
        nmpc, N = self.nmpc, self.N
        f = nmpc.prediction_step()
        model = do_mpc.model.Model("discrete", "SX")
        dx = model.set_variable("_x", "dx", shape=(3, 1))
        du = model.set_variable("_u", "du", shape=(2, 1))
        model.set_rhs("dx", f(dx, du))  # (18b): next state f~(dx, dU)
        model.setup()
        mpc = do_mpc.controller.MPC(model)
        settings = mpc.settings  # do-mpc's MPCSettings (set_param is deprecated)
        settings.n_horizon = N
        settings.t_step = nmpc.system.Ts
        settings.state_discretization = "discrete"
        settings.store_full_solution = False
        settings.store_lagr_multiplier = False
        settings.use_terminal_bounds = False
        settings.nlpsol_opts = dict(self.options)
        lterm = ca.bilin(ca.DM(nmpc.Q), dx, dx) + ca.bilin(ca.DM(nmpc.R), du, du)  # (19b)
        P = None if nmpc.terminal is None else ca.DM(nmpc.terminal.P)
        mterm = ca.DM(0.0) if P is None else ca.bilin(P, dx, dx)  # (19c)
        mpc.set_objective(lterm=lterm, mterm=mterm)
        mpc.set_rterm(du=0.0)  # (19b) penalizes dU itself, not its increments
        mpc.bounds["lower", "_x", "dx"] = nmpc.state_box.lb  # (18e), stages 1..N-1
        mpc.bounds["upper", "_x", "dx"] = nmpc.state_box.ub
        mpc.bounds["lower", "_u", "du"] = nmpc.input_box.lb  # (18d)
        mpc.bounds["upper", "_u", "du"] = nmpc.input_box.ub
        x_scale, u_scale = nmpc.variable_scaling
        mpc.scaling["_x", "dx"] = x_scale
        mpc.scaling["_u", "du"] = u_scale
        with warnings.catch_warnings():
            # do-mpc 5.1.2 applies np.any to a CasADi DM in its bound check (a casadi FutureWarning).
            warnings.simplefilter("ignore", FutureWarning)
            mpc.prepare_nlp()
            if P is not None:  # (18f) at stage N only
                xN = mpc.opt_x_unscaled["_x", N, 0, -1]
                mpc.nlp_cons.append(ca.bilin(P, xN, xN) / nmpc.alpha)
                mpc.nlp_cons_lb.append(np.array([-np.inf]))
                mpc.nlp_cons_ub.append(np.array([1.0]))
            mpc.create_nlp()
        self.model, self.mpc = model, mpc
        # flat positions of dx(0..N) and dU(0..N-1) in do-mpc's vector of decision variables
        self._ix = np.asarray(mpc.opt_x.f["_x", :, 0, -1], dtype=int).reshape(N + 1, 3)
        self._iu = np.asarray(mpc.opt_x.f["_u", :, 0], dtype=int).reshape(N, 2)

    # ------------------------------------------------------------ interface
    def reset(self) -> None:
        """Forget do-mpc's history, its warm start and the last plan: the next solve starts cold."""
        self.mpc.reset_history()
        self._cold = True
        self._plan: np.ndarray | None = None
        self._plan_age = 0

    def _cold_start(self, dx: np.ndarray) -> None:
        self.mpc.x0 = dx
        self.mpc.u0 = self.nmpc.saturate(self.nmpc.K @ dx)
        self.mpc.set_initial_guess()
        self._cold = False

    def _fallback(self, dx: np.ndarray) -> tuple[np.ndarray, str]:
        return self.nmpc.fallback_input(dx, self._plan, self._plan_age)

    def _failure(
        self, dx: np.ndarray, status: str, solve_time: float, iterations: int, solver_time: float | None
    ) -> ControlResult:
        du, fb = self._fallback(dx)
        self._cold = True  # do not warm-start from a failed iterate
        return ControlResult.failed(du, fb, status, solve_time, iterations, solver_time)

    def _cost(self, dxs: np.ndarray, dus: np.ndarray) -> float:
        nmpc = self.nmpc
        J = float(np.einsum("ki,ij,kj->", dxs[:-1], nmpc.Q, dxs[:-1]) + np.einsum("ki,ij,kj->", dus, nmpc.R, dus))
        if nmpc.terminal is not None:
            J += float(nmpc.terminal.V(dxs[-1]))
        return J

    def solve(self, dx: np.ndarray) -> ControlResult:
        """Solve Problem 1 with do-mpc from the measured deviation ``dx`` (18c), answering as
        :meth:`~drift.control.nmpc.NMPC.solve` (the NMPC's fallback on failure or outside Delta X); ValueError if ``dx``
        is not a finite 3-vector.

        Parameters
        ----------
        dx : array_like (3,) (m/s, rad/s, m/s)
        """
        dx = deviation_vector(dx)
        self._plan_age += 1
        outside = self.nmpc.outside_state_set(dx, self._plan, self._plan_age)
        if outside is not None:
            return outside
        if self._cold:
            self._cold_start(dx)
        mpc = self.mpc
        t0 = time.perf_counter()
        try:
            mpc.make_step(dx.reshape(3, 1))
            error = ""
        except RuntimeError as exc:  # CasADi raises on evaluation errors (NaN in the model)
            error = str(exc)
        solve_time = time.perf_counter() - t0
        if error:
            return self._failure(dx, error, solve_time, 0, None)
        stats = mpc.solver_stats
        status = str(stats.get("return_status", "unknown"))
        iters = int(stats.get("iter_count", 0))
        solver_time = float(stats["t_wall_total"]) if "t_wall_total" in stats else None
        z = np.asarray(mpc.opt_x_num_unscaled.master.full()).ravel()  # physical units
        dxs, dus = z[self._ix], z[self._iu]
        if not (bool(stats.get("success", False)) and np.all(np.isfinite(dxs)) and np.all(np.isfinite(dus))):
            return self._failure(dx, status, solve_time, iters, solver_time)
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
            cost=self._cost(dxs, dus),
            solver_time=solver_time,
        )

    def __repr__(self) -> str:
        term = "none" if self.nmpc.terminal is None else f"alpha={self.nmpc.alpha:g}"
        return f"DoMPCPeer(N={self.N}, terminal={term})"
