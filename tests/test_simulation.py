"""The closed loop's plant is physical: commanded forces enter (1) only up to the tires' friction limits (4a), (4b)."""

from __future__ import annotations

import numpy as np
import pytest

from drift.control.base import ControlResult, LinearFeedback
from drift.scenarios import NMPC_REFERENCE, reference_system
from drift.simulation import PlantStep, PlantStopped, applied_input, perturbed_plant, simulate
from drift.vehicle.params import PAPER_PARAMS


class ConstantInput:
    """Commands the same input deviation at every step."""

    def __init__(self, du):
        self.du = np.asarray(du, dtype=float)

    def reset(self) -> None:
        pass

    def solve(self, dx):
        return ControlResult(du=self.du.copy(), success=True, status="constant", solve_time=0.0)


@pytest.fixture(scope="module")
def system():
    return reference_system(NMPC_REFERENCE)


def test_applied_input_is_the_friction_box():
    p = PAPER_PARAMS
    limit = np.array([p.mu * p.m * p.g * p.lr / (p.lf + p.lr), p.mu * p.m * p.g * p.lf / (p.lf + p.lr)])
    u = np.array([[2.5 * limit[0], -3.0 * limit[1]], [0.5 * limit[0], 0.2 * limit[1]]])
    out = applied_input(u, p)
    np.testing.assert_allclose(out[0], [limit[0], -limit[1]], rtol=1e-15)
    np.testing.assert_array_equal(out[1], u[1])  # inside U (12a): untouched, bit for bit


def test_a_command_beyond_the_tires_is_saturated_and_recorded(system):
    p = system.model.params
    du = np.array([3.0 * p.Fyf_max, 0.0])  # u_ref + du is far beyond mu F_zf in F_yf
    run = simulate(system, ConstantInput(du), [0.0, 0.0, 0.0], 3)
    assert run.clipped_steps == 3 and run.input_clipped.all()
    np.testing.assert_array_equal(run.du, np.tile(du, (3, 1)))  # what the controller commanded
    np.testing.assert_allclose(run.u_applied[:, 0], p.Fyf_max)  # what the tires gave
    # the state follows the saturated input, computed here step by step from the model
    x = system.x_ref.copy()
    for _ in range(3):
        x = system.model.step(x, np.array([p.Fyf_max, system.u_ref[1]]), system.Ts)
    np.testing.assert_allclose(run.x[-1], x, rtol=0, atol=1e-12)
    assert run.summary()["clipped_steps"] == 3


def test_inside_the_limits_nothing_changes(system):
    run = simulate(system, ConstantInput([10.0, -20.0]), [0.1, 0.0, 0.1], 5)
    assert run.clipped_steps == 0
    np.testing.assert_array_equal(run.du_applied, run.du)
    x = system.x_ref + np.array([0.1, 0.0, 0.1])
    for _ in range(5):
        x = system.model.step(x, system.u_ref + np.array([10.0, -20.0]), system.Ts)
    np.testing.assert_array_equal(run.x[-1], x)


def test_a_perturbed_plant_saturates_at_its_own_friction(system):
    plant = perturbed_plant(system, d_mu=-0.05)
    p = plant.model.params
    du = np.array([p.Fyf_max - system.u_ref[0] + 50.0, 0.0])  # 50 N above the plant's limit, inside the nominal one
    assert system.u_ref[0] + du[0] < system.model.params.Fyf_max
    run = simulate(system, ConstantInput(du), [0.0, 0.0, 0.0], 2, plant=plant)
    assert run.clipped_steps == 2
    np.testing.assert_allclose(run.u_applied[:, 0], p.Fyf_max)


def test_a_large_lqr_start_is_no_longer_helped_by_impossible_forces(system):
    # the unconstrained LQR asks for more front force than the tires have from a large initial state
    from drift.control.terminal import lqr_terminal
    from drift.scenarios import PAPER_Q, PAPER_R

    K = lqr_terminal(*system.linearize(), PAPER_Q, PAPER_R).K
    run = simulate(system, LinearFeedback(K), [-3.0, 0.4, -4.0], 100)
    assert np.max(np.abs(run.u[:, 0])) > 1.5 * system.model.params.Fyf_max  # commanded
    assert np.max(np.abs(run.u_applied[:, 0])) <= system.model.params.Fyf_max * (1 + 1e-12)  # applied
    assert run.clipped_steps > 0 and run.max_constraint_violation() > 0  # judged on what was commanded


