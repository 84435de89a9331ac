"""
Perturbing forces: the force-model seam of the dynamics and of the certificate.

A perturbation is an acceleration, or a factor of the thrust (the Earth's shadow). Each one
gives two independent formulas of the same quantity, and the term it adds to every
Hamiltonian:

1. `rtn(x, K, parameters)`: heyoka expressions (a_r, a_t, a_n) [DU/TU^2] in the radial /
   transverse / normal frame as functions of the modified equinoctial state
   x = (p, ex, ey, ix, iy, L_K) at K (L = K + L_K), for the state equations
   (`dynamics.state_rates`, `dynamics.perturbing_acceleration`).
2. `inertial(r, values)`: numpy, the acceleration [DU/TU^2] in the inertial frame of the
   elements at the position r [DU], for the certificate's Cartesian re-propagation. It must
   not reuse the RTN expression it checks.
3. `drift(x, K, primer, parameters)`: the heyoka expression of lambda . dx/dK under the
   acceleration, (p^2/q^3) A.a_rtn with the primer-like vector A = M^T lambda of `dynamics`
   (`dynamics.drift_hamiltonian` of `rtn`), in a cheaper algebraic form: the powers of p and
   q cancelled, the terms regrouped. `dynamics.perturbation_hamiltonian` adds it to every
   Hamiltonian, so that the costate equations still come from symbolic differentiation.

A force that depends on time (the Sun, the Moon: their positions move) sets
`time_dependent = True`; its `rtn(x, K, parameters, t)` and `drift(x, K, primer, parameters,
t)` then take the heyoka expression t of the flight time [TU] since the epoch (the state t
of the extremal) and its `inertial(r, values, t)` the time t [TU]; its `values(spec)` may
read `spec.epoch_tdb_jd`. Time then is a state of every extremal with its costate l_t,
l_t' = -dH/dt (`integrators`, docs/method.md#time-as-a-state).

A thrust factor (`kind = 'thrust_factor'`: the shadow) has no acceleration of its own:
`factor(x, K, parameters, t)` is a heyoka expression nu in [0, 1] that multiplies the thrust
(and the available power of the power-limited problem), `hard(r, values, t)` its numpy
counterpart for the certificate (the unsmoothed model); its `values(spec)` read the smoothing
`spec.solver['eclipse_smoothing']`, which the continuation lowers stage by stage
(docs/method.md#bringing-the-sky-in).
A thrust factor that is flat to double precision far from a steep edge (a tanh) also gives
`edges(x, K, parameters, t)`: expressions whose zeros end an integrator step before the edge,
where the Taylor coefficients of the factor still show it (`integrators`, `shadow.edges`).

`parameters` names the runtime parameters (`hy.par`) the RTN expressions read, `values(spec)`
gives them in canonical units, in the same order. A compiled system therefore depends on
which perturbations are present (their names), not on their coefficients: a new J2 value does
not recompile. `active(spec)` lists the perturbations of a spec; an empty list is the
Keplerian field, compiled exactly as before the seam existed, and a list of time-independent
forces compiles exactly as before time-dependent forces existed.
"""

import math

import heyoka as hy
import numpy as np

from . import dynamics


