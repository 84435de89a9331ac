"""
End conditions past the paper's: free final longitude, free angular range, fixed flight time.

Petukhov (2019) fixes the range K_f = K0 + 2 pi N and L_K(K_f) = 0, and leaves the flight
time free, whose optimality then holds by itself (the time costate is zero). The variants,
derived in docs/method.md, section 9 (H is the problem's Hamiltonian in K, with its cost):

- final_longitude free: L_K(K_f) is free; its transversality condition is l_LK(K_f) = 0.
- angular_range free, final_longitude fixed: K_f is an unknown, the arrival true longitude
  K_f + L_K(K_f) = L0 + 2 pi N is kept, and the transversality condition of K_f is
  H(K_f) + l_LK(K_f) = 0.
- angular_range free, final_longitude free: K_f is an unknown, l_LK(K_f) = 0, H(K_f) = 0.
- time_of_flight_days given: the time costate l_t is an unknown (a constant: the time appears
  in no equation), every Hamiltonian gains l_t dt/dK, and t(K_f) = T.
- a force that depends on time (`forces`: the Sun, the Moon, the shadow): t and l_t are
  states, l_t' = -dH/dt, the unknown is l_t(K0); with a free flight time its transversality
  condition l_t(K_f) = 0 is a row, with a fixed one t(K_f) = T as above
  (docs/method.md#time-as-a-state).

A variant is solved from the paper's solution over the guessed range (where K_f = K0 + 2 pi N
and l_t = 0 solve it) by one more continuation stage on the residual homotopy
R(z) - (1 - tau) R(z_start) = 0, which holds at z_start for tau = 0 and is the variant's
R(z) = 0 at tau = 1.
"""

import dataclasses
import math

import numpy as np

from . import continuation, forces, integrators

TIME_COSTATE = integrators.TIME_COSTATE
K_FINAL = 'k_final'
"""Name of the final auxiliary longitude K_f [rad] among the unknowns of a free range."""
HAMILTONIAN_ROW = 'H'
"""Name of the transversality condition of K_f among the terminal conditions."""


