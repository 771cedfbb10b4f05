"""Sweeps: many closed loops of one controller, in parallel (joblib or Dask) and cached on disk.

:func:`run_sweep` runs the cases of a sweep through joblib processes
(``backend="loky"``) or on a Dask cluster (``backend="dask"``, a
``dask.distributed.Client`` must be running) and caches every run on disk
(:mod:`drift.studies.sweep.cache`), keyed by all its inputs and the source of
the code it runs.  Runs are deterministic: serial, parallel and cached sweeps
give equal :class:`~drift.studies.sweep.runs.RunResult` s (timings excepted).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .cache import RunCache, input_key
from .cases import RunCase
from .runs import ControllerSpec, RunResult, SuccessCriterion, nominal_system, run_case

__all__ = ["SweepResult", "run_sweep"]


@dataclass(frozen=True)
class SweepResult:
    """All runs of :func:`run_sweep`, in the order of the cases.

    Attributes
    ----------
    controller : str
        Name of the controller, ``spec.name`` of its :class:`~drift.studies.sweep.runs.ControllerSpec`.
    runs : tuple of RunResult
        One result per case, in the order of the cases.
    n_cached : int
        Runs read from the cache.
    n_computed : int
        Runs simulated (and stored in the cache if it is enabled).
    """

    controller: str
    runs: tuple[RunResult, ...]
    n_cached: int
    n_computed: int

    @property
    def success(self) -> np.ndarray:
        """Success of each run."""
        return np.array([r.success for r in self.runs], dtype=bool)

    @property
    def success_rate(self) -> float:
        """Fraction of successful runs."""
        return float(np.mean(self.success)) if self.runs else 0.0

    @property
    def stabilized_rate(self) -> float:
        """Fraction of stabilized runs (solver failures allowed)."""
        return float(np.mean([r.stabilized for r in self.runs])) if self.runs else 0.0

    def rate_by(self, attribute: str, outcome: str = "success") -> dict[float, float]:
        """Rate of ``outcome`` ("success", "stabilized" or "settled") grouped by a :class:`RunCase` attribute
        (e.g. ``"d_mu"``).

        Parameters
        ----------
        attribute : str
            Name of the :class:`RunCase` attribute whose values group the runs, e.g. ``"d_mu"`` or ``"d_Cx"``.
        outcome : {"success", "stabilized", "settled"}
            The :class:`~drift.studies.sweep.runs.RunResult` flag whose rate is computed.

        Returns
        -------
        dict value -> float
            Fraction of the runs with ``outcome`` true at each value of the attribute, sorted by value.

        Raises
        ------
        ValueError
            ``outcome`` is not one of the three outcomes.
        """
        if outcome not in ("success", "stabilized", "settled"):
            raise ValueError(f"outcome must be 'success', 'stabilized' or 'settled', got {outcome!r}")
        groups: dict[float, list[bool]] = {}
        for r in self.runs:
            groups.setdefault(getattr(r.case, attribute), []).append(getattr(r, outcome))
        return {k: float(np.mean(v)) for k, v in sorted(groups.items())}


def run_sweep(
    spec: ControllerSpec,
    cases: Iterable[RunCase],
    criterion: SuccessCriterion = SuccessCriterion(),
    n_jobs: int = 2,
    backend: Literal["loky", "dask", "sequential"] = "loky",
    cache_dir: str | None | Literal[False] = None,
    progress: bool = True,
) -> SweepResult:
    """Run every case with the controller of ``spec``, in parallel and cached.

    Parameters
    ----------
    spec : ControllerSpec
        Controller and reference.
    cases : iterable of RunCase
        The runs; see :mod:`drift.studies.sweep.cases` for grids and random samples.
    criterion : SuccessCriterion
        Success test applied to every run.
    n_jobs : int
        joblib workers (``1`` runs in this process; ``-1`` all cores).
    backend : {"loky", "dask", "sequential"}
        joblib backend; ``"dask"`` needs a running ``dask.distributed.Client``
        and runs the same code on its workers.
    cache_dir : path, None or False
        Cache directory (None: ``<root>/.cache/sweeps``); False disables caching.
    progress : bool
        Show a tqdm progress bar.

    Returns
    -------
    SweepResult
        The runs in the order of ``cases``, with how many were cached and how many computed.

    Raises
    ------
    ValueError
        A case is not a :class:`RunCase` or its initial deviation lies outside Delta X (17b),
        ``backend`` is unknown, ``n_jobs`` is neither a positive integer nor -1, or runs are to be
        computed with ``backend="dask"`` without ``dask.distributed`` or a running client.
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
