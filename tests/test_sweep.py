"""Tests of the sweep machinery (drift.studies.sweep: cases, runs, parallel runs, cache) with cheap controllers."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from drift.control.base import ControlResult
from drift.scenarios import NMPC_REFERENCE, PAPER_CASE_LABELS, PAPER_DISTURBANCE, ControllerSpec, reference_system
from drift.simulation import ClosedLoopResult, perturbed_plant
from drift.studies.sweep import (
    RunCase,
    SuccessCriterion,
    build_controller,
    monte_carlo_cases,
    paper_cases,
    random_cases,
    roa_cases,
    run_case,
    run_sweep,
)
from drift.studies.sweep.cache import RunCache, code_version, input_key
from drift.studies.sweep.runs import evaluate

LQR = ControllerSpec("lqr", "drift.scenarios.specs:lqr_controller")
ZERO = ControllerSpec("zero", "test_sweep:zero_controller")
# Small initial deviation, well inside the LQR's basin: converges in far less than 2 s.
SMALL = (0.2, 0.02, 0.3)


def _same_trajectory(a, b) -> bool:
    """Identical states, inputs and step successes (``==`` of RunResult leaves the arrays out)."""
    return np.array_equal(a.dx, b.dx) and np.array_equal(a.du, b.du) and np.array_equal(a.step_success, b.step_success)


class NaNController:
    """A broken controller: returns a non-finite input."""

    def reset(self) -> None:
        pass

    def solve(self, dx):
        return ControlResult(du=np.array([np.nan, 0.0]), success=True, status="broken", solve_time=0.0)


def nan_controller(system):
    return NaNController()


def quick_cases() -> list[RunCase]:
    # 200 steps keep the runs cheap; the small deviations settle within ~1 s under LQR.
    return [
        RunCase(SMALL, n_steps=200, label="a"),
        RunCase((-0.2, -0.02, -0.3), n_steps=200, label="b"),
        RunCase(SMALL, d_mu=0.02, n_steps=200, label="c"),
        RunCase(SMALL, d_Cx=0.05, d_Cy=0.05, n_steps=200, label="d"),
    ]


# ----------------------------------------------------------------- criterion
def test_lqr_from_small_deviation_succeeds():
    r = run_case(LQR, RunCase(SMALL, n_steps=200))
    assert r.success and r.converged and r.constraints_ok
    assert r.solver_failures == 0 and r.terminated == "" and r.reason == ""
    tol = SuccessCriterion().tolerance(reference_system(NMPC_REFERENCE).x_ref)
    assert np.all(np.asarray(r.steady_state_error) <= tol)


def test_open_loop_at_unstable_equilibrium_fails():
    # du = 0 holds the reference input: the drift equilibrium is a saddle, so the state leaves it.
    r = run_case(ZERO, RunCase((-1.2, 0.2, -2.0), n_steps=200))
    assert not r.success and not r.converged
    assert "not within" in r.reason
    assert max(r.steady_state_error[0] / 5.14, r.steady_state_error[1] / 0.30) > 0.05


def _at_rest(n: int, **fields) -> ClosedLoopResult:
    """A run of n steps at the reference (dx = 0, du = 0, every solve succeeded) with ``fields`` replaced."""
    base = dict(
        Ts=0.01,
        dx=np.zeros((n + 1, 3)),
        du=np.zeros((n, 2)),
        step_success=np.ones(n, bool),
        status=[""] * n,
        fallback=[""] * n,
        solve_time=np.zeros(n),
        iterations=np.zeros(n, int),
        system=reference_system(NMPC_REFERENCE),
    )
    return ClosedLoopResult(**(base | fields))


def test_terminated_run_fails_and_says_why():
    res = _at_rest(80, terminated="plant left its domain at step 80")
    r = evaluate(res, RunCase(SMALL, n_steps=100), "x", SuccessCriterion())
    assert not r.success and not r.converged and "left its domain" in r.reason


def test_solver_failure_and_constraint_violation_fail():
    system = reference_system(NMPC_REFERENCE)
    n = 100
    ok = np.ones(n, bool)
    ok[10] = False
    r = evaluate(_at_rest(n, step_success=ok), RunCase(SMALL, n_steps=n), "x", SuccessCriterion())
    assert r.converged and not r.success and r.solver_failures == 1
    du = np.zeros((n, 2))
    du[3, 0] = system.input_set.ub[0] + 10.0  # 10 N above Delta U
    r = evaluate(_at_rest(n, du=du), RunCase(SMALL, n_steps=n), "x", SuccessCriterion())
    assert r.converged and not r.constraints_ok and not r.success
    assert r.max_constraint_violation == pytest.approx(10.0, rel=1e-9)  # exact arithmetic up to rounding


def test_capped_steps_and_reference_fallbacks_count_in_the_strict_verdict_only():
    n = 100
    one = np.zeros(n, bool)
    one[10] = True

    def judged(**fields):
        return evaluate(_at_rest(n, **fields), RunCase(SMALL, n_steps=n), "x", SuccessCriterion())

    clean = judged()
    assert clean.success and clean.strict and clean.capped_steps == 0
    capped = judged(capped=one)
    assert capped.capped_steps == 1 and capped.solver_failures == 0
    assert capped.success and not capped.strict  # a capped step is a solved step, but not a strict one
    assert capped.summary()["capped_steps"] == 1 and capped.summary()["strict"] is False
    np.testing.assert_array_equal(capped.closed_loop(reference_system(NMPC_REFERENCE)).capped, one)
    fallback = judged(reference_fallback=one)
    assert fallback.success and not fallback.strict and fallback.reference_fallbacks == 1
    failed = judged(step_success=~one)
    assert failed.stabilized and not failed.success and not failed.strict


def test_nonfinite_controller_input_is_a_recorded_failure():
    spec = ControllerSpec("nan", "test_sweep:nan_controller")
    r = run_case(spec, RunCase(SMALL, n_steps=10))
    assert not r.success and r.terminated.startswith("controller error")


def test_perturbed_plant_changes_only_the_plant():
    system = reference_system(NMPC_REFERENCE)
    plant = perturbed_plant(system, d_mu=-0.05, d_Cx=0.1, d_Cy=0.1)
    p = plant.model.params
    assert p.mu == pytest.approx(0.70) and p.C_x == pytest.approx(0.47) and p.C_y == pytest.approx(-0.25)
    assert system.model.params.mu == 0.75 and plant.model.rear_limit == system.model.rear_limit
    # the nominal reference is no longer an equilibrium of the perturbed plant
    assert np.max(np.abs(plant.model.rates(system.x_ref, system.u_ref))) > 1e-3


# ----------------------------------------------------------------- cases
def test_paper_cases_and_disturbance():
    cases = paper_cases((-1.2, 0.2, -2.0))
    assert tuple(cases) == PAPER_CASE_LABELS
    assert cases["mu-0.05"].d_mu == -0.05 and cases["C+0.1"].d_Cx == cases["C+0.1"].d_Cy == 0.1
    d = PAPER_DISTURBANCE.function(0, 100)
    assert np.all(d(54) == 0) and np.all(d(66) == 0)
    np.testing.assert_array_equal(d(55), [0.01, -0.01, 0.01])
    np.testing.assert_array_equal(d(65), [0.01, -0.01, 0.01])


def test_random_draws_are_prefix_stable_and_seeded():
    a, b = random_cases(5, seed=7, d_mu=(-0.1, 0.1)), random_cases(3, seed=7, d_mu=(-0.1, 0.1))
    assert a[:3] == b
    assert random_cases(3, seed=8, d_mu=(-0.1, 0.1)) != b


def test_monte_carlo_cases_cover_their_ranges_and_are_prefix_stable():
    cases = monte_carlo_cases(400, seed=5, mu_nominal=0.8, n_steps=20)
    assert cases[:10] == monte_carlo_cases(10, seed=5, mu_nominal=0.8, n_steps=20)
    mu = np.array([c.d_mu for c in cases]) + 0.8
    dC = np.array([c.d_Cx for c in cases])
    assert np.all((mu >= 0.5) & (mu <= 1.0)) and np.all((dC >= -0.3) & (dC <= 0.3))
    assert all(c.d_Cx == c.d_Cy for c in cases)  # Delta C_x = Delta C_y, as in the paper's cases
    # uniform draws: 400 samples put about a quarter in each quarter of the range (binomial sd ~ 9)
    counts = np.histogram(mu, bins=4, range=(0.5, 1.0))[0]
    assert np.all(np.abs(counts - 100) < 40)
    pulses = np.array([c.disturbance.value for c in cases])
    starts = np.array([c.disturbance.k_start for c in cases])
    assert np.all(np.abs(pulses) <= 0.02) and np.all((starts >= 30) & (starts <= 80))
    assert all(c.disturbance.k_end - c.disturbance.k_start == 10 for c in cases)  # 11 steps, as (47)
    d = cases[0].disturbance.function(cases[0].seed, 20)
    np.testing.assert_array_equal(d(cases[0].disturbance.k_start), pulses[0])
    with pytest.raises(ValueError, match="mu_range"):
        monte_carlo_cases(2, seed=0, mu_nominal=0.8, mu_range=(1.0, 0.5))
    with pytest.raises(ValueError, match="pulse_length"):
        monte_carlo_cases(2, seed=0, mu_nominal=0.8, pulse_length=0)
    with pytest.raises(ValueError, match="mu_nominal"):
        monte_carlo_cases(2, seed=0, mu_nominal=0.0)


def test_roa_cases_order():
    x_ref = reference_system(NMPC_REFERENCE).x_ref
    cases = roa_cases(x_ref, [-6.0, -5.0], [0.2, 0.3, 0.4], n_steps=10)
    assert len(cases) == 6
    np.testing.assert_allclose(cases[1].dx0, [-6.0 - x_ref[0], 0.3 - x_ref[1], 0.0])


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="n_steps"):
        RunCase(SMALL, n_steps=0)
    with pytest.raises(ValueError, match="dx0"):
        RunCase((0.0, 0.0))
    with pytest.raises(ValueError, match="backend"):
        run_sweep(LQR, quick_cases(), backend="spark", cache_dir=False, progress=False)
    with pytest.raises(ValueError, match="outside the set"):
        run_sweep(LQR, [RunCase((0.0, 5.0, 0.0), n_steps=5)], n_jobs=1, cache_dir=False, progress=False)
    with pytest.raises(ValueError, match="factory"):
        ControllerSpec("x", "no_colon")


# ------------------------------------------------------- parallel and cache
def test_parallel_and_serial_are_identical():
    cases = quick_cases()
    serial = run_sweep(LQR, cases, n_jobs=1, cache_dir=False, progress=False)
    parallel = run_sweep(LQR, cases, n_jobs=2, cache_dir=False, progress=False)
    assert serial.runs == parallel.runs  # every deterministic field, exact equality
    assert all(_same_trajectory(a, b) for a, b in zip(serial.runs, parallel.runs))
    assert serial.n_computed == parallel.n_computed == len(cases)


def test_cache_hit_and_invalidation(tmp_path):
    cases = quick_cases()
    first = run_sweep(LQR, cases, n_jobs=1, cache_dir=tmp_path, progress=False)
    assert (first.n_computed, first.n_cached) == (4, 0) and len(RunCache(tmp_path)) == 4
    second = run_sweep(LQR, cases, n_jobs=1, cache_dir=tmp_path, progress=False)
    assert (second.n_computed, second.n_cached) == (0, 4)
    assert second.runs == first.runs and all(r.from_cache for r in second.runs)
    assert all(_same_trajectory(a, b) for a, b in zip(first.runs, second.runs))
    np.testing.assert_array_equal(second.runs[0].solve_time, first.runs[0].solve_time)
    # one case changed: only it is recomputed
    changed = list(cases)
    changed[2] = replace(cases[2], d_mu=0.03)
    third = run_sweep(LQR, changed, n_jobs=1, cache_dir=tmp_path, progress=False)
    assert (third.n_computed, third.n_cached) == (1, 3)
    # controller options, criterion and initial state each enter the key
    assert (
        run_sweep(
            LQR.with_options(q_diag=(250.0, 250.0, 60.0)), cases[:1], n_jobs=1, cache_dir=tmp_path, progress=False
        ).n_computed
        == 1
    )
    assert (
        run_sweep(
            LQR, cases[:1], SuccessCriterion(rel_tol=0.1), n_jobs=1, cache_dir=tmp_path, progress=False
        ).n_computed
        == 1
    )
    assert (
        run_sweep(
            LQR, [replace(cases[0], dx0=(0.2, 0.02, 0.31))], n_jobs=1, cache_dir=tmp_path, progress=False
        ).n_computed
        == 1
    )


def test_code_version_enters_the_key():
    case = RunCase(SMALL)
    assert input_key(LQR, case, version="a") != input_key(LQR, case, version="b")
    assert input_key(LQR, case) == input_key(LQR, case, version=code_version())
    assert input_key(LQR, case) != input_key(LQR, replace(case, seed=1))


def test_input_key_hashes_exact_floats():
    case = RunCase(SMALL)
    assert input_key(LQR, case, 0.1 + 0.2, version="v") != input_key(LQR, case, 0.3, version="v")
    assert input_key(LQR, case, np.float64(0.3), version="v") == input_key(LQR, case, 0.3, version="v")
    with pytest.raises(ValueError, match="non-finite"):
        input_key(LQR, case, float("nan"), version="v")
    with pytest.raises(TypeError, match="object"):
        input_key(LQR, case, object(), version="v")


def test_dask_backend_on_a_local_cluster():
    distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed")
    cases = quick_cases()[:2]
    serial = run_sweep(LQR, cases, n_jobs=1, cache_dir=False, progress=False)
    with (
        distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster,
        distributed.Client(cluster),
    ):
        on_dask = run_sweep(LQR, cases, backend="dask", n_jobs=-1, cache_dir=False, progress=False)
    assert on_dask.runs == serial.runs
    assert all(_same_trajectory(a, b) for a, b in zip(serial.runs, on_dask.runs))


def test_dask_backend_without_client_raises():
    pytest.importorskip("distributed", reason="dask.distributed is not installed")
    with pytest.raises(ValueError, match="Client"):
        run_sweep(LQR, quick_cases()[:1], backend="dask", n_jobs=-1, cache_dir=False, progress=False)


def test_stop_rules_end_hopeless_runs_early():
    # the LQR gain with the wrong sign drives the state out of X
    spec = ControllerSpec("anti", "test_sweep:anti_lqr_controller")
    r = run_case(spec, RunCase(SMALL, n_steps=2000, stop_outside_state_set=True))
    assert not r.success and "left X" in r.terminated and len(r.du) < 2000
    spec = ControllerSpec("failing", "test_sweep:failing_controller")
    r = run_case(spec, RunCase(SMALL, n_steps=100, max_consecutive_failures=5))
    assert not r.success and not r.stabilized and "5 solver failures in a row" in r.terminated
    assert len(r.du) == 4  # the step of the 5th failure is not applied


class FailingController:
    """Always reports a failed solve, with du = 0 as its fallback."""

    def reset(self) -> None:
        pass

    def solve(self, dx):
        return ControlResult(du=np.zeros(2), success=False, status="infeasible", solve_time=0.0, fallback="zero")


def anti_lqr_controller(system):
    from drift.control.base import LinearFeedback
    from drift.scenarios.specs import lqr_gain

    return LinearFeedback(-lqr_gain(system))


def failing_controller(system):
    return FailingController()


def zero_controller(system):
    from drift.control.base import ZeroController

    return ZeroController()


class CappedEvery:
    """The LQR, every ``every``-th step marked as a solver's best iterate after a work cap (its input unchanged)."""

    def __init__(self, inner, every: int) -> None:
        self.inner, self.every, self.k = inner, every, 0

    def reset(self) -> None:
        self.inner.reset()
        self.k = 0

    def solve(self, dx):
        res = self.inner.solve(dx)
        capped, self.k = self.k % self.every == 0, self.k + 1
        return res.with_fields(capped=capped)


