"""Planetary gear set of the Toyota power split (THS): engine on the carrier, MG1 on the sun, MG2 and
the final drive on the ring.

Kinematics (Willis equation), with S and R the sun and ring tooth counts:

    ω_sun·S + ω_ring·R = ω_carrier·(R + S)

Torque balance of the massless, lossless set (steady state): the carrier (engine) torque T_e splits
as T_ring = T_e·R/(R+S) delivered to the ring and a sun reaction T_sun = −T_e·S/(R+S) that MG1
must supply (MG1 torque positive in the direction of positive sun speed). Power is conserved:
T_e·ω_c + T_sun·ω_sun = T_e·R/(R+S)·ω_ring.

The ring drives the wheels through the final drive: ω_ring = K·ω_wheel, T_ring_req = T_wheel / K
(MG2 sits on the ring shaft, as in the paper's model).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from hev_sim.configtools import ConfigError


@dataclass(frozen=True)
class PlanetaryGearParams:
    """Tooth counts and final drive (paper Table I, Prius THS)."""

    teeth_ring: int = field(default=78, metadata={"range": (1, 1000)})
    """Ring-gear tooth count R, – (paper Table I: 78)."""
    teeth_sun: int = field(default=30, metadata={"range": (1, 1000)})
    """Sun-gear tooth count S, – (paper Table I: 30; ρ = R/S = 2.6)."""
    final_drive_ratio: float = field(default=3.93, metadata={"range": (0.1, 20.0)})
    """Ring-to-wheel speed ratio K, – (paper Table I: 3.93)."""

    def __post_init__(self):
        for name in ("teeth_ring", "teeth_sun", "final_drive_ratio"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"PlanetaryGearParams.{name} must be > 0 (got {getattr(self, name)!r})")
        if self.teeth_ring <= self.teeth_sun:
            raise ConfigError("PlanetaryGearParams.teeth_ring must exceed teeth_sun "
                              f"(got R={self.teeth_ring}, S={self.teeth_sun}); swap them?")


class PlanetaryGear:
    """Speed and torque relations of the power-split set."""

    def __init__(self, params: PlanetaryGearParams = PlanetaryGearParams()):
        self.params = params
        r, s = float(params.teeth_ring), float(params.teeth_sun)
        self.ring_share = r / (r + s)
        """Fraction of carrier torque reaching the ring, R/(R+S)."""
        self.sun_share = s / (r + s)
        """Fraction of carrier torque reacted by the sun, S/(R+S)."""
        self._r_over_s = r / s
        self._rs_over_s = (r + s) / s

    def sun_speed(self, speed_carrier_rad_s, speed_ring_rad_s):
        """ω_sun = ((R+S)·ω_carrier − R·ω_ring)/S, rad/s."""
        return self._rs_over_s * speed_carrier_rad_s - self._r_over_s * speed_ring_rad_s

    def carrier_speed_bounds(self, o, speed_ring_rad_s, speed_sun_max_rad_s):
        """Carrier (engine) speeds keeping |ω_sun| ≤ ω_sun_max at a given ring speed, rad/s.

        Returns:
            (low, high); low is clamped at 0 (the engine never turns backwards).
        """
        base = self.ring_share * speed_ring_rad_s
        span = self.sun_share * speed_sun_max_rad_s
        return o.maximum(base - span, 0.0), base + span

    def sun_torque(self, torque_carrier_nm):
        """Sun (MG1) torque reacting a carrier torque, T_sun = −T_c·S/(R+S), Nm."""
        return -self.sun_share * torque_carrier_nm

    def ring_torque(self, torque_carrier_nm):
        """Ring torque delivered by a carrier torque, T_c·R/(R+S), Nm."""
        return self.ring_share * torque_carrier_nm

    def carrier_torque_max_for_sun(self, torque_sun_max_nm):
        """Largest carrier torque whose sun reaction stays within ±T_sun_max, Nm."""
        return torque_sun_max_nm / self.sun_share
