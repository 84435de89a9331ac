"""
The search over revolution counts: a free angular range with a free final longitude.

With both free, the cost c(K_f) of the best transfer over the range K0..K_f has
c'(K_f) = -H~(K_f) (times the costate scale sigma for the power-limited problem), H~ the K_f
row of the end conditions (`end_conditions.range_curvature`),
and c ripples with a period of about one revolution on a trend with one minimum
(Petukhov 2019, Fig. 1, measured in docs/validation.md, "The minimum-time family of case A"):
the necessary conditions hold at every crest and trough, and a local continuation lands on
whichever is nearest its start. So the search (docs/method.md, section 9):

0. picks its start before the problem runs (`start_revolutions`): for minimum time the
   range where the power-limited transfer's rms acceleration is START_RATIO times T/m0
   (one power-limited solve at the guess, or at SCREEN_REVOLUTIONS if shorter: that ratio
   falls as 1/N), so that a guess too short for the thrust moves to a feasible range;
   otherwise the guess; without one, an averaged estimate (`averaged_revolutions`) stands
   for the guess;
1. frees the final longitude at that range (a residual homotopy on the rows of a fixed
   range);
2. follows the trend (`_Search.approach`): the family of fixed ranges with a free longitude
   (`RangeWalk`) sampled at whole revolution counts (the same phase of the ripple; the
   first move goes from the start to the nearest whole count, so that the ranges solved
   from there on do not depend on the start's phase), expanding from the start and then
   narrowing by parabolic steps until the lowest sample has samples at most two
   revolutions either side;
3. walks from there in steps of STEP_REVOLUTIONS each way (on the quarter revolutions: a
   move to a range already solved returns that point); where H~ changes from positive to
   negative with increasing K_f there is a trough, bracketed by the step;
4. goes first towards the lower of the trend's samples beside its start, then the other
   way, each until WINDOW_REVOLUTIONS past the lowest point met (or where the family ends:
   a step that fails, a range below one step or above limits.MAX_REVOLUTIONS);
5. locates the troughs bracketed (regula falsi on H~) in the order of their lower bounds
   from the tangents of the cost at the step's ends, passing over those whose bound shows
   that they cannot be the lowest located; solves the lowest on the free-range conditions
   (the next lowest when its solution leaves the bracket or is not a minimum) and returns
   it.
Each move is a Newton correction at the new range from the unknowns interpolated (or
extrapolated) linearly in K_f between the two nearest points solved, with the Jacobian of the
point it moves from, or, when that fails, a continuation in K_f from that point.
The answer is the lowest trough within WINDOW_REVOLUTIONS either way of the lowest point
met: the global one when the ripple rides on a trend with one minimum, as
in Fig. 1.
"""

import dataclasses
import math

import numpy as np

from . import continuation, end_conditions, integrators, limits, problems
from .constant_thrust import thrust_screen
from .power_limited import costate_scale, PowerLimited

STAGE = 'revolution_search'
"""Label of the search in the solve's stages."""
STEP_REVOLUTIONS = 0.25
"""Step of the walk along the range [revolutions]: four points per period of the ripple."""
TROUGH_BRACKET_REVOLUTIONS = STEP_REVOLUTIONS / 16.0
"""Width below which a bracket of a trough is solved without narrowing it [revolutions]."""
PREDICTION_REVOLUTIONS = 1.25
"""A walk's move starts from the unknowns interpolated (or extrapolated) in K_f between the
two nearest points of the family within this of its range [revolutions]."""
SAME_RANGE_RAD = 1e-9
"""A move to within this of a range already solved returns that point [rad]: the walk's
quarter revolutions meet the trend's samples, a whole number of revolutions apart."""
TROUGH_FLATNESS = 1e-3
"""The regula falsi of a trough stops at a point whose |H~| is below this fraction of the
smaller |H~| at the bracket's first ends (the free-range Newton iteration from there takes
one or two corrections: each costs 15 to 40 moves' quasi-Newton propagations)."""
TROUGH_ITERATIONS = 8
"""Narrowing moves per trough at most (regula falsi, Illinois variant)."""
WINDOW_REVOLUTIONS = 1.5
"""How far each way the walk goes past the lowest cost it has seen [revolutions]: more than
one period of the ripple, so the next trough is seen before the walk stops."""
TREND_JUMP_REVOLUTIONS = 8
"""Longest move of the trend's expansion [whole revolutions]."""
TREND_BRACKET_REVOLUTIONS = 2
"""The trend's samples stop when the lowest has samples at most this far on both sides
[whole revolutions]: the walk from it then covers the rest (WINDOW_REVOLUTIONS each way
past the lowest point it sees)."""
TREND_SAMPLES = 16
"""Samples of the trend at most (a trend with one minimum needs a handful)."""
SCREEN_REVOLUTIONS = 20.0
"""Longest range the start's power-limited solve flies [revolutions]: N r(N) (r its rms
acceleration over T/m0) is constant to 0.5 % from 20 to 80 revolutions, and 20 revolutions
solve in a third of the time of 80 (docs/method.md, section 9)."""
START_RATIO = 0.914
"""N r(N) at N = SCREEN_REVOLUTIONS over the minimum-time optimum's revolutions: 0.883 on
the Fig. 1 data (71.75 rev), 0.946 on the GTO-to-GEO data (79.65 rev); their geometric mean
(docs/method.md, section 9)."""