def capped_lqr_controller(system, every: int = 10):
    from drift.scenarios.specs import lqr_controller

    return CappedEvery(lqr_controller(system), every)


def test_offset_run_settles_without_converging():
    # Delta mu = -0.05 moves the plant's equilibrium; the LQR (no integral action) comes to rest at an offset
    # of about 7 % of gamma_ref (above the 5 % tolerance) within 3 s.
    r = run_case(LQR, RunCase(SMALL, d_mu=-0.05, n_steps=300))
    assert r.settled and not r.converged and not r.success
    assert r.steady_state_error[1] > 0.05 * 0.30


def test_code_version_follows_imports_only(tmp_path):
    from drift.studies.sweep.cache import _code_version_of

    (tmp_path / "a.py").write_text("def f():\n    from .b import g\n    return g\n")
    (tmp_path / "b.py").write_text("g = 1\n")
    (tmp_path / "c.py").write_text("h = 1\n")

    def v():
        stamp = (len(list(tmp_path.iterdir())), (tmp_path / "b.py").read_text(), (tmp_path / "c.py").read_text())
        return _code_version_of(str(tmp_path), ("drift.a",), stamp)

    v0 = v()
    (tmp_path / "c.py").write_text("h = 2\n")  # not imported by a: same version
    assert v() == v0
    (tmp_path / "b.py").write_text("g = 2\n")  # imported lazily by a: new version
    assert v() != v0


