"""NMPC of Problem 1, eqs. (18)-(19): closed loop with and without terminal ingredients, failures, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from drift.control.nmpc import IPOPT_ACCEPTABLE, NMPC, IpoptSettings
from drift.scenarios import NMPC_DX0 as DX0
from drift.scenarios import PAPER_ALPHA as ALPHA_PAPER
from drift.scenarios import PAPER_Q as Q
from drift.scenarios import PAPER_R as R
from drift.simulation import simulate
from drift.studies.verdicts import run_verdict
from drift.vehicle.transformed import TransformedSystem


def test_terminal_nmpc_converges_toward_the_reference(nmpc_system, nmpc_terminal):
    ctrl = NMPC(nmpc_system, Q, R, 15, terminal=nmpc_terminal, alpha=ALPHA_PAPER)
    run = simulate(nmpc_system, ctrl, DX0, 150)
    assert not run.terminated
    assert run.max_constraint_violation() <= 1e-6  # IPOPT's constraint tolerance, in m/s and N
    # After 1.5 s the lateral states are within 5 % of their initial deviations (0.06 m/s, 0.01 rad/s;
    # they settle in about 0.6 s in notebook 05) and v_x has recovered by more than half (v_x converges
    # slowest: its weight is 30 against 250, and the slowest eigenvalue of A_k is 0.99 per step).
    assert abs(run.dx[-1, 0]) < 0.05 * abs(DX0[0]) and abs(run.dx[-1, 1]) < 0.05 * abs(DX0[1])
    assert abs(run.dx[-1, 2]) < 0.5 * abs(DX0[2])
    verdict = run_verdict(run, Q, nmpc_terminal, ALPHA_PAPER)
    assert not verdict["diverged"] and verdict["stays_in_terminal_region"]
    # the controller reported every step; failures, if any, used the documented fallback
    assert all(
        (ok and fb == "") or (not ok and fb in ("shifted_plan", "lqr_saturated"))
        for ok, fb in zip(run.step_success, run.fallback)
    )


def test_nmpc_without_terminal_ingredients_diverges(nmpc_system):
    # The behaviour notebook 05 reports (and the paper claims): the car is lost without (18f), (19c).
    run = simulate(nmpc_system, NMPC(nmpc_system, Q, R, 15), DX0, 150)
    verdict = run_verdict(run, Q)
    assert verdict["diverged"]
    assert run.dx[-1, 0] < 2 * DX0[0]  # v_y deviation more than doubled, drifting away from the reference


def test_failed_solve_is_reported_and_counted(nmpc_system, nmpc_terminal):
    ctrl = NMPC(nmpc_system, Q, R, 15, terminal=nmpc_terminal, alpha=ALPHA_PAPER, ipopt=IpoptSettings(max_iter=1))
    res = ctrl.solve(DX0)
    assert not res.success and res.status == "Maximum_Iterations_Exceeded"
    assert res.fallback == "lqr_saturated"
    np.testing.assert_allclose(res.du, np.clip(nmpc_terminal.K @ DX0, ctrl.input_box.lb, ctrl.input_box.ub))
    run = simulate(nmpc_system, ctrl, DX0, 5)
    assert run.solver_failures == 5


def test_state_outside_the_state_set_is_a_failed_result(nmpc_system):
    ctrl = NMPC(nmpc_system, Q, R, 5)
    res = ctrl.solve(np.array([0.0, 0.9, 0.0]))  # gamma = 0.30 + 0.9 > 1 rad/s
    assert not res.success and res.status == "initial_state_outside_state_set"


def test_bad_input(nmpc_system, nmpc_terminal, model):
    with pytest.raises(ValueError, match="horizon"):
        NMPC(nmpc_system, Q, R, 0)
    with pytest.raises(ValueError, match="Q must be positive definite"):
        NMPC(nmpc_system, np.diag([1.0, 0.0, 1.0]), R, 5)
    with pytest.raises(ValueError, match="R must be positive definite"):
        NMPC(nmpc_system, Q, -R, 5)
    with pytest.raises(ValueError, match="alpha"):
        NMPC(nmpc_system, Q, R, 5, terminal=nmpc_terminal)
    with pytest.raises(ValueError, match="not an equilibrium"):
        TransformedSystem(model, nmpc_system.x_ref + np.array([0.5, 0.0, 0.0]), nmpc_system.u_ref)
    with pytest.raises(ValueError, match="gamma"):
        simulate(nmpc_system, NMPC(nmpc_system, Q, R, 5), [0.0, 0.9, 0.0], 3)
    with pytest.raises(ValueError, match="dx must be a finite 3-vector"):
        NMPC(nmpc_system, Q, R, 5).solve(np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="horizon must be an integer"):
        NMPC(nmpc_system, Q, R, 5.0)
    with pytest.raises(ValueError, match="ipopt must be IpoptSettings"):
        NMPC(nmpc_system, Q, R, 5, ipopt={"ipopt.max_iter": 3})


@pytest.mark.parametrize(
    "field, value",
    [
        ("max_iter", 0),
        ("max_iter", 2.5),
        ("tol", 0.0),
        ("tol", float("nan")),
        ("print_level", 13),
        ("options", (("ipopt.tol",),)),
        ("accept_acceptable", 1),
        ("accept_acceptable", "no"),
        ("accept_acceptable", None),
        ("compile_after", -1),
        ("compile_after", 2.0),
        ("compile_after", True),
    ],
)
def test_ipopt_settings_are_validated(field, value):
    with pytest.raises(ValueError, match=f"IpoptSettings.{field}"):
        IpoptSettings(**{field: value})


def test_ipopt_settings_become_casadi_options():
    opts = IpoptSettings(max_iter=7, tol=1e-6, options=(("ipopt.mu_strategy", "adaptive"),)).casadi_options()
    assert opts["ipopt.max_iter"] == 7 and opts["ipopt.tol"] == 1e-6 and opts["ipopt.print_level"] == 0
    assert opts["ipopt.mu_strategy"] == "adaptive" and opts["record_time"] is True
    assert "compile_after" not in str(IpoptSettings().casadi_options())  # not passed to IPOPT


# IPOPT stops at its "acceptable" level once the acceptable tolerances have held for acceptable_iter iterations;
# with tol out of reach and the acceptable tolerances wide open, that is after the first iteration.
FORCE_ACCEPTABLE = (
    ("ipopt.acceptable_iter", 1),
    ("ipopt.acceptable_tol", 1e10),
    ("ipopt.acceptable_constr_viol_tol", 1e10),
    ("ipopt.acceptable_dual_inf_tol", 1e10),
    ("ipopt.acceptable_compl_inf_tol", 1e10),
)


def test_acceptable_termination_is_a_success_by_default_and_visible(nmpc_system, nmpc_terminal):
    assert IpoptSettings().accept_acceptable is True  # the default the figures were made with
    assert "accept_acceptable" not in str(IpoptSettings().casadi_options())  # not passed to IPOPT
    dx0 = 0.1 * DX0
    settings = IpoptSettings(tol=1e-30, options=FORCE_ACCEPTABLE)
    ctrl = NMPC(nmpc_system, Q, R, 5, terminal=nmpc_terminal, alpha=ALPHA_PAPER, ipopt=settings)
    res = ctrl.solve(dx0)
    assert IPOPT_ACCEPTABLE == "Solved_To_Acceptable_Level"
    assert res.success and res.status == IPOPT_ACCEPTABLE and res.fallback == "" and res.iterations == 1
    assert res.dx_pred is not None and res.du_pred is not None
    # a closed loop counts those steps from the recorded statuses
    run = simulate(nmpc_system, ctrl, dx0, 3)
    assert run.status.count(IPOPT_ACCEPTABLE) == 3 and run.solver_failures == 0


def test_acceptable_termination_can_be_refused(nmpc_system, nmpc_terminal):
    dx0 = 0.1 * DX0
    settings = IpoptSettings(tol=1e-30, options=FORCE_ACCEPTABLE, accept_acceptable=False)
    ctrl = NMPC(nmpc_system, Q, R, 5, terminal=nmpc_terminal, alpha=ALPHA_PAPER, ipopt=settings)
    res = ctrl.solve(dx0)
    # refused: a failure with the status kept, and the documented fallback (no earlier plan: saturated LQR)
    assert not res.success and res.status == IPOPT_ACCEPTABLE and res.fallback == "lqr_saturated"
    np.testing.assert_array_equal(res.du, np.clip(nmpc_terminal.K @ dx0, ctrl.input_box.lb, ctrl.input_box.ub))
    run = simulate(nmpc_system, ctrl, dx0, 3)
    assert run.status.count(IPOPT_ACCEPTABLE) == 3 and run.solver_failures == 3
    # the setting changes nothing for a solve that reaches tol
    strict = NMPC(nmpc_system, Q, R, 5, terminal=nmpc_terminal, alpha=ALPHA_PAPER)
    strict_refusing = NMPC(
        nmpc_system, Q, R, 5, terminal=nmpc_terminal, alpha=ALPHA_PAPER, ipopt=IpoptSettings(accept_acceptable=False)
    )
    a, b = strict.solve(dx0), strict_refusing.solve(dx0)
    assert a.success and b.success and a.status == b.status == "Solve_Succeeded"
    np.testing.assert_array_equal(a.du, b.du)


def test_smooth_clip_of_the_predictions_stays_close_to_the_clip(params, rng):
    # The NMPC predicts with the "smooth_clip" reading of (4c); it must stay within w/2 of the exact clip
    # (the bound of the rounding, drift.vehicle.tire docstring) and match it far from the corners.
    from drift.vehicle.tire import SMOOTH_CLIP_WIDTH, rear_lateral_force

    alpha_r = rng.uniform(-0.6, 0.6, 4000)
    Fxr = rng.uniform(-0.99, 0.99, 4000) * params.Fxr_max
    exact = rear_lateral_force(alpha_r, Fxr, params, "clip")
    smooth = rear_lateral_force(alpha_r, Fxr, params, "smooth_clip")
    assert np.max(np.abs(smooth - exact)) <= 0.5 * SMOOTH_CLIP_WIDTH * (1 + 1e-9)
    limit = np.sqrt(params.Fxr_max**2 - Fxr**2)
    free = np.abs(rear_lateral_force(alpha_r, Fxr, params, "none")) < 0.5 * limit
    # Far from the corners each of the two roundings changes the force by at most w^2 / (4 gap), and the gap to
    # either corner is >= limit / 2 here: the total is <= w^2 / limit (a few N, against forces of ~1e3 N).
    assert np.all(np.abs(smooth - exact)[free] <= SMOOTH_CLIP_WIDTH**2 / limit[free])


def test_feasibility_scan_in_workers_equals_serial(nmpc_system, nmpc_terminal):
    from drift.studies.feasibility import feasibility_scan

    args = (nmpc_system, Q, R, nmpc_terminal, ALPHA_PAPER, DX0, [5, 15])
    opts = IpoptSettings(max_iter=50)
    assert feasibility_scan(*args, ipopt=opts, n_jobs=2) == feasibility_scan(*args, ipopt=opts)
    with pytest.raises(ValueError, match="n_jobs"):
        feasibility_scan(*args, n_jobs=0)


def test_compiled_derivatives_give_the_interpreters_iterates(nmpc_system, nmpc_terminal):
    """IPOPT with compiled derivatives (IpoptSettings.compile_after=0) against CasADi's interpreter (None): the
    same closed loop to the last bit, including its IPOPT iteration counts; the switch happens at the
    compile_after-th solve."""
    runs = {}
    for after in (None, 0, 3):
        ctrl = NMPC(
            nmpc_system, Q, R, 15, terminal=nmpc_terminal, alpha=ALPHA_PAPER, ipopt=IpoptSettings(compile_after=after)
        )
        runs[after] = (ctrl, simulate(nmpc_system, ctrl, DX0, 6))
    interpreted = runs[None][1]
    # the first two solves fail, the others succeed: both kinds are compared
    assert interpreted.step_success[2:].all() and interpreted.iterations.sum() > 30
    for after in (0, 3):
        ctrl, run = runs[after]
        np.testing.assert_array_equal(run.du_applied, interpreted.du_applied)
        np.testing.assert_array_equal(run.iterations, interpreted.iterations)
        assert ctrl._nlp.solver.get_function("nlp_hess_l").is_a("External")
    interpreter = runs[None][0]
    assert not interpreter._nlp.solver.get_function("nlp_hess_l").is_a("External")
    interpreter.compile_derivatives()  # whatever compile_after says
    assert interpreter._nlp.solver.get_function("nlp_hess_l").is_a("External")


def test_compile_after_counts_the_solves_of_an_nlp_over_every_nmpc_of_the_process(nmpc_system, nmpc_terminal):
    """IpoptSettings.compile_after counts the solves of one NLP's content in the process, whichever NMPC made
    them; an NMPC built on an NLP the process has compiled uses the compiled functions from its first solve, and
    compile_after=None never does.  (A horizon and level of their own: an NLP no other test has solved.)"""

    def nmpc(after):
        return NMPC(
            nmpc_system,
            Q,
            R,
            3,
            terminal=nmpc_terminal,
            alpha=0.37 * ALPHA_PAPER,
            ipopt=IpoptSettings(compile_after=after),
        )

    def compiled(ctrl):
        return ctrl._nlp.solver.get_function("nlp_hess_l").is_a("External")

    near = 0.05 * np.asarray(DX0)
    a, b = nmpc(4), nmpc(4)
    for _ in range(2):
        a.solve(near)
    assert not compiled(a)  # 2 solves of this NLP so far
    b.solve(near)
    b.solve(near)
    assert not compiled(b)  # 4 solves: the 4th was the last interpreted one
    b.solve(near)
    assert compiled(b) and not compiled(a)  # b's third solve is the fifth of the NLP in the process
    a.solve(near)
    assert compiled(a)  # the process holds them: a uses them at its next solve
    c, never = nmpc(50), nmpc(None)
    res_c, res_never = c.solve(near), never.solve(near)
    assert compiled(c) and not compiled(never)
    np.testing.assert_array_equal(res_c.du, res_never.du)  # the same answer either way
    other = NMPC(
        nmpc_system, Q, R, 3, terminal=nmpc_terminal, alpha=0.38 * ALPHA_PAPER, ipopt=IpoptSettings(compile_after=4)
    )
    other.solve(near)
    assert not compiled(other)  # another level, another NLP: its own count
