"""On-disk cache of closed-loop runs, keyed by a hash of all their inputs.

A sweep run (:mod:`drift.sweep`) is a pure function of its inputs: the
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
from functools import lru_cache
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .results import project_root

__all__ = ["code_version", "input_key", "canonical", "RunCache", "default_cache_dir", "NON_NUMERICAL_MODULES"]

NON_NUMERICAL_MODULES = frozenset({"results", "plotting", "closed_loop_plots"})
"""``drift`` modules that hold file paths or figures only; they never enter :func:`code_version`."""

CACHE_FORMAT = 2
"""Version of the entry layout; part of every key."""


def _drift_imports(path: Path) -> set[str]:
    """Names of the ``drift`` modules that the source file ``path`` imports anywhere (also inside functions)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level == 1:
                if node.module:
                    names.add(node.module.split(".")[0])
                else:
                    names.update(a.name for a in node.names)
            elif node.level == 0 and node.module and node.module.split(".")[0] == "drift":
                parts = node.module.split(".")
                if len(parts) > 1:
                    names.add(parts[1])
                else:
                    names.update(a.name for a in node.names)
        elif isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] == "drift" and len(parts) > 1:
                    names.add(parts[1])
    return names


@lru_cache(maxsize=None)
def _code_version_of(package_dir: str, roots: tuple[str, ...], stamp: tuple) -> str:
    pkg = Path(package_dir)
    seen: set[str] = set()
    todo = [r.removeprefix("drift.") for r in roots]
    while todo:
        name = todo.pop()
        if name in seen or name in NON_NUMERICAL_MODULES or not (pkg / f"{name}.py").is_file():
            continue
        seen.add(name)
        todo.extend(_drift_imports(pkg / f"{name}.py"))
    h = hashlib.sha256()
    for name in sorted(seen):
        h.update(name.encode())
        h.update((pkg / f"{name}.py").read_bytes())
    return h.hexdigest()[:16]


def code_version(modules: Sequence[str] = ("drift.sweep",)) -> str:
    """Hash of the source of ``modules`` and of every ``drift`` module they import, transitively.

    Imports are read from the source (also those inside functions), so the
    hash does not depend on what happens to be imported in this process.
    :data:`NON_NUMERICAL_MODULES` (paths and figures) are left out.  An
    edit of any module a run's result can depend on (model, tire,
    controllers, sweep, ...) changes the hash.
    """
    package_dir = Path(__file__).resolve().parent
    stamp = tuple((p.name, p.stat().st_mtime_ns, p.stat().st_size) for p in sorted(package_dir.glob("*.py")))
    return _code_version_of(str(package_dir), tuple(sorted(modules)), stamp)


def canonical(value: Any) -> Any:
    """JSON-ready canonical form of dataclasses, tuples, arrays and numbers (for hashing)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {"__type__": type(value).__name__,
                **{f.name: canonical(getattr(value, f.name)) for f in dataclasses.fields(value) if f.compare}}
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


def input_key(*parts: Any, version: str | None = None, modules: Sequence[str] = ("drift.sweep",)) -> str:
    """Hex SHA-256 of the canonical JSON of ``parts``, the code version and the cache format.

    ``version`` overrides :func:`code_version` of ``modules``.
    """
    payload = {"parts": canonical(list(parts)), "code": code_version(modules) if version is None else version,
               "format": CACHE_FORMAT}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def default_cache_dir() -> Path:
    """``<root>/.cache/sweeps`` (gitignored)."""
    return project_root() / ".cache" / "sweeps"


class RunCache:
    """Directory of cached runs: ``<key>.npz`` holding arrays and a JSON header.

    Parameters
    ----------
    directory : path-like, optional
        Where entries live; :func:`default_cache_dir` if omitted.

    Attributes
    ----------
    hits, misses : int
        Counters of :meth:`load` calls that found / did not find an entry.
    """

    def __init__(self, directory: str | os.PathLike | None = None) -> None:
        self.directory = default_cache_dir() if directory is None else Path(directory)
        self.hits = 0
        self.misses = 0

    def path(self, key: str) -> Path:
        """File of entry ``key``."""
        if not key or any(c not in "0123456789abcdef" for c in key):
            raise ValueError(f"cache key must be a hex digest, got {key!r}")
        return self.directory / f"{key}.npz"

    def load(self, key: str) -> tuple[dict, dict[str, np.ndarray]] | None:
        """(header, arrays) of entry ``key``, or None if absent or unreadable."""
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
        """Write entry ``key`` atomically (temporary file, then rename)."""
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
        """Delete every entry; return how many were removed."""
        n = 0
        if self.directory.is_dir():
            for path in self.directory.glob("*.npz"):
                path.unlink()
                n += 1
        return n

    def __len__(self) -> int:
        return len(list(self.directory.glob("*.npz"))) if self.directory.is_dir() else 0