def picks_start(spec):
    """Tell whether the search over revolutions picks the start of this spec's solve."""
    return spec.angular_range == 'free' == spec.final_longitude


def averaged_revolutions(spec):
    """
    Estimate a transfer's revolutions from its orbits, for a search without a guess.

    The orbits' periods are those of circles of their semi-major axes; the circular speed v
    moves linearly from v0 to v1 over the flight time t (Edelbaum's averaged transfer), so
    the revolutions are t <v^3> / (2 pi mu) with <v^3> = (v0^4 - v1^4) / (4 (v0 - v1)).
    t is the fixed flight time, else Edelbaum's delta-v (with the inclination change) at
    full thrust: t = m0 c / T (1 - exp(-delta v / c)).
    """
    mu = spec.mu_km3_s2 * 1e9
    v0, v1 = (math.sqrt(mu / (orbit.semi_major_axis_km * 1e3))
              for orbit in (spec.initial_orbit, spec.target_orbit))
    if spec.time_of_flight_days is not None:
        seconds = spec.time_of_flight_days * 86400.0
    else:
        turn = math.radians(abs(spec.target_orbit.inclination_deg
                                - spec.initial_orbit.inclination_deg))
        delta_v = math.sqrt(max(v0 ** 2 + v1 ** 2 - 2.0 * v0 * v1 * math.cos(0.5 * math.pi * turn),
                                0.0))
        craft = spec.spacecraft
        c = craft.exhaust_velocity_m_s
        seconds = craft.mass_kg * c / craft.thrust_n * -math.expm1(-delta_v / c)
    cube = (v0 ** 3 if math.isclose(v0, v1)
            else (v0 ** 4 - v1 ** 4) / (4.0 * (v0 - v1)))
    return _clamp(seconds * cube / (2.0 * math.pi * mu))


def _clamp(revolutions):
    return min(max(revolutions, 1.0), limits.MAX_REVOLUTIONS)


