"""
Geocentric Sun and Moon as heyoka expressions of time, in the frame of the elements (EME2000).

The dynamics need the positions of the Sun and the Moon as expressions of the flight time, so
that the costate equations (and the time costate l_t' = -dH/dt) come from symbolic
differentiation. The extremal carries them and their first derivative in t, its Jacobian
(`integrators.variational_equations`) their second: every operation is paid three times
at every Taylor order, so they are kept small (docs/method.md, section "Third bodies and
the Earth's shadow"):

- the Moon: ELP2000 (Chapront-Touze & Chapront), `heyoka.model.elp2000_cartesian_fk5`, the
  geocentric Moon [km] on the mean equator and equinox of J2000 of the FK5, truncated at
  MOON_THRESHOLD; time argument: TDB Julian centuries since J2000;
- the Sun: `sun_ellipse`, a Keplerian ellipse (heyoka's `kepE`), a constant and the
  periodic terms of SUN_TERMS at fixed frequencies (the Earth's wobble about the Earth-Moon
  barycentre, the planets' largest perturbations of the barycentre), whose numbers are
  runtime parameters fitted by least squares over [epoch, epoch + FIT_DAYS] (`sun_fit`)
  to the geocentric Sun of the theories, -EMB + mu_M/(mu_E + mu_M) r_Moon: VSOP2013 (Simon
  et al. 2013, `heyoka.model.vsop2013_cartesian_icrf(3, ...)`, the heliocentric
  barycentre on the ICRS axes) and ELP2000 with ELP2000's mass ratio, finely truncated
  (FIT_THRESHOLDS): the target is evaluated at the fit's samples, never integrated.

The frame: EME2000 here is the mean equator and equinox of J2000 of the IAU 2000 frame bias,
r_EME2000 = B r_ICRS with B = R1(-eta0) R2(xi0) R3(da0) (IERS Conventions 2010, eq. 5.21:
xi0 = -16.617 mas, eta0 = -6.8192 mas, da0 = -14.6 mas; `erfa.bp00`'s matrix rb, checked in
test/test_ephemeris.py). The Moon goes FK5 -> ICRS (`heyoka.model.rot_fk5j2000_icrs`) -> B,
one constant matrix; FK5 J2000 and this frame differ by a rotation of 30 mas (0.06 km at
the Moon, 22 km at the Sun).

The truncation and the fit were chosen by measurement (bench/sky_models.py,
docs/validation.md, section "The Sun and the Moon of the dynamics"): expression size and the
cost of the solver's systems against the position error.

The Moon's time argument is built from one runtime parameter pair, shared with the
certificate's tables (`time_argument`): EPOCH_PARAMETER, the epoch in TDB Julian centuries
since J2000, and TU_PARAMETER, the time unit in Julian centuries, so that the flight time
t [TU] gives T = epoch + tu t. LENGTH_PARAMETER is the km in DU. The Sun's parameters are
canonical (`sun_values`). A compiled system thus does not depend on the epoch or on the
length unit.
"""

import functools
import math

import heyoka as hy
import numpy as np

from . import compile_cache, epochs

MOON_THRESHOLD = 3e-6
"""ELP2000 truncation of the Moon of the Moon's pull."""
FIT_THRESHOLDS = {'sun': 1e-9, 'moon': 1e-5}
"""VSOP2013 and ELP2000 truncations of the geocentric Sun the dynamics' Sun is fitted to
(evaluated at the fit's samples only, never in an integrated system)."""
FIT_DAYS = 400.0
"""The window [epoch, epoch + FIT_DAYS] of the Sun's fit [days]: the longest fixed flight."""
FIT_STEP_DAYS = 1.0
"""Spacing of the fitted samples [days]: 9 a period of the shortest term (L + 2l, 9.2 days);
every 6 hours gives the same Sun to 5e-10 rad, and costs 4 to 10 times more (QR's threads on a
loaded machine: 2 to 8 s a fit against 0.4 to 1)."""
START_ECCENTRICITY = 0.0167
START_MEAN_ANOMALY_J2000_DEG = 357.5291092
"""The fit's start: the Earth's eccentricity, the Sun's mean anomaly l' at J2000 (Meeus eq.
47.3; its rate in MEAN_RATES_RAD_MILLENNIUM)."""

