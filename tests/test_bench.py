"""The solve-time benchmark machinery (drift.bench) on tiny settings.

Only the bookkeeping is checked: keys, finiteness, ratios as quotients of the
steps both cases timed on one problem, the targets' verdicts (on synthetic
timings), interleaving, scenarios, CLI and argument errors; and the RTI's
closed-loop cost against its target.  No timing value is asserted anywhere.
"""

from __future__ import annotations

import gc
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from drift.bench import BenchmarkResult, build_cases, cli, format_table, main, run_benchmark
from drift.bench.cases import (
    CASE_NAMES,
    KOOPMAN_CASES,
    NMPC_CASES,
    QUICK_PEER_STEPS,
    QUICK_SCENARIO_STEPS,
    BenchmarkCase,
    Problem,
    Scenario,
    paper_scenarios,
    problem_label,
)
from drift.bench.peers import CASADI_PEERS
from drift.bench.ratios import CONTROLLER_RATIOS, RATIOS
from drift.bench.timing import (
    RTI_COST_TOLERANCE,
    TARGET_RATIOS,
    TARGETS_MAX_MS,
    TARGETS_MS,
    agreement,
    repeat_floor,
)
from drift.results import record
from drift.scenarios import PAPER_CASE_LABELS
from drift.simulation import ClosedLoopResult

STEPS = 5
STAT_KEYS = (
    "median_ms",
    "p95_ms",
    "mean_ms",
    "max_ms",
    "solver_median_ms",
    "solver_p95_ms",
    "n_solves",
    "failures",
    "reference_fallbacks",
    "paper_ms",
)


@pytest.fixture(scope="module")
def cases() -> dict[str, BenchmarkCase]:
    """All six cases on 5-step loops; the Koopman side repeated twice."""
    built = build_cases("quick", n_steps=STEPS, repeats=1)
    built = {n: replace(c, watchdog_s=5.0) if c.watchdog_s else c for n, c in built.items()}  # a shorter watch
    return {n: replace(c, repeats=2) if n in KOOPMAN_CASES else c for n, c in built.items()}


@pytest.fixture(scope="module")
def run(cases) -> tuple[BenchmarkResult, list[tuple[str, int, str]]]:
    order: list[tuple[str, int, str]] = []
    result = run_benchmark(cases, mode="quick", progress=lambda *a: order.append(a))
    return result, order


def _case(d: dict, name: str) -> dict:
    return d["peers"][name.removeprefix("peers.")] if name.startswith("peers.") else d[name]


def _finite_numbers(node, path=""):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _finite_numbers(v, f"{path}.{k}")
    elif isinstance(node, (list, tuple)):
        for i, v in enumerate(node):
            yield from _finite_numbers(v, f"{path}.{i}")
    elif isinstance(node, (int, float)) and not isinstance(node, bool):
        yield path, node


