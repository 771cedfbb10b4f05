"""Closed loops of a peer in a forked child process with a watchdog on every step, since a solver in C that never
returns cannot be interrupted from Python: a hung step is recorded and the steps before it are run again (the loop is
deterministic) for their result. The fork happens outside the timing.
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
    """A closed loop run under a watchdog (:func:`simulate_watched`)."""

    run: ClosedLoopResult | None
    """The closed loop; after a hang, its steps before the hung one (None if none, or if their rerun hung too)."""
    hung_step: int | None
    """Index of the step that did not return within the budget; None if the run finished."""
    budget_s: float
    """The budget per step (s)."""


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
    """:func:`drift.simulation.simulate` on a copy of the controller in a child process, a step (or the untimed first
    call) slower than ``budget_s`` recorded as hung; ValueError for ``budget_s`` not > 0 or ``n_steps`` < 1,
    RuntimeError if the loop raised in the child or the child died.

    Parameters
    ----------
    system, controller, dx0, n_steps, plant, disturbance
        As for :func:`~drift.simulation.simulate`.
    budget_s : float (s)
    warm_up : bool
        Make the benchmark's untimed call ``controller.solve(dx0)`` first.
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