AU_KM = 149597870.7
"""The astronomical unit [km] (IAU 2012 resolution B2)."""
EARTH_GM_ELP, MOON_GM_ELP = (float(mu) for mu in hy.model.get_elp2000_mus())
"""Earth's and Moon's GM [m^3/s^2] of ELP2000 (the Earth-Moon barycentre's mass ratio)."""

EPOCH_PARAMETER = 'epoch_tdb_jc'
TU_PARAMETER = 'tu_jc'
LENGTH_PARAMETER = 'km_du'
TIME_PARAMETERS = (EPOCH_PARAMETER, TU_PARAMETER, LENGTH_PARAMETER)
"""The runtime parameters of every sky model, in this order (values: `time_values`)."""

_MAS = np.pi / (180.0 * 3600.0 * 1000.0)
FRAME_BIAS_MAS = {'xi0': -16.617, 'eta0': -6.8192, 'da0': -14.6}
"""IAU 2000 frame bias ICRS -> mean J2000 (IERS Conventions 2010, section 5.5.4) [mas]."""


def _rotation(axis, angle):
    """Rotation matrix R_axis(angle) of the IERS convention (it rotates the axes by +angle)."""
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    matrix = np.eye(3)
    matrix[i, i], matrix[i, j], matrix[j, i], matrix[j, j] = c, s, -s, c
    return matrix


def frame_bias():
    """Return the frame bias matrix B: r_EME2000 = B r_ICRS."""
    bias = FRAME_BIAS_MAS
    return (_rotation(0, -bias['eta0'] * _MAS) @ _rotation(1, bias['xi0'] * _MAS)
            @ _rotation(2, bias['da0'] * _MAS))


@functools.lru_cache(maxsize=None)
def fk5_to_eme2000():
    """Return the constant matrix of FK5 J2000 -> ICRS (heyoka's rotation) -> EME2000 (B)."""
    xyz = hy.make_vars('x', 'y', 'z')
    rotate = hy.cfunc(hy.model.rot_fk5j2000_icrs(list(xyz)), list(xyz))
    return frame_bias() @ rotate(np.eye(3))


def _apply(matrix, vector):
    """Product of a numpy 3x3 matrix and a 3-vector of expressions."""
    return [sum(float(matrix[i, j]) * vector[j] for j in range(3)) for i in range(3)]


def time_argument(t, epoch_jc, tu_jc):
    """TDB Julian centuries since J2000 at flight time t [TU]: epoch_jc + tu_jc t."""
    return epoch_jc + tu_jc * t


def moon_position(centuries, thresh=MOON_THRESHOLD):
    """
    Geocentric Moon [km] in EME2000, ELP2000 truncated at `thresh`.

    :param centuries: heyoka expression of TDB Julian centuries since J2000.
    :return: [x, y, z] expressions.
    """
    return _apply(fk5_to_eme2000(), hy.model.elp2000_cartesian_fk5(centuries, thresh=thresh))


def _sun_frequencies():
    """Return the periodic terms' frequencies [rad/day] (`SUN_TERMS`) from the mean arguments."""
    rates = dict(MEAN_RATES_RAD_MILLENNIUM)
    rates['L'] -= PRECESSION_RAD_MILLENNIUM
    return tuple(sum(k * rates[name] for name, k in term.items()) / DAYS_PER_MILLENNIUM
                 for term in SUN_TERMS)


