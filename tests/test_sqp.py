"""Real-time path of Problem 1 (drift.realtime.sqp): same answers as the IPOPT reference, visible fallback, bad input.

Tolerances (stated in the module docstring of the tests and in notebook 09):

* one solve from the same state and the same cold start: inputs within 1e-2 N
  and predicted states within 1e-6 (m/s, rad/s) of IPOPT's; or else (Problem 1
  is not convex) another local solution: a feasible plan of Problem 1 whose
  cost is at most 0.1 % above IPOPT's (often below), on at most 15 % of the
  states;
* closed loop of Section 4.1: each state, in its own unit, within what inputs
  1e-2 N apart make of it through the loop linearized at the reference
  (conftest.propagated_input_tolerance), until the first step where the two
  solvers' local solutions part (Problem 1 has several local minima once dx(N)
  reaches the boundary of Omega); there both answer with a feasible converged
  plan, and after it no solver tolerance bounds their distance: each loop keeps
  the constraints and Omega.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import propagated_input_tolerance
from drift.control.codegen import NumericFunction, compile_function
from drift.control.nmpc import NMPC
from drift.realtime import problem1_controller
from drift.realtime.sqp import SQPNMPC, SQPSettings
from drift.scenarios import NMPC_DX0 as DX0
from drift.scenarios import PAPER_ALPHA
from drift.scenarios import PAPER_Q as Q
from drift.scenarios import PAPER_R as R
from drift.simulation import simulate

INPUT_TOL = 1e-2  # N: SQPSettings().step_tol (1e-5 kN), the step at which the SQP stops
STATE_TOL = 1e-6  # m/s, rad/s: a plan of N = 15 steps whose inputs are INPUT_TOL apart, |B| INPUT_TOL ~ 5e-8 a step


@pytest.fixture(scope="module")
def reference(nmpc_system, nmpc_terminal) -> NMPC:
    return NMPC(nmpc_system, Q, R, 15, terminal=nmpc_terminal, alpha=PAPER_ALPHA)


@pytest.fixture(scope="module")
def fast(nmpc_system, nmpc_terminal) -> SQPNMPC:
    return SQPNMPC(NMPC(nmpc_system, Q, R, 15, terminal=nmpc_terminal, alpha=PAPER_ALPHA))


def _states(seed: int, n: int) -> np.ndarray:
    """Deviations up to the size of the paper's initial deviation (seeded)."""
    rng = np.random.default_rng(seed)
    scale = np.abs(DX0)
    return rng.uniform(-1.0, 1.0, (n, 3)) * scale * rng.uniform(0.1, 1.0, (n, 1))


def _same(a, b) -> bool:
    """a and b are the same solution of Problem 1 (inputs within INPUT_TOL, states within STATE_TOL)."""
    return bool(
        np.max(np.abs(a.du_pred - b.du_pred)) <= INPUT_TOL and np.max(np.abs(a.dx_pred - b.dx_pred)) <= STATE_TOL
    )


def _feasible_plan(res, dx, reference: NMPC) -> bool:
    """The plan satisfies (18b)-(18f) of the reference's NLP, checked with the reference's own f~ and sets."""
    f = reference.prediction_step()
    xs, us = res.dx_pred, res.du_pred
    defects = [np.max(np.abs(np.asarray(f(xs[k], us[k])).ravel() - xs[k + 1])) for k in range(reference.N)]
    return bool(
        np.allclose(xs[0], dx)
        and max(defects) <= 1e-7
        and reference.input_box.violation(us).max() <= 1e-6
        and reference.state_box.violation(xs[:-1]).max() <= 1e-9
        and reference.terminal.V(xs[-1]) <= reference.alpha * (1 + 1e-7)
    )


def test_one_solve_matches_ipopt_on_many_states(fast, reference):
    verdicts, fallbacks = [], 0
    for dx in _states(11, 40):
        fast.reset()
        reference.reset()
        a, b = fast.solve(dx), reference.solve(dx)
        assert a.success == b.success or a.reference_fallback
        if not b.success:
            continue
        if a.reference_fallback:
            fallbacks += 1
            continue
        assert a.status == "sqp:converged" and a.iterations >= 1
        if _same(a, b):
            verdicts.append("same")
        else:  # Problem 1 is not convex: another feasible local solution of (nearly) the same cost
            assert _feasible_plan(a, dx, reference)
            assert a.cost <= (1 + 1e-3) * b.cost
            verdicts.append("other local solution")
    assert verdicts.count("same") >= 0.85 * len(verdicts) and len(verdicts) >= 30
    assert fallbacks <= 4


