"""DMDc, eqs. (26)-(32): the linear model dx(k+1) = A_D dx(k) + B_D du(k) fitted to snapshots of (15); its check (42).

States are deviations (dv_y, dgamma, dv_x) in (m/s, rad/s, m/s), inputs (dF_yf, dF_xr) in N, one sample per column
of X, X' (n, M) and U (m, M).  :func:`fit_dmdc` truncates the SVD of Psi_D = [X; U] (29) to rank p (the paper's p~)
and, optionally, that of X' to rank r (Proctor, Brunton & Kutz, SIAM J. Appl. Dyn. Syst. 15(1), 2016): with the
leading left singular vectors U^_r (n, r) of X' and [G_1 G_2] = X' V~ S~^-1 U~' the fit (30)-(32),
A_D = U^_r U^_r' G_1 U^_r U^_r' and B_D = U^_r U^_r' G_2.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..reprs import short_repr
from ..vehicle.transformed import TransformedSystem

__all__ = [
    "InputMode",
    "INPUT_MODES",
    "SnapshotData",
    "DMDcModel",
    "ValidationResult",
    "generate_snapshots",
    "fit_dmdc_ranks",
    "fit_dmdc",
    "rmse_percent",
    "true_trajectory",
    "validate_trajectory",
    "validate",
]

InputMode = Literal["per_step", "per_trajectory"]
"""How the data's random inputs are drawn: afresh at each step, or one held over each trajectory."""

INPUT_MODES: tuple[str, ...] = ("per_step", "per_trajectory")
"""The values of :data:`InputMode`."""


@dataclass(frozen=True)
class SnapshotData:
    """Snapshot matrices (27), trajectory by trajectory (time within a trajectory), and their recipe."""

    __repr__ = short_repr

    X: np.ndarray
    """States X_D (3, M), (27a); M = n_trajectories * n_snapshots."""
    Xp: np.ndarray
    """Successors X'_D (3, M), (27b)."""
    U: np.ndarray
    """Inputs U_D (2, M), (27c)."""
    seed: int
    """Seed of ``numpy.random.default_rng`` that drew the data."""
    n_trajectories: int
    """Number of trajectories."""
    n_snapshots: int
    """Snapshot pairs per trajectory."""
    input_mode: str
    """One of :data:`INPUT_MODES`."""


