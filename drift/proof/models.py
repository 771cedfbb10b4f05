"""The maps a terminal level is proved for, and their names.

A level of Omega (24) is proved for one discrete map f~ (15), the ``casadi_step`` given to
:func:`drift.proof.certificate.certify_alpha`, and holds for no other. Every record of a proved level names its map
by :func:`model_name`, in this vocabulary:

- ``"clip"`` (or ``"none"``, ``"scale"``, ``"smooth_clip"``): a :class:`~drift.vehicle.transformed.TransformedSystem`'s
  own f~, one RK4 step of (11) with that reading of (4c); ``"clip"`` is the plant's and the reference's map. A
  discretization other than RK4 follows after a comma (``"clip, euler"``).
- :data:`PREDICTION_MODEL`: the map the NMPC predicts with when it rounds the rear friction circle
  (:func:`drift.control.nmpc.prediction_map`), one RK4 step of the ``"smooth_clip"`` model shifted so that
  f~(0, 0) = 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..control.nmpc import NMPC, prediction_map, smooths_prediction
from ..errors import DomainError
from ..vehicle.constraints import Box
from ..vehicle.transformed import TransformedSystem

__all__ = ["PREDICTION_MODEL", "ModelMap", "model_name", "prediction_system"]

PREDICTION_MODEL = "smooth_clip (NMPC prediction, f~(0,0) = 0)"
"""Name of the NMPC's prediction map with the rounded rear friction circle (module docstring)."""


@dataclass(frozen=True)
class ModelMap:
    """A map f~ (15) with the sets of its system and its name: what :func:`~drift.proof.certificate.certify_alpha`
    proves a level for (:func:`prediction_system`)."""

    casadi_step: ca.Function
    """f~(dx[3], du[2]) -> dx+[3]."""
    state_set: Box
    """Delta X (17b) of the system (m/s, rad/s, m/s)."""
    input_set: Box
    """Delta U (17a) of the system (N)."""
    name: str
    """Its name in the vocabulary of the module docstring."""
    _maps: dict = field(default_factory=dict, init=False, repr=False, compare=False, hash=False)

    def step(self, dx: np.ndarray, du: np.ndarray) -> np.ndarray:
        """dx(k+1) = f~(dx(k), du(k)) by ``casadi_step``, vectorized over leading axes (each point evaluated as alone);
        :class:`~drift.errors.DomainError` if a successor is not finite.

        Parameters
        ----------
        dx : ndarray (..., 3) (m/s, rad/s, m/s)
        du : ndarray (..., 2) (N)
        """
        dx, du = np.asarray(dx, float), np.asarray(du, float)
        lead = np.broadcast_shapes(dx.shape[:-1], du.shape[:-1])
        a = np.broadcast_to(dx, lead + (3,)).reshape(-1, 3).T
        b = np.broadcast_to(du, lead + (2,)).reshape(-1, 2).T
        n = a.shape[1]
        if n not in self._maps:
            self._maps[n] = self.casadi_step if n == 1 else self.casadi_step.map(n)
        out = np.array(self._maps[n](a, b).full()).T.reshape(lead + (3,))
        if not np.all(np.isfinite(out)):
            raise DomainError(f"the step of {self.name!r} leaves the model's domain (not finite): {out}")
        return out


def model_name(system: Any) -> str:
    """The name of the map ``system.casadi_step`` (module docstring); ValueError if ``system`` is neither a
    :class:`ModelMap` nor a :class:`~drift.vehicle.transformed.TransformedSystem`.

    Parameters
    ----------
    system : ModelMap or TransformedSystem
    """
    if isinstance(system, ModelMap):
        return system.name
    if isinstance(system, TransformedSystem):
        name = system.model.rear_limit
        return name if system.discretization == "rk4" else f"{name}, {system.discretization}"
    raise ValueError(f"the model of {type(system).__name__} has no name: give it with model=")


def prediction_system(source: TransformedSystem | NMPC, smooth_rear_clip: bool = True) -> ModelMap:
    """The map an NMPC predicts with and the sets of its system, named: ``source``'s own map if the NMPC does not round
    the rear friction circle, else :data:`PREDICTION_MODEL`. ValueError for another ``source``.

    Parameters
    ----------
    source : TransformedSystem or NMPC
        The NMPC's system (15), or the NMPC itself (its ``smooth_rear_clip`` replaces the argument).
    smooth_rear_clip : bool
        As for :class:`~drift.control.nmpc.NMPC`. Default: True, as there.
    """
    if isinstance(source, NMPC):
        source, smooth_rear_clip = source.system, source.smooth_rear_clip
    if not isinstance(source, TransformedSystem):
        raise ValueError(f"source must be a TransformedSystem or an NMPC, got {type(source).__name__}")
    name = PREDICTION_MODEL if smooths_prediction(source, smooth_rear_clip) else model_name(source)
    return ModelMap(prediction_map(source, smooth_rear_clip), source.state_set, source.input_set, name)
