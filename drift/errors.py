"""Exceptions of :mod:`drift`; bad arguments raise :class:`ValueError` or :class:`TypeError` naming the value."""

from __future__ import annotations

__all__ = ["DomainError"]


class DomainError(ValueError):
    """A state or input outside the domain of the model (1): v_x <= 0 (the slip angles (3) divide by it) or not finite.

    :func:`drift.simulation.simulate` catches it and ends the run with ``terminated`` set.
    """
