"""
Equations of motion in the auxiliary longitude K, as heyoka expressions.

Canonical units (mu = 1). State x = (p, ex, ey, ix, iy, L_K), independent variable K,
true longitude L = K + L_K. With the thrust acceleration a = (a_r, a_t, a_n) in the
radial / transverse / normal frame (docs/method.md, section 1, derived from the Gauss
equations of Walker, Ireland and Owens 1985):

    dx/dK = p^2 / q^3 * M(x, L) a,      dt/dK = p^(3/2) / q^2,

with q = 1 + ex cos L + ey sin L, xi = ix sin L - iy cos L, s2 = 1 + ix^2 + iy^2 and the
rows of M over (a_r, a_t, a_n):

    p:   (0,          2p,                   0)
    ex:  (q sin L,    (q+1) cos L + ex,     -ey xi)
    ey:  (-q cos L,   (q+1) sin L + ey,     ex xi)
    ix:  (0,          0,                    s2 cos L / 2)
    iy:  (0,          0,                    s2 sin L / 2)
    L_K: (0,          0,                    xi)

The costates lambda = (l_p, l_ex, l_ey, l_ix, l_iy, l_LK) enter through the primer-like
vector A = M^T lambda. Canonical equations are obtained from a Hamiltonian by symbolic
differentiation (`canonical_equations`), never by hand.
"""

import heyoka as hy

STATE_NAMES = ('p', 'ex', 'ey', 'ix', 'iy', 'LK')
COSTATE_NAMES = tuple('l_' + name for name in STATE_NAMES)


def state_variables():
    """Heyoka variables of the orbital state and of its costates (two tuples of six)."""
    return hy.make_vars(*STATE_NAMES), hy.make_vars(*COSTATE_NAMES)


def orbit_auxiliaries(x, K):
    """Return (L, q, xi, s2) of the state x at auxiliary longitude K."""
    p, ex, ey, ix, iy, LK = x
    L = K + LK
    cos_l, sin_l = hy.cos(L), hy.sin(L)
    q = 1.0 + ex * cos_l + ey * sin_l
    xi = ix * sin_l - iy * cos_l
    s2 = 1.0 + ix ** 2 + iy ** 2
    return L, q, xi, s2


def primer_vector(x, lam, K):
    """Return A = M^T lambda as (A_r, A_t, A_n), and q."""
    p, ex, ey, ix, iy, LK = x
    l_p, l_ex, l_ey, l_ix, l_iy, l_LK = lam
    L, q, xi, s2 = orbit_auxiliaries(x, K)
    cos_l, sin_l = hy.cos(L), hy.sin(L)
    a_r = q * (sin_l * l_ex - cos_l * l_ey)
    a_t = (2.0 * p * l_p + ((q + 1.0) * cos_l + ex) * l_ex
           + ((q + 1.0) * sin_l + ey) * l_ey)
    a_n = (xi * (-ey * l_ex + ex * l_ey + l_LK)
           + 0.5 * s2 * (cos_l * l_ix + sin_l * l_iy))
    return (a_r, a_t, a_n), q


def state_rates(x, K, accel):
    """Return dx/dK (six expressions) under the thrust acceleration accel = (a_r, a_t, a_n)."""
    p, ex, ey, ix, iy, LK = x
    a_r, a_t, a_n = accel
    L, q, xi, s2 = orbit_auxiliaries(x, K)
    cos_l, sin_l = hy.cos(L), hy.sin(L)
    scale = p ** 2 / q ** 3
    return [
        scale * 2.0 * p * a_t,
        scale * (q * sin_l * a_r + ((q + 1.0) * cos_l + ex) * a_t - ey * xi * a_n),
        scale * (-q * cos_l * a_r + ((q + 1.0) * sin_l + ey) * a_t + ex * xi * a_n),
        scale * 0.5 * s2 * cos_l * a_n,
        scale * 0.5 * s2 * sin_l * a_n,
        scale * xi * a_n,
    ]


def time_rate(x, K):
    """Return dt/dK = p^(3/2) / q^2."""
    _, q, _, _ = orbit_auxiliaries(x, K)
    return x[0] ** 1.5 / q ** 2


def power_limited_hamiltonian(x, lam, K, sigma):
    """
    Hamiltonian of the power-limited problem, H1 = sigma k A.A, k = p^(5/2) / (2 q^4).

    It is the maximum over a of lambda.dx/dK - (1/sigma) (1/2) a^2 dt/dK, reached at
    a = sigma sqrt(p) / q A (`power_limited_acceleration`). sigma > 0 only scales the
    costates (the solution is the same for every sigma): the solver takes sigma = T c so
    that the costates have the scale of the constant-thrust problem
    (docs/method.md#the-costate-scale-decides-the-constant-thrust-homotopy).
    """
    (a_r, a_t, a_n), q = primer_vector(x, lam, K)
    return sigma * x[0] ** 2.5 / (2.0 * q ** 4) * (a_r ** 2 + a_t ** 2 + a_n ** 2)


