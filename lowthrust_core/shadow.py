"""
The Earth's shadow: the fraction nu in [0, 1] of the Sun's disk a spacecraft sees.

Two models of Montenbruck & Gill (Satellite Orbits, 2000, section 3.4), each in two forms
(docs/method.md, "Third bodies and the Earth's shadow"):

- `hard_factor` (numpy), the models themselves, for the certificate: `cylindrical`, the
  shadow of parallel rays (nu = 0 behind the Earth, r.s^ < 0, inside the cylinder of the
  Earth's radius, |r - (r.s^) s^| < R_E, else 1); `conical`, the occulted fraction of the
  Sun's disk of apparent radius a = asin(R_S/|s - r|) by the Earth's disk of apparent
  radius b = asin(R_E/|r|) at the apparent separation c of their centres.
- `smoothed_factor` (heyoka), for the dynamics, analytic in the state outside the Earth,
  of the smooth argument

      u = (|d| sqrt(r.r - R_E^2) + r.d) / (R_E R_S),

  with d = s - r (conical) or d = s (cylindrical: the direction of parallel rays). It is
  (cos b - cos c)/(a sin b) with a = R_S/|d|: u = 0 exactly on the boundary of the model
  (c = b: the Sun's centre on the Earth's limb, the middle of the penumbra; for parallel
  rays the cylinder), u ~ (c - b)/a near it (the distance of the Sun's centre from the
  Earth's limb in apparent solar radii), and it is smooth everywhere outside the Earth (no
  acos, no singularity on the shadow's axis). cylindrical: nu = (1 + tanh(u/eps))/2, a step
  as eps -> 0. conical: the model's own occulted fraction (`penumbra`) at u clamped
  smoothly, over a width eps, between the contacts u_- (c = b - a) and u_+ (c = b + a)
  (`_Contacts`): inside the penumbra it is the hard factor to rounding, and the largest
  difference, at the contacts, is about 0.62 eps^1.5 (docs/validation.md, "The Earth's
  shadow"). Its softplus terms are written so that no exponential exceeds e^270 down to
  `MIN_SMOOTHING`, where the Taylor integration stays finite and accurate.

The smoothing eps (runtime parameter SMOOTHING) is the width of the transition in apparent
solar radii; the continuation sharpens it (`end_conditions.shadow_smoothings`).

A Taylor integrator cannot see the edge coming: past |u/eps| ~ 18, 1 - tanh^2 is 0 in
double precision (the conical clamp's softplus is as flat beyond its contacts), so every
Taylor coefficient of nu is 0 and heyoka sizes its steps by the orbit alone, which steps
over the whole edge (docs/validation.md, "The Earth's shadow in the seed cases": errors of
0.1 to 0.6 where the tolerance asked 1e-10 to 1e-14). `edges` gives the levels at which a
step must end (`integrators`: events that cut the step and let the propagation go on):
u = +-EDGE_LEVEL eps for the tanh, EDGE_LEVEL eps outside each contact for the conical
clamp; beyond them nu is 0 or 1 to 1e-13 or better, and from them the coefficients show
the edge.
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
SATURATION = (1.5, 20.0)
"""The conical clamp works on w = W tanh(u/W), W = SATURATION[0] + SATURATION[1] eps, with
|w| < W. Its two softplus arguments, (w_- - w)/eps and (w - w_+)/eps (`_Contacts`), are
negative inside the penumbra and positive only beyond a contact, below (W - |w_-+|)/eps,
about W (1 - tanh(1/W))/eps (the contacts at |u| ~ 1): 268 at MIN_SMOOTHING, 143 at eps
0.005, 80 at 0.01. A broad eps still reaches 0 and 1 (the clamp's fraction comes within
exp(-(W - 1)/eps) < exp(-20) of them as |u| grows; the contacts are at |w| < 1), and the
levels EDGE_LEVEL eps outside the contacts lie inside (-W, W) at every eps."""
MIN_SMOOTHING = 2.5e-3
"""
Smallest eclipse smoothing of the conical clamp: its largest softplus argument (268,
`SATURATION`) stays below the 326 that the former form, softplus((w - w_-)/eps) -
softplus((w - w_+)/eps) with arguments up to (W + |w_-|)/eps, reached at eps 0.0078, the
smallest at which it still propagated case C: at 0.005 (497) the Taylor coefficients of
its exp overflowed and the variational propagations went wrong or NaN; at 0.0025 (972) nu
itself overflowed (docs/validation.md, "The Earth's shadow").
"""
CONTACT_MARGIN = 1e-10
"""Fraction of the penumbra by which the clamped u stays inside the contacts: there the overlap
formula's sqrt(1 - cos^2 alpha) is singular, and cos alpha carries rounding of about 1e-13."""
MODELS = ('cylindrical', 'conical')
EDGE_LEVEL = 16.0
"""Distance in eps of the levels that end a step before an edge (`edges`) from u = 0 (the
tanh: nu flat beyond them to 2 exp(-32) = 2.5e-14, and 1 - tanh^2 = 5e-14 there is still far
above the rounding) or from a contact (the conical clamp: its fraction within exp(-16) of 0
or 1, nu within 0.65 (exp(-16) eps)^1.5 < 1e-13 of the hard factor)."""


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
    """
    Smoothed shadow factor nu (heyoka) of smoothing eps: the hard model's as eps -> 0.

    cylindrical: (1 + tanh(u/eps))/2. conical: the occulted fraction of the Sun's disk
    (`penumbra`) at the argument u clamped smoothly into the penumbra (`_Contacts`).
    """
    if model == 'cylindrical':
        u = smoothed_argument(model, r, sun, earth_radius, sun_radius)
        return 0.5 * (1.0 + hy.tanh(u / smoothing))
    geometry = _Cone(r, sun, earth_radius, sun_radius)
    contacts = _Contacts(geometry, smoothing)
    return penumbra(geometry, contacts.clamped)