DAYS_PER_MILLENNIUM = 365250.0
PRECESSION_RAD_MILLENNIUM = math.radians(50290.966 / 3600.0)
"""General precession in longitude [rad/Julian millennium] (5029.0966 arcsec/century, IAU
1976 / Lieske), which turns the Moon's mean longitude of date into a sidereal one."""
MEAN_RATES_RAD_MILLENNIUM = {
    'L': math.radians(4812678.8123421), 'D': math.radians(4452671.114034),
    'l': math.radians(4771988.675055), 'lp': math.radians(359990.502909),
    'F': math.radians(4832020.175233),
    'V': 10213.28555, 'E': 6283.07585, 'J': 529.69097}
"""Rates of the mean arguments [rad/Julian millennium]: the Moon's mean longitude L (of
date), elongation D, mean anomaly l, the Sun's mean anomaly l', the Moon's argument of
latitude F (Chapront-Touze & Chapront's ELP2000-82 values as Meeus, Astronomical
Algorithms, 2nd ed., eq. 47.1-47.5, give them); the mean longitudes of Venus, the Earth-Moon
barycentre and Jupiter (the frequencies of VSOP87, Bretagnon & Francou 1988)."""
SUN_TERMS = (
    {'L': 1}, {'L': 1, 'l': 1}, {'L': 1, 'D': 2, 'l': -1}, {'L': 1, 'D': -2, 'l': 1},
    {'L': 1, 'D': 2}, {'L': 1, 'D': -2}, {'F': 1}, {'F': 2, 'L': -1},
    {'L': 1, 'lp': 1}, {'L': 1, 'lp': -1}, {'L': 1, 'l': 2},
    {'E': 1, 'J': -1}, {'V': 2, 'E': -2}, {'V': 1, 'E': -1}, {'E': 2, 'J': -2})
"""The periodic terms of the Sun beside the ellipse, as combinations of the mean arguments.
The Earth's wobble about the barycentre (-EMB + mu_M/(mu_E + mu_M) r_Moon): the Moon's
sidereal month L, its eccentricity (L + l, L + 2l; L - l, of 8.85 years, is the constant
over the window), evection (L +- (2D - l)),
variation (L +- 2D), annual equation (L +- l'), its inclination (F, 2F - L); the
barycentre's largest planetary perturbations of periods under two years: Jupiter (E - J,
399 d; 2E - 2J, 199 d) and Venus (V - E, 584 d; 2V - 2E, 292 d). Chosen by measurement
(docs/validation.md, section "The Sun and the Moon of the dynamics")."""
SUN_FREQUENCIES_RAD_DAY = _sun_frequencies()
"""Frequencies of SUN_TERMS [rad/day] in an inertial frame."""

SUN_PARAMETERS = (('sun_e', 'sun_m0', 'sun_n')
                  + tuple(f'sun_w{k}' for k in range(len(SUN_TERMS)))
                  + tuple(f'sun_{vector}{axis}' for vector in 'abc' for axis in 'xyz')
                  + tuple(f'sun_{vector}{k}{axis}' for k in range(len(SUN_TERMS))
                          for vector in 'pq' for axis in 'xyz'))
"""Runtime parameters of the Sun (`sun_ellipse`), values: `sun_values`."""


def _split(parameters):
    """(e, M0, n, frequencies, A, B, C, [(P_k, Q_k)]) of a sequence of SUN_PARAMETERS."""
    count = len(SUN_TERMS)
    e, m0, n = parameters[:3]
    frequencies = parameters[3:3 + count]
    vectors = [parameters[3 + count + 3 * k:6 + count + 3 * k]
               for k in range(3 + 2 * count)]
    return e, m0, n, frequencies, vectors[:3], list(zip(vectors[3::2], vectors[4::2]))