def power_limited_acceleration(x, lam, K, sigma):
    """Optimal acceleration (a_r, a_t, a_n) = sigma sqrt(p) / q A of the power-limited problem."""
    accel, q = primer_vector(x, lam, K)
    factor = sigma * hy.sqrt(x[0]) / q
    return tuple(factor * component for component in accel)


def _arguments(force, parameters, t):
    """Arguments after (x, K) of a force's `rtn`: its parameters, and t if it depends on time."""
    values = (tuple(parameters[name] for name in force.parameters),)
    return values + (t,) if force.time_dependent else values


def perturbing_acceleration(x, K, perturbations, parameters, t=None):
    """
    Sum of the RTN accelerations of `perturbations` (classes of `forces`) at x, K [DU/TU^2].

    :param parameters: mapping from each runtime parameter name the perturbations read to its
        heyoka expression (a `hy.par` entry of the compiled system).
    :param t: heyoka expression of the time [TU] since the epoch, for the forces that depend
        on time (`time_dependent`).
    :return: (a_r, a_t, a_n), or None when the list is empty (the Keplerian field).
    """
    total = None
    for force in perturbations:
        accel = force.rtn(x, K, *_arguments(force, parameters, t))
        total = accel if total is None else tuple(a + b for a, b in zip(total, accel))
    return total


def rtn_basis(x, K):
    """
    Radial, transverse and normal unit vectors (three 3-tuples of expressions) at x, K.

    In the inertial frame of the elements, from the equinoctial frame f, g
    (`elements.equinoctial_frame`): r^ = cos L f + sin L g, t^ = -sin L f + cos L g,
    n^ = f x g = (2 iy, -2 ix, 1 - ix^2 - iy^2) / s2.
    """
    p, ex, ey, ix, iy, LK = x
    L, q, xi, s2 = orbit_auxiliaries(x, K)
    cos_l, sin_l = hy.cos(L), hy.sin(L)
    f = ((1.0 + ix ** 2 - iy ** 2) / s2, 2.0 * ix * iy / s2, -2.0 * iy / s2)
    g = (2.0 * ix * iy / s2, (1.0 - ix ** 2 + iy ** 2) / s2, 2.0 * ix / s2)
    radial = tuple(cos_l * a + sin_l * b for a, b in zip(f, g))
    transverse = tuple(-sin_l * a + cos_l * b for a, b in zip(f, g))
    normal = (2.0 * iy / s2, -2.0 * ix / s2, (1.0 - ix ** 2 - iy ** 2) / s2)
    return radial, transverse, normal


def position(x, K):
    """Inertial position r = (p/q) r^ [DU] at x, K (three expressions)."""
    _, q, _, _ = orbit_auxiliaries(x, K)
    radius = x[0] / q
    return tuple(radius * component for component in rtn_basis(x, K)[0])


def drift_hamiltonian(x, lam, K, accel):
    """
    Return lambda . dx/dK under a perturbing RTN acceleration: the term every Hamiltonian gains.

    lambda . (p^2/q^3) M a = (p^2/q^3) A . a with the primer-like vector A = M^T lambda. The
    perturbation does not depend on the control, so the maximisation over the thrust is
    unchanged and the Hamiltonian of each problem is its Keplerian one plus this term; the
    costate equations then follow by symbolic differentiation as before. This is the
    definition; the compiled systems use each force's own `drift`, the same expression in a
    cheaper form (`perturbation_hamiltonian`; test/test_forces.py checks the two agree).
    """
    primer, q = primer_vector(x, lam, K)
    return x[0] ** 2 / q ** 3 * sum(a * b for a, b in zip(primer, accel))


def perturbation_hamiltonian(x, lam, K, perturbations, parameters, t=None):
    """
    Sum of the drift terms lambda . dx/dK of `perturbations` (classes of `forces`) at x, K.

    Each force gives its term from the primer-like vector A (shared with the control terms of
    the Hamiltonian) through its `drift`: `drift_hamiltonian` of its RTN acceleration.

    :param parameters: mapping from each runtime parameter name the perturbations read to its
        heyoka expression (a `hy.par` entry of the compiled system).
    :param t: heyoka expression of the time [TU], for the forces that depend on time.
    :return: the expression, or None when the list is empty (the Keplerian field).
    """
    if not perturbations:
        return None
    primer, _ = primer_vector(x, lam, K)
    return sum(force.drift(x, K, primer, *_arguments(force, parameters, t))
               for force in perturbations)


def canonical_equations(hamiltonian, x, lam):
    """Return [(x_i, dH/dlambda_i)] + [(lambda_i, -dH/dx_i)] as heyoka ODE pairs."""
    return ([(xi, hy.diff(hamiltonian, li)) for xi, li in zip(x, lam)]
            + [(li, -hy.diff(hamiltonian, xi)) for xi, li in zip(x, lam)])


SWITCH_SMOOTHINGS = ('atan', 'rational', 'logistic', 'tanh')
"""Smoothed throttle delta(S) ~ Heaviside(S): Petukhov (2019) eqs 26 (atan, the default),
25 (rational), 27 (logistic), 28 (tanh)."""