# ------------------------------------------------------------ study helpers
def test_sweep_sizes_and_env(monkeypatch):
    from drift.studies.robustness import sweep_sizes

    monkeypatch.delenv("DRIFT_SWEEP", raising=False)
    assert sweep_sizes().mode == "quick"
    monkeypatch.setenv("DRIFT_SWEEP", "full")
    full = sweep_sizes()
    assert full.mode == "full" and full.mu_edges[0] == 0.5 and full.mu_edges[-1] == 1.0
    assert full.dC_edges[0] == -0.3 and full.dC_edges[-1] == 0.3
    assert all(b > a for a, b in zip(full.mu_edges, full.mu_edges[1:], strict=False))
    assert full.n_runs > sweep_sizes("quick").n_runs
    quick = sweep_sizes("quick")
    assert quick.n_runs >= 200 and quick.roa_shape[0] * quick.roa_shape[1] >= 225
    monkeypatch.setenv("DRIFT_SWEEP", "huge")
    with pytest.raises(ValueError, match="huge"):
        sweep_sizes()


def test_rates_roa_codes_and_claims():
    from drift.studies.robustness import (
        ROA_CONVERGED,
        ROA_FAILED,
        ROA_SUCCESS,
        case_summaries,
        claim_holds,
        claim_verdict,
        roa_codes,
        roa_summary,
    )

    cases = [RunCase(SMALL, n_steps=200, label="ok"), RunCase(SMALL, d_mu=-0.05, n_steps=200, label="offset")]
    res = run_sweep(LQR, cases, n_jobs=1, cache_dir=False, progress=False)
    ok, offset = res.runs
    assert ok.success and not offset.success
    codes = roa_codes(res, (1, 2))
    assert codes[0, 0] == ROA_SUCCESS and codes[0, 1] in (ROA_CONVERGED, ROA_FAILED)
    # the LQR never caps nor falls back: both fractions are the one successful point of two
    rec = roa_summary(res, [0.0], [0.1, 0.2], 200)
    assert rec["fraction"] == rec["fraction_strict"] == 0.5 and rec["success_grid"].tolist() == [[1, 0]]
    assert rec["capped_steps"] == rec["reference_fallbacks"] == 0
    rows = case_summaries(res, reference_system(NMPC_REFERENCE).x_ref)
    assert claim_holds(rows, ["ok"]) and not claim_holds(rows, ["ok", "offset"])
    assert rows["offset"]["steady_state_error_percent"][1] > 5.0  # the 5 % tolerance is what fails it
    assert rows["ok"]["claim"] == {
        "holds": True,
        "shown": "true (solver failures 0, reference fallbacks 0, capped steps 0)",
    }
    both = claim_verdict(rows, ["ok", "offset"])
    assert both["holds"] is False and both["shown"].startswith("false (ok: solver failures 0, ")
    assert "; offset: solver failures 0, reference fallbacks 0, capped steps 0)" in both["shown"]