class EndConditions:
    """
    The end conditions of a spec, and the terminal residual they impose.

    :param spec: the TransferSpec (final_longitude, angular_range, time_of_flight_days).
    :param geometry: its `power_limited.Geometry` (x0, xf, K0 and the guessed K_f).
    :param costate_names: names of the shooting costates (free ones) of the problem.
    """

    def __init__(self, spec, geometry, costate_names):
        self.free_longitude = spec.final_longitude == 'free'
        self.free_range = spec.angular_range == 'free'
        self.timed = spec.time_of_flight_days is not None
        self.clocked = integrators.clocked(geometry.perturbations)
        self.time_costate = self.timed or self.clocked  # l_t is an unknown
        self.time_of_flight = (spec.time_of_flight_days * 86400.0 / spec.units.time_s
                               if self.timed else None)
        # The row t(K_f) = T relative to the requested time: t(K_f) is known to a few 1e-13
        # of itself at an integrator tolerance of 1e-14 (the GTO transfer in 80 days: noise
        # of 5e-10 TU), above the residual tolerance in absolute terms.
        self.time_scale = 1.0 / self.time_of_flight if self.timed else None
        self.geometry = geometry
        self.arrival_longitude = geometry.kf  # L0 + 2 pi N: K0 = L0 and L_K(K0) = 0
        self.unknowns = (tuple(costate_names) + ((K_FINAL,) if self.free_range else ())
                         + ((TIME_COSTATE,) if self.time_costate else ()))
        self.elements = [integrators.STATES[i] for i in geometry.free if i < 5]
        self.in_plane = 5 not in geometry.free  # coplanar: L_K stays 0, no L_K row
        self.rows = tuple(self._rows(costate_names))

    def _rows(self, costate_names):
        rows = list(self.elements)
        if not self.in_plane:
            rows.append('l_LK' if self.free_longitude else 'L' if self.free_range else 'LK')
        if 'l_m' in costate_names:
            rows.append('l_m')
        if self.free_range:
            rows.append(HAMILTONIAN_ROW)
        if self.timed:
            rows.append('t')
        elif self.clocked:
            rows.append(TIME_COSTATE)  # free flight time: l_t(K_f) = 0
        return rows

    def split(self, z):
        """Return (free costates, K_f [rad], l_t) from the unknowns z."""
        z = np.asarray(z, dtype=float)
        n = len(self.unknowns) - self.free_range - self.time_costate
        k_final = z[n] if self.free_range else self.geometry.kf
        l_t = z[-1] if self.time_costate else 0.0
        return z[:n], float(k_final), float(l_t)

    def join(self, costates, k_final, l_t):
        """Return the unknowns z from free costates, K_f and l_t."""
        return np.concatenate([costates, [k_final] if self.free_range else [],
                               [l_t] if self.time_costate else []])

    def values(self, end):
        """
        Terminal residual R from an `EndState`, with each row's gradient.

        :return: (R, [(d row / d final state, explicit d row / dK_f)]), rows in the order of
            `rows`.
        """
        names = end.layout.states
        index = {name: i for i, name in enumerate(names)}
        target = dict(zip(integrators.STATES, self.geometry.xf))
        rows, gradients = [], []
        for row in self.rows:
            gradient = np.zeros(len(names))
            explicit = 0.0  # d row / d K_f at fixed final state
            if row in self.elements:
                value = end.final[index[row]] - target[row]
                gradient[index[row]] = 1.0
            elif row == 'L':  # the arrival true longitude K_f + L_K(K_f)
                value = end.k_final + end.final[index['LK']] - self.arrival_longitude
                gradient[index['LK']] = 1.0
                explicit = 1.0
            elif row == HAMILTONIAN_ROW:
                value = end.hamiltonian
                gradient[[index[name] for name in end.gradient_names]] = (
                    end.hamiltonian_gradient)
                explicit = end.hamiltonian_k
                if not self.free_longitude and not self.in_plane:
                    value += end.final[index['l_LK']]
                    gradient[index['l_LK']] += 1.0
            elif row == 't':
                value = (end.final[index['t']] - self.time_of_flight) * self.time_scale
                gradient[index['t']] = self.time_scale
            else:  # LK (fixed range), l_LK, l_m, l_t (clocked, free time): zero at the end
                value = end.final[index[row]]
                gradient[index[row]] = 1.0
            rows.append(value)
            gradients.append((gradient, explicit))
        return np.array(rows), gradients

    def cost(self, end):
        """
        Return the cost of the transfer at an `EndState` (canonical): -m(K_f), or J1.

        The mass stands for the flight time of a minimum-time transfer (at full thrust
        m = 1 - T t / c); the search over revolutions (`revolution_search`) compares costs.
        """
        names = end.layout.states
        if 'm' in names:
            return -float(end.final[names.index('m')])
        return float(end.final[names.index('J1')])

    def residual(self, end):
        """
        Terminal residual R and its Jacobian dR/dz from an `EndState` with sensitivities.

        :return: (R, dR/dz): rows in the order of `rows`, columns of `unknowns`.
        """
        rows, gradients = self.values(end)
        jacobian = np.empty((len(rows), len(self.unknowns)))
        columns = [end.layout.arguments.index(name) for name in self.unknowns
                   if name != K_FINAL]
        sensitivities = end.sensitivities[:, columns]
        for r, (gradient, explicit) in enumerate(gradients):
            row = gradient @ sensitivities
            if self.free_range:
                row = np.insert(row, self.unknowns.index(K_FINAL),
                                gradient @ end.k_rates + explicit)
            jacobian[r] = row
        if self.free_range and self.timed and not self.clocked:
            # H holds the parameter l_t in l_t dt/dK: its explicit l_t derivative
            h_row = self.rows.index(HAMILTONIAN_ROW)
            jacobian[h_row, self.unknowns.index(TIME_COSTATE)] += end.time_rate
        return rows, jacobian


