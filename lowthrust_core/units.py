"""
Canonical units of the solver, and the one place where SI values are converted.

Inside the solver: length unit DU = the GEO radius of the central body (by default
6371 + 35793 km, as in Petukhov 2019), gravitational parameter mu = 1, mass unit = the
initial mass m0. Then the time unit is TU = sqrt(DU^3 / mu) and the acceleration unit
DU / TU^2. Every SI quantity enters and leaves through a `CanonicalUnits` instance.
"""

from dataclasses import dataclass
import math

G0_M_S2 = 9.80665
"""Standard gravity [m/s^2], converts a specific impulse [s] to an exhaust velocity."""


@dataclass(frozen=True)
class CanonicalUnits:
    """
    Scale factors between SI and the solver's canonical units.

    :ivar length_m: the length unit DU [m].
    :ivar mu_m3_s2: gravitational parameter of the central body [m^3/s^2].
    :ivar mass_kg: the mass unit (the initial spacecraft mass) [kg].

    """

    length_m: float
    mu_m3_s2: float
    mass_kg: float = 1.0

    @property
    def time_s(self):
        """Time unit TU = sqrt(DU^3/mu) [s]."""
        return math.sqrt(self.length_m ** 3 / self.mu_m3_s2)

    @property
    def velocity_m_s(self):
        """Velocity unit DU/TU [m/s]."""
        return self.length_m / self.time_s

    @property
    def acceleration_m_s2(self):
        """Acceleration unit DU/TU^2 [m/s^2]."""
        return self.length_m / self.time_s ** 2

    @property
    def force_n(self):
        """Force unit m0 DU/TU^2 [N]."""
        return self.mass_kg * self.acceleration_m_s2

    @property
    def energy_cost_m2_s3(self):
        """Return the unit of the power-limited cost 1/2 integral a^2 dt, DU^2/TU^3 [m^2/s^3]."""
        return self.length_m ** 2 / self.time_s ** 3

    def exhaust_velocity(self, isp_s):
        """Exhaust velocity c = Isp g0 in canonical units, from a specific impulse [s]."""
        return isp_s * G0_M_S2 / self.velocity_m_s