@dataclass(frozen=True)
class DMDcModel:
    """Linear model (26) fitted by :func:`fit_dmdc`."""

    __repr__ = short_repr

    A_D: np.ndarray
    """State matrix (n, n), (31)."""
    B_D: np.ndarray
    """Input matrix (n, m), (32)."""
    rank: int
    """Truncation p of Psi_D (29)."""
    singular_values: np.ndarray
    """All singular values of Psi_D (row-scaled with ``normalize``), descending."""
    output_rank: int | None = None
    """Truncation r of X', or None (none: the paper's (30)-(32))."""
    output_basis: np.ndarray | None = None
    """U^_r (n, r) or None; the reduced-order model is A~ = U^_r' A_D U^_r, B~ = U^_r' B_D."""

    def step(self, dx: np.ndarray, du: np.ndarray) -> np.ndarray:
        """dx(k+1) = A_D dx(k) + B_D du(k), eq. (26), vectorized over leading axes.

        Parameters
        ----------
        dx, du : array_like (..., n), (..., m)
        """
        return np.asarray(dx, float) @ self.A_D.T + np.asarray(du, float) @ self.B_D.T

    def predict(self, dx0: Sequence[float], du: np.ndarray) -> np.ndarray:
        """States dx(0..N) of (26), shape (N+1, n), from dx0 under the inputs du.

        Parameters
        ----------
        dx0, du : array_like (n,), (N, m)
            Initial deviation and the inputs du(0..N-1), one row per step.
        """
        du = np.asarray(du, float).reshape(-1, self.B_D.shape[1])
        xs = [np.asarray(dx0, float).reshape(self.A_D.shape[0])]
        for u in du:
            xs.append(self.step(xs[-1], u))
        return np.array(xs)

    @property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of A_D."""
        return np.linalg.eigvals(self.A_D)

    def controllability_rank(self) -> int:
        """Rank of [B_D, A_D B_D, ..., A_D^(n-1) B_D] (n: controllable)."""
        n = self.A_D.shape[0]
        blocks = [self.B_D]
        for _ in range(n - 1):
            blocks.append(self.A_D @ blocks[-1])
        return int(np.linalg.matrix_rank(np.hstack(blocks)))


@dataclass(frozen=True)
class ValidationResult:
    """Open-loop comparison of (26) with (15), Fig. 11."""

    __repr__ = short_repr

    x_true: np.ndarray
    """States (N+1, 3) of (15)."""
    x_dmdc: np.ndarray
    """States (N+1, 3) of (26) from the same dx(0)."""
    rmse_percent: float
    """Relative RMSE (42) over k = 1..N (%)."""


def _box(box: Sequence[Sequence[float]], n: int, what: str) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = (np.asarray(v, float).reshape(n) for v in box)
    if np.any(lo > hi):
        raise ValueError(f"{what}: lower bound {lo} exceeds upper bound {hi}")
    return lo, hi


def generate_snapshots(
    system: TransformedSystem,
    n_trajectories: int,
    n_snapshots: int,
    state_box: Sequence[Sequence[float]],
    input_box: Sequence[Sequence[float]],
    seed: int = 0,
    input_mode: InputMode = "per_step",
) -> SnapshotData:
    """Trajectories of (15) from random initial states under random inputs, stacked into (27); ValueError for a
    count below 1, a bad box or ``input_mode``, drift.errors.DomainError if a trajectory leaves the model's domain.

    Parameters
    ----------
    system : TransformedSystem
        The system (15) (reference v_x = 30 m/s in Section 4.2).
    n_trajectories, n_snapshots : int
        Trajectories and snapshot pairs M per trajectory, >= 1 (200 and 80 in the paper).
    state_box, input_box : (lower, upper)
        Uniform sampling boxes of dx(0) and du.
    seed, input_mode : int, InputMode
        Seed of ``numpy.random.default_rng`` (default 0) and the input recipe (default "per_step").
    """
    if n_trajectories < 1 or n_snapshots < 1:
        raise ValueError(f"need n_trajectories >= 1 and n_snapshots >= 1, got {n_trajectories}, {n_snapshots}")
    if input_mode not in INPUT_MODES:
        raise ValueError(f"input_mode must be one of {INPUT_MODES}, got {input_mode!r}")
    xlo, xhi = _box(state_box, 3, "state_box")
    ulo, uhi = _box(input_box, 2, "input_box")
    rng = np.random.default_rng(seed)
    dx = rng.uniform(xlo, xhi, size=(n_trajectories, 3))
    held = rng.uniform(ulo, uhi, size=(n_trajectories, 2)) if input_mode == "per_trajectory" else None
    X, Xp, U = [], [], []
    for _ in range(n_snapshots):
        du = held if held is not None else rng.uniform(ulo, uhi, size=(n_trajectories, 2))
        nxt = system.step(dx, du)
        X.append(dx)
        U.append(du)
        Xp.append(nxt)
        dx = nxt
    # column order: trajectory by trajectory, time within trajectory
    stack = lambda seq: np.transpose(np.array(seq), (1, 0, 2)).reshape(-1, seq[0].shape[1]).T  # noqa: E731
    return SnapshotData(stack(X), stack(Xp), stack(U), int(seed), int(n_trajectories), int(n_snapshots), input_mode)


def _require_rank(value: object, name: str, symbol: str, hi: int, what: str) -> int:
    """``value`` as an int in 1..hi, or ValueError naming it (bools and non-integers included)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} {symbol} must be an integer in 1..{hi}, got {value!r} ({type(value).__name__})")
    if not 1 <= int(value) <= hi:
        raise ValueError(f"{name} {symbol} = {int(value)} is not in 1..{hi} for {what}")
    return int(value)


