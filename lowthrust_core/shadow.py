"""
The Earth's shadow: the fraction nu in [0, 1] of the Sun's disk a spacecraft sees.

Two models of Montenbruck & Gill (Satellite Orbits, 2000, section 3.4), each in two forms
(docs/method.md, "Third bodies and the Earth's shadow"):

- `hard_factor` (numpy), the models themselves, for the certificate: `cylindrical`, the
  shadow of parallel rays (nu = 0 behind the Earth, r.s^ < 0, inside the cylinder of the
  Earth's radius, |r - (r.s^) s^| < R_E, else 1); `conical`, the occulted fraction of the
  Sun's disk of apparent radius a = asin(R_S/|s - r|) by the Earth's disk of apparent
  radius b = asin(R_E/|r|) at the apparent separation c of their centres.
- `smoothed_factor` (heyoka), for the dynamics: nu = (1 + tanh(u/eps))/2 of the smooth
  argument

      u = (|d| sqrt(r.r - R_E^2) + r.d) / (R_E R_S),

  with d = s - r (conical) or d = s (cylindrical: the direction of parallel rays). It is
  (cos b - cos c)/(a sin b) with a = R_S/|d|: u = 0 exactly on the boundary of the model
  (c = b: the Sun's centre on the Earth's limb, the middle of the penumbra; for parallel
  rays the cylinder), u ~ (c - b)/a near it (the distance of the Sun's centre from the
  Earth's limb in apparent solar radii: the penumbra is -1 < u < 1), and it is smooth
  everywhere outside the Earth (no acos, no singularity on the shadow's axis).

The smoothing eps (runtime parameter SMOOTHING) is the half-width of the transition in
apparent solar radii. For the conical model eps = CONICAL_SMOOTHING (0.62) is the tanh
closest to the true penumbra (largest difference 0.044 in nu, measured in
docs/validation.md, section "The Earth's shadow"): sharpening further moves away from the
model. The cylindrical model is a step, approached as eps -> 0.

A Taylor integrator cannot see the edge coming: past |u/eps| ~ 18, 1 - tanh^2 is 0 in
double precision, so every Taylor coefficient of nu is 0 and heyoka sizes its steps by the
orbit alone, which steps over the whole edge (docs/validation.md, "The Earth's shadow in the
seed cases": errors of 0.1 to 0.6 where the tolerance asked 1e-10 to 1e-14). `edges`
gives the levels u = +-EDGE_LEVEL eps at which a step must end (`integrators`: events that
cut the step and let the propagation go on); beyond them nu is 0 or 1 to
2 exp(-2 EDGE_LEVEL) = 2.5e-14, and from them the coefficients show the edge.
"""

import heyoka as hy
import numpy as np

from . import ephemeris, third_body

EARTH_RADIUS_KM = 6378.137
"""Radius of the shadow-casting Earth [km] (WGS-84 equatorial radius)."""
SUN_RADIUS_KM = 695700.0
"""Radius of the Sun [km] (IAU 2015 resolution B3, nominal)."""
SMOOTHING = 'eclipse_smoothing'
"""Runtime parameter of the smoothed shadow: the width eps of the tanh in solar radii."""
CONICAL_SMOOTHING = 0.62
"""The eps at which the smoothed conical shadow is closest to the model (max |d nu| 0.044)."""
MODELS = ('cylindrical', 'conical')
EDGE_LEVEL = 16.0
"""|u|/eps of the levels that end a step before the edge (`edges`): nu is flat beyond them to
2 exp(-32) = 2.5e-14, and 1 - tanh^2 = 5e-14 there is still far above the rounding."""


def _ray(model, r, sun):
    """Vector d from the spacecraft towards the Sun's light: s - r, or s (parallel rays)."""
    if model == 'conical':
        return [s - x for s, x in zip(sun, r)]
    if model == 'cylindrical':
        return list(sun)
    raise ValueError(f'unknown shadow model {model!r} (one of {", ".join(MODELS)})')


def smoothed_argument(model, r, sun, earth_radius, sun_radius):
    """
    Return the smooth shadow argument u (heyoka): u < 0 in the shadow, ~ (c - b)/a at its edge.

    :param r: spacecraft position, three expressions; `sun` the Sun's (geocentric, same unit).
    :param earth_radius: R_E and `sun_radius` R_S in the unit of r (expressions or numbers).
    """
    d = _ray(model, r, sun)
    r2 = sum(x * x for x in r)
    d_norm = hy.sqrt(sum(x * x for x in d))
    r_dot_d = sum(x * y for x, y in zip(r, d))
    return (d_norm * hy.sqrt(r2 - earth_radius ** 2) + r_dot_d) / (earth_radius * sun_radius)


def smoothed_factor(model, r, sun, earth_radius, sun_radius, smoothing):
    """Smoothed shadow factor nu = (1 + tanh(u/eps))/2 (heyoka), eps = `smoothing`."""
    u = smoothed_argument(model, r, sun, earth_radius, sun_radius)
    return 0.5 * (1.0 + hy.tanh(u / smoothing))


