"""DMDc fit (27)-(32), snapshot generation and the validation RMSE (42)."""

import re

import numpy as np
import pytest
from pydmd import DMDc

from drift.koopman.dmdc import fit_dmdc, fit_dmdc_ranks, generate_snapshots, rmse_percent, validate
from drift.scenarios import KOOPMAN_REFERENCE, paper_koopman_data, reference_system
from drift.scenarios.paper import DMDC_INPUT_BOX, DMDC_STATE_BOX, DMDC_VALIDATION_DX0, DMDC_VALIDATION_STEPS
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


def _truncated_svd_fit(X, Xp, U, p, scale=None):
    """G = [A, B] of (30) written out: X' V~ S~^-1 U~' with the rank-p SVD of Psi = [X; U] (rows over scale)."""
    psi = np.vstack([X, U])
    scale = np.ones(psi.shape[0]) if scale is None else scale
    W, S, Vt = np.linalg.svd(psi / scale[:, None], full_matrices=False)
    n = X.shape[0]
    G_scaled = (Xp / scale[:n, None]) @ Vt[:p].T @ np.diag(1.0 / S[:p]) @ W[:, :p].T
    return scale[:n, None] * G_scaled / scale[None, :]


def test_full_rank_fit_is_the_least_squares_solution(rng):
    _, _, X, U = _linear_data(rng, noise=1e-3)
    X0, X1 = X[:, :-1], X[:, 1:]
    psi = np.vstack([X0, U])
    G = np.linalg.lstsq(psi.T, X1.T, rcond=None)[0].T  # min ||X' - G Psi||_F
    for normalize in (False, True):  # least squares at full rank does not depend on a row scaling of Psi
        models = fit_dmdc_ranks(X0, X1, U, (None, 5), normalize=normalize)
        for rank in (None, 5):
            np.testing.assert_allclose(np.hstack([models[rank].A_D, models[rank].B_D]), G, rtol=0, atol=1e-10)
            assert models[rank].rank == 5 and models[rank].output_rank is None


def test_truncated_fit_is_the_written_out_formula(rng):
    _, _, X, U = _linear_data(rng, noise=1e-3)
    X0, X1 = X[:, :-1], X[:, 1:]
    scale = np.sqrt(np.mean(np.vstack([X0, U]) ** 2, axis=1))
    for normalize, row_scale in ((False, None), (True, scale)):
        models = fit_dmdc_ranks(X0, X1, U, (3, 4), normalize=normalize)
        for p in (3, 4):
            expected = _truncated_svd_fit(X0, X1, U, p, row_scale)
            # same SVD in another order of operations: round-off of entries of size ~1
            np.testing.assert_allclose(np.hstack([models[p].A_D, models[p].B_D]), expected, rtol=0, atol=1e-10)
    with pytest.raises(ValueError, match="rank"):
        fit_dmdc_ranks(X0, X1, U, (3, 7))


@pytest.mark.parametrize("rank", [None, 3, 4])
@pytest.mark.parametrize("normalize", [False, True])
def test_output_truncation_with_r_equal_n_is_no_truncation(rng, rank, normalize):
    _, _, X, U = _linear_data(rng, noise=1e-3)
    plain = fit_dmdc(X[:, :-1], X[:, 1:], U, rank=rank, normalize=normalize)
    full_r = fit_dmdc(X[:, :-1], X[:, 1:], U, rank=rank, normalize=normalize, output_rank=3)
    # U^_3 is orthogonal: U^ U^' = I up to round-off
    np.testing.assert_allclose(full_r.A_D, plain.A_D, rtol=0, atol=1e-12)
    np.testing.assert_allclose(full_r.B_D, plain.B_D, rtol=0, atol=1e-12)
    assert full_r.output_rank == 3 and full_r.output_basis.shape == (3, 3) and plain.output_rank is None


