"""Terminal ingredients of the quasi-infinite-horizon NMPC, Section 3.1, eqs. (21)-(24), (38).

:func:`lqr_terminal` gives the LQR gain dU = K dx of the linearization (21)-(22) (the paper's sign, (40)), Q* = Q +
K'RK and the penalty P of the Lyapunov equation (23); :func:`alpha_state_set` and :func:`alpha_input_set` the largest
levels alpha of Omega = {dx'P dx <= alpha} (24) inside the symmetric state set (38b) and with K Omega inside the
symmetric input set (38a), in closed form (LinAlgError for a singular P). The decrease condition on alpha is in
:mod:`drift.proof`. States in m/s, rad/s, m/s; inputs in N.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..reprs import short_repr
from ..vehicle.constraints import Box
from .validation import require_spd

__all__ = [
    "Controllability",
    "controllability",
    "TerminalIngredients",
    "lqr_terminal",
    "alpha_state_set",
    "alpha_input_set",
    "half_widths",
]


@dataclass(frozen=True)
class Controllability:
    """The rank test of the controllability matrix [B, AB, ..., A^(n-1)B] of (21), by its singular values."""

    singular_values: np.ndarray
    """Singular values (n,), descending (units of B)."""
    tolerance: float
    """The rank tolerance max(n, n m) eps sigma_max, numpy's ``matrix_rank`` rule."""
    rank: int
    """Number of singular values above ``tolerance``."""
    controllable: bool
    """``rank == n``."""

    @property
    def sigma_min(self) -> float:
        """Smallest singular value (units of B)."""
        return float(self.singular_values[-1])

    @property
    def text(self) -> str:
        """The test in words, for a report row."""
        relation = ">" if self.controllable else "<="
        return (
            f"sigma_min = {self.sigma_min:.3e} {relation} tolerance {self.tolerance:.1e} "
            f"(rank {self.rank} of {len(self.singular_values)})"
        )

    def as_dict(self) -> dict:
        """JSON-ready ``{"sigma_min", "sigma_max", "tolerance", "rank", "controllable"}``."""
        return {
            "sigma_min": self.sigma_min,
            "sigma_max": float(self.singular_values[0]),
            "tolerance": self.tolerance,
            "rank": self.rank,
            "controllable": self.controllable,
        }


def controllability(A: np.ndarray, B: np.ndarray) -> Controllability:
    """Rank test of [B, AB, ..., A^(n-1)B], the condition of Section 3.1 under (22) and of Section 3.2 for (26); a
    false verdict is returned, not raised (ValueError for bad shapes or a non-finite entry).

    Parameters
    ----------
    A, B : ndarray (n, n), (n, m)
        State and input matrices, e.g. A^, B^ of (22) or A_D, B_D of (26).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n = A.shape[0] if A.ndim == 2 else -1
    if A.ndim != 2 or A.shape != (n, n) or B.ndim != 2 or B.shape[0] != n:
        raise ValueError(f"A must be n x n and B n x m, got {A.shape} and {B.shape}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise ValueError("A and B must be finite")
    blocks = [B]
    for _ in range(n - 1):
        blocks.append(A @ blocks[-1])
    C = np.hstack(blocks)
    sv = np.linalg.svd(C, compute_uv=False)
    tol = float(max(C.shape) * np.finfo(float).eps * sv[0]) if sv.size else 0.0
    rank = int(np.sum(sv > tol))
    return Controllability(sv, tol, rank, bool(rank == n))


@dataclass(frozen=True)
class TerminalIngredients:
    """Terminal controller, penalty and checks of Section 3.1."""

    __repr__ = short_repr

    K: np.ndarray
    """Terminal LQR gain (2, 3) in the paper's sign, dU = K dx, eq. (40) (N s/m, N s/rad, N s/m)."""
    P: np.ndarray
    """Terminal penalty (3, 3), the solution of (23), eq. (41)."""
    Q: np.ndarray
    """State weight (3, 3) of (19b), eq. (39)."""
    R: np.ndarray
    """Input weight (2, 2) of (19b), eq. (39)."""
    Q_star: np.ndarray
    """Q* = Q + K'RK."""
    kappa: float
    """Constant kappa > 1 of (23)."""
    A_k: np.ndarray
    """Closed-loop matrix A^ + B^ K."""
    A_hat: np.ndarray
    """State matrix A^ (3, 3) of the linearization (22)."""
    B_hat: np.ndarray
    """Input matrix B^ (3, 2) of the linearization (22)."""
    controllable: bool
    """rank [B^, A^B^, A^2 B^] = 3."""
    A_hat_unstable: bool
    """A^ has an eigenvalue outside the unit circle."""
    riccati_residual: float
    """Relative residual (Frobenius norm) of the DARE."""
    lyapunov_residual: float
    """Relative residual (Frobenius norm) of (23)."""

    def V(self, dx: np.ndarray) -> np.ndarray:
        """Terminal penalty V(dx) = dx'P dx of (19c), vectorized over leading axes.

        Parameters
        ----------
        dx : array_like (..., 3)
        """
        dx = np.asarray(dx, dtype=float)
        return np.einsum("...i,ij,...j->...", dx, self.P, dx)

    def feedback(self, dx: np.ndarray) -> np.ndarray:
        """Terminal control dU = K dx (..., 2), not saturated, vectorized over leading axes.

        Parameters
        ----------
        dx : array_like (..., 3)
        """
        return np.asarray(dx, dtype=float) @ self.K.T


