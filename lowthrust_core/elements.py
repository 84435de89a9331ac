"""
Orbital element conversions: classical <-> modified equinoctial <-> Cartesian.

All functions work in any consistent unit system (lengths in the unit of `p` or `a`, `mu`
in length^3/time^2); angles are in radians. The modified equinoctial elements (Walker,
Ireland, Owens 1985) are ordered (p, ex, ey, ix, iy, L):

    p  = a (1 - e^2)               semi-latus rectum
    ex = e cos(w + W),  ey = e sin(w + W)
    ix = tan(i/2) cos W, iy = tan(i/2) sin W
    L  = W + w + nu                true longitude

The inertial frame is the one the elements are referred to (for Earth orbits, the
equator and equinox of the chosen epoch). Retrograde equatorial orbits (i = 180 deg) are
singular in these elements and are not supported.
"""

import numpy as np


def classical_to_mee(a, e, i, raan, argp, nu):
    """Convert classical elements to modified equinoctial (p, ex, ey, ix, iy, L)."""
    p = a * (1.0 - e ** 2)
    lon_peri = raan + argp
    t = np.tan(i / 2.0)
    return np.array([p, e * np.cos(lon_peri), e * np.sin(lon_peri),
                     t * np.cos(raan), t * np.sin(raan), raan + argp + nu])


def mee_to_classical(p, ex, ey, ix, iy, L):
    """
    Classical elements (a, e, i, raan, argp, nu) from modified equinoctial elements.

    Where the node (i = 0) or the perigee (e = 0) is undefined, raan or argp is returned
    as 0 and the remaining angle carries the longitude. Angles are in [0, 2 pi).
    """
    e = np.hypot(ex, ey)
    a = p / (1.0 - e ** 2)
    i = 2.0 * np.arctan(np.hypot(ix, iy))
    raan = np.arctan2(iy, ix)
    lon_peri = np.arctan2(ey, ex)
    two_pi = 2.0 * np.pi
    return (a, e, i, np.mod(raan, two_pi), np.mod(lon_peri - raan, two_pi),
            np.mod(L - lon_peri, two_pi))


def equinoctial_frame(ix, iy):
    """
    Return the unit vectors f, g spanning the orbit plane.

    f points to the direction of zero true longitude (L = 0), g to L = 90 deg.
    """
    s2 = 1.0 + ix ** 2 + iy ** 2
    f = np.array([1.0 + ix ** 2 - iy ** 2, 2.0 * ix * iy, -2.0 * iy]) / s2
    g = np.array([2.0 * ix * iy, 1.0 - ix ** 2 + iy ** 2, 2.0 * ix]) / s2
    return f, g


def mee_to_cartesian(mee, mu):
    """
    Inertial position and velocity (r, v) from modified equinoctial elements.

    Each element may be an array of n values: r and v are then (3, n) arrays.
    """
    p, ex, ey, ix, iy, L = mee
    f, g = equinoctial_frame(ix, iy)
    cos_l, sin_l = np.cos(L), np.sin(L)
    radius = p / (1.0 + ex * cos_l + ey * sin_l)
    r = radius * (cos_l * f + sin_l * g)
    v = np.sqrt(mu / p) * (-(ey + sin_l) * f + (ex + cos_l) * g)
    return r, v


def cartesian_to_mee(r, v, mu):
    """
    Convert inertial r, v to modified equinoctial elements (p, ex, ey, ix, iy, L).

    L is returned in (-pi, pi]; callers that track revolutions unwrap it themselves.
    """
    r = np.asarray(r, dtype=float)
    v = np.asarray(v, dtype=float)
    h = np.cross(r, v)
    h_norm = np.linalg.norm(h)
    p = h_norm ** 2 / mu
    w = h / h_norm
    ix = -w[1] / (1.0 + w[2])
    iy = w[0] / (1.0 + w[2])
    f, g = equinoctial_frame(ix, iy)
    e_vec = np.cross(v, h) / mu - r / np.linalg.norm(r)
    L = np.arctan2(np.dot(r, g), np.dot(r, f))
    return np.array([p, np.dot(e_vec, f), np.dot(e_vec, g), ix, iy, L])


def rtn_basis(r, v):
    """Radial, transverse and normal unit vectors (rows of a 3x3 array) of the orbit at r, v."""
    r_hat = r / np.linalg.norm(r)
    n_vec = np.cross(r, v)
    n_hat = n_vec / np.linalg.norm(n_vec)
    return np.array([r_hat, np.cross(n_hat, r_hat), n_hat])
