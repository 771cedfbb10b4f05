"""IPOPT's options for Problem 1 (:class:`IpoptSettings`) and its "acceptable" return status.

"Acceptable" terminations.  IPOPT also stops, and CasADi reports success,
when its looser acceptable tolerances (``ipopt.acceptable_tol`` and the
related options) have held for ``ipopt.acceptable_iter`` consecutive
iterations (15 by default) without ``tol`` being reached; the status is then
:data:`IPOPT_ACCEPTABLE` (``"Solved_To_Acceptable_Level"``) instead of
``"Solve_Succeeded"``.  By default such a solve counts as a success
(:attr:`IpoptSettings.accept_acceptable`); with ``accept_acceptable=False`` it
fails and the NMPC's fallback is applied (:mod:`drift.control.nmpc`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["IpoptSettings", "IPOPT_ACCEPTABLE"]

IPOPT_ACCEPTABLE = "Solved_To_Acceptable_Level"
"""IPOPT's return status for a solve stopped at its acceptable (looser) tolerances, which CasADi reports as
success; see :attr:`IpoptSettings.accept_acceptable`."""


@dataclass(frozen=True)
class IpoptSettings:
    """IPOPT's options for Problem 1 (CasADi's ``nlpsol`` plugin ``"ipopt"``).

    Frozen: make variants with :func:`dataclasses.replace`, e.g.
    ``replace(IpoptSettings(), max_iter=500)``.  Every field is validated on
    construction; a bad value raises :class:`ValueError` naming it.

    Raises
    ------
    ValueError
        ``max_iter`` is not an integer >= 1 (a bool included), ``tol`` is not a finite number > 0,
        ``print_level`` is not an integer in 0..12, ``accept_acceptable`` is not a bool, ``compile_after`` is
        neither None nor an integer >= 0, or ``options`` are not (name, value) pairs with a string name.
    """

    max_iter: int = 200
    """Largest number of IPOPT iterations per solve (``ipopt.max_iter``), an integer >= 1.  Default: 200."""
    tol: float = 1e-8
    """IPOPT's relative convergence tolerance (``ipopt.tol``), > 0.  Default: 1e-8."""
    print_level: int = 0
    """IPOPT's output level (``ipopt.print_level``), an integer in 0..12; 0 prints nothing.  Default: 0."""
    options: tuple[tuple[str, Any], ...] = ()
    """Further CasADi ``nlpsol`` options as (name, value) pairs, e.g. ``(("ipopt.mu_strategy", "adaptive"),)``;
    they are applied last.  Default: none."""
    accept_acceptable: bool = True
    """Whether an "acceptable" IPOPT termination (status :data:`IPOPT_ACCEPTABLE`,
    ``"Solved_To_Acceptable_Level"``: IPOPT's looser ``acceptable_*`` tolerances met, not ``tol``) counts as
    success, as CasADi reports it.  False: such a solve fails and the NMPC's fallback input is applied.  The
    status stays in :attr:`drift.control.base.ControlResult.status` either way.  Not an IPOPT option: the NMPC
    applies it to IPOPT's return status.  Default: True (the behaviour the figures were made with)."""

    compile_after: int | None = 50
    """Solves of one NLP in a process after which its derivatives (the Hessian of the Lagrangian, the
    constraint Jacobian and the gradient) are evaluated as compiled C (:mod:`drift.control.codegen`, -O1,
    cached on disk) instead of by CasADi's interpreter: 0 compiles at once, None never.  The solves are
    counted by the NLP's content (:func:`~drift.control.nmpc_nlp.nlp_key`), over every NMPC of the process
    (a study that builds a controller per run counts them all), and an NMPC whose NLP the process has
    compiled already uses the compiled functions from its first solve.  The answers were
    the same to the last bit in the notebooks and in the tests
    (:func:`~drift.control.nmpc_nlp.compiled_derivatives`), only faster: on the paper's N = 15 the Hessian
    takes about 40 us compiled against about 210 us interpreted, and IPOPT about 60 % of its time.
    Compiling costs about 8 s per NLP on a machine whose cache does not hold it yet, hence the count: a
    short run keeps the interpreter.  Not an IPOPT option.  Default: 50."""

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
        """The options dict passed to ``casadi.nlpsol``.

        Returns
        -------
        dict
            IPOPT silenced unless ``print_level`` says otherwise, the IPOPT fields of
            this object (``accept_acceptable`` is not one: the NMPC applies it to the
            returned status), ``record_time`` (IPOPT's own time is
            :attr:`drift.control.base.ControlResult.solver_time`) and ``options``.
        """
        return {
            "ipopt.print_level": int(self.print_level),
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.max_iter": int(self.max_iter),
            "ipopt.tol": float(self.tol),
            "record_time": True,
            **dict(self.options),
        }
