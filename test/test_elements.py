"""
Element conversions: classical <-> modified equinoctial <-> Cartesian.

The Cartesian state is checked against an independent construction (perifocal frame rotated
by Rz(raan) Rx(i) Rz(argp)) and against the two-body invariants, not only by round trips:
a round trip cannot see an error that the forward and inverse maps share.
"""

from lowthrust_core import elements
import numpy as np
from numpy.testing import assert_allclose
import pytest

MU = 1.0
TWO_PI = 2.0 * np.pi


def rotation_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_x(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def perifocal_state(a, e, i, raan, argp, nu, mu=MU):
    """Return r, v of classical elements through the perifocal frame (textbook route)."""
    p = a * (1.0 - e ** 2)
    r_pf = p / (1.0 + e * np.cos(nu)) * np.array([np.cos(nu), np.sin(nu), 0.0])
    v_pf = np.sqrt(mu / p) * np.array([-np.sin(nu), e + np.cos(nu), 0.0])
    rotation = rotation_z(raan) @ rotation_x(i) @ rotation_z(argp)
    return rotation @ r_pf, rotation @ v_pf


def angle_difference(a, b):
    return np.abs((np.asarray(a) - np.asarray(b) + np.pi) % TWO_PI - np.pi)


RNG = np.random.default_rng(20190501)
RANDOM_ORBITS = [
    (RNG.uniform(0.2, 5.0), RNG.uniform(0.01, 0.9), RNG.uniform(0.01, 3.0),
     RNG.uniform(0.0, TWO_PI), RNG.uniform(0.0, TWO_PI), RNG.uniform(0.0, TWO_PI))
    for _ in range(12)
]
SPECIAL_ORBITS = [
    pytest.param((1.0, 1e-9, 0.5, 0.3, 1.2, 2.0), id='near-circular'),
    pytest.param((1.3, 0.4, 1e-9, 0.7, 0.2, 4.0), id='near-equatorial'),
    pytest.param((0.9, 1e-9, 1e-9, 2.0, 1.0, 0.5), id='near-circular-equatorial'),
    pytest.param((1.0, 0.0, 0.0, 0.0, 0.0, 0.0), id='circular-equatorial'),
    pytest.param((2.0, 0.6, np.pi / 2.0, 1.0, 3.0, 5.5), id='polar'),
    pytest.param((1.0, 0.99, 3.0, 4.0, 5.0, 3.1), id='high-e-near-retrograde'),
    pytest.param((0.3861, 0.6411, np.radians(30.0), 0.0, 0.0, np.radians(150.0)),
                 id='seed-case-A'),
]
ALL_ORBITS = [pytest.param(orbit, id=f'random-{n}') for n, orbit in enumerate(RANDOM_ORBITS)]
ALL_ORBITS += SPECIAL_ORBITS


@pytest.mark.parametrize('orbit', ALL_ORBITS)
def test_mee_to_cartesian_matches_perifocal_construction(orbit):
    r_expected, v_expected = perifocal_state(*orbit)
    r, v = elements.mee_to_cartesian(elements.classical_to_mee(*orbit), MU)
    assert_allclose(r, r_expected, rtol=0, atol=1e-12 * np.linalg.norm(r_expected))
    assert_allclose(v, v_expected, rtol=0, atol=1e-12 * np.linalg.norm(v_expected))


@pytest.mark.parametrize('orbit', ALL_ORBITS)
def test_cartesian_state_has_the_two_body_invariants(orbit):
    a, e, i, raan, argp, nu = orbit
    r, v = elements.mee_to_cartesian(elements.classical_to_mee(*orbit), MU)
    radius = np.linalg.norm(r)
    # vis-viva, angular momentum p = h^2/mu, orbit normal from i and raan
    assert_allclose(v @ v, MU * (2.0 / radius - 1.0 / a), rtol=1e-12)
    h = np.cross(r, v)
    assert_allclose(h @ h / MU, a * (1.0 - e ** 2), rtol=1e-12)
    normal = np.array([np.sin(i) * np.sin(raan), -np.sin(i) * np.cos(raan), np.cos(i)])
    assert_allclose(h / np.linalg.norm(h), normal, atol=1e-12)
    assert_allclose(radius, a * (1.0 - e ** 2) / (1.0 + e * np.cos(nu)), rtol=1e-12)


@pytest.mark.parametrize('orbit', ALL_ORBITS)
def test_mee_cartesian_round_trip(orbit):
    mee = elements.classical_to_mee(*orbit)
    r, v = elements.mee_to_cartesian(mee, MU)
    back = elements.cartesian_to_mee(r, v, MU)
    assert_allclose(back[:5], mee[:5], rtol=0, atol=1e-12 * max(1.0, mee[0]))
    assert angle_difference(back[5], mee[5]) < 1e-12


@pytest.mark.parametrize('orbit', [pytest.param(o, id=f'random-{n}')
                                   for n, o in enumerate(RANDOM_ORBITS)])
def test_classical_mee_round_trip(orbit):
    back = elements.mee_to_classical(*elements.classical_to_mee(*orbit))
    assert_allclose(back[:3], orbit[:3], rtol=1e-12)
    assert np.all(angle_difference(back[3:], orbit[3:]) < 1e-10)


@pytest.mark.parametrize('orbit', SPECIAL_ORBITS)
def test_classical_mee_round_trip_of_degenerate_orbits(orbit):
    """Near e = 0 or i = 0 the node or perigee is ill defined; the longitudes are not."""
    a, e, i, raan, argp, nu = orbit
    back_a, back_e, back_i, back_raan, back_argp, back_nu = elements.mee_to_classical(
        *elements.classical_to_mee(*orbit))
    assert_allclose([back_a, back_e, back_i], [a, e, i], rtol=1e-12, atol=1e-15)
    assert angle_difference(back_raan + back_argp, raan + argp) < 1e-9 or e < 1e-6
    assert angle_difference(back_raan + back_argp + back_nu, raan + argp + nu) < 1e-12


@pytest.mark.parametrize('orbit', ALL_ORBITS)
def test_equinoctial_frame_is_orthonormal_in_the_orbit_plane(orbit):
    mee = elements.classical_to_mee(*orbit)
    f, g = elements.equinoctial_frame(mee[3], mee[4])
    assert_allclose([f @ f, g @ g, f @ g], [1.0, 1.0, 0.0], atol=1e-14)
    r, v = elements.mee_to_cartesian(mee, MU)
    h = np.cross(r, v)
    assert_allclose(np.cross(f, g), h / np.linalg.norm(h), atol=1e-12)


@pytest.mark.parametrize('orbit', ALL_ORBITS)
def test_rtn_basis_is_right_handed_and_radial(orbit):
    r, v = elements.mee_to_cartesian(elements.classical_to_mee(*orbit), MU)
    basis = elements.rtn_basis(r, v)
    assert_allclose(basis @ basis.T, np.eye(3), atol=1e-14)
    assert_allclose(np.cross(basis[0], basis[1]), basis[2], atol=1e-14)
    assert_allclose(basis[0], r / np.linalg.norm(r), atol=1e-15)
    assert basis[1] @ v > 0.0  # prograde: the transverse axis points along the motion