def test_the_claim_rule_shows_failures_beside_the_verdict_and_ignores_them():
    from drift.studies.robustness import CLAIM_OUTCOME, claim_verdict

    # stabilized with solver failures, fallbacks and capped steps: the claim on the states holds, the counts are shown
    row = {"stabilized": True, "success": False, "solver_failures": 2, "reference_fallbacks": 3, "capped_steps": 4}
    assert CLAIM_OUTCOME == "stabilized"
    assert claim_verdict({"a": row}, ["a"]) == {
        "holds": True,
        "shown": "true (solver failures 2, reference fallbacks 3, capped steps 4)",
    }
    assert claim_verdict({}, []) == {"holds": True, "shown": "true (no runs)"}
    with pytest.raises(ValueError, match="no case rows"):
        claim_verdict({"a": row}, ["b"])


def test_capped_runs_succeed_but_are_not_strict_in_the_sweep_and_region_records(tmp_path):
    """A region of attraction of capped runs: the fraction counts their capped steps as solved steps (1.0), the
    strict fraction does not (0.0); the sweep record gives both rates; the cache keeps the count and the flags."""
    from drift.studies.robustness import roa_summary, sweep_sizes, sweep_summary

    capped_spec = ControllerSpec("capped", "test_sweep:capped_lqr_controller")
    cases = quick_cases()[:2]
    crit = SuccessCriterion()
    sweeps = {
        n: run_sweep(s, cases, crit, n_jobs=1, cache_dir=tmp_path, progress=False)
        for n, s in (("lqr", LQR), ("capped", capped_spec))
    }
    assert [r.capped_steps for r in sweeps["capped"].runs] == [20, 20]  # every 10th of 200 steps
    assert all(r.success and not r.strict for r in sweeps["capped"].runs)
    assert all(r.success and r.strict for r in sweeps["lqr"].runs)
    again = run_sweep(capped_spec, cases, crit, n_jobs=1, cache_dir=tmp_path, progress=False)
    assert again.n_cached == 2 and again.runs == sweeps["capped"].runs
    np.testing.assert_array_equal(again.runs[0].capped, sweeps["capped"].runs[0].capped)
    rec = roa_summary(sweeps["capped"], [0.0], [0.1, 0.2], 200)
    assert rec["fraction"] == 1.0 and rec["fraction_strict"] == 0.0 and rec["capped_steps"] == 40
    s = sweep_summary(sweeps, sweep_sizes("quick"), 0, {"lqr": crit, "capped": crit})
    assert s["success_rate"]["capped"]["successes"] == 2 and s["capped"]["success_rate_strict"]["successes"] == 0
    assert s["lqr"]["success_rate_strict"] == s["success_rate"]["lqr"]
    assert s["capped_steps"] == {"lqr": 0, "capped": 40}
    assert sum(b["n"] for b in s["capped"]["success_strict_by_mu"]) == 2
    with pytest.raises(ValueError, match="keys of the sweep record"):
        sweep_summary({"seed": sweeps["lqr"]}, sweep_sizes("quick"), 0, {"seed": crit})


