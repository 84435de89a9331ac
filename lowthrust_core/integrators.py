"""
Compiled heyoka integrators of the extremal systems, built once per process and reused.

Compiling an integrator costs about a second (docs/method.md#compilation-is-expensive), so each
system is compiled once per (system, tolerance, perturbations) and every request changes only the
initial state, the initial longitude and the runtime parameters (`hy.par`); `compile_cache`
keeps the compiled code on disk for the next process. Perturbations
(`forces`) enter by name: their coefficients are runtime parameters, so a new J2 value does not
recompile, and without perturbations the Keplerian equations are compiled unchanged.

A force that depends on time (`forces`, `time_dependent`) makes the time t [TU] and its
costate l_t states of the extremal: every Hamiltonian gains l_t dt/dK, t' = dH/dl_t = dt/dK
and l_t' = -dH/dt by symbolic differentiation (docs/method.md#time-as-a-state), and its
variational equations come from its explicit Jacobian (`variational_equations`); a list of
time-independent forces compiles exactly the systems it compiled before (`clocked`).

Every compiled system comes with its `Layout`: the names of its state components, of its
runtime parameters and of the arguments of its variational equations, used by name
everywhere (canonical units, independent variable K [rad] or s).
"""

from dataclasses import dataclass
import functools
import time

import heyoka as hy
import numpy as np

from . import compile_cache, dynamics, forces

COMPILE_SECONDS = {}
"""Wall time [s] spent compiling each cached integrator (or loading it from the disk,
`compile_cache`), keyed like the cache."""

COSTATES = dynamics.COSTATE_NAMES
STATES = dynamics.STATE_NAMES


@dataclass(frozen=True)
class Layout:
    """
    What each entry of one compiled system is.

    :ivar states: names of the state components in order (before any sensitivities).
    :ivar parameters: names of the runtime parameters hy.par[0], hy.par[1], ... in order.
    :ivar arguments: names of the variational arguments (states at departure, or runtime
        parameters), the columns of the sensitivity block that follows the states row-major
        (d state i / d argument j at len(states) + len(arguments) i + j); () without one.
    """

    states: tuple
    parameters: tuple
    arguments: tuple = ()

    def index(self, names):
        """Index (a name) or list of indices (a sequence of names) of state components."""
        if isinstance(names, str):
            return self.states.index(names)
        return [self.states.index(name) for name in names]

    def par(self, name):
        """Return the heyoka expression hy.par[i] of the runtime parameter `name`."""
        return hy.par[self.parameters.index(name)]

    def par_values(self, values):
        """Runtime parameter vector from a mapping that names every parameter."""
        return np.array([float(values[name]) for name in self.parameters])

    def initial_state(self, values):
        """
        Full initial state from a mapping of every state name to its value.

        A variational system gets its sensitivities at departure too: the identity on the
        arguments that are states, zero for the arguments that are parameters.
        """
        state = np.array([float(values[name]) for name in self.states])
        if not self.arguments:
            return state
        seeds = np.zeros((len(self.states), len(self.arguments)))
        for j, name in enumerate(self.arguments):
            if name in self.states:
                seeds[self.states.index(name), j] = 1.0
        return np.concatenate([state, seeds.ravel()])

    def sensitivities(self, state):
        """Return the (states x arguments) sensitivity block of a variational state vector."""
        n = len(self.states)
        return np.asarray(state[n:n + n * len(self.arguments)]).reshape(n, len(self.arguments))


@dataclass(frozen=True)
class Compiled:
    """A compiled integrator, its layout and the compiled output functions (name -> cfunc)."""

    integrator: object
    layout: Layout
    functions: dict


