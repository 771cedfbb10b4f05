"""Boxes: the input and state sets U and X of (12), their shifted forms (17) and symmetric forms (38)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .params import VehicleParams

__all__ = ["Box", "state_box", "input_box"]


@dataclass(frozen=True)
class Box:
    """Axis-aligned box {z : lower <= z <= upper} (SI units, rad); ValueError for lengths or bounds that do not fit.

    Parameters
    ----------
    lower, upper : sequence of float
    names : sequence of str, the components' names in error messages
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
        """Mask (...) of the points z (..., n) within the bounds widened by ``tol``.

        Parameters
        ----------
        z : array_like (..., n)
        tol : float, default 0
            Allowed excess over each bound.
        """
        z = np.asarray(z, dtype=float)
        if z.shape == (len(self.lower),):  # one point (the closed loops' per-step checks): the same comparisons
            return np.bool_(all(a - tol <= v <= b + tol for v, a, b in zip(z.tolist(), self.lower, self.upper)))
        return np.all((z >= self.lb - tol) & (z <= self.ub + tol), axis=-1)

    def violation(self, z: np.ndarray) -> np.ndarray:
        """Largest bound violation max(lower - z, z - upper, 0) over the components of each point z (..., n).

        Parameters
        ----------
        z : array_like (..., n)
        """
        z = np.asarray(z, dtype=float)
        return np.max(np.maximum(np.maximum(self.lb - z, z - self.ub), 0.0), axis=-1)

    def require(self, z: np.ndarray, what: str = "point") -> None:
        """Raise :class:`ValueError` naming the first component of a point of ``z`` (..., n) outside the box.

        Parameters
        ----------
        z : array_like (..., n)
        what : str, default "point"
            What ``z`` is, at the start of the message.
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
        """The box in deviation coordinates z - center, eq. (17), its names prefixed with ``"d"``.

        Parameters
        ----------
        center : sequence of float (n,), e.g. x_ref or u_ref of (13)
        """
        c = np.asarray(center, dtype=float)
        return Box(self.lb - c, self.ub - c, [f"d{n}" for n in self.names])

    def symmetric(self) -> Box:
        """Largest box [-h, h] inside, h = min(-lower, upper), eq. (38) (Remark 4); ValueError if 0 is outside."""
        if not np.all((self.lb <= 0) & (self.ub >= 0)):
            raise ValueError(f"symmetric(): the origin is not inside {self}")
        half = np.minimum(-self.lb, self.ub)
        return Box(-half, half, self.names)


def state_box() -> Box:
    """State set X of (12b): |v_y| <= 20 m/s, |gamma| <= 1 rad/s, 0 <= v_x <= 40 m/s."""
    return Box([-20.0, -1.0, 0.0], [20.0, 1.0, 40.0], ["v_y", "gamma", "v_x"])


def input_box(p: VehicleParams) -> Box:
    """Input set U of (12a): |F_yf| <= mu F_zf (4a), |F_xr| <= mu F_zr (4b) (N).

    Parameters
    ----------
    p : VehicleParams
    """
    return Box([-p.Fyf_max, -p.Fxr_max], [p.Fyf_max, p.Fxr_max], ["F_yf", "F_xr"])
