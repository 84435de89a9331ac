"""
The departure epoch: an ISO 8601 UTC date to the time scales of the dynamics, in one place.

The dynamics of the Sun and the Moon (`ephemeris`, `third_body`, `shadow`) run in TDB, the
time argument of VSOP2013 and ELP2000 (heyoka's analytical theories) and of pyerfa's
`epv00`; flight times are TDB seconds since the epoch (TT and TDB differ by at most 1.7 ms,
periodically, so the flight time is the same in both to that level). The conversion follows
the IAU chain UTC -> TAI (leap seconds, `erfa.utctai`) -> TT (TT = TAI + 32.184 s,
`erfa.taitt`) -> TDB (TDB - TT from `erfa.dtdb`, Fairhead & Bretagnon 1990, at the
geocentre).

Leap seconds beyond pyerfa's table are unknown: a later epoch keeps the last offset
(TAI - UTC = 37 s since 2017), which erfa flags as a "dubious year" and which is accepted
here (an unannounced leap second would shift the epoch by 1 s: the Moon moves 1 km).

The epoch must lie in EPOCH_RANGE_UTC: from 1960 (before it UTC is not defined by erfa's
table) to the end of 2099 (`erfa.epv00`, the certificate's Sun, is given for 1900-2100, its
Moon `erfa.moon98` for 1950-2100). The flight must end before the end of that range too:
`check_span`.
"""

from dataclasses import dataclass
import re
import warnings

import erfa

J2000_JD = 2451545.0
"""Julian date of the epoch J2000.0 (2000-01-01T12:00:00 TT), the origin of the theories."""
DAYS_PER_JULIAN_CENTURY = 36525.0
DAYS_PER_JULIAN_MILLENNIUM = 365250.0
SECONDS_PER_DAY = 86400.0
EPOCH_RANGE_UTC = ('1960-01-01T00:00:00', '2100-01-01T00:00:00')
"""Epochs accepted (UTC, the first included, the second excluded): see the module docstring."""

_ISO_8601 = re.compile(
    r'^(\d{4})-(\d{2})-(\d{2})'
    r'(?:[T ](\d{2}):(\d{2})(?::(\d{2}(?:\.\d+)?))?)?'
    r'(Z|[+-]00:?00)?$')


@dataclass(frozen=True)
class Epoch:
    """
    One instant on the time scales of the dynamics, as two-part Julian dates.

    :ivar utc: the ISO 8601 text it was read from.
    :ivar tt_jd: (day, fraction) TT Julian date.
    :ivar tdb_jd: (day, fraction) TDB Julian date.
    """

    utc: str
    tt_jd: tuple
    tdb_jd: tuple

    @property
    def tdb(self):
        """TDB Julian date as one float (resolution about 40 microseconds in this era)."""
        return self.tdb_jd[0] + self.tdb_jd[1]

    def tdb_since_j2000_days(self):
        """TDB days since J2000.0 (at full precision: the two parts are summed last)."""
        return (self.tdb_jd[0] - J2000_JD) + self.tdb_jd[1]


def _utc_julian_date(text):
    """Two-part UTC quasi Julian date of erfa from ISO 8601 text, or a ValueError."""
    if not isinstance(text, str):
        raise ValueError(f'must be an ISO 8601 UTC date as text, got {type(text).__name__}')
    match = _ISO_8601.match(text.strip())
    if match is None:
        raise ValueError(f'{text!r} is not an ISO 8601 UTC date such as 2027-03-20T12:00:00 '
                         '(an offset, if any, must be Z or +00:00)')
    year, month, day, hour, minute, second = match.groups()[:6]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always', erfa.ErfaWarning)
        try:
            utc = erfa.dtf2d('UTC', int(year), int(month), int(day), int(hour or 0),
                             int(minute or 0), float(second or 0.0))
        except erfa.ErfaError as error:
            raise ValueError(f'{text!r} is not a valid UTC date ({_reason(error)})') from None
    for warning in caught:
        if 'dubious year' not in str(warning.message):
            raise ValueError(f'{text!r} is not a valid UTC date ({_reason(warning.message)}: '
                             'no leap second that day)')
    return utc


def _reason(message):
    """Return the reason erfa gives, from the text of its error or warning."""
    return str(message).split('of "')[-1].rstrip('"')


def _epoch(text, utc):
    """Epoch of a two-part UTC quasi Julian date of erfa (no range check)."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', erfa.ErfaWarning)
        tai = erfa.utctai(*utc)
    tt = erfa.taitt(*tai)
    tdb_minus_tt_s = erfa.dtdb(tt[0], tt[1], float(utc[1]), 0.0, 0.0, 0.0)
    tdb = (float(tt[0]), float(tt[1]) + float(tdb_minus_tt_s) / SECONDS_PER_DAY)
    return Epoch(text, (float(tt[0]), float(tt[1])), tdb)


def parse_utc(text):
    """
    Read an ISO 8601 UTC epoch (`2027-03-20T12:00:00`, optional seconds fraction and `Z`).

    :return: an Epoch (TT and TDB Julian dates).
    :raises ValueError: with the reason, when the text is malformed, not a valid date (a
        30 February, a leap second where there is none) or outside EPOCH_RANGE_UTC.
    """
    utc = _utc_julian_date(text)
    low, high = (_utc_julian_date(bound) for bound in EPOCH_RANGE_UTC)
    if not sum(low) <= sum(utc) < sum(high):
        raise ValueError(f'{text} is outside the range of the ephemerides: from '
                         f'{EPOCH_RANGE_UTC[0]} to before {EPOCH_RANGE_UTC[1]} UTC')
    return _epoch(text, utc)


def check_span(epoch, duration_s):
    """
    Refuse a flight that ends past the range of the ephemerides.

    :param epoch: the Epoch of departure.
    :param duration_s: the flight time [s].
    :raises ValueError: when epoch + duration is past the end of EPOCH_RANGE_UTC.
    """
    end = _epoch(EPOCH_RANGE_UTC[1], _utc_julian_date(EPOCH_RANGE_UTC[1]))
    arrival_days = epoch.tdb_since_j2000_days() + duration_s / SECONDS_PER_DAY
    if arrival_days > end.tdb_since_j2000_days():
        raise ValueError(f'a flight of {duration_s / SECONDS_PER_DAY:.6g} days from '
                         f'{epoch.utc} ends past the range of the ephemerides '
                         f'({EPOCH_RANGE_UTC[1]} UTC)')