class J2:
    """
    The zonal J2 term of the central body, in the inertial equatorial frame.

    Potential energy per unit mass U = mu/r J2 (R/r)^2 (3 sin^2(phi) - 1)/2, sin(phi) = z/r
    (the J2 term of the geopotential, Vallado, Fundamentals of Astrodynamics and
    Applications, the zonal harmonics; docs/method.md, section 8). Its acceleration -grad U,
    written as a vector:

        a = -3/2 mu J2 R^2 / r^4 [(1 - 5 (z/r)^2) r/r + 2 (z/r) e_z]

    In RTN, with e_z = (e_z.r^) r^ + (e_z.t^) t^ + (e_z.n^) n^ and, from the equinoctial frame
    (`elements.equinoctial_frame`), e_z.r^ = 2 xi/s2, e_z.t^ = 2 (ix cos L + iy sin L)/s2,
    e_z.n^ = (1 - ix^2 - iy^2)/s2 (xi = ix sin L - iy cos L, s2 = 1 + ix^2 + iy^2), r = p/q:

        a_r = -3/2 mu J2 R^2/r^4 (1 - 12 xi^2/s2^2)
        a_t = -12 mu J2 R^2/r^4 xi (ix cos L + iy sin L)/s2^2
        a_n = -6 mu J2 R^2/r^4 xi (1 - ix^2 - iy^2)/s2^2

    the components Betts (Practical Methods for Optimal Control, 2nd ed., low-thrust orbit
    transfer example) gives in equinoctial elements; docs/method.md derives them.
    The one runtime parameter is j2_r2 = J2 (R/DU)^2 (mu = 1).

    The drift term of the Hamiltonian, (p^2/q^3) A.a with 1/r^4 = q^4/p^4 and
    1 - ix^2 - iy^2 = 2 - s2:

        (p^2/q^3) A.a = -3/2 j2_r2 q/(p^2 s2^2) [A_r (s2^2 - 12 xi^2)
                                                  + 4 xi (2 A_t (ix cos L + iy sin L)
                                                          + A_n (2 - s2))]
    """

    name = 'j2'
    kind = 'acceleration'
    time_dependent = False
    parameters = ('j2_r2',)

    @staticmethod
    def values(spec):
        """Runtime parameter values [canonical]: (J2 (R_J2/DU)^2,)."""
        radius = spec.j2_radius_km * 1e3 / spec.units.length_m
        return (spec.j2 * radius ** 2,)

    @staticmethod
    def rtn(x, K, parameters):
        """RTN acceleration (a_r, a_t, a_n) [DU/TU^2] as heyoka expressions of x at K."""
        (j2_r2,) = parameters
        p, ex, ey, ix, iy, LK = x
        L, q, xi, s2 = dynamics.orbit_auxiliaries(x, K)
        cos_l, sin_l = hy.cos(L), hy.sin(L)
        scale = j2_r2 * q ** 4 / (p ** 4 * s2 ** 2)
        return (-1.5 * scale * (s2 ** 2 - 12.0 * xi ** 2),
                -12.0 * scale * xi * (ix * cos_l + iy * sin_l),
                -6.0 * scale * xi * (1.0 - ix ** 2 - iy ** 2))

    @staticmethod
    def drift(x, K, primer, parameters):
        """Return lambda . dx/dK = (p^2/q^3) A.a under J2, A = primer (A_r, A_t, A_n)."""
        (j2_r2,) = parameters
        p, ex, ey, ix, iy, LK = x
        a_r, a_t, a_n = primer
        L, q, xi, s2 = dynamics.orbit_auxiliaries(x, K)
        cos_l, sin_l = hy.cos(L), hy.sin(L)
        return (-1.5 * j2_r2 * q / (p ** 2 * s2 ** 2)
                * (a_r * (s2 ** 2 - 12.0 * xi ** 2)
                   + 4.0 * xi * (2.0 * a_t * (ix * cos_l + iy * sin_l) + a_n * (2.0 - s2))))

    @staticmethod
    def inertial(r, values):
        """Inertial acceleration [DU/TU^2] at r [DU]: minus the gradient of the J2 potential."""
        (j2_r2,) = values
        x, y, z = r
        r2 = x * x + y * y + z * z
        factor = -1.5 * j2_r2 / (r2 * r2 * math.sqrt(r2))
        ratio = 5.0 * z * z / r2
        return factor * np.array([x * (1.0 - ratio), y * (1.0 - ratio), z * (3.0 - ratio)])


KNOWN = {J2.name: J2}
"""The perturbations by name (`by_names`); `register` adds one."""


def register(force):
    """Make a force class known by its name to `by_names` (the compiled-system caches)."""
    KNOWN[force.name] = force
    return force


SKY = {'sun': 'sun', 'moon': 'moon', 'cylindrical': 'shadow_cylindrical',
       'conical': 'shadow_conical'}
"""Names of the forces of the spec's third_body and eclipses keys (`third_body`, `shadow`,
registered by `spec`, the module that reads those keys)."""


def active(spec):
    """Return the perturbations of a spec as a tuple of classes (empty: Keplerian)."""
    steady = (J2,) if spec.j2 != 0.0 else ()
    sky = tuple(spec.third_body) + (() if spec.eclipses == 'none' else (spec.eclipses,))
    return steady + by_names(tuple(SKY[key] for key in sky))


def names(perturbations):
    """Key of a perturbation list for the compiled-system caches: tuple of names."""
    return tuple(force.name for force in perturbations)


def parameter_names(perturbations):
    """
    Runtime parameter names of a perturbation list, in order, each once.

    Forces may share a parameter (the epoch of the ephemeris of the Sun and of the Moon): it
    is listed where it first appears, and every force reads the same `hy.par`.
    """
    return tuple(dict.fromkeys(name for force in perturbations for name in force.parameters))


def parameter_values(perturbations, spec):
    """Runtime parameter values of a perturbation list for a spec, in the order of the names."""
    values = {}
    for force in perturbations:
        for name, value in zip(force.parameters, force.values(spec)):
            values.setdefault(name, value)
    return tuple(values[name] for name in parameter_names(perturbations))


def by_names(key):
    """Perturbation classes from a cache key of `names`."""
    return tuple(KNOWN[name] for name in key)


def time_dependent(perturbations):
    """Tell whether a perturbation list (classes) holds a force that depends on time."""
    return any(force.time_dependent for force in perturbations)


def accelerations(perturbations):
    """Return those of a perturbation list that are accelerations, not thrust factors."""
    return tuple(force for force in perturbations if force.kind == 'acceleration')


def thrust_factors(perturbations):
    """Return those of a perturbation list that are thrust factors (the shadow)."""
    return tuple(force for force in perturbations if force.kind == 'thrust_factor')


def steady(perturbations):
    """Return those of a perturbation list that do not depend on time (before the sky)."""
    return tuple(force for force in perturbations if not force.time_dependent)
