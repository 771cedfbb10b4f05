"""The disturbance observer of offset-free MPC: a constant-gain Kalman filter that predicts with the model itself
(the nonlinear (15) for the NMPC, the linear (26) for the Koopman-MPC), with the steady-state gain of the augmented
linear model (:mod:`~drift.control.offset_free.gain`; ``tuning`` is its ObserverTuning, ``ObserverTuning()`` by
default). Deviations in m/s, rad/s, m/s and N.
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
    """The observer's estimate after one measurement."""

    dx: np.ndarray
    """Estimated state deviation dx^ (3,)."""
    d: np.ndarray
    """Estimated disturbance d^ (3,) (per sample)."""
    disturbance: np.ndarray
    """B_d d^ (3,), the additive term of the prediction model (per sample)."""
    innovation: np.ndarray
    """y - C dx^- of the correction (zeros at the first measurement, which initializes the estimate)."""


Prediction = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""A prediction model without disturbance, (dx (3,), du (2,)) -> dx+ (3,) (NumPy)."""


@dataclass
class DisturbanceObserver:
    """Constant-gain Kalman filter for [dx; d], initialized at the first measurement to dx^ = C^+ y, d^ = 0; at each
    later measurement y(k) after the input du(k-1)::

        dx^- = predict(dx^(k-1), du(k-1)) + B_d d^(k-1),   d^- = d^(k-1),
        [dx^; d^](k) = [dx^-; d^-] + L_filter (y(k) - C dx^-).

    Parameters
    ----------
    predict : callable (dx (3,), du (2,)) -> ndarray (3,)
        The model without disturbance: ``TransformedSystem.step``, or A_D dx + B_D du.
    gain : ObserverGain
        From :func:`~drift.control.offset_free.gain.design_observer_gain`.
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
        tuning : ObserverTuning, optional
        """
        A, _ = system.linearize()
        return cls(system.step, design_observer_gain(A, tuning))

    @classmethod
    def from_step(cls, step: ca.Function, tuning: ObserverTuning | None = None) -> DisturbanceObserver:
        """Observer that predicts with a CasADi map f(dx[3], du[2]) -> dx+[3], f(0, 0) = 0 (e.g.
        :meth:`~drift.control.nmpc.NMPC.prediction_step`), its gain designed for the Jacobian at the origin.

        Parameters
        ----------
        step : casadi.Function
        tuning : ObserverTuning, optional
        """
        step = require_step(step)
        return cls(numpy_step(step), design_observer_gain(step_jacobians(step)[0], tuning))

    @classmethod
    def from_linear(cls, A: np.ndarray, B: np.ndarray, tuning: ObserverTuning | None = None) -> DisturbanceObserver:
        """Observer of a linear model dx+ = A dx + B du, e.g. (A_D, B_D) of the DMDc model (26).

        Parameters
        ----------
        A, B : ndarray (3, 3), (3, 2)
        tuning : ObserverTuning, optional
        """
        A = require_matrix("A", A, (3, 3))
        B = require_matrix("B", B, (3, 2))
        return cls(lambda dx, du: A @ dx + B @ du, design_observer_gain(A, tuning))

    def reset(self) -> None:
        """Forget the estimate: the next measurement initializes it (d^ = 0)."""
        self._state = None

    def _estimate(self, innovation: np.ndarray) -> ObserverEstimate:
        n = self.gain.n
        d = self._state[n:].copy()
        return ObserverEstimate(self._state[:n].copy(), d, self.gain.B_d @ d, innovation)

    def update(self, y: np.ndarray, du_prev: np.ndarray | None = None) -> ObserverEstimate:
        """Take the measurement y(k) after the input du(k-1) and return the corrected :class:`ObserverEstimate`;
        ValueError also for ``du_prev`` missing after the first measurement or a prediction that is not finite.

        Parameters
        ----------
        y : ndarray (3,)
            Measured output C dx(k) (the state deviation for C = I).
        du_prev : ndarray (2,), optional
            The input deviation of the previous step; unused at the first measurement after :meth:`reset`.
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
