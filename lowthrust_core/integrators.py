"""
Compiled heyoka integrators of the extremal systems, built once per process and reused.

Compiling an integrator costs about a second (docs/method.md, pitfall 7), so each system
is compiled once per (system, tolerance) and every request changes only the initial state,
the initial longitude and the runtime parameters (`hy.par`). The power-limited systems have one
parameter, par[0] = sigma, the costate scale of `dynamics.power_limited_hamiltonian`.

State layouts (canonical units, independent variable K [rad]):

- power-limited variational: x (6), lambda (6), then d(x, lambda)/d lambda0 row-major
  (component i, argument j at 12 + 6 i + j);
- power-limited extremal: x (6), lambda (6), t [TU], J1 = 1/2 integral a^2 dt [DU^2/TU^3].
"""

import functools
import time

import heyoka as hy
import numpy as np

from . import dynamics

COMPILE_SECONDS = {}
"""Wall time [s] spent compiling each cached integrator, keyed like the cache."""


def _timed(key, build):
    started = time.perf_counter()
    value = build()
    COMPILE_SECONDS[key] = time.perf_counter() - started
    return value


def _power_limited_system():
    x, lam = dynamics.state_variables()
    sigma = hy.par[0]
    hamiltonian = dynamics.power_limited_hamiltonian(x, lam, hy.time, sigma)
    return x, lam, sigma, dynamics.canonical_equations(hamiltonian, x, lam)


@functools.lru_cache(maxsize=None)
def power_limited_variational(tolerance):
    """Integrator of the power-limited extremals with first-order variations wrt lambda0."""
    def build():
        x, lam, _, system = _power_limited_system()
        variational = hy.var_ode_sys(system, list(lam), order=1)
        return hy.taylor_adaptive(variational, [1.0] + [0.0] * 11, tol=tolerance,
                                  compact_mode=True, pars=[1.0])
    return _timed(('power_limited_variational', tolerance), build)


@functools.lru_cache(maxsize=None)
def power_limited_extremal(tolerance):
    """Integrator of the power-limited extremals with time and cost quadratures."""
    def build():
        x, lam, sigma, system = _power_limited_system()
        t, cost = hy.make_vars('t', 'J1')
        accel = dynamics.power_limited_acceleration(x, lam, hy.time, sigma)
        dt_dk = dynamics.time_rate(x, hy.time)
        system = system + [(t, dt_dk),
                           (cost, 0.5 * sum(a ** 2 for a in accel) * dt_dk)]
        return hy.taylor_adaptive(system, [1.0] + [0.0] * 13, tol=tolerance,
                                  compact_mode=True, pars=[1.0])
    return _timed(('power_limited_extremal', tolerance), build)


@functools.lru_cache(maxsize=None)
def power_limited_control():
    """Compiled function (x, lambda; par sigma; time K) -> (a_r, a_t, a_n) [DU/TU^2]."""
    x, lam = dynamics.state_variables()
    accel = dynamics.power_limited_acceleration(x, lam, hy.time, hy.par[0])
    return hy.cfunc(list(accel), vars=list(x) + list(lam))


class Interrupt:
    """
    Step callback of heyoka propagations: stop at a wall-clock deadline or on cancellation.

    Called by the integrator after every step; returning False ends the propagation with
    taylor_outcome.cb_stop, which `check_outcome` turns into an IntegrationError. So a long
    propagation cannot overrun the solver's time budget or ignore a cancellation.
    """

    def __init__(self, deadline=None, cancel=None):
        self.deadline = deadline
        self.cancel = cancel
        self.reason = None

    def __call__(self, integrator):
        if self.deadline is not None and time.perf_counter() > self.deadline:
            self.reason = 'time_budget'
        elif self.cancel is not None and self.cancel():
            self.reason = 'cancelled'
        return self.reason is None


NO_INTERRUPT = None
"""Callback value of propagations that may run to their end."""


class IntegrationError(RuntimeError):
    """The integrator stopped before the end of the arc (non-finite state or step limit)."""


def check_outcome(outcome, what):
    """Raise IntegrationError unless a propagate_* call reached its final time."""
    if outcome[0] != hy.taylor_outcome.time_limit:
        raise IntegrationError(f'{what}: integration stopped with {outcome[0]}')


def reset(integrator, state, k0, pars):
    """
    Set the initial longitude, state and parameters of a cached integrator.

    Parameters past those the integrator's system uses are ignored.
    """
    integrator.time = k0
    integrator.state[:] = state
    integrator.pars[:] = pars[:len(integrator.pars)]
    return integrator


def variational_initial_state(x0, lam0):
    """Return the variational initial state (x0, lam0, dx0/dlam0 = 0, dlam0/dlam0 = I)."""
    n = len(lam0)
    sensitivities = np.vstack([np.zeros((len(x0), n)), np.eye(n)])
    return np.concatenate([x0, lam0, sensitivities.ravel()])


CT_PARAMETERS = ('tau', 'sigma', 'thrust', 'exhaust_velocity', 'w0', 'w1', 'eps0', 'eps1',
                 'eps_s0', 'eps_s1', 'k_final')
