"""``python -m drift simulate`` (drift.cli) refuses what is not physical before it simulates, and says whether the loop
settled, in words, in its JSON and in its exit status; the argument types of the command lines (drift.arguments).

Every bad invocation must exit with status 2, name the bad value, and never reach the closed loop: the
simulation is replaced by one that fails the test if it is called, and the call must return within a second
(the imports are made once, beforehand). The verdicts are checked against the printed states, judged here.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import pytest

import drift.cli as cli
import drift.studies.dependable as dependable
from drift.arguments import bounded
from drift.cli import MAX_STEPS, MU_MAX, simulate_main
from drift.vehicle.params import PAPER_PARAMS


class Reached(Exception):
    """The closed loop was reached: every check passed."""


@pytest.fixture(scope="module", autouse=True)
def _warm_imports():
    # the first parse imports matplotlib (for --plot) and builds the reference systems; time the checks alone
    import drift.plots.style  # noqa: F401

    for controller in dependable.CONTROLLERS:
        dependable.scenario_system(controller)


@pytest.fixture()
def no_simulation(monkeypatch):
    def fail(*args, **kwargs):
        raise AssertionError("the closed loop ran although an argument is bad")

    monkeypatch.setattr(dependable, "simulate", fail)


def _refused(argv: list[str], capsys) -> str:
    """Run the command line with ``argv``; assert exit status 2 within a second; return what it printed on stderr."""
    t0 = time.perf_counter()
    with pytest.raises(SystemExit) as exc:
        simulate_main(argv)
    elapsed = time.perf_counter() - t0
    assert exc.value.code == 2
    assert elapsed < 1.0, f"{argv}: {elapsed:.2f} s"
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize(
    "option, value, words",
    [
        ("--dC", "-100", ["[-0.37, 0.35]", "C_x + dC >= 0"]),  # an OverflowError once
        ("--dC", "-5", ["[-0.37, 0.35]"]),  # a negative drag coefficient once
        ("--dC", "-1e9", ["[-0.37, 0.35]"]),
        ("--dC", "0.36", ["C_y + dC <= 0"]),  # the lateral air force would push along the drift
        ("--dC", "inf", ["finite"]),
        ("--mu", "1e6", [f"(0, {MU_MAX:g}]"]),  # zero steps and exit status 0 once
        ("--mu", "0", ["(0, 2]"]),
        ("--mu", "-0.2", ["(0, 2]"]),
        ("--mu", "nan", ["finite"]),
        ("--steps", "10000000", [f"[1, {MAX_STEPS}]"]),  # accepted with no bound once
        ("--steps", "0", [f"[1, {MAX_STEPS}]"]),
        ("--steps", "1.5", ["an integer"]),
    ],
)
def test_a_number_out_of_its_bounds_exits_2_naming_it(option, value, words, no_simulation, capsys):
    err = _refused(["--controller", "lqr", f"{option}={value}"], capsys)
    assert f"argument {option}: " in err and f"got {value!r}" in err
    for word in words:
        assert word in err


@pytest.mark.parametrize(
    "dx0, words",
    [
        (["50", "0", "0"], ["[50. ", "dv_y = 50 not in"]),  # outside Delta X (17b)
        (["0", "0", "-20"], ["DVX = -20", "v_x = 0 m/s"]),  # on the border of X, where (3) divides by zero
        (["nan", "0", "0"], ["finite", "'nan'"]),
    ],
)
def test_an_initial_deviation_outside_the_model_exits_2_naming_it(dx0, words, no_simulation, capsys):
    err = _refused(["--controller", "lqr", "--dx0", *dx0], capsys)
    for word in words:
        assert word in err


def test_a_plot_file_that_cannot_be_written_exits_2_before_the_run(tmp_path, no_simulation, capsys):
    err = _refused(["--controller", "lqr", "--plot", str(tmp_path / "x.xyz")], capsys)
    assert "x.xyz" in err and "'png'" in err and "'pdf'" in err and "'svg'" in err
    assert "x.xyz" not in [p.name for p in tmp_path.iterdir()]
    err = _refused(["--controller", "lqr", "--plot", str(tmp_path / "missing" / "x.png")], capsys)
    assert f"{str(tmp_path / 'missing')!r} is no directory" in err
    (tmp_path / "file").write_text("")
    err = _refused(["--controller", "lqr", "--plot", str(tmp_path / "file" / "x.png")], capsys)
    assert "file" in err and "is no directory" in err
    (tmp_path / "d.png").mkdir()
    err = _refused(["--controller", "lqr", "--plot", str(tmp_path / "d.png")], capsys)
    assert "d.png" in err and "it is a directory" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.png", "file"]  # the probe left nothing behind


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc takes no new file, even for root, on Linux")
def test_an_unwritable_plot_directory_exits_2_before_the_run(no_simulation, capsys):
    err = _refused(["--controller", "lqr", "--plot", "/proc/drift_states.png"], capsys)
    assert "'/proc/drift_states.png'" in err and "the directory '/proc' is not writable" in err


@pytest.mark.parametrize(
    "extra",
    [
        ["--dC", str(-PAPER_PARAMS.C_x)],
        ["--dC", str(-PAPER_PARAMS.C_y)],
        ["--mu", str(MU_MAX)],
        ["--mu", "1e-3"],
        ["--steps", str(MAX_STEPS)],
        ["--dx0", "0", "0", "-19.9"],
        ["--plot", "states.svg"],
    ],
)
def test_values_on_the_bounds_reach_the_simulation(extra, tmp_path, monkeypatch):
    def reached(*args, **kwargs):
        raise Reached

    monkeypatch.setattr(dependable, "simulate", reached)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(Reached):
        simulate_main(["--controller", "lqr", *extra])
    assert list(tmp_path.iterdir()) == []  # the writable probe of --plot left no file


def test_help_states_the_bounds(capsys):
    with pytest.raises(SystemExit) as exc:
        simulate_main(["--help"])
    assert exc.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert f"1 to {MAX_STEPS}" in out and f"in (0, {MU_MAX:g}]" in out and "in [-0.37, 0.35]" in out


def test_bounded_parses_and_names_the_value():
    assert bounded()("-1e3") == -1000.0
    assert bounded(0.0, 2.0, low_open=True)("2") == 2.0
    steps = bounded(1, 10, integer=True)
    assert steps("10") == 10 and isinstance(steps("3"), int)
    cases = [
        (bounded(), "1e999", "expected a finite number, got '1e999'"),
        (bounded(), "x", "expected a finite number, got 'x'"),
        (
            bounded(0.0, 2.0, low_open=True, why="friction"),
            "0",
            "expected a finite number in (0, 2] (friction), got '0'",
        ),
        (bounded(1, integer=True), "0", "expected an integer >= 1, got '0'"),
        (bounded(0.0, low_open=True), "-0.0", "expected a finite number > 0, got '-0.0'"),
        (bounded(high=3.0), "3.5", "expected a finite number <= 3, got '3.5'"),
        (steps, "2.0", "expected an integer in [1, 10], got '2.0'"),
    ]
    for parse, text, message in cases:
        with pytest.raises(argparse.ArgumentTypeError) as exc:
            parse(text)
        assert str(exc.value) == message
    with pytest.raises(ValueError, match="low must be <= high"):
        bounded(2.0, 1.0)


def test_the_bench_command_line_refuses_with_the_same_types(capsys):
    from drift.bench.cli import main

    for option in ("--steps", "--repeats"):
        with pytest.raises(SystemExit) as exc:
            main([option, "0"])
        assert exc.value.code == 2
        assert f"argument {option}: expected an integer >= 1, got '0'" in capsys.readouterr().err


def test_the_command_lines_parse_numbers_in_one_place():
    root = Path(__file__).resolve().parents[1] / "drift"
    for path in (root / "cli.py", root / "bench" / "cli.py"):
        text = path.read_text()
        assert "bounded(" in text and "int(text)" not in text and "float(text)" not in text


def test_the_plot_formats_are_matplotlibs():
    from drift.plots.style import figure_formats

    assert set(cli.PLOT_FORMATS) <= set(figure_formats())


def test_the_choices_are_the_librarys():
    # typed in drift.cli so that a bad argument is refused before any solver is imported; the same names
    from drift.scenarios import VARIANTS

    assert cli.CONTROLLERS == dependable.CONTROLLERS and cli.VARIANTS == tuple(VARIANTS)
    assert cli.TOLERANCE == dependable.SETTLE_TOLERANCE and cli.WINDOW == dependable.SETTLE_WINDOW


@pytest.mark.parametrize("refused", [["--mu", "-1"], ["--dC", "-100"], ["--steps", "10000000"], ["--plot", "x.xyz"]])
def test_a_refused_argument_imports_no_solver(refused):
    # a fresh interpreter: refusing a bad value loads no optimizer (SciPy's, cvxpy, DAQP), no solver module and no
    # matplotlib, so that the refusal comes at once
    code = (
        "import sys\n"
        "from drift.cli import simulate_main\n"
        "try:\n"
        f"    simulate_main(['--controller', 'nmpc', *{refused!r}])\n"
        "except SystemExit as exc:\n"
        "    assert exc.code == 2\n"
        "else:\n"
        "    raise AssertionError('not refused')\n"
        "names = ('scipy.optimize', 'cvxpy', 'daqp', 'matplotlib', 'drift.control.nmpc', 'drift.scenarios')\n"
        "print(sorted(m for m in names if m in sys.modules))\n"
    )
    import subprocess

    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stdout + out.stderr


# ------------------------------------------------------------------------------------------------- the verdict
RUNAWAY = ["--controller", "kmpc", "--variant", "offset_free", "--mu", "1.05", "--dC", "0.1", "--disturbance"]
"""The Koopman-MPC's offset-free variant on a plant with more friction and air resistance: v_x runs away."""

