"""
The power-limited (energy-optimal, "OM") problem: shooting function and extremals.

Minimise J1 = 1/2 integral a^2 dt over the fixed angular range K0 -> Kf (docs/method.md,
section 3). The unknowns are the initial costates lambda0 (canonical, scaled by 1/sigma,
see `dynamics.power_limited_hamiltonian`); the terminal conditions are the five target
elements and L_K(Kf) = 0. Coplanar transfers (both orbits equatorial) keep ix = iy = L_K = 0
with l_ix = l_iy = l_LK = 0, and solve for (l_p, l_ex, l_ey) on (p, ex, ey) only.
"""

import math

import numpy as np

from . import certificate, continuation, contract, end_conditions, forces, integrators
from .integrators import check_outcome, reset

STEPS_PER_REVOLUTION_LIMIT = 2000
"""Integrator step budget per revolution; a propagation needing more is a failure."""
PENUMBRA_SAMPLES = 400
"""Fewest samples of the acceleration in a penumbra for the certificate (`control_history`):
nu itself is splined there (constant thrust splines only the direction), and case A at the
equinox certifies to 1.2e-5, 7.4e-7, 2.3e-7, 1.1e-8, 5.4e-9 and 5.3e-9 with 20, 50, 100,
200, 400 and 800 of them (docs/validation.md, "The power-limited transfer through the
shadow")."""


def costate_scale(spec):
    """Return the costate scale sigma = T c (canonical) if thrust and Isp are known, else 1."""
    craft, units = spec.spacecraft, spec.units
    if craft.thrust_n is None or craft.isp_s is None:
        return 1.0
    return craft.thrust_n / units.force_n * units.exhaust_velocity(craft.isp_s)


class Geometry:
    """
    Boundary data of a transfer in canonical units: x0, xf (with L_K = 0), K0, Kf.

    Also what every compiled system of the transfer needs to know about the force model:
    `perturbations` (the cache key of `forces.names`) and `force_values` (name -> value of
    the perturbations' runtime parameters); `steady`, the key of the forces that do not
    depend on time, those of the stages before the sky's (docs/method.md#time-as-a-state).
    """

    def __init__(self, spec, kf=None):
        mee0 = spec.initial_orbit.mee(spec.units.length_m / 1e3)
        meef = spec.target_orbit.mee(spec.units.length_m / 1e3)
        self.k0 = float(mee0[5])
        self.arrival_longitude = self.k0 + 2.0 * math.pi * spec.revolutions
        self.kf = self.arrival_longitude if kf is None else float(kf)
        self.x0 = np.concatenate([mee0[:5], [0.0]])
        self.xf = np.concatenate([meef[:5], [0.0]])
        self.free = [0, 1, 2] if spec.coplanar else list(range(6))
        self.max_steps = int(STEPS_PER_REVOLUTION_LIMIT * (self.kf - self.k0)
                             / (2.0 * math.pi)) + 1000
        active = forces.active(spec)
        self.perturbations = forces.names(active)
        self.steady = forces.names(forces.steady(active))
        self.force_values = dict(zip(forces.parameter_names(active),
                                     forces.parameter_values(active, spec)))

    def max_steps_to(self, k_final):
        """Return the step limit of a propagation to k_final [rad] (more past Kf)."""
        return int(self.max_steps * max(1.0, (k_final - self.k0) / (self.kf - self.k0)))


