"""
The Sun's and the Moon's gravity on a geocentric orbit: forces that depend on time.

The acceleration of a body of gravitational parameter mu_b at the geocentric position s on a
spacecraft at r is its pull on the spacecraft minus its pull on the Earth,

    a = mu_b [(s - r)/|s - r|^3 - s/|s|^3]

and is written in Battin's form (Battin, An Introduction to the Mathematics and Methods of
Astrodynamics, rev. ed. 1999, section 8.4; docs/method.md, "Third bodies and the Earth's
shadow"), free of the cancellation of the two nearly equal pulls:

    beta = r.(r - 2 s)/|s|^2,     |s - r|^2 = |s|^2 (1 + beta),
    f(beta) = (1 + beta)^(3/2) - 1 = beta (3 + 3 beta + beta^2) / (1 + (1 + beta)^(3/2)),
    a = -mu_b / (|s|^3 (1 + beta)^(3/2)) (r + f(beta) s).

In the radial / transverse / normal frame of the spacecraft (r = rho r^, rho = p/q) with the
body's components s_r, s_t, s_n, and beta = rho (rho - 2 s_r)/|s|^2:

    (a_r, a_t, a_n) = -mu_b / (|s|^3 (1 + beta)^(3/2)) (rho + f s_r, f s_t, f s_n).

`Sun` and `Moon` follow the force protocol of `forces` for forces that depend on time: `rtn`
and `drift` take the flight time t [TU] since the epoch as a heyoka expression, the body's
position comes from `ephemeris` (heyoka's VSOP2013 / ELP2000, EME2000), and `inertial` is the
certificate's independent formula: the body from pyerfa (`epv00`, `moon98`), the acceleration
in inertial Cartesian coordinates.
"""

import math

import erfa
import heyoka as hy
import numpy as np

from . import dynamics, ephemeris, epochs

SUN_GM_M3_S2 = 1.32712440041279419e20
"""The Sun's gravitational parameter [m^3/s^2] (JPL DE440, Park et al. 2021)."""
MOON_GM_M3_S2 = 4.902800118e12
"""The Moon's gravitational parameter [m^3/s^2] (JPL DE440)."""


def rtn_basis(x, K):
    """
    Radial, transverse and normal unit vectors of the orbit at x, K, as expressions.

    In the inertial frame of the elements, from the equinoctial frame f, g (the numpy
    counterpart is `elements.equinoctial_frame`, and `elements.mee_to_cartesian` for the
    position): r^ = cos L f + sin L g, t^ = -sin L f + cos L g, n^ = f x g =
    (2 iy, -2 ix, 1 - ix^2 - iy^2) / s2.

    :return: (r^, t^, n^), three 3-lists of expressions.
    """
    p, ex, ey, ix, iy, LK = x
    L, q, xi, s2 = dynamics.orbit_auxiliaries(x, K)
    cos_l, sin_l = hy.cos(L), hy.sin(L)
    f = [(1.0 + ix ** 2 - iy ** 2) / s2, 2.0 * ix * iy / s2, -2.0 * iy / s2]
    g = [2.0 * ix * iy / s2, (1.0 - ix ** 2 + iy ** 2) / s2, 2.0 * ix / s2]
    radial = [cos_l * a + sin_l * b for a, b in zip(f, g)]
    transverse = [cos_l * b - sin_l * a for a, b in zip(f, g)]
    normal = [2.0 * iy / s2, -2.0 * ix / s2, (1.0 - ix ** 2 - iy ** 2) / s2]
    return radial, transverse, normal


def position(x, K):
    """Inertial position r = (p/q) r^ [DU] at x, K (a 3-list of expressions)."""
    _, q, _, _ = dynamics.orbit_auxiliaries(x, K)
    radius = x[0] / q
    return [radius * component for component in rtn_basis(x, K)[0]]


def _battin_f(beta, root):
    """Return f(beta) = (1 + beta)^(3/2) - 1 without cancellation, root = (1 + beta)^(3/2)."""
    return beta * (3.0 + beta * (3.0 + beta)) / (1.0 + root)


def _rtn_terms(x, K, body, gm):
    """Return (c, rho, f, (s_r, s_t, s_n)): a_rtn = c (rho + f s_r, f s_t, f s_n)."""
    _, q, _, _ = dynamics.orbit_auxiliaries(x, K)
    rho = x[0] / q
    s_rtn = [sum(u * s for u, s in zip(axis, body)) for axis in rtn_basis(x, K)]
    s2 = sum(s * s for s in body)
    beta = rho * (rho - 2.0 * s_rtn[0]) / s2
    root = (1.0 + beta) ** 1.5
    c = -gm / (s2 ** 1.5 * root)
    return c, rho, _battin_f(beta, root), s_rtn


