"""Dynamic mode decomposition with control (DMDc), eqs. (26)-(32), and its validation (42).

The transformed system (15) is sampled near its reference equilibrium
(Section 4.2): random initial deviations and random input deviations give
snapshot matrices X_D, X'_D, U_D (27).  DMDc fits the linear model (26)

    dx_D(k+1) = A_D dx_D(k) + B_D du_D(k)

by a (possibly truncated) SVD of Psi_D = [X_D; U_D] (29)-(32).  The model is
checked against (15) by the relative RMSE of eq. (42).

Two truncations
---------------
Proctor, Brunton & Kutz's DMDc (SIAM J. Appl. Dyn. Syst. 15(1), 2016) truncates
two spaces separately: the input space Psi_D = [X_D; U_D] ~ U~ S~ V~' to rank p
(``rank``; the paper's (29)-(32) with p~ = p), and the output space X'_D ~ U^ S^ V^'
to rank r (``output_rank``).  With the output basis U^_r (n x r), the
reduced-order model is

    A~ = U^_r' X'_D V~ S~^-1 U~_1' U^_r,    B~ = U^_r' X'_D V~ S~^-1 U~_2',

and the full-state model returned is A_D = U^_r A~ U^_r', B_D = U^_r B~ (for
r = n, U^_r is orthogonal and this is the fit without output truncation, (31)-(32)).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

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
"""How the random inputs of the data are drawn: a fresh one each step, or one held per trajectory."""

INPUT_MODES: tuple[str, ...] = ("per_step", "per_trajectory")
"""The values of :data:`InputMode`."""


@dataclass(frozen=True)
class SnapshotData:
    """Snapshot matrices of eq. (27), all trajectories side by side.

    Attributes
    ----------
    X, Xp : ndarray (3, n_trajectories * n_snapshots)
        States dx_D and their successors (m/s, rad/s, m/s), eqs. (27a), (27b).
    U : ndarray (2, n_trajectories * n_snapshots)
        Input deviations du_D (N), eq. (27c).
    seed : int
        Seed of ``numpy.random.default_rng`` that drew the data.
    n_trajectories, n_snapshots : int
        Number of trajectories and snapshot pairs M per trajectory.
    input_mode : str
        ``"per_step"`` (a fresh random input at each step) or
        ``"per_trajectory"`` (one random input held over a trajectory).
    """

    X: np.ndarray
    Xp: np.ndarray
    U: np.ndarray
    seed: int
    n_trajectories: int
    n_snapshots: int
    input_mode: str


@dataclass(frozen=True)
class DMDcModel:
    """Linear model (26) fitted by DMDc.

    Attributes
    ----------
    A_D : ndarray (3, 3)
        State matrix, eq. (31).
    B_D : ndarray (3, 2)
        Input matrix (m/s per N, ...), eq. (32).
    rank : int
        SVD truncation rank p~ used in (29) (input space).
    singular_values : ndarray
        All singular values of Psi_D (descending).
    output_rank : int or None
        Truncation r of the output space X'_D, or None (not truncated; the paper's (30)-(32)).
    output_basis : ndarray (3, r) or None
        U^_r, the first r left singular vectors of X'_D (of the row-scaled X'_D with ``normalize``);
        the reduced-order model is A~ = U^_r' A_D U^_r, B~ = U^_r' B_D.  None without output truncation.
    """

    A_D: np.ndarray
    B_D: np.ndarray
    rank: int
    singular_values: np.ndarray
    output_rank: int | None = None
    output_basis: np.ndarray | None = None

    def step(self, dx: np.ndarray, du: np.ndarray) -> np.ndarray:
        """dx_D(k+1) = A_D dx_D(k) + B_D du_D(k), eq. (26) (vectorized over leading axes).

        Parameters
        ----------
        dx : array_like (..., 3)
            State deviations dx_D(k) (m/s, rad/s, m/s).
        du : array_like (..., 2)
            Input deviations du_D(k) (N).

        Returns
        -------
        ndarray (..., 3)
            Predicted successors dx_D(k+1) (m/s, rad/s, m/s).
        """
        return np.asarray(dx, float) @ self.A_D.T + np.asarray(du, float) @ self.B_D.T

    def predict(self, dx0: Sequence[float], du: np.ndarray) -> np.ndarray:
        """States (N+1, 3) of (26) from dx0 under the inputs du (N, 2).

        Parameters
        ----------
        dx0 : sequence of 3 floats
            Initial deviation dx_D(0) (m/s, rad/s, m/s).
        du : array_like (N, 2)
            Input deviations du_D(0..N-1) (N), one row per step (reshaped to rows of 2).

        Returns
        -------
        ndarray (N+1, 3)
            dx_D(0..N) (m/s, rad/s, m/s), starting with ``dx0``.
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
        """Rank of [B_D, A_D B_D, A_D^2 B_D] (3 means controllable)."""
        n = self.A_D.shape[0]
        blocks = [self.B_D]
        for _ in range(n - 1):
            blocks.append(self.A_D @ blocks[-1])
        return int(np.linalg.matrix_rank(np.hstack(blocks)))