def test_output_truncation_is_proctors_reduced_order_model(rng):
    _, _, X, U = _linear_data(rng, noise=1e-3)
    X0, X1 = X[:, :-1], X[:, 1:]
    n, p, r = 3, 4, 2
    # Proctor, Brunton & Kutz (2016), eqs. of the reduced-order model, written out
    W, S, Vt = np.linalg.svd(np.vstack([X0, U]), full_matrices=False)
    core = X1 @ Vt[:p].T @ np.diag(1.0 / S[:p])
    U_hat = np.linalg.svd(X1, full_matrices=False)[0][:, :r]
    A_tilde = U_hat.T @ core @ W[:n, :p].T @ U_hat
    B_tilde = U_hat.T @ core @ W[n:, :p].T
    model = fit_dmdc(X0, X1, U, rank=p, output_rank=r)
    basis = model.output_basis
    assert basis.shape == (n, r) and model.output_rank == r
    signs = np.sign(np.sum(basis * U_hat, axis=0))  # singular vectors are defined up to sign
    np.testing.assert_allclose(basis * signs, U_hat, rtol=0, atol=1e-12)
    np.testing.assert_allclose(basis.T @ model.A_D @ basis, np.diag(signs) @ A_tilde @ np.diag(signs), atol=1e-12)
    np.testing.assert_allclose(basis.T @ model.B_D, np.diag(signs) @ B_tilde, atol=1e-12)
    # the full-state model lives in the output subspace
    np.testing.assert_allclose(model.A_D, U_hat @ A_tilde @ U_hat.T, atol=1e-12)
    np.testing.assert_allclose(model.B_D, U_hat @ B_tilde, atol=1e-12)


@pytest.mark.parametrize("bad", [3.5, 3.0, True, "3", np.float64(2.0)])
def test_non_integer_ranks_raise_naming_the_value(rng, bad):
    _, _, X, U = _linear_data(rng)
    with pytest.raises(ValueError, match=r"rank p~ must be an integer in 1\.\.5, got " + re.escape(repr(bad))):
        fit_dmdc(X[:, :-1], X[:, 1:], U, rank=bad)
    with pytest.raises(ValueError, match=r"output_rank r must be an integer in 1\.\.3, got " + re.escape(repr(bad))):
        fit_dmdc(X[:, :-1], X[:, 1:], U, output_rank=bad)
    with pytest.raises(ValueError, match=re.escape(repr(bad))):
        fit_dmdc_ranks(X[:, :-1], X[:, 1:], U, (3, bad))
    assert fit_dmdc(X[:, :-1], X[:, 1:], U, rank=np.int64(4), output_rank=np.int32(3)).rank == 4


def test_output_rank_out_of_range_or_rank_deficient_raises(rng):
    _, _, X, U = _linear_data(rng)
    for r in (0, 4):
        with pytest.raises(ValueError, match=f"output_rank r = {r} is not in 1..3"):
            fit_dmdc(X[:, :-1], X[:, 1:], U, output_rank=r)
    X1 = X[:, 1:].copy()
    X1[2] = X1[0]  # X'_D of rank 2
    with pytest.raises(ValueError, match="X'_D has numerical rank 2 < output_rank r = 3"):
        fit_dmdc(X[:, :-1], X1, U, output_rank=3)
    assert fit_dmdc(X[:, :-1], X1, U, output_rank=2).output_rank == 2


def test_paper_data_output_space_reading_equals_the_untruncated_fit(system):
    data = paper_koopman_data(system, seed=0)
    plain = fit_dmdc(data.X, data.Xp, data.U)
    output = fit_dmdc(data.X, data.Xp, data.U, output_rank=3)  # "p~ = 3" read as the output space
    # entries of B_D are ~1e-5 per N: compare relative to the largest entry
    np.testing.assert_allclose(output.A_D, plain.A_D, rtol=0, atol=1e-12)
    np.testing.assert_allclose(output.B_D, plain.B_D, rtol=0, atol=1e-12 * np.max(np.abs(plain.B_D)))


def test_seed_study_equals_the_fits_one_by_one(system):
    study = seed_study(system, seeds=[0, 3], ranks=(3, 5), input_modes=("per_trajectory",))
    for i, seed in enumerate((0, 3)):
        data = paper_koopman_data(system, seed=seed, input_mode="per_trajectory")
        for rank in (3, 5):
            expected = validate(system, fit_dmdc(data.X, data.Xp, data.U, rank=rank), **VALIDATION).rmse_percent
            assert study["per_trajectory"][rank][i] == expected
