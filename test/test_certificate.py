"""
The certificate's own propagation: Kepler coasts, mass flow, and agreement with the K form.

A constant RTN acceleration flown by the certificate (Cartesian, in time, DOP853) must end
where the equinoctial equations in K (heyoka, `dynamics.state_rates`) end at the same time.
"""

import math

from lowthrust_core import certificate, elements
from lowthrust_core.units import CanonicalUnits
import numpy as np
from numpy.testing import assert_allclose
import pytest

UNITS = CanonicalUnits(42164e3, 398600.44e9, 1000.0)
ORBIT = elements.classical_to_mee(0.8, 0.4, np.radians(25.0), 0.5, 1.1, 2.0)


def period_s(mee):
    a = mee[0] / (1.0 - mee[1] ** 2 - mee[2] ** 2)
    return 2.0 * math.pi * math.sqrt(a ** 3) * UNITS.time_s


def test_coast_returns_to_the_initial_orbit():
    control = certificate.ControlHistory((), 3.0 * period_s(ORBIT))
    cert = certificate.certify_control(control, UNITS, ORBIT, ORBIT[:5], ORBIT[5])
    assert cert.max_element_error <= 1e-10
    assert abs(cert.longitude_error_rad) <= 1e-9
    assert cert.final_mass_kg is None


def constant_thrust_arc(start_s, end_s, force_rtn_n, count=40):
    times = np.linspace(start_s, end_s, count)
    return certificate.ControlArc(times, np.tile(force_rtn_n, (count, 1)))


@pytest.mark.parametrize('arcs_fraction', [[(0.0, 1.0)], [(0.1, 0.3), (0.5, 0.55), (0.7, 0.9)]])
def test_mass_flows_only_on_thrust_arcs(arcs_fraction):
    duration = 2.0 * period_s(ORBIT)
    thrust, c = 0.5, 1800.0 * 9.80665
    arcs = [constant_thrust_arc(a * duration, b * duration, [0.0, thrust, 0.0])
            for a, b in arcs_fraction]
    control = certificate.control_from_thrust_arcs(arcs, duration, c, UNITS.mass_kg)
    cert = certificate.certify_control(control, UNITS, ORBIT, ORBIT[:5], ORBIT[5])
    burn_s = sum(b - a for a, b in arcs_fraction) * duration
    assert_allclose(cert.final_mass_kg, UNITS.mass_kg - thrust / c * burn_s, rtol=1e-11)
    assert cert.final_mee[0] > ORBIT[0]  # tangential thrust raises p


def test_thrust_force_and_acceleration_histories_fly_the_same_path():
    duration = 1.5 * period_s(ORBIT)
    force = np.array([0.2, 0.4, -0.3])
    c = 1500.0 * 9.80665
    by_force = certificate.control_from_thrust_arcs(
        [constant_thrust_arc(0.0, duration, force, 400)], duration, c, UNITS.mass_kg)
    times = np.linspace(0.0, duration, 400)
    mass = UNITS.mass_kg - np.linalg.norm(force) / c * times
    by_accel = certificate.control_from_acceleration(times, force / mass[:, None])
    one = certificate.certify_control(by_force, UNITS, ORBIT, ORBIT[:5], ORBIT[5])
    two = certificate.certify_control(by_accel, UNITS, ORBIT, ORBIT[:5], ORBIT[5])
    assert_allclose(one.final_mee, two.final_mee, rtol=0, atol=1e-9)


@pytest.mark.parametrize('accel', [[0.0, 2e-3, 0.0], [1e-3, 2e-3, -3e-3]])
def test_certificate_agrees_with_the_equinoctial_equations_in_k(forward_integrator, accel):
    ta = forward_integrator
    ta.time = ORBIT[5]
    ta.state[:] = [*ORBIT[:5], 0.0, 0.0]
    ta.pars[:] = accel
    ta.propagate_until(ORBIT[5] + 4.0 * math.pi)
    x_f, t_f = ta.state[:6].copy(), ta.state[6]
    l_f = ORBIT[5] + 4.0 * math.pi + x_f[5]
    history = certificate.control_from_acceleration(
        np.linspace(0.0, t_f, 50) * UNITS.time_s,
        np.tile(accel, (50, 1)) * UNITS.acceleration_m_s2)
    cert = certificate.certify_control(history, UNITS, ORBIT, x_f[:5], l_f)
    assert np.max(np.abs(x_f[:5] - ORBIT[:5])) > 1e-3  # the thrust did change the orbit
    assert cert.max_element_error <= 1e-10, cert.element_errors
    assert abs(cert.longitude_error_rad) <= 1e-10


def test_wrap_angle():
    angles = (0.1, 2 * math.pi + 0.1, -0.1, math.pi, -math.pi, 7 * math.pi)
    assert_allclose([certificate.wrap_angle(a) for a in angles],
                    [0.1, 0.1, -0.1, math.pi, math.pi, math.pi], atol=1e-14)