def test_json_has_the_required_keys_and_finite_numbers(run, cases):
    result, _ = run
    d = json.loads(json.dumps(result.as_dict()))
    for key in ("nmpc", "kmpc", "peers", "ratios", "targets", "agreement", "machine", "mode", "repeats", "steps"):
        assert key in d, key
    assert set(d["peers"]) == {"ipopt_reference", "do_mpc", "cvxpy_clarabel", "clarabel_problem3", *CASADI_PEERS}
    # the new keys of issue 13: tails of the distributions, the RTI's preparation and cost ratio
    assert {"median_ms", "p95_ms", "p99_ms", "max_ms", "by_scenario", "capped_steps"} <= set(d["nmpc"])
    assert {"median_ms", "p99_ms", "max_ms", "preparation_median_ms", "cost_ratio"} <= set(d["nmpc_rti"])
    assert {"median_ms", "p99_ms", "max_ms"} <= set(d["kmpc"])
    # quick mode: the RTI's cost ratio on all six cases, from runs kept out of the pooled statistics
    assert list(d["nmpc_rti"]["by_scenario"]) == [*PAPER_CASE_LABELS, "disturbance (47)"]
    assert d["steps_per_run"] == {n: STEPS for n in result.repeats}  # min(STEPS, QUICK_PEER_STEPS[peer])
    # a peer that refuses the problem would be recorded with its error, never dropped; given the NLP in
    # stage order, hpipm and fatrop set up and run, each CasADi peer under the watchdog: a step that does not
    # return is recorded, and the steps before it are timed
    for name in CASADI_PEERS:
        peer = d["peers"][name]
        assert not peer.get("setup_error") and peer["watchdog_s"] == 5.0
        hung = [h["step"] for h in peer["hangs"]]
        assert peer["n_solves"] == (hung[0] if hung else STEPS), name
        assert all(h["scenario"] == "nominal" and h["repeat"] == 0 for h in peer["hangs"])
    for name in CASE_NAMES:
        entry = _case(d, name)
        assert all(k in entry for k in STAT_KEYS), (name, set(STAT_KEYS) - set(entry))
        assert entry["paper_ms"] == (512.0 if name in NMPC_CASES else 4.5)
        assert entry["problem"] == cases[name].problem.as_dict()
        assert entry["p95_ms"] <= entry["max_ms"] and entry["median_ms"] <= entry["max_ms"]
        assert entry["n_solves"] == STEPS * result.repeats[name]
        assert 0 <= entry["failures"] <= entry["n_solves"] and 0 <= entry["reference_fallbacks"] <= entry["n_solves"]
        by = dict(entry["by_scenario"]["nominal"])
        by.pop("cost_ratio", None)
        repeats = [np.asarray(w) for w in result.run_wall_ms[name]["nominal"]]
        identical = by.pop("repeats_identical")
        floor = by.pop("repeat_min_max_ms")
        if len(repeats) == 1:
            assert identical is None and floor is None, name
        elif identical:  # the largest of the per-step minima over the repeats' recorded times
            assert floor == pytest.approx(float(np.min(np.stack(repeats), axis=0).max()), rel=1e-12), name
        else:
            assert identical is False and floor is None, name
        assert by == {
            "median_ms": entry["median_ms"],
            "runs": result.repeats[name],
            "failures": entry["failures"],
            "terminated_runs": 0,
            "reference_fallbacks": entry["reference_fallbacks"],
            "p99_ms": entry["p99_ms"],
            "max_ms": entry["max_ms"],
            "capped_steps": entry["capped_steps"],
        }
    # the Koopman-MPC ran twice: a deterministic controller repeats its computation to the last bit
    kmpc = d["kmpc"]
    assert kmpc["by_scenario"]["nominal"]["repeats_identical"] is True
    w = kmpc["repeat_min_worst_step"]
    times = np.stack([np.asarray(t) for t in result.run_wall_ms["kmpc"]["nominal"]])
    assert w["scenario"] == "nominal" and w["step"] == int(np.argmax(times.min(axis=0)))
    assert w["measured_ms"] == pytest.approx(times[:, w["step"]].tolist(), rel=1e-12)
    assert w["ms"] == kmpc["repeat_min_max_ms"] == pytest.approx(times[:, w["step"]].min(), rel=1e-12)
    assert kmpc["repeat_min_max_ms"] <= kmpc["max_ms"]
    assert d["nmpc"]["repeat_min_max_ms"] is None and d["nmpc"]["repeat_min_worst_step"] is None  # one run
    assert "slowest step timed as the fastest of its 2 identical repeats" in format_table(result)
    assert set(d["ratios"]) >= set(RATIOS) and set(d["controller_ratios"]) == set(CONTROLLER_RATIOS)
    assert d["paper_nmpc_over_kmpc"] == pytest.approx(512 / 4.5, rel=1e-12)
    assert d["targets"]["nmpc_median_ms"] == 0.5 and d["targets"]["kmpc_median_ms"] == 0.02
    assert d["targets"]["nmpc_rti_median_ms"] == 0.1 and d["targets"]["nmpc_max_ms"] == 10.0
    assert d["mode"] == "quick" and d["steps"] == STEPS
    assert {"cpu", "cores", "python", "versions"} <= set(d["machine"])
    assert {"numpy", "casadi", "daqp", "cvxpy", "clarabel", "do-mpc"} <= set(d["machine"]["versions"])
    numbers = list(_finite_numbers(d))
    assert numbers and all(math.isfinite(v) for _, v in numbers), [p for p, v in numbers if not math.isfinite(v)]
    text = json.dumps(d).lower()
    assert "timestamp" not in text and "date" not in text
    record("timing.benchmark", d)  # results.json accepts it (finite, serializable)


