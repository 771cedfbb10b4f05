"""``python -m drift simulate`` (drift.cli) refuses what is not physical before it simulates; the argument types of
the command lines (drift.arguments).

Every bad invocation must exit with status 2, name the bad value, and never reach the closed loop: the
simulation is replaced by one that fails the test if it is called, and the call must return within a second
(the imports are made once, beforehand).
"""

from __future__ import annotations

import argparse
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