@dataclass(frozen=True)
class ValidationResult:
    """Open-loop comparison of (26) with (15), Fig. 11 and eq. (42).

    Attributes
    ----------
    x_true, x_dmdc : ndarray (N+1, 3)
        Deviation states of (15) and of (26) from the same dx(0).
    rmse_percent : float
        Relative RMSE of eq. (42) over k = 1..N (%).
    """

    x_true: np.ndarray
    x_dmdc: np.ndarray
    rmse_percent: float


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
    """Sample trajectories of (15) and stack them into the matrices (27).

    All trajectories are integrated together (vectorized).

    Parameters
    ----------
    system : TransformedSystem
        The transformed system (15) (reference v_x = 30 m/s in Section 4.2).
    n_trajectories : int
        Number of trajectories (200 in the paper).
    n_snapshots : int
        Snapshot pairs M per trajectory (80 in the paper).
    seed : int
        Seed of ``numpy.random.default_rng``.
    state_box, input_box : (lower, upper)
        Uniform sampling boxes of dx(0) (m/s, rad/s, m/s) and du (N).
    input_mode : {"per_step", "per_trajectory"}
        Draw a new input at each step (persistent excitation, the default),
        or hold one input over each trajectory.

    Returns
    -------
    SnapshotData
        X_D, X'_D, U_D of (27), trajectory by trajectory (time within a trajectory), with the settings.

    Raises
    ------
    ValueError
        ``n_trajectories`` or ``n_snapshots`` < 1, a box with a lower bound above its upper bound or of
        the wrong size, or an unknown ``input_mode``.
    drift.errors.DomainError
        A trajectory leaves the model's domain (v_x <= 0 or a non-finite state).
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
    """Fit A_D, B_D of (26) by DMDc, eqs. (28)-(32).

    Parameters
    ----------
    X, Xp : ndarray (n, M)
        Snapshots and successors, eqs. (27a)-(27b).
    U : ndarray (m, M)
        Inputs, eq. (27c).
    rank : int, optional
        SVD truncation p~ of (29) (input space Psi_D); default n + m (no truncation).  The paper
        states p~ = 3.
    rtol : float
        Singular values below ``rtol * sigma_max`` count as zero.
    normalize : bool
        Scale each row of Psi_D (and X'_D) by its RMS before the SVD and undo
        the scaling in A_D, B_D.  Not in the paper; it makes a truncation
        treat states and inputs (N) alike.  ``singular_values`` are then
        those of the scaled Psi_D.
    output_rank : int, optional
        Truncation r of the output space X'_D (module docstring), in 1..n; default None (no output
        truncation, the paper's (30)-(32)).  r = n gives the model without output truncation up to
        round-off.

    Returns
    -------
    DMDcModel
        A_D (n, n) of (31), B_D (n, m) of (32), the ranks used and the singular values of Psi_D.

    Raises
    ------
    ValueError
        Mismatched shapes, non-finite data, ``rank`` outside 1..min(n+m, M) or ``output_rank``
        outside 1..n (or either not an integer, e.g. 3.5 or True), or data whose numerical rank is
        below ``rank`` (rank-deficient Psi_D) or below ``output_rank`` (rank-deficient X'_D; with
        ``normalize``, also a zero row of Psi_D).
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
    """:func:`fit_dmdc` for several truncations p~ of the same data, from one SVD (29).

    Returns ``{rank: DMDcModel}`` for each entry of ``ranks`` (None: no
    truncation); each model equals ``fit_dmdc(X, Xp, U, rank, rtol, normalize, output_rank)``.
    Raises :class:`ValueError` as :func:`fit_dmdc`.

    Parameters
    ----------
    X, Xp : ndarray (n, M)
        Snapshots and successors, eqs. (27a)-(27b) (m/s, rad/s, m/s).
    U : ndarray (m, M)
        Inputs, eq. (27c) (N).
    ranks : sequence of int or None
        SVD truncations p~ of (29), each an integer in 1..min(n+m, M); None means n + m (no truncation).
    rtol : float
        Singular values below ``rtol * sigma_max`` count as zero.  Default: 1e-10.
    normalize : bool
        Scale the rows of Psi_D by their RMS before the SVD, as in :func:`fit_dmdc`.  Default: False.
    output_rank : int, optional
        Truncation r of the output space X'_D, an integer in 1..n, shared by all models; default None
        (no output truncation).

    Returns
    -------
    dict of (int or None) to DMDcModel
        One model per entry of ``ranks``, keyed by that entry.

    Raises
    ------
    ValueError
        Mismatched shapes, non-finite data, a rank outside 1..min(n+m, M) or an ``output_rank``
        outside 1..n (or a non-integer one), data whose numerical rank is below a requested rank,
        or (with ``normalize``) a zero row of Psi_D.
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
    """Relative RMSE of eq. (42) in %, over the given samples (rows k = 1..N).

    Parameters
    ----------
    x_pred : array_like (N, 3)
        States predicted by (26), x_DMDc(1..N) (m/s, rad/s, m/s).
    x_true : array_like (N, 3)
        States of (15), x_true(1..N), same shape and units.

    Returns
    -------
    float
        100 sqrt(sum |x_pred - x_true|^2) / sqrt(sum |x_true|^2) (%).

    Raises
    ------
    ValueError
        The shapes differ, or ``x_true`` is identically zero.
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
    """Compare (26) with (15) from ``dx0`` under a constant input, Fig. 11 and eq. (42).

    Parameters
    ----------
    system : TransformedSystem
        The transformed system (15), the truth.
    model : DMDcModel
        The fitted model (26).
    dx0 : sequence of 3 floats
        Initial deviation (m/s, rad/s, m/s); [1, 0.1, -1] in the paper.
    n_steps : int
        Horizon N (15 in the paper), >= 1.
    du : sequence of 2 floats
        Constant input deviation (N); zero in the paper.

    Returns
    -------
    ValidationResult
        Both trajectories (N+1, 3) and the relative RMSE (42) over k = 1..N (%).

    Raises
    ------
    ValueError
        ``n_steps`` < 1, or a true trajectory identically zero over k = 1..N (eq. (42) undefined).
    drift.errors.DomainError
        The trajectory of (15) leaves the model's domain.
    """
    return validate_trajectory(true_trajectory(system, dx0, n_steps, du), model, du)


def true_trajectory(system: TransformedSystem, dx0: Sequence[float], n_steps: int, du: Sequence[float]) -> np.ndarray:
    """States of (15) from dx0 under a constant input, the truth of Fig. 11.

    Parameters
    ----------
    system : TransformedSystem
        The transformed system (15).
    dx0 : sequence of 3 floats
        Initial deviation (m/s, rad/s, m/s).
    n_steps : int
        Number of steps, >= 1.
    du : sequence of 2 floats
        Constant input deviation (N).

    Returns
    -------
    ndarray (n_steps + 1, 3)

    Raises
    ------
    ValueError
        ``n_steps`` < 1.
    """
    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps}")
    du = np.asarray(du, float).reshape(2)
    xt = [np.asarray(dx0, float).reshape(3)]
    for _ in range(n_steps):
        xt.append(system.step(xt[-1], du))
    return np.array(xt)


def validate_trajectory(x_true: np.ndarray, model: DMDcModel, du: Sequence[float]) -> ValidationResult:
    """Compare (26) with a given true trajectory of (15) under the same constant input, eq. (42).

    Parameters
    ----------
    x_true : ndarray (N+1, 3)
        True deviation states, e.g. from :func:`true_trajectory`.
    model : DMDcModel
        The fitted model (26).
    du : sequence of 2 floats
        The constant input deviation of ``x_true`` (N).

    Returns
    -------
    ValidationResult
    """
    du = np.asarray(du, float).reshape(2)
    n_steps = len(x_true) - 1
    x_dmdc = model.predict(x_true[0], np.tile(du, (n_steps, 1)))
    return ValidationResult(x_true, x_dmdc, rmse_percent(x_dmdc[1:], x_true[1:]))