def test_progress_bar_path_runs(capsys):
    res = run_sweep(LQR, quick_cases()[:1], n_jobs=1, cache_dir=False, progress=True)
    assert res.n_computed == 1 and res.runs[0].success


def test_a_sweep_and_its_runs_print_their_verdicts_not_their_arrays():
    res = run_sweep(LQR, quick_cases()[:2], n_jobs=1, cache_dir=False, progress=False)
    assert repr(res) == "SweepResult(controller='lqr', runs=2, successes=2, success_rate=1, n_cached=0, n_computed=2)"
    text = repr(res.runs[0])
    assert text.startswith("RunResult(controller='lqr', case='a', steps=200, success=True, strict=True,")
    for count in ("solver_failures=0", "reference_fallbacks=0", "capped_steps=0", "clipped_steps=", "slack_steps=0"):
        assert count in text
    assert "array" not in text and "[" not in text and len(text) < 400
    unlabelled = run_case(LQR, RunCase(SMALL, n_steps=20))
    assert "case='dx0=(0.2, 0.02, 0.3)'" in repr(unlabelled)


def test_sweep_summary_counts_and_rates():
    from dataclasses import replace as dreplace

    from drift.studies.robustness import monte_carlo_sweep_cases, sweep_sizes, sweep_summary

    sizes = dreplace(sweep_sizes("quick"), n_runs=6, sweep_steps=60, initial_half_width=(0.2, 0.02, 0.2))
    cases = monte_carlo_sweep_cases(sizes, seed=3)
    assert len(cases) == 6 and all(c.stop_outside_state_set for c in cases)
    crit = SuccessCriterion()
    sweeps = {"lqr": run_sweep(LQR, cases, criterion=crit, n_jobs=1, cache_dir=False, progress=False)}
    s = sweep_summary(sweeps, sizes, 3, {"lqr": crit})
    assert s["n_runs"] == 6 and s["runs_per_controller"] == 6
    assert len(s["success_by_mu"]["lqr"]) == len(sizes.mu_edges) - 1
    assert sum(b["n"] for b in s["settled_by_dC"]["lqr"]) == 6  # every run in exactly one bin
    for outcome in ("success", "stabilized", "settled"):
        r = s[f"{outcome}_rate"]["lqr"]
        assert r["n"] == 6 and 0.0 <= r["low"] <= r["high"] <= 1.0
    # success is stabilized without solver failures, so its count cannot be larger
    assert s["success_rate"]["lqr"]["successes"] <= s["stabilized_rate"]["lqr"]["successes"]
    assert not any("time" in k for k in s)  # no solve times: results.json must not change between reruns
    with pytest.raises(ValueError, match="criterion"):
        sweep_summary(sweeps, sizes, 3, {})