def test_ratios_are_quotients_over_the_steps_both_timed_and_name_their_problem(run, cases):
    result, _ = run
    d = result.as_dict()
    for key, (a, b) in RATIOS.items():  # every case ran STEPS steps: the matched steps are all of them
        r = d["ratios"][key]
        assert r["value"] == pytest.approx(_case(d, a)["median_ms"] / _case(d, b)["median_ms"], rel=1e-12)
        assert (r["numerator"], r["denominator"], r["statistic"]) == (a, b, "median")
        assert r["steps"] == {"nominal": STEPS} and r["runs"] == {a: result.repeats[a], b: result.repeats[b]}
        assert "problems" not in r and r["problem"]["constraints"] == cases[b].problem.constraints
    for key, (a, b, statistic) in CONTROLLER_RATIOS.items():  # the paper's NMPC over its Koopman-MPC
        r = d["controller_ratios"][key]
        field = f"{statistic}_ms"
        assert r["value"] == pytest.approx(_case(d, a)[field] / _case(d, b)[field], rel=1e-12)
        assert r["problems"] == {a: cases[a].problem.as_dict(), b: cases[b].problem.as_dict()} and "problem" not in r
        assert r["steps"] == {"nominal": STEPS}
    # the problems that make a ratio: do-mpc poses the paper's hard problem, timed against the SQP on it
    hard, soft = cases["nmpc_hard"].problem, cases["nmpc"].problem
    assert (hard.constraints, hard.alpha, hard.horizon) == ("hard", 13433.0, 15)
    assert hard.same_as(cases["peers.do_mpc"].problem)
    assert soft.constraints == "soft" and not soft.same_as(hard)
    assert soft.same_as(cases["peers.ipopt_reference"].problem)
    # Problem 3 (35) is Problem 2 (33)-(34) condensed into a QP: one program
    assert d["ratios"]["cvxpy_clarabel_over_kmpc"]["problem"]["problem"] == "Problems 2-3"
    assert d["ratios"]["clarabel_problem3_over_kmpc"]["problem"]["problem"] == "Problem 3"
    assert not any(k.startswith("do_mpc_over_nmpc_rti") or k == "do_mpc_over_nmpc" for k in d["ratios"])
    text = format_table(result)
    assert "ratio targets: do_mpc_over_nmpc_hard" in text
    value = d["ratios"]["do_mpc_over_nmpc_hard"]["value"]
    assert f"do_mpc_over_nmpc_hard: {value:.1f} = peers.do_mpc / nmpc_hard" in text
    assert f"steps per run: nominal first {STEPS}" in text and problem_label(d["nmpc_hard"]["problem"]) in text


def test_a_ratio_between_different_problems_is_not_computed(run):
    result, _ = run
    hard = result.problems["nmpc_hard"]
    other = replace(result, problems={**result.problems, "peers.ipopt_reference": hard})  # no longer nmpc's problem
    ratios = other.ratios()
    assert "ipopt_reference_over_nmpc" not in ratios and "ipopt_reference_over_nmpc_rti" not in ratios
    assert "do_mpc_over_nmpc_hard" in ratios
    assert "ipopt_reference_over_nmpc" not in other.as_dict()["ratios"]
    p3 = result.problems["kmpc"]
    assert Problem("Problem 2", "hard", 15).same_as(p3) and not Problem("Problem 2", "hard", 10).same_as(p3)
    assert not Problem("Problem 1", "hard", 15, alpha=13433.0).same_as(Problem("Problem 1", "hard", 15, alpha=150.0))
    with pytest.raises(ValueError, match="penalty is given with soft constraints only"):
        Problem("Problem 1", "soft", 15)
    with pytest.raises(ValueError, match="Problem.name"):
        Problem("Problem 4", "hard", 15)


