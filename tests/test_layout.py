"""The package's architecture: subpackages by role, imports that run one way, matplotlib only in drift.plots.

The import graph is the library's (:mod:`drift.sources`): read from the source with ``ast``, imports inside
functions included, relative imports resolved, and a factory string ``"drift.x.y:function"`` (a
``ControllerSpec``'s, imported with importlib) counted as an import of ``drift.x.y``; so the checks do not
depend on what a test happens to have imported.  The layers, from the bottom:

0. ``drift.errors``, ``drift.results``, ``drift.sources``, ``drift.arguments``
1. ``drift.vehicle``
2. ``drift.control``
3. ``drift.realtime``, ``drift.proof``
4. ``drift.simulation``, ``drift.koopman``
5. ``drift.plants``
6. ``drift.scenarios``
7. ``drift.studies``, ``drift.bench``, ``drift.report``
8. ``drift.plots``
9. ``drift`` (the package itself) and ``drift.cli`` (the ``simulate`` command, which draws)
10. ``drift.__main__`` (dispatches the commands)

A module may import its own unit (a subpackage or a top-level module) and any
unit of a lower layer; two different units of the same layer do not import
each other.
"""

from __future__ import annotations

import ast
import subprocess
import sys

import pytest

import drift
from drift.sources import imports, module_files, package_dir

PACKAGE = package_dir()

LAYERS = {
    "errors": 0,
    "results": 0,
    "sources": 0,
    "arguments": 0,
    "reprs": 0,
    "vehicle": 1,
    "control": 2,
    "realtime": 3,
    "proof": 3,
    "simulation": 4,
    "koopman": 4,
    "plants": 5,
    "scenarios": 6,
    "studies": 7,
    "bench": 7,
    "report": 7,
    "plots": 8,
    "": 9,
    "cli": 9,
    "__main__": 10,
}
"""Unit (second part of a dotted name; "" for the package itself) -> layer."""

MODULES = module_files()
"""Dotted name -> source file of every module of the package."""


def import_graph(root=None) -> dict[str, set[str]]:
    """Module -> the drift modules it imports (:func:`drift.sources.imports`) of the package under ``root``."""
    modules = module_files(root)
    graph = {name: imports(name, root) for name in modules}
    unknown = {name: sorted(found - set(modules)) for name, found in graph.items() if found - set(modules)}
    assert not unknown, f"imports of modules that do not exist: {unknown}"
    return graph


GRAPH = import_graph()


def _unit(name: str) -> str:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_every_unit_has_a_layer():
    assert {_unit(n) for n in MODULES} <= set(LAYERS), sorted({_unit(n) for n in MODULES} - set(LAYERS))