def battin_rtn(x, K, body, gm):
    """
    Third-body acceleration (a_r, a_t, a_n) [DU/TU^2] at x, K from a body at `body` [DU].

    :param body: the body's geocentric position, three expressions [DU] in the inertial frame.
    :param gm: the body's gravitational parameter [canonical] (an expression or a number).
    """
    c, rho, f, (s_r, s_t, s_n) = _rtn_terms(x, K, body, gm)
    return c * (rho + f * s_r), c * f * s_t, c * f * s_n


def battin_drift(x, K, primer, body, gm):
    """Return lambda . dx/dK = (p^2/q^3) A.a under `battin_rtn`, A = primer (A_r, A_t, A_n)."""
    c, rho, f, s_rtn = _rtn_terms(x, K, body, gm)
    _, q, _, _ = dynamics.orbit_auxiliaries(x, K)
    a_r, a_t, a_n = primer
    primer_s = a_r * s_rtn[0] + a_t * s_rtn[1] + a_n * s_rtn[2]
    return c * x[0] ** 2 / q ** 3 * (a_r * rho + f * primer_s)


def battin_inertial(r, s, gm):
    """
    Third-body acceleration [DU/TU^2] (numpy) at r from a body at s [DU], in Battin's form.

    :param r: (3,) or (3, n) spacecraft positions.
    :param s: body positions of the same shape.
    """
    r, s = np.asarray(r, dtype=float), np.asarray(s, dtype=float)
    s2 = np.sum(s * s, axis=0)
    beta = np.sum(r * (r - 2.0 * s), axis=0) / s2
    root = (1.0 + beta) ** 1.5
    return -gm / (s2 ** 1.5 * root) * (r + _battin_f(beta, root) * s)


class ErfaTable:
    """
    A body's geocentric position from pyerfa, computed on a grid of TDB days and interpolated.

    pyerfa's `epv00` costs about 0.5 ms a call (its series are long), too much for every
    right-hand side of the certificate: the positions are computed, vectorised, at nodes every
    `step_days` days in blocks of BLOCK nodes when first needed, and interpolated by the
    Lagrange polynomial of degree 5 on the six nodes around the date. The interpolation error
    is below a metre (test/test_third_body.py), far below the theories' differences.

    :param positions: function of an array of TDB days since J2000 -> (n, 3) positions [km]
        in EME2000.
    :param step_days: the spacing of the nodes [days].
    """

    BLOCK = 64
    WEIGHTS = [1.0 / math.prod(k - j for j in range(-2, 4) if j != k) for k in range(-2, 4)]

    def __init__(self, positions, step_days):
        """Build an empty table of `positions` at nodes every `step_days`."""
        self.positions = positions
        self.step_days = step_days
        self.blocks = {}
        self.window = (None, None)

    def _nodes(self, first):
        """Positions [km] at the six nodes first, ..., first + 5, (6, 3)."""
        rows = []
        for index in range(first, first + 6):
            block, offset = divmod(index, self.BLOCK)
            if block not in self.blocks:
                days = (block * self.BLOCK + np.arange(self.BLOCK)) * self.step_days
                self.blocks[block] = self.positions(days)
            rows.append(self.blocks[block][offset])
        return np.array(rows)

    def __call__(self, days):
        """Interpolated position [km] at TDB days since J2000 (a float)."""
        position = days / self.step_days
        index = math.floor(position)
        if self.window[0] != index:
            self.window = (index, self._nodes(index - 2))
        if position == index:
            return self.window[1][2].copy()
        differences = [position - index - k for k in range(-2, 4)]
        product = math.prod(differences)
        weights = np.array([w * product / d for w, d in zip(self.WEIGHTS, differences)])
        return weights @ self.window[1]


def _bias():
    return erfa.bp00(epochs.J2000_JD, 0.0)[0]


def erfa_sun_km(days):
    """Geocentric Sun [km] in EME2000 at TDB days since J2000 (array): -epv00's Earth, bias."""
    heliocentric = erfa.epv00(epochs.J2000_JD, np.asarray(days, dtype=float))[0]['p']
    return -(heliocentric @ _bias().T) * ephemeris.AU_KM


