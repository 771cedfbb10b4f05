"""The condensed QP of the SQP (:mod:`drift.realtime.sqp`) with soft state and terminal constraints.

The decision vector is y = [dU (2N, kN); s], s the 3(N-1) slacks of the rows of Delta X at tau = k+1..k+N-1, then
s_f of (18f), in the relative units of :mod:`drift.control.soft_constraints`.  A row lo <= a'dU <= hi of the hard
QP becomes a'dU - h s <= hi and a'dU + h s >= lo (h its half-width), the terminal row a'dU - s_f <= hi; s >= 0 are
simple bounds, priced linearly at the penalty weights w (:class:`~drift.control.base.SoftPenalty`).

DAQP needs a positive definite Hessian: the QP minimises w's + reg/2 |s - s_k|^2, proximal around the slacks s_k that
the iterate needs, which keeps the penalty exact (at a converged point s = s_k).
"""

from __future__ import annotations

import numpy as np

from ..control.base import SoftPenalty
from .dense_qp import DAQP_INF

__all__ = ["SlackQP"]


class SlackQP:
    """Assembles the soft condensed QP from the hard one and splits its solution; ValueError for bad arguments.

    The hard QP is (H (n, n), q (n,)) in the n = 2N input steps (kN) with the simple bounds lbu, ubu (n,) and the
    general rows A (3(N-1) [+1], n): the state rows, then the terminal row if any, with bounds lo, hi (state
    units; the terminal row per unit alpha, ``lo`` = -inf there).

    Parameters
    ----------
    n : int (2N)
    half_widths : ndarray (3(N-1),)
        Half-width h > 0 of each state row of the hard QP (m/s, rad/s, m/s).
    has_terminal : bool
        Whether the hard QP ends with the linearized terminal row (18f).
    penalty, regularization : SoftPenalty, float
        Weights of the slacks, and the diagonal > 0 of the slack block of the Hessian (cost per squared unit slack).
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
        """The soft QP (H, f, A, bupper, blower) in y = [dU; s], in :func:`~drift.realtime.dense_qp.solve_dense_qp`'s
        form; H and A are buffers reused by the next call.

        Parameters
        ----------
        H, q, A, lo, hi, lbu, ubu : ndarray
            The hard QP (class docstring).
        s_k : ndarray (3(N-1) [+1],)
            Slacks that the current iterate needs, the centre of the regularization.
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
        """The QP in y = [dU; s_f] with the terminal slack alone, for an iterate that needs no slack of Delta X: the
        hard state rows, the terminal row a'dU - s_f <= hi, s_f priced as in :meth:`assemble`.  Where its state rows
        are priced below the state weight (:meth:`boxes_exact`) its solution, zero state slacks added, is the soft QP's.

        Parameters
        ----------
        H, q, A, lo, hi, lbu, ubu : ndarray
            The hard QP (class docstring), with its terminal row (else ValueError).
        s_f : float
            The terminal slack that the current iterate needs (>= 0).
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
        """As :meth:`split`, for DAQP's solution x (n + 1,) and multipliers lam of :meth:`assemble_terminal`.

        Parameters
        ----------
        x, lam : ndarray
            DAQP's primal solution [dU; s_f] and multipliers (simple bounds, state rows, terminal row).
        """
        n, ns = self.n, self.ns
        s = np.zeros(self.m)
        s[-1] = x[n]
        return x[:n], lam[n + 1 : n + 1 + ns], float(lam[-1]), s

    def boxes_exact(self, row_multipliers: np.ndarray) -> bool:
        """Whether each state row is priced at most at the state weight, w_x >= h |nu| (part of :meth:`is_exact`).

        Parameters
        ----------
        row_multipliers : ndarray (>= 3(N-1),)
            Multipliers of the state rows first (further entries are ignored).
        """
        ns = self.ns
        return bool((self._h * np.abs(row_multipliers[:ns]) <= self._w_state).all())

    def is_exact(self, row_multipliers: np.ndarray) -> bool:
        """Whether a solution of the hard QP solves this soft QP at an iterate that needs no slack: with s_k = 0 the
        KKT conditions in s hold at s = 0 when w_x >= h |nu| for each state row and w_f >= lam_f for the terminal row.

        Parameters
        ----------
        row_multipliers : ndarray (3(N-1) [+1],)
            DAQP's multipliers of the hard QP's general rows.
        """
        ns = self.ns
        return self.boxes_exact(row_multipliers) and (not self.nt or float(row_multipliers[ns]) <= self._w[ns])

    def split(self, x: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
        """(dU (n,) kN, nu (3(N-1),), lam_terminal, s (m,)) of a soft QP solution: the input step, each state row's
        multiplier as the hard QP's (the sum of its two one-sided rows), the terminal row's (0 without one), the slacks.

        Parameters
        ----------
        x, lam : ndarray
            DAQP's primal solution [dU; s] and multipliers (simple bounds, then the rows of A).
        """
        n, ns, r = self.n, self.ns, self.n + self.m
        nu = lam[r : r + ns] + lam[r + ns : r + 2 * ns]
        return x[:n], nu, float(lam[-1]) if self.nt else 0.0, x[n:]