SETTLES = ["--controller", "lqr"]
"""The LQR on the nominal plant for 5 s: it settles."""


@pytest.fixture(scope="module")
def runs():
    """The closed loops of the command lines here, each run once (the command line's scenario, memoized)."""
    cache, real = {}, dependable.run_scenario

    def run(*args, **kwargs):
        key = repr((args, sorted(kwargs.items())))
        if key not in cache:
            cache[key] = real(*args, **kwargs)
        return cache[key]

    return run


@pytest.fixture()
def memo(runs, monkeypatch):
    monkeypatch.setattr(dependable, "run_scenario", runs)


def _main(argv: list[str], capsys) -> tuple[int, str]:
    code = simulate_main(argv)
    return code, capsys.readouterr().out


def _judged_here(x: list, controller: str, outputs: str) -> float:
    """max |y - y_ref| / |y_ref| over the last 50 samples of the printed states: the states or beta and gamma."""
    import numpy as np

    x, x_ref = np.array(x[-50:]), dependable.scenario_system(controller).x_ref
    if outputs == "states":
        return float(np.max(np.abs(x - x_ref) / np.abs(x_ref)))
    beta, beta_ref = np.arctan(x[:, 0] / x[:, 2]), np.arctan(x_ref[0] / x_ref[2])
    return float(max(np.max(np.abs(beta / beta_ref - 1)), np.max(np.abs(x[:, 1] / x_ref[1] - 1))))