def test_tracked_criterion_judges_the_tracked_outputs(nmpc_system):
    # v_x off by 5 %, v_y scaled with it so that beta = atan(v_y / v_x) is exact, gamma exact: the state
    # criterion fails (5 % > 1 %) while the criterion on (beta, gamma) passes
    x_ref = nmpc_system.x_ref
    dx = np.zeros((120, 3))
    dx[:, 2], dx[:, 0] = 0.05 * x_ref[2], 0.05 * x_ref[0]
    run = ClosedLoopResult(
        0.01,
        dx,
        np.zeros((119, 2)),
        np.ones(119, bool),
        [""] * 119,
        [""] * 119,
        np.zeros(119),
        np.zeros(119, int),
        system=nmpc_system,
    )
    case = RunCase((0.0, 0.0, 0.0), n_steps=119)
    on_states = evaluate(run, case, "x", SuccessCriterion(rel_tol=0.01))
    on_tracked = evaluate(run, case, "x", SuccessCriterion(rel_tol=0.01, tracked=("beta", "gamma")))
    assert not on_states.converged and on_tracked.converged and on_tracked.success
    assert "tracked outputs" in evaluate(run, case, "x", SuccessCriterion(rel_tol=1e-6, tracked=("beta", "vx"))).reason
    with pytest.raises(ValueError):
        SuccessCriterion(tracked=("beta",))


