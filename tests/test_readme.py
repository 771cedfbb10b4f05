"""Every Python block of README.md runs, in order, as one program (a block may use the names of the blocks before it,
as a reader who copies them would), and shows what the README says it shows.

The reference is the README's own text: the number of its Python blocks, and the outcome each example states.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"

FENCE = re.compile(r"^```python\n(.*?)^```$", re.DOTALL | re.MULTILINE)
"""A fenced Python block of Markdown, its body as group 1."""


def python_blocks(text: str) -> list[str]:
    """The bodies of the fenced Python blocks of ``text``, in order."""
    return FENCE.findall(text)


def test_the_block_reader_finds_each_block_and_nothing_else():
    text = "intro\n```python\na = 1\n```\n```sh\nmake\n```\n\n```python\nb = a + 1\nprint(b)\n```\n"
    assert python_blocks(text) == ["a = 1\n", "b = a + 1\nprint(b)\n"]


@pytest.fixture(scope="module")
def readme_program(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The README's Python blocks run in a fresh directory with a scratch DRIFT_ROOT; their names and warnings."""
    blocks = python_blocks(README.read_text(encoding="utf-8"))
    work, root = tmp_path_factory.mktemp("readme_work"), tmp_path_factory.mktemp("readme_root")
    names: dict = {"__name__": "__readme__"}
    with pytest.MonkeyPatch.context() as mp, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mp.setenv("DRIFT_ROOT", str(root))
        mp.setenv("MPLBACKEND", "Agg")
        mp.chdir(work)
        for i, block in enumerate(blocks, 1):
            try:
                exec(compile(block, f"README.md python block {i}", "exec"), names)
            except Exception as exc:  # noqa: BLE001 - any failure of an example is reported with its block
                pytest.fail(f"README.md python block {i} raised {type(exc).__name__}: {exc}\n\n{block}")
    return {"blocks": blocks, "names": names, "work": work, "root": root, "warnings": caught}


def test_the_readme_has_its_examples(readme_program):
    # the own car, its NMPC, the Koopman chain and a plot, the STD plant, a sweep
    assert len(readme_program["blocks"]) == 5


def test_the_own_vehicle_nmpc_uses_the_papers_settings_and_converges(readme_program):
    from drift.scenarios import PAPER_ALPHA, PAPER_HORIZON, PAPER_Q, PAPER_R

    names = readme_program["names"]
    nmpc, run = names["nmpc"].reference, names["run"]
    assert nmpc.N == PAPER_HORIZON and (nmpc.Q == PAPER_Q).all() and (nmpc.R == PAPER_R).all()
    assert run.converged(), run.summary()
    # its terminal level is its own, said to be sampled, not the paper's
    assert nmpc.alpha != PAPER_ALPHA
    said = [str(w.message) for w in readme_program["warnings"] if "sampled estimate" in str(w.message)]
    assert said and f"{nmpc.alpha:.6g}" in said[0]


def test_the_koopman_chain_converges_and_the_plot_is_written(readme_program):
    names = readme_program["names"]
    assert names["kmpc_run"].converged(), names["kmpc_run"].summary()
    assert (readme_program["work"] / "my_run.png").stat().st_size > 0


def test_the_std_plant_example_holds_the_drift(readme_program):
    from drift.studies.independent_plant import hold_verdict

    names = readme_program["names"]
    assert hold_verdict(names["std_run"], names["setup"].drift).held


def test_the_sweep_runs_its_cases_into_the_scratch_cache(readme_program):
    sweep = readme_program["names"]["sweep"]
    assert len(sweep.runs) == len(readme_program["names"]["cases"]) == 6 and sweep.success_rate > 0
    assert any((readme_program["root"] / ".cache" / "sweeps").rglob("*"))