def _synthetic(result: BenchmarkResult, median: float, most: float, peer: float, cost_ratio: float) -> BenchmarkResult:
    """``result`` with every fast path's steps at ``median`` ms but one at ``most`` ms, each peer's at ``peer`` ms,
    and the RTI's closed-loop cost ``cost_ratio`` times the SQP's."""
    fast = np.array([median, median, median, median, most])
    walls = {n: {"nominal": (fast if n in TARGETS_MS or n == "nmpc_hard" else np.full(5, peer),)} for n in result.stats}
    stats = {
        n: replace(s, median_ms=float(np.median(w["nominal"][0])), max_ms=float(np.max(w["nominal"][0])))
        for (n, s), w in zip(result.stats.items(), walls.values())
    }
    extras = {**result.extras, "nmpc_rti": {**result.extras["nmpc_rti"], "cost_ratio": cost_ratio}}
    return replace(result, stats=stats, run_wall_ms=walls, extras=extras)


@pytest.mark.parametrize("met", [True, False])
def test_targets_say_which_are_met_on_synthetic_timings(run, met):
    """The verdicts of targets() (and of the table) from timings chosen to meet every target, or to miss each."""
    result, _ = run
    if met:
        synth = _synthetic(result, median=0.001, most=0.5, peer=200 * 0.001, cost_ratio=1 + 0.5 * RTI_COST_TOLERANCE)
    else:
        synth = _synthetic(result, median=20.0, most=50.0, peer=20.0, cost_ratio=1 - 2 * RTI_COST_TOLERANCE)
    t = synth.targets()
    for case, target in TARGETS_MS.items():
        assert t[f"{case}_median_ms"] == target and t[f"{case}_met"] is met
        assert t[f"{case}_max_ms"] == TARGETS_MAX_MS[case] and t[f"{case}_max_met"] is met
    for key, least in TARGET_RATIOS.items():  # 200 (met) or 1 (missed) against 20 and 150
        assert t[f"{key}_target"] == least and t[f"{key}_met"] is met
    assert t["nmpc_rti_cost_ratio_tolerance"] == RTI_COST_TOLERANCE and t["nmpc_rti_cost_met"] is met
    text = format_table(synth)
    verdict = "met" if met else "not met"
    assert f"nmpc <= 0.5 ms {verdict}" in text and f"kmpc <= 1.0 ms {verdict}" in text
    assert f"do_mpc_over_nmpc_hard {synth.ratios()['do_mpc_over_nmpc_hard'].value:.1f} >= 20 {verdict}" in text
    assert f"cost target: nmpc_rti's closed-loop cost within 2% of nmpc's {verdict}" in text


def test_the_rti_meets_its_cost_target_on_a_short_run(run):
    """The RTI's closed-loop cost against the converged SQP's over the first steps of all six cases (quick mode)."""
    result, _ = run
    rti = result.extras["nmpc_rti"]
    assert abs(rti["cost_ratio"] - 1.0) <= RTI_COST_TOLERANCE, rti["cost_ratio"]
    assert result.targets()["nmpc_rti_cost_met"] is True
    by = result.as_dict()["nmpc_rti"]["by_scenario"]
    assert all(abs(v["cost_ratio"] - 1.0) <= RTI_COST_TOLERANCE for v in by.values()), by


def test_runs_are_interleaved_case_by_case(run, cases):
    result, order = run
    first = [(n, 0, "nominal") for n, c in cases.items() if not c.setup_error]  # a refused peer is not run
    others = [(n, 0, lab) for lab in PAPER_CASE_LABELS[1:] + ("disturbance (47)",) for n in ("nmpc", "nmpc_rti")]
    second = [(n, 1, "nominal") for n in cases if n in KOOPMAN_CASES]
    assert order == first + others + second
    assert result.repeats == {n: (2 if n in KOOPMAN_CASES else 1) for n in cases}
    for n in CASE_NAMES:  # raw per-step times for the plot, all runs concatenated
        assert result.wall_ms[n].shape == (STEPS * result.repeats[n],)
        assert np.all(result.wall_ms[n] > 0) and np.all(result.solver_ms[n] >= 0)


