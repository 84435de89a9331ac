"""
The power-limited (OM) solver on the paper's 20-revolution case A and a coplanar transfer.

Closing the loop: the solution's acceleration history is flown again in Cartesian
coordinates in time (certificate), its cost is integrated again from the profile, and its
numbers do not depend on the integrator tolerance or on the continuation step.
"""

import math
import pathlib

import lowthrust_core as lc
from lowthrust_core import certificate, spec as spec_module
from lowthrust_core.power_limited import costate_scale, PowerLimitedTrajectory
import numpy as np
from numpy.testing import assert_allclose
import pytest
from scipy.integrate import simpson

ROOT = pathlib.Path(__file__).resolve().parents[1]
SEED_20 = ROOT / 'config/transfers/seed_om_20rev.yaml'


@pytest.fixture(scope='module')
def seed_spec():
    return lc.load(SEED_20)


@pytest.fixture(scope='module')
def seed_solution(seed_spec):
    return lc.solve(seed_spec)


@pytest.fixture(scope='module')
def seed_summary(seed_solution):
    return seed_solution.summary()


def coplanar_spec(revolutions=5):
    """7000 x 20000 km radii, equatorial, to GEO."""
    return spec_module.parse({
        'name': 'coplanar', 'problem': 'power_limited', 'revolutions': revolutions,
        'initial_orbit': {'perigee_altitude_km': 7000.0 - 6371.0,
                          'apogee_altitude_km': 20000.0 - 6371.0, 'inclination_deg': 0.0,
                          'arg_perigee_deg': 30.0, 'true_longitude_deg': 0.0},
        'target_orbit': {'perigee_altitude_km': 35793.0, 'apogee_altitude_km': 35793.0},
        'spacecraft': {'mass_kg': 1000.0, 'thrust_n': 0.29, 'isp_s': 1800.0},
    })


def test_seed_20rev_converges(seed_solution, seed_summary):
    assert seed_solution.converged, seed_solution.message
    assert seed_solution.status == 'converged'
    assert seed_solution.tau == 1.0
    assert seed_solution.max_residual <= 1e-9
    assert seed_summary['converged'] is True
    assert seed_summary['max_residual'] <= 1e-9
    assert seed_summary['revolutions'] == 20.0


def test_seed_20rev_terminal_elements_are_the_target(seed_solution):
    g = seed_solution.trajectory.geometry
    end = seed_solution.profile_at(np.array([g.kf]))
    du = seed_solution.spec.units.length_m
    assert_allclose([end.p_m[0] / du, end.ex[0], end.ey[0], end.ix[0], end.iy[0]],
                    g.xf[:5], rtol=0, atol=1e-9)
    assert_allclose(end.L_rad[0], g.kf, rtol=0, atol=1e-9)
    assert_allclose([end.perigee_radius_m[0], end.apogee_radius_m[0]], 42164e3, rtol=1e-9)


def test_seed_20rev_certificate_reaches_the_target(seed_solution):
    cert = certificate.certify_solution(seed_solution)
    assert cert.max_element_error <= 1e-6, cert.element_errors
    assert abs(cert.longitude_error_rad) <= 1e-6
    assert cert.passes(1e-6, 1e-6)
    assert_allclose(cert.final_time_s, seed_solution.profile(30.0).time_s[-1], rtol=1e-12)


def test_summary_cost_is_the_integral_of_the_profile(seed_solution, seed_summary):
    """J1 = 1/2 integral a^2 dt recomputed from a 0.25 deg profile with Simpson's rule."""
    history = seed_solution.profile(0.25)
    j1 = 0.5 * simpson(history.acceleration_m_s2 ** 2, x=history.time_s)
    assert_allclose(seed_summary['energy_cost_m2_s3'], j1, rtol=1e-8)
    assert_allclose(seed_summary['max_acceleration_m_s2'],
                    np.max(history.acceleration_m_s2), rtol=1e-4)


def test_summary_mass_follows_the_power_limited_mass_law(seed_spec, seed_summary):
    """1/m_f = 1/m0 + J1/P with the jet power P = T c / 2."""
    craft = seed_spec.spacecraft
    power = 0.5 * craft.thrust_n * craft.isp_s * 9.80665
    final = 1.0 / (1.0 / craft.mass_kg + seed_summary['energy_cost_m2_s3'] / power)
    assert_allclose(seed_summary['final_mass_kg'], final, rtol=1e-12)
    assert_allclose(seed_summary['propellant_kg'], craft.mass_kg - final, rtol=1e-12)


