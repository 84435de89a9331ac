"""
The epoch and the geocentric Sun and Moon of the dynamics, against independent formulas.

The Sun and the Moon of the dynamics (an ellipse and periodic terms fitted to heyoka's
VSOP2013 and ELP2000 over the flight window; ELP2000 truncated; in EME2000) against pyerfa's
`epv00` and `moon98` (a different theory each) at hourly epochs (docs/validation.md, section
"The Sun and the Moon of the dynamics"). The Moon's bound is derived from the errors of each
side: the truncation error of ELP2000, measured against the same theory at a much finer
threshold (1e-8) by bench/sky_models.py, plus the error erfa documents for moon98. The Sun's
is the accuracy the certificate of an eclipsing transfer needs (SUN_ANGLE_RAD). Both sides
use the same frame bias matrix (checked against erfa's), so the frame adds nothing.
"""

import math

import erfa
import heyoka as hy
from lowthrust_core import ephemeris, epochs
from lowthrust_core.units import CanonicalUnits
import numpy as np
import pytest

HOURS_2027 = 2461406.5 + np.arange(0, 365 * 24 + 1) / 24.0
"""TDB Julian dates: every hour of 2027 (the TT - TDB difference, 1.7 ms, is immaterial)."""

SUN_ANGLE_RAD = 2.5e-7
"""Bound of the Sun's error over the fitted window, in its direction [rad]: what the
certificate of case C through the equinox's eclipses allows (docs/validation.md, "The
Earth's shadow in the seed cases"): with the Sun of the dynamics it certifies to 3.1e-7, with
a Sun 3.6e-6 rad off to 1.03e-5, i.e. 2.8 of the target elements per rad of the Sun's
direction; within the tolerance 1e-6 the Sun may be (1e-6 - 3.1e-7) / 2.8 = 2.5e-7 rad off."""
WINDOWS_DAYS = (30.0, 100.0, 250.0, 365.0)
"""The windows from the epoch over which the Sun is compared (the flights: tens to hundreds
of days; the fit's window is ephemeris.FIT_DAYS)."""
MOON_TRUNCATION_KM = (11.8, 5.1)
"""Max and RMS over 2027 of ELP2000 at MOON_THRESHOLD (3e-6) against 1e-8 [km]."""
MOON98_KM = (31.7, 6.1)
"""erfa.moon98 against ELP/MPP02, 1950-2100: max and RMS [km] (its notes)."""
THEORY_KM = 1.0
"""Allowance for the full theories (VSOP2013, ELP2000-82B) against DE405 / ELP/MPP02 [km]."""


def _erfa_sun_km(jd):
    """Geocentric Sun [km] in EME2000 from erfa: -heliocentric Earth of epv00, rotated by rb."""
    bias = erfa.bp00(epochs.J2000_JD, 0.0)[0]
    heliocentric = np.array([erfa.epv00(day, 0.0)[0]['p'] for day in jd])
    return -(heliocentric @ bias.T).T * ephemeris.AU_KM


def _erfa_moon_km(jd):
    """Geocentric Moon [km] in EME2000 from erfa.moon98 (GCRS), rotated by rb."""
    bias = erfa.bp00(epochs.J2000_JD, 0.0)[0]
    moon = np.array([erfa.moon98(day, 0.0)['p'] for day in jd])
    return (moon @ bias.T).T * ephemeris.AU_KM


def _centuries(jd):
    return (jd - epochs.J2000_JD) / epochs.DAYS_PER_JULIAN_CENTURY


def _errors(model, reference):
    distance = np.linalg.norm(model - reference, axis=0)
    return float(distance.max()), float(np.sqrt(np.mean(distance ** 2)))


def test_frame_bias_is_erfa_s():
    assert np.abs(ephemeris.frame_bias() - erfa.bp00(epochs.J2000_JD, 0.0)[0]).max() < 1e-12


def test_fk5_to_eme2000_is_a_rotation_by_tens_of_milliarcseconds():
    matrix = ephemeris.fk5_to_eme2000()
    assert np.abs(matrix @ matrix.T - np.eye(3)).max() < 1e-15
    angle = math.acos((np.trace(matrix) - 1.0) / 2.0)
    assert 1e-8 < angle < 50e-3 / 206264.806


@pytest.mark.parametrize('epoch_utc', ['2027-01-01T00:00:00', '2027-03-20T12:00:00',
                                       '2027-06-21T12:00:00'])
def test_sun_against_erfa_over_the_fitted_window(epoch_utc):
    epoch = epochs.parse_utc(epoch_utc)
    days = np.arange(0.0, max(WINDOWS_DAYS), 1.0 / 24.0)
    reference = _erfa_sun_km(epoch.tdb + days)
    distances = np.linalg.norm(ephemeris.sun_km(epoch.tdb, days) - reference, axis=0)
    angles = distances / np.linalg.norm(reference, axis=0)
    for window in WINDOWS_DAYS:
        distance, angle = distances[days < window], angles[days < window]
        print(f'Sun against erfa.epv00, {window:.0f} d hourly from {epoch_utc}: '
              f'max {distance.max():.1f} km, RMS {np.sqrt(np.mean(distance ** 2)):.1f} km, '
              f'{angle.max():.2e} rad')
        assert angle.max() < SUN_ANGLE_RAD