def test_per_run_means_feed_the_threshold_verdicts(run):
    from drift.studies.verdicts import threshold_verdict

    result, _ = run
    for name in CASE_NAMES:
        s = result.stats[name]
        assert len(s.run_mean_ms) == s.runs
        # the per-run means average to the pooled mean (all runs have the same number of steps)
        assert np.mean(s.run_mean_ms) == pytest.approx(s.mean_ms, rel=1e-12)
    v = threshold_verdict(result.stats["kmpc"].run_mean_ms, 10.0, above=False, unit="ms")
    assert v["runs"] == 2 and v["holds"] is None  # two runs are too few for a verdict
    assert threshold_verdict([1.0, 1.1, 1.2, 1.3], 10.0, above=False)["holds"] is True
    assert threshold_verdict([1.0, 1.1, 1.2, 1.3], 10.0, above=True)["holds"] is False
    assert threshold_verdict([8.0, 9.5, 10.5, 12.0], 10.0, above=True)["holds"] is None  # IQR contains it


def test_agreement_compares_the_nominal_loops(run):
    result, _ = run
    for key in ("nmpc_vs_ipopt_reference", "kmpc_vs_cvxpy_clarabel"):
        a = result.agreement[key]
        assert a["steps"] == STEPS and a["first_steps"] == STEPS  # fewer than 20 steps in this run
        assert 0 <= a["dx_max_first_steps"] <= a["dx_max"] and a["du_max"] >= 0


def test_agreement_of_a_run_with_itself_is_zero_and_sees_a_difference(run, cases):
    from drift.simulation import simulate

    c = cases["kmpc"]
    loop = simulate(c.system, c.controller, c.dx0, STEPS)
    same = agreement({"nmpc": loop, "peers.ipopt_reference": loop, "kmpc": loop, "peers.cvxpy_clarabel": loop})
    assert all(v["dx_max"] == 0 and v["du_max"] == 0 for v in same.values())
    shifted = replace(loop, dx=loop.dx + np.array([0.0, 0.0, 0.5]), du=loop.du + 3.0)
    diff = agreement(
        {"nmpc": loop, "peers.ipopt_reference": shifted, "kmpc": loop, "peers.cvxpy_clarabel": shifted}, first=2
    )
    for v in diff.values():
        assert v["first_steps"] == 2
        assert v["dx_max_first_steps"] == pytest.approx(0.5) and v["du_max"] == pytest.approx(3.0)


def test_table_names_every_case(run):
    text = format_table(run[0])
    assert all(name in text for name in CASE_NAMES)
    assert "paper 512 / 4.5" in text


def test_plot_of_the_distributions(run, tmp_path):
    from drift.plots.bench import plot_solve_times
    from drift.plots.style import save_figure

    ax = plot_solve_times(run[0])
    fig = ax.figure
    assert ax.get_xscale() == "log" and len(ax.get_yticks()) == len(CASE_NAMES)
    legend = ax.get_legend_handles_labels()[1]
    assert "$T_s$ = 10 ms" in legend and any("512 ms" in t and "4.5 ms" in t for t in legend)
    assert all(p.is_file() for p in save_figure(fig, "fig_timing", tmp_path))
    empty = replace(run[0], wall_ms={})
    with pytest.raises(ValueError, match="no per-step times"):
        plot_solve_times(empty)


def _loop(times, iterations=(1, 2, 3), du_last=0.0):
    """A three-step closed loop with the given step times (s), iteration counts and last input."""
    return ClosedLoopResult(
        Ts=0.01,
        dx=np.arange(12.0).reshape(4, 3),
        du=np.array([[1.0, 2.0], [3.0, 4.0], [5.0, du_last]]),
        step_success=np.ones(3, bool),
        status=["converged"] * 3,
        fallback=[""] * 3,
        solve_time=np.asarray(times, dtype=float),
        iterations=np.asarray(iterations),
    )


def test_repeat_floor_takes_each_steps_fastest_repeat_of_one_computation():
    a, b = _loop([1e-3, 5e-3, 2e-3]), _loop([2e-3, 1e-3, 4e-3])
    assert repeat_floor([a, b]) == pytest.approx([1.0, 1.0, 2.0])  # ms
    assert repeat_floor([a]) is None  # nothing to compare
    assert repeat_floor([a, _loop([1e-3] * 3, iterations=(1, 2, 4))]) is None  # another computation
    assert repeat_floor([a, _loop([1e-3] * 3, du_last=1e-16)]) is None  # not the same to the last bit
    short = replace(a, solve_time=a.solve_time[:2], iterations=a.iterations[:2])
    assert repeat_floor([a, short]) is None


