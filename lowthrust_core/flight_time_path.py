"""
The continuation in the flight time: fixed-time fuel-optimal transfers from the fastest one.

A fuel-optimal transfer at a fixed flight time T with a free range and a free final longitude
is reached from the minimum-time transfer over free revolutions (docs/method.md, "The path
in the flight time"):

1. at T = T_min the fuel-optimal transfer is the minimum-time one (thrust on throughout);
   its costates, scaled by the alpha* of `start_from_minimum_time`, with the time costate
   l_t = (1 - alpha*) T/c, solve the fuel-optimal conditions there, and their switching
   function S touches zero once;
2. T then moves from T_min to the requested time (`TimeAndRange`), the range in proportion
   and the longitude free: coast arcs open one by one where S goes negative, each from a
   known solution (the trough of the cost along the range that the minimum-time transfer
   sits in soon stops being the cheapest, and then folds: the range is not left free);
3. the revolutions are searched at the requested time (`solver.Run.search_revolutions`).

The problems reach this module through `solver.Run.follow_flight_time` (it sits above them,
docs/architecture.md, "Layers").
"""

import dataclasses

import numpy as np

from . import end_conditions, integrators

STAGE = 'flight_time'
"""Label of the continuation in the flight time among the solve's stages."""
SAMPLES_PER_REVOLUTION = 256
"""Samples of the minimum-time extremal's switching function per revolution (its minimum
sets alpha*; the continuation corrects what a sample misses)."""
FIRST_STEP_DAYS = 0.25
"""First step of the continuation in the flight time [days]: the first coast arc opens at
the touch point of S as soon as T leaves T_min."""


class TimeAndRange:
    """
    The fixed-range rows of a fixed-time, free-range shooting function, T and K_f moved by tau.

    f(c, tau) = R~(c, K(tau); T(tau)) - (1 - tau) R~(c_start, K_a; T_a), with
    T(tau) = T_a + tau (T_b - T_a), the range in proportion, K(tau) - K0 = (K_a - K0)
    T(tau)/T_a, R~ the terminal residual without its H row and c the unknowns without K_f:
    zero at c_start for tau = 0. Only the time row, (t(K_f) - T) s with s the conditions'
    constant `time_scale`, depends on T explicitly, so
    df/dtau = dR~/dK_f dK/dtau - (T_b - T_a) s e_t + R~(c_start; T_a).

    :param problem: a fixed-time, free-range shooting function (`shoot`,
        `terminal_residual`, `conditions` with `time_of_flight`).
    :param z_start: its unknowns at the start (K_f = K_a among them).
    :param t_a: flight time at tau = 0 (canonical).
    :param t_b: flight time at tau = 1 (canonical).
    :param detail: dict updated with `time_of_flight_days` and `revolutions` at every
        evaluation (the solve's progress detail, `solver.Run.progress_detail`), or None.
    :param days: canonical time unit in days.
    """

    def __init__(self, problem, z_start, t_a, t_b, detail=None, days=1.0):
        conditions = problem.conditions
        self.problem, self.conditions = problem, conditions
        self.t_a, self.t_b = float(t_a), float(t_b)
        self.detail, self.days = detail, days
        self.rows = [i for i, row in enumerate(conditions.rows)
                     if row != end_conditions.HAMILTONIAN_ROW]
        self.column = conditions.unknowns.index(end_conditions.K_FINAL)
        self.k0 = conditions.geometry.k0
        self.k_a = float(z_start[self.column])
        self.start = np.delete(np.asarray(z_start, dtype=float), self.column)
        self.size = len(self.start)
        time_row = self.rows.index(conditions.rows.index('t'))
        self.at(0.0)
        self.offset = problem.terminal_residual(np.asarray(z_start, dtype=float))[self.rows]
        self.explicit = -self.offset
        self.explicit[time_row] += (self.t_b - self.t_a) * conditions.time_scale
        self.k_rate = (self.k_a - self.k0) * (self.t_b - self.t_a) / self.t_a

    def k_final(self, tau):
        """Return the range K_f [rad] at tau."""
        return self.k0 + (self.k_a - self.k0) * (1.0 + tau * (self.t_b / self.t_a - 1.0))

    def at(self, tau):
        """Set the flight time of the conditions to T(tau); return it (canonical)."""
        time = self.t_a + tau * (self.t_b - self.t_a)
        self.conditions.time_of_flight = time
        if self.detail is not None:
            self.detail['time_of_flight_days'] = time * self.days
            self.detail['revolutions'] = end_conditions.revolutions(self.conditions.geometry,
                                                                    self.k_final(tau))
        return time

    def unknowns(self, c, tau):
        """Return the free-range unknowns z of the reduced unknowns c at tau."""
        return np.insert(c, self.column, self.k_final(tau))

    def __call__(self, c, tau):
        # f is that of the propagation without variations, as in `residual`: the two differ
        # by about the corrector's tolerance on a long transfer, and a Newton iteration that
        # mixes them stalls there (docs/method.md, section 9, the walk's remark).
        self.at(tau)
        try:
            z = self.unknowns(c, tau)
            jacobian = self.problem.shoot(z)[1][self.rows]
            value = self.problem.terminal_residual(z)[self.rows]
        except integrators.IntegrationError:
            nan = np.full(self.size, np.nan)
            return nan, np.full((self.size, self.size), np.nan), nan
        return (value - (1.0 - tau) * self.offset, np.delete(jacobian, self.column, axis=1),
                jacobian[:, self.column] * self.k_rate - self.explicit)

    def residual(self, c, tau):
        self.at(tau)
        try:
            value = self.problem.terminal_residual(self.unknowns(c, tau))[self.rows]
        except integrators.IntegrationError:
            return np.full(self.size, np.nan)
        return value - (1.0 - tau) * self.offset


