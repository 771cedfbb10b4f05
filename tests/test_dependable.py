"""The dependable variants (drift.scenarios.dependable), the scenario study (drift.studies.dependable) and
``python -m drift simulate`` (drift.cli).

Independent references: the ball-arithmetic proof for the pinned terminal level, hand-computed margins and
errors, a synthetic feasibility predicate with a known border, and the closed loops' own physics (an
offset-free loop must remove an offset that the soft loop keeps).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from drift.cli import simulate_main
from drift.control.base import SoftPenalty
from drift.proof.certificate import prove_decrease, proved_set_levels
from drift.proof.models import prediction_system
from drift.scenarios import dependable_kmpc, dependable_nmpc
from drift.scenarios.dependable import (
    PROVED_ALPHA,
    PROVED_ALPHA_MODEL,
    TARGET_MARGIN_FRACTIONS,
    border_states,
    target_margin,
)
from drift.simulation import ClosedLoopResult
from drift.studies.dependable import (
    DEPENDABLE_CASES,
    case_arguments,
    dependable_record,
    run_scenario,
    settled_errors,
)
from drift.vehicle.constraints import Box


def test_the_pinned_terminal_level_is_proved_for_the_map_the_nmpc_predicts_with(nmpc_system, nmpc_terminal):
    # PROVED_ALPHA is a constant copied from notebook 04's proof on the NMPC's prediction map: prove it again, all
    # three conditions, on the map the soft NMPC's IPOPT reference predicts with
    soft = dependable_nmpc("soft", nmpc_system, "ipopt", penalty=SoftPenalty(1.0, 1.0))
    assert soft.alpha == PROVED_ALPHA
    prediction = prediction_system(soft)
    assert prediction.name == PROVED_ALPHA_MODEL
    proof = prove_decrease(prediction, nmpc_terminal, PROVED_ALPHA)
    assert proof.proved, proof.summary()
    a_x, a_u = proved_set_levels(
        nmpc_terminal.P, nmpc_terminal.K, nmpc_system.state_set.symmetric(), nmpc_system.input_set.symmetric()
    )
    assert PROVED_ALPHA <= min(a_x, a_u)
    # the model matters: 1.1 PROVED_ALPHA, below the plant map's proved level, is refuted on this map
    assert prove_decrease(prediction, nmpc_terminal, 1.1 * PROVED_ALPHA).reason == "counterexample"


def test_target_margin_follows_its_rule():
    xs = Box(np.array([-10.0, -1.0, -4.0]), np.array([2.0, 3.0, 4.0]), ["a", "b", "c"])
    us = Box(np.array([-100.0, -50.0]), np.array([1000.0, 80.0]), ["u", "v"])
    m = target_margin(xs, us)
    fx, fu = TARGET_MARGIN_FRACTIONS
    np.testing.assert_allclose(m.x, [fx * 2.0, fx * 1.0, fx * 4.0])  # the nearer bound of each component
    np.testing.assert_allclose(m.u, [fu * 100.0, fu * 50.0])
    with pytest.raises(ValueError, match="origin"):
        target_margin(Box(np.array([0.0, -1.0, -1.0]), np.ones(3), ["a", "b", "c"]), us)


def test_border_states_find_a_known_border():
    # feasible iff max_i |dx_i| / box_i <= 0.37: along every direction the border is at scale 0.37
    box = np.array([1.0, 0.1, 2.0])

    def feasible(dx):
        return bool(np.max(np.abs(dx) / box) <= 0.37)

    states = border_states(feasible, n_directions=5, seed=3, box=tuple(box), bisections=8)
    assert states.shape == (15, 3)
    scale = np.max(np.abs(states) / box, axis=1).reshape(5, 3)
    np.testing.assert_allclose(scale / scale[:, 1:2], np.tile([0.5 / 0.9, 1.0, 0.99 / 0.9], (5, 1)), rtol=1e-12)
    assert np.all(np.abs(scale[:, 2] / 0.99 - 0.37) <= 1.0 / 2**8)  # bisection resolution
    # a predicate feasible everywhere: the scale grows to 2^max_doublings
    far = border_states(lambda dx: True, n_directions=2, seed=0, box=tuple(box), max_doublings=2)
    assert np.allclose(np.max(np.abs(far) / box, axis=1).reshape(2, 3)[:, 2], 0.99 * 4.0)
    with pytest.raises(ValueError, match="n_directions"):
        border_states(feasible, n_directions=0)


def _run_with(dx: np.ndarray, system) -> ClosedLoopResult:
    n = len(dx) - 1
    return ClosedLoopResult(
        Ts=0.01,
        dx=dx,
        du=np.zeros((n, 2)),
        step_success=np.ones(n, bool),
        status=["ok"] * n,
        fallback=[""] * n,
        solve_time=np.zeros(n),
        iterations=np.zeros(n, int),
        system=system,
    )


def test_settled_errors_by_hand(nmpc_system):
    x_ref = nmpc_system.x_ref
    dx = np.zeros((80, 3))
    dx[-50:, 2] = 0.02 * x_ref[2]  # v_x 2 % off over the whole window, v_y and gamma exact
    e, et = settled_errors(_run_with(dx, nmpc_system))
    assert e == pytest.approx(0.02, rel=1e-12)
    # beta = atan(v_y / v_x) changes by the v_x offset: |atan(vy/(1.02 vx)) / atan(vy/vx) - 1|; gamma is exact
    beta, beta_off = np.arctan(x_ref[0] / x_ref[2]), np.arctan(x_ref[0] / (1.02 * x_ref[2]))
    assert et == pytest.approx(abs(beta_off / beta - 1.0), rel=1e-9)
    assert settled_errors(_run_with(dx[:30], nmpc_system)) == (np.inf, np.inf)


def test_case_arguments_are_the_paper_cases():
    assert len(DEPENDABLE_CASES) == 6
    assert case_arguments("mu-0.05")["mu"] == pytest.approx(0.70)
    assert case_arguments("C+0.1") == {"mu": None, "dC": 0.1, "disturbance": False}
    assert case_arguments("disturbance")["disturbance"] is True
    with pytest.raises(ValueError, match="case"):
        case_arguments("mu-0.1")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"controller": "pid"}, "controller"),
        ({"controller": "kmpc", "variant": "robust"}, "variant"),
        ({"controller": "lqr", "variant": "soft"}, "LQR"),
        ({"controller": "kmpc", "mu": 0.0}, "mu"),
        ({"controller": "kmpc", "dx0": [0.0, 0.0]}, "dx0"),
        ({"controller": "kmpc", "dx0": [0.0, 5.0, 0.0]}, "outside"),
        ({"controller": "kmpc", "steps": 0}, "steps"),
    ],
)
def test_run_scenario_rejects_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        run_scenario(**kwargs)


@pytest.fixture(scope="module")
def kmpc_penalty_small():
    from drift.scenarios import paper_koopman_design
    from drift.scenarios.dependable import kmpc_penalty

    design = paper_koopman_design()
    return design, kmpc_penalty(design, True)


def test_offset_free_koopman_removes_the_offset_that_soft_keeps(kmpc_penalty_small):
    design, penalty = kmpc_penalty_small
    soft = run_scenario("kmpc", "soft", steps=1000, penalty=penalty, **case_arguments("mu-0.05"))
    free = run_scenario("kmpc", "offset_free", steps=1000, penalty=penalty, **case_arguments("mu-0.05"))
    assert soft.settled_error_tracked > 0.01  # no integral action: beta and gamma settle beside the reference
    assert free.settled_error_tracked < 0.005  # the tracked outputs within 0.5 %
    assert free.run.solver_failures == 0 and free.run.reference_fallbacks == 0
    rec = dependable_record(free)
    assert rec["tracked"] == ["beta", "gamma"] and rec["settled_error_tracked"] == free.settled_error_tracked
    assert "tracked" not in dependable_record(soft)
    assert isinstance(dependable_kmpc("paper", design), type(design.controller(solver="daqp")))


def test_capped_steps_are_counted_in_the_cli_json_the_report_and_the_record():
    """The soft NMPC's capped SQP answers the transient's hardest steps with its best iterate: the JSON of
    ``python -m drift simulate``, its verdict, its printed report and ``dependable.*`` count them apart from the
    failures."""
    import re

    from drift.cli import _report
    from drift.realtime.sqp import CAP_STATUS

    scenario = run_scenario("nmpc", "soft", steps=40)
    by_status = sum(any(c in s for c in CAP_STATUS.values()) for s in scenario.run.status)
    payload = scenario.as_json()
    assert payload["capped_steps"] == payload["verdict"]["capped_steps"] == by_status > 0
    assert payload["solver_failures"] == 0
    assert dependable_record(scenario)["capped_steps"] == by_status
    assert re.search(rf"^capped steps +{by_status} ", _report(payload), re.MULTILINE)
    assert f"capped_steps={by_status}," in repr(scenario) and len(repr(scenario)) < 400


def test_cli_prints_json_and_saves_a_plot(tmp_path, capsys):
    out = tmp_path / "run.png"
    assert simulate_main(["--controller", "lqr", "--steps", "60", "--json", "--plot", str(out)]) == 1  # 0.6 s: too soon
    payload = json.loads(capsys.readouterr().out)
    assert payload["verdict"]["settled"] is False and payload["verdict"]["exit_status"] == 1
    assert len(payload["x"]) == 61 and len(payload["u_applied"]) == 60 and len(payload["u_commanded"]) == 60
    assert payload["plant"]["mu"] == pytest.approx(0.75) and payload["tracked"] == ["beta", "gamma"]
    assert out.stat().st_size > 0
    x0 = np.array(payload["x"][0])
    from drift.scenarios import NMPC_DX0, reference_system

    np.testing.assert_allclose(x0, reference_system().x_ref + NMPC_DX0)


@pytest.mark.parametrize(
    "argv, named",
    [
        (
            ["--controller", "lqr", "--mu", "-0.2"],
            "argument --mu: expected a finite number in (0, 2] (a tire-road friction coefficient), got '-0.2'",
        ),
        (["--controller", "lqr", "--dx0", "50", "0", "0"], "dv_y = 50 not in [-14.8576, 25.1424]"),
        (["--steps", "3"], "the following arguments are required: --controller"),
    ],
)
def test_cli_bad_arguments_exit_2(argv, named, capsys):
    with pytest.raises(SystemExit) as exc:
        simulate_main(argv)
    assert exc.value.code == 2
    assert named in capsys.readouterr().err


def test_variant_alpha_is_the_papers_the_proved_or_a_smaller_proved_level(nmpc_system):
    from drift.scenarios import PAPER_ALPHA
    from drift.scenarios.dependable import variant_alpha

    assert variant_alpha("paper", nmpc_system) == PAPER_ALPHA
    assert variant_alpha("soft", nmpc_system) == PROVED_ALPHA
    tight = variant_alpha("offset_free", nmpc_system)
    assert 0 < tight < PROVED_ALPHA  # shrunk so that a moved Omega stays inside the constraints
    with pytest.raises(ValueError, match="'hard'"):
        variant_alpha("hard", nmpc_system)


def test_exactness_check_on_known_feasible_and_infeasible_states(kmpc_penalty_small):
    from drift.studies.dependable import exactness_check, exactness_pair, exactness_states

    hard, soft = exactness_pair("kmpc")
    # the origin is feasible for any MPC with its terminal set around it; 3 dx_D(0) is far outside the
    # states Problem 3 can steer into X_f in N steps (its hard QP is infeasible)
    far = 3.0 * np.asarray(exactness_states("kmpc", n=1, seed=0, scale=(1.0, 1.0)))[0]
    check = exactness_check(hard, soft, [[0.0, 0.0, 0.0], far], seed=5)
    assert check.n_states == 2 and check.n_feasible == 1 and check.n_infeasible == 1
    assert check.max_input_difference < 1e-6  # du = 0 at the origin for both
    assert check.soft_solved_where_infeasible == 1 and check.min_slack_where_infeasible > 0
    assert check.as_dict()["seed"] == 5
    with pytest.raises(ValueError, match=r"\(M, 3\)"):
        exactness_check(hard, soft, [[0.0, 0.0]])
    with pytest.raises(ValueError, match="'lqr'"):
        exactness_pair("lqr")
    with pytest.raises(ValueError, match="n must be"):
        exactness_states("kmpc", n=0)


def test_exactness_states_follow_the_initial_deviation():
    from drift.scenarios import NMPC_DX0
    from drift.studies.dependable import exactness_states

    s = exactness_states("nmpc", n=200, seed=3, scale=(0.5, 0.5))
    ratio = s / (0.5 * np.asarray(NMPC_DX0))
    assert np.all((ratio >= 0.95) & (ratio <= 1.05))
    # the documented draws, made here with NumPy alone: c for every state, then the three 5 % factors of each
    g = np.random.default_rng(3)
    c = g.uniform(0.5, 0.5, (200, 1))
    np.testing.assert_array_equal(s, np.asarray(NMPC_DX0) * c * g.uniform(0.95, 1.05, (200, 3)))
    # over a scale of (0, 1.5): each state lies along Delta x_0 (its components' ratios within the 5 % factors) and
    # the states spread over the whole scale
    wide = exactness_states("nmpc", n=400, seed=3, scale=(0.0, 1.5)) / np.asarray(NMPC_DX0)
    assert np.all(wide.max(axis=1) <= wide.min(axis=1) * 1.05 / 0.95)
    assert wide.min() >= 0.0 and wide.max() <= 1.5 * 1.05 and wide.min() < 0.1 and wide.max() > 1.4


def test_compare_variants_runs_every_combination_and_rejects_bad_input():
    from drift.studies.dependable import compare_variants

    out = compare_variants(("paper",), ("kmpc", "lqr"), ("nominal", "C+0.1"), steps={"kmpc": 20, "lqr": 30})
    assert set(out) == {"paper"} and set(out["paper"]) == {"nominal", "C+0.1"}
    assert len(out["paper"]["nominal"]["kmpc"].run.du) == 20 and len(out["paper"]["C+0.1"]["lqr"].run.du) == 30
    assert out["paper"]["C+0.1"]["kmpc"].plant["dC"] == pytest.approx(0.1)
    with pytest.raises(ValueError, match="'windy'"):
        compare_variants(("paper",), ("kmpc",), ("windy",), steps=5)
    with pytest.raises(ValueError, match="n_jobs"):
        compare_variants(("paper",), ("kmpc",), ("nominal",), steps=5, n_jobs=0)


@pytest.mark.parametrize(
    "controller, mu, dC, steps",
    [("nmpc", 0.7, -0.1, 500), ("nmpc", 0.8, 0.1, 500), ("kmpc", 0.7, 0.1, 800), ("kmpc", 0.8, -0.1, 800)],
)
def test_cli_offset_free_holds_the_tracked_outputs_at_the_corners(controller, mu, dC, steps, capsys):
    """The corners of mu in [0.7, 0.8], dC in [-0.1, 0.1]: no failure, beta and gamma within 0.5 %."""
    argv = ["--controller", controller, "--variant", "offset_free", "--mu", str(mu), "--dC", str(dC)]
    assert simulate_main([*argv, "--steps", str(steps), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["plant"]["mu"] == pytest.approx(mu) and out["plant"]["dC"] == pytest.approx(dC)
    assert out["solver_failures"] == 0 and out["reference_fallbacks"] == 0 and out["terminated"] == ""
    assert out["settled_error_tracked"] <= 0.005
    verdict = out["verdict"]
    assert verdict["settled"] and verdict["exit_status"] == 0 and verdict["judged"] == ["beta", "gamma"]
    assert verdict["error"] == out["settled_error_tracked"]
    # judged independently from the printed states: sideslip and yaw rate of the last 50 samples
    from drift.studies.dependable import scenario_system

    x, x_ref = np.array(out["x"][-50:]), scenario_system(controller).x_ref
    beta, beta_ref = np.arctan(x[:, 0] / x[:, 2]), np.arctan(x_ref[0] / x_ref[2])
    assert np.max(np.abs(beta - beta_ref)) <= 0.005 * abs(beta_ref)
    assert np.max(np.abs(x[:, 1] - x_ref[1])) <= 0.005 * abs(x_ref[1])


def test_a_soft_nmpc_for_another_system_runs_at_a_level_proved_for_its_prediction_map(capsys):
    # the Koopman-MPC's reference (43): another system whose proof takes seconds, not the minutes of a new car
    from drift.control.terminal import lqr_terminal
    from drift.scenarios import KOOPMAN_REFERENCE, PAPER_KAPPA, PAPER_Q, PAPER_R, reference_system
    from drift.scenarios.dependable import proved_alpha, variant_alpha

    system = reference_system(KOOPMAN_REFERENCE)
    soft = dependable_nmpc("soft", system, "ipopt", penalty=SoftPenalty(1.0, 1.0), progress=False)
    assert capsys.readouterr() == ("", "")
    assert soft.alpha != PROVED_ALPHA
    ti = lqr_terminal(*system.linearize(), PAPER_Q, PAPER_R, PAPER_KAPPA)
    proof = prove_decrease(prediction_system(soft), ti, soft.alpha)  # proved again, on the map it predicts with
    assert proof.proved, proof.summary()
    a_x, a_u = proved_set_levels(ti.P, ti.K, system.state_set.symmetric(), system.input_set.symmetric())
    assert soft.alpha <= min(a_x, a_u)
    # the level is proved once per process and system: the other variants and a second call reuse it
    assert proved_alpha(system) == variant_alpha("soft", system) == soft.alpha
    assert 0 < variant_alpha("offset_free", system) < soft.alpha