def test_paper_scenarios_of_full_mode(cases):
    c = cases["nmpc"]
    sc = paper_scenarios(c.system, 300)
    assert [s.label for s in sc] == [*PAPER_CASE_LABELS, "disturbance (47)"]
    assert sc[0].plant is None and sc[0].disturbance is None
    mu = c.system.model.params.mu
    assert [s.plant.model.params.mu - mu for s in sc[1:3]] == pytest.approx([-0.05, 0.05])
    d = sc[-1].disturbance
    assert np.allclose(d(60), [0.01, -0.01, 0.01]) and np.allclose(d(0), 0) and np.allclose(d(66), 0)


def test_full_mode_scenarios_are_interleaved_and_counted(cases):
    """All six scenarios per case (from the reference state, so that every step is cheap)."""
    full = {
        n: replace(c, dx0=np.zeros(3), n_steps=3, repeats=1, scenarios=paper_scenarios(c.system, 3))
        for n, c in cases.items()
    }
    order: list[tuple[str, int, str]] = []
    result = run_benchmark(full, mode="full", progress=lambda *a: order.append(a))
    labels = [*PAPER_CASE_LABELS, "disturbance (47)"]
    ran = [n for n, c in full.items() if not c.setup_error]
    assert order == [(n, 0, lab) for lab in labels for n in ran]  # scenario by scenario, every case in turn
    d = result.as_dict()
    for name in CASE_NAMES:
        entry = _case(d, name)
        assert list(entry["by_scenario"]) == labels and entry["n_solves"] == 3 * len(labels)
        assert sum(v["failures"] for v in entry["by_scenario"].values()) == entry["failures"]
    assert "failures/fallbacks by scenario" in format_table(result)


def test_cli_json_end_to_end(capsys, tmp_path):
    out = tmp_path / "sub" / "bench.json"
    assert main(["--json", "--steps", "2", "--output", str(out)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d == json.loads(out.read_text())
    assert d["steps"] == 2 and d["mode"] == "quick" and d["nmpc"]["n_solves"] == 2 * 3  # quick: 3 repeats
    assert d["kmpc"]["n_solves"] == 2 * 3  # quick mode: 3 repeats on the Koopman side


def test_cli_table_and_full_flag(monkeypatch, capsys, cases):
    seen = []

    def fake_build(mode, n_steps, repeats):
        seen.append((mode, n_steps, repeats))
        return cases

    monkeypatch.setattr(cli, "build_cases", fake_build)
    assert main(["--full", "--steps", "7", "--repeats", "1"]) == 0
    assert seen == [("full", 7, 1)]
    text = capsys.readouterr().out
    assert text.startswith("drift.bench (full mode") and "peers.do_mpc" in text


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--steps", "0"], "argument --steps: expected an integer >= 1, got '0'"),
        (["--steps", "abc"], "argument --steps: expected an integer >= 1, got 'abc'"),
        (["--repeats", "-1"], "argument --repeats: expected an integer >= 1, got '-1'"),
        (["--bogus"], "unrecognized arguments"),
    ],
)
def test_cli_rejects_bad_arguments(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_cli_rejects_a_directory_as_output(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["--output", str(tmp_path)])
    assert "is a directory" in capsys.readouterr().err


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"mode": "slow"}, "mode must be one of"),
        ({"n_steps": 0}, "n_steps must be an integer >= 1, got 0"),
        ({"repeats": 2.5}, "repeats must be an integer >= 1, got 2.5"),
    ],
)
def test_build_cases_rejects_bad_settings(kwargs, message):
    with pytest.raises(ValueError, match=message):
        build_cases(**kwargs)


def test_run_benchmark_and_case_reject_bad_input(cases):
    with pytest.raises(ValueError, match="benchmark cases missing: \\['kmpc'"):
        run_benchmark({n: c for n, c in cases.items() if n != "kmpc"})
    with pytest.raises(ValueError, match="repeats must be an integer >= 1, got 0"):
        replace(cases["kmpc"], repeats=0)
    with pytest.raises(ValueError, match="scenarios must not be empty"):
        replace(cases["kmpc"], scenarios=())