def variational_equations(system, arguments):
    """
    First-order variational equations of a clocked system, through its explicit Jacobian.

    The system [(x_i, f_i)] with the sensitivities S_ij = dx_i/da_j of the arguments a_j
    (states at departure, or runtime parameters), row-major after the states as heyoka's
    `var_ode_sys` orders them: S_ij' = sum_k (df_i/dx_k) S_kj (+ df_i/da_j for a parameter).
    The same equations as `var_ode_sys`, in another form: heyoka's variational system
    differentiates every node of the right-hand sides along each argument, so the Sun's and
    the Moon's series, functions of t alone, are differentiated once per argument; here the
    Jacobian is differentiated once (`hy.diff_tensors`) and multiplied by S
    (docs/benchmarks.md, "The sky's cost"). The initial sensitivities are the caller's
    (`Layout.initial_state`).

    :return: the list of (variable, right-hand side) pairs, states first.
    """
    variables = [v for v, _ in system]
    parameters = [a for a in arguments if a not in variables]
    jacobian = np.array(hy.diff_tensors([f for _, f in system], variables + parameters,
                                        diff_order=1).jacobian)
    zero = hy.expression(0.0)
    n = len(variables)
    sensitivities = [[hy.expression(f'd_{i}_{j}') for j in range(len(arguments))]
                     for i in range(n)]
    rates = []
    for i in range(n):
        for j, argument in enumerate(arguments):
            terms = [jacobian[i, k] * sensitivities[k][j] for k in range(n)
                     if jacobian[i, k] != zero]
            if argument in parameters and jacobian[i, n + parameters.index(argument)] != zero:
                terms.append(jacobian[i, n + parameters.index(argument)])
            rates.append((sensitivities[i][j], hy.sum(terms) if terms else zero))
    return list(system) + rates


def _variational(system, arguments, perturbations):
    """Variational system: heyoka's `var_ode_sys`, or `variational_equations` if clocked."""
    if clocked(perturbations):
        return variational_equations(system, arguments)
    return hy.var_ode_sys(system, arguments, order=1)


def _seed_state(variational, count):
    """Return the initial state of a new variational integrator (users set it): 1, zeros."""
    size = count if isinstance(variational, hy.var_ode_sys) else len(variational)
    return [1.0] + [0.0] * (size - 1)


def _timed(key, build):
    started = time.perf_counter()
    value = build()
    COMPILE_SECONDS[key] = time.perf_counter() - started
    return value


def _parameter_map(parameters):
    return {name: hy.par[i] for i, name in enumerate(parameters)}


def _drift(x, lam, K, perturbations, par, t=None):
    """Drift Hamiltonian of a cache key of `forces.names` (None if no acceleration)."""
    return dynamics.perturbation_hamiltonian(
        x, lam, K, forces.accelerations(forces.by_names(perturbations)), par, t)


def clocked(perturbations):
    """Tell whether a cache key holds a force that depends on time: t, l_t are then states."""
    return forces.time_dependent(forces.by_names(perturbations))


def _clock(perturbations):
    """Return the heyoka variables (t, l_t) of a clocked system, else None."""
    return hy.make_vars('t', TIME_COSTATE) if clocked(perturbations) else None


def thrust_factor(x, K, perturbations, par, t):
    """Factor of the thrust (and of the available power): the product of the nu, or None."""
    total = None
    for force in forces.thrust_factors(forces.by_names(perturbations)):
        nu = force.factor(x, K, tuple(par[name] for name in force.parameters), t)
        total = nu if total is None else total * nu
    return total


class ContinueStep:
    """
    Callback of the edge events: the step ends on the event and the propagation goes on.

    heyoka ends a step at a terminal event; a callback that returns True lets propagate_*
    continue from there. `cache_key` lets `compile_cache` key the event.
    """

    cache_key = 'continue_step'

    def __call__(self, integrator, direction):
        """Go on with the propagation."""
        return True


def edge_events(perturbations, parameters, K):
    """
    Events that end a step at the levels before each thrust factor's edge (`forces`).

    The smoothed shadow (a tanh, or the clamp of the conical factor) is flat to double
    precision far from its edge, so its Taylor coefficients vanish and a step sized by the
    orbit alone can jump the whole edge (`shadow.edges`); a step that ends at the level
    starts where the coefficients show the edge. After the end event of the regularised
    systems (its index 0 stays). [] without a thrust factor: the systems compile as before.
    """
    factors = forces.thrust_factors(forces.by_names(perturbations))
    if not factors:
        return []
    x, _ = dynamics.state_variables()
    par = _parameter_map(parameters)
    t = hy.make_vars('t')
    return [hy.t_event(edge, callback=ContinueStep()) for force in factors
            for edge in force.edges(x, K, tuple(par[name] for name in force.parameters), t)]