def test_a_run_that_does_not_settle_says_so_and_exits_1(memo, capsys):
    code, out = _main(RUNAWAY, capsys)
    assert code == cli.EXIT_NOT_SETTLED == 1
    text = " ".join(out.split())
    assert "not settled: the tracked outputs beta, gamma are" in text
    assert "over the last 50 samples (tolerance 5 %)" in text
    assert "kmpc (offset_free variant) on a plant with mu = 1.05" in text and "the disturbance (47)" in text
    for term in ("solver failures", "reference fallbacks", "capped steps", "steps with slack", "clipped steps"):
        assert term in text
    assert "rejected targets" in text and "flagged targets" not in text
    assert "exit status 1: did not settle" in text
    # the same verdict in the JSON, and the error judged here from the printed states
    code, out = _main([*RUNAWAY, "--json"], capsys)
    payload = json.loads(out)
    v = payload["verdict"]
    assert code == v["exit_status"] == 1 and v["settled"] is False
    assert v["judged"] == ["beta", "gamma"] and v["tolerance"] == 0.05 and v["window"] == 50
    assert v["error"] == pytest.approx(_judged_here(payload["x"], "kmpc", "tracked"), rel=1e-9) and v["error"] > 0.05
    for count in ("solver_failures", "reference_fallbacks", "capped_steps", "slack_steps", "clipped_steps"):
        assert v[count] == payload[count]
    assert v["flagged_targets"] == payload["flagged_targets"] > 0 and v["steps"] == 500
    # a tolerance above the error settles it: the verdict follows --tolerance
    code, out = _main([*RUNAWAY, "--tolerance", "0.5", "--json"], capsys)
    assert code == 0 and json.loads(out)["verdict"]["settled"] is True


def test_a_run_that_settles_exits_0_and_says_within_what(memo, capsys):
    code, out = _main(SETTLES, capsys)
    assert code == cli.EXIT_SETTLED == 0
    text = " ".join(out.split())
    assert "settled: the states v_y, gamma, v_x within" in text and "exit status 0: settled" in text
    code, out = _main([*SETTLES, "--json"], capsys)
    payload = json.loads(out)
    v = payload["verdict"]
    assert code == v["exit_status"] == 0 and v["settled"] and v["judged"] == ["vy", "gamma", "vx"]
    assert v["error"] == pytest.approx(_judged_here(payload["x"], "lqr", "states"), rel=1e-9) and v["error"] <= 0.05
    assert v["solver_failures"] == 0 and v["terminated"] == "" and v["reason"] == ""