class EndState:
    """
    What a shooting function knows at K_f for the end conditions (canonical units).

    :ivar layout: the `integrators.Layout` of the variational system.
    :ivar final: the state at K_f (layout.states).
    :ivar sensitivities: d final / d arguments at fixed K_f (layout.arguments columns), or
        None for a residual alone.
    :ivar k_rates: d final / dK at K_f (None for a residual alone).
    :ivar k_final: K_f [rad].
    :ivar hamiltonian: H at K_f; hamiltonian_gradient: dH / d the states `gradient_names`
        (the first states, and t, l_t of a clocked system); hamiltonian_k: the explicit dH/dK.
    """

    def __init__(self, layout, final, sensitivities, k_rates, k_final, end_values,
                 gradient_names=None):
        self.layout = layout
        self.final = final
        self.sensitivities = sensitivities
        self.k_rates = k_rates
        self.k_final = k_final
        count = len(end_values) - 3
        self.hamiltonian = float(end_values[0])
        self.hamiltonian_gradient = np.asarray(end_values[1:1 + count])
        self.gradient_names = (layout.states[:count] if gradient_names is None
                               else tuple(gradient_names))
        self.hamiltonian_k = float(end_values[1 + count])
        self.time_rate = float(end_values[2 + count])


class ResidualHomotopy:
    """
    The continuation system R(z) - (1 - tau) R(z_start) of a free-end stage.

    :param shoot: callable z -> (R, dR/dz), raising integrators.IntegrationError on failure.
    :param residual_only: callable z -> R (cheaper), same failures.
    :param z_start: the start (a solution of the paper's problem, extended).
    :param final: True for a Newton polish on R(z) = 0 alone (no tau).
    :param jacobian: dR/dz known near z_start (the end of an earlier stage of a neighbouring
        problem): R(z_start) is then propagated without variational equations, and `carried`
        is the start of `continuation.continue_to_one` (dR/dz, df/dtau = R(z_start)).

    The propagation that gives R(z_start) also serves the first evaluation when it is at
    z_start (a continuation's start; with a carried Jacobian the first residual-only one):
    no propagation is made twice, so a stage on this system counts no set-up propagation.
    """

    def __init__(self, shoot, residual_only, z_start, final=False, jacobian=None):
        self.shoot = shoot
        self.residual_only = residual_only
        self.size = len(z_start)
        self.first = self.carried = None
        if final:
            self.start = np.zeros(self.size)
        elif jacobian is None:
            self.first = (np.array(z_start, dtype=float), *shoot(z_start))
            self.start = self.first[1]
        else:
            self.z_start = np.array(z_start, dtype=float)
            self.start = residual_only(self.z_start)
            self.carried = (np.array(jacobian, dtype=float), self.start.copy())

    def __call__(self, z, tau):
        first, self.first = self.first, None
        try:
            value, jacobian = (first[1:] if first is not None and np.array_equal(first[0], z)
                               else self.shoot(z))
        except integrators.IntegrationError:
            nan = np.full(self.size, np.nan)
            return nan, np.full((self.size, self.size), np.nan), nan
        return value - (1.0 - tau) * self.start, jacobian, self.start.copy()

    def residual(self, z, tau):
        if self.carried is not None and np.array_equal(z, self.z_start):
            return tau * self.start  # R(z_start) - (1 - tau) R(z_start), propagated once
        try:
            return self.residual_only(z) - (1.0 - tau) * self.start
        except integrators.IntegrationError:
            return np.full(self.size, np.nan)


STAGE = 'end_conditions'
"""Label of the continuation stage that frees the end."""
SHADOW_ALONE_STAGE = 'end_conditions_shadow'
"""Label of the end conditions' stage with the shadow alone, when the whole sky at once
stalled (`shadow_first`)."""
SHADOW_START_SMOOTHING = 8.0
"""Eclipse smoothing at which the shadow enters (the end conditions' stage): a half-width of
8 apparent solar radii (about 4 deg, some 15 minutes of a GEO orbit) of the shadow's edge."""
SHADOW_SHARPENING = 4.0
"""Ratio of the eclipse smoothings of consecutive stages, down to solver.eclipse_smoothing."""


