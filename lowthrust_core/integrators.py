"""
Compiled heyoka integrators of the extremal systems, built once per process and reused.

Compiling an integrator costs about a second (method.md, pitfall 7), so each system is
compiled once per (system, tolerance) and every request changes only the initial state, the
initial longitude and the runtime parameters (`hy.par`). The power-limited systems have one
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


class IntegrationError(RuntimeError):
    """The integrator stopped before the end of the arc (non-finite state or step limit)."""


def check_outcome(outcome, what):
    """Raise IntegrationError unless a propagate_* call reached its final time."""
    if outcome[0] != hy.taylor_outcome.time_limit:
        raise IntegrationError(f'{what}: integration stopped with {outcome[0]}')


def reset(integrator, state, k0, pars):
    """Set the initial longitude, state and parameters of a cached integrator."""
    integrator.time = k0
    integrator.state[:] = state
    integrator.pars[:] = pars
    return integrator


def variational_initial_state(x0, lam0):
    """Return the variational initial state (x0, lam0, dx0/dlam0 = 0, dlam0/dlam0 = I)."""
    n = len(lam0)
    sensitivities = np.vstack([np.zeros((len(x0), n)), np.eye(n)])
    return np.concatenate([x0, lam0, sensitivities.ravel()])