def test_paper_specs_build_the_real_time_solvers():
    from drift.control.nmpc import NMPC
    from drift.koopman.daqp_mpc import DaqpKoopmanMPC
    from drift.realtime.sqp import SQPNMPC
    from drift.scenarios import KMPC_SPEC, NMPC_SPEC

    assert isinstance(build_controller(NMPC_SPEC)[1], SQPNMPC)
    reference = build_controller(NMPC_SPEC.with_options(solver="ipopt"))[1]
    assert isinstance(reference, NMPC) and not isinstance(reference, SQPNMPC)
    assert isinstance(build_controller(KMPC_SPEC)[1], DaqpKoopmanMPC)
    assert type(build_controller(KMPC_SPEC.with_options(solver="cvxpy"))[1]).__name__ == "KoopmanMPC"


def test_code_version_follows_dotted_and_relative_imports(tmp_path):
    from drift.studies.sweep.cache import _closure, _code_version_of

    pkg = tmp_path
    (pkg / "__init__.py").write_text("")
    (pkg / "sub").mkdir()
    (pkg / "sub" / "__init__.py").write_text("from .a import f\n")
    (pkg / "sub" / "a.py").write_text("def f():\n    from ..core import model\n    return model\n")
    (pkg / "core").mkdir()
    (pkg / "core" / "__init__.py").write_text("")
    (pkg / "core" / "model.py").write_text("x = 1\n")
    (pkg / "plots").mkdir()
    (pkg / "plots" / "__init__.py").write_text("")
    (pkg / "plots" / "fig.py").write_text("y = 1\n")
    (pkg / "other.py").write_text("z = 1\n")
    (pkg / "sub" / "b.py").write_text("from drift.plots import fig\nfrom drift import other\n")
    names = set(_closure(pkg, ("drift.sub.a",)))
    # "from ..core import model" is the module drift.core.model; importing it runs drift.core and drift
    assert names == {"drift", "drift.sub", "drift.sub.a", "drift.core", "drift.core.model"}
    with_b = set(_closure(pkg, ("drift.sub.b",)))
    assert "drift.other" in with_b and "drift.plots.fig" not in with_b  # figures never enter the version

    def v(i):
        return _code_version_of(str(pkg), ("drift.sub.a",), (i,))

    v0 = v(0)
    (pkg / "other.py").write_text("z = 2\n")  # not imported by drift.sub.a: same version
    assert v(1) == v0
    (pkg / "core" / "model.py").write_text("x = 2\n")  # imported lazily, two levels up: new version
    assert v(2) != v0