def shadow_smoothings(spec):
    """Eclipse smoothings of the stages that bring the shadow in and sharpen it, or ()."""
    if not forces.thrust_factors(forces.active(spec)):
        return ()
    final = spec.solver['eclipse_smoothing']
    values = [max(SHADOW_START_SMOOTHING, final)]
    while values[-1] > final * (1.0 + 1e-9):
        values.append(max(values[-1] / SHADOW_SHARPENING, final))
    return tuple(values)


def _smoothed(factory, smoothing):
    """Return the factory of the shooting function at another eclipse smoothing."""
    return lambda spec: factory(spec.with_solver(eclipse_smoothing=smoothing))


def clocked(spec):
    """Tell whether a spec has a force that depends on time (t and l_t are then states)."""
    return forces.time_dependent(forces.active(spec))


def paper(spec):
    """Tell whether a spec's end is Petukhov's and its forces independent of time."""
    return spec.paper_end_conditions and not clocked(spec)


def extra_count(spec):
    """
    Unknowns past the costates of a spec's end conditions.

    K_f (a free range), l_t (a fixed time, or a force that depends on time).
    """
    return (int(spec.angular_range == 'free')
            + int(spec.time_of_flight_days is not None or clocked(spec)))


def free_end_stage(run, factory, start):
    """
    Continue from the paper's solution to the spec's end conditions, then polish.

    :param run: the `solver.Run` (its `search_revolutions` is the search over revolution
        counts, a globalisation above the problems that this module does not import).
    :param factory: callable spec -> shooting function with `conditions`, `system` and
        `smooth_in_range` (whether the search can walk its range).
    :param start: the free costates of the paper's solution (K_f = K0 + 2 pi N, l_t = 0).
    :return: (ContinuationResult, the last shooting function, free costates).

    With a free range and a free final longitude the stage is the search over revolution
    counts when the shooting function is smooth in K_f (power-limited, minimum time); else
    (fuel-optimal at a fixed time) the local stage, which ends on the stationary point
    nearest the guess. With the shadow the stage runs at a broad eclipse smoothing, and
    stages of the same residual homotopy sharpen it to solver.eclipse_smoothing
    (docs/method.md#bringing-the-sky-in); when that stage stalls with the Sun or the Moon
    as well, the shadow is brought in alone first (`shadow_first`).
    """
    smoothings = shadow_smoothings(run.spec)
    problem = run.problem(_smoothed(factory, smoothings[0]) if smoothings else factory)
    conditions = problem.conditions
    z0 = conditions.join(start, conditions.geometry.kf, 0.0)
    if conditions.free_range and conditions.free_longitude and problem.smooth_in_range:
        result = run.search_revolutions(problem, z0)
    else:
        try:
            system = problem.system(z0)
        except integrators.IntegrationError as error:
            return start_failed(run, z0, error, STAGE), problem, start
        result = run.continue_stage(STAGE, problem, system, z0, run.stage_end_tolerance())
        if result.status == 'stalled' and smoothings and run.spec.third_body:
            result = shadow_first(run, factory, problem, smoothings[0], z0)
    for smoothing in smoothings[1:]:
        if not result.converged:
            break
        problem = run.problem(_smoothed(factory, smoothing))
        try:
            system = problem.system(result.z)
        except integrators.IntegrationError as error:
            return (start_failed(run, result.z, error, 'sharpen_eclipses'), problem,
                    conditions.split(result.z)[0])
        result = run.continue_stage('sharpen_eclipses', problem, system, result.z,
                                    run.stage_end_tolerance())
    if result.converged and run.polish:
        problem = run.problem(factory, coarse=False)
        result = run.continue_stage('polish', problem, problem.system(result.z, final=True),
                                    result.z, None, start=continuation.polish_start(result))
    if result.converged and conditions.free_range:
        result = check_range_minimum(run, conditions, result)
    return result, problem, conditions.split(result.z)[0]


