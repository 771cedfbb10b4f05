"""The condensed QP of the SQP (:mod:`drift.control.sqp`) with soft state and terminal constraints.

With :data:`~drift.control.base.ConstraintMode` ``"soft"`` the decision vector of the QP is
y = [dU (2N, kN); s (3(N-1) slacks of the rows of Delta X at tau = k+1..k+N-1, then s_f of (18f))], the
slacks in the relative units of :mod:`drift.control.soft_constraints`.  A two-sided row lo <= a'dU <= hi of
the hard QP (state units) becomes two one-sided rows

    a'dU - h s <= hi,    a'dU + h s >= lo,

with h the row's half-width; the linearized terminal row (already scaled by 1/alpha) becomes
a'dU - s_f <= hi.  The slacks are simple bounds s >= 0 and their linear term is the penalty weight
(:class:`~drift.control.base.SoftPenalty`, cost units per unit slack, the units of the QP's cost).

Regularization.  DAQP needs a positive definite Hessian and the slacks enter the cost linearly, so the
slack block of the Hessian is ``reg * I`` (a Hessian modification, like the SQP's ``hessian_floor``), taken
proximal around the slacks s_k that the current iterate needs: the QP minimises
w's + reg/2 |s - s_k|^2.  Exactness survives: at a converged point the step vanishes, s = s_k, and the
KKT conditions are those of the soft NLP, unbiased by ``reg``; and where the linearized hard constraints
hold with multipliers nu, the directional derivative of the slack terms at s = 0 (s_k = 0 there) is the
weight w, which exceeds |h nu| when w is an exact-penalty weight, so the optimal slack stays 0 and the
QP's solution is the hard QP's.
"""

from __future__ import annotations

import numpy as np

from .base import SoftPenalty
from .daqp_solver import DAQP_INF

__all__ = ["SlackQP"]


