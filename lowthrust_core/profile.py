# noqa: A005 (the module name shadows the stdlib profiler)
"""
Sampled transfer histories in SI units, built from canonical solver arrays in one place.

A `Profile` holds one array per quantity, one entry per sample (uniform in K unless the
caller chose other points). Frames: the radial/transverse/normal (RTN) frame of the
osculating orbit for the thrust; the inertial frame of the elements for positions and
velocities. Pitch is measured in the orbit plane from the transverse direction toward the
radial one, yaw out of the plane (positive along the orbit normal).
"""

from dataclasses import dataclass

import erfa
import numpy as np

from . import elements

COLUMNS = {
    'time_s': 's', 'k_rad': 'rad', 'revolutions': '1',
    'pitch_rad': 'rad', 'yaw_rad': 'rad', 'throttle': '1',
    'acceleration_m_s2': 'm/s^2', 'mass_kg': 'kg',
    'p_m': 'm', 'ex': '1', 'ey': '1', 'ix': '1', 'iy': '1', 'L_rad': 'rad',
    'a_m': 'm', 'e': '1', 'i_rad': 'rad', 'raan_rad': 'rad', 'arg_perigee_rad': 'rad',
    'perigee_radius_m': 'm', 'apogee_radius_m': 'm',
}
"""Scalar columns of a profile and their units."""
SKY_COLUMNS = {'shadow': '1', 'epoch_utc_jd': 'day'}
"""Scalar columns of a profile with a shadow (its factor nu, 1 in sunlight) or an epoch (the
UTC of each sample as a Julian date, erfa's quasi-JD across a leap second)."""


class Columns:
    """Arrays over samples by name: `obj.time_s` is `obj.columns['time_s']`; len = samples."""

    def __getattr__(self, name):
        try:
            return self.__dict__['columns'][name]
        except KeyError:
            raise AttributeError(name) from None

    def __len__(self):
        return len(next(iter(self.__dict__['columns'].values())))


@dataclass
class Profile(Columns):
    """
    Transfer history in SI; every attribute is an array over the samples.

    Besides the scalar COLUMNS: `accel_rtn_m_s2` (n, 3) thrust acceleration in RTN,
    `position_m` and `velocity_m_s` (n, 3) inertial Cartesian state.
    """

    columns: dict
    accel_rtn_m_s2: np.ndarray
    position_m: np.ndarray
    velocity_m_s: np.ndarray


def steering_angles(accel_rtn):
    """Pitch and yaw [rad] of acceleration vectors (n, 3) in RTN; zero where a = 0."""
    a_r, a_t, a_n = accel_rtn.T
    pitch = np.arctan2(a_r, a_t)
    yaw = np.arctan2(a_n, np.hypot(a_r, a_t))
    return pitch, yaw


def utc_julian_dates(epoch_tdb_jd, time_s):
    """
    UTC Julian dates [days] of the times time_s [s, TDB] after the TDB epoch epoch_tdb_jd.

    TDB -> TT (erfa.dtdb, geocentric), TT -> TAI (32.184 s), TAI -> UTC (erfa's leap seconds).
    """
    tdb2 = np.asarray(time_s, dtype=float) / 86400.0
    tdb1 = np.full_like(tdb2, float(epoch_tdb_jd))
    day_fraction = np.mod(tdb1 + tdb2 + 0.5, 1.0)
    tt2 = tdb2 - erfa.dtdb(tdb1, tdb2, day_fraction, 0.0, 0.0, 0.0) / 86400.0
    utc1, utc2 = erfa.taiutc(*erfa.tttai(tdb1, tt2))
    return utc1 + utc2


def build(units, k, k0, mee_lk, t, accel_rtn, mass, throttle, shadow=None, epoch_tdb_jd=None):
    """
    Profile from canonical arrays.

    :param units: the CanonicalUnits of the transfer.
    :param k: auxiliary longitudes [rad], shape (n,); k0 the initial one.
    :param mee_lk: (n, 6) canonical (p, ex, ey, ix, iy, L_K).
    :param t: (n,) time since departure [TU].
    :param accel_rtn: (n, 3) thrust acceleration [DU/TU^2].
    :param mass: (n,) mass [m0].
    :param throttle: (n,) thrust level in [0, 1].
    :param shadow: (n,) shadow factor in [0, 1] of a transfer with eclipses, else None.
    :param epoch_tdb_jd: departure epoch [TDB Julian date] of a dated transfer, else None.
    """
    p, ex, ey, ix, iy, lk = mee_lk.T
    L = k + lk
    a, e, i, raan, argp, _ = elements.mee_to_classical(p, ex, ey, ix, iy, L)
    du = units.length_m
    positions, velocities = elements.mee_to_cartesian((p, ex, ey, ix, iy, L), 1.0)
    pitch, yaw = steering_angles(accel_rtn)
    accel_si = accel_rtn * units.acceleration_m_s2
    columns = {
        'time_s': t * units.time_s, 'k_rad': k, 'revolutions': (k - k0) / (2.0 * np.pi),
        'pitch_rad': pitch, 'yaw_rad': yaw, 'throttle': throttle,
        'acceleration_m_s2': np.linalg.norm(accel_si, axis=1),
        'mass_kg': mass * units.mass_kg,
        'p_m': p * du, 'ex': ex, 'ey': ey, 'ix': ix, 'iy': iy, 'L_rad': L,
        'a_m': a * du, 'e': e, 'i_rad': i, 'raan_rad': raan, 'arg_perigee_rad': argp,
        'perigee_radius_m': a * (1.0 - e) * du, 'apogee_radius_m': a * (1.0 + e) * du,
    }
    if shadow is not None:
        columns['shadow'] = np.asarray(shadow, dtype=float)
    if epoch_tdb_jd is not None:
        columns['epoch_utc_jd'] = utc_julian_dates(epoch_tdb_jd, columns['time_s'])
    return Profile(columns, accel_si, positions.T * du, velocities.T * units.velocity_m_s)
