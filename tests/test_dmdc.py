"""DMDc fit (27)-(32), snapshot generation and the validation RMSE (42)."""

import numpy as np
import pytest
from pydmd import DMDc

from drift.koopman.dmdc import fit_dmdc, fit_dmdc_ranks, generate_snapshots, rmse_percent, validate
from drift.scenarios import (
    DMDC_INPUT_BOX,
    DMDC_STATE_BOX,
    DMDC_VALIDATION_DX0,
    DMDC_VALIDATION_STEPS,
    KOOPMAN_REFERENCE,
    paper_koopman_data,
    reference_system,
)
from drift.studies.dmdc_seeds import seed_study

BOXES = {"state_box": DMDC_STATE_BOX, "input_box": DMDC_INPUT_BOX}
VALIDATION = {"dx0": DMDC_VALIDATION_DX0, "n_steps": DMDC_VALIDATION_STEPS}


def _linear_data(rng, M=60, noise=0.0):
    A = np.array([[0.9, 0.1, 0.0], [0.0, 0.8, 0.2], [0.05, 0.0, 0.7]])
    B = rng.normal(size=(3, 2))
    U = rng.uniform(-1, 1, (2, M))
    X = np.zeros((3, M + 1))
    X[:, 0] = rng.normal(size=3)
    for k in range(M):
        X[:, k + 1] = A @ X[:, k] + B @ U[:, k]
    return A, B, X + noise * rng.normal(size=X.shape), U


@pytest.fixture(scope="module")
def system():
    return reference_system(KOOPMAN_REFERENCE)


def test_recovers_known_linear_system_exactly():
    A, B, X, U = _linear_data(np.random.default_rng(3))
    model = fit_dmdc(X[:, :-1], X[:, 1:], U)
    # noise-free data: least squares is exact up to round-off of an SVD of a 5 x 60 matrix
    np.testing.assert_allclose(model.A_D, A, atol=1e-10)
    np.testing.assert_allclose(model.B_D, B, atol=1e-10)
    assert model.rank == 5 and model.controllability_rank() == 3


def test_matches_pydmd_dmdc_on_noisy_data():
    _, _, X, U = _linear_data(np.random.default_rng(1), noise=1e-3)
    ref = DMDc(svd_rank=-1, svd_rank_omega=-1).fit(X, U)
    A_ref = ref.basis @ ref.operator.as_numpy_array @ ref.basis.T
    model = fit_dmdc(X[:, :-1], X[:, 1:], U)
    # both are the same least-squares solution; differences are round-off
    np.testing.assert_allclose(model.A_D, A_ref, atol=1e-9)
    np.testing.assert_allclose(model.B_D, ref.B, atol=1e-9)


def test_rank_deficient_data_raises():
    _, _, X, _ = _linear_data(np.random.default_rng(0))
    U = np.zeros((2, X.shape[1] - 1))  # no input excitation: Psi_D has rank 3
    with pytest.raises(ValueError, match="rank-deficient"):
        fit_dmdc(X[:, :-1], X[:, 1:], U)
    assert fit_dmdc(X[:, :-1], X[:, 1:], U, rank=3).rank == 3  # a truncation the data allow is fine


def test_rank_too_large_and_bad_shapes_raise():
    _, _, X, U = _linear_data(np.random.default_rng(0))
    with pytest.raises(ValueError, match="rank p~ = 6"):
        fit_dmdc(X[:, :-1], X[:, 1:], U, rank=6)
    with pytest.raises(ValueError, match="rank p~ = 0"):
        fit_dmdc(X[:, :-1], X[:, 1:], U, rank=0)
    with pytest.raises(ValueError, match="rank p~ = 5"):  # only 4 snapshots
        fit_dmdc(X[:, :4], X[:, 1:5], U[:, :4])
    with pytest.raises(ValueError, match="X' must have the shape"):
        fit_dmdc(X[:, :-1], X[:, 1:-1], U)
    with pytest.raises(ValueError, match="U must have"):
        fit_dmdc(X[:, :-1], X[:, 1:], U[:, :-1])
    bad = X.copy()
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        fit_dmdc(bad[:, :-1], bad[:, 1:], U)


def test_snapshots_are_seeded_and_shaped(system):
    a = generate_snapshots(system, n_trajectories=5, n_snapshots=7, seed=11, **BOXES)
    b = generate_snapshots(system, n_trajectories=5, n_snapshots=7, seed=11, **BOXES)
    assert a.X.shape == (3, 35) and a.U.shape == (2, 35) and a.seed == 11
    np.testing.assert_array_equal(a.X, b.X)
    # column j+1 of a trajectory continues column j
    np.testing.assert_array_equal(a.X[:, 1:7], a.Xp[:, 0:6])
    assert np.all(np.abs(a.U) <= 200.0)
    held = generate_snapshots(system, n_trajectories=5, n_snapshots=7, seed=11, input_mode="per_trajectory", **BOXES)
    assert np.all(held.U[:, :7] == held.U[:, :1])
    with pytest.raises(ValueError, match="input_mode"):
        generate_snapshots(system, 5, 7, input_mode="sometimes", **BOXES)
    with pytest.raises(ValueError, match="state_box: lower bound"):
        generate_snapshots(system, 5, 7, state_box=((1.0, 0.0, 0.0), (0.0, 0.0, 0.0)), input_box=DMDC_INPUT_BOX)


def test_paper_data_full_rank_beats_rank_three(system):
    data = paper_koopman_data(system, seed=0)
    full = validate(system, fit_dmdc(data.X, data.Xp, data.U), **VALIDATION)
    trunc = validate(system, fit_dmdc(data.X, data.Xp, data.U, rank=3), **VALIDATION)
    # Fig. 11 reports 0.95 %; over seeds 0-4 the full-rank fit gives 1-2 %, so 5 % is a loose bound
    assert full.rmse_percent < 5.0
    # rank 3 drops the state directions (the inputs dominate Psi_D): the prediction is useless
    assert trunc.rmse_percent > 50.0
    assert full.x_true.shape == full.x_dmdc.shape == (16, 3)


def test_rmse_definition():
    x = np.array([[3.0, 4.0, 0.0]])
    assert rmse_percent(x * 1.1, x) == pytest.approx(10.0)
    with pytest.raises(ValueError, match="undefined"):
        rmse_percent(x, 0 * x)


def test_ranks_share_one_svd_and_equal_single_fits(rng):
    _, _, X, U = _linear_data(rng, noise=1e-3)
    models = fit_dmdc_ranks(X[:, :-1], X[:, 1:], U, (3, None, 5), normalize=True)
    for rank in (3, None, 5):
        single = fit_dmdc(X[:, :-1], X[:, 1:], U, rank=rank, normalize=True)
        assert np.array_equal(models[rank].A_D, single.A_D) and np.array_equal(models[rank].B_D, single.B_D)
        assert models[rank].rank == single.rank
    with pytest.raises(ValueError, match="rank"):
        fit_dmdc_ranks(X[:, :-1], X[:, 1:], U, (3, 7))


def test_seed_study_equals_the_fits_one_by_one(system):
    study = seed_study(system, seeds=[0, 3], ranks=(3, 5), input_modes=("per_trajectory",))
    for i, seed in enumerate((0, 3)):
        data = paper_koopman_data(system, seed=seed, input_mode="per_trajectory")
        for rank in (3, 5):
            expected = validate(system, fit_dmdc(data.X, data.Xp, data.U, rank=rank), **VALIDATION).rmse_percent
            assert study["per_trajectory"][rank][i] == expected
