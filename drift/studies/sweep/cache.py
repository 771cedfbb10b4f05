"""On-disk cache of sweep runs, keyed by a hash of the exact JSON form of their inputs (controller specification, case,
criterion) and of the source of every ``drift`` module a result can depend on (:func:`code_version`), so a stale entry
is never read. A ``key`` is a lower-case hex digest (else ValueError).
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Sequence
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from ...results import jsonable, project_root
from ...sources import import_closure, module_files, package_dir

__all__ = ["code_version", "input_key", "RunCache", "default_cache_dir", "NON_NUMERICAL_PREFIXES", "CACHE_FORMAT"]

NON_NUMERICAL_PREFIXES: tuple[str, ...] = ("drift.results", "drift.report", "drift.plots")
"""``drift`` modules and packages of file paths, the report and figures only, left out of :func:`code_version`."""

CACHE_FORMAT = 7
"""Version of the entry layout and of the key, part of every key: raise it when either changes."""


def _closure(root: Path, roots: tuple[str, ...]) -> dict[str, Path]:
    """Every module that importing ``roots`` may run (dotted name -> file), non-numerical ones left out."""
    return import_closure(roots, root, exclude=NON_NUMERICAL_PREFIXES)


@cache
def _code_version_of(root: str, roots: tuple[str, ...], stamp: tuple) -> str:
    seen = _closure(Path(root), roots)
    h = hashlib.sha256()
    for name in sorted(seen):
        h.update(name.encode())
        h.update(seen[name].read_bytes())
    return h.hexdigest()[:16]


def code_version(modules: Sequence[str] = ("drift.studies.sweep.parallel",)) -> str:
    """Hash (16 hex digits) of the source of ``modules`` and of every ``drift`` module they import, transitively, as
    read from the source (:func:`drift.sources.import_closure`), without :data:`NON_NUMERICAL_PREFIXES`.

    Parameters
    ----------
    modules : sequence of str
        Dotted names of the root modules, e.g. ``"drift.studies.sweep.parallel"`` and a controller factory's.
    """
    stamp = tuple((name, p.stat().st_mtime_ns, p.stat().st_size) for name, p in module_files().items())
    return _code_version_of(str(package_dir()), tuple(sorted(modules)), stamp)


def input_key(
    *parts: Any, version: str | None = None, modules: Sequence[str] = ("drift.studies.sweep.parallel",)
) -> str:
    """Hex SHA-256 (64 digits) of the canonical JSON of ``parts``, the code version and :data:`CACHE_FORMAT`.

    Parameters
    ----------
    *parts : Any
        The run's inputs, hashed in their exact JSON form (TypeError for a value with none, ValueError for a non-finite
        number).
    version : str, optional
        Default: :func:`code_version` of ``modules``.
    modules : sequence of str
    """
    payload = {
        "parts": jsonable(list(parts), digits=None, dataclass_fields=True),
        "code": code_version(modules) if version is None else version,
        "format": CACHE_FORMAT,
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def default_cache_dir() -> Path:
    """``.cache/sweeps`` under :func:`drift.results.project_root` (gitignored)."""
    return project_root() / ".cache" / "sweeps"


class RunCache:
    """Directory of cached runs, ``<key>.npz`` each (arrays and a JSON header), with ``hits`` and ``misses`` counters.

    Parameters
    ----------
    directory : path-like, optional
        Default: :func:`default_cache_dir`.
    """

    def __init__(self, directory: str | os.PathLike | None = None) -> None:
        self.directory = default_cache_dir() if directory is None else Path(directory)
        self.hits = 0
        self.misses = 0

    def path(self, key: str) -> Path:
        """File ``<directory>/<key>.npz`` of entry ``key`` (it need not exist).

        Parameters
        ----------
        key : str
        """
        if not key or any(c not in "0123456789abcdef" for c in key):
            raise ValueError(f"cache key must be a hex digest, got {key!r}")
        return self.directory / f"{key}.npz"

    def load(self, key: str) -> tuple[dict, dict[str, np.ndarray]] | None:
        """(JSON header, arrays by name) of entry ``key``, or None if absent or unreadable; counts a hit or a miss.

        Parameters
        ----------
        key : str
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
        """Write entry ``key`` atomically (temporary file, then rename); return its file.

        Parameters
        ----------
        key : str
        header : dict
            JSON-serializable (else TypeError).
        arrays : dict str -> ndarray
            By name (not ``"__header__"``).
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
        """Delete every entry; return how many ``*.npz`` files were removed."""
        n = 0
        if self.directory.is_dir():
            for path in self.directory.glob("*.npz"):
                path.unlink()
                n += 1
        return n

    def __len__(self) -> int:
        return len(list(self.directory.glob("*.npz"))) if self.directory.is_dir() else 0
