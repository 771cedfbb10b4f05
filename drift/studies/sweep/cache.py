"""On-disk cache of closed-loop runs, keyed by a hash of all their inputs.

A sweep run (:mod:`drift.studies.sweep`) is a pure function of its inputs: the
controller specification, the case (plant perturbation, initial state,
disturbance, number of steps, seed), the success criterion and the code that
computes it.  :func:`input_key` hashes a JSON form of these inputs together with
:func:`code_version`, a hash of the source of the ``drift`` modules that a
result can depend on (the sweep and the controller factory's module, with
everything they import); any change of an input or of that code gives a new key, so a stale
entry is never read.  Entries are one ``<key>.npz`` file each (arrays plus a JSON
header), written atomically under ``<root>/.cache/sweeps/`` by default.
"""

from __future__ import annotations

import ast
import dataclasses
import hashlib
import json
import os
import tempfile
from collections.abc import Sequence
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from ...results import project_root

__all__ = [
    "code_modules",
    "code_version",
    "input_key",
    "canonical",
    "RunCache",
    "default_cache_dir",
    "NON_NUMERICAL_PREFIXES",
    "CACHE_FORMAT",
]

NON_NUMERICAL_PREFIXES: tuple[str, ...] = ("drift.results", "drift.report", "drift.plots")
"""``drift`` modules (and packages) that hold file paths, the report or figures only; they never enter
:func:`code_version`."""

CACHE_FORMAT = 5
"""Version of the entry layout and of the key; part of every key (3: dotted module names of the subpackages;
4: applied inputs, reference fallbacks, fallback and status counts; 5: slack steps, tracked criteria)."""