def test_warm_started_solves_match_ipopt_along_the_closed_loop(fast, reference, nmpc_system):
    """From the same plan (handed to IPOPT with set_plan), both solvers return the same next plan."""
    run = simulate(nmpc_system, reference, DX0, 120)
    fast.reset()
    same = 0
    for k in range(60, 119, 6):  # steady part: a unique, well-conditioned solution
        fast.reset()
        first = fast.solve(run.dx[k])
        assert first.success and not first.reference_fallback
        reference.reset()
        reference.set_plan(first.dx_pred, first.du_pred)
        a, b = fast.solve(run.dx[k + 1]), reference.solve(run.dx[k + 1])
        assert a.success and b.success and not a.reference_fallback
        same += _same(a, b)
        assert a.iterations <= 4  # quadratic convergence from the shifted plan
    assert same == 10


def test_closed_loop_agrees_with_ipopt(fast, reference, nmpc_system, nmpc_terminal):
    a = simulate(nmpc_system, fast, DX0, 200)
    b = simulate(nmpc_system, reference, DX0, 200)
    assert not a.terminated and not b.terminated
    # steps 0, 1: Problem 1 is infeasible with the paper's alpha; both apply the same fallback
    assert list(a.step_success[:2]) == list(b.step_success[:2]) == [False, False]
    assert a.reference_fallback[:2].all() and a.fallback[:2] == b.fallback[:2]
    # the two solvers answer one state with inputs INPUT_TOL apart: per state, in its own unit, the loops stay within
    # what that makes of it through the linearized loop, until their local solutions part
    tol = propagated_input_tolerance(nmpc_system, nmpc_terminal, INPUT_TOL, len(a.dx) - 1)
    apart = np.any(np.abs(a.dx - b.dx) > tol, axis=1)
    parted = int(np.argmax(apart)) if apart.any() else len(apart)
    assert parted > 20
    if parted < len(apart):  # the step before: one state, two converged feasible plans of Problem 1
        dx = a.dx[parted - 1]
        simulate(nmpc_system, fast, DX0, parted - 1)
        simulate(nmpc_system, reference, DX0, parted - 1)
        ra, rb = fast.solve(dx), reference.solve(b.dx[parted - 1])
        np.testing.assert_array_equal(ra.du, a.du[parted - 1])  # the same step again (deterministic)
        np.testing.assert_array_equal(rb.du, b.du[parted - 1])
        assert ra.success and (ra.status == "sqp:converged" or ra.status.endswith("ipopt:Solve_Succeeded"))
        assert rb.success and rb.status == "Solve_Succeeded"  # IPOPT's own KKT test (tol 1e-8)
        assert _feasible_plan(ra, dx, reference)
        assert np.max(np.abs(ra.du - rb.du)) > INPUT_TOL  # two local solutions, not one solved twice
    # after it no tolerance of the solvers bounds their distance; each loop keeps the constraints and Omega
    for run in (a, b):
        assert run.max_constraint_violation() <= 1e-6
        assert np.all(nmpc_terminal.V(run.dx[40:]) <= PAPER_ALPHA)
    # the fast path answers most steps itself; every fallback is counted and named
    assert a.reference_fallbacks == sum("-> ipopt:" in s for s in a.status)
    assert a.reference_fallbacks <= 12
    assert all(s == "sqp:converged" or s.startswith("sqp:") and "-> ipopt:" in s for s in a.status)
    assert a.capped_steps == 0  # cap_policy="reference": a cap hands the step to IPOPT, no best iterate answers
    assert np.all(a.solver_time <= a.solve_time + 1e-12)


def test_interpreted_and_compiled_paths_agree(nmpc_system, nmpc_terminal, fast):
    slow = SQPNMPC(NMPC(nmpc_system, Q, R, 15, terminal=nmpc_terminal, alpha=PAPER_ALPHA), SQPSettings(compiled=False))
    assert fast.compiled and not slow.compiled
    for dx in _states(5, 3):
        fast.reset()
        slow.reset()
        a, b = fast.solve(dx), slow.solve(dx)
        assert a.iterations == b.iterations
        np.testing.assert_allclose(a.du_pred, b.du_pred, atol=1e-8)


def test_without_terminal_ingredients(nmpc_system):
    ref = NMPC(nmpc_system, Q, R, 10)
    fast = SQPNMPC(NMPC(nmpc_system, Q, R, 10))
    dx = 0.3 * DX0
    a, b = fast.solve(dx), ref.solve(dx)
    assert a.status == "sqp:converged"
    assert _same(a, b)