def start_revolutions(run):
    """
    Pick the starting range of a search over revolutions (module docstring, 0).

    :param run: the `solver.Run` of a spec with a free range and longitude; its stats gain
        `revolution_start` (the guess, or None, and the start picked).
    :return: the start [revolutions].
    """
    spec = run.spec
    guess = spec.revolutions
    start = averaged_revolutions(spec) if guess is None else guess
    record = {'guess_revolutions': guess, 'averaged_revolutions': None if guess is not None
              else start}
    run.stats['revolution_start'] = record
    if not problems.get(spec.problem).minimises_time:
        record['start_revolutions'] = start
        return start
    screened = min(start, SCREEN_REVOLUTIONS)
    record['screen_revolutions'] = screened
    at = dataclasses.replace(spec, revolutions=float(screened))
    step = run.step(at)
    result, costates = PowerLimited(at).solve_stage(step, None, final=False)
    if result.converged:
        ratio, _ = thrust_screen(at, PowerLimited(at).trajectory(costates))
        record['thrust_ratio'] = ratio
        start = _clamp(screened * ratio / START_RATIO)
    record['start_revolutions'] = start
    return start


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

    def __init__(self, problem, z_start, k_b, homotopy=False, end=None):
        conditions = problem.conditions
        self.problem = problem
        self.rows = [i for i, row in enumerate(conditions.rows)
                     if row != end_conditions.HAMILTONIAN_ROW]
        self.column = conditions.unknowns.index(end_conditions.K_FINAL)
        self.k_a, self.k_b = float(z_start[self.column]), float(k_b)
        self.start = np.delete(np.asarray(z_start, dtype=float), self.column)
        self.size = len(self.start)
        self.k_rate = None
        """dR~/dK_f at the last evaluation with variations (None before the first)."""
        self.reused = 0
        """Evaluations of R~ read from `end` instead of propagated (not counted)."""
        self.last = None if end is None else (np.asarray(z_start, dtype=float), end)
        """(z, EndState) of the last propagation without variations: the point's H~ and cost
        at the end of a walk are read from it, not propagated again; at the start, `end`
        (the EndState at z_start, when known) or the offset's propagation saves the check
        of the start."""
        self.offset = (self._terminal_rows(np.asarray(z_start, dtype=float)) if homotopy
                       else np.zeros(self.size))

    def end_state(self, z):
        """Return the EndState of the last propagation if it was at z, else None."""
        if self.last is not None and np.array_equal(self.last[0], z):
            return self.last[1]
        return None

    def _terminal_rows(self, z):
        """Fixed-range rows of R at z, from the propagation without variations."""
        end = self.end_state(z)
        if end is None:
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
        z = self.unknowns(c, tau)
        self.reused += self.end_state(z) is not None
        try:
            value = self._terminal_rows(z)
        except integrators.IntegrationError:
            return np.full(self.size, np.nan)
        return value - (1.0 - tau) * self.offset