class PowerLimitedProblem:
    """Shooting function of the power-limited problem for one TransferSpec."""

    def __init__(self, spec):
        self.spec = spec
        self.geometry = Geometry(spec)
        self.sigma = costate_scale(spec)
        self.compiled = integrators.power_limited_variational(
            spec.solver['integrator_tolerance'], self.geometry.steady)
        self.pars = self.compiled.layout.par_values(
            {'sigma': self.sigma, **self.geometry.force_values})
        self.interrupt = integrators.NO_INTERRUPT
        self.last_steps = 0

    def full_costates(self, z):
        """Six costates from the unknowns z (zeros where the problem is reduced)."""
        return full_costates(self.geometry, z)

    def shoot(self, z):
        """Terminal elements y(z) = x(Kf)[free] and the Jacobian dy/dz."""
        g, layout = self.geometry, self.compiled.layout
        state0 = layout.initial_state(initial_values(g, self.full_costates(z)))
        ta = reset(self.compiled.integrator, state0, g.k0, self.pars)
        outcome = ta.propagate_until(g.kf, max_steps=g.max_steps, callback=self.interrupt)
        check_outcome(outcome, 'power-limited propagation')
        self.last_steps = outcome[3]
        sensitivities = layout.sensitivities(ta.state)[:6]
        return ta.state[:6][g.free].copy(), sensitivities[np.ix_(g.free, g.free)].copy()

    def terminal(self, z):
        """Return the terminal elements y(z) alone (no variational equations: cheaper)."""
        g = self.geometry
        compiled = integrators.power_limited_extremal(self.spec.solver['integrator_tolerance'],
                                                      g.steady)
        state0 = compiled.layout.initial_state(
            initial_values(g, self.full_costates(z), t=0.0, J1=0.0))
        ta = reset(compiled.integrator, state0, g.k0, self.pars)
        outcome = ta.propagate_until(g.kf, max_steps=g.max_steps, callback=self.interrupt)
        check_outcome(outcome, 'power-limited propagation')
        return ta.state[:6][g.free].copy()

    def homotopy(self, z_start):
        """
        Build the continuation system f(z, tau) = y(z) - [y~ + tau (y_f - y~)], y~ = y(z_start).

        The start solves tau = 0 by construction (docs/method.md, section 5). The system is a
        callable (z, tau) -> (f, df/dz, df/dtau) of `continuation`, with a cheaper
        `residual(z, tau)`.
        """
        return _TargetHomotopy(self, z_start)

    def fixed_target(self):
        """Build the system f(z) = y(z) - y_f, independent of tau (a Newton polish)."""
        return _TargetHomotopy(self, None)


def full_costates(geometry, free_costates):
    """Six costates from those of the free elements (zeros where the problem is reduced)."""
    lam = np.zeros(6)
    lam[geometry.free] = free_costates
    return lam


def initial_values(geometry, costates, **more):
    """Name -> value of the departure state: x0, the costates, and `more` (quadratures...)."""
    names = integrators.STATES + integrators.COSTATES[:6]
    values = dict(zip(names, np.concatenate([geometry.x0, costates[:6]])))
    values.update(more)
    return values


class _TargetHomotopy:
    """
    The power-limited continuation system of `PowerLimitedProblem.homotopy`.

    The propagation that gives y(z_start) also serves the first evaluation when it is at
    z_start (the continuation's start), so a stage on this system counts no set-up
    propagation.
    """

    def __init__(self, problem, z_start):
        self.problem = problem
        target = problem.geometry.xf[problem.geometry.free]
        self.first = (None if z_start is None
                      else (np.array(z_start, dtype=float), *problem.shoot(z_start)))
        self.y_start = target if z_start is None else self.first[1]
        self.delta = target - self.y_start

    def __call__(self, z, tau):
        first, self.first = self.first, None
        try:
            y, jac = (first[1:] if first is not None and np.array_equal(first[0], z)
                      else self.problem.shoot(z))
        except integrators.IntegrationError:
            nan = np.full(len(z), np.nan)
            return nan, np.full((len(z), len(z)), np.nan), -self.delta
        return y - (self.y_start + tau * self.delta), jac, -self.delta

    def residual(self, z, tau):
        try:
            y = self.problem.terminal(z)
        except integrators.IntegrationError:
            return np.full(len(z), np.nan)
        return y - (self.y_start + tau * self.delta)