def fit_dmdc(
    X: np.ndarray,
    Xp: np.ndarray,
    U: np.ndarray,
    rank: int | None = None,
    rtol: float = 1e-10,
    normalize: bool = False,
    output_rank: int | None = None,
) -> DMDcModel:
    """A_D, B_D of (26) by DMDc, eqs. (28)-(32), truncated as the module docstring says; ValueError for mismatched
    shapes, non-finite data, a bad rank, or data of numerical rank below ``rank`` or ``output_rank`` (or, with
    ``normalize``, a zero row of Psi_D).

    Parameters
    ----------
    X, Xp, U : ndarray (n, M), (n, M), (m, M)
        Snapshots, successors and inputs (27).
    rank, output_rank : int, optional
        Truncations p of Psi_D, in 1..min(n + m, M) (the paper states p~ = 3), and r of X', in 1..n.  Default:
        None (none: p = n + m; r = n gives the same model up to round-off).
    rtol : float
        Singular values below ``rtol * sigma_max`` count as zero.  Default: 1e-10.
    normalize : bool
        Scale each row of Psi_D and X' by its RMS before the SVDs (undone in A_D, B_D), so that a truncation
        treats states and inputs (N) alike; not in the paper.  Default: False.
    """
    return fit_dmdc_ranks(X, Xp, U, (rank,), rtol, normalize, output_rank)[rank]


def fit_dmdc_ranks(
    X: np.ndarray,
    Xp: np.ndarray,
    U: np.ndarray,
    ranks: Sequence[int | None],
    rtol: float = 1e-10,
    normalize: bool = False,
    output_rank: int | None = None,
) -> dict[int | None, DMDcModel]:
    """:func:`fit_dmdc` for several truncations p of the same data, from one SVD: ``{rank: DMDcModel}``.

    Parameters
    ----------
    X, Xp, U, rtol, normalize, output_rank
        As :func:`fit_dmdc` (also the errors), shared by all models.
    ranks : sequence of int or None
        The truncations, each as ``rank`` of :func:`fit_dmdc`.
    """
    X, Xp, U = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (X, Xp, U))
    n, M = X.shape
    if Xp.shape != X.shape:
        raise ValueError(f"X' must have the shape of X {X.shape}, got {Xp.shape}")
    if U.ndim != 2 or U.shape[1] != M:
        raise ValueError(f"U must have {M} columns like X, got shape {U.shape}")
    for name, a in (("X", X), ("X'", Xp), ("U", U)):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"snapshot matrix {name} contains non-finite values")
    m = U.shape[0]
    psi = np.vstack([X, U])
    truncations = {}
    for rank in ranks:
        what = f"Psi_D of shape {psi.shape}: min(n+m, M) = {min(n + m, M)}"
        truncations[rank] = _require_rank(n + m if rank is None else rank, "rank", "p~", min(n + m, M), what)
    r = None if output_rank is None else _require_rank(output_rank, "output_rank", "r", n, f"X'_D with n = {n} rows")
    scale = np.sqrt(np.mean(psi**2, axis=1)) if normalize else np.ones(n + m)
    if np.any(scale == 0):
        raise ValueError(
            f"snapshot data are rank-deficient: rows {np.flatnonzero(scale == 0).tolist()} of Psi_D are zero"
        )
    psi = psi / scale[:, None]
    Uu, s, Vt = np.linalg.svd(psi, full_matrices=False)
    numerical_rank = int(np.sum(s > rtol * s[0])) if s[0] > 0 else 0
    basis = None
    if r is not None:  # output space: X'_D (row-scaled like Psi_D) ~ U^ S^ V^'
        Uh, sh, _ = np.linalg.svd(Xp / scale[:n, None], full_matrices=False)
        out_rank = int(np.sum(sh > rtol * sh[0])) if sh[0] > 0 else 0
        if out_rank < r:
            raise ValueError(
                f"snapshot data are rank-deficient: X'_D has numerical rank {out_rank} < output_rank r = {r} "
                f"(singular values {np.array2string(sh, precision=3)})"
            )
        basis = Uh[:, :r]
    out = {}
    for rank, p in truncations.items():
        if numerical_rank < p:
            raise ValueError(
                f"snapshot data are rank-deficient: Psi_D has numerical rank {numerical_rank} < p~ = {p} "
                f"(singular values {np.array2string(s, precision=3)}); excite all states and inputs"
            )
        # (30): G_D = X' V~ Sigma~^-1 U~^T; (31)-(32) split U~ = [U~1; U~2]
        G = Xp / scale[:n, None] @ Vt[:p].T @ np.diag(1.0 / s[:p]) @ Uu[:, :p].T
        if basis is not None:
            # Proctor et al.: A~ = U^' G U~1-part U^, B~ = U^' G U~2-part; full state by U^ A~ U^', U^ B~
            A_t = basis.T @ G[:, :n] @ basis
            B_t = basis.T @ G[:, n:]
            G = np.hstack([basis @ A_t @ basis.T, basis @ B_t])
        G = scale[:n, None] * G / scale[None, :]  # undo the scaling: Xp = diag(s_x) G~ diag(1/s) Psi
        out[rank] = DMDcModel(A_D=G[:, :n], B_D=G[:, n:], rank=p, singular_values=s, output_rank=r, output_basis=basis)
    return out


