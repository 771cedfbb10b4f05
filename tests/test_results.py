"""The results file figures/results.json: record, load, get."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from drift.results import figures_dir, get, load_results, project_root, record


def test_record_round_trips_nested_keys(tmp_path):
    path = tmp_path / "results.json"
    record("equilibrium.vx20.x_ref", np.array([-5.142, 0.3004, 20.0]), path)
    record("equilibrium.vx20.kind", "saddle", path)
    record("terminal.controllable", np.bool_(True), path)
    record("dmdc.n_snapshots", np.int64(80), path)
    data = load_results(path)
    assert data == {
        "dmdc": {"n_snapshots": 80},
        "equilibrium": {"vx20": {"kind": "saddle", "x_ref": [-5.142, 0.3004, 20.0]}},
        "terminal": {"controllable": True},
    }
    assert get(data, "equilibrium.vx20.x_ref.1") == 0.3004
    assert isinstance(get(data, "terminal.controllable"), bool)
    assert type(get(data, "dmdc.n_snapshots")) is int


def test_record_returns_the_value_and_replaces_only_its_key(tmp_path):
    path = tmp_path / "results.json"
    record("a.b", 1.0, path)
    record("a.c", 2.0, path)
    assert record("a.b", 3.5, path) == 3.5
    assert load_results(path) == {"a": {"b": 3.5, "c": 2.0}}


def test_file_is_sorted_and_stable(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for key, value in [("z.y", 1.0), ("a.b", [1, 2]), ("m", 0.1 + 0.2)]:
        record(key, value, a)
    for key, value in [("m", 0.1 + 0.2), ("a.b", [1, 2]), ("z.y", 1.0)]:
        record(key, value, b)
    assert a.read_bytes() == b.read_bytes()  # insertion order does not matter
    text = a.read_text()
    assert list(json.loads(text)) == ["a", "m", "z"]
    assert '"m": 0.3' in text  # 12 significant digits: no 0.30000000000000004 noise


@pytest.mark.parametrize("bad", [float("nan"), np.nan, float("inf"), -np.inf, [1.0, np.nan], {"x": np.array([np.inf])}])
def test_record_refuses_non_finite_numbers(tmp_path, bad):
    path = tmp_path / "results.json"
    record("keep", 1.0, path)
    before = path.read_bytes()
    with pytest.raises(ValueError, match="non-finite"):
        record("bad", bad, path)
    assert path.read_bytes() == before  # nothing written


def test_record_refuses_unknown_types(tmp_path):
    with pytest.raises(TypeError, match="object"):
        record("x", object(), tmp_path / "results.json")


def test_record_refuses_to_nest_under_a_leaf(tmp_path):
    path = tmp_path / "results.json"
    record("a", 1.0, path)
    with pytest.raises(ValueError, match="'a' already holds a non-dict"):
        record("a.b", 2.0, path)


def test_get_names_the_missing_part():
    data = {"a": {"b": [1, 2]}}
    with pytest.raises(KeyError, match="missing 'c'"):
        get(data, "a.c")
    assert get(data, "a.b.1") == 2


def test_load_results_of_a_missing_file_is_empty(tmp_path):
    assert load_results(tmp_path / "nothing.json") == {}


def test_default_location_follows_drift_root(_isolated_results):
    # the suite's autouse fixture points DRIFT_ROOT at a temporary directory
    assert project_root() == _isolated_results.resolve()
    record("x", 1.0)
    assert (figures_dir() / "results.json").is_file()
    assert load_results() == {"x": 1.0}


def _record_many(path: str, worker: int, n: int) -> None:
    for i in range(n):
        record(f"w{worker}.k{i}", i, path=Path(path))


def test_concurrent_processes_lose_no_entry(tmp_path):
    """make figures runs notebooks two at a time; each record reads, changes and replaces the whole file."""
    import multiprocessing

    path = tmp_path / "results.json"
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_record_many, args=(str(path), w, 40)) for w in range(4)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
    assert [p.exitcode for p in procs] == [0, 0, 0, 0]
    data = load_results(path)
    assert {w: sorted(data[f"w{w}"].values()) for w in range(4)} == {w: list(range(40)) for w in range(4)}


def test_jsonable_keeps_floats_exact_and_writes_dataclasses_on_request():
    import dataclasses

    from drift.results import jsonable

    @dataclasses.dataclass(frozen=True)
    class Spec:
        name: str
        gain: tuple
        note: str = dataclasses.field(default="", compare=False)

    value = {"x": 0.1 + 0.2, 1: (np.float32(0.5), np.int64(2), np.bool_(False)), "a": np.eye(2)}
    assert jsonable(value) == {"x": 0.3, "1": [0.5, 2, False], "a": [[1.0, 0.0], [0.0, 1.0]]}
    assert jsonable(value, digits=None)["x"] == 0.1 + 0.2  # exact: a cache key tells 0.30000000000000004 from 0.3
    assert jsonable(np.float64(1 / 3), digits=4) == 0.3333
    spec = Spec("lqr", (1.0, 2.5), note="not an input")
    assert jsonable(spec, dataclass_fields=True) == {"__type__": "Spec", "name": "lqr", "gain": [1.0, 2.5]}
    with pytest.raises(TypeError, match="Spec"):
        jsonable(spec)
    with pytest.raises(ValueError, match="non-finite"):
        jsonable([np.nan], digits=None)
