"""IPOPT's options for Problem 1 (:class:`IpoptSettings`) and its "acceptable" return status."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["IpoptSettings", "IPOPT_ACCEPTABLE"]

IPOPT_ACCEPTABLE = "Solved_To_Acceptable_Level"
"""IPOPT's status when its looser ``acceptable_*`` tolerances held for ``acceptable_iter`` iterations without
``tol`` being reached; CasADi reports it as success (:attr:`IpoptSettings.accept_acceptable`)."""


@dataclass(frozen=True)
class IpoptSettings:
    """IPOPT's options for Problem 1 (CasADi's ``nlpsol`` plugin ``"ipopt"``); variants by :func:`dataclasses.replace`,
    ValueError for a field of the wrong type or range."""

    max_iter: int = 200
    """Largest number of IPOPT iterations per solve (``ipopt.max_iter``), >= 1. Default: 200."""
    tol: float = 1e-8
    """IPOPT's relative convergence tolerance (``ipopt.tol``), > 0. Default: 1e-8."""
    print_level: int = 0
    """IPOPT's output level (``ipopt.print_level``) in 0..12; 0 prints nothing. Default: 0."""
    options: tuple[tuple[str, Any], ...] = ()
    """Further CasADi ``nlpsol`` options as (name, value) pairs, applied last, e.g.
    ``(("ipopt.mu_strategy", "adaptive"),)``. Default: none."""
    accept_acceptable: bool = True
    """Whether a status :data:`IPOPT_ACCEPTABLE` counts as success, as CasADi reports it; if False such a solve
    fails and the NMPC applies its fallback (the status is kept). Not an IPOPT option. Default: True."""

    compile_after: int | None = 50
    """Solves of one NLP (by its content, over every NMPC of this process) after which IPOPT's derivatives run as
    compiled C (:func:`~drift.control.nmpc_nlp.compiled_derivatives`; the same answers); 0 compiles at once, None
    never. Not an IPOPT option. Default: 50, so that a short run does not pay for the compilation."""

    def __post_init__(self) -> None:
        if isinstance(self.max_iter, bool) or not isinstance(self.max_iter, (int, np.integer)) or self.max_iter < 1:
            raise ValueError(f"IpoptSettings.max_iter must be an integer >= 1, got {self.max_iter!r}")
        if not (isinstance(self.tol, (int, float)) and math.isfinite(self.tol) and self.tol > 0):
            raise ValueError(f"IpoptSettings.tol must be a number > 0, got {self.tol!r}")
        if isinstance(self.print_level, bool) or self.print_level not in range(13):
            raise ValueError(f"IpoptSettings.print_level must be an integer in 0..12, got {self.print_level!r}")
        if not isinstance(self.accept_acceptable, bool):
            raise ValueError(f"IpoptSettings.accept_acceptable must be True or False, got {self.accept_acceptable!r}")
        c = self.compile_after
        if c is not None and (isinstance(c, bool) or not isinstance(c, (int, np.integer)) or c < 0):
            raise ValueError(f"IpoptSettings.compile_after must be None or an integer >= 0, got {c!r}")
        pairs = tuple(tuple(p) for p in self.options)
        if any(len(p) != 2 or not isinstance(p[0], str) for p in pairs):
            raise ValueError(f"IpoptSettings.options must be (name, value) pairs, got {self.options!r}")
        object.__setattr__(self, "options", pairs)

    def casadi_options(self) -> dict[str, Any]:
        """The options of ``casadi.nlpsol``: IPOPT silenced unless ``print_level`` says otherwise, the IPOPT fields,
        ``record_time`` (for :attr:`~drift.control.base.ControlResult.solver_time`) and ``options``."""
        return {
            "ipopt.print_level": int(self.print_level),
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.max_iter": int(self.max_iter),
            "ipopt.tol": float(self.tol),
            "record_time": True,
            **dict(self.options),
        }
