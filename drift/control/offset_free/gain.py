"""The augmented disturbance model of offset-free MPC, its detectability and its steady-state Kalman gain::

    [dx; d](k+1) = [[A, B_d], [0, I]] [dx; d](k) + [B; 0] du(k),    y(k) = [C, 0] [dx; d](k)

(Pannocchia & Rawlings 2003; Maeder, Borrelli & Morari 2009), with (A, B) the linearization at the design
reference ((22), or (A_D, B_D) of (26)): A (n, n), C (p, n) and B_d (n, n_d), the identities by default. The gain
is python-control's ``dlqe`` for :class:`ObserverTuning`; bad shapes raise ValueError.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..validation import finite_tuple, require_matrix

__all__ = [
    "ObserverTuning",
    "Detectability",
    "augmented_model",
    "detectability",
    "ObserverGain",
    "design_observer_gain",
]


def _positive(values: tuple[float, ...], what: str, allow_zero: bool = False) -> tuple[float, ...]:
    bad = [v for v in values if (v < 0 if allow_zero else v <= 0)]
    if bad:
        raise ValueError(f"{what} must be {'>= 0' if allow_zero else '> 0'} in every component, got {values}")
    return values


@dataclass(frozen=True)
class ObserverTuning:
    """Noise levels the disturbance observer is designed for (standard deviations per sample); only the ratios of the
    process to the measurement levels shape the gain. A larger ``disturbance_std`` removes an offset sooner and passes
    more noise into the target; notebook 11, cell "2. Offset-free tracking under model mismatch", prints the error
    spectral radius of the defaults. ValueError for values not finite or of the wrong sign."""

    measurement_std: tuple[float, ...] = (0.05, 0.005, 0.05)
    """sigma_v of the measured [v_y, gamma, v_x] (m/s, rad/s, m/s), > 0: a GNSS/INS velocity and a yaw-rate gyro,
    the size of the tolerances of :meth:`drift.simulation.ClosedLoopResult.converged`. Default: (0.05, 0.005, 0.05)."""
    state_std: tuple[float, ...] = (2.5e-3, 2.5e-4, 2.5e-3)
    """sigma_w, white model error on each state per sample, >= 0. Default: 5 % of the default ``measurement_std``."""
    disturbance_std: tuple[float, ...] = (1.5e-4, 1.5e-5, 1.5e-4)
    """sigma_d of the random walk d(k+1) = d(k) + w_d(k) that models the constant disturbance, > 0 (with 0 the Riccati
    equation has no stabilizing solution). Default: 0.3 % of the default ``measurement_std``."""

    def __post_init__(self) -> None:
        for name, zero in (("measurement_std", False), ("state_std", True), ("disturbance_std", False)):
            v = _positive(finite_tuple(getattr(self, name), 3, f"ObserverTuning.{name}"), name, zero)
            object.__setattr__(self, name, v)

    @property
    def process_covariance(self) -> np.ndarray:
        """QN = diag(sigma_w^2, sigma_d^2) (6, 6) of the augmented state [dx; d]."""
        return np.diag(np.square(np.r_[self.state_std, self.disturbance_std]))

    @property
    def measurement_covariance(self) -> np.ndarray:
        """RN = diag(sigma_v^2) (3, 3) of the measurement."""
        return np.diag(np.square(self.measurement_std))


def augmented_model(A: np.ndarray, C: np.ndarray | None = None, B_d: np.ndarray | None = None) -> tuple:
    """The augmented pair (A_aug, C_aug) = ([[A, B_d], [0, I]], [C, 0]) of the disturbance model.

    Parameters
    ----------
    A, C, B_d : ndarray; C and B_d optional
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0] if A.ndim == 2 else -1
    A = require_matrix("A", A, (n, n))
    C = np.eye(n) if C is None else np.asarray(C, dtype=float)
    C = require_matrix("C", C, (C.shape[0] if C.ndim == 2 else -1, n))
    B_d = np.eye(n) if B_d is None else np.asarray(B_d, dtype=float)
    B_d = require_matrix("B_d", B_d, (n, B_d.shape[1] if B_d.ndim == 2 else -1))
    nd = B_d.shape[1]
    A_aug = np.block([[A, B_d], [np.zeros((nd, n)), np.eye(nd)]])
    return A_aug, np.hstack([C, np.zeros((C.shape[0], nd))])


def _rank(M: np.ndarray) -> int:
    return int(np.linalg.matrix_rank(M))


@dataclass(frozen=True)
class Detectability:
    """Detectability of the augmented pair (Pannocchia & Rawlings 2003, Lemma 1): (A, C) detectable and
    rank [A - I, B_d; C, 0] = n + n_d, which holds for every A with B_d = C = I."""

    rank: int
    """Rank of [A - I, B_d; C, 0]."""
    required: int
    """n + n_d."""
    undetectable_modes: tuple[complex, ...]
    """Eigenvalues of A with |lambda| >= 1 that C does not see (PBH test)."""

    @property
    def detectable(self) -> bool:
        """Both conditions hold."""
        return self.rank == self.required and not self.undetectable_modes

    @property
    def text(self) -> str:
        """The test in words, for error messages and reports."""
        modes = ", ".join(f"{m:.4g}" for m in self.undetectable_modes) or "none"
        return (
            f"rank [A - I, B_d; C, 0] = {self.rank} of {self.required} needed; unstable modes of A unseen by C: {modes}"
        )


