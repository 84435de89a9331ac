"""
The search over revolution counts: a free angular range with a free final longitude.

With both free, the cost c(K_f) of the best transfer over the range K0..K_f has
c'(K_f) = -H~(K_f) (times the costate scale sigma for the power-limited problem), H~ the K_f
row of the end conditions (`end_conditions.range_curvature`),
and c ripples with a period of about one revolution (Petukhov 2019, Fig. 1, measured in
docs/validation.md, "The minimum-time family of case A"): the necessary conditions hold at
every crest and trough, and a local continuation lands on whichever is nearest its start.
So the search (docs/method.md, section 9):

1. frees the final longitude at the guessed range (a residual homotopy on the rows of a
   fixed range);
2. walks the family of fixed ranges with a free longitude (`RangeWalk`), in steps of
   STEP_REVOLUTIONS, each way from the guess; where H~ changes from positive to negative
   with increasing K_f there is a trough, solved on the free-range conditions from the end
   of the step nearer it;
3. goes on each way while the cost keeps improving, and stops WINDOW_REVOLUTIONS past the
   lowest point seen that way (or where the family ends: a step that fails, a range below
   one step or above limits.MAX_REVOLUTIONS);
4. returns the lowest trough.
The answer is the best minimum within WINDOW_REVOLUTIONS of a descent from the guess: the
global one when the ripple rides on a trend with one minimum, as in Fig. 1.
"""

import dataclasses
import math

import numpy as np

from . import continuation, end_conditions, integrators, limits

STAGE = 'revolution_search'
"""Label of the search in the solve's stages."""
STEP_REVOLUTIONS = 0.25
"""Step of the walk along the range [revolutions]: four points per period of the ripple."""
TROUGH_BRACKET_REVOLUTIONS = STEP_REVOLUTIONS / 16.0
"""Width to which a step that holds a trough is bisected before it is solved [revolutions]."""
WINDOW_REVOLUTIONS = 1.5
"""How far each way the walk goes past the lowest cost it has seen [revolutions]: more than
one period of the ripple, so the next trough is seen before the walk stops."""


class RangeWalk:
    """
    The fixed-range rows of a free-range shooting function, with K_f moved by tau.

    f(c, tau) = R~(c, K(tau)) - (1 - tau) R~(c_start, K_a), with K(tau) = K_a + tau
    (K_b - K_a), R~ the terminal residual without its H row and c the unknowns without K_f.
    The offset is zero unless `homotopy` (a start that does not solve these rows).

    :param problem: a free-range shooting function (`shoot`, `terminal_residual`,
        `conditions`).
    :param z_start: its unknowns at the start (K_f = K_a among them).
    :param k_b: the range reached at tau = 1 [rad].
    """

    def __init__(self, problem, z_start, k_b, homotopy=False):
        conditions = problem.conditions
        self.problem = problem
        self.rows = [i for i, row in enumerate(conditions.rows)
                     if row != end_conditions.HAMILTONIAN_ROW]
        self.column = conditions.unknowns.index(end_conditions.K_FINAL)
        self.k_a, self.k_b = float(z_start[self.column]), float(k_b)
        self.start = np.delete(np.asarray(z_start, dtype=float), self.column)
        self.size = len(self.start)
        self.offset = (problem.terminal_residual(z_start)[self.rows] if homotopy
                       else np.zeros(self.size))
        self.k_rate = None
        """dR~/dK_f at the last evaluation with variations (None before the first)."""
        self.last = None
        """(z, EndState) of the last propagation without variations: the point's H~ and cost
        at the end of a walk are read from it, not propagated again."""

    def end_state(self, z):
        """Return the EndState of the last propagation if it was at z, else None."""
        if self.last is not None and np.array_equal(self.last[0], z):
            return self.last[1]
        return None

    def _terminal_rows(self, z):
        """Fixed-range rows of R at z, from the propagation without variations."""
        end = self.problem.terminal_state(z)
        self.last = (z, end)
        return self.problem.conditions.values(end)[0][self.rows]

    def unknowns(self, c, tau):
        """Return the free-range unknowns z of the reduced unknowns c at tau."""
        return np.insert(c, self.column, self.k_a + tau * (self.k_b - self.k_a))

    def __call__(self, c, tau):
        # f is always that of the propagation without variations, as in `residual`: at 77
        # revolutions the two propagations differ by 1e-7, the corrector's tolerance, and a
        # walk must start where the last one ended (docs/method.md, section 9).
        try:
            z = self.unknowns(c, tau)
            jacobian = self.problem.shoot(z)[1]
            value = self._terminal_rows(z)
        except integrators.IntegrationError:
            nan = np.full(self.size, np.nan)
            return nan, np.full((self.size, self.size), np.nan), nan
        rows = jacobian[self.rows]
        self.k_rate = rows[:, self.column]
        return (value - (1.0 - tau) * self.offset,
                np.delete(rows, self.column, axis=1),
                self.k_rate * (self.k_b - self.k_a) + self.offset)

    def residual(self, c, tau):
        try:
            value = self._terminal_rows(self.unknowns(c, tau))
        except integrators.IntegrationError:
            return np.full(self.size, np.nan)
        return value - (1.0 - tau) * self.offset