def edge_levels(model, r, sun, earth_radius, sun_radius, smoothing):
    """
    Return the expressions whose zeros end a step before the shadow's edges (heyoka).

    cylindrical: u -+ EDGE_LEVEL eps. conical: u at w = w_+ + EDGE_LEVEL eps and at
    w = w_- - EDGE_LEVEL eps, outside each contact in the saturated argument w, written in u:
    w is flat to the last bit far from the shadow, and an event is found on the step's
    polynomial of its expression.
    """
    if model == 'cylindrical':
        u = smoothed_argument(model, r, sun, earth_radius, sun_radius)
        return (u - EDGE_LEVEL * smoothing, u + EDGE_LEVEL * smoothing)
    cone = _Cone(r, sun, earth_radius, sun_radius)
    contacts = _Contacts(cone, smoothing)
    return (cone.u - contacts.unsaturated(contacts.upper + EDGE_LEVEL * smoothing),
            cone.u - contacts.unsaturated(contacts.lower - EDGE_LEVEL * smoothing))


class _Cone:
    """The conical model's angles at r: a, b, cos b, the scale q of u and u itself."""

    def __init__(self, r, sun, earth_radius, sun_radius):
        d = _ray('conical', r, sun)
        r2 = sum(x * x for x in r)
        r_norm, d_norm = hy.sqrt(r2), hy.sqrt(sum(x * x for x in d))
        self.a = hy.asin(sun_radius / d_norm)
        self.b = hy.asin(earth_radius / r_norm)
        self.cos_b = hy.sqrt(r2 - earth_radius ** 2) / r_norm
        self.q = earth_radius * sun_radius / (r_norm * d_norm)
        self.u = smoothed_argument('conical', r, sun, earth_radius, sun_radius)

    def argument_at(self, c):
        """Return u at the separation c of the centres (cos c = cos b - q u)."""
        return (self.cos_b - hy.cos(c)) / self.q


class _Contacts:
    """
    u saturated to w, the contacts w_-+ in it, and u clamped smoothly between them.

    The clamped w is w_- + span f, span = w_+ - w_-, with the fraction
    f = eps (softplus((w - w_-)/eps) - softplus((w - w_+)/eps))/span, written with
    softplus(x) = x + softplus(-x) as ((w - w_-) + eps (softplus((w_- - w)/eps)
    - softplus((w - w_+)/eps)))/span: the same function, whose exponentials are below 1
    inside the penumbra and grow only beyond a contact (`SATURATION`), so that their Taylor
    coefficients stay finite down to MIN_SMOOTHING.
    """

    def __init__(self, cone, smoothing):
        self.width = width = SATURATION[0] + SATURATION[1] * smoothing
        self.w = width * hy.tanh(cone.u / width)
        self.upper = width * hy.tanh(cone.argument_at(cone.b + cone.a) / width)
        self.lower = width * hy.tanh(cone.argument_at(cone.b - cone.a) / width)
        span = self.upper - self.lower
        inner = (self.w - self.lower) / smoothing
        fraction = (self.w - self.lower + smoothing * (_softplus(-inner) - _softplus(
            (self.w - self.upper) / smoothing))) / span
        fraction = CONTACT_MARGIN + (1.0 - 2.0 * CONTACT_MARGIN) * fraction
        self.clamped = self.unsaturated(self.lower + span * fraction)

    def unsaturated(self, w):
        """Return u at the saturated argument w: W atanh(w/W)."""
        return self.width * hy.atanh(w / self.width)


def _softplus(x):
    """log(1 + e^x) (heyoka); its arguments stay below 270 (`SATURATION`)."""
    return hy.log(1.0 + hy.exp(x))


def penumbra(cone, u):
    """
    Return the fraction of the Sun's disk seen at an argument u inside the penumbra: heyoka.

    The separation c from cos c = cos b - q u, then the two-disk overlap of the hard model,
    cos alpha = x/a and sin beta = (a/b) sin alpha: nu = 1 - (alpha - sin alpha cos alpha
    + (b/a)^2 (beta - sin beta cos beta))/pi (docs/method.md, "The smoothed shadow").
    """
    a, b = cone.a, cone.b
    c = hy.acos(cone.cos_b - cone.q * u)
    cos_alpha = (c * c + a * a - b * b) / (2.0 * a * c)
    sin_alpha = hy.sqrt(1.0 - cos_alpha * cos_alpha)
    sin_beta = a / b * sin_alpha
    cos_beta = (c - a * cos_alpha) / b
    area = (hy.acos(cos_alpha) - sin_alpha * cos_alpha
            + (b / a) ** 2 * (hy.asin(sin_beta) - sin_beta * cos_beta))
    return 1.0 - area / np.pi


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