def detectability(A: np.ndarray, C: np.ndarray | None = None, B_d: np.ndarray | None = None) -> Detectability:
    """Test the detectability of the augmented disturbance model; a failed test is returned, not raised.

    Parameters
    ----------
    A, C, B_d : ndarray; C and B_d optional
    """
    A_aug, C_aug = augmented_model(A, C, B_d)
    n = np.asarray(A).shape[0]
    A, C, B_d = A_aug[:n, :n], C_aug[:, :n], A_aug[:n, n:]
    nd = B_d.shape[1]
    M = np.block([[A - np.eye(n), B_d], [C, np.zeros((C.shape[0], nd))]])
    lam = np.linalg.eigvals(A)
    unseen = tuple(complex(v) for v in lam if abs(v) >= 1 - 1e-12 and _rank(np.vstack([v * np.eye(n) - A, C])) < n)
    return Detectability(_rank(M), n + nd, unseen)


@dataclass(frozen=True)
class ObserverGain:
    """Steady-state Kalman gain of the augmented model (:func:`design_observer_gain`)."""

    A_aug: np.ndarray
    """Augmented state matrix (n + n_d, n + n_d)."""
    C_aug: np.ndarray
    """Augmented output matrix (p, n + n_d)."""
    L: np.ndarray
    """Predictor-form gain of ``control.dlqe``, L = A_aug P C'(C P C' + RN)^-1."""
    L_filter: np.ndarray
    """Filter-form gain P C'(C P C' + RN)^-1 that the observer applies (A_aug L_filter = L)."""
    P: np.ndarray
    """Stationary a-priori error covariance, the Riccati solution of ``control.dlqe``."""
    tuning: ObserverTuning
    """The noise levels of the design."""
    n: int
    """Number of states n: the first n augmented states, the other n_d are the disturbance."""

    @property
    def B_d(self) -> np.ndarray:
        """Disturbance input matrix B_d (n, n_d)."""
        return self.A_aug[: self.n, self.n :]

    @property
    def C(self) -> np.ndarray:
        """Measured outputs C (p, n)."""
        return self.C_aug[:, : self.n]

    @property
    def error_matrix(self) -> np.ndarray:
        """(I - L_filter C_aug) A_aug, the error dynamics of the filter-form estimate."""
        return (np.eye(self.A_aug.shape[0]) - self.L_filter @ self.C_aug) @ self.A_aug

    @property
    def spectral_radius(self) -> float:
        """Largest |eigenvalue| of :attr:`error_matrix` (< 1: the estimation error decays)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.error_matrix))))


def design_observer_gain(
    A: np.ndarray,
    tuning: ObserverTuning | None = None,
    C: np.ndarray | None = None,
    B_d: np.ndarray | None = None,
) -> ObserverGain:
    """Steady-state Kalman gain of the augmented model with ``control.dlqe``, process noise on every augmented state;
    ValueError for p or n_d other than 3, a pair not detectable (:attr:`Detectability.text`) or no stabilizing solution.

    Parameters
    ----------
    A, C, B_d : ndarray (3, 3); C and B_d optional
    tuning : ObserverTuning, default ObserverTuning()
    """
    import control  # heavy: imported only where the gain is designed

    tuning = ObserverTuning() if tuning is None else tuning
    A = require_matrix("A", A, (3, 3))
    test = detectability(A, C, B_d)
    if not test.detectable:
        raise ValueError(f"the augmented disturbance model is not detectable: {test.text}")
    A_aug, C_aug = augmented_model(A, C, B_d)
    if C_aug.shape != (3, 6):
        raise ValueError(
            f"the observer is designed for 3 measured outputs, 3 states and 3 disturbances (the noise levels of "
            f"ObserverTuning), got C {C_aug.shape[0]}x3 and B_d 3x{C_aug.shape[1] - 3}"
        )
    QN, RN = tuning.process_covariance, tuning.measurement_covariance
    try:
        L, P, _ = control.dlqe(A_aug, np.eye(6), C_aug, QN, RN)
    except (ValueError, np.linalg.LinAlgError, control.ControlArgument) as err:
        raise ValueError(f"no stationary Kalman gain for the augmented model with {tuning}: {err}") from err
    L, P = np.asarray(L, dtype=float), np.asarray(P, dtype=float)
    L_filter = P @ C_aug.T @ np.linalg.inv(C_aug @ P @ C_aug.T + RN)
    return ObserverGain(A_aug, C_aug, L, L_filter, P, tuning, 3)
