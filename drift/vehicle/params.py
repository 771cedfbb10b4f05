"""Vehicle parameters of Table 1 (E-class sedan, CarSim, 215/70 R17 tires), SI units."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import cached_property

__all__ = ["VehicleParams", "PAPER_PARAMS"]


@dataclass(frozen=True)
class VehicleParams:
    """Parameters of the 3-DOF bicycle model (1)-(4), Table 1; variants by :func:`dataclasses.replace`.

    The peak factors D = -mu F_z are derived (Section 2.1), so a change of mu changes the tires too. TypeError for a
    field that is no real number; ValueError for one not finite, <= 0 (C_y, C_x excepted), or C_sf, C_sr not in (1, 2).
    """

    m: float
    """Vehicle mass m (kg)."""
    Iz: float
    """Yaw moment of inertia I_z (kg m^2)."""
    lf: float
    """Distance l_f from the centre of mass to the front axle (m)."""
    lr: float
    """Distance l_r from the centre of mass to the rear axle (m)."""
    mu: float
    """Road friction coefficient mu (-)."""
    g: float
    """Gravitational acceleration g (m/s^2)."""
    B_sf: float
    """Front Magic Formula stiffness factor B_sf (1/rad)."""
    B_sr: float
    """Rear Magic Formula stiffness factor B_sr (1/rad)."""
    C_sf: float
    """Front Magic Formula shape factor C_sf (-)."""
    C_sr: float
    """Rear Magic Formula shape factor C_sr (-)."""
    A_air: float
    """Frontal area A_air (m^2)."""
    rho: float
    """Air density rho (kg/m^3)."""
    C_y: float
    """Lateral air resistance coefficient C_y (-), of any sign."""
    C_x: float
    """Longitudinal air resistance coefficient C_x (-), of any sign."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise TypeError(f"VehicleParams.{f.name} must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"VehicleParams.{f.name} must be finite, got {value!r}")
        positive = ("m", "Iz", "lf", "lr", "mu", "g", "B_sf", "B_sr", "C_sf", "C_sr", "A_air", "rho")
        for name in positive:
            value = getattr(self, name)
            if value <= 0:
                raise ValueError(f"VehicleParams.{name} must be > 0, got {value!r}")
        for name in ("C_sf", "C_sr"):
            value = getattr(self, name)
            if not 1.0 < value < 2.0:
                # C in (1, 2) gives a lateral force curve that rises to a peak and then
                # falls (Pacejka); the inverse tire (5a) needs C > 1 to have a peak.
                raise ValueError(f"VehicleParams.{name} must lie in (1, 2) for a peaked tire curve, got {value!r}")

    @cached_property
    def wheelbase(self) -> float:
        """Wheelbase l_f + l_r (m)."""
        return self.lf + self.lr

    @cached_property
    def F_zf(self) -> float:
        """Static vertical load on the front axle, m g l_r / (l_f + l_r) (N)."""
        return self.m * self.g * self.lr / self.wheelbase

    @cached_property
    def F_zr(self) -> float:
        """Static vertical load on the rear axle, m g l_f / (l_f + l_r) (N)."""
        return self.m * self.g * self.lf / self.wheelbase

    @cached_property
    def D_sf(self) -> float:
        """Front Magic Formula peak factor D_sf = -mu F_zf (N), eq. (2a)."""
        return -self.mu * self.F_zf

    @cached_property
    def D_sr(self) -> float:
        """Rear Magic Formula peak factor D_sr = -mu F_zr (N), eq. (2b)."""
        return -self.mu * self.F_zr

    @cached_property
    def Fyf_max(self) -> float:
        """Front lateral force limit mu F_zf (N), eq. (4a)."""
        return self.mu * self.F_zf

    @cached_property
    def Fxr_max(self) -> float:
        """Rear longitudinal force limit mu F_zr (N), eq. (4b)."""
        return self.mu * self.F_zr

    @cached_property
    def air_factor(self) -> float:
        """A_air rho / 2 (kg/m); the air force along an axis is C * air_factor * v^2."""
        return self.A_air * self.rho / 2.0


PAPER_PARAMS = VehicleParams(
    m=1833.0,
    Iz=3065.0,
    lf=1.4,
    lr=1.65,
    mu=0.75,
    g=9.81,
    B_sf=11.16,
    B_sr=11.37,
    C_sf=1.68,
    C_sr=1.75,
    A_air=1.8,
    rho=1.206,
    C_y=-0.35,
    C_x=0.37,
)
"""Table 1, as printed."""