def test_a_run_too_short_for_the_window_is_not_settled(memo, capsys):
    code, out = _main([*SETTLES, "--steps", "20", "--json"], capsys)
    v = json.loads(out)["verdict"]
    assert code == 1 and not v["settled"] and v["error"] is None and "20 steps" in v["reason"]


def test_exit_status_separates_failures_from_not_settling():
    assert cli.exit_status({"settled": True, "solver_failures": 0}) == 0
    assert cli.exit_status({"settled": True, "solver_failures": 2}) == cli.EXIT_SOLVER_FAILURES == 3
    assert cli.exit_status({"settled": False, "solver_failures": 2}) == 1
    assert cli.EXIT_BAD_ARGUMENT == 2 and set(cli.EXIT_STATUS) == {0, 1, 2, 3}


def test_help_names_the_controllers_shows_every_default_and_explains_the_output(capsys):
    with pytest.raises(SystemExit):
        simulate_main(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "nmpc: the NMPC of Problem 1 (Section 4.1)" in out and "(36)" in out
    assert "kmpc: the Koopman-MPC of Problem 3" in out and "(Section 4.2)" in out and "(43)" in out
    assert "lqr: the LQR state feedback (40)" in out
    parser = cli._parser("drift")
    for action in parser._actions:
        if action.dest in ("help", "controller"):
            continue
        help_text = " ".join((action.help % {"default": action.default}).split())
        assert "(default: " in help_text, action.dest
        if action.default not in (None, False):
            shown = f"{action.default:g}" if isinstance(action.default, float) else str(action.default)
            assert f"(default: {shown}" in help_text, action.dest
        assert help_text in out, action.dest
    assert f"(default: {PAPER_PARAMS.mu:g}, Table 1's)" in out and "(default: 500, 5 s)" in out
    assert "-1.2 0.2 -2 of Section 4.1" in out and "-1 0.2 -2 of Section 4.2" in out
    for term, text in cli.TERMS.items():
        assert f"{term} {' '.join(text.split())}" in out
    for code, text in cli.EXIT_STATUS.items():
        assert f"{code} {text}" in out


def test_the_help_states_the_papers_initial_states_and_disturbance():
    from drift.scenarios import KOOPMAN_DX0, NMPC_DX0, PAPER_DISTURBANCE

    assert list(NMPC_DX0) == [-1.2, 0.2, -2] and list(KOOPMAN_DX0) == [-1, 0.2, -2]
    assert (PAPER_DISTURBANCE.k_start, PAPER_DISTURBANCE.k_end) == (55, 65)


def test_the_plot_names_the_scenario_and_labels_every_line(runs, memo, tmp_path, capsys):
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_rgba

    out = tmp_path / "runaway.png"
    assert simulate_main([*RUNAWAY, "--plot", str(out)]) == 1
    assert out.stat().st_size > 0
    from drift.plots.scenario import figure_scenario

    scenario = runs("kmpc", "offset_free", mu=1.05, dC=0.1, dx0=None, steps=500, disturbance=True)
    fig = figure_scenario(scenario)
    title = fig._suptitle.get_text()
    for part in ("kmpc", "offset_free", r"$\mu$ = 1.05", r"$\Delta C$ = +0.1", "with the disturbance (47)"):
        assert part in title
    assert "not settled" in title and r"$\beta$, $\gamma$" in title and "tolerance 5 %" in title
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    entries = {t.get_text() for lg in legends for t in lg.get_texts()}
    assert {"kmpc (offset_free)", "reference", "input limits U (12a) of the controller"} <= entries
    assert any(e.startswith("plant's friction limits") for e in entries)  # mu = 1.05: the plant's limits lie apart

    def key(line):
        return to_rgba(line.get_color()), str(line.get_linestyle()), line.get_marker()

    labelled = {key(h) for lg in legends for h in lg.legend_handles}
    for ax in fig.axes:
        for line in ax.get_lines():
            assert key(line) in labelled, (ax.get_ylabel(), line.get_label())
    assert not fig.axes[0].spines["top"].get_visible()  # the project's style (drift.plots.style.STYLE)
    plt.close(fig)
    capsys.readouterr()