def _edge_option(perturbations, parameters):
    """t_events of a power-limited system with a thrust factor; else no option, as before."""
    events = edge_events(perturbations, parameters, hy.time)
    return {'t_events': events} if events else {}


def _scaled(value, factor):
    return value if factor is None else value * factor


def _with_drift(hamiltonian, drift):
    return hamiltonian if drift is None else hamiltonian + drift


POWER_LIMITED_PARAMETERS = ('sigma',)
"""Runtime parameters of the power-limited systems before the time costate's and the
perturbations': sigma, the costate scale of `dynamics.power_limited_hamiltonian`."""
TIME_COSTATE = 'l_t'
"""Name of the time costate: a runtime parameter of the systems of fixed-time problems (it is
constant when time appears nowhere), whose Hamiltonians gain l_t dt/dK; a state of the clocked
systems (`clocked`)."""
CLOCK_STATES = ('t', TIME_COSTATE)
"""The states a clocked system appends: the time [TU] since the epoch and its costate."""


def _with_time_costate(hamiltonian, x, K, par, timed, clock=None):
    if clock is not None:
        return hamiltonian + clock[1] * dynamics.time_rate(x, K)
    return hamiltonian + par[TIME_COSTATE] * dynamics.time_rate(x, K) if timed else hamiltonian


def _time_parameter(perturbations, timed):
    """(l_t,) when the time costate is a runtime parameter: a fixed time, not clocked."""
    return (TIME_COSTATE,) if timed and not clocked(perturbations) else ()


def power_limited_parameters(perturbations, timed):
    """Runtime parameter names of a power-limited system, in order."""
    return (POWER_LIMITED_PARAMETERS + _time_parameter(perturbations, timed)
            + forces.parameter_names(forces.by_names(perturbations)))


def power_limited_hamiltonian(x, lam, K, perturbations, timed, clock=None):
    """
    Hamiltonian of the power-limited problem in the force model: (H, name -> hy.par).

    With a thrust factor nu (the shadow) the available power is nu P: H1 = nu sigma k A.A and
    a = nu sigma sqrt(p)/q A (docs/method.md#the-shadow-in-the-hamiltonians). clock: the
    variables (t, l_t) of a clocked system.
    """
    par = _parameter_map(power_limited_parameters(perturbations, timed))
    t = None if clock is None else clock[0]
    factor = thrust_factor(x, K, perturbations, par, t)
    hamiltonian = dynamics.power_limited_hamiltonian(x, lam, K, _scaled(par['sigma'], factor))
    hamiltonian = _with_drift(hamiltonian, _drift(x, lam, K, perturbations, par, t))
    return _with_time_costate(hamiltonian, x, K, par, timed, clock), par


def _power_limited_system(perturbations, timed):
    x, lam = dynamics.state_variables()
    clock = _clock(perturbations)
    hamiltonian, par = power_limited_hamiltonian(x, lam, hy.time, perturbations, timed, clock)
    parameters = power_limited_parameters(perturbations, timed)
    system = dynamics.canonical_equations(hamiltonian, x, lam)
    if clock is not None:
        system = system + dynamics.canonical_equations(hamiltonian, clock[:1], clock[1:])
    return x, lam, par, parameters, system, clock