def erfa_moon_km(days):
    """Geocentric Moon [km] in EME2000 at TDB days since J2000 (array): moon98, bias."""
    moon = erfa.moon98(epochs.J2000_JD, np.asarray(days, dtype=float))['p']
    return (moon @ _bias().T) * ephemeris.AU_KM


SUN_TABLE = ErfaTable(erfa_sun_km, 0.25)
"""The certificate's Sun: epv00 every 6 hours, interpolated."""
MOON_TABLE = ErfaTable(erfa_moon_km, 1.0 / 24.0)
"""The certificate's Moon: moon98 every hour, interpolated."""


def _days(values, t):
    """TDB days since J2000 at flight time t [TU] from the ephemeris' time parameters."""
    return epochs.DAYS_PER_JULIAN_CENTURY * (values[0] + values[1] * t)


def erfa_sun(values, t):
    """Geocentric Sun [DU] in EME2000 at flight time t [TU] from pyerfa (`SUN_TABLE`)."""
    return SUN_TABLE(_days(values, t)) * values[2]


def erfa_moon(values, t):
    """Geocentric Moon [DU] in EME2000 at flight time t [TU] from pyerfa (`MOON_TABLE`)."""
    return MOON_TABLE(_days(values, t)) * values[2]


class _ThirdBody:
    """
    The protocol of a third body; a subclass names the body, its GM, its positions.

    Runtime parameters: the ephemeris' time and length (TIME_PARAMETERS, which the
    certificate's pyerfa tables read), the body's GM, then those of its position in the
    dynamics (`position_parameters`).
    """

    kind = 'acceleration'
    time_dependent = True
    gm_m3_s2 = None

    @classmethod
    def values(cls, spec):
        """Runtime parameter values [canonical]: time and length, GM, the position's."""
        return (ephemeris.time_values(spec.epoch_tdb_jd, spec.units)
                + (cls.gm_m3_s2 / spec.units.mu_m3_s2,) + cls.position_values(spec))

    @classmethod
    def rtn(cls, x, K, parameters, t):
        """RTN acceleration (a_r, a_t, a_n) [DU/TU^2] at x, K and flight time t [TU]."""
        return battin_rtn(x, K, cls.body(parameters, t), parameters[3])

    @classmethod
    def drift(cls, x, K, primer, parameters, t):
        """Return lambda . dx/dK = (p^2/q^3) A.a of the body's pull, A = primer."""
        return battin_drift(x, K, primer, cls.body(parameters, t), parameters[3])

    @classmethod
    def inertial(cls, r, values, t):
        """Inertial acceleration [DU/TU^2] at r [DU], flight time t [TU], body from pyerfa."""
        return battin_inertial(r, cls.erfa_body(values, t), values[3])


class Sun(_ThirdBody):
    """The Sun's pull on a geocentric orbit (an ellipse in the dynamics, epv00 to certify)."""

    name = 'sun'
    parameters = ephemeris.TIME_PARAMETERS + ('sun_gm',) + ephemeris.SUN_PARAMETERS
    gm_m3_s2 = SUN_GM_M3_S2
    erfa_body = staticmethod(erfa_sun)

    @staticmethod
    def position_values(spec):
        """Values of the fitted ellipse's parameters (`ephemeris.sun_values`)."""
        return ephemeris.sun_values(spec.epoch_tdb_jd, spec.units)

    @staticmethod
    def body(parameters, t):
        """Geocentric position [DU] of the Sun at flight time t [TU] (expressions)."""
        return ephemeris.sun_ellipse(t, parameters[4:])


class Moon(_ThirdBody):
    """The Moon's pull on a geocentric orbit (ELP2000 in the dynamics, moon98 to certify)."""

    name = 'moon'
    parameters = ephemeris.TIME_PARAMETERS + ('moon_gm',)
    gm_m3_s2 = MOON_GM_M3_S2
    erfa_body = staticmethod(erfa_moon)

    @staticmethod
    def position_values(spec):
        """No parameters besides the time's: ()."""
        return ()

    @staticmethod
    def body(parameters, t):
        """Geocentric position [DU] of the Moon at flight time t [TU] (expressions)."""
        epoch_jc, tu_jc, km_du = parameters[:3]
        centuries = ephemeris.time_argument(t, epoch_jc, tu_jc)
        return [km_du * s for s in ephemeris.moon_position(centuries)]
