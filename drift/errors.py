"""Exceptions raised by :mod:`drift` beyond the built-in ones.

Bad arguments raise :class:`ValueError` (or :class:`TypeError`) naming the bad
value; :class:`DomainError` is the one error a simulation can meet in the
normal course of things, when a state leaves the domain of the model.
"""

from __future__ import annotations

__all__ = ["DomainError"]


class DomainError(ValueError):
    """A state or input outside the domain where the vehicle model (1) is defined.

    Raised for a longitudinal velocity v_x <= 0 (the slip angles (3) divide by
    it) or a non-finite state or input.  :func:`drift.simulation.simulate`
    catches it and ends the run with ``terminated`` set.
    """
