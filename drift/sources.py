"""The drift modules' source files and the imports between them, read from the source with ``ast``.

An import of module ``m`` is any ``import`` or ``from ... import`` of a drift module in the source of ``m``, inside
functions too, relative imports resolved, and a controller factory string ``"drift.x.y:function"`` (of a
:class:`drift.scenarios.ControllerSpec`), which imports ``drift.x.y``.  Reading the source, not ``sys.modules``, makes
the answer independent of what a process has imported. ``root`` is the package directory (default :func:`package_dir`).
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterable
from pathlib import Path

__all__ = ["package_dir", "module_files", "imports", "import_closure"]

_FACTORY = re.compile(r"(drift(?:\.\w+)+):\w+")
"""A factory string ``"drift.x.y:function"``; its group 1 is the module."""


def package_dir() -> Path:
    """The absolute directory of the ``drift`` package (holding ``__init__.py``)."""
    return Path(__file__).resolve().parent


def module_files(root: Path | None = None) -> dict[str, Path]:
    """Dotted name -> source file of every module of the package, sorted by file (``"drift.control"`` for
    ``drift/control/__init__.py``).

    Parameters
    ----------
    root : Path, optional
    """
    root = package_dir() if root is None else Path(root)
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = ("drift", *path.relative_to(root).with_suffix("").parts)
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _module_file(name: str, root: Path | None = None) -> Path | None:
    """``<name>.py`` or ``<name>/__init__.py`` of the dotted drift module ``name`` under ``root``, or None."""
    parts = name.split(".")
    if parts[0] != "drift":
        return None
    base = (package_dir() if root is None else Path(root)).joinpath(*parts[1:])
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def imports(name: str, root: Path | None = None) -> set[str]:
    """The dotted names of the drift modules that module ``name`` imports (module docstring), as the source names
    them (a name may have no module).

    ``from X import a, b`` imports ``X.a``, ``X.b`` where all of them are modules, else ``X`` and those that are;
    ``import X.Y`` imports ``X.Y``.  Neither the packages above an imported module (:func:`import_closure` adds
    them) nor the module itself are added. ValueError if ``name`` is not a module of the package.

    Parameters
    ----------
    name : str, the dotted name of a drift module
    root : Path, optional
    """
    path = _module_file(name, root)
    if path is None:
        raise ValueError(f"{name!r} is not a module of drift (under {package_dir() if root is None else root})")
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if base.split(".")[0] != "drift":
                continue
            subs = [f"{base}.{a.name}" for a in node.names if _module_file(f"{base}.{a.name}", root) is not None]
            found.update(subs)
            if len(subs) < len(node.names):
                found.add(base)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "drift")
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            factory = _FACTORY.fullmatch(node.value)
            if factory:
                found.add(factory.group(1))
    found.discard(name)
    return found


def import_closure(roots: Iterable[str], root: Path | None = None, exclude: tuple[str, ...] = ()) -> dict[str, Path]:
    """Dotted name -> source file of every module that importing ``roots`` may run: the roots, what they import,
    transitively, and the packages above each of them (whose ``__init__`` runs first).

    Parameters
    ----------
    roots : iterable of str, the dotted names of the root modules
    root : Path, optional
    exclude : tuple of str
        Prefixes of dotted names left out, and not followed.  Default: none.
    """

    def with_packages(names: Iterable[str]) -> list[str]:  # importing a module runs each package's __init__ above it
        out = []
        for name in names:
            parts = name.split(".")
            out.extend([name, *(".".join(parts[:i]) for i in range(1, len(parts)))])
        return out

    seen: dict[str, Path] = {}
    todo = with_packages(roots)
    while todo:
        name = todo.pop()
        if name in seen or name.startswith(exclude):
            continue
        path = _module_file(name, root)
        if path is None:
            continue
        seen[name] = path
        todo.extend(with_packages(imports(name, root)))
    return seen
