"""Polytopes and the terminal set X_f of the Koopman-MPC: the maximal admissible set, (C3)-(C5).

For dx(k+1) = A_K dx(k), A_K = A_D + B_D K_D, under dx in Delta X_D and K_D dx in Delta U_D (44), stacked as
H_Y dx <= b_Y, the maximal admissible set is O_inf = {dx : H_Y A_K^t dx <= b_Y for all t >= 0}.  Gilbert & Tan
(IEEE TAC 36(9), 1991), Algorithm 3.2, adds the rows of step t+1 until all of them are redundant; for a Schur stable
A_K and a bounded constraint set with the origin inside it stops after finitely many steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection

from ..vehicle.constraints import Box

__all__ = ["Polytope", "box_polytope", "maximal_admissible_set", "TerminalSetCheck", "check_terminal_set"]


@dataclass(frozen=True)
class Polytope:
    """The polytope {z in R^n : H z <= b}; ValueError if H (2-D) and b (1-D) differ in rows or are not finite."""

    H: np.ndarray
    """Row normals (q, n)."""
    b: np.ndarray
    """Offsets (q,)."""

    def __post_init__(self) -> None:
        H = np.atleast_2d(np.asarray(self.H, dtype=float))
        b = np.asarray(self.b, dtype=float).reshape(-1)
        if H.shape[0] != b.shape[0]:
            raise ValueError(f"Polytope: H has {H.shape[0]} rows but b has {b.shape[0]} entries")
        if not (np.all(np.isfinite(H)) and np.all(np.isfinite(b))):
            raise ValueError("Polytope: H and b must be finite")
        object.__setattr__(self, "H", H)
        object.__setattr__(self, "b", b)

    @property
    def dim(self) -> int:
        """Dimension n."""
        return self.H.shape[1]

    def contains(self, z: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """Boolean mask (...): which points z (..., n) satisfy H z <= b + tol.

        Parameters
        ----------
        z, tol : array_like (..., n), float
            Points, and the slack added to every offset (default 1e-9).
        """
        z = np.asarray(z, dtype=float)
        return np.all(z @ self.H.T <= self.b + tol, axis=-1)

    def support(self, c: np.ndarray) -> float:
        """The support function max {c'z : H z <= b} (LP); ValueError if the LP fails (empty or unbounded).

        Parameters
        ----------
        c : array_like (n,)
        """
        res = linprog(-np.asarray(c, float), A_ub=self.H, b_ub=self.b, bounds=[(None, None)] * self.dim, method="highs")
        if res.status != 0:
            raise ValueError(f"support LP failed: {res.message}")
        return float(-res.fun)

    def remove_redundant(self, tol: float = 1e-9, candidates: np.ndarray | None = None) -> Polytope:
        """The same set without redundant rows (one LP per row), rows of unit length; ValueError on a zero row.

        Parameters
        ----------
        tol : float
            Row i is kept if, without it, max H_i z over the others exceeds b_i + tol or its LP fails.  Default: 1e-9.
        candidates : ndarray (q,) of bool, optional
            Rows to test; the others must be known to be strictly redundant and are dropped without an LP, which
            leaves the decisions on the tested rows unchanged.  Default: all rows.
        """
        H, b = _normalize(self.H, self.b)
        keep = np.ones(len(b), dtype=bool) if candidates is None else np.array(candidates, dtype=bool)
        for i in np.flatnonzero(keep):
            keep[i] = False
            res = linprog(
                -H[i],
                A_ub=np.vstack([H[keep], H[i]]),
                b_ub=np.append(b[keep], b[i] + 1.0),
                bounds=[(None, None)] * self.dim,
                method="highs",
            )
            # row i is needed if dropping it lets H_i z exceed b_i
            if res.status != 0 or -res.fun > b[i] + tol:
                keep[i] = True
        return Polytope(H[keep], b[keep])

    def chebyshev_center(self) -> tuple[np.ndarray, float]:
        """Centre (n,) and radius of the largest ball inside (LP); ValueError if the LP fails."""
        norms = np.linalg.norm(self.H, axis=1)
        c = np.zeros(self.dim + 1)
        c[-1] = -1.0
        res = linprog(
            c,
            A_ub=np.hstack([self.H, norms[:, None]]),
            b_ub=self.b,
            bounds=[(None, None)] * self.dim + [(0, None)],
            method="highs",
        )
        if res.status != 0:
            raise ValueError(f"Chebyshev-centre LP failed: {res.message}")
        return res.x[:-1], float(res.x[-1])

    def vertices(self) -> np.ndarray:
        """Vertices (v, n) of a bounded polytope with an interior (Qhull), else ValueError."""
        center, radius = self.chebyshev_center()
        if radius <= 1e-12:
            raise ValueError("the polytope has an empty interior; its vertices are not enumerated")
        hs = HalfspaceIntersection(np.hstack([self.H, -self.b[:, None]]), center)
        pts = hs.intersections
        if not np.all(np.isfinite(pts)):
            raise ValueError("the polytope is unbounded")
        hull = ConvexHull(pts)
        return pts[hull.vertices]

    def vertices_2d(self, dims: tuple[int, int] = (0, 1)) -> np.ndarray:
        """Counter-clockwise vertices (v, 2) of the projection onto ``dims``; ValueError as :meth:`vertices`.

        Parameters
        ----------
        dims : (int, int)
            The two coordinates kept.  Default: (0, 1), (dv_y, dgamma) for the vehicle.
        """
        pts = self.vertices()[:, list(dims)]
        hull = ConvexHull(pts)
        return pts[hull.vertices]


def _normalize(H: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    norms = np.linalg.norm(H, axis=1)
    if np.any(norms == 0):
        raise ValueError("Polytope: a row of H is zero")
    return H / norms[:, None], b / norms


def box_polytope(box: Box) -> Polytope:
    """The box as the polytope [I; -I] z <= [upper; -lower] (upper rows first).

    Parameters
    ----------
    box : Box
    """
    n = box.dim
    return Polytope(np.vstack([np.eye(n), -np.eye(n)]), np.concatenate([box.ub, -box.lb]))


def maximal_admissible_set(
    A_K: np.ndarray,
    K: np.ndarray,
    state_set: Box,
    input_set: Box,
    max_steps: int = 500,
    tol: float = 1e-9,
) -> Polytope:
    """X_f: the maximal admissible set of dx+ = A_K dx under dx in ``state_set``, K dx in ``input_set`` (irredundant),
    by Algorithm 3.2 of Gilbert & Tan (module docstring).  ValueError for bad arguments (K must be 2-D, one row per
    input; A_K Schur stable; boxes with the origin inside), RuntimeError without termination in ``max_steps`` steps or
    for an unbounded constraint set.

    Parameters
    ----------
    A_K, K : ndarray (n, n), (m, n)
        Closed-loop matrix A_D + B_D K_D and the gain K_D (paper sign, du = K dx).
    state_set, input_set : Box
        Delta X_D and Delta U_D of (44).
    max_steps : int
        Largest t tried, >= 1.  Default: 500.
    tol : float
        A new row is redundant when its largest value on the vertices is <= b + tol (rows of unit length); also the
        tolerance of :meth:`Polytope.remove_redundant`.  Default: 1e-9.
    """
    A_K, K = _closed_loop_arrays(A_K, K)
    n = A_K.shape[0]
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
        raise ValueError(f"max_steps must be an integer >= 1, got {max_steps!r}")
    real = isinstance(tol, (int, float, np.integer, np.floating)) and not isinstance(tol, bool)
    if not (real and np.isfinite(tol) and tol >= 0):
        raise ValueError(f"tol must be a finite number >= 0, got {tol!r}")
    rho = max(abs(np.linalg.eigvals(A_K)))
    if rho >= 1:
        raise ValueError(
            f"A_K is not Schur stable (spectral radius {rho:.6f}); "
            "the maximal admissible set is not finitely determined"
        )
    if state_set.dim != n or input_set.dim != K.shape[0]:
        raise ValueError(
            f"constraint boxes have dimensions {state_set.dim}, {input_set.dim}; expected {n}, {K.shape[0]}"
        )
    for name, box in (("state_set", state_set), ("input_set", input_set)):
        if not np.all((box.lb < 0) & (box.ub > 0)):
            raise ValueError(f"{name} {box} must contain the origin in its interior")
    Y = box_polytope(state_set)
    Yu = box_polytope(input_set)
    H_Y = np.vstack([Y.H, Yu.H @ K])
    b_Y = np.concatenate([Y.b, Yu.b])
    H_Y, b_Y = _normalize(H_Y, b_Y)
    H, b = H_Y.copy(), b_Y.copy()
    power = np.eye(n)
    for _ in range(max_steps):
        power = power @ A_K  # A_K^(t+1) at step t
        rows = H_Y @ power
        # O_t is bounded (it lies in the state box) with the origin inside: max_{O_t} h'x is
        # attained at a vertex, so all rows of step t+1 are checked at once on the vertices
        V = _vertices(H, b)
        if np.all(np.max(rows @ V.T, axis=1) <= b_Y + tol):
            Hn, bn = _normalize(H, b)
            # rows clearly inside the set (by more than the vertices' rounding) need no LP
            clear = np.max(Hn @ V.T, axis=1) < bn - _CLEAR_MARGIN * (1.0 + np.abs(bn))
            return Polytope(H, b).remove_redundant(tol, candidates=~clear)
        H, b = np.vstack([H, rows]), np.concatenate([b, b_Y])
    raise RuntimeError(f"Algorithm 3.2 did not terminate within {max_steps} steps")


_CLEAR_MARGIN = 1e-6
"""Relative margin below b by which a row's largest value on the vertices lets it be dropped without an LP."""


def _closed_loop_arrays(A_K: np.ndarray, K: np.ndarray, n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A_K (n, n) and K (m, n) as float arrays, else a ValueError naming the shape."""
    A_K, K = np.asarray(A_K, dtype=float), np.asarray(K, dtype=float)
    if A_K.ndim != 2 or A_K.shape[0] != A_K.shape[1] or A_K.shape[0] == 0:
        raise ValueError(f"A_K must be a square 2-D array (n, n), got shape {A_K.shape}")
    n = A_K.shape[0] if n is None else n
    if A_K.shape[0] != n:
        raise ValueError(f"A_K must have shape ({n}, {n}) (the dimension of the set), got {A_K.shape}")
    if K.ndim != 2 or K.shape[1] != n or K.shape[0] == 0:
        raise ValueError(
            f"K must be a 2-D array (m, {n}), one row per input (a single input's gain as shape (1, {n})), "
            f"got shape {K.shape}"
        )
    for name, M in (("A_K", A_K), ("K", K)):
        if not np.all(np.isfinite(M)):
            raise ValueError(f"{name} must be finite, got {M}")
    return A_K, K


def _vertices(H: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Vertices of the bounded polytope {H x <= b} with the origin in its interior (b > 0), by Qhull."""
    pts = HalfspaceIntersection(np.hstack([H, -b[:, None]]), np.zeros(H.shape[1])).intersections
    if not np.all(np.isfinite(pts)):
        raise RuntimeError("Algorithm 3.2: the constraint set is unbounded")
    return pts


@dataclass(frozen=True)
class TerminalSetCheck:
    """Numerical verdicts on (C3)-(C5) for a terminal set, from :func:`check_terminal_set`."""

    C3: bool
    """X_f inside Delta X_D with the origin in X_f (a polytope is closed)."""
    C4: bool
    """K_D X_f inside Delta U_D."""
    C5: bool
    """(A_D + B_D K_D) X_f inside X_f."""
    margins: dict
    """Worst slack of each condition (keys "C3", "C4", "C5") and "origin_slack", min(b) of X_f."""

    def as_dict(self) -> dict:
        """JSON-ready ``{"C3": bool, "C4": bool, "C5": bool}``."""
        return {"C3": self.C3, "C4": self.C4, "C5": self.C5}


def check_terminal_set(
    X_f: Polytope, A_K: np.ndarray, K: np.ndarray, state_set: Box, input_set: Box, tol: float = 1e-7
) -> TerminalSetCheck:
    """Verify (C3)-(C5) for X_f by support-function LPs: S maps X_f into {H z <= b} iff max_{X_f} h_i' S z <= b_i;
    ValueError for arrays or boxes of the wrong shape, non-finite entries, or an LP that does not end optimal.

    Parameters
    ----------
    X_f : Polytope
        The terminal set, n = ``X_f.dim``.
    A_K, K, state_set, input_set
        As :func:`maximal_admissible_set`.
    tol : float
        A condition holds if its worst slack is >= -tol.  Default: 1e-7.
    """
    A_K, K = _closed_loop_arrays(A_K, K, X_f.dim)
    if state_set.dim != X_f.dim or input_set.dim != K.shape[0]:
        raise ValueError(
            f"constraint boxes have dimensions {state_set.dim}, {input_set.dim}; expected {X_f.dim}, {K.shape[0]}"
        )

    def slack(S: np.ndarray, target: Polytope) -> float:
        return min(bi - X_f.support(h @ S) for h, bi in zip(target.H, target.b))

    n = X_f.dim
    m3 = slack(np.eye(n), box_polytope(state_set))
    m4 = slack(K, box_polytope(input_set))
    m5 = slack(A_K, X_f)
    origin = bool(X_f.contains(np.zeros(n), tol=0.0))
    margins = {"C3": m3, "C4": m4, "C5": m5, "origin_slack": float(np.min(X_f.b))}
    return TerminalSetCheck(C3=bool(m3 >= -tol and origin), C4=bool(m4 >= -tol), C5=bool(m5 >= -tol), margins=margins)
