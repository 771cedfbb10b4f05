"""Shared fixtures and the hypothesis profile of the test suite.

Determinism: hypothesis runs derandomized (its examples are a fixed function
of the test), and NumPy random data come from :data:`SEED`.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from drift.control.terminal import TerminalIngredients, lqr_terminal
from drift.scenarios import NMPC_REFERENCE, PAPER_KAPPA, PAPER_Q, PAPER_R, reference_system
from drift.vehicle.model import VehicleModel
from drift.vehicle.params import PAPER_PARAMS
from drift.vehicle.transformed import TransformedSystem

SEED = 20240601
"""Seed of every NumPy random generator in the tests."""

settings.register_profile(
    "drift",
    derandomize=True,
    deadline=None,  # CasADi/NumPy calls vary in speed on a shared machine; timings are never asserted
    max_examples=60,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("drift")


@pytest.fixture(autouse=True)
def _isolated_results(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch):
    """Point ``drift.results.project_root`` at a temporary directory.

    A library test that calls :func:`drift.results.record` or
    :func:`drift.plots.style.save_figure` without a path must never write into
    the repository's ``figures/``; the notebooks own that directory.
    """
    root = tmp_path_factory.mktemp("drift_root")
    monkeypatch.setenv("DRIFT_ROOT", str(root))
    yield root


@pytest.fixture(scope="session")
def params():
    """Table 1 parameters."""
    return PAPER_PARAMS


@pytest.fixture(scope="session")
def model() -> VehicleModel:
    """The project's reference model: Table 1, rear friction circle read as ``"clip"``."""
    return VehicleModel(PAPER_PARAMS, rear_limit="clip")


@pytest.fixture()
def rng() -> np.random.Generator:
    """NumPy generator seeded with :data:`SEED`."""
    return np.random.default_rng(SEED)


def random_states(rng: np.random.Generator, n: int) -> np.ndarray:
    """n states [v_y, gamma, v_x] in the drifting range of Section 4 (m/s, rad/s, m/s)."""
    return np.column_stack([rng.uniform(-8, 8, n), rng.uniform(-0.8, 0.8, n), rng.uniform(5, 35, n)])


def random_inputs(rng: np.random.Generator, n: int, p=PAPER_PARAMS) -> np.ndarray:
    """n inputs [F_yf, F_xr] strictly inside U of (12a) (N)."""
    return np.column_stack([rng.uniform(-0.95, 0.95, n) * p.Fyf_max, rng.uniform(-0.95, 0.95, n) * p.Fxr_max])


def propagated_input_tolerance(
    system: TransformedSystem, terminal: TerminalIngredients, input_tol: float, steps: int
) -> np.ndarray:
    """(steps + 1, 3) bound on |dx_a(k) - dx_b(k)| (m/s, rad/s, m/s) of two closed loops from one state whose
    controllers answer one state with inputs at most ``input_tol`` (N) apart: sum_{j<k} |Phi^j| |B| input_tol, with B
    of (22) and Phi = A + B K the loop linearized at the reference, the LQR gain (21) standing for the feedback."""
    A, B = system.linearize()
    phi, power = A + B @ terminal.K, np.eye(A.shape[0])
    step = np.abs(B) @ np.full(B.shape[1], float(input_tol))
    out = np.zeros((steps + 1, A.shape[0]))
    for k in range(1, steps + 1):
        out[k] = out[k - 1] + np.abs(power) @ step
        power = phi @ power
    return out


@pytest.fixture(scope="session")
def nmpc_system() -> TransformedSystem:
    """Transformed system (15) at the NMPC reference (36): delta_f = -10 deg, v_x = 20 m/s."""
    return reference_system(NMPC_REFERENCE, VehicleModel(PAPER_PARAMS, rear_limit="clip"))


@pytest.fixture(scope="session")
def nmpc_terminal(nmpc_system: TransformedSystem) -> TerminalIngredients:
    """LQR terminal ingredients (21)-(23) with the paper's Q, R (39) and kappa = 1.02."""
    return lqr_terminal(*nmpc_system.linearize(), PAPER_Q, PAPER_R, PAPER_KAPPA)