def test_moon_against_erfa_over_2027():
    max_km, rms_km = _errors(ephemeris.moon_evaluator()(_centuries(HOURS_2027)),
                             _erfa_moon_km(HOURS_2027))
    print(f'Moon against erfa.moon98, 2027 hourly: max {max_km:.1f} km, RMS {rms_km:.1f} km')
    assert max_km < MOON_TRUNCATION_KM[0] + MOON98_KM[0] + THEORY_KM
    assert rms_km < MOON_TRUNCATION_KM[1] + MOON98_KM[1] + THEORY_KM


def test_the_suns_expression_is_its_numpy_form():
    epoch = epochs.parse_utc('2027-03-20T12:00:00')
    units = CanonicalUnits(42164e3, 3.986004418e14)
    t = hy.make_vars('t')
    count = len(ephemeris.SUN_PARAMETERS)
    function = hy.cfunc(ephemeris.sun_ellipse(t, [hy.par[k] for k in range(count)]), [t])
    days = np.linspace(0.0, ephemeris.FIT_DAYS, 97)
    flight_tu = days * epochs.SECONDS_PER_DAY / units.time_s
    values = function(flight_tu[None, :], pars=np.array(ephemeris.sun_values(epoch.tdb, units))
                      [:, None] * np.ones((1, days.size)))
    expected = ephemeris.sun_km(epoch.tdb, days) * 1e3 / units.length_m
    assert np.abs(values - expected).max() < 1e-12 * np.abs(expected).max()


def test_time_values_turn_flight_time_into_centuries():
    units = CanonicalUnits(42164e3, 3.986004418e14)
    epoch = epochs.parse_utc('2027-03-20T12:00:00')
    epoch_jc, tu_jc, km_du = ephemeris.time_values(epoch.tdb, units)
    days = 30.0
    flight_tu = days * epochs.SECONDS_PER_DAY / units.time_s
    expected = (epoch.tdb + days - epochs.J2000_JD) / 36525.0
    centuries = ephemeris.time_argument(flight_tu, epoch_jc, tu_jc)
    assert centuries == pytest.approx(expected, abs=1e-15)
    assert km_du * 42164.0 == pytest.approx(1.0, rel=1e-15)


def test_epoch_time_scales():
    """TT - UTC = 37 s + 32.184 s since 2017; TDB - TT against its leading term."""
    epoch = epochs.parse_utc('2027-03-20T12:00:00')
    utc_day_fraction = 0.5
    tt_minus_utc = ((epoch.tt_jd[0] - 2461484.5) + epoch.tt_jd[1] - utc_day_fraction) * 86400
    assert tt_minus_utc == pytest.approx(69.184, abs=1e-6)
    # TDB - TT = 1.657 ms sin g + 0.022 ms sin(L - L_J), g the Sun's mean anomaly (the
    # Explanatory Supplement's approximation, good to about 30 microseconds).
    days = epoch.tdb - epochs.J2000_JD
    g = math.radians(357.53 + 0.98560028 * days)
    l_minus_lj = math.radians(246.11 + 0.90251792 * days)
    approximate_s = 0.001657 * math.sin(g) + 0.000022 * math.sin(l_minus_lj)
    tdb_minus_tt_s = (epoch.tdb_jd[1] - epoch.tt_jd[1]) * 86400.0
    assert tdb_minus_tt_s == pytest.approx(approximate_s, abs=3e-5)


def test_a_leap_second_is_one_second():
    before = epochs.parse_utc('2016-12-31T23:59:60')
    after = epochs.parse_utc('2017-01-01T00:00:00')
    assert sum(after.tt_jd) - sum(before.tt_jd) == pytest.approx(1.0 / 86400.0, abs=1e-10)


@pytest.mark.parametrize('text, reason', [
    ('2027-02-30T00:00:00', 'bad day'),
    ('2027-03-20T24:30:00', 'bad hour'),
    ('2017-12-31T23:59:60', 'no leap second'),
    ('20.03.2027', 'not an ISO 8601'),
    ('2027-03-20T12:00:00+02:00', 'must be Z or'),
    ('1959-12-31T23:59:59', 'outside the range'),
    ('2100-01-01T00:00:00', 'outside the range'),
    (20270320, 'as text'),
])
def test_bad_epochs_are_refused_with_the_reason(text, reason):
    with pytest.raises(ValueError, match=reason):
        epochs.parse_utc(text)


def test_a_flight_past_the_ephemerides_is_refused():
    epoch = epochs.parse_utc('2099-06-01T00:00:00')
    epochs.check_span(epoch, 200 * 86400.0)
    with pytest.raises(ValueError, match='ends past the range'):
        epochs.check_span(epoch, 250 * 86400.0)
