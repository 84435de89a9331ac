"""
Replay of a saved solution: the control of profile.csv alone, flown to the target.

A solution directory (`storage`) holds the sampled history of the transfer. These functions
rebuild its control from the samples (the power-limited acceleration against time, or the
constant-thrust arcs with their switches), and fly it with the Cartesian certificate
(`certificate.certify_control`), independently of the solver that produced the samples.
`load --certify` prints the outcome.
"""

import numpy as np
from scipy.interpolate import CubicSpline

from . import certificate
from .storage import SWITCHING_COLUMN


def profile_thrust_arcs(profile):
    """
    Find the thrust arcs of a constant-thrust profile Table from its samples alone.

    An arc is a run of samples with throttle > 1/2; each end between two samples is refined
    to the zero of a cubic spline of the switching function S in K there (S changes sign at
    a switch), or put half-way when S does not (for example a smoothed throttle).

    :return: list of (K_start, K_end) [rad].
    """
    k, on = profile.k_rad, profile.throttle > 0.5
    spline = CubicSpline(k, profile[SWITCHING_COLUMN]) if SWITCHING_COLUMN in profile else None

    def switch(i):
        if spline is not None:
            roots = [r for r in spline.roots(extrapolate=False) if k[i] <= r <= k[i + 1]]
            if roots:
                return float(roots[0])
        return 0.5 * (k[i] + k[i + 1])
    edges = [switch(i) for i in np.flatnonzero(on[1:] != on[:-1])]
    bounds = ([k[0]] if on[0] else []) + edges + ([k[-1]] if on[-1] else [])
    return list(zip(bounds[0::2], bounds[1::2]))


def control_from_profile(saved, gap=1e-3):
    """
    Rebuild the control history of a saved solution from profile.csv alone.

    Power-limited: the RTN acceleration samples against time
    (`certificate.control_from_acceleration`). Constant thrust: thrust-force arcs
    (`certificate.control_from_thrust_arcs`) on the arcs of `profile_thrust_arcs`, the force
    T along the sampled acceleration direction, time and direction at the switches from
    cubic splines in K, and the mass left to the re-propagation.

    :param saved: a SavedSolution.
    :param gap: samples closer to a switch than this fraction of the sampling step are
        dropped from an arc (a near-double knot would make the quintic spline oscillate).
    :return: a certificate.ControlHistory flown to the final time of the profile.
    """
    profile, spec = saved.profile, saved.spec
    time_s, k = profile.time_s, profile.k_rad
    accel = profile.accel_rtn_m_s2
    if not saved.constant_thrust:
        return certificate.control_from_acceleration(time_s, accel, time_s[-1])
    direction = accel / np.linalg.norm(accel, axis=1)[:, None]
    time_of_k = CubicSpline(k, time_s)
    direction_of_k = CubicSpline(k, direction, axis=0)
    margin = gap * float(np.max(np.diff(k)))
    arcs = []
    for start, end in profile_thrust_arcs(profile):
        index = np.flatnonzero((k > start + margin) & (k < end - margin))
        if len(index) + 2 >= certificate.SPLINE_DEGREE + 1:
            times = np.concatenate([[time_of_k(start)], time_s[index], [time_of_k(end)]])
            unit = np.vstack([direction_of_k(start), direction[index], direction_of_k(end)])
        else:
            points = np.linspace(start, end, certificate.SPLINE_DEGREE + 1)
            times, unit = time_of_k(points), direction_of_k(points)
        unit = unit / np.linalg.norm(unit, axis=1)[:, None]
        arcs.append(certificate.ControlArc(times, spec.spacecraft.thrust_n * unit))
    craft = spec.spacecraft
    return certificate.control_from_thrust_arcs(arcs, time_s[-1], craft.exhaust_velocity_m_s,
                                                craft.mass_kg)


def certify_profile(saved):
    """
    Fly the control of profile.csv (`control_from_profile`) to the target of spec.yaml.

    The departure state is the first row of profile.csv, the target the spec's target orbit
    and the final true longitude the one imposed (L0 + 360 deg x revolutions) when the
    final longitude is fixed, else the profile's last; the force model is the spec's.

    :return: a certificate.Certificate (terminal element errors, longitude error, mass).
    """
    profile, spec = saved.profile, saved.spec
    units = spec.units
    initial = np.array([profile.p_m[0] / units.length_m, profile.ex[0], profile.ey[0],
                        profile.ix[0], profile.iy[0], profile.L_rad[0]])
    target = spec.target_orbit.mee(units.length_m / 1e3)[:5]
    if spec.final_longitude == 'fixed':
        longitude = initial[5] + 2.0 * np.pi * spec.revolutions
    else:
        longitude = float(profile.L_rad[-1])
    return certificate.certify_control(control_from_profile(saved), units, initial, target,
                                       longitude,
                                       perturbations=certificate.spec_perturbations(spec))