"""Runtime parameters of the constant-thrust systems, in this order (canonical units):
tau the continuation parameter; sigma the power-limited costate scale; thrust T and exhaust
velocity c; the blend weight w = w0 + w1 tau (H = (1 - w) H1 + w H2); the smoothing width
eps = eps0 + eps1 tau; the regularisation eps_S = eps_s0 + eps_s1 eps^2; k_final = Kf."""


HOMOTOPIES = ('hamiltonian', 'petukhov_eq30')
"""OM-to-OT homotopies: the canonical equations of H = (1 - w) H1 + w H2 (default), or the
blended right-hand sides of Petukhov (2019) eq. 30 with the mass equations restored."""


def _constant_thrust_system(throttle_form, regularised, homotopy='hamiltonian'):
    """
    Build the blended extremal system of the constant-thrust problems.

    throttle_form: 'full' (delta = 1: minimum time) or one of dynamics.SWITCH_SMOOTHINGS.
    regularised: integrate in s with dK/ds = sqrt(S^2 + eps_S) (K is then the last state),
    else in K. homotopy: one of HOMOTOPIES. Returns (system, switching S, throttle delta,
    direction, K expression, dt/d(independent variable)).
    """
    x, lam = dynamics.state_variables()
    m, l_m, placeholder = hy.make_vars('m', 'l_m', 'throttle_placeholder')
    K = hy.make_vars('K') if regularised else hy.time
    par = dict(zip(CT_PARAMETERS, (hy.par[i] for i in range(len(CT_PARAMETERS)))))
    weight = par['w0'] + par['w1'] * par['tau']
    eps = par['eps0'] + par['eps1'] * par['tau']
    switching = dynamics.switching_function(x, m, lam, l_m, K, par['exhaust_velocity'])
    throttle = (hy.expression(1.0) if throttle_form == 'full'
                else dynamics.smoothed_throttle(switching, eps, throttle_form))
    if homotopy == 'hamiltonian':
        h_om = dynamics.power_limited_hamiltonian(x, lam, K, par['sigma'])
        h_ot = dynamics.constant_thrust_hamiltonian(x, m, lam, l_m, K, placeholder,
                                                    par['thrust'], par['exhaust_velocity'])
        pairs = dynamics.canonical_equations((1.0 - weight) * h_om + weight * h_ot,
                                             list(x) + [m], list(lam) + [l_m])
    else:
        rates = dynamics.petukhov_blend_rates(x, m, lam, l_m, K, weight, placeholder,
                                              par['thrust'], par['exhaust_velocity'],
                                              par['sigma'])
        pairs = list(zip(list(x) + [m] + list(lam) + [l_m], rates))
    system = [(v, hy.subs(rhs, {'throttle_placeholder': throttle})) for v, rhs in pairs]
    dt = dynamics.time_rate(x, K)
    if regularised:
        stretch = hy.sqrt(switching ** 2 + par['eps_s0'] + par['eps_s1'] * eps ** 2)
        system = [(v, stretch * rhs) for v, rhs in system] + [(K, stretch)]
        dt = dt * stretch
    direction = dynamics.thrust_direction(x, lam, K)
    return system, switching, throttle, direction, K, dt


def _events(regularised, K):
    return [hy.t_event(K - hy.par[CT_PARAMETERS.index('k_final')],
                       direction=hy.event_direction.positive)] if regularised else []


@functools.lru_cache(maxsize=None)
def constant_thrust_variational(tolerance, throttle_form, regularised, homotopy='hamiltonian'):
    """
    Integrate constant-thrust extremals with first-order variations wrt (lambda0, l_m0, tau).

    Returns (integrator, rhs) where rhs is a compiled function of the state giving the
    right-hand side (needed for the moving-end-point correction).
    """
    def build():
        system, _, _, _, K, _ = _constant_thrust_system(throttle_form, regularised, homotopy)
        variables = [v for v, _ in system]
        costates = variables[7:14]
        variational = hy.var_ode_sys(system, costates + [hy.par[0]], order=1)
        n = len(system)
        integrator = hy.taylor_adaptive(variational, [1.0] + [0.0] * (n - 1), tol=tolerance,
                                        compact_mode=True, t_events=_events(regularised, K))
        rhs = hy.cfunc([r for _, r in system], vars=variables)
        return integrator, rhs
    return _timed(('constant_thrust_variational', tolerance, throttle_form, regularised,
                   homotopy), build)


@functools.lru_cache(maxsize=None)
def constant_thrust_extremal(tolerance, throttle_form, regularised, homotopy='hamiltonian'):
    """
    Integrate constant-thrust extremals with the time quadrature t [TU] appended to the state.

    Returns (integrator, outputs) where outputs is a compiled function of the state giving
    (S, delta, u_r, u_t, u_n): switching function, throttle and thrust direction.
    """
    def build():
        system, switching, throttle, direction, K, dt = _constant_thrust_system(
            throttle_form, regularised, homotopy)
        variables = [v for v, _ in system]
        t = hy.make_vars('t')
        integrator = hy.taylor_adaptive(system + [(t, dt)], [1.0] + [0.0] * len(system),
                                        tol=tolerance, compact_mode=True,
                                        t_events=_events(regularised, K))
        outputs = hy.cfunc([switching, throttle, *direction], vars=variables)
        return integrator, outputs
    return _timed(('constant_thrust_extremal', tolerance, throttle_form, regularised,
                   homotopy), build)