class PowerLimitedEnd:
    """
    Shooting function of the power-limited problem with the spec's end conditions.

    The unknowns and the terminal residual are those of `end_conditions.EndConditions`: the
    free costates, then K_f when the angular range is free and l_t when the time is fixed or
    a force depends on time (then l_t(K0), the initial value of a state).
    """

    def __init__(self, spec):
        self.spec = spec
        self.geometry = Geometry(spec)
        self.sigma = costate_scale(spec)
        self.conditions = end_conditions.EndConditions(
            spec, self.geometry, [integrators.COSTATES[i] for i in self.geometry.free])
        timed = self.conditions.timed
        self.compiled = integrators.power_limited_variational(
            spec.solver['integrator_tolerance'], self.geometry.perturbations, timed)
        self.end_function = integrators.power_limited_end(self.geometry.perturbations, timed)
        self.gradient_names = (integrators.STATES + integrators.COSTATES
                               + (integrators.CLOCK_STATES if self.conditions.clocked else ()))
        self.interrupt = integrators.NO_INTERRUPT
        self.last_steps = 0
        self.smooth_in_range = True  # the search over revolutions may walk it

    def full_costates(self, costates):
        """Six costates from the free ones."""
        return full_costates(self.geometry, costates)

    def _propagate(self, compiled, z, **initial):
        """
        Propagate the unknowns z to K_f with a compiled system (the initial values `initial`).

        :return: (the integrator at K_f, its outcome, K_f, H and its derivatives there).
        """
        g, layout = self.geometry, compiled.layout
        costates, k_final, l_t = self.conditions.split(z)
        pars = layout.par_values({'sigma': self.sigma, integrators.TIME_COSTATE: l_t,
                                  **g.force_values})
        state0 = layout.initial_state(initial_values(g, self.full_costates(costates), t=0.0,
                                                     l_t=l_t, **initial))
        ta = reset(compiled.integrator, state0, g.k0, pars)
        outcome = ta.propagate_until(k_final, max_steps=g.max_steps_to(k_final),
                                     callback=self.interrupt)
        check_outcome(outcome, 'power-limited propagation')
        ends = ta.state[layout.index(self.gradient_names)]
        values = self.end_function(np.append(ends, k_final),
                                   pars=integrators.function_pars(self.end_function, pars))
        return ta, outcome, k_final, values

    def end_state(self, z):
        """Propagate the unknowns z to K_f: an `end_conditions.EndState`."""
        layout = self.compiled.layout
        ta, outcome, k_final, values = self._propagate(self.compiled, z)
        self.last_steps = outcome[3]
        final = ta.state[:len(layout.states)].copy()
        gradient = values[1:1 + len(self.gradient_names)]
        if self.conditions.clocked:  # (x, lambda, t, l_t): t' = dH/dl_t, l_t' = -dH/dt
            rates = np.concatenate([gradient[6:12], -gradient[:6], [gradient[13], -gradient[12]]])
        else:
            rates = np.concatenate([gradient[6:], -gradient[:6],
                                    [values[-1]] if self.conditions.timed else []])
        return end_conditions.EndState(layout, final, layout.sensitivities(ta.state), rates,
                                       k_final, values, self.gradient_names)

    def shoot(self, z):
        """Terminal residual R(z) and dR/dz of the end conditions."""
        return self.conditions.residual(self.end_state(z))

    def terminal_residual(self, z):
        """Terminal residual R(z) alone, from the extremal without variational equations."""
        return self.conditions.values(self.terminal_state(z))[0]

    def terminal_state(self, z):
        """Propagate z to K_f without variational equations: an `end_conditions.EndState`."""
        compiled = integrators.power_limited_extremal(self.spec.solver['integrator_tolerance'],
                                                      self.geometry.perturbations,
                                                      self.conditions.timed)
        ta, _, k_final, values = self._propagate(compiled, z, J1=0.0)
        return end_conditions.EndState(compiled.layout, ta.state.copy(), None, None, k_final,
                                       values, self.gradient_names)

    def system(self, z_start, final=False):
        """Return the residual homotopy from z_start (final: Newton on R = 0 alone)."""
        return end_conditions.ResidualHomotopy(self.shoot, self.terminal_residual, z_start,
                                               final)


