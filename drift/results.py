"""The machine-readable results file ``figures/results.json``.

Notebooks record every number they reproduce with :func:`record`, and the reproduction report
(:mod:`drift.report`) reads it.  Keys are dotted paths (``"equilibrium.vx20"``); the file is written with sorted
keys and 12 significant digits, so a rerun with the same numbers gives the same bytes.
"""

from __future__ import annotations

import dataclasses
import fcntl
import json
import os
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["project_root", "figures_dir", "results_path", "jsonable", "record", "load_results", "get"]


def project_root() -> Path:
    """The repository root (absolute): ``$DRIFT_ROOT`` if set, else the nearest parent of the working directory
    holding ``pyproject.toml`` and a ``drift`` directory, else the working directory."""
    env = os.environ.get("DRIFT_ROOT")
    if env:
        return Path(env).resolve()
    here = Path.cwd().resolve()
    for candidate in (here, *here.parents):
        if (candidate / "pyproject.toml").is_file() and (candidate / "drift").is_dir():
            return candidate
    return here


def figures_dir() -> Path:
    """Directory of generated figures, ``project_root() / "figures"`` (created if missing)."""
    path = project_root() / "figures"
    path.mkdir(parents=True, exist_ok=True)
    return path


def results_path() -> Path:
    """Path of ``figures/results.json`` (the directory is created if missing, the file is not)."""
    return figures_dir() / "results.json"


def jsonable(value: Any, digits: int | None = 12, dataclass_fields: bool = False) -> Any:
    """The JSON form of ``value``: dicts with string keys, lists, bools, ints, floats, strings and None.

    ValueError if ``value`` holds a non-finite number, TypeError if it holds an object of another type.

    Parameters
    ----------
    value : Any
        Mappings, lists, tuples, NumPy arrays, bools, ints, floats (NumPy scalars included), str or None, nested;
        with ``dataclass_fields`` also dataclass instances.
    digits : int or None, default 12
        Significant digits of each float (12: the precision of ``results.json``, no round-off noise in the last
        digits); None keeps every float exact, as a cache key and a score need.
    dataclass_fields : bool, default False
        A dataclass becomes ``{"__type__": <class name>, <field>: <value>, ...}`` of its fields with ``compare=True``,
        as a cache key needs; False refuses a dataclass.
    """
    if dataclass_fields and dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = (f.name for f in dataclasses.fields(value) if f.compare)
        return {"__type__": type(value).__name__, **{f: jsonable(getattr(value, f), digits, True) for f in fields}}
    if isinstance(value, Mapping):
        return {str(k): jsonable(v, digits, dataclass_fields) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v, digits, dataclass_fields) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist(), digits, dataclass_fields)
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        v = float(value)
        if not np.isfinite(v):
            raise ValueError(f"refusing a non-finite number ({v}) in JSON")
        return v if digits is None else float(f"{v:.{digits}g}")
    if value is None or isinstance(value, str):
        return value
    raise TypeError(f"cannot write a value of type {type(value).__name__} as JSON: {value!r}")


def load_results(path: Path | None = None) -> dict:
    """The whole results file as a dict ({} if it is not a file).

    Parameters
    ----------
    path : Path, optional, default :func:`results_path`
    """
    path = results_path() if path is None else Path(path)
    if not path.is_file():
        return {}
    return json.loads(path.read_text())


def get(results: dict, key: str) -> Any:
    """Value at dotted ``key`` in ``results``; list items by integer parts (``"a.x.0"``).

    A dict key that itself contains dots (``"cases.mu-0.05.success"``) is found by trying the longest run of parts
    that names an existing key. KeyError for a part that names no entry or follows a value neither dict nor list,
    ValueError or IndexError for a list index that is not an integer or out of range.

    Parameters
    ----------
    results : dict, as :func:`load_results` returns it
    key : str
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
    """Store ``value`` at dotted ``key`` in ``figures/results.json`` and return it (unconverted).

    Other keys are kept; the entry at ``key`` is replaced.  The file is read, changed and replaced under an
    exclusive lock (``flock`` on ``.results.json.lock``), so that notebooks recording at once lose no entry.
    ValueError if a part of ``key`` before the last holds a non-dict value, else raises as :func:`jsonable`.

    Parameters
    ----------
    key : str
        Dotted path (``"equilibrium.vx20"``); missing intermediate dicts are created.
    value : object
        A value of :func:`jsonable` (stored with 12 significant digits).
    path : Path, optional, default :func:`results_path`
    """
    path = results_path() if path is None else Path(path)
    entry = jsonable(value)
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