@dataclasses.dataclass
class Point:
    """A solution of the fixed-range rows: unknowns z (K_f among them), H~ and cost there."""

    z: np.ndarray
    k_final: float
    h: float
    cost: float
    result: continuation.ContinuationResult = None
    """For a trough: the free-range stage that solved it (its Jacobian)."""
    jacobian: np.ndarray = None
    """For a point of the walk: df/dc of the fixed-range rows, valid near it."""
    k_rate: np.ndarray = None
    """For a point of the walk: dR~/dK_f, valid near it."""

    def start(self, k_final):
        """Start (df/dc, df/dtau) of a walk from here to k_final [rad], or None."""
        if self.jacobian is None or self.k_rate is None:
            return None
        return self.jacobian, self.k_rate * (k_final - self.k_final)


class _Stop(Exception):
    """The search ends here: its result (cancelled, out of time, or no start)."""

    def __init__(self, result):
        super().__init__(result.message)
        self.result = result


class _Search:
    """State of one search: the run, the shooting function, what the walk has seen."""

    def __init__(self, run, problem):
        self.run = run
        self.problem = problem
        self.conditions = problem.conditions
        self.h_row = self.conditions.rows.index(end_conditions.HAMILTONIAN_ROW)
        geometry = self.conditions.geometry
        self.k_limits = (geometry.k0 + 2.0 * math.pi * STEP_REVOLUTIONS,
                         geometry.k0 + 2.0 * math.pi * limits.MAX_REVOLUTIONS)
        self.troughs = []
        self.walked = [geometry.kf, geometry.kf]
        self.steps = self.propagations = 0

    def stage(self, system, z0, start=None):
        """
        One continuation on `system` from z0, counted in the search; _Stop when it must.

        A walk from a point (`start` given) tries the whole step in tau at once (the
        continuation halves it when the correction fails).
        """
        before = self.run.stats['propagations'] + self.run.stats['residual_propagations']
        result = self.run.continue_stage(STAGE, self.problem, system, z0,
                                         self.run.stage_end_tolerance(), start=start,
                                         record=False,
                                         initial_step=None if start is None else 1.0)
        if isinstance(system, RangeWalk):  # back to the free-range unknowns
            result = dataclasses.replace(result, z=system.unknowns(result.z, result.tau))
        self.steps += result.steps
        self.propagations += (self.run.stats['propagations']
                              + self.run.stats['residual_propagations'] - before)
        if result.status in ('cancelled', 'time_budget'):
            raise _Stop(result)
        return result

    def point(self, z, end=None, **more):
        """
        Evaluate H~ and the cost at z: a Point.

        From `end`, the EndState at z when known, else one propagation without variations.
        None when the propagation fails; _Stop when the run was cancelled or ran out of time.
        """
        try:
            if end is None:
                self.run.stats['residual_propagations'] += 1
                self.propagations += 1
                end = self.problem.terminal_state(z)
        except integrators.IntegrationError as error:
            reason = self.run.interrupt.reason
            if reason is None:
                return None
            raise _Stop(continuation.ContinuationResult.failed(
                z, reason, f'{reason} in the search over revolutions ({error})')) from None
        k_final = self.conditions.split(z)[1]
        self.walked = [min(self.walked[0], k_final), max(self.walked[1], k_final)]
        return Point(np.asarray(z, dtype=float), k_final,
                     float(self.conditions.values(end)[0][self.h_row]),
                     self.conditions.cost(end), **more)

    def free_longitude(self, z0):
        """Solve the fixed-range rows at the guessed range with the longitude free."""
        try:
            walk = RangeWalk(self.problem, z0, z0[self.conditions.unknowns.index(
                end_conditions.K_FINAL)], homotopy=True)
        except integrators.IntegrationError as error:
            raise _Stop(end_conditions.start_failed(self.run, z0, error)) from None
        result = self.stage(walk, walk.start)
        origin = (self.point(result.z, walk.end_state(result.z), jacobian=result.jacobian,
                             k_rate=walk.k_rate) if result.converged else None)
        if origin is None:
            raise _Stop(result if not result.converged else dataclasses.replace(
                result, converged=False, status='stalled',
                message='the solution at the guessed range could not be propagated again'))
        return origin

    def move(self, here, k_final):
        """
        Walk from `here` to the range k_final [rad]; None where the family ends.

        The walk starts from the Jacobian of the last (quasi-Newton updates of it, and the
        rate in K_f of the last evaluation with variations): most steps need none.
        """
        if not self.k_limits[0] <= k_final <= self.k_limits[1]:
            return None
        walk = RangeWalk(self.problem, here.z, k_final)
        result = self.stage(walk, walk.start, here.start(k_final))
        if not result.converged:
            return None
        return self.point(result.z, walk.end_state(result.z), jacobian=result.jacobian,
                          k_rate=here.k_rate if walk.k_rate is None else walk.k_rate)

    def trough(self, low, high):
        """
        Solve the free-range conditions at a trough in [low, high] (H~ > 0 > H~).

        The bracket is first bisected to TROUGH_BRACKET_REVOLUTIONS (the ripple has finer
        features than a step of the walk: a Newton iteration from the end of a step may
        reach a crest beside the trough); the solution must lie in the bracket and be a
        minimum along the range.
        """
        width = 2.0 * math.pi * TROUGH_BRACKET_REVOLUTIONS
        while high.k_final - low.k_final > width:
            middle = 0.5 * (low.k_final + high.k_final)
            point = self.move(low if low.h < -high.h else high, middle)
            if point is None:
                return None
            low, high = (point, high) if point.h > 0.0 else (low, point)
        start = low if abs(low.h) < abs(high.h) else high
        try:
            system = self.problem.system(start.z)
        except integrators.IntegrationError:
            return None
        result = self.stage(system, start.z)
        if not result.converged:
            return None
        k_final = self.conditions.split(result.z)[1]
        if (not low.k_final - width <= k_final <= high.k_final + width
                or end_conditions.range_curvature(self.conditions, result.jacobian) >= 0.0):
            return None
        trough = self.point(result.z, result=result)
        if trough is not None:
            self.troughs.append(trough)
        return trough

    def walk(self, origin, direction):
        """Walk one way from the origin while the cost improves (module docstring, 3)."""
        here = best = origin
        window = 2.0 * math.pi * WINDOW_REVOLUTIONS
        step = direction * 2.0 * math.pi * STEP_REVOLUTIONS
        while abs(here.k_final - best.k_final) < window:
            after = self.move(here, here.k_final + step)
            if after is None:
                return
            low, high = sorted((here, after), key=lambda point: point.k_final)
            if low.h > 0.0 > high.h:
                trough = self.trough(low, high)
                if trough is not None and trough.cost < best.cost:
                    best = trough
            if after.cost < best.cost:
                best = after
            here = after

    def record(self, result):
        """List the search as one stage, and what it found in the stats."""
        self.run.record_stage(STAGE, result.status, result.tau, self.steps, self.propagations,
                              result.max_residual)
        geometry = self.conditions.geometry
        units = self.run.spec.units
        constant_thrust = 'l_m' in self.conditions.unknowns
        self.run.stats[STAGE] = {
            'walked_revolutions': [end_conditions.revolutions(geometry, k) for k in self.walked],
            'minima': sorted(
                ({'revolutions': end_conditions.revolutions(geometry, t.k_final),
                  **({'final_mass_kg': -t.cost * units.mass_kg} if constant_thrust
                     else {'energy_cost_m2_s3': t.cost * units.energy_cost_m2_s3})}
                 for t in self.troughs), key=lambda row: row['revolutions'])}


def search(run, problem, z0):
    """
    Search the revolution counts for the lowest minimum of the cost (module docstring).

    :param run: the `solver.Run`.
    :param problem: the free-range, free-longitude shooting function (coarse: continuation).
    :param z0: its unknowns at the guessed range (the paper's solution, K_f, l_t = 0).
    :return: the ContinuationResult of the free-range conditions at the lowest trough (its
        Jacobian evaluated there); when the walk meets none, that of the local continuation
        from the guessed range (which may end on a crest: `end_conditions` checks).
    """
    walker = _Search(run, problem)
    try:
        origin = walker.free_longitude(z0)
        for direction in (1, -1):
            walker.walk(origin, direction)
        if walker.troughs:
            result = min(walker.troughs, key=lambda trough: trough.cost).result
        else:
            result = walker.stage(problem.system(origin.z), origin.z)
    except _Stop as stop:
        result = stop.result
    walker.record(result)
    return result