class PowerLimitedTrajectory(contract.Extremal):
    """The extremal of given initial costates, sampled on request (canonical units)."""

    def __init__(self, spec, costates, sigma, k_final=None, l_t=None):
        self.spec = spec
        self.geometry = Geometry(spec, k_final)
        self.costates = np.asarray(costates, dtype=float)
        self.sigma = sigma
        self.power_w = spec.spacecraft.jet_power_w
        # Without l_t, the extremal of the stages before the sky's (the steady forces).
        self.perturbations = (self.geometry.perturbations if l_t is not None
                              else self.geometry.steady)
        self.clocked = integrators.clocked(self.perturbations)
        self.compiled = integrators.power_limited_extremal(spec.solver['integrator_tolerance'],
                                                           self.perturbations,
                                                           l_t is not None)
        self.pars = self.compiled.layout.par_values(
            {'sigma': sigma, integrators.TIME_COSTATE: l_t, **self.geometry.force_values})
        self.time_costate = l_t
        self._peak = None

    def _departure(self):
        """Return the extremal's integrator, reset to the departure."""
        state0 = self.compiled.layout.initial_state(
            initial_values(self.geometry, self.costates, t=0.0, J1=0.0, l_t=self.time_costate))
        return reset(self.compiled.integrator, state0, self.geometry.k0, self.pars)

    def states(self, k):
        """Integrate the extremal to the longitudes k: rows x, lambda, t [TU], J1 [DU^2/TU^3]."""
        g = self.geometry
        ta = self._departure()
        k = np.asarray(k, dtype=float)
        if k[0] != g.k0:  # propagate_grid starts at the integrator's current longitude
            check_outcome(ta.propagate_until(k[0], max_steps=g.max_steps),
                          'power-limited extremal')
        outcome = ta.propagate_grid(k, max_steps=g.max_steps)
        check_outcome(outcome, 'power-limited extremal')
        return outcome[-1]

    def _accelerations(self, k, states):
        control = self.compiled.functions['control']
        layout = self.compiled.layout
        columns = list(range(12)) + ([layout.index('t')] if self.clocked else [])
        return control(states[:, columns].T.copy(),
                       pars=integrators.function_pars(control, self.pars, len(k)),
                       time=np.asarray(k, dtype=float)).T

    def shadow(self, k, states):
        """Thrust factor nu (the shadow, 1 in sunlight) at longitudes k and their states."""
        function = self.compiled.functions['shadow']
        columns = list(range(6)) + [self.compiled.layout.index('t')]
        return function(states[:, columns].T.copy(),
                        pars=integrators.function_pars(function, self.pars, len(k)),
                        time=np.asarray(k, dtype=float))[0]

    def peak_acceleration(self):
        """Largest thrust acceleration [DU/TU^2] along the transfer, on a 1-degree grid of K."""
        if self._peak is None:
            g = self.geometry
            k = np.linspace(g.k0, g.kf, max(2, int(np.ceil(np.degrees(g.kf - g.k0))) + 1))
            self._peak = float(np.linalg.norm(self._accelerations(k, self.states(k)),
                                              axis=1).max())
        return self._peak

    def sample(self, k):
        """
        Canonical histories at longitudes k: dict of states, t, accel, mass, throttle, energy.

        The throttle of a power-limited transfer is its acceleration over the largest one along
        the transfer (`peak_acceleration`), whatever the samples asked for.
        """
        states = self.states(k)
        layout = self.compiled.layout
        accel = self._accelerations(k, states)
        magnitude = np.linalg.norm(accel, axis=1)
        peak = self.peak_acceleration()
        samples = {
            'k': np.asarray(k, dtype=float), 'mee_lk': states[:, :6], 'costates': states[:, 6:12],
            't': states[:, layout.index('t')], 'energy': states[:, layout.index('J1')],
            'accel': accel, 'mass': self.mass(states[:, layout.index('J1')]),
            'throttle': (np.minimum(magnitude / peak, 1.0) if peak > 0.0
                         else np.zeros_like(magnitude)),
        }
        if 'shadow' in self.compiled.functions:
            samples['shadow'] = self.shadow(k, states)
        return samples

    def mass(self, energy):
        """Mass [m0] after spending the canonical energy cost J1, 1/m = 1/m0 + J1/P."""
        if self.power_w is None:
            return np.full_like(energy, np.nan)
        units = self.spec.units
        j1_si = energy * units.energy_cost_m2_s3
        return 1.0 / (1.0 + units.mass_kg * j1_si / self.power_w)

    def thrust_arcs(self):
        """None: the power-limited thrust is continuous (no arcs)."""
        return None

    def sample_in_s(self, count):
        """None: power-limited extremals are integrated in K."""
        return None

    def penumbrae(self):
        """
        List the passages through the shadow's penumbra [(K_in, K_out)] [rad]: 0 < nu < 1.

        Found on the integrator's steps (`certificate.penumbra_passages`); [] without a
        shadow.
        """
        if 'shadow' not in self.compiled.functions:
            return []
        g = self.geometry
        outcome = self._departure().propagate_until(g.kf, max_steps=g.max_steps, c_output=True)
        check_outcome(outcome, 'power-limited extremal')
        dense = outcome[4]
        k_grid = np.append(dense.times[:-1], g.kf)
        return certificate.penumbra_passages(k_grid, self.shadow(k_grid, dense(k_grid)))

    def control_history(self, samples_per_revolution):
        """
        Return the acceleration history [m/s^2, RTN] uniform in K, flown to the end.

        Without a shadow one spline over the transfer. With one the acceleration (nu times
        that of the full power) falls to zero across each penumbra within minutes: the
        transfer is cut at the penumbrae's bounds (`certificate.smooth_stretches`), each piece
        a spline of its own, one in a penumbra of at least PENUMBRA_SAMPLES samples.
        """
        g = self.geometry
        penumbrae = self.penumbrae()
        if not penumbrae:
            revolutions = (g.kf - g.k0) / (2.0 * math.pi)
            count = max(certificate.SPLINE_DEGREE + 1,
                        int(math.ceil(samples_per_revolution * revolutions)) + 1)
            history = self.profile_at(np.linspace(g.k0, g.kf, count))
            return certificate.control_from_acceleration(history.time_s,
                                                         history.accel_rtn_m_s2)
        arcs = []
        for k_start, k_end, penumbra in certificate.smooth_stretches([(g.k0, g.kf)], penumbrae):
            count = certificate.stretch_samples(k_start, k_end, penumbra, samples_per_revolution,
                                                PENUMBRA_SAMPLES)
            history = self.profile_at(np.linspace(k_start, k_end, count + 1))
            arcs.append(certificate.ControlArc(history.time_s, history.accel_rtn_m_s2))
        return certificate.ControlHistory(tuple(arcs), float(arcs[-1].time_s[-1]))