def lqr_terminal(
    A_hat: np.ndarray, B_hat: np.ndarray, Q: np.ndarray, R: np.ndarray, kappa: float = 1.02
) -> TerminalIngredients:
    """LQR terminal gain and penalty, eqs. (21)-(23); K in the paper's sign (python-control's ``dlqr`` gives -K).
    ValueError for bad arguments, an uncontrollable pair, an A^ + B^K not Schur stable or a P not positive definite.

    Parameters
    ----------
    A_hat, B_hat : ndarray (3, 3), (3, 2)
        Jacobians of (15) at the origin, eq. (22).
    Q, R : ndarray (3, 3), (2, 2)
        Symmetric positive-definite weights of (19b), e.g. (39).
    kappa : float > 1
        Constant of (23). Default: 1.02.
    """
    A = np.asarray(A_hat, dtype=float)
    B = np.asarray(B_hat, dtype=float)
    if A.shape != (3, 3) or B.shape != (3, 2):
        raise ValueError(f"A_hat must be 3x3 and B_hat 3x2, got {A.shape} and {B.shape}")
    Q = require_spd("Q", Q, 3)
    R = require_spd("R", R, 2)
    if not (np.isfinite(kappa) and kappa > 1):
        raise ValueError(f"kappa must be > 1 (eq. (23)), got {kappa!r}")
    test = controllability(A, B)
    controllable = test.controllable
    if not controllable:
        raise ValueError(f"(A_hat, B_hat) is not controllable: {test.text}")
    import control  # here, not at module level: python-control is slow to import

    K_ctrl, S, _ = control.dlqr(A, B, Q, R)
    K = -np.asarray(K_ctrl, dtype=float)
    S = np.asarray(S, dtype=float)
    # DARE residual A'SA - S - A'SB (R + B'SB)^-1 B'SA + Q = 0
    G = R + B.T @ S @ B
    dare = A.T @ S @ A - S - A.T @ S @ B @ np.linalg.solve(G, B.T @ S @ A) + Q
    riccati_residual = float(np.linalg.norm(dare) / np.linalg.norm(S))
    A_k = A + B @ K
    rho = float(np.max(np.abs(np.linalg.eigvals(A_k))))
    if rho >= 1:
        raise ValueError(f"A_hat + B_hat K is not Schur stable (spectral radius {rho:.6g})")
    Q_star = Q + K.T @ R @ K
    # solve_discrete_lyapunov(a, q) solves a X a' - X + q = 0; with a = A_k' this is (23).
    P = sla.solve_discrete_lyapunov(A_k.T, kappa * Q_star)
    P = 0.5 * (P + P.T)
    lyap = A_k.T @ P @ A_k - P + kappa * Q_star
    lyapunov_residual = float(np.linalg.norm(lyap) / np.linalg.norm(P))
    require_spd("P (solution of (23))", P, 3)
    return TerminalIngredients(
        K=K,
        P=P,
        Q=Q,
        R=R,
        Q_star=Q_star,
        kappa=float(kappa),
        A_k=A_k,
        A_hat=A,
        B_hat=B,
        controllable=controllable,
        A_hat_unstable=bool(np.max(np.abs(np.linalg.eigvals(A))) > 1.0),
        riccati_residual=riccati_residual,
        lyapunov_residual=lyapunov_residual,
    )


# ----------------------------------------------------------- closed-form levels
def alpha_state_set(P: np.ndarray, box: Box) -> float:
    """Largest alpha with {dx'P dx <= alpha} inside the symmetric box (38b): alpha_X = min_i b_i^2 / (P^-1)_ii.

    Parameters
    ----------
    P : ndarray (n, n)
        Symmetric positive-definite terminal penalty of (23), e.g. (41).
    box : Box
        Origin-symmetric state set {|dx_i| <= b_i}, e.g. ``system.state_set.symmetric()`` (38b).
    """
    b = half_widths(box)
    Pinv = np.linalg.inv(np.asarray(P, dtype=float))
    return float(np.min(b**2 / np.diag(Pinv)))


def alpha_input_set(P: np.ndarray, K: np.ndarray, box: Box) -> float:
    """Largest alpha with K {dx'P dx <= alpha} inside the symmetric box (38a): alpha_U = min_j b_j^2 / (K_j P^-1 K_j').

    Parameters
    ----------
    P, K : ndarray (n, n), (m, n)
        Terminal penalty of (23) and terminal gain dU = K dx, e.g. (41) and (40).
    box : Box
        Origin-symmetric input set {|dU_j| <= b_j}, e.g. ``system.input_set.symmetric()`` (38a).
    """
    b = half_widths(box)
    K = np.asarray(K, dtype=float)
    Pinv = np.linalg.inv(np.asarray(P, dtype=float))
    return float(np.min(b**2 / np.einsum("ji,ik,jk->j", K, Pinv, K)))


def half_widths(box: Box) -> np.ndarray:
    """Half-widths b (n,) > 0 of an origin-symmetric box {|z_i| <= b_i} (``Box.symmetric()``, (38)); else ValueError.

    Parameters
    ----------
    box : Box
    """
    if not np.allclose(-box.lb, box.ub):
        raise ValueError(f"box must be origin-symmetric (use Box.symmetric(), eq. (38)), got {box}")
    if np.any(box.ub <= 0):
        raise ValueError(f"box must have positive half-widths, got {box.ub}")
    return box.ub