def start_from_minimum_time(costates, switching, exhaust_velocity, thrust):
    """
    Return the fuel-optimal unknowns at T = T_min from the minimum-time extremal.

    On full thrust the canonical equations of (lambda, l_m) are linear and homogeneous once
    p_m = l_m + 1 and l_t are combined into p_m - l_t c/T, so (lambda, l_m) = alpha
    (lambda*, l_m*) with l_t = (1 - alpha) T/c is, for every alpha > 0, the same extremal
    with the fuel-optimal terminal conditions (l_m(K_f) = 0, H(K_f) = 0, t(K_f) = T_min).
    Its switching function is S = alpha S* - (1 - alpha)/c; full thrust is optimal while
    S >= 0, and the branch of the fixed-time family that leaves T_min starts at the
    smallest such alpha, alpha* = 1/(1 + c min S*), where S touches zero
    (docs/method.md, "The path in the flight time").

    :param costates: the seven costates (lambda, l_m) of the minimum-time transfer.
    :param switching: its switching function S* sampled along the transfer.
    :param exhaust_velocity: c (canonical).
    :param thrust: T (canonical).
    :return: (costates, l_t, alpha*).
    """
    lowest = float(np.min(switching))
    alpha = 1.0 / (1.0 + exhaust_velocity * lowest)
    l_t = (1.0 - alpha) * thrust / exhaust_velocity
    return alpha * np.asarray(costates, dtype=float), l_t, alpha


def follow(run, problem, z_start, t_a, t_b):
    """
    Continue a fixed-time, free-range shooting function from T = t_a to t_b (canonical).

    The range moves in proportion to the time (`TimeAndRange`); the revolutions are then
    searched at t_b (`solver.Run.search_revolutions`).

    :param run: the `solver.Run` (stages, budget, progress).
    :param problem: the fixed-time shooting function (coarse: continuation).
    :param z_start: its unknowns at t_a (a solution there, or near one: the offset of the
        homotopy takes up what is missing).
    :return: the ContinuationResult at t_b (its conditions left at the time reached), in the
        free-range unknowns.
    """
    days = run.spec.units.time_s / 86400.0
    try:
        system = TimeAndRange(problem, z_start, t_a, t_b, run.progress_detail, days)
    except integrators.IntegrationError as error:
        return end_conditions.start_failed(run, z_start, error, STAGE)
    step = min(1.0, FIRST_STEP_DAYS / max(abs(t_b - t_a) * days, 1e-12))
    result = run.continue_stage(STAGE, problem, system, system.start,
                                run.stage_end_tolerance(), set_up=1,
                                initial_step=max(step, run.spec.solver['min_step']))
    system.at(result.tau)
    result = dataclasses.replace(result, z=system.unknowns(result.z, result.tau))
    if not result.converged:
        return result
    return run.search_revolutions(problem, result.z)


def follow_from(run, problem, start):
    """
    Continue a fixed-time, free-range problem to its requested flight time (module doc).

    :param run: the `solver.Run`.
    :param problem: the fixed-time, free-range, free-longitude shooting function (coarse),
        its conditions at the requested flight time.
    :param start: the converged minimum-time Solution over free revolutions, or the
        unknowns of a neighbouring solution of the same problem at another flight time (a
        sweep's warm start), whose flight time is read from one propagation.
    :return: the ContinuationResult at the requested flight time.
    """
    target = problem.conditions.time_of_flight
    if isinstance(start, np.ndarray):
        try:
            end = problem.terminal_state(start)
        except integrators.IntegrationError as error:
            return end_conditions.start_failed(run, start, error, STAGE)
        t_a = float(end.final[end.layout.states.index('t')])
        return follow(run, problem, start, t_a, target)
    trajectory = start.trajectory
    geometry = trajectory.geometry
    count = int(SAMPLES_PER_REVOLUTION * (geometry.kf - geometry.k0) / (2.0 * np.pi)) + 2
    samples = trajectory.sample(np.linspace(geometry.k0, geometry.kf, count))
    t_min = float(samples['t'][-1])
    pars = problem.pars
    costates, l_t, alpha = start_from_minimum_time(
        start.costates, samples['switching'], pars['exhaust_velocity'], pars['thrust'])
    run.stats['flight_time_start'] = {'alpha': alpha, 'time_costate': l_t}
    z_start = problem.conditions.join(costates[problem.free], geometry.kf, l_t)
    return follow(run, problem, z_start, t_min, target)