def sun_ellipse(t, parameters):
    """
    Geocentric Sun [DU] in EME2000 at flight time t [TU]: ellipse and terms fitted over the window.

    s = A (cos E - e) + B sin E + C + sum_k P_k cos(w_k t) + Q_k sin(w_k t),
    E = kepE(e, M0 + n t): the Earth-Moon barycentre's Keplerian ellipse about the Sun seen
    from the Earth, and the periodic terms of SUN_TERMS at their fixed frequencies w_k
    (the Earth's wobble about the barycentre, the planets' largest perturbations).

    :param parameters: the expressions (or numbers) of SUN_PARAMETERS, in that order.
    :return: [x, y, z] expressions.
    """
    e, m0, n, frequencies, (a, b, c), terms = _split(parameters)
    anomaly = hy.kepE(e, m0 + n * t)
    cos_e, sin_e = hy.cos(anomaly) - e, hy.sin(anomaly)
    phases = [w * t for w in frequencies]
    waves = [(hy.cos(phase), hy.sin(phase)) for phase in phases]
    return [hy.sum([a[i] * cos_e, b[i] * sin_e, c[i]]
                   + [term[i] * wave for (p, q), pair in zip(terms, waves)
                      for term, wave in zip((p, q), pair)])
            for i in range(3)]


def theory_sun_position(centuries, thresh, moon_thresh):
    """
    Geocentric Sun [AU] in EME2000 of the theories, the reference of the fit (`sun_fit`).

    -EMB (VSOP2013) + mu_M/(mu_E + mu_M) r_Moon (ELP2000): the Earth lies at
    EMB - mu_M/(mu_E + mu_M) r_Moon (ELP2000's mass ratio).

    :param centuries: heyoka expression of TDB Julian centuries since J2000.
    :return: [x, y, z] expressions.
    """
    barycentre = hy.model.vsop2013_cartesian_icrf(3, centuries / 10.0, thresh=thresh)[:3]
    offset = MOON_GM_ELP / (EARTH_GM_ELP + MOON_GM_ELP) / AU_KM
    moon_icrs = hy.model.rot_fk5j2000_icrs(
        hy.model.elp2000_cartesian_fk5(centuries, thresh=moon_thresh))
    return _apply(frame_bias(), [-b + offset * m for b, m in zip(barycentre, moon_icrs)])


@functools.lru_cache(maxsize=None)
def _theory_sun():
    """
    Compiled f(centuries (1, n)) -> (3, n) [AU] of `theory_sun_position` at FIT_THRESHOLDS.

    In compact mode (5 s to compile against 10 s), kept in the compile cache.
    """
    centuries = hy.make_vars('centuries')
    return compile_cache.cfunc(theory_sun_position(centuries, FIT_THRESHOLDS['sun'],
                                                   FIT_THRESHOLDS['moon']),
                               vars=[centuries], compact_mode=True)


def _kepler(e, m0, n, days):
    """(cos E - e, sin E) of the ellipse (numpy) at days since the epoch."""
    mean = m0 + n * np.asarray(days, dtype=float)
    anomaly = mean + e * np.sin(mean)
    for _ in range(8):
        anomaly = anomaly - (anomaly - e * np.sin(anomaly) - mean) / (1.0 - e * np.cos(anomaly))
    return np.cos(anomaly) - e, np.sin(anomaly)


def _basis(elements, days):
    """
    Return the fit's basis at days since the epoch, (n, 3 + 2 len(SUN_TERMS)).

    The functions A, B, C, P_k, Q_k multiply, for the ellipse's elements (e, M0 [rad],
    n [rad/day]).
    """
    columns = list(_kepler(*elements, days)) + [np.ones_like(days)]
    for w in SUN_FREQUENCIES_RAD_DAY:
        columns += [np.cos(w * days), np.sin(w * days)]
    return np.stack(columns, axis=1)


def _sun_model_km(fit, days):
    """Evaluate the fitted Sun (numpy) at days since the epoch: (3, n) [km]."""
    count = len(SUN_TERMS)
    days = np.asarray(days, dtype=float)
    vectors = np.asarray(fit[3 + count:]).reshape(3 + 2 * count, 3)
    return (_basis(fit[:3], days) @ vectors).T


