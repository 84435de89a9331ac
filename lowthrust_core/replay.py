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
from .storage import SHADOW_COLUMN, SWITCHING_COLUMN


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

    Power-limited: the RTN acceleration samples against time (`acceleration_control`).
    Constant thrust: thrust-force arcs
    (`certificate.control_from_thrust_arcs`) on the arcs of `profile_thrust_arcs`, the force
    T along the sampled acceleration direction, time and direction at the switches from
    cubic splines in K, and the mass left to the re-propagation; with a shadow each arc is
    cut at the penumbrae's bounds (`certificate.smooth_stretches`), rows of the file.

    :param saved: a SavedSolution.
    :param gap: samples closer to a switch than this fraction of the sampling step are
        dropped from an arc (a near-double knot would make the quintic spline oscillate).
    :return: a certificate.ControlHistory flown to the final time of the profile.
    """
    profile, spec = saved.profile, saved.spec
    time_s, k = profile.time_s, profile.k_rad
    accel = profile.accel_rtn_m_s2
    penumbrae = (certificate.penumbra_passages(k, profile[SHADOW_COLUMN])
                 if SHADOW_COLUMN in profile else [])
    if not saved.constant_thrust:
        return acceleration_control(time_s, k, accel, penumbrae)
    direction = accel / np.linalg.norm(accel, axis=1)[:, None]
    time_of_k = CubicSpline(k, time_s)
    direction_of_k = CubicSpline(k, direction, axis=0)
    margin = gap * float(np.max(np.diff(k)))
    arcs = []
    for start, end, penumbra in certificate.smooth_stretches(profile_thrust_arcs(profile),
                                                             penumbrae):
        index = np.flatnonzero((k > start + margin) & (k < end - margin))
        points = np.linspace(start, end, certificate.SPLINE_DEGREE + 1)
        if len(index) + 2 >= certificate.SPLINE_DEGREE + 1:
            times = np.concatenate([[time_of_k(start)], time_s[index], [time_of_k(end)]])
            unit = np.vstack([direction_of_k(start), direction[index], direction_of_k(end)])
        elif penumbra:  # a file without the penumbra's rows: the direction between its ends
            times = time_of_k(points)
            unit = np.array([np.interp(points, k, column) for column in direction.T]).T
        else:
            times, unit = time_of_k(points), direction_of_k(points)
        unit = unit / np.linalg.norm(unit, axis=1)[:, None]
        arcs.append(certificate.ControlArc(times, spec.spacecraft.thrust_n * unit))
    craft = spec.spacecraft
    return certificate.control_from_thrust_arcs(arcs, time_s[-1], craft.exhaust_velocity_m_s,
                                                craft.mass_kg)


def acceleration_control(time_s, k, accel, penumbrae):
    """
    Power-limited: the sampled RTN acceleration [m/s^2] against time, cut at the penumbrae.

    Across a penumbra the acceleration falls with the shadow factor within minutes: each
    stretch between the penumbrae's bounds (rows of the file, `storage.profile_columns`) is
    a spline of its own, as in the solver's certificate. A file without the penumbra's rows
    (too few in a stretch for a spline) is flown as one spline.
    """
    stretches = [np.flatnonzero((k >= start) & (k <= end)) for start, end, _
                 in certificate.smooth_stretches([(k[0], k[-1])], penumbrae)]
    if min(len(index) for index in stretches) < certificate.SPLINE_DEGREE + 1:
        return certificate.control_from_acceleration(time_s, accel, time_s[-1])
    arcs = tuple(certificate.ControlArc(time_s[index], accel[index]) for index in stretches)
    return certificate.ControlHistory(arcs, float(time_s[-1]))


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
