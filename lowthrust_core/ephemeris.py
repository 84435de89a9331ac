"""
Geocentric Sun and Moon as heyoka expressions of time, in the frame of the elements (EME2000).

The dynamics need the positions of the Sun and the Moon as expressions of the flight time, so
that the costate equations (and the time costate l_t' = -dH/dt) come from symbolic
differentiation. They come from heyoka's own analytical theories (docs/method.md, section
"Third bodies and the Earth's shadow"):

- the Moon: ELP2000 (Chapront-Touze & Chapront), `heyoka.model.elp2000_cartesian_fk5`, the
  geocentric Moon [km] on the mean equator and equinox of J2000 of the FK5; time argument:
  TDB Julian centuries since J2000;
- the Sun: VSOP2013 (Simon et al. 2013), `heyoka.model.vsop2013_cartesian_icrf(3, ...)`, the
  heliocentric Earth-Moon barycentre [AU] on the ICRS axes; time argument: TDB Julian
  millennia since J2000. The Earth lies at EMB - mu_M/(mu_E + mu_M) r_Moon (ELP2000's mass
  ratio), so the geocentric Sun is -EMB + mu_M/(mu_E + mu_M) r_Moon, with a coarse Moon
  (BARYCENTRE_MOON_THRESHOLD: its error enters divided by 82.3).

The frame: EME2000 here is the mean equator and equinox of J2000 of the IAU 2000 frame bias,
r_EME2000 = B r_ICRS with B = R1(-eta0) R2(xi0) R3(da0) (IERS Conventions 2010, eq. 5.21:
xi0 = -16.617 mas, eta0 = -6.8192 mas, da0 = -14.6 mas; `erfa.bp00`'s matrix rb, checked in
test/test_ephemeris.py). The Moon goes FK5 -> ICRS (`heyoka.model.rot_fk5j2000_icrs`) -> B,
one constant matrix; FK5 J2000 and this frame differ by a rotation of 30 mas (0.06 km at
the Moon, 22 km at the Sun).

The theories are truncated (heyoka's `thresh`: terms of amplitude below it are dropped); the
thresholds below were chosen by measurement (bench/sky_models.py, docs/validation.md,
section "The Sun and the Moon of the dynamics"): expression size, compile time and cost per
evaluation against the position error over 2027.

All time arguments are built from one runtime parameter pair, shared by the Sun, the Moon
and the shadow (`time_argument`): EPOCH_PARAMETER, the epoch in TDB Julian centuries since
J2000, and TU_PARAMETER, the time unit in Julian centuries, so that the flight time t [TU]
gives T = epoch + tu t. LENGTH_PARAMETER is the km in DU. A compiled system thus does not
depend on the epoch or on the length unit.
"""

import functools

import heyoka as hy
import numpy as np

from . import epochs

SUN_THRESHOLD = 1e-6
"""VSOP2013 truncation of the Earth-Moon barycentre (AU amplitudes)."""
MOON_THRESHOLD = 3e-6
"""ELP2000 truncation of the Moon of the Moon's pull."""
BARYCENTRE_MOON_THRESHOLD = 1e-3
"""ELP2000 truncation of the Moon that places the Earth in the Earth-Moon barycentre."""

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


def sun_position(centuries, thresh=SUN_THRESHOLD, moon_thresh=BARYCENTRE_MOON_THRESHOLD):
    """
    Geocentric Sun [AU] in EME2000: -EMB (VSOP2013) + mu_M/(mu_E + mu_M) r_Moon (ELP2000).

    :param centuries: heyoka expression of TDB Julian centuries since J2000.
    :return: [x, y, z] expressions.
    """
    barycentre = hy.model.vsop2013_cartesian_icrf(3, centuries / 10.0, thresh=thresh)[:3]
    offset = MOON_GM_ELP / (EARTH_GM_ELP + MOON_GM_ELP) / AU_KM
    moon_icrs = hy.model.rot_fk5j2000_icrs(
        hy.model.elp2000_cartesian_fk5(centuries, thresh=moon_thresh))
    return _apply(frame_bias(), [-b + offset * m for b, m in zip(barycentre, moon_icrs)])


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
def evaluator(body, thresh=None):
    """
    Compiled numpy evaluator of a body's position: f(centuries array) -> (3, n) [km].

    :param body: 'sun' or 'moon'.
    :param thresh: truncation (default: the module's for that body).
    """
    centuries = hy.make_vars('centuries')
    if body == 'sun':
        position = [AU_KM * c for c in sun_position(
            centuries, SUN_THRESHOLD if thresh is None else thresh)]
    else:
        position = moon_position(centuries, MOON_THRESHOLD if thresh is None else thresh)
    function = hy.cfunc(position, [centuries])
    return lambda values: function(np.atleast_1d(np.asarray(values, dtype=float))[None, :])
