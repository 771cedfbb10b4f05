"""drift.scenarios composes every controller: the studies, the bench and the CLI build none, one default per problem."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import numpy as np
import pytest

import drift
from drift.control.nmpc import NMPC
from drift.koopman.daqp_mpc import DaqpKoopmanMPC
from drift.realtime import problem1_controller
from drift.realtime.problem1 import PROBLEM1_SOLVERS
from drift.realtime.rti import RTINMPC
from drift.realtime.sqp import SQPNMPC, SQPSettings
from drift.scenarios import (
    KMPC_SPEC,
    LQR_SPEC,
    NMPC_DX0,
    NMPC_REFERENCE,
    NMPC_SPEC,
    dependable_nmpc,
    paper_nmpc,
    reference_system,
    same_problem,
)
from drift.simulation import simulate

PACKAGE = Path(drift.__file__).resolve().parent

CONSTRUCTORS = frozenset(
    {
        "NMPC",
        "SQPNMPC",
        "RTINMPC",
        "KoopmanMPC",
        "DaqpKoopmanMPC",
        "LinearFeedback",
        "ZeroController",
        "OffsetFreeMPC",
        "problem1_controller",
        "koopman_offset_free",
    }
)
"""Names whose call builds a controller: the classes (and their alternative constructors) and the composers below
drift.scenarios."""

DESIGN_METHODS = frozenset({"controller"})
"""Methods whose call builds a controller (``KoopmanDesign.controller``)."""


def constructor_calls(source: str, filename: str = "<string>") -> list[str]:
    """The calls in ``source`` that build a controller themselves, as ``"file:line: callee("``.

    A name imported under another name (``from ... import NMPC as N``) is followed.
    """
    tree = ast.parse(source, filename=filename)
    names = set(CONSTRUCTORS)
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            names.update(a.asname for a in node.names if a.name in CONSTRUCTORS and a.asname)
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        builds = (
            (isinstance(f, ast.Name) and f.id in names)
            or (isinstance(f, ast.Attribute) and (f.attr in names or f.attr in DESIGN_METHODS))
            or (isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and f.value.id in names)
        )
        if builds:
            found.append(f"{filename}:{node.lineno}: {ast.unparse(f)}(")
    return found


ASKERS = sorted(
    [*(PACKAGE / "studies").rglob("*.py"), *(PACKAGE / "bench").rglob("*.py"), PACKAGE / "cli.py"],
)
"""The modules that ask drift.scenarios for their controllers."""


@pytest.mark.parametrize("path", ASKERS, ids=lambda p: str(p.relative_to(PACKAGE.parent)))
def test_studies_bench_and_cli_build_no_controller(path):
    assert constructor_calls(path.read_text(), str(path.relative_to(PACKAGE.parent))) == []


def test_the_check_sees_a_constructor_call():
    source = (
        "from drift.control.nmpc import NMPC as Fast\n"
        "from drift.scenarios import paper_nmpc\n"
        "a = paper_nmpc(solver='ipopt')\n"  # asked by name: fine
        "b = Fast(system, Q, R, 15)\n"
        "c = design.controller(solver='daqp')\n"
        "d = OffsetFreeMPC.from_system(system, a)\n"
        "e = drift.realtime.problem1_controller(a, 'rti')\n"
        "f = isinstance(a, RTINMPC)\n"  # naming a class is not building one
    )
    assert constructor_calls(source, "x.py") == [
        "x.py:4: Fast(",
        "x.py:5: design.controller(",
        "x.py:6: OffsetFreeMPC.from_system(",
        "x.py:7: drift.realtime.problem1_controller(",
    ]


def test_the_specs_name_factories_of_scenarios():
    for spec in (NMPC_SPEC, KMPC_SPEC, LQR_SPEC):
        module, _, function = spec.factory.partition(":")
        assert module == "drift.scenarios.specs"
        assert callable(getattr(importlib.import_module(module), function))


def test_one_default_solver_per_problem():
    sqp = paper_nmpc()
    assert isinstance(sqp, SQPNMPC)
    assert isinstance(dependable_nmpc("paper"), SQPNMPC)
    assert isinstance(problem1_controller(sqp.reference), SQPNMPC)
    from drift.scenarios import paper_kmpc, paper_koopman_design

    design = paper_koopman_design()
    assert isinstance(paper_kmpc(design), DaqpKoopmanMPC)
    assert isinstance(design.controller(), DaqpKoopmanMPC)


def test_problem1_solver_vocabulary_includes_the_rti():
    assert PROBLEM1_SOLVERS == ("ipopt", "sqp", "rti")
    reference = paper_nmpc(solver="ipopt")
    assert isinstance(reference, NMPC) and problem1_controller(reference, "ipopt") is reference
    shift = problem1_controller(reference, "rti", SQPSettings(max_iter=7), preparation="shift")
    assert isinstance(shift, RTINMPC) and shift.reference is reference
    assert shift.preparation == "shift" and shift.settings == SQPSettings(max_iter=7)
    with pytest.raises(ValueError, match=r"solver must be one of \('ipopt', 'sqp', 'rti'\), got 'SQP_RTI'"):
        paper_nmpc(solver="SQP_RTI")
    with pytest.raises(ValueError, match="preparation must be one of"):
        paper_nmpc(solver="rti", preparation="none")
    assert isinstance(dependable_nmpc("paper", solver="rti"), RTINMPC)


def test_same_problem_shares_the_reference_and_the_settings():
    settings = SQPSettings(max_iter=9)
    sqp = paper_nmpc(sqp=settings)
    rti = same_problem(sqp, "rti")
    assert isinstance(rti, RTINMPC) and rti.reference is sqp.reference and rti.settings == settings
    classic = same_problem(rti, "rti", preparation="shift")
    assert classic.reference is sqp.reference and classic.preparation == "shift" and classic.settings == settings
    assert same_problem(rti, "ipopt") is sqp.reference
    assert same_problem(sqp.reference, "sqp").settings == SQPSettings()


def test_paper_nmpc_with_the_rti_answers_every_step():
    # half the paper's Delta x_0: from Delta x_0 itself the paper's hard Problem 1 has no solution (notebook 04)
    system = reference_system(NMPC_REFERENCE)
    ctrl = paper_nmpc(system, solver="rti")
    assert isinstance(ctrl, RTINMPC)
    run = simulate(system, ctrl, 0.5 * NMPC_DX0, 40)
    assert not run.terminated and len(run.du) == 40
    assert run.step_success.all() and run.reference_fallbacks == 0
    assert all(s.startswith("rti:") for s in run.status)
    assert np.abs(run.dx[-1]).max() < np.abs(run.dx[0]).max()


# ------------------------------------------------------------------ the terminal level of another system
@pytest.fixture(scope="module")
def other_system():
    """The NMPC of Section 4.1 around the Koopman-MPC's reference (43): a system other than the paper's (36)."""
    from drift.scenarios import KOOPMAN_REFERENCE

    return reference_system(KOOPMAN_REFERENCE)


def test_the_papers_reference_is_told_by_content(other_system):
    import dataclasses

    from drift.scenarios.paper import is_paper_reference
    from drift.vehicle.equilibria import find_equilibrium
    from drift.vehicle.model import VehicleModel
    from drift.vehicle.transformed import TransformedSystem

    model = VehicleModel()
    fresh = TransformedSystem.from_equilibrium(model, find_equilibrium(model, *NMPC_REFERENCE))
    assert fresh is not reference_system(NMPC_REFERENCE) and is_paper_reference(fresh)
    assert not is_paper_reference(other_system)
    assert not is_paper_reference(dataclasses.replace(fresh, Ts=0.02))
    assert not is_paper_reference(dataclasses.replace(fresh, discretization="euler"))
    assert not is_paper_reference(dataclasses.replace(fresh, model=VehicleModel(rear_limit="none")))


def test_paper_nmpc_for_another_system_warns_and_runs_at_its_sampled_level(other_system, monkeypatch):
    import drift.scenarios.paper as paper
    from drift.control.terminal import lqr_terminal
    from drift.proof import estimate_alpha, prediction_system
    from drift.scenarios import PAPER_ALPHA, PAPER_KAPPA, PAPER_Q, PAPER_R

    with pytest.warns(UserWarning, match="sampled estimate.*not a proof.*proved_alpha"):
        nmpc = paper_nmpc(other_system, solver="ipopt")
    # the independent value: the estimate on the map this NMPC predicts with, from the public pieces
    ti = lqr_terminal(*other_system.linearize(), PAPER_Q, PAPER_R, PAPER_KAPPA)
    expected = estimate_alpha(prediction_system(nmpc), ti).alpha
    assert nmpc.alpha == expected != PAPER_ALPHA
    assert nmpc.solve(np.array([0.1, 0.01, 0.1])).success
    # once per process: a second NMPC (a sweep's next run) reuses the level
    monkeypatch.setattr(paper, "estimate_alpha", None)  # calling it again would raise
    with pytest.warns(UserWarning, match="sampled estimate"):
        again = paper_nmpc(other_system, solver="ipopt", horizon=10)
    assert again.alpha == expected


def test_the_papers_reference_and_an_explicit_alpha_do_not_warn(other_system):
    import warnings

    from drift.scenarios import PAPER_ALPHA
    from drift.scenarios.specs import nmpc_controller

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any warning fails the test
        assert paper_nmpc(solver="ipopt").alpha == PAPER_ALPHA
        assert paper_nmpc(reference_system(NMPC_REFERENCE), solver="ipopt").alpha == PAPER_ALPHA
        assert nmpc_controller(reference_system(NMPC_REFERENCE), solver="ipopt").alpha == PAPER_ALPHA
        assert paper_nmpc(other_system, alpha=100.0, solver="ipopt").alpha == 100.0
        assert dependable_nmpc("paper", other_system, "ipopt", alpha=PAPER_ALPHA).alpha == PAPER_ALPHA
        assert paper_nmpc(other_system, terminal=False, solver="ipopt").alpha is None


def test_independent_setup_shows_its_stages_and_its_proof_when_forced(monkeypatch, capsys):
    # (silenced as the proof is, tests/test_certificate.py: the same bar)
    import drift.scenarios.fitted as fitted

    monkeypatch.setattr(fitted, "_SETUP", {})  # as in a fresh process
    setup = fitted.independent_setup(progress=True)
    out, err = capsys.readouterr()
    assert out == "" and "fitted car" in err and "proof" in err and setup.certificate.proved
    assert fitted.independent_setup(progress=True) is setup  # once per process: no work, no bar
    assert capsys.readouterr() == ("", "")