def smoothed_throttle(switching, eps, form='atan'):
    """Smoothed bang-bang throttle delta(S) in [0, 1] with smoothing width eps > 0."""
    if form == 'atan':
        return 0.5 * (1.0 + (2.0 / 3.141592653589793) * hy.atan(switching / eps))
    if form == 'rational':
        return 0.5 * (switching / (hy.sqrt(switching ** 2) + eps) + 1.0)
    if form == 'logistic':
        return 1.0 / (1.0 + hy.exp(-switching / eps))
    if form == 'tanh':
        return 0.5 * (1.0 + hy.tanh(switching / eps))
    raise ValueError(f'unknown smoothing {form!r} (one of {", ".join(SWITCH_SMOOTHINGS)})')


def switching_function(x, m, lam, l_m, K, exhaust_velocity):
    """
    S = k2 |A| - (l_m + 1)/c with k2 = sqrt(p)/(q m); thrust is on where S > 0.

    |A| is written sqrt(A.A) so that the expression stays analytic.
    """
    accel, q = primer_vector(x, lam, K)
    a_norm = hy.sqrt(sum(a ** 2 for a in accel))
    return hy.sqrt(x[0]) / (q * m) * a_norm - (l_m + 1.0) / exhaust_velocity


def constant_thrust_hamiltonian(x, m, lam, l_m, K, throttle, thrust, exhaust_velocity):
    """
    H2 = delta T k1 S with k1 = p^(3/2)/q^2 (docs/method.md, section 4).

    It is the maximum over the thrust direction of lambda.dx/dK + l_m dm/dK - delta T/c dt/dK
    (propellant cost), reached with the thrust along A. `throttle` is held fixed when H2 is
    differentiated (pass a placeholder variable and substitute delta(S) afterwards).
    """
    return (throttle * thrust * time_rate(x, K)
            * switching_function(x, m, lam, l_m, K, exhaust_velocity))


def thrust_direction(x, lam, K):
    """Return the unit thrust direction A/|A| as (u_r, u_t, u_n)."""
    accel, _ = primer_vector(x, lam, K)
    a_norm = hy.sqrt(sum(a ** 2 for a in accel))
    return tuple(a / a_norm for a in accel)


def petukhov_blend_rates(x, m, lam, l_m, K, weight, throttle, thrust, exhaust_velocity, sigma):
    """
    Return d(x, m, lambda, l_m)/dK of the OM-to-OT homotopy of Petukhov (2019), eq. 30.

    With G = A.A/2, k = sigma p^(5/2)/(2 q^4), k1 = p^(3/2)/q^2, k2 = sqrt(p)/(q m), the
    switching function S and the denominator D = 1 - w + w |A|:

        dx/dK      = [(1 - w) k + w delta T k1 k2] / D * dG/dlambda
        dlambda/dK = -[(1 - w) (dk/dx A.A/2 + k dG/dx)
                       + w delta T (dk1/dx S |A| + k1 (dk2/dx A.A + k2 dG/dx))] / D
        dm/dK      = -w |A|/D delta T k1 / c,   dl_m/dK = w |A|/D delta T k1 k2 |A| / m

    At w = 0 these are the power-limited extremals of H = k A.A/2 (costates twice those of
    `power_limited_hamiltonian` with the same sigma), at w = 1 the constant-thrust ones. The
    printed eq. 30 lacks the mass and l_m equations (docs/method.md#the-printed-equations):
    they are the constant-thrust ones weighted by w |A| / D. Derivatives are symbolic, delta
    held fixed.
    """
    accel, q = primer_vector(x, lam, K)
    a2 = sum(a ** 2 for a in accel)
    a_norm = hy.sqrt(a2)
    half = 0.5 * a2
    k = sigma * x[0] ** 2.5 / (2.0 * q ** 4)
    k1 = time_rate(x, K)
    k2 = hy.sqrt(x[0]) / (q * m)
    switching = k2 * a_norm - (l_m + 1.0) / exhaust_velocity
    denominator = 1.0 - weight + weight * a_norm
    coefficient = ((1.0 - weight) * k + weight * throttle * thrust * k1 * k2) / denominator
    state_rates_ = [coefficient * hy.diff(half, li) for li in lam]
    costate_rates = [
        -((1.0 - weight) * (hy.diff(k, xi) * half + k * hy.diff(half, xi))
          + weight * throttle * thrust * (hy.diff(k1, xi) * switching * a_norm
                                          + k1 * (hy.diff(k2, xi) * a2 + k2 * hy.diff(half, xi))))
        / denominator for xi in x]
    mass_weight = weight * a_norm / denominator
    mass_rate = -mass_weight * throttle * thrust * k1 / exhaust_velocity
    mass_costate_rate = mass_weight * throttle * thrust * k1 * k2 * a_norm / m
    return state_rates_ + [mass_rate] + costate_rates + [mass_costate_rate]