def test_code_modules_of_a_sweep_cover_the_numerics():
    from drift.sources import package_dir
    from drift.studies.sweep.cache import _closure

    names = set(_closure(package_dir(), ("drift.studies.sweep.parallel", "drift.scenarios.specs")))
    for needed in (
        "drift.vehicle.tire",
        "drift.vehicle.model",
        "drift.realtime.sqp",
        "drift.realtime.functions",
        "drift.control.codegen",
        "drift.koopman.daqp_mpc",
        "drift.scenarios",
        "drift.simulation",
    ):
        assert needed in names
    assert not any(n.startswith(("drift.plots", "drift.results", "drift.report")) for n in names)


def test_terminal_outline_of_each_controller():
    from drift.plots.robustness import terminal_outline
    from drift.scenarios import KMPC_SPEC, LQR_SPEC, NMPC_SPEC, PAPER_ALPHA

    sys20, nmpc = build_controller(NMPC_SPEC)
    label, poly = terminal_outline(nmpc, sys20.x_ref)
    assert "Omega" in label and f"{PAPER_ALPHA:.4g}" in label
    # every vertex of the projection lies on the projected level set: z' M z = alpha
    M = np.linalg.inv(np.linalg.inv(nmpc.reference.terminal.P)[:2, :2])
    z = poly - sys20.x_ref[:2]
    np.testing.assert_allclose(np.einsum("ni,ij,nj->n", z, M, z), PAPER_ALPHA, rtol=1e-6)
    sys30, kmpc = build_controller(KMPC_SPEC)
    label, poly = terminal_outline(kmpc, sys30.x_ref)
    assert "X_f" in label and np.allclose(poly[0], poly[-1])
    assert terminal_outline(build_controller(LQR_SPEC)[1], sys20.x_ref) is None


def test_a_sweep_without_a_progress_bar_does_not_import_tqdm_auto():
    """tqdm.auto warns in a notebook kernel without ipywidgets (the warning landed in notebook 08's output)."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from drift.scenarios import ControllerSpec\n"
        "from drift.studies.sweep import RunCase, run_sweep\n"
        "spec = ControllerSpec('lqr', 'drift.scenarios.specs:lqr_controller')\n"
        "run_sweep(spec, [RunCase((0.2, 0.02, 0.3), n_steps=5)], n_jobs=1, cache_dir=False, progress=False)\n"
        "print('tqdm.auto' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
