"""The study of notebook 10: the fitted car's proved terminal level, the baselines, the verdict, the penalty rules.

The proved level is checked against an independent sampled search for a violation and against the closed
forms of the set levels; the verdict against arctan(v_y / v_x) computed here from the recorded states.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from drift.control.terminal import alpha_input_set, alpha_state_set
from drift.plants import STDPlant, STDTrace
from drift.proof.sampled import worst_decrease
from drift.scenarios import independent_setup
from drift.scenarios.dependable import nmpc_penalty
from drift.scenarios.fitted import INDEPENDENT_ALPHA_HEADROOM, independent_initial_state, independent_nmpc_penalty
from drift.studies.independent_plant import (
    HOLD_BETA,
    HOLD_WINDOW,
    PlantCase,
    _run_case,
    effect_cases,
    effect_summary,
    hold_verdict,
    independent_record,
    rear_force_error,
    run_cases,
    run_on_model,
)


@pytest.fixture(scope="module")
def setup():
    return independent_setup()


def test_terminal_level_is_proved_and_no_sample_violates_it(setup):
    cert = setup.certificate
    assert cert.proved and setup.level_method == "proved"
    assert setup.level == cert.alpha
    assert 0 < cert.alpha <= INDEPENDENT_ALPHA_HEADROOM * setup.alpha.alpha
    # the set levels, proved in ball arithmetic, agree with the closed forms in doubles to rounding
    P, K = setup.terminal.P, setup.terminal.K
    closed_x = alpha_state_set(P, setup.system.state_set.symmetric())
    closed_u = alpha_input_set(P, K, setup.system.input_set.symmetric())
    assert cert.alpha_state == pytest.approx(closed_x, rel=1e-9)
    assert cert.alpha_input == pytest.approx(closed_u, rel=1e-9)
    # an independent seeded search (another seed than the estimate's) finds no violation at the proved level
    check = worst_decrease(setup.system, setup.terminal, cert.alpha, n_samples=3000, seed=11)
    assert check.worst_margin <= 0
    # and the bracket's upper end is not below the proved level
    assert cert.decrease.alpha_unproved is None or cert.decrease.alpha_unproved >= cert.alpha


def test_koopman_mpc_holds_its_own_model_by_the_criterion(setup):
    m = run_on_model("kmpc_paper", setup, steps=2 * HOLD_WINDOW)
    x = np.asarray(m.run.x)
    beta = np.arctan2(x[:, 0], x[:, 2])
    assert m.verdict.held and m.verdict.reason == ""
    assert np.min(np.abs(beta[-HOLD_WINDOW:])) > HOLD_BETA
    np.testing.assert_allclose(m.verdict.beta_last, beta[-HOLD_WINDOW:])
    ref = setup.system.x_ref
    err_beta = np.max(np.abs(beta[-HOLD_WINDOW:] / np.arctan2(ref[0], ref[2]) - 1))
    err_gamma = np.max(np.abs(x[-HOLD_WINDOW:, 1] / ref[1] - 1))
    assert m.verdict.settled_error_tracked == pytest.approx(max(err_beta, err_gamma), rel=1e-9)
    assert m.verdict.window == HOLD_WINDOW


def test_verdict_against_a_far_reference_says_why(setup):
    m = run_on_model("kmpc_paper", setup, steps=2 * HOLD_WINDOW)
    far = setup.system.x_ref * np.array([1.0, 1.2, 1.0])  # a yaw rate 20 % higher
    v = hold_verdict(m.run, far)
    assert not v.held and "tracked outputs" in v.reason and v.settled_error_tracked > 0.1
    with pytest.raises(ValueError, match="window"):
        hold_verdict(m.run, far, window=0)


def test_a_run_too_short_for_the_window_is_refused_and_the_study_judges_its_second_half(setup):
    # a 2 s run: the default window of 2 s would judge the start-up from dx(0)
    m = run_on_model("kmpc_paper", setup, steps=HOLD_WINDOW)
    message = f"the run has {HOLD_WINDOW} steps (2 s), too few for a window of {HOLD_WINDOW} samples (2 s)"
    with pytest.raises(ValueError, match=re.escape(message)) as exc:
        hold_verdict(m.run, setup.system.x_ref)
    assert f"at least {2 * HOLD_WINDOW} steps" in str(exc.value) and f"at most {HOLD_WINDOW // 2}" in str(exc.value)
    with pytest.raises(ValueError, match="too few for a window"):
        hold_verdict(m.run, setup.system.x_ref, window=HOLD_WINDOW // 2 + 1)
    # the study's run judges the last half, and says so
    assert m.verdict.window == HOLD_WINDOW // 2 and len(m.verdict.beta_last) == HOLD_WINDOW // 2
    again = hold_verdict(m.run, setup.system.x_ref, window=HOLD_WINDOW // 2)
    assert repr(again) == repr(m.verdict)
    np.testing.assert_array_equal(again.beta_last, m.verdict.beta_last)
    assert f"window={HOLD_WINDOW // 2}," in repr(m.verdict) and f"window={HOLD_WINDOW // 2}," in repr(m)


def test_a_run_that_stopped_early_is_judged_not_refused(setup):
    from dataclasses import replace

    m = run_on_model("kmpc_paper", setup, steps=30)
    stopped = replace(m.run, terminated="plant left its domain at step 30: x = [0. 0. 0.]")
    v = hold_verdict(stopped, setup.system.x_ref)
    assert not v.held and v.reason == stopped.terminated and v.settled_error_tracked == np.inf


def test_late_failures_count_only_the_last_window(setup):
    m = run_on_model("nmpc_paper", setup, steps=HOLD_WINDOW + 60)
    failed = np.flatnonzero(~np.asarray(m.run.step_success))
    window = m.verdict.window
    assert window == (HOLD_WINDOW + 60) // 2  # shorter than 2 HOLD_WINDOW: the second half is judged
    assert m.verdict.solver_failures == len(failed) > 0
    assert m.verdict.failures_last_window == int(np.sum(failed >= len(m.run.step_success) - window))
    assert not m.verdict.held and "solver failures" in m.verdict.reason


def test_capped_steps_count_beside_the_hold_verdict(setup):
    from dataclasses import replace

    m = run_on_model("kmpc_paper", setup, steps=2 * HOLD_WINDOW)
    capped = np.zeros(len(m.run.du), dtype=bool)
    capped[[3, 10, 2 * HOLD_WINDOW - 20]] = True  # two in the start-up, one in the judged window
    v = hold_verdict(replace(m.run, capped=capped), setup.system.x_ref)
    assert v.held == m.verdict.held and v.reason == m.verdict.reason  # capped steps are solved steps
    assert (v.capped_steps, v.capped_last_window) == (3, 1) and m.verdict.capped_steps == 0


def test_penalty_rules(setup):
    calibrated = nmpc_penalty(setup.system, setup.level)
    exact = independent_nmpc_penalty(setup, "exact")
    alpha_rule = independent_nmpc_penalty(setup, "terminal_alpha")
    assert exact == calibrated
    assert alpha_rule.terminal == setup.level and alpha_rule.state == calibrated.state
    with pytest.raises(ValueError, match="penalty rule"):
        independent_nmpc_penalty(setup, "huge")


def test_effect_cases_carry_the_penalty_rule():
    cases = effect_cases("nmpc_soft", ("wheel_spin",), penalty="exact")
    assert cases == [
        PlantCase("nmpc_soft", (), penalty="exact"),
        PlantCase("nmpc_soft", ("wheel_spin",), penalty="exact"),
    ]


def test_badly_scaled_qps_far_from_the_drift_are_solved_not_handed_to_ipopt(setup, monkeypatch):
    """Off the drift, the exact-penalty offset-free NMPC's condensed Hessians reach a diagonal of 1e11: DAQP
    cycled on them and the steps went to IPOPT; solved Jacobi-scaled, the SQP answers every step itself."""
    import drift.realtime.sqp as sqp_module

    solve = sqp_module.solve_dense_qp
    rescaled = []

    def spy(*args, **kwargs):
        sol = solve(*args, **kwargs)
        rescaled.append(sol.rescaled)
        return sol

    monkeypatch.setattr(sqp_module, "solve_dense_qp", spy)
    run = _run_case(PlantCase("nmpc_offset_free", ("acceleration_limit",), steps=100, penalty="exact"), setup).run
    assert sum(rescaled) > 0  # the run does meet QPs that DAQP fails on as given
    assert not [s for s in run.status if "qp_" in s or "ipopt" in s]
    assert run.reference_fallbacks == 0 and run.solver_failures == 0
    # and the steps say so: the counts in their statuses add up to the rescaled QPs
    noted = [int(m.group(1)) for s in run.status for m in re.finditer(r"; (\d+) QPs? rescaled", s)]
    assert sum(noted) == sum(rescaled)


def test_run_cases_returns_the_runs_in_the_order_of_the_cases(setup):
    cases = [
        PlantCase("kmpc_paper", steps=30),
        PlantCase("nmpc_soft", steps=30),
        PlantCase("kmpc_paper", ("wheel_spin",), steps=30),
    ]
    parallel = run_cases(cases, setup, n_jobs=2)
    for case, run in zip(cases, parallel):
        alone = _run_case(case, setup)
        assert run.name == case.name
        np.testing.assert_array_equal(run.run.x, alone.run.x)
        np.testing.assert_array_equal(run.run.u_applied, alone.run.u_applied)


def test_a_run_on_the_std_plant_holds_its_record_one_level_deep(setup):
    case = PlantCase("kmpc_paper", ("load_transfer",), drive="direct", steps=40)
    r = _run_case(case, setup)
    trace = r.run.trace
    assert isinstance(trace, STDTrace) and trace.plant == STDPlant(effects_off=("load_transfer",), drive="direct")
    np.testing.assert_array_equal(trace.x_std[0], independent_initial_state(setup))
    assert r.verdict.window == 20  # a run of 40 steps: its second half is judged
    np.testing.assert_array_equal(r.verdict.beta_last, trace.beta[-20:])
    rec = independent_record(r)
    assert rec["plant"] == "commonroad std" and rec["drive"] == "direct" and rec["effects_off"] == ["load_transfer"]
    assert rec["trajectory"]["n_sub"] == trace.plant.n_sub and rec["trajectory"]["u"] is trace.u_std
    gap = r.run.u[:, 1] - trace.rear_force
    assert rear_force_error(r.run) == pytest.approx(float(np.sqrt(np.mean(gap**2))), rel=1e-15)
    assert effect_summary(r)["effects_off"] == ["load_transfer"] and effect_summary(r)["drive"] == "direct"
    # the Koopman-MPC answers no step with a best iterate
    assert rec["capped_steps"] == effect_summary(r)["capped_steps"] == r.run.capped_steps == 0
    assert rec["capped_last_2s"] == effect_summary(r)["capped_last_2s"] == 0
    with pytest.raises(ValueError, match="STD plant"):
        rear_force_error(run_on_model("kmpc_paper", setup, steps=5).run)


def test_the_results_print_short_and_say_what(setup):
    m = run_on_model("kmpc_paper", setup, steps=2 * HOLD_WINDOW)
    texts = {"run": repr(m.run), "verdict": repr(m.verdict), "independent": repr(m)}
    for name, text in texts.items():
        assert len(text) < 400 and "[" not in text and "array" not in text, (name, text)
    assert texts["run"].startswith("ClosedLoopResult(steps=400, converged=")
    for count in ("solver_failures=0", "reference_fallbacks=0", "capped_steps=0", "slack_steps=0", "clipped_steps="):
        assert count in texts["run"]
    assert texts["verdict"].startswith("HoldVerdict(held=True, window=200,")
    assert "failures_last_window=0" in texts["verdict"]
    assert "plant='fitted 3-dof model'" in texts["independent"] and "held=True" in texts["independent"]
    assert str(m.verdict) == texts["verdict"]  # print() shows the same


def test_the_certificate_prints_its_levels_not_its_arrays(setup):
    cert = setup.certificate
    text = repr(cert)
    assert text.startswith(f"AlphaCertificate(alpha={cert.alpha:.6g}, proved=True, model=")
    assert cert.decrease.summary() in text and len(text) < 400 and "array" not in text
    proof = repr(cert.decrease)
    assert proof.startswith("DecreaseProof(alpha=") and f"attempts={len(cert.decrease.attempts)}," in proof
    assert "CertificateSettings" not in proof and "Taylor" not in proof and len(proof) < 300