class PowerLimited(contract.Problem):
    """
    The power-limited problem: continuation from zero costates (the Kepler orbit).

    Warm costates are first corrected by Newton alone on the final problem; only when that
    fails does the continuation start from them. With an integrator tolerance finer than the
    continuation's, the stage runs at the coarse one and a Newton polish ends it.
    """

    name = 'power_limited'
    requires_thruster = False

    def unknown_names(self):
        """Return the costates of the free elements, then K_f and l_t of a variant."""
        return self._end().unknowns

    def costate_names(self):
        """Return the six costates of (p, ex, ey, ix, iy, L_K)."""
        return integrators.COSTATES

    def condition_names(self):
        """Return the terminal conditions: elements, L_K or l_LK, and H, t of a variant."""
        return self._end().rows

    def _end(self):
        geometry = Geometry(self.spec)
        return end_conditions.EndConditions(
            self.spec, geometry, [integrators.COSTATES[i] for i in geometry.free])

    def trajectory(self, costates, k_final=None, l_t=None):
        """Return the PowerLimitedTrajectory of these six costates (K_f, l_t of a variant)."""
        return PowerLimitedTrajectory(self.spec, costates, costate_scale(self.spec), k_final,
                                      l_t)

    def solve(self, run, warm):
        """Solve the power-limited problem, then free its end when the spec says so."""
        paper = end_conditions.paper(self.spec)
        result, costates = self.solve_stage(run, warm, final=paper)
        k_final = l_t = None
        if result.converged and not paper:
            free = Geometry(self.spec).free
            result, problem, free_costates = end_conditions.free_end_stage(
                run, PowerLimitedEnd, costates[free])
            costates = problem.full_costates(free_costates)
            _, k_final, l_t = problem.conditions.split(result.z)
            l_t = l_t if problem.conditions.time_costate else None
        return run.solution(result.converged, result.status, run.message(result, self.name),
                            result.max_residual, result.tau, costates,
                            self.trajectory(costates, k_final, l_t))

    def solve_stage(self, run, warm, final):
        """
        Run the power-limited stage from zero (or warm) costates; polish it when final.

        :return: (ContinuationResult, the six initial costates reached).
        """
        problem = run.problem(PowerLimitedProblem)
        free = problem.geometry.free
        z0 = np.zeros(len(free)) if warm is None else np.asarray(warm, dtype=float)[free]
        if warm is not None:
            newton_problem = run.problem(PowerLimitedProblem, coarse=not final)
            result = run.continue_stage('warm_start', newton_problem,
                                        newton_problem.fixed_target(), z0,
                                        None if final else run.stage_end_tolerance())
            if result.converged or result.status in ('cancelled', 'time_budget'):
                return result, newton_problem.full_costates(result.z)
        try:
            system = problem.homotopy(z0)
        except integrators.IntegrationError as error:
            return (end_conditions.start_failed(run, z0, error, 'power_limited'),
                    problem.full_costates(z0))
        result = run.continue_stage('power_limited', problem, system, z0,
                                    run.stage_end_tolerance())
        if result.converged and run.polish and final:
            problem = run.problem(PowerLimitedProblem, coarse=False)
            result = run.continue_stage('polish', problem, problem.fixed_target(), result.z,
                                        None, start=continuation.polish_start(result))
        return result, problem.full_costates(result.z)
