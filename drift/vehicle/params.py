"""Vehicle parameters of Table 1 (E-class sedan, CarSim, 215/70 R17 tires).

All values are SI.  The Magic Formula peak factors ``D_sf`` and ``D_sr`` are
not stored: they are derived from the friction limit, ``D = -mu * F_z``
(Section 2.1), so that a change of ``mu`` (Section 4) changes the tires too.
Table 1 prints the derived values (-7295.9 / -6190.4 N); the reproduction
report checks them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from functools import cached_property

__all__ = ["VehicleParams", "PAPER_PARAMS"]


@dataclass(frozen=True)
class VehicleParams:
    """Parameters of the 3-DOF bicycle model, eqs. (1)-(4), Table 1.

    Use :func:`dataclasses.replace` for variants, e.g.
    ``replace(PAPER_PARAMS, mu=0.70)``.  Every field is validated on
    construction; a non-physical value raises :class:`ValueError` naming it.

    Raises
    ------
    TypeError
        A field is not a real number (``int`` or ``float``; ``bool`` is refused).
    ValueError
        A field is not finite; one of m, Iz, lf, lr, mu, g, B_sf, B_sr, C_sf,
        C_sr, A_air, rho is not > 0; or C_sf or C_sr is outside (1, 2).
    """

    m: float
    """Vehicle mass m (kg)."""
    Iz: float
    """Yaw moment of inertia I_z (kg m^2)."""
    lf: float
    """Distance from the centre of mass to the front axle l_f (m)."""
    lr: float
    """Distance from the centre of mass to the rear axle l_r (m)."""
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
    """Lateral air resistance coefficient C_y (-); may be negative."""
    C_x: float
    """Longitudinal air resistance coefficient C_x (-); may be negative."""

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

    def perturbed(self, d_mu: float = 0.0, d_C: float = 0.0) -> VehicleParams:
        """Return a copy with mu + d_mu and C_x + d_C, C_y + d_C (Section 4).

        Parameters
        ----------
        d_mu : float
            Change of the road friction coefficient mu (-).
        d_C : float
            Change added to both air resistance coefficients C_x and C_y (-).

        Returns
        -------
        VehicleParams
            The perturbed copy; the other fields are unchanged.

        Raises
        ------
        TypeError, ValueError
            The perturbed parameters fail the validation of :class:`VehicleParams`
            (e.g. mu + d_mu <= 0).
        """
        return replace(self, mu=self.mu + d_mu, C_x=self.C_x + d_C, C_y=self.C_y + d_C)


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
"""Table 1 of the paper (inputs, copied as printed)."""