@functools.lru_cache(maxsize=None)
def power_limited_variational(tolerance, perturbations=(), timed=False):
    """
    Integrator of the power-limited extremals with first-order variations wrt lambda0.

    timed: the fixed-time system, with the time t [TU] as a state and the time costate l_t
    as a runtime parameter and a variational argument. A clocked system has t and l_t as
    states, l_t(K0) a variational argument.
    """
    def build():
        x, lam, par, parameters, system, clock = _power_limited_system(perturbations, timed)
        arguments = list(lam)
        states = STATES + COSTATES
        if clock is not None:
            arguments.append(clock[1])
            states = states + CLOCK_STATES
        elif timed:
            system = system + [(hy.make_vars('t'), dynamics.time_rate(x, hy.time))]
            arguments.append(par[TIME_COSTATE])
            states = states + ('t',)
        variational = _variational(system, arguments, perturbations)
        layout = Layout(states, parameters,
                        COSTATES + ((TIME_COSTATE,) if timed or clock is not None else ()))
        integrator = compile_cache.taylor_adaptive(
            variational, _seed_state(variational, len(states)), tol=tolerance,
            compact_mode=True, pars=[1.0] * len(parameters),
            **_edge_option(perturbations, parameters))
        return Compiled(integrator, layout, {})
    return _timed(('power_limited_variational', tolerance, perturbations, timed), build)


@functools.lru_cache(maxsize=None)
def power_limited_extremal(tolerance, perturbations=(), timed=False):
    """
    Integrator of the power-limited extremals with time and cost quadratures.

    State: x, lambda, t [TU], J1 = 1/2 integral a^2 dt [DU^2/TU^3]; function 'control':
    (x, lambda; par sigma; time K) -> (a_r, a_t, a_n) [DU/TU^2] of the thrust. Clocked: x,
    lambda, t, l_t, J1, and 'control' reads (x, lambda, t); with a thrust factor nu,
    J1 = 1/2 integral a^2/nu dt (the energy of the available power nu P) and the function
    'shadow': (x, t; time K) -> nu.
    """
    def build():
        x, lam, par, parameters, system, clock = _power_limited_system(perturbations, timed)
        cost = hy.make_vars('J1')
        dt_dk = dynamics.time_rate(x, hy.time)
        functions = {}
        if clock is None:
            t = hy.make_vars('t')
            accel = dynamics.power_limited_acceleration(x, lam, hy.time, par['sigma'])
            system = system + [(t, dt_dk),
                               (cost, 0.5 * sum(a ** 2 for a in accel) * dt_dk)]
            layout = Layout(STATES + COSTATES + ('t', 'J1'), parameters)
            variables = list(x) + list(lam)
        else:
            factor = thrust_factor(x, hy.time, perturbations, par, clock[0])
            unshadowed = dynamics.power_limited_acceleration(x, lam, hy.time, par['sigma'])
            accel = tuple(_scaled(a, factor) for a in unshadowed)
            system = system + [(cost, 0.5 * _scaled(sum(a ** 2 for a in unshadowed), factor)
                                * dt_dk)]
            layout = Layout(STATES + COSTATES + CLOCK_STATES + ('J1',), parameters)
            variables = list(x) + list(lam) + [clock[0]]
            if factor is not None:
                functions['shadow'] = compile_cache.cfunc([factor], vars=list(x) + [clock[0]])
        integrator = compile_cache.taylor_adaptive(
            system, [1.0] + [0.0] * (len(system) - 1), tol=tolerance, compact_mode=True,
            pars=[1.0] * len(parameters), **_edge_option(perturbations, parameters))
        functions['control'] = compile_cache.cfunc(list(accel), vars=variables)
        return Compiled(integrator, layout, functions)
    return _timed(('power_limited_extremal', tolerance, perturbations, timed), build)


def _end_function(hamiltonian, variables, K):
    """Compile (H, dH/d variables..., dH/dK, dt/dK) over variables + [K] (x first)."""
    x = variables[:6]
    outputs = ([hamiltonian] + [hy.diff(hamiltonian, v) for v in variables]
               + [hy.diff(hamiltonian, K), dynamics.time_rate(x, K)])
    return compile_cache.cfunc(outputs, vars=list(variables) + [K])