def test_the_step_where_the_plant_leaves_its_domain_counts_as_failed(system):
    run = simulate(system, ConstantInput([0.0, -4e4]), [0.0, 0.0, 0.0], 4000)  # brakes until v_x <= 0
    assert run.terminated and run.solver_failures == 0 and run.failed_steps == 1


class _AbsolutePlant:
    """A plant of its own (the :class:`drift.simulation.ClosedLoopPlant` interface): the 3-DOF model, whose
    state it keeps in absolute coordinates, and a trace of the inputs it was given."""

    Ts = 0.01

    def __init__(self, model):
        self.model = model

    def initial_state(self, system, start):
        return system.x_ref + np.asarray(start, dtype=float)

    def measure(self, system, state):
        return state - system.x_ref

    def step(self, system, state, u, disturbance):
        if state[2] > system.x_ref[2] + 0.35:
            raise PlantStopped("plant stopped", "too fast")
        return PlantStep(self.model.step(state, u, self.Ts), None, u.copy())

    def trace(self, states, records):
        return np.array(records)


def test_any_plant_with_the_interface_runs_in_the_one_loop(system):
    plant = _AbsolutePlant(system.model)
    run = simulate(system, ConstantInput([0.0, 500.0]), [0.0, 0.0, 0.3], 50, plant=plant)
    n = len(run.du)
    assert run.terminated == f"plant stopped at step {n}: too fast" and 0 < n < 50
    np.testing.assert_array_equal(run.du_applied, run.du)  # None: the commanded input itself
    np.testing.assert_array_equal(run.trace, system.u_ref + run.du)
    x = system.x_ref + np.array([0.0, 0.0, 0.3])
    for _ in range(n):
        x = system.model.step(x, system.u_ref + np.array([0.0, 500.0]), system.Ts)
    np.testing.assert_array_equal(run.x[-1] - system.x_ref, x - system.x_ref)


def test_the_3dof_plant_keeps_no_trace_and_adds_the_disturbance(system):
    d = np.array([0.01, -0.01, 0.01])
    run = simulate(system, ConstantInput([0.0, 0.0]), [0.0, 0.0, 0.0], 3, disturbance=lambda k: d)
    assert run.trace is None
    x = system.x_ref.copy()
    for _ in range(3):
        x = system.x_ref + ((system.model.step(x, system.u_ref, system.Ts) + d) - system.x_ref)
    np.testing.assert_array_equal(run.dx[-1], x - system.x_ref)
    with pytest.raises(ValueError, match="n_steps"):
        simulate(system, ConstantInput([0.0, 0.0]), [0.0, 0.0, 0.0], True)


class _CappedEvery:
    """Answers every ``every``-th call (from the first) as a solver's best iterate after a work cap."""

    def __init__(self, every: int):
        self.every, self.k = every, 0

    def reset(self) -> None:
        self.k = 0

    def solve(self, dx):
        capped = self.k % self.every == 0
        self.k += 1
        return ControlResult(
            du=np.zeros(2), success=True, status="capped" if capped else "ok", solve_time=0.0, capped=capped
        )


def test_capped_steps_are_their_own_count_beside_failures_and_fallbacks(system):
    run = simulate(system, _CappedEvery(3), [0.0, 0.0, 0.0], 7)
    np.testing.assert_array_equal(run.capped, [True, False, False, True, False, False, True])
    assert run.capped_steps == 3 and run.solver_failures == 0 and run.reference_fallbacks == 0
    out = run.summary()
    assert out["capped_steps"] == 3 and out["solver_failures"] == 0
    # a result that does not set the field is not capped (ControlResult.capped defaults to False)
    assert simulate(system, ConstantInput([0.0, 0.0]), [0.0, 0.0, 0.0], 2).capped_steps == 0


def test_the_result_prints_its_counts_not_its_arrays(system):
    p = system.model.params
    run = simulate(system, _CappedEvery(3), [0.0, 0.0, 0.0], 7)
    clipped = simulate(system, ConstantInput([3.0 * p.Fyf_max, 0.0]), [0.0, 0.0, 0.0], 3)
    assert repr(run) == (
        "ClosedLoopResult(steps=7, converged=False, solver_failures=0, reference_fallbacks=0, capped_steps=3, "
        "slack_steps=0, clipped_steps=0, terminated='')"
    )
    assert "clipped_steps=3," in repr(clipped) and str(clipped) == repr(clipped)
    assert "array" not in repr(clipped) and len(repr(clipped)) < 300
