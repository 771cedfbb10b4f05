"""The verdict functions (drift.studies.verdicts, drift.studies.feasibility, ClosedLoopResult) on hand-made cases.

Every closed loop here is a small synthetic :class:`~drift.simulation.ClosedLoopResult` on the real transformed
system at the reference (36); the expected verdicts are worked out by hand from the definitions in
:mod:`drift.studies.verdicts` and from the sets (12a), (12b) typed from the paper, not from the code under test.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from drift.control.nmpc import IpoptSettings
from drift.simulation import ClosedLoopResult
from drift.studies.feasibility import FeasibilityResult, min_feasible_horizon, reachable_terminal_value
from drift.studies.verdicts import (
    diverged,
    input_violation,
    left_state_set,
    run_summary,
    run_verdict,
    terminal_region_entry,
)
from drift.vehicle.constraints import Box

Q = np.diag([250.0, 250.0, 30.0])  # (39)
MU_FZF, MU_FZR = 7295.9, 6190.4  # |D_sf|, |D_sr| as printed in Table 1 (N): the limits (4a), (4b) of U (12a)


def closed_loop(system, dx, du=None, *, terminated="", step_success=None) -> ClosedLoopResult:
    """A recorded run with states ``dx`` (n + 1, 3) and inputs ``du`` (n, 2), zeros by default."""
    dx = np.asarray(dx, dtype=float).reshape(-1, 3)
    n = len(dx) - 1
    du = np.zeros((n, 2)) if du is None else np.asarray(du, dtype=float).reshape(n, 2)
    ok = np.ones(n, dtype=bool) if step_success is None else np.asarray(step_success, dtype=bool)
    return ClosedLoopResult(
        Ts=0.01,
        dx=dx,
        du=du,
        step_success=ok,
        status=["Solve_Succeeded"] * n,
        fallback=[""] * n,
        solve_time=np.zeros(n),
        iterations=np.zeros(n, dtype=int),
        terminated=terminated,
        system=system,
    )


def straight_to(system, final, n: int = 10, start=(1.0, 0.0, 0.0)) -> ClosedLoopResult:
    """n steps on the straight line from ``start`` to ``final`` (both inside Delta X)."""
    s = np.linspace(0.0, 1.0, n + 1)[:, None]
    return closed_loop(system, (1 - s) * np.asarray(start) + s * np.asarray(final))


# ------------------------------------------------------------------------------------------- left_state_set
def test_left_state_set_at_and_past_the_bounds_of_12b(nmpc_system):
    x_ref = nmpc_system.x_ref
    # |gamma| <= 1 rad/s (12b): dgamma = 1 - gamma_ref is on the boundary, which belongs to the set
    on_bound = [0.0, 1.0 - x_ref[1], 0.0]
    assert not left_state_set(closed_loop(nmpc_system, [[0.0, 0.0, 0.0], on_bound, [0.0, 0.0, 0.0]]))
    assert left_state_set(closed_loop(nmpc_system, [[0.0, 0.0, 0.0], [0.0, 1.0 - x_ref[1] + 1e-9, 0.0]]))
    # v_x >= 0 (12b): an absolute v_x of -0.1 m/s is outside, even if the run comes back
    assert left_state_set(closed_loop(nmpc_system, [[0.0, 0.0, 0.0], [0.0, 0.0, -x_ref[2] - 0.1], [0.0] * 3]))
    # |v_y| <= 20 m/s: v_y = -20.5 m/s is outside, -19.5 m/s inside
    assert left_state_set(closed_loop(nmpc_system, [[0.0] * 3, [-20.5 - x_ref[0], 0.0, 0.0]]))
    assert not left_state_set(closed_loop(nmpc_system, [[0.0] * 3, [-19.5 - x_ref[0], 0.0, 0.0]]))


# ------------------------------------------------------------------------------------------------ diverged
def test_diverged_compares_the_cost_norm_of_the_first_and_last_state(nmpc_system):
    # dx'Q dx: [1, 0, 0] -> 250; [0, 0, 3] -> 30 * 9 = 270 (farther, although |dv_y| fell to 0);
    # [0, 0, 2.8] -> 235.2 (nearer); the same state again -> equal, which is not divergence (strict >)
    assert diverged(straight_to(nmpc_system, [0.0, 0.0, 3.0]), Q)
    assert not diverged(straight_to(nmpc_system, [0.0, 0.0, 2.8]), Q)
    assert not diverged(straight_to(nmpc_system, [1.0, 0.0, 0.0]), Q)
    assert not diverged(straight_to(nmpc_system, [0.0, 0.0, 0.0]), Q)
    # another Q measures another distance: with weight 1 on v_x, [0, 0, 3] (9) is nearer than [1, 0, 0] (250)
    assert not diverged(straight_to(nmpc_system, [0.0, 0.0, 3.0]), np.diag([250.0, 250.0, 1.0]))


def test_diverged_when_the_run_ended_early_or_left_the_state_set(nmpc_system):
    at_rest = closed_loop(nmpc_system, np.zeros((5, 3)), terminated="plant left its domain at step 4")
    assert diverged(at_rest, Q)  # converged-looking states, but the plant left its domain
    excursion = np.zeros((5, 3))
    excursion[2, 1] = 1.0 - nmpc_system.x_ref[1] + 0.01  # gamma = 1.01 rad/s at one step, back to 0 after
    assert diverged(closed_loop(nmpc_system, excursion), Q)


# ----------------------------------------------------------------------------------------- input_violation
def test_input_violation_per_bound(nmpc_system):
    box = Box([-100.0, -50.0], [100.0, 50.0], ["dF_yf", "dF_xr"])
    du = np.array([[110.0, 0.0], [0.0, -55.0], [-130.0, 20.0], [99.0, 49.0]])
    # F_yf: 110 - 100 = 10 above, -100 - (-130) = 30 below -> 30; F_xr: -50 - (-55) = 5 below -> 5
    v = input_violation(closed_loop(nmpc_system, np.zeros((5, 3)), du), box)
    np.testing.assert_array_equal(v, [30.0, 5.0])
    inside = input_violation(closed_loop(nmpc_system, np.zeros((2, 3)), du[3:]), box)
    np.testing.assert_array_equal(inside, [0.0, 0.0])
    no_steps = input_violation(closed_loop(nmpc_system, np.zeros((1, 3))), box)
    np.testing.assert_array_equal(no_steps, [0.0, 0.0])


def test_input_violation_of_the_paper_input_set(nmpc_system):
    # Delta U (17a) = U (12a) - u_ref; 10 N above mu F_zf in F_yf and 3 N below -mu F_zr in F_xr.
    # The limits are typed from Table 1 (one decimal): the computed ones differ by < 0.05 N.
    u_ref = nmpc_system.u_ref
    du = np.array([[MU_FZF + 10.0 - u_ref[0], 0.0], [0.0, -MU_FZR - 3.0 - u_ref[1]]])
    v = input_violation(closed_loop(nmpc_system, np.zeros((3, 3)), du), nmpc_system.input_set)
    np.testing.assert_allclose(v, [10.0, 3.0], rtol=0, atol=0.05)


# ------------------------------------------------------------------------------------ terminal_region_entry
@pytest.fixture()
def unit_terminal(nmpc_terminal):
    """The terminal ingredients with P = diag(1, 64, 4): V(dx) = dv_y^2 + 64 dgamma^2 + 4 dv_x^2.

    With the binary fractions used below every V is exact in floating point.
    """
    return dataclasses.replace(nmpc_terminal, P=np.diag([1.0, 64.0, 4.0]))


def test_terminal_region_entry_first_step_and_staying(nmpc_system, unit_terminal):
    # V along the run: 4, 64 / 64 = 1, 0.25, 4 / 64 = 0.0625, 0.  With alpha = 1 the first sample inside is
    # k = 1 (V = alpha counts as inside, (24)) and every later one is inside.
    dx = [[2.0, 0.0, 0.0], [0.0, 0.125, 0.0], [0.5, 0.0, 0.0], [0.0, 0.0, 0.125], [0.0, 0.0, 0.0]]
    out = terminal_region_entry(closed_loop(nmpc_system, dx), unit_terminal, 1.0)
    assert out == {"entered_terminal_region_step": 1, "stays_in_terminal_region": True}
    # a smaller level, 0.2: k = 2 (0.25) is still outside, k = 3 (0.0625) is the first inside
    out = terminal_region_entry(closed_loop(nmpc_system, dx), unit_terminal, 0.2)
    assert out == {"entered_terminal_region_step": 3, "stays_in_terminal_region": True}
    # leaving again at k = 3 (V = 4 * 0.5625 = 2.25 > 1) breaks "stays"
    dx[3] = [0.0, 0.0, 0.75]
    out = terminal_region_entry(closed_loop(nmpc_system, dx), unit_terminal, 1.0)
    assert out == {"entered_terminal_region_step": 1, "stays_in_terminal_region": False}


def test_terminal_region_never_entered(nmpc_system, unit_terminal):
    dx = [[2.0, 0.0, 0.0], [0.0, 0.25, 0.0], [0.0, 0.0, 0.75]]  # V = 4, 4, 2.25
    out = terminal_region_entry(closed_loop(nmpc_system, dx), unit_terminal, 1.0)
    assert out == {"entered_terminal_region_step": None, "stays_in_terminal_region": False}


# ---------------------------------------------------------------------------------- run_verdict, run_summary
def test_run_verdict_collects_the_verdicts(nmpc_system, unit_terminal):
    run = straight_to(nmpc_system, [0.0, 0.0, 3.0], n=4)  # 250 -> 270 in dx'Q dx: diverged, inside Delta X
    assert run_verdict(run, Q) == {"diverged": True, "left_state_set": False}
    # V = dv_y^2 + 4 dv_x^2 along the line dx = [1 - s, 0, 3 s]: 1 at s = 0, then 0.5625 + 4 * 0.5625 = 2.8125,
    # ... -> only k = 0 is within alpha = 1
    full = run_verdict(run, Q, unit_terminal, 1.0)
    assert full == {
        "diverged": True,
        "left_state_set": False,
        "entered_terminal_region_step": 0,
        "stays_in_terminal_region": False,
    }
    assert run_verdict(run, Q, unit_terminal) == run_verdict(run, Q)  # alpha missing: no terminal verdicts


def test_run_summary_constraints_respected_at_the_tolerance(nmpc_system):
    ub = nmpc_system.input_set.ub
    du = np.zeros((4, 2))
    du[2, 1] = ub[1] + 2e-6  # 2e-6 N above mu F_zr - F_xr_ref
    run = closed_loop(nmpc_system, np.zeros((5, 3)), du)
    strict, loose = run_summary(run, Q, tol=1e-6), run_summary(run, Q, tol=1e-5)
    # 2e-6 N is resolved to ~1e-12 N in the sum ub + 2e-6 (ub ~ 4e3 N)
    assert strict["max_constraint_violation"] == pytest.approx(2e-6, rel=1e-5)
    assert not strict["constraints_respected"] and loose["constraints_respected"]
    assert strict["diverged"] is False and strict["steps"] == 4 and strict["solver_failures"] == 0
    assert strict["converged"] is False  # 5 samples are not more than the window of 50


def test_run_summary_counts_failures_and_divergence(nmpc_system):
    run = closed_loop(nmpc_system, [[0.1, 0.0, 0.0], [0.0, 0.0, 0.0], [0.2, 0.0, 0.0]], step_success=[True, False])
    out = run_summary(run, Q)
    assert out["diverged"] is True  # 250 * 0.04 = 10 > 250 * 0.01 = 2.5
    assert out["solver_failures"] == 1 and out["constraints_respected"] is True
    assert out["max_constraint_violation"] == 0.0


# ------------------------------------------------------------------------------- ClosedLoopResult verdicts
def _settling(n_samples: int, tail) -> np.ndarray:
    dx = np.zeros((n_samples, 3))
    dx[0] = [1.0, 0.1, 1.0]
    dx[-len(tail) :] = tail
    return dx


def test_converged_needs_the_last_window_inside_the_tolerance(nmpc_system):
    tol = (0.05, 0.005, 0.05)
    tail = np.full((50, 3), [0.05, -0.005, 0.05])  # exactly on the tolerance, which counts (<=)
    assert closed_loop(nmpc_system, _settling(61, tail)).converged(tol, 50)
    off = tail.copy()
    off[10, 0] = 0.051  # one sample of the window outside
    assert not closed_loop(nmpc_system, _settling(61, off)).converged(tol, 50)
    # the same excursion just before the window does not matter
    dx = _settling(61, tail)
    dx[-51, 0] = 0.051
    assert closed_loop(nmpc_system, dx).converged(tol, 50)
    # a window of 10 ignores a sample 11 from the end
    dx[-11, 2] = -0.3
    assert not closed_loop(nmpc_system, dx).converged(tol, 50) and closed_loop(nmpc_system, dx).converged(tol, 10)


def test_converged_is_false_for_short_or_terminated_runs(nmpc_system):
    tail = np.zeros((50, 3))
    assert not closed_loop(nmpc_system, _settling(50, tail)).converged(window=50)  # 50 samples: not > window
    assert closed_loop(nmpc_system, _settling(51, tail)).converged(window=50)
    assert not closed_loop(nmpc_system, _settling(61, tail), terminated="plant left its domain").converged()


def test_max_constraint_violation_is_the_larger_of_states_and_inputs(nmpc_system):
    x_ref, u_ref = nmpc_system.x_ref, nmpc_system.u_ref
    dx = np.zeros((4, 3))
    dx[1, 1] = 1.0 - x_ref[1] + 0.01  # gamma 0.01 rad/s above 1 rad/s (12b)
    du = np.zeros((3, 2))
    assert closed_loop(nmpc_system, dx, du).max_constraint_violation() == pytest.approx(0.01, abs=1e-12)
    du[2, 0] = -MU_FZF - 3.0 - u_ref[0]  # F_yf 3 N below -mu F_zf (4a), typed to 0.05 N
    assert closed_loop(nmpc_system, dx, du).max_constraint_violation() == pytest.approx(3.0, abs=0.05)
    assert closed_loop(nmpc_system, np.zeros((4, 3)), du).max_constraint_violation() == pytest.approx(3.0, abs=0.05)
    assert closed_loop(nmpc_system, np.zeros((4, 3))).max_constraint_violation() == 0.0


# ------------------------------------------------------------------------------------------- feasibility
def _scan(*pairs) -> list[FeasibilityResult]:
    return [
        FeasibilityResult(N, ok, "Solve_Succeeded" if ok else "Infeasible_Problem_Detected", 1, 0.0) for N, ok in pairs
    ]


def test_min_feasible_horizon():
    assert min_feasible_horizon(_scan((5, False), (10, True), (15, True))) == 10
    assert min_feasible_horizon(_scan((20, True), (10, False), (15, True))) == 15  # not the first in order
    assert min_feasible_horizon(_scan((5, False), (10, False))) is None
    assert min_feasible_horizon([]) is None


def test_reachable_terminal_value_from_the_reference_is_zero(nmpc_system, nmpc_terminal):
    # dx0 = 0 with dU = 0 stays at 0 (f~(0, 0) = 0, (A1)), and V >= 0: the minimum is V = 0.
    # Measured 1e-18; the bound 1e-9 admits |dx(N)| up to ~1e-7 (P ~ 1e5), far below any other answer.
    r = reachable_terminal_value(nmpc_system, nmpc_terminal, np.zeros(3), 5)
    assert r.feasible and r.status == "Solve_Succeeded" and r.horizon == 5
    assert 0.0 <= r.terminal_value <= 1e-9


def test_reachable_terminal_value_in_one_step_equals_an_independent_minimum(nmpc_system, nmpc_terminal):
    # N = 1: the smallest V(f~(dx0, du)) over du in Delta U, found here with L-BFGS-B from 9 starts on the
    # plant's own NumPy step (the exact "clip" reading) over the NLP's input box, U (12a) shrunk by
    # input_margin = 1e-3 around 0, with the limits typed from Table 1.  The NLP predicts with "smooth_clip"
    # (at most 50 N off the clip) on a box 0.05 N off this one: measured gap 0.2 % (2433.6 against 2428.8).
    # 1 % separates that from a wrong answer: V(dx0) = 3191.6 itself is 31 % above the minimum.
    from scipy.optimize import minimize

    dx0 = 0.3 * np.array([-1.2, 0.2, -2.0])
    r = reachable_terminal_value(nmpc_system, nmpc_terminal, dx0, 1)
    limit = (1 - 1e-3) * np.array([MU_FZF, MU_FZR])
    bounds = list(zip(-limit - nmpc_system.u_ref, limit - nmpc_system.u_ref))
    V = lambda du: float(nmpc_terminal.V(nmpc_system.step(dx0, du)))  # noqa: E731
    starts = [np.array([a, b]) for a in (bounds[0][0], 0.0, bounds[0][1]) for b in (bounds[1][0], 0.0, bounds[1][1])]
    best = min(minimize(V, s, method="L-BFGS-B", bounds=bounds).fun for s in starts)
    assert r.feasible
    assert r.terminal_value == pytest.approx(best, rel=1e-2)
    assert r.terminal_value < 0.9 * float(nmpc_terminal.V(dx0))


def test_reachable_terminal_value_is_at_most_that_of_the_terminal_controller(nmpc_system, nmpc_terminal):
    # From a state inside Omega (V = 3358 < alpha = 13 433) the unsaturated LQR sequence dU = K dx is one
    # feasible input sequence of (18b)-(18e) (checked below), so the minimum over all sequences is at most its
    # V(dx(N)): 2507 here, against 1609 found; the NLP's smooth-clip prediction moves V by far less than that gap.
    dx0 = 0.3077 * np.array([-1.2, 0.2, -2.0])
    dx = dx0.copy()
    for _ in range(5):
        du = nmpc_terminal.K @ dx
        assert np.all(nmpc_system.input_set.contains(du)) and np.all(nmpc_system.state_set.contains(dx))
        dx = nmpc_system.step(dx, du)
    r = reachable_terminal_value(nmpc_system, nmpc_terminal, dx0, 5, IpoptSettings(max_iter=500))
    assert r.feasible
    assert 0.0 <= r.terminal_value <= float(nmpc_terminal.V(dx))


def test_reachable_terminal_value_from_outside_the_state_set_is_not_feasible(nmpc_system, nmpc_terminal):
    dx0 = np.array([0.0, 1.0 - nmpc_system.x_ref[1] + 0.1, 0.0])  # gamma = 1.1 rad/s > 1 rad/s (12b)
    r = reachable_terminal_value(nmpc_system, nmpc_terminal, dx0, 5)
    assert not r.feasible and r.terminal_value == float("inf") and r.iterations == 0
    assert r.status == "initial_state_outside_state_set"