@functools.lru_cache(maxsize=None)
def sun_fit(epoch_tdb_jd):
    """
    Least-squares fit of `sun_ellipse` to the theories' Sun over [epoch, epoch + FIT_DAYS].

    The Sun is linear in its vectors and in nothing else but the ellipse's e, M0, n: these
    three are fitted (scipy's least_squares) with the vectors solved for at each trial
    (variable projection, by QR), from e = 0.0167 and the Sun's mean anomaly and its rate.
    Samples every FIT_STEP_DAYS. Units: km and days (`sun_values` turns them canonical).

    :return: the numbers of SUN_PARAMETERS [rad, rad/day, km].
    """
    days = np.arange(0.0, FIT_DAYS + FIT_STEP_DAYS / 2, FIT_STEP_DAYS)
    centuries = (float(epoch_tdb_jd) - epochs.J2000_JD + days) / epochs.DAYS_PER_JULIAN_CENTURY
    target = (_theory_sun()(centuries[None, :]) * AU_KM).T

    def vectors(elements):
        basis = _basis(elements, days)
        q, r = np.linalg.qr(basis)
        return basis, np.linalg.solve(r, q.T @ target)

    def residual(elements):
        basis, solution = vectors(elements)
        return (basis @ solution - target).ravel()
    rate = MEAN_RATES_RAD_MILLENNIUM['lp'] / DAYS_PER_MILLENNIUM
    start = [START_ECCENTRICITY, math.radians(START_MEAN_ANOMALY_J2000_DEG)
             + rate * (float(epoch_tdb_jd) - epochs.J2000_JD), rate]
    import scipy.optimize  # 0.46 s to import: only for a solve with the Sun
    elements = scipy.optimize.least_squares(residual, start, x_scale=[1e-3, 1e-2, 1e-5]).x
    return (tuple(float(v) for v in elements) + SUN_FREQUENCIES_RAD_DAY
            + tuple(float(v) for v in vectors(elements)[1].ravel()))


def sun_values(epoch_tdb_jd, units):
    """Values of SUN_PARAMETERS [canonical: rad, rad/TU, DU] for an epoch and units."""
    fit = sun_fit(float(epoch_tdb_jd))
    tu_days = units.time_s / epochs.SECONDS_PER_DAY
    km_du = 1e3 / units.length_m
    rates = 3 + len(SUN_TERMS)
    return (fit[:2] + tuple(w * tu_days for w in fit[2:rates])
            + tuple(v * km_du for v in fit[rates:]))


def sun_km(epoch_tdb_jd, days):
    """Evaluate the dynamics' Sun (numpy) [km] in EME2000 at TDB days since the epoch: (3, n)."""
    return _sun_model_km(sun_fit(float(epoch_tdb_jd)), np.atleast_1d(days))


def time_values(epoch_tdb_jd, units):
    """
    Values of TIME_PARAMETERS for an epoch and canonical units.

    :param epoch_tdb_jd: the departure epoch, TDB Julian date (`epochs.Epoch.tdb`).
    :param units: the `units.CanonicalUnits` of the transfer.
    """
    return ((float(epoch_tdb_jd) - epochs.J2000_JD) / epochs.DAYS_PER_JULIAN_CENTURY,
            units.time_s / (epochs.SECONDS_PER_DAY * epochs.DAYS_PER_JULIAN_CENTURY),
            1e3 / units.length_m)


@functools.lru_cache(maxsize=None)
def moon_evaluator(thresh=MOON_THRESHOLD):
    """Compiled numpy evaluator of the Moon: f(TDB centuries since J2000, array) -> (3, n) [km]."""
    centuries = hy.make_vars('centuries')
    function = hy.cfunc(moon_position(centuries, thresh), [centuries])
    return lambda values: function(np.atleast_1d(np.asarray(values, dtype=float))[None, :])
