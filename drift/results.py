"""The machine-readable results file ``figures/results.json``.

Notebooks record every number they reproduce with :func:`record`; the
reproduction report (:mod:`drift.report`) reads the same file.  Keys are
dotted paths (``"equilibrium.vx20"``); values are JSON-serializable after
NumPy arrays and scalars are converted.  The file is written with sorted keys
and a fixed float format, so a rerun with the same numbers gives the same bytes.
"""

from __future__ import annotations

import fcntl
import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["project_root", "figures_dir", "results_path", "record", "load_results", "get"]


def project_root() -> Path:
    """The repository root: ``$DRIFT_ROOT`` if set, else the nearest parent of the
    working directory holding ``pyproject.toml``, else the working directory.

    Returns
    -------
    Path
        Absolute path; a parent qualifies if it holds both ``pyproject.toml`` and a ``drift`` directory.
    """
    env = os.environ.get("DRIFT_ROOT")
    if env:
        return Path(env).resolve()
    here = Path.cwd().resolve()
    for candidate in (here, *here.parents):
        if (candidate / "pyproject.toml").is_file() and (candidate / "drift").is_dir():
            return candidate
    return here


def figures_dir() -> Path:
    """Directory of generated figures, ``<root>/figures`` (created if missing).

    Returns
    -------
    Path
        ``project_root() / "figures"``.
    """
    path = project_root() / "figures"
    path.mkdir(parents=True, exist_ok=True)
    return path


def results_path() -> Path:
    """Path of ``figures/results.json``.

    Returns
    -------
    Path
        ``figures_dir() / "results.json"`` (the directory is created if missing, the file is not).
    """
    return figures_dir() / "results.json"


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        v = float(value)
        if not np.isfinite(v):
            raise ValueError(f"refusing to record a non-finite number ({v}) in results.json")
        return float(f"{v:.12g}")
    if value is None or isinstance(value, str):
        return value
    raise TypeError(f"cannot record a value of type {type(value).__name__} in results.json")


def load_results(path: Path | None = None) -> dict:
    """The whole results file as a dict ({} if it does not exist yet).

    Parameters
    ----------
    path : Path, optional
        The results file; :func:`results_path` by default.

    Returns
    -------
    dict
        The parsed JSON content, or ``{}`` if ``path`` is not a file.
    """
    path = results_path() if path is None else Path(path)
    if not path.is_file():
        return {}
    return json.loads(path.read_text())


def get(results: dict, key: str) -> Any:
    """Value at dotted ``key`` in ``results``; list items by integer parts (``"a.x.0"``).

    A dict key that itself contains dots (``"cases.mu-0.05.success"``) is
    found by trying the longest run of parts that names an existing key.
    Raises :class:`KeyError` naming the missing part.

    Parameters
    ----------
    results : dict
        The results, as :func:`load_results` returns them.
    key : str
        Dotted path into ``results``.

    Returns
    -------
    object
        The value stored there (a nested dict or list for an inner key).

    Raises
    ------
    KeyError
        A part names no entry of a dict, or a part is left after reaching a value that is neither dict nor list.
    ValueError
        A part that indexes a list is not an integer.
    IndexError
        A list index is out of range.
    """
    node: Any = results
    parts = key.split(".")
    i = 0
    while i < len(parts):
        if isinstance(node, list):
            node, i = node[int(parts[i])], i + 1
            continue
        if not isinstance(node, dict):
            raise KeyError(f"results.json has no entry {key!r} (missing {parts[i]!r})")
        for j in range(len(parts), i, -1):
            name = ".".join(parts[i:j])
            if name in node:
                node, i = node[name], j
                break
        else:
            raise KeyError(f"results.json has no entry {key!r} (missing {parts[i]!r})")
    return node


def record(key: str, value: Any, path: Path | None = None) -> Any:
    """Store ``value`` at dotted ``key`` in ``figures/results.json`` and return it.

    Existing entries under other keys are kept; the entry at ``key`` is replaced.  The file is read,
    changed and replaced under an exclusive lock (``flock`` on ``.results.json.lock`` beside it), so that
    processes recording at the same time (the notebooks ``make figures`` runs two at a time) lose no entry.

    Parameters
    ----------
    key : str
        Dotted path (``"equilibrium.vx20"``); missing intermediate dicts are created.
    value : object
        A JSON-serializable value: dict, list, tuple, NumPy array, bool, int,
        float, str or None, nested; NumPy arrays and scalars are converted and
        floats are stored with 12 significant digits.
    path : Path, optional
        The results file; :func:`results_path` by default.

    Returns
    -------
    object
        ``value`` itself (unconverted).

    Raises
    ------
    ValueError
        A part of ``key`` before the last already holds a non-dict value, or
        ``value`` holds a non-finite number.
    TypeError
        ``value`` holds an object of another type.
    """
    path = results_path() if path is None else Path(path)
    entry = _jsonable(value)
    parts = key.split(".")
    with _locked(path):  # read, change and write under one lock: notebooks run concurrently (make figures)
        data = load_results(path)
        node = data
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ValueError(f"cannot record {key!r}: {part!r} already holds a non-dict value")
        node[parts[-1]] = entry
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
        os.replace(tmp, path)  # atomic: a concurrent reader never sees a half-written file
    return value


@contextmanager
def _locked(path: Path) -> Iterator[None]:
    """An exclusive advisory lock (``flock``) on ``.<name>.lock`` beside ``path``, held for the block."""
    with open(path.with_name(f".{path.name}.lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