def shadow_first(run, factory, problem, smoothing, z0):
    """
    Bring the shadow in alone, then the Sun and the Moon: the stage's second route.

    Taken when the residual homotopy that brings the whole sky in at once from z0 stalls (a
    fold of its path: case F at the 2027 March equinox, docs/validation.md, "The seed cases
    under the whole sky"). The same homotopy from z0 with the thrust factor alone (a spec
    without `third_body`; t and l_t are states all the same, so the unknowns are the same),
    then from its solution with every force (docs/method.md#bringing-the-sky-in).

    :param problem: the shooting function of the whole sky at the eclipse smoothing
        `smoothing` of the stage.
    :return: the ContinuationResult of the whole sky, or of the first stage that failed.
    """
    tolerance = run.stage_end_tolerance()
    alone = run.problem(_smoothed(
        lambda spec: factory(dataclasses.replace(spec, third_body=())), smoothing))
    try:
        system = alone.system(z0)
    except integrators.IntegrationError as error:
        return start_failed(run, z0, error, SHADOW_ALONE_STAGE)
    result = run.continue_stage(SHADOW_ALONE_STAGE, alone, system, z0, tolerance)
    if not result.converged:
        return result
    try:
        system = problem.system(result.z)
    except integrators.IntegrationError as error:
        return start_failed(run, result.z, error, STAGE)
    return run.continue_stage(STAGE, problem, system, result.z, tolerance)


def start_failed(run, z0, error, label):
    """
    Return the result of a stage whose first propagation failed (or was interrupted).

    :param label: the stage (a stop there is reported as before its first step,
        `solver.Run.stopped_in`).
    """
    status = run.interrupt.reason or 'start_failed'
    run.stopped_in(label, status)
    return continuation.ContinuationResult.failed(z0, status,
                                                  f'{status} before the first step ({error})')


def range_curvature(conditions, jacobian):
    """
    Return the derivative of the K_f row along the solutions of the other rows, dH~/dK_f.

    With the other conditions held (their rows solved for the other unknowns), the cost c
    of the transfer as a function of K_f has c'(K_f) = -H~(K_f) times a positive constant,
    H~ the K_f row (H, plus l_LK for a fixed arrival longitude): a minimum of the cost needs
    this derivative < 0 (checked by a scan of fixed ranges in test/test_end_conditions.py;
    the constant in test/test_revolution_search.py).
    """
    i = conditions.rows.index(HAMILTONIAN_ROW)
    j = conditions.unknowns.index(K_FINAL)
    rows = [r for r in range(len(conditions.rows)) if r != i]
    columns = [c for c in range(len(conditions.unknowns)) if c != j]
    along = np.linalg.solve(jacobian[np.ix_(rows, columns)], jacobian[rows, j])
    return float(jacobian[i, j] - jacobian[i, columns] @ along)


def check_range_minimum(run, conditions, result):
    """Refuse a free range whose K_f maximises the cost along the range (a wrong extremal)."""
    curvature = range_curvature(conditions, result.jacobian)
    run.stats['range_curvature'] = curvature
    if curvature < 0.0:
        return result
    flown = revolutions(conditions.geometry, conditions.split(result.z)[1])
    return dataclasses.replace(result, converged=False, status='not_minimal', message=(
        f'the extremal found at {flown:.6g} revolutions is a maximum of the cost along the '
        f'angular range (dH/dK_f = {curvature:.3g} > 0): neighbouring revolution counts do '
        'better; start from another revolutions guess'))


def revolutions(geometry, k_final):
    """Angular range flown [revolutions] from K0 to K_f."""
    return (k_final - geometry.k0) / (2.0 * math.pi)