@dataclasses.dataclass(eq=False)
class Point:
    """A solution of the fixed-range rows: unknowns z (K_f among them), H~ and cost there."""

    z: np.ndarray
    k_final: float
    h: float
    cost: float
    jacobian: np.ndarray = None
    """For a point of the walk: df/dc of the fixed-range rows, valid near it."""
    k_rate: np.ndarray = None
    """For a point of the walk: dR~/dK_f, valid near it."""
    bracket: tuple = None
    """For a trough's candidate: the K_f [rad] of the bracket's ends, H~ > 0 > H~."""
    end: object = None
    """The EndState at z of the propagation without variations (a walk from here starts
    from its fixed-range rows instead of propagating them again)."""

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
        self.steps = self.rejected = self.propagations = self.residual_propagations = 0
        self.best = None
        """The lowest point met (a trough or a point of the walk), for the progress."""
        self.walk_steps = 0
        self.family = []
        self.brackets = []
        """(low, high) points of the walks with H~ > 0 > H~: a trough between them."""
        """The points of the family met (`known`), for the predictions of the walk."""
        units = run.spec.units
        if 'l_m' in self.conditions.unknowns:
            self.cost_name, self.cost_scale = 'final_mass_kg', -units.mass_kg
            self.slope_scale = 1.0
            self.problem_name = run.spec.problem
        else:
            self.cost_name, self.cost_scale = 'energy_cost_m2_s3', units.energy_cost_m2_s3
            self.slope_scale = costate_scale(run.spec)
            self.problem_name = PowerLimited.name
        """c'(K_f) = -slope_scale H~ (module docstring); problem_name: the problem searched
        (a step of a solve of another problem: the power-limited guide, the fastest transfer)."""
        self.skipped = 0
        """Troughs bracketed but not located: they cannot be the lowest (`can_be_lowest`)."""

    def revolutions(self, k_final):
        """Angular range [revolutions] of a K_f [rad]."""
        return end_conditions.revolutions(self.conditions.geometry, k_final)

    def detail(self, k_final, point=None):
        """Set the run's progress detail: the range tried, its cost (once known), the best."""
        best = self.best
        self.run.progress_detail.clear()
        self.run.progress_detail.update({
            'revolutions': self.revolutions(k_final),
            'cost': math.nan if point is None else point.cost * self.cost_scale,
            'cost_name': self.cost_name,
            'best_revolutions': math.nan if best is None else self.revolutions(best.k_final),
            'best_cost': math.nan if best is None else best.cost * self.cost_scale})

    def stage(self, system, z0, start=None, k_final=None, whole=True, set_up=0):
        """
        One continuation on `system` from z0, counted in the search; _Stop when it must.

        `whole`: try the whole step in tau at once (the continuation halves it when the
        correction fails), for a walk's step (its start is a point of the family) and a
        trough (its start is near one); else the spec's solver.initial_step. `set_up`:
        propagations with variational equations made to build the system.
        """
        if k_final is None:
            k_final = (system.k_a if isinstance(system, RangeWalk)
                       else self.conditions.split(z0)[1])
        self.detail(k_final)
        before = dict(self.run.stats)
        result = self.run.continue_stage(STAGE, self.problem, system, z0,
                                         self.run.stage_end_tolerance(), set_up=set_up,
                                         start=start, record=False,
                                         initial_step=1.0 if whole else None)
        if isinstance(system, RangeWalk):  # back to the free-range unknowns
            result = dataclasses.replace(result, z=system.unknowns(result.z, result.tau))
            self.run.stats['residual_propagations'] -= system.reused
        self.count(before)
        if result.status in ('cancelled', 'time_budget'):
            raise _Stop(result)
        return result

    def count(self, before):
        """Add the run's counters since `before` (a copy of its stats) to the search's."""
        stats = self.run.stats
        self.steps += stats['continuation_steps'] - before['continuation_steps']
        self.rejected += stats['rejected_steps'] - before['rejected_steps']
        self.propagations += stats['propagations'] - before['propagations']
        self.residual_propagations += (stats['residual_propagations']
                                       - before['residual_propagations'])

    def point(self, z, end=None, **more):
        """
        Evaluate H~ and the cost at z: a Point, reported to the progress hook.

        From `end`, the EndState at z when known, else one propagation without variations.
        None when the propagation fails; _Stop when the run was cancelled or ran out of time.
        """
        try:
            if end is None:
                self.run.stats['residual_propagations'] += 1
                self.residual_propagations += 1
                end = self.problem.terminal_state(z)
        except integrators.IntegrationError as error:
            reason = self.run.interrupt.reason
            if reason is None:
                return None
            self.run.stopped_in(STAGE, reason)
            raise _Stop(continuation.ContinuationResult.failed(
                z, reason, f'{reason} in the search over revolutions ({error})')) from None
        k_final = self.conditions.split(z)[1]
        self.walked = [min(self.walked[0], k_final), max(self.walked[1], k_final)]
        point = Point(np.asarray(z, dtype=float), k_final,
                      float(self.conditions.values(end)[0][self.h_row]),
                      self.conditions.cost(end), end=end, **more)
        if self.best is None or point.cost < self.best.cost:
            self.best = point
        self.walk_steps += 1
        self.detail(k_final, point)
        stats = self.run.stats
        self.run.report(STAGE, 1.0, abs(point.h), self.walk_steps,
                        stats['propagations'] + stats['residual_propagations'])
        return point

    def free_longitude(self, z0):
        """Solve the fixed-range rows at the guessed range with the longitude free."""
        try:
            self.run.stats['residual_propagations'] += 1  # the homotopy's offset
            self.residual_propagations += 1
            walk = RangeWalk(self.problem, z0, z0[self.conditions.unknowns.index(
                end_conditions.K_FINAL)], homotopy=True)
        except integrators.IntegrationError as error:
            raise _Stop(end_conditions.start_failed(self.run, z0, error, STAGE)) from None
        result = self.stage(walk, walk.start, whole=False)
        origin = (self.known(self.point(result.z, walk.end_state(result.z),
                                        jacobian=result.jacobian, k_rate=walk.k_rate))
                  if result.converged else None)
        if origin is None:
            raise _Stop(result if not result.converged else dataclasses.replace(
                result, converged=False, status='stalled',
                message='the solution at the guessed range could not be propagated again'))
        return origin

    def move(self, here, k_final):
        """
        Walk from `here` to the range k_final [rad]; None where the family ends.

        A range already solved returns its point. Otherwise a Newton correction at k_final
        from the unknowns `predict`ed there, or, when there is no prediction or it fails, a
        continuation in K_f from `here`; both start from the Jacobian of `here` (quasi-Newton
        updates of it, and the rate in K_f of the last evaluation with variations): most
        moves need no evaluation with variations. The first evaluation of the
        continuation, at `here`, is read from its EndState.
        """
        if not self.k_limits[0] <= k_final <= self.k_limits[1]:
            return None
        for point in self.family:
            if abs(point.k_final - k_final) <= SAME_RANGE_RAD:
                return point
        guess = self.predict(k_final)
        if guess is not None and here.jacobian is not None:
            walk = RangeWalk(self.problem, guess, k_final)
            result = self.stage(walk, walk.start, (here.jacobian, np.zeros(walk.size)), k_final)
            if result.converged:
                return self.known(self.point(
                    result.z, walk.end_state(result.z), jacobian=result.jacobian,
                    k_rate=here.k_rate if walk.k_rate is None else walk.k_rate))
        walk = RangeWalk(self.problem, here.z, k_final, end=here.end)
        result = self.stage(walk, walk.start, here.start(k_final), k_final)
        if not result.converged:
            return None
        return self.known(self.point(result.z, walk.end_state(result.z),
                                     jacobian=result.jacobian,
                                     k_rate=here.k_rate if walk.k_rate is None else walk.k_rate))

    def known(self, point):
        """Keep a point of the family for the predictions (`predict`); return it."""
        if point is not None:
            self.family.append(point)
        return point

    def predict(self, k_final):
        """Unknowns at k_final interpolated from the nearest points of the family, or None."""
        reach = 2.0 * math.pi * PREDICTION_REVOLUTIONS
        picks = []
        for point in sorted(self.family, key=lambda p: abs(p.k_final - k_final)):
            if abs(point.k_final - k_final) > reach or len(picks) == 2:
                break
            if all(abs(point.k_final - q.k_final) > 1e-9 for q in picks):
                picks.append(point)
        if len(picks) < 2:
            return None
        ks = [p.k_final for p in picks]
        z = np.zeros_like(picks[0].z)
        for i, p in enumerate(picks):
            w = np.prod([(k_final - ks[j]) / (ks[i] - ks[j]) for j in range(len(ks)) if j != i])
            z = z + w * p.z
        z[self.conditions.unknowns.index(end_conditions.K_FINAL)] = k_final
        return z

    def approach(self, origin):
        """
        Sample the trend of the cost a whole number of revolutions apart (module docstring, 2).

        Expansion from the origin downhill in moves of 1, 1, 2, 3, 5 ... revolutions (the
        Fibonacci numbers, at most TREND_JUMP_REVOLUTIONS: the start is close for minimum
        time, a guess may be far for a fixed time), until a sample is no lower than the
        last one or the family ends; then parabolic steps inside the bracket until the
        lowest sample has samples at most TREND_BRACKET_REVOLUTIONS either side (or the end
        of the family). Return the lowest sample and the direction (+1 or -1) of the lower
        of its neighbours, where the walk goes first.
        """
        period = 2.0 * math.pi
        anchor = self.conditions.geometry.k0 + period * round(self.revolutions(origin.k_final))
        samples = {0: self.move(origin, anchor)}
        if samples[0] is None:
            samples[0], anchor = origin, origin.k_final

        def sample(j):
            if j not in samples:
                known = [i for i, p in samples.items() if p is not None]
                nearest = min(known, key=lambda i: (abs(i - j), samples[i].cost))
                samples[j] = self.move(samples[nearest], anchor + j * period)
            return samples[j]

        def cost(j):
            return math.inf if samples.get(j) is None else samples[j].cost

        up = sample(1)
        direction = 1 if up is not None and up.cost < origin.cost else -1
        if direction < 0:
            sample(-1)
        jumps = (1, 1)
        while len(samples) < TREND_SAMPLES:
            best = min(samples, key=cost)
            ahead = best + direction
            if ahead in samples or not math.isfinite(cost(best)):
                break
            jumps = (jumps[1], min(sum(jumps), TREND_JUMP_REVOLUTIONS))
            sample(best + direction * jumps[0])
            if min(samples, key=cost) == best:
                break
        while len(samples) < TREND_SAMPLES:
            best = min(samples, key=cost)
            below = max((j for j in samples if j < best), default=None)
            above = min((j for j in samples if j > best), default=None)
            gaps = [(best - below, below) if below is not None else (0, None),
                    (above - best, above) if above is not None else (0, None)]
            gap, side = max(gaps)
            if gap <= TREND_BRACKET_REVOLUTIONS:
                break
            target = _parabola_vertex(below, above, best, cost)
            target = (round(target) if target is not None else None)
            if target is None or target == best or not min(side, best) < target < max(side,
                                                                                      best):
                target = (side + best) // 2 if side < best else -((-(side + best)) // 2)
                if target == best:
                    target = best + (1 if side > best else -1)
            sample(target)
        best = min(samples, key=cost)
        either = [j for j in (best - 1, best + 1) if j in samples] or [
            max((j for j in samples if j < best), default=best - 1),
            min((j for j in samples if j > best), default=best + 1)]
        downhill = min(either, key=lambda j: (cost(j), j))
        return samples[best], 1 if downhill > best else -1

    def lower_bound(self, low, high):
        """
        Return a lower bound of the cost in [low, high] (H~ > 0 > H~), or -inf.

        Where c is convex between the two points it lies above both tangents (slopes
        c' = -slope_scale H~), so its minimum is at least their value where they meet. When
        the tangents meet outside the step (c not convex there), there is no bound: -inf.
        """
        a, b = low.k_final, high.k_final
        slope_a, slope_b = -self.slope_scale * low.h, -self.slope_scale * high.h
        meet = (high.cost - low.cost + slope_a * a - slope_b * b) / (slope_a - slope_b)
        if not a <= meet <= b:
            return -math.inf
        return low.cost + slope_a * (meet - a)

    def can_be_lowest(self, low, high):
        """
        Tell whether a trough in [low, high] may be lower than the lowest located so far.

        A trough whose `lower_bound` exceeds the lowest located trough's cost cannot be the
        lowest.
        """
        return not self.troughs or self.lower_bound(low, high) < min(
            trough.cost for trough in self.troughs)

    def locate_troughs(self):
        """
        Locate the troughs the walks bracketed that can be the lowest (module docstring, 5).

        In the order of their lower bounds (the most promising first), so that the lowest
        trough is located early and the others are passed over by their bounds.
        """
        def promise(pair):
            return self.lower_bound(*pair), min(point.cost for point in pair)
        for low, high in sorted(self.brackets, key=promise):
            if self.can_be_lowest(low, high):
                self.trough(low, high)
            else:
                self.skipped += 1

    def trough(self, low, high):
        """
        Locate the trough in [low, high] (H~ > 0 > H~) on the family: a Point near it.

        Regula falsi on H~ (Illinois: an end kept twice has its H~ halved), each iterate a
        move from the nearer end, until a point has |H~| below TROUGH_FLATNESS of the
        smaller end's or the bracket is TROUGH_BRACKET_REVOLUTIONS wide. The point of
        smallest |H~| is kept with its bracket (`bracket`); only the lowest is solved on the
        free-range conditions (`solve_trough`). Its cost is that of the trough to second
        order in the distance. None when a move fails, or when the narrowed bracket shows
        that the trough cannot be the lowest (`can_be_lowest`: counted as skipped).
        """
        width = 2.0 * math.pi * TROUGH_BRACKET_REVOLUTIONS
        flat = TROUGH_FLATNESS * min(abs(low.h), abs(high.h))
        h_low, h_high, kept = low.h, high.h, 0
        for _ in range(TROUGH_ITERATIONS):
            if high.k_final - low.k_final <= width or min(abs(low.h), abs(high.h)) <= flat:
                break
            k = low.k_final + (high.k_final - low.k_final) * h_low / (h_low - h_high)
            margin = 0.01 * (high.k_final - low.k_final)
            k = min(max(k, low.k_final + margin), high.k_final - margin)
            point = self.move(low if abs(k - low.k_final) < abs(k - high.k_final) else high, k)
            if point is None:
                return None
            if point.h > 0.0:
                low, h_low = point, point.h
                kept = kept + 1 if kept > 0 else 1
                if kept > 1:
                    h_high *= 0.5
            else:
                high, h_high = point, point.h
                kept = kept - 1 if kept < 0 else -1
                if kept < -1:
                    h_low *= 0.5
            if not self.can_be_lowest(low, high):
                self.skipped += 1
                return None
        candidate = low if abs(low.h) < abs(high.h) else high
        candidate = dataclasses.replace(candidate, bracket=(low.k_final, high.k_final))
        self.troughs.append(candidate)
        return candidate

    def solve_trough(self, candidate):
        """
        Solve the free-range conditions from a trough's candidate; None if rejected.

        The solution must lie in the candidate's bracket (widened by
        TROUGH_BRACKET_REVOLUTIONS) and be a minimum along the range (dH~/dK_f < 0).
        """
        width = 2.0 * math.pi * TROUGH_BRACKET_REVOLUTIONS
        try:
            system = self.problem.system(candidate.z)
        except integrators.IntegrationError:
            return None
        result = self.stage(system, candidate.z)
        if not result.converged:
            return None
        k_final = self.conditions.split(result.z)[1]
        low, high = candidate.bracket
        if (not low - width <= k_final <= high + width
                or end_conditions.range_curvature(self.conditions, result.jacobian) >= 0.0):
            return None
        return result

    def lowest_trough(self):
        """Solve the troughs met from the lowest up until one is accepted; None if none."""
        for candidate in sorted(self.troughs, key=lambda trough: trough.cost):
            result = self.solve_trough(candidate)
            if result is not None:
                solved = self.point(result.z)
                if solved is not None:
                    self.troughs = [solved if trough is candidate else trough
                                    for trough in self.troughs]
                return result
        return None

    def walk(self, origin, direction):
        """
        Walk one way from the origin until WINDOW_REVOLUTIONS past the lowest point met.

        The lowest point met by the whole search (`best`: a point of the walk or a sample
        of the trend), so that a walk that starts beside a lower point met the other way
        stops WINDOW_REVOLUTIONS past that point (module docstring, 4). The steps where H~
        changes from positive to negative are kept in `brackets` (`locate_troughs`).
        """
        here = origin
        window = 2.0 * math.pi * WINDOW_REVOLUTIONS
        step = direction * 2.0 * math.pi * STEP_REVOLUTIONS
        while (here.k_final - self.best.k_final) * direction < window:
            after = self.move(here, here.k_final + step)
            if after is None:
                return
            low, high = sorted((here, after), key=lambda point: point.k_final)
            if low.h > 0.0 > high.h:
                self.brackets.append((low, high))
            here = after

    def record(self, result):
        """
        List the search as one stage, and what it found in the stats.

        Stopped from outside, its tau is that of its last progress line (the solve's message:
        `solver.Run.stopped_message`), not that of the continuation the stop ended, which
        may not have made a step.
        """
        reached = self.run.reached
        tau = (reached['tau'] if result.status in ('cancelled', 'time_budget')
               and reached.get('stage') == STAGE else result.tau)
        self.run.record_stage(STAGE, result.status, tau, self.steps, self.propagations,
                              result.max_residual, rejected_steps=self.rejected,
                              residual_propagations=self.residual_propagations)
        self.run.stats[STAGE] = {
            'problem': self.problem_name,
            'walked_revolutions': [self.revolutions(k) for k in self.walked],
            'minima': sorted(
                ({'revolutions': self.revolutions(t.k_final),
                  self.cost_name: t.cost * self.cost_scale} for t in self.troughs),
                key=lambda row: row['revolutions']),
            'skipped_troughs': self.skipped, 'points': self.walk_steps}