def rmse_percent(x_pred: np.ndarray, x_true: np.ndarray) -> float:
    """Relative RMSE (42) in %, 100 ||x_pred - x_true|| / ||x_true|| over all entries of the rows k = 1..N given.

    Parameters
    ----------
    x_pred, x_true : array_like (N, 3)
        States predicted by (26) and of (15); ValueError if the shapes differ or ``x_true`` is zero.
    """
    x_pred, x_true = np.asarray(x_pred, float), np.asarray(x_true, float)
    if x_pred.shape != x_true.shape:
        raise ValueError(f"prediction shape {x_pred.shape} differs from truth shape {x_true.shape}")
    den = np.sqrt(np.sum(x_true**2))
    if den == 0:
        raise ValueError("eq. (42) is undefined: the true trajectory is identically zero")
    return float(100.0 * np.sqrt(np.sum((x_pred - x_true) ** 2)) / den)


def validate(
    system: TransformedSystem,
    model: DMDcModel,
    dx0: Sequence[float],
    n_steps: int,
    du: Sequence[float] = (0.0, 0.0),
) -> ValidationResult:
    """Compare (26) with (15) from ``dx0`` under a constant input: Fig. 11 and eq. (42).  ValueError for
    ``n_steps < 1`` or a true trajectory that is zero, drift.errors.DomainError if it leaves the model's domain.

    Parameters
    ----------
    system, model : TransformedSystem, DMDcModel
        The truth (15) and the fitted model (26).
    dx0, n_steps, du : sequence of 3 floats, int, sequence of 2 floats
        Initial deviation ([1, 0.1, -1] in the paper), horizon N >= 1 (15) and the constant input (default zero).
    """
    return validate_trajectory(true_trajectory(system, dx0, n_steps, du), model, du)


def true_trajectory(system: TransformedSystem, dx0: Sequence[float], n_steps: int, du: Sequence[float]) -> np.ndarray:
    """States (n_steps + 1, 3) of (15) from dx0 under the constant input du, the truth of Fig. 11.

    Parameters
    ----------
    system, dx0, n_steps, du
        As :func:`validate`; ValueError if ``n_steps`` < 1.
    """
    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps}")
    du = np.asarray(du, float).reshape(2)
    xt = [np.asarray(dx0, float).reshape(3)]
    for _ in range(n_steps):
        xt.append(system.step(xt[-1], du))
    return np.array(xt)


def validate_trajectory(x_true: np.ndarray, model: DMDcModel, du: Sequence[float]) -> ValidationResult:
    """:func:`validate` against a given true trajectory ``x_true`` (N+1, 3) of (15) under the constant input ``du``.

    Parameters
    ----------
    x_true, model, du
        The truth (e.g. from :func:`true_trajectory`), and as :func:`validate`.
    """
    du = np.asarray(du, float).reshape(2)
    n_steps = len(x_true) - 1
    x_dmdc = model.predict(x_true[0], np.tile(du, (n_steps, 1)))
    return ValidationResult(x_true, x_dmdc, rmse_percent(x_dmdc[1:], x_true[1:]))
