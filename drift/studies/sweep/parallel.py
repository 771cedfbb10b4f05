"""Sweeps: many closed loops of one controller, in joblib processes or on Dask, cached on disk
(:mod:`drift.studies.sweep.cache`); serial, parallel and cached sweeps give equal results, timings excepted.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ...scenarios import ControllerSpec
from .cache import RunCache, input_key
from .cases import RunCase
from .runs import RunResult, SuccessCriterion, nominal_system, run_case

__all__ = ["SweepResult", "run_sweep"]


@dataclass(frozen=True)
class SweepResult:
    """All runs of :func:`run_sweep`, in the order of the cases."""

    controller: str
    """``spec.name`` of the controller's :class:`~drift.scenarios.ControllerSpec`."""
    runs: tuple[RunResult, ...]
    """One result per case."""
    n_cached: int
    """Runs read from the cache."""
    n_computed: int
    """Runs simulated (and stored, if the cache is on)."""

    def __repr__(self) -> str:
        return (
            f"SweepResult(controller={self.controller!r}, runs={len(self.runs)}, successes={int(self.success.sum())}, "
            f"success_rate={self.success_rate:.4g}, n_cached={self.n_cached}, n_computed={self.n_computed})"
        )

    @property
    def success(self) -> np.ndarray:
        """Success of each run, ndarray of bool."""
        return np.array([r.success for r in self.runs], dtype=bool)

    @property
    def success_rate(self) -> float:
        """Fraction of successful runs (0 for no run)."""
        return float(np.mean(self.success)) if self.runs else 0.0


def run_sweep(
    spec: ControllerSpec,
    cases: Iterable[RunCase],
    criterion: SuccessCriterion = SuccessCriterion(),
    n_jobs: int = 2,
    backend: Literal["loky", "dask", "sequential"] = "loky",
    cache_dir: str | None | Literal[False] = None,
    progress: bool = True,
) -> SweepResult:
    """Run every case with the controller of ``spec``, in parallel and cached; ValueError for a case outside Delta X
    (17b), a bad argument, or ``backend="dask"`` without ``dask.distributed`` and a running client.

    Parameters
    ----------
    spec : ControllerSpec
    cases : iterable of RunCase
    criterion : SuccessCriterion
    n_jobs : int
        joblib workers, >= 1 or -1 (all cores); 1 runs in this process.
    backend : {"loky", "dask", "sequential"}
        joblib backend; ``"dask"`` runs on the workers of a ``dask.distributed.Client``.
    cache_dir : path, None or False
        Cache directory (None: ``<root>/.cache/sweeps``); False turns the cache off.
    progress : bool
        Show a tqdm progress bar.
    """
    cases = list(cases)
    for c in cases:
        if not isinstance(c, RunCase):
            raise ValueError(f"cases must be RunCase objects, got {type(c).__name__}")
    if backend not in ("loky", "dask", "sequential"):
        raise ValueError(f"backend must be 'loky', 'dask' or 'sequential', got {backend!r}")
    if int(n_jobs) != n_jobs or n_jobs == 0 or n_jobs < -1:
        raise ValueError(f"n_jobs must be a positive integer or -1, got {n_jobs!r}")
    system = nominal_system(spec)
    for c in cases:
        system.state_set.require(c.dx0, f"initial deviation of case {c.label or c}")
    cache = None if cache_dir is False else RunCache(cache_dir)
    modules = (__name__, spec.factory.partition(":")[0])
    keys = [input_key(spec, c, criterion, modules=modules) for c in cases]
    results: list[RunResult | None] = [None] * len(cases)
    if cache is not None:
        for i, (c, k) in enumerate(zip(cases, keys)):
            hit = cache.load(k)
            if hit is not None:
                results[i] = RunResult._from_cache(c, *hit)
    todo = [i for i, r in enumerate(results) if r is None]
    for i, res in zip(todo, _execute(spec, [cases[i] for i in todo], criterion, n_jobs, backend, progress)):
        results[i] = res
        if cache is not None:
            cache.store(keys[i], res._header(), res._arrays())
    return SweepResult(spec.name, tuple(results), n_cached=len(cases) - len(todo), n_computed=len(todo))


def _execute(spec, cases, criterion, n_jobs, backend, progress):
    """Yield run_case results in the order of ``cases``."""
    if progress and cases:  # tqdm.auto is imported only for a bar: in a notebook without ipywidgets it warns
        from tqdm.auto import tqdm

        bar = tqdm(total=len(cases), desc=f"sweep {spec.name}", leave=False)
    else:
        from tqdm import tqdm

        bar = tqdm(total=len(cases), disable=True)
    try:
        if not cases:
            return
        if backend == "sequential" or (backend == "loky" and n_jobs == 1):
            for c in cases:
                yield run_case(spec, c, criterion)
                bar.update()
            return
        import joblib

        if backend == "dask":
            try:
                from distributed import get_client

                get_client()
            except (ImportError, ValueError) as exc:
                raise ValueError(f"backend='dask' needs dask.distributed and a running Client: {exc}") from exc
        with joblib.parallel_config(backend=backend, n_jobs=n_jobs):
            gen = joblib.Parallel(return_as="generator")(joblib.delayed(run_case)(spec, c, criterion) for c in cases)
            for res in gen:
                yield res
                bar.update()
    finally:
        bar.close()