def upward_imports(graph: dict[str, set[str]], name: str) -> list[str]:
    """The imports of ``name`` in ``graph`` that go to another unit of the same or a higher layer."""
    unit, layer = _unit(name), LAYERS[_unit(name)]
    return sorted(m for m in graph[name] if _unit(m) != unit and LAYERS[_unit(m)] >= layer)


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """An import cycle of ``graph`` (its modules in order, the first repeated at the end), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt) :] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


@pytest.mark.parametrize("name", sorted(MODULES))
def test_imports_run_one_way(name):
    bad = upward_imports(GRAPH, name)
    assert not bad, f"{name} (layer {LAYERS[_unit(name)]}) imports {bad}"


def test_no_import_cycle():
    cycle = find_cycle(GRAPH)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_checker_sees_a_cycle_and_an_upward_import():
    # the checks must be able to fail: a synthetic graph with both faults, and one without
    graph = {
        "drift.vehicle.a": {"drift.control.b"},
        "drift.control.b": {"drift.vehicle.c"},
        "drift.vehicle.c": {"drift.vehicle.a"},
    }
    assert upward_imports(graph, "drift.vehicle.a") == ["drift.control.b"]
    assert upward_imports(graph, "drift.control.b") == []
    cycle = find_cycle(graph)
    assert cycle[0] == cycle[-1] and set(cycle) == set(graph) and len(cycle) == 4
    assert find_cycle({"drift.vehicle.a": {"drift.vehicle.c"}, "drift.vehicle.c": set()}) is None
    # two units of the same layer may not import each other
    assert upward_imports({"drift.koopman.x": {"drift.simulation"}}, "drift.koopman.x") == ["drift.simulation"]


def test_a_dynamic_import_to_a_higher_layer_fails(tmp_path):
    """A factory string "drift.x.y:function" (a ControllerSpec's, imported with importlib) is an import of drift.x.y:
    in a synthetic package, one in drift.vehicle naming a factory of drift.plots is an upward import."""
    for path, text in {
        "__init__.py": "",
        "vehicle/__init__.py": "",
        "vehicle/a.py": '"""Names "drift.plots.fig:make" in its docstring, which is no import."""\n'
        'SPEC = ("fig", "drift.plots.fig:make")\n',
        "vehicle/b.py": '"""Plain."""\n\nNAME = "drift.plots.fig:make, drift.plots.fig"\n',
        "plots/__init__.py": "",
        "plots/fig.py": 'def make():\n    return "drift.vehicle.b:nothing"\n',
    }.items():
        (tmp_path / path).parent.mkdir(exist_ok=True)
        (tmp_path / path).write_text(text)
    graph = import_graph(tmp_path)
    assert graph["drift.vehicle.a"] == {"drift.plots.fig"}
    assert upward_imports(graph, "drift.vehicle.a") == ["drift.plots.fig"]
    assert graph["drift.vehicle.b"] == set()  # a string that is not exactly a factory names no module
    assert graph["drift.plots.fig"] == {"drift.vehicle.b"} and upward_imports(graph, "drift.plots.fig") == []


@pytest.mark.parametrize("name", sorted(n for n in MODULES if _unit(n) != "plots"))
def test_only_plots_import_matplotlib(name):
    tree = ast.parse(MODULES[name].read_text())
    for node in ast.walk(tree):
        names = (
            [a.name for a in node.names]
            if isinstance(node, ast.Import)
            else [node.module or ""]
            if isinstance(node, ast.ImportFrom) and not node.level
            else []
        )
        assert not any(n.split(".")[0] == "matplotlib" for n in names), f"{name} imports matplotlib"


def test_importing_drift_loads_no_matplotlib():
    code = (
        "import sys, drift, drift.vehicle, drift.control, drift.realtime, drift.proof, drift.koopman, "
        "drift.simulation, drift.plants, drift.scenarios, drift.studies, drift.bench, drift.report; "
        "print(sorted(m for m in ('matplotlib', 'control', 'cvxpy', 'do_mpc') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"  # matplotlib never; python-control, cvxpy and do-mpc only when used


def test_the_tree_shows_the_architecture():
    top = [p.stem for p in PACKAGE.glob("*.py")]
    subpackages = [p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()]
    assert len(subpackages) >= 4 and len(top) <= 12, (subpackages, top)


def test_entry_points_stay_at_the_top():
    for name in (
        "VehicleParams",
        "PAPER_PARAMS",
        "VehicleModel",
        "DomainError",
        "Equilibrium",
        "find_equilibria",
        "find_equilibrium",
        "TransformedSystem",
        "ControlResult",
        "ClosedLoopResult",
        "simulate",
    ):
        assert name in drift.__all__ and hasattr(drift, name)


@pytest.mark.parametrize("package", sorted(n for n, p in MODULES.items() if p.name == "__init__.py" and n != "drift"))
def test_subpackages_export_by_name(package):
    """A subpackage's ``__init__`` exports the entry points a user calls, each imported by name (no ``*``)."""
    tree = ast.parse(MODULES[package].read_text())
    stars = [n for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and any(a.name == "*" for a in n.names)]
    assert not stars, f"{package} re-exports with *"
    module = __import__(package, fromlist=["__all__"])
    exported = set(module.__all__)
    imported = {a.asname or a.name for n in tree.body if isinstance(n, ast.ImportFrom) for a in n.names}
    assert exported == imported, (sorted(exported - imported), sorted(imported - exported))


def test_every_module_declares_its_public_names():
    def declares_all(tree: ast.Module) -> bool:
        targets = [t for n in tree.body if isinstance(n, ast.Assign) for t in n.targets]
        targets += [n.target for n in tree.body if isinstance(n, ast.AnnAssign)]
        return any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets)

    missing = [name for name, path in MODULES.items() if not declares_all(ast.parse(path.read_text()))]
    assert not missing, f"modules without __all__: {missing}"