def test_failure_falls_back_to_ipopt_visibly(nmpc_system, nmpc_terminal, reference):
    one_iteration = SQPNMPC(
        NMPC(nmpc_system, Q, R, 15, terminal=nmpc_terminal, alpha=PAPER_ALPHA), SQPSettings(max_iter=1)
    )
    dx = 0.5 * DX0
    res = one_iteration.solve(dx)
    assert res.reference_fallback and not res.capped and res.status.startswith("sqp:max_iter -> ipopt:")
    reference.reset()
    ref = reference.solve(dx)
    assert res.success == ref.success
    np.testing.assert_allclose(res.du, ref.du, atol=1e-6)
    # infeasible Problem 1 (the paper's initial state, alpha = 13433): IPOPT fails too -> its fallback
    one_iteration.reset()
    bad = one_iteration.solve(DX0)
    assert not bad.success and bad.reference_fallback and bad.fallback == "lqr_saturated"
    assert np.all(np.isfinite(bad.du))


def test_state_outside_the_state_set_is_reported(fast, nmpc_system):
    outside = nmpc_system.state_set.ub + 1.0
    fast.reset()
    res = fast.solve(outside)
    assert not res.success and res.status.startswith("sqp:initial_state_outside_state_set")
    assert not res.reference_fallback and np.all(np.isfinite(res.du))


@pytest.mark.parametrize(
    "bad",
    [
        dict(max_iter=0),
        dict(step_tol=0.0),
        dict(feasibility_tol=-1.0),
        dict(hessian_floor=float("nan")),
        dict(max_iter=2.5),
        dict(max_backtracks=0),
        dict(backtrack_factor=1.0),
        dict(armijo=0.5),
        dict(merit_slack=-1e-12),
        dict(penalty_growth=1.0),
        dict(penalty_offset=0.0),
        dict(qp_primal_tol=0.0),
        dict(qp_iter_limit=0),
        dict(compiled=1),
        dict(convexification="clip"),
        dict(saturation_tol=-1e-9),
    ],
)
def test_bad_settings_raise(bad):
    with pytest.raises(ValueError, match=f"SQPSettings.{next(iter(bad))}"):
        SQPSettings(**bad)


def test_solver_vocabulary(reference):
    assert problem1_controller(reference, "ipopt") is reference
    with pytest.raises(ValueError, match=r"solver must be one of \('ipopt', 'sqp', 'rti'\), got 'fast'"):
        problem1_controller(reference, "fast")
    with pytest.raises(ValueError, match="settings must be SQPSettings"):
        SQPNMPC(reference, {"max_iter": 3})


def test_bad_input_raises(fast):
    with pytest.raises(ValueError, match="finite 3-vector"):
        fast.solve(np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="finite 3-vector"):
        fast.solve(np.zeros(2))
    with pytest.raises(ValueError, match="must be an NMPC"):
        SQPNMPC("ipopt")


def test_numeric_function_matches_casadi(tmp_path, monkeypatch):
    import casadi as ca

    monkeypatch.setenv("DRIFT_CODEGEN_DIR", str(tmp_path))
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y", 2, 2)
    fn = ca.Function("drift_test_fn", [x, y], [ca.sin(x) * y[0, 1], ca.densify(ca.mtimes(y, y.T))])
    built = compile_function(fn)
    assert built.compiled and built.library.startswith(str(tmp_path))
    a, b = np.array([0.1, 0.2, 0.3]), np.array([[1.0, 2.0], [3.0, 4.0]])
    for f in (built.numeric, NumericFunction(fn)):
        o1, o2 = f(a, b.ravel(order="F"))
        np.testing.assert_allclose(o1, np.sin(a) * 2.0)
        np.testing.assert_allclose(o2.reshape(2, 2, order="F"), b @ b.T)
    again = compile_function(fn)  # cached: same library, no recompilation
    assert again.library == built.library
    with pytest.raises(ValueError, match="not dense"):
        NumericFunction(ca.Function("sp", [x], [ca.jacobian(ca.sin(x), x)]))
    sparse = compile_function(ca.Function("drift_test_sparse", [x], [ca.jacobian(ca.sin(x), x)]))
    assert sparse.compiled and sparse.numeric is None  # a sparse output: called through the external alone
    np.testing.assert_allclose(np.array(sparse.function(a)), np.diag(np.cos(a)))


def test_no_compiler_falls_back_to_the_interpreter(tmp_path, monkeypatch):
    import casadi as ca

    monkeypatch.setenv("DRIFT_CODEGEN_DIR", str(tmp_path))
    monkeypatch.setenv("CC", "no-such-compiler-drift")
    x = ca.SX.sym("x", 2)
    with pytest.warns(RuntimeWarning, match="no C compiler"):
        built = compile_function(ca.Function("drift_test_nocc", [x], [2 * x]))
    assert not built.compiled and built.reason
    np.testing.assert_allclose(built.numeric(np.array([1.0, 2.0]))[0], [2.0, 4.0])
