"""The watchdog of the benchmark's peers: a closed loop in a child process, a solve that never returns recorded."""

from __future__ import annotations

import time

import numpy as np
import pytest

from drift.bench.isolation import simulate_watched
from drift.control.base import LinearFeedback
from drift.scenarios import NMPC_DX0
from drift.simulation import simulate


class _Stalls:
    """LQR feedback whose solve number ``stall_at`` (0-based, counted from reset) sleeps for ``seconds``."""

    def __init__(self, K: np.ndarray, stall_at: int, seconds: float = 60.0, fail_at: int | None = None) -> None:
        self.inner, self.stall_at, self.seconds, self.fail_at = LinearFeedback(K), stall_at, seconds, fail_at
        self.k = 0

    def reset(self) -> None:
        self.k = 0
        self.inner.reset()

    def solve(self, dx):
        if self.k == self.fail_at:
            raise ArithmeticError(f"planted failure at solve {self.k}")
        if self.k == self.stall_at:
            time.sleep(self.seconds)
        self.k += 1
        return self.inner.solve(dx)


@pytest.fixture(scope="module")
def gain(nmpc_system, nmpc_terminal) -> np.ndarray:
    return nmpc_terminal.K


def test_a_finished_run_is_the_run_of_this_process(nmpc_system, gain):
    here = simulate(nmpc_system, LinearFeedback(gain), NMPC_DX0, 25)
    watched = simulate_watched(nmpc_system, LinearFeedback(gain), NMPC_DX0, 25, budget_s=20.0)
    assert watched.hung_step is None and watched.budget_s == 20.0
    np.testing.assert_array_equal(watched.run.dx, here.dx)
    np.testing.assert_array_equal(watched.run.du, here.du)
    assert watched.run.status == here.status and watched.run.system is nmpc_system


def test_a_solve_that_does_not_return_is_recorded_with_the_steps_before_it(nmpc_system, gain):
    # warm_up=False: the controller's solves are the loop's own, so step 7 is its 8th solve
    ctrl = _Stalls(gain, stall_at=7)
    t0 = time.perf_counter()
    watched = simulate_watched(nmpc_system, ctrl, NMPC_DX0, 25, budget_s=1.0, warm_up=False)
    assert time.perf_counter() - t0 < 30.0  # the child was killed, not waited for
    assert watched.hung_step == 7
    here = simulate(nmpc_system, LinearFeedback(gain), NMPC_DX0, 7)
    assert len(watched.run.status) == 7
    np.testing.assert_array_equal(watched.run.dx, here.dx)
    assert ctrl.k == 0  # the parent's controller was never called


def test_a_hang_at_the_first_step_leaves_no_run(nmpc_system, gain):
    watched = simulate_watched(nmpc_system, _Stalls(gain, stall_at=0), NMPC_DX0, 5, budget_s=0.5, warm_up=False)
    assert watched.hung_step == 0 and watched.run is None


def test_an_error_in_the_child_is_raised_with_its_message(nmpc_system, gain):
    with pytest.raises(RuntimeError, match="planted failure at solve 3"):
        simulate_watched(nmpc_system, _Stalls(gain, stall_at=-1, fail_at=3), NMPC_DX0, 10, warm_up=False)


@pytest.mark.parametrize(("kwargs", "message"), [({"budget_s": 0.0}, "budget_s"), ({"n_steps": 0}, "n_steps")])
def test_bad_input(nmpc_system, gain, kwargs, message):
    args = {"n_steps": 5, **kwargs}
    with pytest.raises(ValueError, match=message):
        simulate_watched(nmpc_system, LinearFeedback(gain), NMPC_DX0, **args)