def _module_file(package_dir: Path, name: str) -> Path | None:
    """Source file of the ``drift`` module ``name`` (dotted, e.g. ``"drift.control.nmpc"``), or None."""
    parts = name.split(".")
    if parts[0] != "drift":
        return None
    base = package_dir.joinpath(*parts[1:])
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def _drift_imports(package_dir: Path, name: str, path: Path) -> set[str]:
    """Dotted names of the ``drift`` modules that module ``name`` (file ``path``) imports anywhere.

    Relative imports are resolved against the module's package; ``from X import Y``
    counts ``X`` and, where it is a module, ``X.Y``.  Imports inside functions count too.
    """
    package = name if _is_package(path) else name.rpartition(".")[0]
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")
                if node.level > 1:
                    base_parts = base_parts[: -(node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if base.split(".")[0] != "drift":
                continue
            names.add(base)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if _module_file(package_dir, sub) is not None:
                    names.add(sub)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "drift":
                    names.add(alias.name)
    # importing a module runs the __init__ of every package above it
    for n in list(names):
        parts = n.split(".")
        names.update(".".join(parts[:i]) for i in range(1, len(parts)))
    return names


def _closure(pkg: Path, roots: tuple[str, ...]) -> dict[str, Path]:
    """Every module reachable from ``roots`` by imports (dotted name -> file), non-numerical ones left out."""
    seen: dict[str, Path] = {}
    todo = list(roots)
    for root in roots:  # importing a root runs the __init__ of every package above it
        parts = root.split(".")
        todo.extend(".".join(parts[:i]) for i in range(1, len(parts)))
    while todo:
        name = todo.pop()
        if name in seen or name.startswith(NON_NUMERICAL_PREFIXES):
            continue
        path = _module_file(pkg, name)
        if path is None:
            continue
        seen[name] = path
        todo.extend(_drift_imports(pkg, name, path))
    return seen


@cache
def _code_version_of(package_dir: str, roots: tuple[str, ...], stamp: tuple) -> str:
    seen = _closure(Path(package_dir), roots)
    h = hashlib.sha256()
    for name in sorted(seen):
        h.update(name.encode())
        h.update(seen[name].read_bytes())
    return h.hexdigest()[:16]


def _package_dir() -> Path:
    return Path(__file__).resolve().parents[2]


def code_modules(modules: Sequence[str] = ("drift.studies.sweep.parallel",)) -> list[str]:
    """The ``drift`` modules whose source enters :func:`code_version` of ``modules``.

    Parameters
    ----------
    modules : sequence of str
        Dotted names of the root modules.

    Returns
    -------
    list of str
        Sorted dotted names: the roots and every module they import, transitively,
        without :data:`NON_NUMERICAL_PREFIXES`.
    """
    return sorted(_closure(_package_dir(), tuple(modules)))


def code_version(modules: Sequence[str] = ("drift.studies.sweep.parallel",)) -> str:
    """Hash of the source of ``modules`` and of every ``drift`` module they import, transitively.

    Imports are read from the source (also those inside functions), with
    relative imports resolved, so the hash does not depend on what happens to
    be imported in this process.  Modules under :data:`NON_NUMERICAL_PREFIXES`
    (paths, report, figures) are left out.  An edit of any module a run's
    result can depend on (model, tire, controllers, sweep, ...) changes the hash.

    Parameters
    ----------
    modules : sequence of str
        Dotted names of the root modules, e.g. ``"drift.studies.sweep.parallel"``
        and a controller factory's module.

    Returns
    -------
    str
        16 hex digits.
    """
    package_dir = _package_dir()
    stamp = tuple(
        (str(p.relative_to(package_dir)), p.stat().st_mtime_ns, p.stat().st_size)
        for p in sorted(package_dir.rglob("*.py"))
    )
    return _code_version_of(str(package_dir), tuple(sorted(modules)), stamp)


def canonical(value: Any) -> Any:
    """JSON-ready canonical form of dataclasses, tuples, arrays and numbers (for hashing).

    Parameters
    ----------
    value : Any
        A dataclass instance (its fields with ``compare=True``, plus ``"__type__"``: the class name),
        dict (keys as str, sorted), list, tuple, ndarray, bool, int, float, str or None, nested.

    Returns
    -------
    Any
        Dicts, lists, bools, ints, strings and None; floats become their ``repr``, which round-trips exactly.

    Raises
    ------
    TypeError
        ``value`` holds a value of any other type.
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            "__type__": type(value).__name__,
            **{f.name: canonical(getattr(value, f.name)) for f in dataclasses.fields(value) if f.compare},
        }
    if isinstance(value, dict):
        return {str(k): canonical(v) for k, v in sorted(value.items())}
    if isinstance(value, (list, tuple)):
        return [canonical(v) for v in value]
    if isinstance(value, np.ndarray):
        return canonical(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return repr(float(value))  # repr round-trips a float exactly
    if value is None or isinstance(value, str):
        return value
    raise TypeError(f"cannot hash a value of type {type(value).__name__} into a cache key: {value!r}")


def input_key(
    *parts: Any, version: str | None = None, modules: Sequence[str] = ("drift.studies.sweep.parallel",)
) -> str:
    """Hex SHA-256 of the canonical JSON of ``parts``, the code version and the cache format.

    ``version`` overrides :func:`code_version` of ``modules``.

    Parameters
    ----------
    *parts : Any
        The inputs of the run (e.g. controller specification, case, criterion), hashed in their
        :func:`canonical` form.
    version : str, optional
        Code version to hash; :func:`code_version` of ``modules`` if omitted.
    modules : sequence of str
        Dotted names of the root modules of :func:`code_version`.

    Returns
    -------
    str
        64 hex digits.

    Raises
    ------
    TypeError
        A part holds a value that :func:`canonical` cannot hash.
    """
    payload = {
        "parts": canonical(list(parts)),
        "code": code_version(modules) if version is None else version,
        "format": CACHE_FORMAT,
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def default_cache_dir() -> Path:
    """``<root>/.cache/sweeps`` (gitignored).

    Returns
    -------
    Path
        ``.cache/sweeps`` under :func:`drift.results.project_root`.
    """
    return project_root() / ".cache" / "sweeps"


class RunCache:
    """Directory of cached runs: ``<key>.npz`` holding arrays and a JSON header.

    Parameters
    ----------
    directory : path-like, optional
        Where entries live; :func:`default_cache_dir` if omitted.

    Attributes
    ----------
    directory : Path
        Where entries live.
    hits, misses : int
        Counters of :meth:`load` calls that found / did not find an entry.
    """

    def __init__(self, directory: str | os.PathLike | None = None) -> None:
        self.directory = default_cache_dir() if directory is None else Path(directory)
        self.hits = 0
        self.misses = 0

    def path(self, key: str) -> Path:
        """File of entry ``key``.

        Parameters
        ----------
        key : str
            Lower-case hex digest, e.g. from :func:`input_key`.

        Returns
        -------
        Path
            ``<directory>/<key>.npz`` (it need not exist).

        Raises
        ------
        ValueError
            ``key`` is empty or not lower-case hex.
        """
        if not key or any(c not in "0123456789abcdef" for c in key):
            raise ValueError(f"cache key must be a hex digest, got {key!r}")
        return self.directory / f"{key}.npz"

    def load(self, key: str) -> tuple[dict, dict[str, np.ndarray]] | None:
        """(header, arrays) of entry ``key``, or None if absent or unreadable.

        Counts a hit or a miss.

        Parameters
        ----------
        key : str
            Lower-case hex digest, e.g. from :func:`input_key`.

        Returns
        -------
        (dict, dict str -> ndarray) or None
            The JSON header and the arrays of the entry.

        Raises
        ------
        ValueError
            ``key`` is empty or not lower-case hex.
        """
        path = self.path(key)
        if not path.is_file():
            self.misses += 1
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                header = json.loads(str(data["__header__"]))
                arrays = {k: np.array(data[k]) for k in data.files if k != "__header__"}
        except (OSError, ValueError, KeyError, json.JSONDecodeError):
            self.misses += 1  # a truncated or foreign file is recomputed, then overwritten
            return None
        self.hits += 1
        return header, arrays

    def store(self, key: str, header: dict, arrays: dict[str, np.ndarray]) -> Path:
        """Write entry ``key`` atomically (temporary file, then rename).

        An existing entry ``key`` is replaced; the directory is created if needed.

        Parameters
        ----------
        key : str
            Lower-case hex digest, e.g. from :func:`input_key`.
        header : dict
            JSON-serializable header.
        arrays : dict str -> ndarray
            Arrays of the entry, keyed by name (names other than ``"__header__"``).

        Returns
        -------
        Path
            The file written.

        Raises
        ------
        ValueError
            ``key`` is empty or not lower-case hex.
        TypeError
            ``header`` is not JSON-serializable.
        """
        path = self.path(key)
        self.directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.directory, suffix=".tmp")
        os.close(fd)
        try:
            with open(tmp, "wb") as fh:
                np.savez(fh, __header__=np.array(json.dumps(header, sort_keys=True)), **arrays)
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
        return path

    def clear(self) -> int:
        """Delete every entry; return how many were removed.

        Returns
        -------
        int
            Number of ``*.npz`` files deleted (0 if the directory does not exist).
        """
        n = 0
        if self.directory.is_dir():
            for path in self.directory.glob("*.npz"):
                path.unlink()
                n += 1
        return n

    def __len__(self) -> int:
        return len(list(self.directory.glob("*.npz"))) if self.directory.is_dir() else 0
