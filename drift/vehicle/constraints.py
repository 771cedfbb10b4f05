"""Box constraint sets: U and X of (12), their shifted forms (17) and (38).

A :class:`Box` is the set {z : lower <= z <= upper}.  The controllers use it
for input and state constraints, the equilibrium search for the state domain.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .params import VehicleParams

__all__ = ["Box", "state_box", "input_box"]


@dataclass(frozen=True)
class Box:
    """Axis-aligned box {z in R^n : lower <= z <= upper}.

    Parameters
    ----------
    lower, upper : sequence of float
        Bounds in the units of the variable (SI, rad).
    names : sequence of str
        Component names, used in error messages.

    Raises
    ------
    ValueError
        ``lower``, ``upper`` and ``names`` differ in length, or a lower bound
        exceeds its upper bound.
    """

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    names: tuple[str, ...]

    def __init__(self, lower: Sequence[float], upper: Sequence[float], names: Sequence[str]) -> None:
        lo = tuple(float(v) for v in lower)
        hi = tuple(float(v) for v in upper)
        nm = tuple(str(n) for n in names)
        if not (len(lo) == len(hi) == len(nm)):
            raise ValueError(f"Box bounds and names differ in length: {len(lo)}, {len(hi)}, {len(nm)}")
        for name, a, b in zip(nm, lo, hi):
            if not a <= b:
                raise ValueError(f"Box bound for {name}: lower {a} > upper {b}")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "names", nm)

    @property
    def lb(self) -> np.ndarray:
        """Lower bounds as an array."""
        return np.array(self.lower)

    @property
    def ub(self) -> np.ndarray:
        """Upper bounds as an array."""
        return np.array(self.upper)

    @property
    def dim(self) -> int:
        """Dimension n."""
        return len(self.lower)

    def contains(self, z: np.ndarray, tol: float = 0.0) -> np.ndarray:
        """Boolean mask: which points z (..., n) lie in the box, up to ``tol``.

        Parameters
        ----------
        z : array_like (..., n)
            Points, in the units of the variable (SI, rad).
        tol : float
            Allowed excess over each bound, in the units of the variable.

        Returns
        -------
        ndarray (...) of bool
            True where lower - tol <= z <= upper + tol in every component.
        """
        z = np.asarray(z, dtype=float)
        if z.shape == (len(self.lower),):  # one point (the closed loops' per-step checks): the same comparisons
            return np.bool_(all(a - tol <= v <= b + tol for v, a, b in zip(z.tolist(), self.lower, self.upper)))
        return np.all((z >= self.lb - tol) & (z <= self.ub + tol), axis=-1)

    def violation(self, z: np.ndarray) -> np.ndarray:
        """Largest bound violation of each point z (..., n), 0 inside the box.

        Parameters
        ----------
        z : array_like (..., n)
            Points, in the units of the variable (SI, rad).

        Returns
        -------
        ndarray (...)
            max over the components of max(lower - z, z - upper, 0), in the units of the variable.
        """
        z = np.asarray(z, dtype=float)
        return np.max(np.maximum(np.maximum(self.lb - z, z - self.ub), 0.0), axis=-1)

    def require(self, z: np.ndarray, what: str = "point") -> None:
        """Raise :class:`ValueError` naming the first component of ``z`` outside the box.

        Parameters
        ----------
        z : array_like (..., n)
            Point or points, reshaped to (-1, n); in the units of the variable (SI, rad).
        what : str
            What ``z`` is, used at the start of the error message.

        Raises
        ------
        ValueError
            A component of a point is outside its bounds (checked without tolerance).
        """
        z = np.asarray(z, dtype=float).reshape(-1, self.dim)
        for row in z:
            for i, name in enumerate(self.names):
                if not (self.lower[i] <= row[i] <= self.upper[i]):
                    raise ValueError(
                        f"{what} {np.array2string(row, precision=4)} is outside the set: "
                        f"{name} = {row[i]:.6g} not in [{self.lower[i]:.6g}, {self.upper[i]:.6g}]"
                    )

    def shifted(self, center: Sequence[float]) -> Box:
        """The box in deviation coordinates z - center, as in eq. (17).

        Parameters
        ----------
        center : sequence of float (n,)
            Point subtracted from both bounds, e.g. x_ref or u_ref of eq. (13).

        Returns
        -------
        Box
            Bounds lower - center, upper - center; each name prefixed with ``"d"``.
        """
        c = np.asarray(center, dtype=float)
        return Box(self.lb - c, self.ub - c, [f"d{n}" for n in self.names])

    def symmetric(self) -> Box:
        """Largest origin-symmetric box inside this one, eq. (38) (Remark 4).

        Requires the origin to be inside the box.

        Returns
        -------
        Box
            Bounds -h, h with h = min(-lower, upper), same names.

        Raises
        ------
        ValueError
            The origin is not inside the box.
        """
        if not np.all((self.lb <= 0) & (self.ub >= 0)):
            raise ValueError(f"symmetric(): the origin is not inside {self}")
        half = np.minimum(-self.lb, self.ub)
        return Box(-half, half, self.names)


def state_box() -> Box:
    """State constraint set X of eq. (12b): |v_y| <= 20 m/s, |gamma| <= 1 rad/s, 0 <= v_x <= 40 m/s.

    Returns
    -------
    Box
        3-D box with components ``"v_y"``, ``"gamma"``, ``"v_x"``.
    """
    return Box([-20.0, -1.0, 0.0], [20.0, 1.0, 40.0], ["v_y", "gamma", "v_x"])


def input_box(p: VehicleParams) -> Box:
    """Input constraint set U of eq. (12a), from the friction limits (4a) and (4b) (N).

    Parameters
    ----------
    p : VehicleParams
        Vehicle parameters; the bounds are +-mu F_zf and +-mu F_zr.

    Returns
    -------
    Box
        2-D box with components ``"F_yf"``, ``"F_xr"`` (N).
    """
    return Box([-p.Fyf_max, -p.Fxr_max], [p.Fyf_max, p.Fxr_max], ["F_yf", "F_xr"])