def test_time_of_flight_is_the_last_profile_time(seed_solution, seed_summary):
    history = seed_solution.profile(2.0)
    assert history.time_s[0] == 0.0
    assert np.all(np.diff(history.time_s) > 0.0)
    assert_allclose(seed_summary['time_of_flight_days'] * 86400.0, history.time_s[-1],
                    rtol=1e-12)


def test_profile_at_times_hits_the_requested_times(seed_solution, seed_summary):
    times = np.linspace(0.1, 1.0, 7) * seed_summary['time_of_flight_days'] * 86400.0
    history = seed_solution.profile_at_times(times)
    assert_allclose(history.time_s, times, rtol=1e-10, atol=1e-6)


@pytest.mark.parametrize('revolutions', [1, 3])
def test_zero_thrust_extremal_is_the_kepler_orbit(seed_spec, revolutions):
    """Zero costates: no acceleration, the elements stay, the time is N Kepler periods."""
    spec = spec_module.parse({**seed_spec.as_dict(), 'revolutions': revolutions})
    trajectory = PowerLimitedTrajectory(spec, np.zeros(6), costate_scale(spec))
    g = trajectory.geometry
    samples = trajectory.sample(np.linspace(g.k0, g.kf, 50))
    a = g.x0[0] / (1.0 - g.x0[1] ** 2 - g.x0[2] ** 2)
    assert_allclose(samples['t'][-1], revolutions * 2.0 * math.pi * math.sqrt(a ** 3),
                    rtol=1e-12)
    assert np.all(samples['accel'] == 0.0)
    assert samples['energy'][-1] == 0.0
    assert_allclose(samples['mee_lk'][-1], g.x0, rtol=0, atol=1e-14)
    history = certificate.control_from_acceleration(
        samples['t'] * spec.units.time_s, samples['accel'] * spec.units.acceleration_m_s2)
    cert = certificate.certify_control(history, spec.units, [*g.x0[:5], g.k0], g.x0[:5],
                                       g.kf)
    assert cert.max_element_error <= 1e-9
    assert abs(cert.longitude_error_rad) <= 1e-9


@pytest.fixture(scope='module')
def coplanar_solution():
    return lc.solve(coplanar_spec())


def test_coplanar_equatorial_transfer_solves(coplanar_solution):
    solution = coplanar_solution
    assert solution.spec.coplanar
    assert solution.converged, solution.message
    assert solution.max_residual <= 1e-9
    assert_allclose(solution.costates[3:], 0.0, atol=0.0)
    history = solution.profile(5.0)
    assert_allclose(history.accel_rtn_m_s2[:, 2], 0.0, atol=0.0)
    assert_allclose([history.ix, history.iy], 0.0, atol=0.0)
    cert = certificate.certify_solution(solution)
    assert cert.passes(1e-6, 1e-6), cert.as_dict()


@pytest.fixture(scope='module')
def seed_cost(seed_summary):
    return seed_summary['energy_cost_m2_s3']


@pytest.mark.parametrize('settings', [
    pytest.param({'integrator_tolerance': 1e-12}, id='tolerance-1e-12'),
    pytest.param({'initial_step': 0.5}, id='initial-step-0.5'),
])
def test_energy_cost_does_not_depend_on_numerics(seed_spec, seed_cost, settings):
    """Default: tolerance 1e-14, initial continuation step 0.25."""
    solution = lc.solve(seed_spec.with_solver(**settings))
    assert solution.converged, solution.message
    assert_allclose(solution.summary()['energy_cost_m2_s3'], seed_cost, rtol=1e-7)


def test_warm_start_from_a_solution_needs_no_continuation_work(seed_spec, seed_solution):
    again = lc.solve(seed_spec, initial_costates=seed_solution.costates)
    assert again.converged, again.message
    assert_allclose(again.costates, seed_solution.costates, rtol=1e-8, atol=1e-12)
    assert again.stats['propagations'] < seed_solution.stats['propagations']


def test_progress_detail_carries_the_wall_time_of_the_solve(seed_spec):
    """A six-argument progress hook gets the detail dict: elapsed_s rises within the solve."""
    elapsed = []

    def progress(tau, residual, step, stage, propagations, detail):
        elapsed.append(detail['elapsed_s'])

    solution = lc.solve(seed_spec, progress=progress)
    assert solution.converged
    assert elapsed and elapsed == sorted(elapsed)
    assert 0.0 < elapsed[0] and elapsed[-1] <= solution.stats['wall_time_s']