class SlackQP:
    """Assembles the soft condensed QP from the hard one and splits its solution.

    Parameters
    ----------
    n : int
        Number of input variables 2N.
    half_widths : ndarray (3(N-1),)
        Half-width h of each state row of the hard QP, in its order (m/s, rad/s, m/s).
    has_terminal : bool
        Whether the hard QP ends with the linearized terminal row (18f).
    penalty : SoftPenalty
        Weights of the slacks (cost units per unit slack).
    regularization : float
        Diagonal of the slack block of the Hessian (cost units per squared unit slack), > 0.

    Raises
    ------
    ValueError
        ``half_widths`` not finite and > 0, or ``regularization`` not > 0.
    """

    def __init__(
        self, n: int, half_widths: np.ndarray, has_terminal: bool, penalty: SoftPenalty, regularization: float
    ) -> None:
        h = np.asarray(half_widths, dtype=float).ravel()
        if not np.all(np.isfinite(h) & (h > 0)):
            raise ValueError(f"half_widths must be finite and > 0, got {half_widths!r}")
        if not regularization > 0:
            raise ValueError(f"regularization must be > 0, got {regularization!r}")
        self.n, self.ns, self.nt = n, len(h), int(has_terminal)
        self._h = h
        ns, nt = self.ns, self.nt
        self.m = m = ns + nt  # slacks
        self.reg = float(regularization)
        self._A = np.zeros((2 * ns + nt, n + m))
        self._A[:ns, n : n + ns] = -np.diag(h)
        self._A[ns : 2 * ns, n : n + ns] = np.diag(h)
        if nt:
            self._A[2 * ns, n + ns] = -1.0
        self._H = np.zeros((n + m, n + m))
        self._H[n:, n:] = self.reg * np.eye(m)
        self._w = np.concatenate([np.full(ns, penalty.state), np.full(nt, penalty.terminal)])
        self._w_state = self._w[:ns]
        inf_s, inf_r = np.full(m, DAQP_INF), np.full(ns, DAQP_INF)
        self._bu_fixed, self._bl_fixed = (inf_s, inf_r), (np.zeros(m), -inf_r)
        if nt:  # the QP with the terminal slack alone: y = [dU; s_f], the state rows hard
            self._At = np.zeros((ns + 1, n + 1))
            self._At[ns, n] = -1.0
            self._Ht = np.zeros((n + 1, n + 1))
            self._Ht[n, n] = self.reg

    @property
    def weights(self) -> np.ndarray:
        """Penalty weight of each slack (m,): the state weight per box row, then the terminal weight."""
        return self._w

    def assemble(
        self,
        H: np.ndarray,
        q: np.ndarray,
        A: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        lbu: np.ndarray,
        ubu: np.ndarray,
        s_k: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The soft QP (H, f, A, bupper, blower) in :func:`~drift.control.daqp_solver.solve_dense_qp`'s form.

        Parameters
        ----------
        H : ndarray (n, n)
            Condensed Hessian of the hard QP (inputs in kN).
        q : ndarray (n,)
            Its linear term.
        A : ndarray (3(N-1) [+1], n)
            Its general rows: the state rows, then the terminal row if any.
        lo, hi : ndarray (3(N-1) [+1],)
            Their bounds (state units; the terminal row per unit alpha, ``lo`` = -inf there).
        lbu, ubu : ndarray (n,)
            Simple bounds of dU (kN).
        s_k : ndarray (3(N-1) [+1],)
            Slacks that the current iterate needs (relative units), the centre of the regularization.

        Returns
        -------
        H, f, A, bupper, blower : ndarray
            The QP in y = [dU; s] (the arrays are buffers reused by the next call).
        """
        n, ns, nt = self.n, self.ns, self.nt
        self._H[:n, :n] = H
        self._A[:ns, :n] = A[:ns]
        self._A[ns : 2 * ns, :n] = A[:ns]
        if nt:
            self._A[2 * ns, :n] = A[ns]
        f = np.concatenate([q, self._w - self.reg * s_k])
        inf_s, inf_r = self._bu_fixed
        zeros_s, minus_inf_r = self._bl_fixed
        bu = np.concatenate([ubu, inf_s, hi[:ns], inf_r, hi[ns:]])
        bl = np.concatenate([lbu, zeros_s, minus_inf_r, lo[:ns], lo[ns:]])
        return self._H, f, self._A, bu, bl

    def assemble_terminal(
        self,
        H: np.ndarray,
        q: np.ndarray,
        A: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        lbu: np.ndarray,
        ubu: np.ndarray,
        s_f: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The QP with the terminal slack alone, for an iterate that needs no slack of Delta X.

        Its decision vector is y = [dU; s_f] (n + 1); the state rows are the hard QP's, the terminal row
        a'dU - s_f <= hi, and s_f is priced as in :meth:`assemble` (w_f s_f + reg/2 (s_f - s_f,k)^2).
        Where its state-row multipliers are priced below the state weight (:meth:`boxes_exact`) its
        solution, with zero state slacks, is the soft QP's (the soft QP is strictly convex, and that point
        satisfies its KKT conditions).

        Parameters
        ----------
        H, q, A, lo, hi, lbu, ubu : ndarray
            As :meth:`assemble`; needs the terminal row.
        s_f : float
            The terminal slack that the current iterate needs (>= 0), the centre of the regularization.

        Returns
        -------
        H, f, A, bupper, blower : ndarray
            The QP in y = [dU; s_f] (the matrices are buffers reused by the next call).

        Raises
        ------
        ValueError
            The QP has no terminal row.
        """
        if not self.nt:
            raise ValueError("assemble_terminal needs the terminal row (has_terminal=True)")
        n, ns = self.n, self.ns
        self._Ht[:n, :n] = H
        self._At[:, :n] = A[: ns + 1]
        f = np.append(q, self._w[ns] - self.reg * s_f)
        bu = np.concatenate([ubu, [DAQP_INF], hi[: ns + 1]])
        bl = np.concatenate([lbu, [0.0], lo[: ns + 1]])
        return self._Ht, f, self._At, bu, bl

    def split_terminal(self, x: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
        """As :meth:`split`, for a solution of :meth:`assemble_terminal` (the state slacks are zero).

        Parameters
        ----------
        x : ndarray (n + 1,)
            DAQP's primal solution [dU; s_f].
        lam : ndarray (n + 1 + ns + 1,)
            DAQP's multipliers: simple bounds, then the state rows and the terminal row.

        Returns
        -------
        dU, nu, lam_terminal, s
            As :meth:`split`; ``s`` (m,) is zero but for its last entry, s_f.
        """
        n, ns = self.n, self.ns
        s = np.zeros(self.m)
        s[-1] = x[n]
        return x[:n], lam[n + 1 : n + 1 + ns], float(lam[-1]), s

    def boxes_exact(self, row_multipliers: np.ndarray) -> bool:
        """Whether each state row is priced at most at the state weight, w_x >= h |nu| (the state part of
        :meth:`is_exact`).

        Parameters
        ----------
        row_multipliers : ndarray (>= 3(N-1),)
            Multipliers of the state rows first (further entries are ignored).

        Returns
        -------
        bool
        """
        ns = self.ns
        return bool((self._h * np.abs(row_multipliers[:ns]) <= self._w_state).all())

    def is_exact(self, row_multipliers: np.ndarray) -> bool:
        """Whether a solution of the hard QP (no slacks) solves this soft QP at an iterate that needs no slack.

        With s_k = 0 the soft QP's KKT conditions in s hold at s = 0 exactly when each slack's weight is at
        least the price of its row: w_x >= h |nu| for each state row, w_f >= lam_f >= 0 for the terminal row.

        Parameters
        ----------
        row_multipliers : ndarray (3(N-1) [+1],)
            DAQP's multipliers of the hard QP's general rows (the state rows, then the terminal row).

        Returns
        -------
        bool
        """
        ns = self.ns
        return self.boxes_exact(row_multipliers) and (not self.nt or float(row_multipliers[ns]) <= self._w[ns])

    def split(self, x: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
        """The input step, the state-row and terminal multipliers, and the slacks of a soft QP solution.

        Parameters
        ----------
        x : ndarray (n + m,)
            DAQP's primal solution [dU; s].
        lam : ndarray (n + m + 2 ns + nt,)
            DAQP's multipliers: simple bounds, then the rows of A.

        Returns
        -------
        dU : ndarray (n,)
            Input step (kN).
        nu : ndarray (3(N-1),)
            Multiplier of each state row (the sum of its two one-sided rows; > 0 at the upper bound), as the
            hard QP's.
        lam_terminal : float
            Multiplier of the terminal row (0 without one).
        s : ndarray (m,)
            The slacks (relative units).
        """
        n, ns, r = self.n, self.ns, self.n + self.m
        nu = lam[r : r + ns] + lam[r + ns : r + 2 * ns]
        return x[:n], nu, float(lam[-1]) if self.nt else 0.0, x[n:]