def edge_levels(model, r, sun, earth_radius, sun_radius, smoothing):
    """Return the expressions u -+ EDGE_LEVEL eps (heyoka), zero where a step must end."""
    u = smoothed_argument(model, r, sun, earth_radius, sun_radius)
    return (u - EDGE_LEVEL * smoothing, u + EDGE_LEVEL * smoothing)


def hard_factor(model, r, sun, earth_radius, sun_radius):
    """
    Shadow factor of the model itself (numpy), Montenbruck & Gill section 3.4.

    :param r: (3,) or (3, n) spacecraft positions; `sun` the Sun's, of the same shape.
    :return: nu in [0, 1], a float or an (n,) array.
    """
    r, sun = np.asarray(r, dtype=float), np.asarray(sun, dtype=float)
    if model == 'cylindrical':
        sun_hat = sun / np.linalg.norm(sun, axis=0)
        along = np.sum(r * sun_hat, axis=0)
        across = np.linalg.norm(r - along * sun_hat, axis=0)
        return np.where((along < 0.0) & (across < earth_radius), 0.0, 1.0)
    if model != 'conical':
        raise ValueError(f'unknown shadow model {model!r} (one of {", ".join(MODELS)})')
    d = sun - r
    r_norm, d_norm = np.linalg.norm(r, axis=0), np.linalg.norm(d, axis=0)
    a = np.arcsin(sun_radius / d_norm)
    b = np.arcsin(earth_radius / r_norm)
    c = np.arccos(np.clip(-np.sum(r * d, axis=0) / (r_norm * d_norm), -1.0, 1.0))
    safe_c = np.maximum(c, 1e-300)
    x = (c ** 2 + a ** 2 - b ** 2) / (2.0 * safe_c)
    y = np.sqrt(np.maximum(a ** 2 - x ** 2, 0.0))
    area = (a ** 2 * np.arccos(np.clip(x / a, -1.0, 1.0))
            + b ** 2 * np.arccos(np.clip((c - x) / b, -1.0, 1.0)) - c * y)
    partial = 1.0 - area / (np.pi * a ** 2)
    return np.where(c >= a + b, 1.0,
                    np.where(c <= b - a, 0.0,
                             np.where(c <= a - b, 1.0 - (b / a) ** 2, partial)))


class _Shadow:
    """A shadow model as a thrust factor of the force protocol (`forces`)."""

    kind = 'thrust_factor'
    time_dependent = True
    model = None
    parameters = (ephemeris.TIME_PARAMETERS + ephemeris.SUN_PARAMETERS
                  + ('earth_radius_du', 'sun_radius_du', SMOOTHING))
    _RADII = len(ephemeris.TIME_PARAMETERS) + len(ephemeris.SUN_PARAMETERS)
    """Index of earth_radius_du among the parameters."""

    @classmethod
    def values(cls, spec):
        """Runtime parameter values: time and length, the Sun's ellipse, the radii [DU], eps."""
        km_du = 1e3 / spec.units.length_m
        return (ephemeris.time_values(spec.epoch_tdb_jd, spec.units)
                + ephemeris.sun_values(spec.epoch_tdb_jd, spec.units)
                + (EARTH_RADIUS_KM * km_du, SUN_RADIUS_KM * km_du,
                   float(spec.solver[SMOOTHING])))

    @classmethod
    def _geometry(cls, x, K, parameters, t):
        """(spacecraft, Sun, Earth radius, Sun radius, smoothing) as heyoka expressions."""
        earth_radius, sun_radius, smoothing = parameters[cls._RADII:cls._RADII + 3]
        sun = ephemeris.sun_ellipse(t, parameters[len(ephemeris.TIME_PARAMETERS):cls._RADII])
        return third_body.position(x, K), sun, earth_radius, sun_radius, smoothing

    @classmethod
    def factor(cls, x, K, parameters, t):
        """Smoothed shadow factor nu at x, K and flight time t [TU] (heyoka expression)."""
        return smoothed_factor(cls.model, *cls._geometry(x, K, parameters, t))

    @classmethod
    def edges(cls, x, K, parameters, t):
        """Expressions of x, K, t whose zeros must end an integrator step (`edge_levels`)."""
        return edge_levels(cls.model, *cls._geometry(x, K, parameters, t))

    @classmethod
    def hard(cls, r, values, t):
        """Shadow factor of the model at r [DU] and flight time t [TU], the Sun from pyerfa."""
        return float(hard_factor(cls.model, r, third_body.erfa_sun(values, t),
                                 values[cls._RADII], values[cls._RADII + 1]))


class Cylindrical(_Shadow):
    """The cylindrical shadow (Montenbruck & Gill section 3.4.1)."""

    name = 'shadow_cylindrical'
    model = 'cylindrical'


class Conical(_Shadow):
    """The conical shadow with penumbra (Montenbruck & Gill section 3.4.2)."""

    name = 'shadow_conical'
    model = 'conical'