def test_module_and_subcommand_entry_points(capsys):
    from drift.__main__ import main as drift_main

    assert drift_main([]) == 2 and "bench" in capsys.readouterr().out
    assert drift_main(["--help"]) == 0 and "report" in capsys.readouterr().out
    assert drift_main(["bogus"]) == 2 and "unknown command 'bogus'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        drift_main(["bench", "--steps", "0"])
    assert exc.value.code == 2 and "python -m drift bench" in capsys.readouterr().err


def test_quick_mode_times_the_peers_over_fewer_steps():
    """The plan of quick mode (notebook 09's budget), read off the cases without building them twice."""
    assert set(QUICK_PEER_STEPS) == {n for n in CASE_NAMES if n.startswith("peers.")} | {
        f"peers.{p}" for p in CASADI_PEERS
    }
    assert all(1 <= v <= 300 for v in QUICK_PEER_STEPS.values()) and 1 <= QUICK_SCENARIO_STEPS <= 300
    with pytest.raises(ValueError, match="Scenario.n_steps must be None or an integer >= 1"):
        Scenario("nominal", n_steps=0)


def test_ratios_compare_the_steps_both_cases_timed(run):
    """A peer timed over its first steps only is compared with the fast path's first steps."""
    result, _ = run
    slow = np.concatenate([np.full(2, 100.0), np.full(STEPS - 2, 1.0)])  # dear transient, cheap afterwards
    fast = np.concatenate([np.full(2, 10.0), np.full(STEPS - 2, 0.1)])
    walls = {
        **{n: {"nominal": (np.ones(STEPS),)} for n in result.stats},
        "peers.ipopt_reference": {"nominal": (slow[:2],)},  # two steps timed
        "nmpc": {"nominal": (fast, fast)},
    }
    matched = replace(result, run_wall_ms=walls)
    a, b = matched.matched_times("peers.ipopt_reference", "nmpc")
    np.testing.assert_array_equal(a, slow[:2])
    np.testing.assert_array_equal(b, np.concatenate([fast[:2], fast[:2]]))
    ratio = matched.ratios()["ipopt_reference_over_nmpc"]
    assert ratio.value == pytest.approx(10.0)  # not 100 / 0.1
    assert ratio.steps == {"nominal": 2} and ratio.runs == {"peers.ipopt_reference": 1, "nmpc": 2}
    unmatched = replace(result, run_wall_ms={})  # no step timed by both: no ratio, and it says so
    none = unmatched.ratios()["ipopt_reference_over_nmpc"]
    assert none.value is None and none.steps == {} and "no common step" in format_table(unmatched)


class _Counting:
    """A controller that records its calls (solve with the state, reset) and passes them on."""

    def __init__(self, inner):
        self.inner, self.calls, self.frozen = inner, [], []

    def solve(self, dx, target=None):
        self.calls.append(("solve", tuple(np.round(dx, 12))))
        self.frozen.append(gc.get_freeze_count())
        return self.inner.solve(dx)

    def reset(self):
        self.calls.append(("reset",))
        self.inner.reset()


def test_every_in_process_run_starts_with_an_untimed_step(cases):
    """After a forked peer the parent's pages fault on first write: each run is preceded by one untimed solve."""
    counting = _Counting(cases["kmpc"].controller)
    needed = ("nmpc", "nmpc_rti", "peers.ipopt_reference", "peers.cvxpy_clarabel")  # the agreement and the targets
    only = {
        n: replace(c, controller=counting) if n == "kmpc" else c if n in needed else replace(c, setup_error="not run")
        for n, c in cases.items()
    }
    result = run_benchmark(only, mode="quick")
    dx0 = ("solve", tuple(np.round(np.asarray(cases["kmpc"].dx0, dtype=float), 12)))
    per_run = [dx0, ("reset",)]  # the untimed step, then simulate() resets before the timed steps
    runs = [counting.calls[i : i + STEPS + 2] for i in range(0, len(counting.calls), STEPS + 2)]
    assert len(runs) == 2 and all(r[:2] == per_run and len(r) == STEPS + 2 for r in runs)
    assert all(c[0] == "solve" for r in runs for c in r[2:])
    assert result.as_dict()["kmpc"]["n_solves"] == 2 * STEPS  # the untimed steps are not in the statistics
    # the setup's objects are frozen during the runs (no full collection of them in a step), and thawed after
    assert min(counting.frozen) > 0 and gc.get_freeze_count() == 0
