"""The disturbance observer of offset-free MPC: a constant-gain Kalman filter on the prediction model.

The filter ("current estimator" form) predicts with the model itself, f(dx^, du) + B_d d^ (the nonlinear
(15) for the NMPC, the linear (26) for the Koopman-MPC), from the input commanded at the previous step, and
corrects with the steady-state gain of the augmented linear model (:mod:`~drift.control.offset_free.gain`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..validation import finite_tuple, require_matrix
from ._step import numpy_step, require_step, step_jacobians
from .gain import ObserverGain, ObserverTuning, design_observer_gain

__all__ = ["ObserverEstimate", "Prediction", "DisturbanceObserver"]


@dataclass(frozen=True)
class ObserverEstimate:
    """The observer's estimate after one measurement.

    Attributes
    ----------
    dx : ndarray (3,)
        Estimated state deviation dx^ (m/s, rad/s, m/s).
    d : ndarray (3,)
        Estimated disturbance d^ (m/s, rad/s, m/s per sample).
    disturbance : ndarray (3,)
        B_d d^, the additive term of the prediction model (m/s, rad/s, m/s per sample).
    innovation : ndarray (3,)
        y - C dx^- of the correction (zeros at the first measurement, which initializes the estimate).
    """

    dx: np.ndarray
    d: np.ndarray
    disturbance: np.ndarray
    innovation: np.ndarray


Prediction = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""A prediction model without disturbance, (dx (3,), du (2,)) -> dx+ (3,) (NumPy)."""


@dataclass
class DisturbanceObserver:
    """Constant-gain Kalman filter for [dx; d] that predicts with the (possibly nonlinear) model.

    At each measurement y(k) after the input du(k-1):

        dx^- = predict(dx^(k-1), du(k-1)) + B_d d^(k-1),   d^- = d^(k-1),
        [dx^; d^](k) = [dx^-; d^-] + L_filter (y(k) - C dx^-).

    The first measurement initializes dx^ = C^+ y (y itself for C = I) and d^ = 0.

    Parameters
    ----------
    predict : callable (dx (3,), du (2,)) -> ndarray (3,)
        The prediction model without disturbance: :meth:`TransformedSystem.step` for the NMPC,
        A_D dx + B_D du for the Koopman-MPC.
    gain : ObserverGain
        From :func:`design_observer_gain`.
    """

    predict: Prediction
    gain: ObserverGain
    _state: np.ndarray | None = field(default=None, init=False, repr=False)

    @classmethod
    def from_system(cls, system, tuning: ObserverTuning | None = None) -> DisturbanceObserver:
        """Observer of the NMPC: predicts with ``system.step`` (15), gain from ``system.linearize()`` (22).

        Parameters
        ----------
        system : TransformedSystem
            The NMPC's prediction model and design reference.
        tuning : ObserverTuning, optional
            Noise levels of the gain; ``ObserverTuning()`` by default.

        Returns
        -------
        DisturbanceObserver
        """
        A, _ = system.linearize()
        return cls(system.step, design_observer_gain(A, tuning))

    @classmethod
    def from_step(cls, step: ca.Function, tuning: ObserverTuning | None = None) -> DisturbanceObserver:
        """Observer that predicts with a CasADi map, e.g. the NMPC's :meth:`~drift.control.nmpc.NMPC.prediction_step`.

        The gain is designed for the Jacobian of ``step`` at the origin.

        Parameters
        ----------
        step : casadi.Function
            f(dx[3], du[2]) -> dx+[3] in deviation coordinates (m/s, rad/s, m/s; N), with f(0, 0) = 0.
        tuning : ObserverTuning, optional
            Noise levels of the gain; ``ObserverTuning()`` by default.

        Returns
        -------
        DisturbanceObserver

        Raises
        ------
        ValueError
            ``step`` is not a casadi.Function (dx[3], du[2]) -> dx+[3].
        """
        step = require_step(step)
        return cls(numpy_step(step), design_observer_gain(step_jacobians(step)[0], tuning))

    @classmethod
    def from_linear(cls, A: np.ndarray, B: np.ndarray, tuning: ObserverTuning | None = None) -> DisturbanceObserver:
        """Observer of a linear prediction model dx+ = A dx + B du, e.g. (A_D, B_D) of the DMDc model (26).

        Parameters
        ----------
        A : ndarray (3, 3)
            State matrix.
        B : ndarray (3, 2)
            Input matrix (per N).
        tuning : ObserverTuning, optional
            Noise levels of the gain; ``ObserverTuning()`` by default.

        Returns
        -------
        DisturbanceObserver
        """
        A = require_matrix("A", A, (3, 3))
        B = require_matrix("B", B, (3, 2))
        return cls(lambda dx, du: A @ dx + B @ du, design_observer_gain(A, tuning))

    def reset(self) -> None:
        """Forget the estimate: the next measurement initializes it (d^ = 0)."""
        self._state = None

    @property
    def initialized(self) -> bool:
        """Whether a measurement has been taken since the last :meth:`reset`."""
        return self._state is not None

    def _estimate(self, innovation: np.ndarray) -> ObserverEstimate:
        n = self.gain.n
        d = self._state[n:].copy()
        return ObserverEstimate(self._state[:n].copy(), d, self.gain.B_d @ d, innovation)

    def update(self, y: np.ndarray, du_prev: np.ndarray | None = None) -> ObserverEstimate:
        """Take the measurement y(k) after the input du(k-1) and return the corrected estimate.

        Parameters
        ----------
        y : ndarray (3,)
            Measured output C dx(k) (the state deviation for C = I; m/s, rad/s, m/s).
        du_prev : ndarray (2,), optional
            The input deviation commanded at the previous step (N); not used (and may be None) at the
            first measurement after :meth:`reset`, required afterwards.

        Returns
        -------
        ObserverEstimate

        Raises
        ------
        ValueError
            ``y`` or ``du_prev`` not finite vectors of 3 and 2 entries, or ``du_prev`` missing after the
            first measurement, or a prediction that is not a finite 3-vector.
        """
        C, n = self.gain.C, self.gain.n
        y = np.asarray(finite_tuple(y, C.shape[0], "measurement y"))
        if self._state is None:
            self._state = np.r_[np.linalg.pinv(C) @ y, np.zeros(self.gain.A_aug.shape[0] - n)]
            return self._estimate(np.zeros_like(y))
        if du_prev is None:
            raise ValueError("du_prev (the input commanded at the previous step) is needed after the first measurement")
        du = np.asarray(finite_tuple(du_prev, 2, "previous input du_prev"))
        x_hat, d_hat = self._state[:n], self._state[n:]
        pred = np.asarray(self.predict(x_hat, du), dtype=float)
        if pred.shape != (n,) or not np.isfinite(pred).all():
            raise ValueError(f"the prediction model returned {pred!r} at dx^ = {x_hat}, du = {du}")
        prior = np.concatenate([pred + self.gain.B_d @ d_hat, d_hat])
        innovation = y - C @ prior[:n]
        self._state = prior + self.gain.L_filter @ innovation
        return self._estimate(innovation)
