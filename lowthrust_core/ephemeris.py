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
- the Sun: `sun_ellipse`, a Keplerian ellipse (heyoka's `kepE`) and a circle of the Moon's
  sidereal period (the Earth's wobble about the Earth-Moon barycentre), whose 16 numbers
  are runtime parameters fitted by least squares over [epoch, epoch + FIT_DAYS]
  (`sun_fit`) to the geocentric Sun of the theories, -EMB + mu_M/(mu_E + mu_M) r_Moon:
  VSOP2013 (Simon et al. 2013, `heyoka.model.vsop2013_cartesian_icrf(3, ...)`, the
  heliocentric barycentre on the ICRS axes) and ELP2000 with ELP2000's mass ratio.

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

from . import epochs

MOON_THRESHOLD = 3e-6
"""ELP2000 truncation of the Moon of the Moon's pull."""
FIT_THRESHOLDS = {'sun': 1e-7, 'moon': 1e-5}
"""VSOP2013 and ELP2000 truncations of the geocentric Sun the dynamics' ellipse is fitted to."""
FIT_DAYS = 400.0
"""The window [epoch, epoch + FIT_DAYS] of the fit of the Sun's ellipse [days]."""
FIT_STEP_DAYS = 0.25
"""Spacing of the fitted samples [days]."""
MOON_SIDEREAL_DAYS = 27.321661
"""The Moon's sidereal period [days]: the period of the Earth's wobble about the barycentre."""

AU_KM = 149597870.7
"""The astronomical unit [km] (IAU 2012 resolution B2)."""
EARTH_GM_ELP, MOON_GM_ELP = (float(mu) for mu in hy.model.get_elp2000_mus())
"""Earth's and Moon's GM [m^3/s^2] of ELP2000 (the Earth-Moon barycentre's mass ratio)."""
SUN_EMB_GM_AU3_DAY2 = float(sum(hy.model.get_vsop2013_mus()[i] for i in (0, 3)))
"""GM of the Sun plus the Earth-Moon barycentre [AU^3/day^2] of VSOP2013 (the osculating
ellipse the fit starts from)."""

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


SUN_PARAMETERS = ('sun_e', 'sun_m0', 'sun_n', 'sun_nu') + tuple(
    f'sun_{vector}{axis}' for vector in 'abcd' for axis in 'xyz')
"""Runtime parameters of the Sun's ellipse (`sun_ellipse`), values: `sun_values`."""


def sun_ellipse(t, parameters):
    """
    Geocentric Sun [DU] in EME2000 at flight time t [TU]: the ellipse fitted over the window.

    s = A (cos E - e) + B sin E + C cos(nu t) + D sin(nu t), E = kepE(e, M0 + n t): the
    Earth-Moon barycentre's Keplerian ellipse about the Sun seen from the Earth, and the
    Earth's monthly wobble about the barycentre as a circle of the Moon's sidereal rate nu.

    :param parameters: the expressions (or numbers) of SUN_PARAMETERS, in that order.
    :return: [x, y, z] expressions.
    """
    e, m0, n, nu = parameters[:4]
    a, b, c, d = (parameters[4 + 3 * k:7 + 3 * k] for k in range(4))
    anomaly = hy.kepE(e, m0 + n * t)
    cos_e, sin_e = hy.cos(anomaly) - e, hy.sin(anomaly)
    cos_nu, sin_nu = hy.cos(nu * t), hy.sin(nu * t)
    return [a[k] * cos_e + b[k] * sin_e + c[k] * cos_nu + d[k] * sin_nu for k in range(3)]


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
    """Compiled f(centuries (1, n)) -> (3, n) [AU] of `theory_sun_position` at FIT_THRESHOLDS."""
    centuries = hy.make_vars('centuries')
    return hy.cfunc(theory_sun_position(centuries, FIT_THRESHOLDS['sun'],
                                        FIT_THRESHOLDS['moon']), [centuries])


@functools.lru_cache(maxsize=None)
def _barycentre_state():
    """Compiled f(centuries (1, n)) -> (6, n) of VSOP2013's barycentre [AU, AU/day], ICRS."""
    centuries = hy.make_vars('centuries')
    return hy.cfunc(hy.model.vsop2013_cartesian_icrf(3, centuries / 10.0,
                                                     thresh=FIT_THRESHOLDS['sun'])[:6],
                    [centuries])


def _ellipse_km(fit, days):
    """Evaluate the fitted ellipse (numpy) at days since the epoch: (3, n) [km]."""
    e, m0, n, nu = fit[:4]
    vectors = fit[4:].reshape(4, 3, 1)
    mean = m0 + n * np.asarray(days, dtype=float)
    anomaly = mean + e * np.sin(mean)
    for _ in range(8):
        anomaly = anomaly - (anomaly - e * np.sin(anomaly) - mean) / (1.0 - e * np.cos(anomaly))
    return (vectors[0] * (np.cos(anomaly) - e) + vectors[1] * np.sin(anomaly)
            + vectors[2] * np.cos(nu * days) + vectors[3] * np.sin(nu * days))


@functools.lru_cache(maxsize=None)
def sun_fit(epoch_tdb_jd):
    """
    Least-squares fit of `sun_ellipse` to the theories' Sun over [epoch, epoch + FIT_DAYS].

    Started from the osculating ellipse of the barycentre at the epoch (VSOP2013, GM of the
    Sun and the Earth-Moon barycentre), the wobble from a linear fit at that ellipse; the
    samples are every FIT_STEP_DAYS. Units: km and days (`sun_values` turns them canonical).

    :return: the 16 numbers of SUN_PARAMETERS [rad, rad/day, km].
    """
    days = np.arange(0.0, FIT_DAYS + FIT_STEP_DAYS / 2, FIT_STEP_DAYS)
    centuries = (float(epoch_tdb_jd) - epochs.J2000_JD + days) / epochs.DAYS_PER_JULIAN_CENTURY
    target = _theory_sun()(centuries[None, :]) * AU_KM
    gm = SUN_EMB_GM_AU3_DAY2 * AU_KM ** 3
    state = -_barycentre_state()(centuries[:1, None])[:, 0].reshape(2, 3) * AU_KM
    position, velocity = frame_bias() @ state[0], frame_bias() @ state[1]
    momentum = np.cross(position, velocity)
    radius = np.linalg.norm(position)
    eccentricity = np.cross(velocity, momentum) / gm - position / radius
    e = np.linalg.norm(eccentricity)
    axis = 1.0 / (2.0 / radius - velocity @ velocity / gm)
    periapsis = eccentricity / e
    normal = np.cross(momentum, periapsis) / np.linalg.norm(momentum)
    anomaly = math.atan2(position @ velocity / math.sqrt(gm * axis), 1.0 - radius / axis)
    nu = 2.0 * np.pi / MOON_SIDEREAL_DAYS
    fit = np.concatenate([[e, anomaly - e * math.sin(anomaly), math.sqrt(gm / axis ** 3), nu],
                          axis * periapsis, axis * math.sqrt(1.0 - e * e) * normal,
                          np.zeros(6)])
    wobble = target - _ellipse_km(fit, days)
    basis = np.stack([np.cos(nu * days), np.sin(nu * days)], axis=1)
    fit[10:] = np.linalg.lstsq(basis, wobble.T, rcond=None)[0].ravel()
    free = [0, 1, 2] + list(range(4, 16))

    def residual(values):
        trial = fit.copy()
        trial[free] = values
        return (_ellipse_km(trial, days) - target).ravel()
    import scipy.optimize  # 0.46 s to import: only for a solve with the Sun
    fit[free] = scipy.optimize.least_squares(residual, fit[free], x_scale='jac').x
    return tuple(float(v) for v in fit)


def sun_values(epoch_tdb_jd, units):
    """Values of SUN_PARAMETERS [canonical: rad, rad/TU, DU] for an epoch and units."""
    fit = sun_fit(float(epoch_tdb_jd))
    tu_days = units.time_s / epochs.SECONDS_PER_DAY
    km_du = 1e3 / units.length_m
    return ((fit[0], fit[1], fit[2] * tu_days, fit[3] * tu_days)
            + tuple(v * km_du for v in fit[4:]))


def sun_km(epoch_tdb_jd, days):
    """Evaluate the dynamics' Sun (numpy) [km] in EME2000 at TDB days since the epoch: (3, n)."""
    return _ellipse_km(np.array(sun_fit(float(epoch_tdb_jd))), np.atleast_1d(days))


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