@functools.lru_cache(maxsize=None)
def power_limited_end(perturbations=(), timed=False):
    """
    Compiled (H, dH/dx, dH/dlambda, dH/dK, dt/dK) of the power-limited Hamiltonian.

    Over the variables (x, lambda, K) (clocked: (x, lambda, t, l_t, K)) and the parameters
    of `power_limited_parameters`: the terminal conditions of free end points
    (docs/method.md, section 9) read it.
    """
    def build():
        x, lam = dynamics.state_variables()
        K = hy.make_vars('K_end')
        clock = _clock(perturbations)
        hamiltonian, _ = power_limited_hamiltonian(x, lam, K, perturbations, timed, clock)
        return _end_function(hamiltonian, list(x) + list(lam) + list(clock or ()), K)
    return _timed(('power_limited_end', perturbations, timed), build)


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
    Set the initial longitude (or s), the full state and the parameters of an integrator.

    `pars` is the layout's whole parameter vector; heyoka sizes an integrator's parameters
    to the highest index its equations and events use, so the tail it does not use is cut.
    """
    integrator.time = k0
    integrator.state[:] = state
    integrator.pars[:] = pars[:len(integrator.pars)]
    return integrator


def function_pars(function, pars, count=None):
    """
    Parameter argument of a compiled function of a system with runtime parameters `pars`.

    A heyoka cfunc reads the first `nparams` runtime parameters of the system it was built
    from; they are given as a column, repeated for `count` evaluation points if given.
    """
    column = np.asarray(pars, dtype=float)[:function.nparams]
    return column if count is None else np.tile(column[:, None], (1, count))


CT_PARAMETERS = ('tau', 'sigma', 'thrust', 'exhaust_velocity', 'w0', 'w1', 'eps0', 'eps1',
                 'eps_s0', 'eps_s1', 'k_final')
"""Runtime parameters of the constant-thrust systems before the perturbations' (canonical):
tau the continuation parameter; sigma the power-limited costate scale; thrust T and exhaust
velocity c; the blend weight w = w0 + w1 tau (H = (1 - w) H1 + w H2); the smoothing width
eps = eps0 + eps1 tau; the regularisation eps_S = eps_s0 + eps_s1 eps^2; k_final = Kf."""


HOMOTOPIES = ('hamiltonian', 'petukhov_eq30')
"""OM-to-OT homotopies: the canonical equations of H = (1 - w) H1 + w H2 (default), or the
blended right-hand sides of Petukhov (2019) eq. 30 with the mass equations restored."""


def constant_thrust_parameters(perturbations=(), timed=False):
    """Runtime parameter names of a constant-thrust system, in order."""
    return (CT_PARAMETERS + _time_parameter(perturbations, timed)
            + forces.parameter_names(forces.by_names(perturbations)))


def constant_thrust_layout(regularised, perturbations=(), quadrature=False, timed=False):
    """
    Layout of a constant-thrust system.

    States x (6), m, lambda (6), l_m, then K when integrated in s (regularised), then the time
    t [TU] when `quadrature` or `timed`; the variational arguments are (lambda0, l_m0, tau),
    and l_t when timed (a fixed-time system). A clocked system ends with the states t, l_t
    (no quadrature), l_t(K0) a variational argument.
    """
    states = STATES + ('m',) + COSTATES + ('l_m',) + (('K',) if regularised else ())
    parameters = constant_thrust_parameters(perturbations, timed)
    if clocked(perturbations):
        return Layout(states + CLOCK_STATES, parameters,
                      () if quadrature else COSTATES + ('l_m', 'tau', TIME_COSTATE))
    if quadrature:
        return Layout(states + ('t',), parameters)
    if timed:
        return Layout(states + ('t',), parameters, COSTATES + ('l_m', 'tau', TIME_COSTATE))
    return Layout(states, parameters, COSTATES + ('l_m', 'tau'))


def _constant_thrust_system(throttle_form, regularised, homotopy, perturbations, timed=False):
    """
    Build the blended extremal system of the constant-thrust problems.

    throttle_form: 'full' (delta = 1: minimum time) or one of dynamics.SWITCH_SMOOTHINGS.
    regularised: integrate in s with dK/ds = sqrt(S^2 + eps_S) (K is then the last state),
    else in K. homotopy: one of HOMOTOPIES. timed: the Hamiltonian gains l_t dt/dK (only
    with the 'hamiltonian' homotopy). A clocked system (a force depending on time) appends
    (t, l_t) to the canonical pairs, after K; a thrust factor nu multiplies T and sigma.
    Returns (system, switching S, throttle delta, direction, K expression,
    dt/d(independent variable), the Hamiltonian H(delta(S)) or None for eq. 30, the thrust
    factor or None).
    """
    x, lam = dynamics.state_variables()
    m, l_m, placeholder = hy.make_vars('m', 'l_m', 'throttle_placeholder')
    K = hy.make_vars('K') if regularised else hy.time
    clock = _clock(perturbations)
    t = None if clock is None else clock[0]
    par = _parameter_map(constant_thrust_parameters(perturbations, timed))
    weight = par['w0'] + par['w1'] * par['tau']
    eps = par['eps0'] + par['eps1'] * par['tau']
    switching = dynamics.switching_function(x, m, lam, l_m, K, par['exhaust_velocity'])
    throttle = (hy.expression(1.0) if throttle_form == 'full'
                else dynamics.smoothed_throttle(switching, eps, throttle_form))
    drift = _drift(x, lam, K, perturbations, par, t)
    factor = thrust_factor(x, K, perturbations, par, t)
    value = None
    clock_pairs = []
    if homotopy == 'hamiltonian':
        h_om = dynamics.power_limited_hamiltonian(x, lam, K, _scaled(par['sigma'], factor))
        h_ot = dynamics.constant_thrust_hamiltonian(x, m, lam, l_m, K, placeholder,
                                                    _scaled(par['thrust'], factor),
                                                    par['exhaust_velocity'])
        hamiltonian = _with_drift((1.0 - weight) * h_om + weight * h_ot, drift)
        hamiltonian = _with_time_costate(hamiltonian, x, K, par, timed, clock)
        pairs = dynamics.canonical_equations(hamiltonian, list(x) + [m], list(lam) + [l_m])
        if clock is not None:
            clock_pairs = dynamics.canonical_equations(hamiltonian, clock[:1], clock[1:])
        value = hy.subs(hamiltonian, {'throttle_placeholder': throttle})
    elif clock is not None:
        raise ValueError('time-dependent forces need the hamiltonian homotopy')
    else:
        rates = dynamics.petukhov_blend_rates(x, m, lam, l_m, K, weight, placeholder,
                                              par['thrust'], par['exhaust_velocity'],
                                              par['sigma'])
        if drift is not None:
            # The drift does not involve the mass: add its canonical rates to x and lambda.
            drift_pairs = dynamics.canonical_equations(drift, x, lam)
            extra = [rhs for _, rhs in drift_pairs]
            rates = ([r + e for r, e in zip(rates[:6], extra[:6])] + [rates[6]]
                     + [r + e for r, e in zip(rates[7:13], extra[6:])] + [rates[13]])
        pairs = list(zip(list(x) + [m] + list(lam) + [l_m], rates))
    system = [(v, hy.subs(rhs, {'throttle_placeholder': throttle})) for v, rhs in pairs]
    clock_pairs = [(v, hy.subs(rhs, {'throttle_placeholder': throttle}))
                   for v, rhs in clock_pairs]
    dt = dynamics.time_rate(x, K)
    if regularised:
        stretch = hy.sqrt(switching ** 2 + par['eps_s0'] + par['eps_s1'] * eps ** 2)
        system = [(v, stretch * rhs) for v, rhs in system] + [(K, stretch)]
        clock_pairs = [(v, stretch * rhs) for v, rhs in clock_pairs]
        dt = dt * stretch
    direction = dynamics.thrust_direction(x, lam, K)
    return system + clock_pairs, switching, throttle, direction, K, dt, value, factor


def _events(regularised, K, perturbations=(), timed=False):
    k_final = hy.par[CT_PARAMETERS.index('k_final')]
    end = [hy.t_event(K - k_final, direction=hy.event_direction.positive)] if regularised else []
    return end + edge_events(perturbations, constant_thrust_parameters(perturbations, timed), K)


@functools.lru_cache(maxsize=None)
def constant_thrust_variational(tolerance, throttle_form, regularised, homotopy='hamiltonian',
                                perturbations=(), timed=False):
    """
    Integrate constant-thrust extremals with first-order variations wrt (lambda0, l_m0, tau).

    timed: the fixed-time system (t a state, l_t a parameter and a variational argument).
    Function 'rhs': the right-hand side of the states as a compiled function of the states
    (needed for the moving-end-point correction).
    """
    def build():
        layout = constant_thrust_layout(regularised, perturbations, timed=timed)
        system, _, _, _, K, dt, _, _ = _constant_thrust_system(throttle_form, regularised,
                                                               homotopy, perturbations, timed)
        if timed and not clocked(perturbations):
            system = system + [(hy.make_vars('t'), dt)]
        variables = [v for v, _ in system]
        arguments = [variables[layout.index(name)] if name in layout.states
                     else layout.par(name) for name in layout.arguments]
        variational = _variational(system, arguments, perturbations)
        integrator = compile_cache.taylor_adaptive(
            variational, _seed_state(variational, len(system)), tol=tolerance,
            compact_mode=True, t_events=_events(regularised, K, perturbations, timed))
        rhs = compile_cache.cfunc([r for _, r in system], vars=variables)
        return Compiled(integrator, layout, {'rhs': rhs})
    return _timed(('constant_thrust_variational', tolerance, throttle_form, regularised,
                   homotopy, perturbations, timed), build)


@functools.lru_cache(maxsize=None)
def constant_thrust_extremal(tolerance, throttle_form, regularised, homotopy='hamiltonian',
                             perturbations=(), timed=False):
    """
    Integrate constant-thrust extremals with the time quadrature t [TU] appended to the state.

    Function 'outputs': (S, delta, u_r, u_t, u_n) as a compiled function of the states
    (without t): switching function, throttle and thrust direction. Clocked: t is a state
    of the system (no quadrature), the outputs read every state, and a thrust factor nu
    (the shadow) is a sixth output.
    """
    def build():
        layout = constant_thrust_layout(regularised, perturbations, quadrature=True,
                                        timed=timed)
        system, switching, throttle, direction, K, dt, _, factor = _constant_thrust_system(
            throttle_form, regularised, homotopy, perturbations, timed)
        variables = [v for v, _ in system]
        if not clocked(perturbations):
            system = system + [(hy.make_vars('t'), dt)]
        integrator = compile_cache.taylor_adaptive(
            system, [1.0] + [0.0] * (len(system) - 1), tol=tolerance, compact_mode=True,
            t_events=_events(regularised, K, perturbations, timed))
        outputs = compile_cache.cfunc(
            [switching, throttle, *direction] + ([] if factor is None else [factor]),
            vars=variables)
        return Compiled(integrator, layout, {'outputs': outputs})
    return _timed(('constant_thrust_extremal', tolerance, throttle_form, regularised,
                   homotopy, perturbations, timed), build)


@functools.lru_cache(maxsize=None)
def constant_thrust_end(throttle_form, perturbations=(), timed=False):
    """
    Compiled (H, dH/d(x, m, lambda, l_m), dH/dK, dt/dK) of the blended Hamiltonian H(delta(S)).

    Over the variables (x, m, lambda, l_m, K) (clocked: (x, m, lambda, l_m, t, l_t, K)) and
    the parameters of `constant_thrust_parameters`: the terminal conditions of free end
    points read it.
    """
    def build():
        system, _, _, _, K, _, hamiltonian, _ = _constant_thrust_system(
            throttle_form, True, 'hamiltonian', perturbations, timed)
        variables = [v for v, _ in system]
        return _end_function(hamiltonian, variables[:14] + variables[15:], K)
    return _timed(('constant_thrust_end', throttle_form, perturbations, timed), build)
