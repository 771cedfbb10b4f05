"""Closed loops of a peer in a child process, with a watchdog on every step.

A peer's solver runs in C and cannot be interrupted from Python: one that never returns from a solve
(fatrop on Problem 1 does, inside an iteration, from some states of the nominal loop) would stop the
benchmark for good.  :func:`simulate_watched` therefore runs the closed loop of
:func:`drift.simulation.simulate` in a forked child process, which reports each finished step to the
parent.  If no step finishes within ``budget_s`` seconds, the child is killed and the step is recorded
as hung; the steps before it are run again, in a new child, to give their
:class:`~drift.simulation.ClosedLoopResult` (the loop is deterministic).  The child times its steps as
:func:`~drift.simulation.simulate` does in the benchmark's own process, so the timings are comparable;
the fork happens outside the timing.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..control.base import Controller
from ..simulation import ClosedLoopResult, Plant, simulate
from ..vehicle.transformed import TransformedSystem

__all__ = ["WatchedRun", "simulate_watched"]


@dataclass(frozen=True)
class WatchedRun:
    """A closed loop run under a watchdog (:func:`simulate_watched`).

    Attributes
    ----------
    run : ClosedLoopResult or None
        The closed loop; after a hang, its steps before the hung one (None if there were none, or if
        their rerun hung as well).
    hung_step : int or None
        Index of the step whose solve did not return within the budget; None if the run finished.
    budget_s : float
        The watchdog's budget per step (s).
    """

    run: ClosedLoopResult | None
    hung_step: int | None
    budget_s: float


class _Reporting:
    """The controller, reporting the index of every solve it finishes to the parent process."""

    def __init__(self, controller: Controller, conn: Any) -> None:
        self._controller, self._conn, self._k = controller, conn, 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self._controller, name)

    def reset(self) -> None:
        self._k = 0
        self._controller.reset()

    def solve(self, dx: np.ndarray) -> Any:
        result = self._controller.solve(dx)
        self._conn.send(("step", self._k))
        self._k += 1
        return result


def _child(conn: Any, system, controller, dx0, n_steps, plant, disturbance, warm_up: bool) -> None:
    try:
        if warm_up:  # the untimed first call of the benchmark, in this process
            controller.solve(np.asarray(dx0, dtype=float))
            conn.send(("warm", -1))
        run = simulate(system, _Reporting(controller, conn), dx0, n_steps, plant=plant, disturbance=disturbance)
        conn.send(("done", {f.name: getattr(run, f.name) for f in fields(run) if f.name != "system"}))
    except Exception as exc:  # reported to the parent, which raises it
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


def _watch(system, controller, dx0, n_steps, plant, disturbance, budget_s, warm_up) -> tuple[dict | None, int]:
    """(fields of the finished run, -1) or (None, index of the hung step)."""
    ctx = multiprocessing.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(send, system, controller, dx0, n_steps, plant, disturbance, warm_up))
    proc.start()
    send.close()
    finished = 0  # steps finished so far
    try:
        while True:
            if not recv.poll(budget_s):
                return None, finished
            try:
                kind, value = recv.recv()
            except EOFError as exc:
                proc.join()
                raise RuntimeError(
                    f"the closed loop's process ended without a result (exit code {proc.exitcode})"
                ) from exc
            if kind == "step":
                finished = value + 1
            elif kind == "done":
                return value, -1
            elif kind == "error":
                raise RuntimeError(f"the closed loop failed in its process: {value}")
    finally:
        if proc.is_alive():
            proc.kill()
        proc.join()
        recv.close()


def simulate_watched(
    system: TransformedSystem,
    controller: Controller,
    dx0: Sequence[float],
    n_steps: int,
    plant: TransformedSystem | Plant | None = None,
    disturbance: Callable[[int], np.ndarray] | None = None,
    budget_s: float = 30.0,
    warm_up: bool = True,
) -> WatchedRun:
    """:func:`drift.simulation.simulate` in a child process, a step that does not return in ``budget_s`` recorded.

    Parameters
    ----------
    system, controller, dx0, n_steps, plant, disturbance
        As for :func:`~drift.simulation.simulate`.  The controller is used in the child (a copy of this
        process); its state here is not changed.
    budget_s : float
        Seconds a step may take before it counts as hung (> 0); the untimed first call gets the same.
    warm_up : bool
        Make the benchmark's untimed first call ``controller.solve(dx0)`` in the child before the run.

    Returns
    -------
    WatchedRun

    Raises
    ------
    ValueError
        ``budget_s`` not > 0 or ``n_steps`` < 1.
    RuntimeError
        The closed loop raised in the child (its message), or the child died.
    """
    if not budget_s > 0:
        raise ValueError(f"budget_s must be > 0, got {budget_s!r}")
    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps}")
    args = (system, controller, dx0, int(n_steps), plant, disturbance, float(budget_s), warm_up)
    done, hung = _watch(*args)
    if done is not None:
        return WatchedRun(ClosedLoopResult(system=system, **done), None, float(budget_s))
    before = None
    if hung >= 1:  # the steps before the hung one, run again (deterministic) for their result
        done, _ = _watch(system, controller, dx0, hung, plant, disturbance, float(budget_s), warm_up)
        before = None if done is None else ClosedLoopResult(system=system, **done)
    return WatchedRun(before, hung, float(budget_s))
