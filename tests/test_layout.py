"""The package's architecture: subpackages by role, imports that run one way, matplotlib only in drift.plots.

The import graph is read from the source with ``ast`` (imports inside
functions included, relative imports resolved), so the checks do not depend on
what a test happens to have imported.  The layers, from the bottom:

0. ``drift.errors``, ``drift.results``
1. ``drift.vehicle``
2. ``drift.control``
3. ``drift.simulation``, ``drift.koopman``
4. ``drift.scenarios``
5. ``drift.studies``, ``drift.bench``, ``drift.report``
6. ``drift.plots``
7. ``drift`` (the package itself) and ``drift.cli`` (the ``simulate`` command, which draws)
8. ``drift.__main__`` (dispatches the commands)

A module may import its own unit (a subpackage or a top-level module) and any
unit of a lower layer; two different units of the same layer do not import
each other.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import drift

PACKAGE = Path(drift.__file__).resolve().parent

LAYERS = {
    "errors": 0,
    "results": 0,
    "vehicle": 1,
    "control": 2,
    "simulation": 3,
    "koopman": 3,
    "scenarios": 4,
    "plants": 4,
    "studies": 5,
    "bench": 5,
    "report": 5,
    "plots": 6,
    "": 7,
    "cli": 7,
    "__main__": 8,
}
"""Unit (second part of a dotted name; "" for the package itself) -> layer."""


def _modules() -> dict[str, Path]:
    """Dotted name -> source file of every module of the package."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """The drift modules that module ``name`` imports (exact modules, relative imports resolved)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                parts = parts[: len(parts) - node.level + 1]
                base = ".".join(parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if base.split(".")[0] != "drift":
                continue
            subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in MODULES]
            if subs and len(subs) == len(node.names):
                found.update(subs)  # "from . import x": the submodules only
            else:
                found.add(base)
                found.update(subs)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "drift")
    unknown = found - set(MODULES)
    assert not unknown, f"{name} imports modules that do not exist: {sorted(unknown)}"
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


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
        "import sys, drift, drift.vehicle, drift.control, drift.koopman, drift.simulation, drift.scenarios, "
        "drift.studies, drift.bench, drift.report; "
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
def test_subpackages_reexport_by_name(package):
    tree = ast.parse(MODULES[package].read_text())
    stars = [n for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and any(a.name == "*" for a in n.names)]
    assert not stars, f"{package} re-exports with *"
    module = __import__(package, fromlist=["__all__"])
    exported = set(module.__all__)
    imported = {a.asname or a.name for n in tree.body if isinstance(n, ast.ImportFrom) for a in n.names}
    assert exported == imported, (sorted(exported - imported), sorted(imported - exported))
    for sub in (m for m in MODULES if m.startswith(package + ".") and m.count(".") == package.count(".") + 1):
        if sub.rpartition(".")[2].startswith("_") or MODULES[sub].name == "__init__.py":
            continue
        public = set(getattr(__import__(sub, fromlist=["__all__"]), "__all__", ()))
        assert public <= exported or sub.endswith(".__main__"), (
            f"{package} does not re-export {sorted(public - exported)}"
        )
