"""
Transfers with the Earth's J2: converged, and certified in a Cartesian force model with J2.

The certificate flies the solution's control with J2 from the potential's gradient in
inertial coordinates (`forces.J2.inertial`), not from the RTN expression the solver
integrates; flown in a Keplerian field instead, the same control misses the target by far,
so a passing certificate checks the J2 terms of the solver.
"""

import dataclasses

import lowthrust_core as lc
from lowthrust_core import certificate
import pytest

SEED_A_J2 = 'config/transfers/seed_om_20rev_j2.yaml'
SEED_C = 'config/transfers/seed_ot_20rev.yaml'
EARTH_J2 = 1.08262668e-3


def keplerian_certificate(solution):
    """Certify a solution's control flown without the spec's perturbations."""
    return certificate.certify_solution(
        dataclasses.replace(solution, spec=dataclasses.replace(solution.spec, j2=0.0)))


@pytest.mark.slow  # a solve with the J2 systems compiled
def test_case_a_with_j2_converges_and_is_certified():
    spec = lc.load(SEED_A_J2)
    assert spec.j2 == EARTH_J2
    solution = lc.solve(spec)
    assert solution.converged, solution.message
    assert solution.max_residual <= 1e-9
    cert = certificate.certify_solution(solution)
    assert cert.max_element_error <= 1e-6, cert.element_errors
    assert abs(cert.longitude_error_rad) <= 1e-6
    assert keplerian_certificate(solution).max_element_error > 1e-4


@pytest.mark.slow
def test_case_c_with_j2_converges_and_is_certified():
    solution = lc.solve(lc.load(SEED_C, [f'central_body.j2={EARTH_J2!r}']))
    assert solution.converged, solution.message
    assert solution.max_residual <= 1e-9
    assert solution.summary()['thrust_arc_count'] > 1
    assert solution.certificate['max_element_error'] <= 1e-6
    assert keplerian_certificate(solution).max_element_error > 1e-4