def _parabola_vertex(below, above, best, cost):
    """Vertex of the parabola through three samples (whole revolutions), None if not convex."""
    if below is None or above is None:
        return None
    x = np.array([below, best, above], dtype=float)
    y = np.array([cost(below), cost(best), cost(above)])
    if not np.all(np.isfinite(y)):
        return None
    a, b, _ = np.polyfit(x, y, 2)
    return -b / (2.0 * a) if a > 0.0 else None


def search(run, problem, z0):
    """
    Search the revolution counts for the lowest minimum of the cost (module docstring).

    :param run: the `solver.Run`.
    :param problem: the free-range, free-longitude shooting function (coarse: continuation).
    :param z0: its unknowns at the starting range (the paper's solution, K_f, l_t = 0).
    :return: the ContinuationResult of the free-range conditions at the lowest trough (its
        Jacobian evaluated there); when the walk meets none, that of the local continuation
        from the lowest sample of the trend (which may end on a crest: `end_conditions`
        checks).
    """
    walker = _Search(run, problem)
    try:
        origin = walker.free_longitude(z0)
        centre, first = walker.approach(origin)
        for direction in (first, -first):
            walker.walk(centre, direction)
        walker.locate_troughs()
        result = walker.lowest_trough()
        if result is None:
            try:
                system = problem.system(centre.z)
            except integrators.IntegrationError as error:  # stopped, or no propagation
                result = end_conditions.start_failed(run, centre.z, error, STAGE)
            else:
                result = walker.stage(system, centre.z)
    except _Stop as stop:
        result = stop.result
    walker.record(result)
    run.progress_detail.clear()
    return result
