"""
Constant-thrust problems: fuel-optimal ("OT") and minimum-time, by continuation from OM.

Unknowns z = (lambda0, l_m0) (canonical; reduced to (l_p, l_ex, l_ey, l_m) for coplanar
transfers); terminal conditions: the target elements, L_K(Kf) = 0 and l_m(Kf) = 0
(docs/method.md, section 4). Both problems start from the power-limited solution with
sigma = T c, extended with l_m0 = 0, and follow one homotopy in tau of the Hamiltonian

    H(tau) = (1 - w) H1 + w H2(delta),      H1 = sigma k A.A,  H2 = delta T k1 S,

whose canonical equations (symbolic derivatives, delta held fixed, then delta = delta(S))
are exactly the power-limited extremals at w = 0 (the mass and l_m are then constant, so the
OM solution with l_m0 = 0 solves the start exactly) and the constant-thrust extremals at
w = 1. This replaces the printed eq. 30 of Petukhov (2019), which freezes the mass
(docs/method.md#the-printed-equations), by a homotopy that is canonical at every tau.

Stage 1 (both problems): w = tau and, for fuel-optimal, eps = 1 - tau + eps1 tau (eq. 26).
Stage 2 (fuel-optimal, when solver.final_smoothing < solver.smoothing): w = 1 and
eps = eps1 + (eps2 - eps1) tau, with eps_S scaled like eps^2, so that the switches become
sharp enough to be flown on/off (docs/method.md#a-smoothed-switch-is-not-a-flyable-control).

Fuel-optimal extremals are integrated in the regularised variable s, dK/ds =
sqrt(S^2 + eps_S), up to the event K(s) = Kf; the Jacobian of the terminal values is corrected
for the moving end point: dy/dz = Phi_y - F_y (dK/dz) / (dK/ds)
(docs/method.md#the-end-point-moves).
Minimum-time extremals have no switches and are integrated in K.
"""

import dataclasses
import math
import time

import numpy as np

from . import certificate, continuation, contract, end_conditions, forces, integrators
from .integrators import reset
from .power_limited import costate_scale, Geometry, PowerLimited

PATH_SMOOTHING = 1e-2
"""Smoothing eps at which a fixed-time, free-range and free-longitude solve moves its flight
time and range: the continuation in the flight time (`FuelOptimal._from_fastest`) and the
guide's end conditions (`ConstantThrust._smooth_end`). The coast arcs open over a wider range
of flight times than at solver.smoothing, in fewer steps (measured in docs/validation.md,
"The cheapest transfer in a given time", and docs/benchmarks.md, "The guide's end conditions
at the path's smoothing")."""
HELD_RANGE_STAGE = 'time_at_range'
"""Label of the guide's end-conditions stage with the range held at the guide's: the flight
time and the longitude move (`ConstantThrust._smooth_end`)."""
HELD_SHARPENING_STAGE = 'sharpen_at_range'
"""Label of the sharpening at the guide's range, down to solver.smoothing, before the range is
freed (`ConstantThrust._free_the_range`)."""
GUIDE_RATIO = 0.88
"""Largest rms acceleration of the power-limited optimum, over T/m0, at which it guides a
fixed-time, free-range fuel-optimal solve (`ConstantThrust._free_end`); above it the solve
starts from the fastest transfer. Measured (docs/validation.md, "The cheapest transfer in a
given time"): 0.99, 0.91 on the GTO data at 60 and 65 days (the path answers, the guide's
range is 4 and 2 revolutions too long there), 0.85, 0.74, 0.66 at 70, 80, 90 days, 0.81 on
the 80-revolution data at 99.395 days."""
SHARPENING_FACTOR = 0.01
"""Factor of the smoothing between two corrections of the sharpening after the continuation
in the flight time or the end conditions (down to solver.final_smoothing), and of its
inverse when a neighbour is smoothed back: two decades per correction converge in the same
steps as one did (docs/benchmarks.md, "Two decades per sharpening correction")."""
SHARP_SMOOTHING = 1e-5
"""Below this smoothing the corrections of the sharpening (and of a neighbour's smoothing
back) propagate at SHARP_TOLERANCE instead of the continuation's tolerance."""
SHARP_TOLERANCE = 1e-12
"""Integrator tolerance of the corrections at a smoothing below SHARP_SMOOTHING (or the
requested one when coarser): at 1e-10 the correction from eps = 1e-8 to 1e-9 of the GTO
transfer in 65 days stalls (19 propagations with variational equations, 145 s), at 1e-12 it
converges with 2 (16 s); docs/validation.md, "The cheapest transfer in a given time"
(where the correction to 1e-6 at 1e-10 is measured too: hence SHARP_SMOOTHING 1e-5)."""
S_LIMIT = 1e15
"""Upper bound of the regularised variable s: the event K(s) = Kf always comes first."""
LM_INDEX = 6
"""Index of l_m among the seven costates (lambda, l_m)."""
COSTATES = integrators.COSTATES + ('l_m',)
"""The seven costates of the constant-thrust problems, in the order of Solution.costates."""
THRUST_SCREEN_FACTOR = 3.0
"""A constant-thrust transfer is refused at once when the power-limited transfer over the same
angular range needs an rms acceleration above this multiple of T/m0. The power-limited
extremal minimises the integral of a^2 dt, which a flyable transfer (|a| <= T/m) can only
raise; the factor leaves room for a longer flight time and the mass loss. Below it, an
infeasible transfer ends as a stalled continuation instead."""


class ConstantThrustProblem:
    """
    Shooting function of the blended constant-thrust problem for one TransferSpec.

    :param throttle_form: 'full' (minimum time) or a smoothing of `dynamics.SWITCH_SMOOTHINGS`.
    :param regularised: integrate in s, dK/ds = sqrt(S^2 + eps_S), up to the event K = Kf.
    :param sky: with the forces that depend on time (the end conditions' stage), else with
        the steady ones only (the stages before it: docs/method.md#time-as-a-state).
    """

    def __init__(self, spec, sigma, throttle_form, regularised, homotopy=None, timed=False,
                 sky=False):
        self.spec = spec
        self.geometry = Geometry(spec)
        self.perturbations = self.geometry.perturbations if sky else self.geometry.steady
        self.clocked = integrators.clocked(self.perturbations)
        self.initial_time_costate = 0.0  # l_t(K0) of a clocked system
        self.form = throttle_form
        self.regularised = regularised
        self.homotopy = spec.solver['homotopy'] if homotopy is None else homotopy
        self.timed = timed
        units, craft = spec.units, spec.spacecraft
        self.free = self.geometry.free + [LM_INDEX]
        self.layout = layout = integrators.constant_thrust_layout(regularised, self.perturbations,
                                                                  timed=timed)
        self.rows = layout.index([integrators.STATES[i] for i in self.geometry.free] + ['l_m'])
        self.pars = dict.fromkeys(layout.parameters, 0.0)
        self.pars.update(sigma=sigma, thrust=craft.thrust_n / units.force_n,
                         exhaust_velocity=units.exhaust_velocity(craft.isp_s),
                         k_final=self.geometry.kf, **self.geometry.force_values)
        self.target = np.append(self.geometry.xf[self.geometry.free], 0.0)  # l_m(Kf) = 0
        self.last_steps = 0
        self.interrupt = integrators.NO_INTERRUPT

    @property
    def compiled(self):
        """
        Return the variational integrator, built (or loaded from the cache) at first use.

        Not when the problem is built: a correction that carries its Jacobian from an earlier
        stage (`ConstantThrust._sharpen_to`), or a polish that starts from the stage's, may
        propagate without variational equations throughout.
        """
        return integrators.constant_thrust_variational(
            self.spec.solver['integrator_tolerance'], self.form, self.regularised,
            self.homotopy, self.perturbations, self.timed)

    def set_stage(self, w0, w1, eps0, eps1, eps_s0, eps_s1):
        """Choose the homotopy path: w = w0 + w1 tau, eps = eps0 + eps1 tau, eps_S."""
        self.pars.update(w0=w0, w1=w1, eps0=eps0, eps1=eps1, eps_s0=eps_s0, eps_s1=eps_s1)

    def parameters(self, tau):
        """Runtime parameter vector at continuation parameter tau."""
        return self.layout.par_values({**self.pars, 'tau': tau})

    def full_costates(self, z):
        """Seven costates (lambda, l_m) from the unknowns z."""
        costates = np.zeros(7)
        costates[self.free] = z
        return costates

    def initial_values(self, costates):
        """Name -> value at departure: x0, m0 = 1, the costates, K0 (in s) and t = 0."""
        g = self.geometry
        values = dict(zip(integrators.STATES + ('m',) + COSTATES,
                          np.concatenate([g.x0, [1.0], costates])))
        values.update(K=g.k0, t=0.0, l_t=self.initial_time_costate)
        return values

    def start(self):
        """Independent variable at departure: s = 0, or K0 when integrated in K."""
        return 0.0 if self.regularised else self.geometry.k0

    def shoot(self, z, tau):
        """Terminal values y = (x(Kf)[free], l_m(Kf)), dy/dz and dy/dtau."""
        layout = self.layout
        final, phi, _ = self.propagate_variations(self.full_costates(z), self.parameters(tau))
        columns = [layout.arguments.index(COSTATES[i]) for i in self.free]
        jac = phi[np.ix_(self.rows, columns)]
        return final[self.rows], jac, phi[self.rows, layout.arguments.index('tau')]

    def terminal(self, z, tau):
        """Return the terminal values y alone, without variational equations (cheaper)."""
        return self.propagate_extremal(self.full_costates(z), self.parameters(tau))[self.rows]

    def propagate_variations(self, costates, pars):
        """
        Propagate the extremal of seven costates with its variations to K = Kf.

        :return: (final state, its sensitivities to the layout's arguments at K = Kf, in s
            corrected for the moving end point, and the rates d state/dK there in s, else
            None).
        """
        layout = self.compiled.layout
        ta = reset(self.compiled.integrator, layout.initial_state(self.initial_values(costates)),
                   self.start(), pars)
        self.last_steps = self._propagate(ta)
        final = ta.state[:len(layout.states)].copy()
        phi = layout.sensitivities(ta.state)
        if not self.regularised:
            return final, phi, None
        rhs = self.compiled.functions['rhs']
        rate = rhs(final, pars=integrators.function_pars(rhs, pars))
        k_row = layout.index('K')
        return final, phi - np.outer(rate, phi[k_row]) / rate[k_row], rate / rate[k_row]

    def propagate_extremal(self, costates, pars):
        """Propagate the extremal alone (no variations, time quadrature) to K = Kf: its state."""
        compiled = integrators.constant_thrust_extremal(
            self.spec.solver['integrator_tolerance'], self.form, self.regularised, self.homotopy,
            self.perturbations, self.timed)
        reset(compiled.integrator, compiled.layout.initial_state(self.initial_values(costates)),
              self.start(), pars)
        self._propagate(compiled.integrator)
        return compiled.integrator.state.copy()

    def _propagate(self, ta):
        """Propagate a reset integrator to K = Kf (event in s, or end time in K); steps taken."""
        g = self.geometry
        max_steps = g.max_steps_to(self.pars['k_final'])  # a free range may be longer
        if self.regularised:
            outcome = ta.propagate_until(S_LIMIT, max_steps=max_steps, callback=self.interrupt)
            if int(outcome[0]) != -1:
                raise integrators.IntegrationError(
                    f'fuel-optimal propagation ended with {outcome[0]} before K = Kf')
        else:
            outcome = ta.propagate_until(self.pars['k_final'], max_steps=max_steps,
                                         callback=self.interrupt)
            integrators.check_outcome(outcome, 'minimum-time propagation')
        return outcome[3]

    def system(self):
        """Return the continuation system: f = y - y_target with df/dz and df/dtau."""
        return _FixedTargetSystem(self)


class ConstantThrustEnd(ConstantThrustProblem):
    """
    Shooting function of a constant-thrust problem with the spec's end conditions.

    Built at the end of the homotopy (`path`, frozen by `final_path`) with the Hamiltonian
    homotopy, which equals Petukhov's eq. 30 there (w = 1). The unknowns and the residual
    are those of `end_conditions.EndConditions`.
    """

    def __init__(self, spec, sigma, throttle_form, regularised, path):
        timed = spec.time_of_flight_days is not None
        super().__init__(spec, sigma, throttle_form, regularised, 'hamiltonian', timed, sky=True)
        self.set_stage(*path)
        self.conditions = end_conditions.EndConditions(spec, self.geometry,
                                                       [COSTATES[i] for i in self.free])
        self.end_function = integrators.constant_thrust_end(throttle_form, self.perturbations,
                                                            timed)
        self.gradient_names = (integrators.STATES + ('m',) + COSTATES
                               + (integrators.CLOCK_STATES if self.clocked else ()))
        self.geometry.max_steps *= 2  # room for a longer range than the guess
        self.smooth_in_range = smooth_in_range(throttle_form)

    def end_state(self, z):
        """Propagate the unknowns z to K_f: an `end_conditions.EndState`."""
        costates, pars = self._set_end(z)
        final, phi, k_rates = self.propagate_variations(self.full_costates(costates), pars)
        if k_rates is None:  # integrated in K: the rates are the right-hand side itself
            rhs = self.compiled.functions['rhs']
            k_rates = rhs(final, pars=integrators.function_pars(rhs, pars),
                          time=self.pars['k_final'])
        return end_conditions.EndState(self.layout, final, phi, k_rates,
                                       self.pars['k_final'],
                                       self._end_values(self.layout, final, pars),
                                       self.gradient_names)

    def _set_end(self, z):
        """Set K_f and l_t of the unknowns z; return (free costates, parameter vector)."""
        costates, k_final, l_t = self.conditions.split(z)
        self.pars.update(k_final=k_final)
        if self.clocked:
            self.initial_time_costate = l_t
        elif self.timed:
            self.pars[integrators.TIME_COSTATE] = l_t
        return costates, self.parameters(1.0)

    def _end_values(self, layout, final, pars):
        """(H, its gradient, dH/dK, dt/dK) at the final state."""
        ends = final[layout.index(self.gradient_names)]
        return self.end_function(np.append(ends, self.pars['k_final']),
                                 pars=integrators.function_pars(self.end_function, pars))

    def shoot(self, z):
        """Terminal residual R(z) and dR/dz of the end conditions."""
        return self.conditions.residual(self.end_state(z))

    def terminal_residual(self, z):
        """Terminal residual R(z) alone, from the extremal without variational equations."""
        return self.conditions.values(self.terminal_state(z))[0]

    def terminal_state(self, z):
        """Propagate z to K_f without variational equations: an `end_conditions.EndState`."""
        costates, pars = self._set_end(z)
        final = self.propagate_extremal(self.full_costates(costates), pars)
        layout = integrators.constant_thrust_layout(self.regularised, self.perturbations,
                                                    quadrature=True, timed=self.timed)
        return end_conditions.EndState(layout, final, None, None, self.pars['k_final'],
                                       self._end_values(layout, final, pars),
                                       self.gradient_names)

    def system(self, z_start, final=False, jacobian=None):
        """
        Return the residual homotopy from z_start (final: Newton on R = 0 alone).

        :param jacobian: dR/dz near z_start, carried from an earlier stage
            (`end_conditions.ResidualHomotopy`), or None: evaluated at z_start.
        """
        return end_conditions.ResidualHomotopy(self.shoot, self.terminal_residual, z_start,
                                               final, jacobian)

    def solved(self, z):
        """Set K_f, l_t and the geometry of the unknowns z (for the trajectory)."""
        self._set_end(z)
        self.geometry = Geometry(self.spec, self.pars['k_final'])
        return self


class _FixedTargetSystem:
    """Callable (z, tau) -> (f, df/dz, df/dtau) of `continuation`, and its `residual`."""

    def __init__(self, problem):
        self.problem = problem
        self.size = len(problem.free)

    def __call__(self, z, tau):
        try:
            y, jac, y_tau = self.problem.shoot(z, tau)
        except integrators.IntegrationError:
            nan = np.full(self.size, np.nan)
            return nan, np.full((self.size, self.size), np.nan), nan
        return y - self.problem.target, jac, y_tau

    def residual(self, z, tau):
        try:
            return self.problem.terminal(z, tau) - self.problem.target
        except integrators.IntegrationError:
            return np.full(self.size, np.nan)


class ConstantThrustTrajectory(contract.Extremal):
    """The constant-thrust extremal of given costates at the end of the homotopy."""

    def __init__(self, problem, costates):
        self.spec = problem.spec
        self.geometry = problem.geometry
        self.regularised = problem.regularised
        self.pars = problem.parameters(1.0)
        self.values = dict(zip(problem.layout.parameters, self.pars))
        self.costates = np.asarray(costates, dtype=float)
        self.compiled = integrators.constant_thrust_extremal(
            self.spec.solver['integrator_tolerance'], problem.form, problem.regularised,
            problem.homotopy, problem.perturbations, problem.timed)
        self.clocked = problem.clocked
        self.shadowed = bool(forces.thrust_factors(forces.by_names(problem.perturbations)))
        if problem.form != 'full':  # eps = eps0 + eps1 tau, at tau = 1
            self.smoothing = float(problem.pars['eps0'] + problem.pars['eps1'])
        if problem.clocked:
            self.time_costate = problem.initial_time_costate
        else:
            self.time_costate = (problem.pars[integrators.TIME_COSTATE] if problem.timed
                                 else None)
        self.start = problem.start()
        self.initial_state = self.compiled.layout.initial_state(
            problem.initial_values(self.costates))
        self._dense = None

    def _column(self, name):
        return self.compiled.layout.index(name)

    def _propagate(self):
        """Dense output of the whole extremal (cached): heyoka continuous output in s or K."""
        if self._dense is None:
            g = self.geometry
            ta = reset(self.compiled.integrator, self.initial_state, self.start, self.pars)
            end = S_LIMIT if self.regularised else g.kf
            outcome = ta.propagate_until(end, max_steps=g.max_steps, c_output=True)
            expected = -1 if self.regularised else int(integrators.hy.taylor_outcome.time_limit)
            if int(outcome[0]) != expected:
                raise integrators.IntegrationError(f'extremal stopped with {outcome[0]}')
            dense, end = outcome[4], ta.time
            grid = np.append(dense.times[:-1], end)
            k_grid = dense(grid)[:, self._column('K')] if self.regularised else grid
            self._dense = (dense, end, grid, k_grid)
        return self._dense[:2]

    def _step_grid(self):
        """Independent variable at the integrator's steps, and K there (K-mode: K twice)."""
        self._propagate()
        return self._dense[2], self._dense[3]

    def _states_at(self, k):
        """States at longitudes k: invert K(s) on the dense output when in s."""
        dense, end = self._propagate()
        k = np.asarray(k, dtype=float)
        if not self.regularised:
            return dense(k), k
        grid, k_grid = self._step_grid()
        s = np.interp(k, k_grid, grid)
        for _ in range(4):
            states = dense(np.clip(s, 0.0, end))
            s = s - (states[:, self._column('K')] - k) / self._stretch(states)
        return dense(np.clip(s, 0.0, end)), k

    def _stretch(self, states):
        """dK/ds = sqrt(S^2 + eps_S) at the given states."""
        switching = self._evaluate_outputs(states)[0]
        p = self.values
        eps = p['eps0'] + p['eps1']
        return np.sqrt(switching ** 2 + p['eps_s0'] + p['eps_s1'] * eps ** 2)

    def _evaluate_outputs(self, states, k=None):
        """(S, delta, u_r, u_t, u_n) at states (in K: at the longitudes k)."""
        outputs = self.compiled.functions['outputs']
        # the outputs read every state but the time quadrature (clocked: every state)
        n = len(self.compiled.layout.states) if self.clocked else self._column('t')
        pars = integrators.function_pars(outputs, self.pars, len(states))
        if self.regularised:
            return outputs(states[:, :n].T.copy(), pars=pars)
        return outputs(states[:, :n].T.copy(), pars=pars, time=np.asarray(k))

    def sample(self, k):
        """Canonical histories at longitudes k: states, t, accel, mass, throttle, S."""
        states, k = self._states_at(k)
        switching, throttle, *direction = self._evaluate_outputs(states, k)
        shadow = direction[3] if len(direction) > 3 else None  # a transfer with eclipses
        direction = direction[:3]
        mass = states[:, self._column('m')]
        force = throttle * self.values['thrust'] * (1.0 if shadow is None else shadow)
        accel = (force / mass)[:, None] * np.array(direction).T
        costates = states[:, self.compiled.layout.index(COSTATES)]
        samples = {'k': k, 'mee_lk': states[:, :6], 'costates': costates,
                   't': states[:, self._column('t')], 'accel': accel, 'mass': mass,
                   'throttle': throttle, 'switching': switching}
        if shadow is not None:
            samples['shadow'] = shadow
        return samples

    def thrust_arcs(self):
        """
        List the thrust arcs [(K_start, K_end)] [rad]: where S > 0.

        Sign changes of S are looked for between the integrator's steps in s (the
        regularisation crowds steps around every switch, so none is stepped over) and
        located by Brent's method on the dense output, to the integrator's accuracy.
        Minimum-time extremals (in K, full throttle) have one arc, the whole transfer.
        """
        g = self.geometry
        if not self.regularised:
            return [(g.k0, g.kf)]
        from scipy.optimize import brentq  # 0.3-1 s to import: only here, not at start-up
        dense, _ = self._propagate()
        grid, _ = self._step_grid()
        on = self._switching(dense(grid)) > 0.0
        edges = []
        for i in np.flatnonzero(on[1:] != on[:-1]):
            s = brentq(lambda s: self._switching(dense(np.array([s])))[0], grid[i],
                       grid[i + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps)
            edges.append(float(dense(np.array([s]))[0, self._column('K')]))
        bounds = ([g.k0] if on[0] else []) + edges + ([g.kf] if on[-1] else [])
        return list(zip(bounds[0::2], bounds[1::2]))

    def _switching(self, states):
        """Return the switching function S at states of the regularised extremal."""
        return self._evaluate_outputs(states)[0]

    def sample_in_s(self, count):
        """
        Sample S, the throttle and K uniformly in the regularised variable s (fuel-optimal).

        s is the solver's independent variable, dK/ds = sqrt(S^2 + eps_S), s = 0 at
        departure; the samples come from the dense output of the extremal (for the
        switching-function figures and switching.csv).

        :param count: number of samples from s = 0 to the final s (K = Kf), count >= 2.
        :return: dict of 's', 'k' [rad], 'switching' S and 'throttle' (arrays of count), or
            None when the extremal is integrated in K (minimum time: no s).
        """
        if not self.regularised:
            return None
        dense, end = self._propagate()
        s = np.linspace(0.0, end, count)
        states = dense(s)
        switching, throttle, *_ = self._evaluate_outputs(states)
        return {'s': s, 'k': states[:, self._column('K')], 'switching': switching,
                'throttle': throttle}

    def penumbrae(self):
        """
        List the passages through the shadow's penumbra [(K_in, K_out)] [rad]: 0 < nu < 1.

        The integrator's steps end at the levels just outside each contact of the smoothed
        shadow (`integrators.edge_events`), where nu is 0 or 1 to 1e-13: a passage runs from
        the last step before nu leaves 0 or 1 to the first step after it is back at 0 or 1
        (`certificate.penumbra_passages`). [] without a shadow.
        """
        if not self.shadowed:
            return []
        dense, _ = self._propagate()
        grid, k_grid = self._step_grid()
        return certificate.penumbra_passages(k_grid,
                                             self._evaluate_outputs(dense(grid), k_grid)[5])

    def control_history(self, samples_per_revolution):
        """
        Sample the bang-bang control as thrust-force arcs [N, RTN] for the certificate.

        The throttle is exactly on or off: on between consecutive zeros of the switching
        function (`thrust_arcs`), off elsewhere, whatever the smoothing of the solver. The
        direction is A/|A| of the extremal, the force the full thrust; the mass is left to
        the re-propagation. With a shadow, each thrust arc is cut at the bounds of the
        penumbrae it crosses (`certificate.smooth_stretches`), each piece a spline of its own,
        one in a penumbra of at least `certificate.PENUMBRA_SAMPLES` samples.
        """
        craft = self.spec.spacecraft
        arcs = []
        for k_start, k_end, penumbra in certificate.smooth_stretches(self.thrust_arcs(),
                                                                     self.penumbrae()):
            count = certificate.stretch_samples(k_start, k_end, penumbra, samples_per_revolution)
            history = self.profile_at(np.linspace(k_start, k_end, count + 1))
            if 'shadow' in history.columns:  # the direction where the shadow cuts the thrust
                states, k = self._states_at(history.k_rad)
                direction = np.array(self._evaluate_outputs(states, k)[2:5]).T
            else:
                accel = history.accel_rtn_m_s2
                direction = accel / np.linalg.norm(accel, axis=1)[:, None]
            arcs.append(certificate.ControlArc(history.time_s, craft.thrust_n * direction))
        duration = self.profile_at([self.geometry.kf]).time_s[-1]
        return certificate.control_from_thrust_arcs(arcs, duration, craft.exhaust_velocity_m_s,
                                                    craft.mass_kg)


class ConstantThrust(contract.Problem):
    """
    What the fuel-optimal and minimum-time problems share: start, screen, stages, polish.

    Subclasses give `regularised`, `throttle_form()` and `stages()`.
    """

    regularised = None

    def throttle_form(self):
        """'full' (delta = 1) or the smoothing of the throttle."""
        raise NotImplementedError

    def stages(self):
        """Homotopy stages [(label, (w0, w1, eps0, eps1, eps_s0, eps_s1))]."""
        raise NotImplementedError

    def shooting(self, spec):
        """Return the ConstantThrustProblem (shooting function) of this problem for `spec`."""
        return ConstantThrustProblem(spec, costate_scale(spec), self.throttle_form(),
                                     self.regularised)

    def unknown_names(self):
        """Costates of the free elements, and l_m."""
        return tuple(COSTATES[i] for i in Geometry(self.spec).free + [LM_INDEX])

    def costate_names(self):
        """Return the seven costates (lambda, l_m)."""
        return COSTATES

    def condition_names(self):
        """Return the terminal conditions: elements, L_K or l_LK, l_m, and H, t of a variant."""
        return self._end().rows

    def _end(self):
        geometry = Geometry(self.spec)
        return end_conditions.EndConditions(
            self.spec, geometry, [COSTATES[i] for i in geometry.free + [LM_INDEX]])

    def trajectory(self, costates, k_final=None, l_t=None):
        """Return the extremal of these seven costates at the end of the homotopy (tau = 1)."""
        if end_conditions.paper(self.spec):
            problem = self.shooting(self.spec)
            problem.set_stage(*final_path(self.stages()[-1][1]))
        else:
            problem = self.end_shooting(self.spec)
            problem = problem.solved(problem.conditions.join(
                np.asarray(costates)[problem.free],
                problem.geometry.kf if k_final is None else k_final, l_t or 0.0))
        return ConstantThrustTrajectory(problem, costates)

    def solve(self, run, warm):
        """
        Solve from the power-limited solution (sigma = T c, l_m0 = 0) through the stages.

        Seven warm costates are corrected by Newton on the final problem; six start the
        power-limited stage; with end conditions past the paper's, the seven followed by
        K_f and l_t (`Solution.restart_costates`) start the end conditions' continuation
        directly; for a fixed time with the range and longitude free, they continue a
        stopped solve from its point (`_resume`) or a neighbour's at another time.
        """
        warm = None if warm is None else np.asarray(warm, dtype=float)
        extras = end_conditions.extra_count(self.spec)
        if warm is not None and extras == 2 and len(warm) == 9 and self._timed_free_end():
            solution = self._resume(run, warm)
            if solution.converged or solution.status in ('cancelled', 'time_budget'):
                return solution
            return self._free_end(run)
        if warm is not None and extras and len(warm) == len(COSTATES) + extras:
            solution = self._warm_end(run, warm)
            if solution is not None:
                return solution
            warm = warm[:len(COSTATES)]
        if warm is not None and len(warm) == len(COSTATES):
            return self._continue(run, warm, None)
        if warm is None and self._guided():
            return self._free_end(run)
        return self._from_power_limited(run, warm)

    def _free_end(self, run):
        """
        Solve a free range and longitude at a fixed time: guided, or from the fastest transfer.

        The power-limited search at the requested time comes first. When its optimum needs
        an rms acceleration of at most GUIDE_RATIO times T/m0, the thrust hardly binds and
        the power-limited range guides the solve (`_guided_solve`); nearer the minimum time
        (or when the guide fails) the path from the fastest transfer solves it
        (`_from_fastest`), which also refuses a request below the minimum time
        (docs/method.md, "The path in the flight time").
        """
        if not self._timed_free_end():
            solution = self._guided_solve(run)
            return self._from_power_limited(run, None) if solution is None else solution
        guide = PowerLimited(self.spec).solve(run, None)
        ratio = thrust_screen(self.spec, guide.trajectory)[0] if guide.converged else None
        run.stats['guide_ratio'] = ratio
        guided = ratio is not None and ratio <= GUIDE_RATIO
        if guided:
            solution = self._guided_solve(run, guide)
            if solution is not None:
                return solution
        return self._from_fastest(run, None if guided else guide)

    def _from_power_limited(self, run, warm):
        """Solve through the power-limited stage (from six warm costates, or none) and on."""
        result, costates = PowerLimited(self.spec).solve_stage(run, warm, final=False)
        trajectory = PowerLimited(self.spec).trajectory(costates)
        if not result.converged:
            return run.solution(False, result.status, run.message(result, PowerLimited.name),
                                result.max_residual, 0.0, costates, trajectory)
        ratio, refusal = thrust_screen(self.spec, trajectory)
        run.stats['thrust_screen_ratio'] = ratio
        if refusal is not None:
            return run.solution(False, 'infeasible', refusal, result.max_residual, 0.0,
                                np.append(costates, 0.0), trajectory)
        # Petukhov's eq. 30 starts from the costates of H = sigma k A.A / 2: twice ours.
        scale = 2.0 if self.spec.solver['homotopy'] == 'petukhov_eq30' else 1.0
        return self._continue(run, np.append(scale * costates, 0.0), self.stages())

    def _timed_free_end(self):
        """
        Tell whether the solve starts from the fastest transfer (`_from_fastest`).

        Not with a force that depends on time: its time costate is not constant, so the
        scaled minimum-time costates do not start the path; the power-limited search then
        guides the solve (`_guided_solve`).
        """
        return (self.spec.angular_range == 'free' == self.spec.final_longitude
                and not smooth_in_range(self.throttle_form())
                and not end_conditions.clocked(self.spec))

    def _guided(self):
        """Tell whether the revolutions come from the power-limited search (`_guided_solve`)."""
        return (self.spec.angular_range == 'free' == self.spec.final_longitude
                and not smooth_in_range(self.throttle_form()))

    def _from_fastest(self, run, guide):
        """
        Solve a free range and longitude at a fixed time from the fastest transfer.

        The minimum-time transfer over free revolutions is solved first (a request below its
        flight time is refused as infeasible); the flight time is then continued from there
        to the requested one at PATH_SMOOTHING, the range in proportion, and the revolutions
        searched there (`solver.Run.follow_flight_time`), the switches sharpened to
        solver.final_smoothing (the range found held down to solver.smoothing,
        `_hold_the_range`) and the result polished (docs/method.md, "The path in the flight
        time").

        :param guide: the power-limited Solution of this spec that guides the solve when a
            step of the path fails (`_guided_solve`), or None: no such fallback (the guide
            was tried first).
        """
        fastest_spec = dataclasses.replace(self.spec, problem=MinimumTime.name,
                                           time_of_flight_days=None)
        fastest = MinimumTime(fastest_spec).solve(run.step(fastest_spec), None)
        run.progress_detail.clear()
        if not fastest.converged:
            return run.solution(False, fastest.status,
                                f'{MinimumTime.name} stage of {self.name}: {fastest.message}',
                                fastest.max_residual, 0.0, fastest.costates,
                                fastest.trajectory)
        days = self.spec.units.time_s / 86400.0
        geometry = fastest.trajectory.geometry
        fastest_days = float(fastest.trajectory.sample([geometry.kf])['t'][-1]) * days
        run.stats['minimum_time'] = {
            'time_of_flight_days': fastest_days,
            'initial_mass_kg': self.spec.spacecraft.mass_kg,
            'final_mass_kg': float(fastest.trajectory.sample([geometry.kf])['mass'][-1]
                                   * self.spec.units.mass_kg),
            'revolutions': end_conditions.revolutions(geometry, geometry.kf)}
        requested = self.spec.time_of_flight_days
        if requested < fastest_days:
            flown = end_conditions.revolutions(geometry, geometry.kf)
            return run.solution(False, 'infeasible', (
                f'time_of_flight_days: {requested:g} days is infeasible: the fastest transfer '
                f'takes {fastest_days:.2f} days ({flown:.2f} revolutions at full thrust); '
                'raise time_of_flight_days or spacecraft.thrust_n'), fastest.max_residual,
                0.0, fastest.costates, fastest.trajectory)
        path = self._follow(run, fastest, max(PATH_SMOOTHING, self.spec.solver['final_smoothing']))
        if path.converged or path.status in ('cancelled', 'time_budget'):
            return path
        if guide is None:
            return path
        # A step of the path failed (docs/method.md, "The path in the flight time"): the
        # range then comes from the power-limited search.
        guided = self._guided_solve(run, guide)
        return path if guided is None else guided

    def _guided_solve(self, run, guide=None):
        """
        Solve a free range and longitude at a fixed time guided by the power-limited search.

        The power-limited problem with the same end conditions is searched over revolutions
        (`revolution_search`), and this problem solved by its stages from the range it
        returns, the end conditions (the longitude and the time) moved at PATH_SMOOTHING with
        that range held, the revolutions of this problem searched from there at
        PATH_SMOOTHING, and the switches sharpened with the range found held, then free
        (`_smooth_end`, `_end_stage`). None when a step does not converge (not when the
        solve is stopped).

        :param guide: the converged power-limited Solution of this spec, or None (solved
            here).
        """
        guide = PowerLimited(self.spec).solve(run, None) if guide is None else guide
        if not guide.converged:
            return None
        geometry = guide.trajectory.geometry
        guess = dataclasses.replace(self.spec, revolutions=end_conditions.revolutions(
            geometry, geometry.kf))
        guided = run.step(guess)
        guided.certify = run.certify
        solution = type(self)(guess)._from_power_limited(guided, None)
        if not (solution.converged or solution.status in ('cancelled', 'time_budget')):
            return None
        return dataclasses.replace(solution, spec=self.spec)

    def _resume(self, run, warm):
        """
        Continue a stopped fixed-time solve of a free range and longitude from its point.

        run.resume (`storage.SavedSolution.resume`) says where the point was. Stopped in the
        path in the flight time or the search after it, the path goes on from the point's
        own flight time at its smoothing (`_follow`); stopped in the end conditions or the
        sharpening, the correction that was running is made again at the point's smoothing
        and the sharpening goes on from there (`_sharpen`; at the guide's range, held at the
        point's K_f, `_free_the_range`). Without it (a neighbour's costates), or stopped
        elsewhere: `_from_neighbour`.
        """
        stage = None if run.resume is None else run.resume['stage']
        eps = None if run.resume is None else run.resume['smoothing']
        if stage in ('flight_time', 'revolution_search'):  # flight_time_path.STAGE, the search
            return self._follow(run, warm, eps)
        held = stage in (HELD_RANGE_STAGE, HELD_SHARPENING_STAGE)
        if stage not in (end_conditions.STAGE, 'sharpen_switches') and not held:
            return self._from_neighbour(run, warm)
        if held:  # the range held at the point's
            run.start_at(end_conditions.revolutions(Geometry(self.spec), warm[len(COSTATES)]))
        problem = self._sharpening_problem(run, eps, self._eps_s_scale(),
                                           held)
        z = problem.conditions.join(warm[problem.free], warm[len(COSTATES)],
                                    warm[len(COSTATES) + 1])
        solution = self._end_stage(run, problem, z, stage, eps, held)
        return dataclasses.replace(solution, spec=self.spec) if held else solution

    def _from_neighbour(self, run, warm):
        """
        Solve a free range and longitude at a fixed time from a neighbour at another time.

        The neighbour's restart costates (seven costates, K_f, l_t: a sweep's warm start)
        solve its own flight time at solver.final_smoothing; its switches are smoothed back
        to PATH_SMOOTHING there (eps multiplied by 100 per correction), and the flight time
        is then continued from it like the path from the fastest transfer (`_follow`).
        """
        solver = self.spec.solver
        eps_s_scale = self._eps_s_scale()
        eps, path_eps = solver['final_smoothing'], max(PATH_SMOOTHING, solver['final_smoothing'])
        problem = self._sharpening_problem(run, eps, eps_s_scale)
        conditions = problem.conditions
        warm = np.asarray(warm, dtype=float)
        z = conditions.join(warm[problem.free], warm[len(COSTATES)], warm[len(COSTATES) + 1])
        try:
            end = problem.terminal_state(z)
        except integrators.IntegrationError as error:
            result = end_conditions.start_failed(run, z, error, 'smooth_switches')
            return self._finish(run, result, problem, warm[:len(COSTATES)], 'warm_start')
        own_time = float(end.final[end.layout.states.index('t')])
        conditions.time_of_flight = own_time
        while eps < path_eps * (1.0 - 1e-9):
            eps = min(path_eps, eps / SHARPENING_FACTOR)
            if problem.spec.solver['integrator_tolerance'] != self._sharpening_tolerance(run, eps):
                problem = self._sharpening_problem(run, eps, eps_s_scale)
                conditions = problem.conditions
                conditions.time_of_flight = own_time
            problem.set_stage(1.0, 0.0, eps, 0.0, eps_s_scale * eps ** 2, 0.0)
            try:
                system = problem.system(z)
            except integrators.IntegrationError as error:
                result = end_conditions.start_failed(run, z, error, 'smooth_switches')
            else:
                result = run.continue_stage('smooth_switches', problem, system, z,
                                            run.stage_end_tolerance(), set_up=1)
            if not result.converged:
                return self._finish(run, result, problem.solved(result.z),
                                    problem.full_costates(conditions.split(result.z)[0]),
                                    'smooth_switches')
            z = result.z
        costates, k_final, l_t = conditions.split(z)
        return self._follow(run, np.concatenate([problem.full_costates(costates),
                                                 [k_final, l_t]]), path_eps)

    def _follow(self, run, start, eps):
        """
        Continue the flight time from `start` at the smoothing eps, sharpen, polish, finish.

        :param start: the minimum-time Solution, or the unknowns of a neighbour (solving its
            own flight time at eps).
        """
        eps_s_scale = self._eps_s_scale()
        problem = run.problem(lambda spec: self._end_at(spec, eps, eps_s_scale))
        if isinstance(start, np.ndarray):
            start = problem.conditions.join(start[problem.free], start[len(COSTATES)],
                                            start[len(COSTATES) + 1])
        result = run.follow_flight_time(problem, start)
        return self._hold_the_range(run, result, problem, eps)

    def _sharpen(self, run, result, problem, eps):
        """
        Sharpen the switches of an end-conditions solution at the smoothing eps, then polish.

        eps is divided by 1/SHARPENING_FACTOR per correction (a residual homotopy from the
        last solution) down to solver.final_smoothing, below SHARP_SMOOTHING at
        SHARP_TOLERANCE; the result is polished at the requested integrator tolerance and
        finished (certified when it converged).
        """
        solver = self.spec.solver
        result, problem, eps = self._sharpen_to(run, result, problem, eps,
                                                solver['final_smoothing'])
        label = run.stages[-1]['stage']
        if result.converged and run.polish:
            fine = run.problem(self.end_shooting, coarse=False)
            start = continuation.polish_start(result)
            try:
                polished = run.continue_stage('polish', fine, fine.system(result.z, final=True),
                                              result.z, None, start=start)
                if polished.status == 'start_failed':  # the stage's Jacobian was too stale
                    polished = run.continue_stage('polish', fine,
                                                  fine.system(result.z, final=True),
                                                  result.z, None)
            except integrators.IntegrationError as error:
                polished = end_conditions.start_failed(run, result.z, error, 'polish')
            result, problem, label = polished, fine, 'polish'
        if result.converged and problem.conditions.free_range:
            result = end_conditions.check_range_minimum(run, problem.conditions, result)
        problem = problem.solved(result.z)
        costates = problem.full_costates(problem.conditions.split(result.z)[0])
        return self._finish(run, result, problem, costates, label)

    def _sharpen_to(self, run, result, problem, eps, target, range_held=False):
        """
        Sharpen the switches from the smoothing eps down to target (`_sharpen`).

        :param range_held: the range of `problem` is held fixed (`_smooth_end`): the stages
            are labelled HELD_SHARPENING_STAGE.
        :return: (the last result, its shooting function, the smoothing reached).
        """
        eps_s_scale = self._eps_s_scale()
        label = HELD_SHARPENING_STAGE if range_held else 'sharpen_switches'
        while result.converged and eps > target * (1.0 + 1e-9):
            eps = max(target, eps * SHARPENING_FACTOR)
            if problem.spec.solver['integrator_tolerance'] != self._sharpening_tolerance(run, eps):
                problem = self._sharpening_problem(run, eps, eps_s_scale, range_held)
            problem.set_stage(1.0, 0.0, eps, 0.0, eps_s_scale * eps ** 2, 0.0)
            try:
                system = problem.system(result.z, jacobian=result.jacobian)
            except integrators.IntegrationError as error:  # stopped, or no propagation
                result = end_conditions.start_failed(run, result.z, error, label)
                break
            result = run.continue_stage(label, problem, system, result.z,
                                        run.stage_end_tolerance(), start=system.carried)
        return result, problem, eps

    def _ends_before_sharpening(self, plan):
        """
        Tell whether the end conditions' stage runs before the sharpening (`_end_smoothing`).

        A fuel-optimal transfer whose end is not the paper's, without a force that depends on
        time or a shadow (those are brought in by `end_conditions.free_end_stage`): its
        flight time and longitude move while the switches are still smooth, and the switches
        are then sharpened with the end conditions held (`_sharpen`), instead of moving them
        with the switches sharp (docs/validation.md, "The cheapest transfer in a given time").
        """
        return (plan is not None and len(plan) > 1 and self.regularised
                and not end_conditions.paper(self.spec)
                and not end_conditions.clocked(self.spec)
                and not end_conditions.shadow_smoothings(self.spec))

    def _end_smoothing(self):
        """
        Smoothing eps of the end conditions' stage before the sharpening (`_smooth_end`).

        At a fixed time with the range and the longitude free (the guide's route) the stage
        moves the flight time, as the path in the flight time does: at PATH_SMOOTHING, where
        a coast arc's edge moves smoothly with it (at solver.smoothing the stage of the GTO
        data at 80 days took 11 steps and rejected 12); else (a fixed range, or a fixed
        arrival longitude) at solver.smoothing.
        """
        solver = self.spec.solver
        if self._guided() and self.spec.time_of_flight_days is not None:
            return max(PATH_SMOOTHING, solver['smoothing'])
        return solver['smoothing']

    def _smooth_end(self, run, start):
        """
        Solve the end conditions at `_end_smoothing` from the paper's solution, sharpen.

        Above solver.smoothing (the guide's route) the range is held at the guide's while
        the flight time and the longitude move (HELD_RANGE_STAGE), the revolutions are then
        searched (`_end_stage`), and the range found is freed only at solver.smoothing
        (`_hold_the_range`): the troughs of the cost along the range
        at PATH_SMOOTHING are not those of the sharp switches (on the GTO data at 70 days
        the range freed at 1e-2 ends on a trough 93 g lighter, docs/benchmarks.md, "The
        guide's end conditions at the path's smoothing").
        """
        solver = self.spec.solver
        eps = self._end_smoothing()
        eps_s_scale = self._eps_s_scale()
        held = eps > solver['smoothing']
        label = HELD_RANGE_STAGE if held else end_conditions.STAGE
        problem = self._sharpening_problem(run, eps, eps_s_scale, held)
        conditions = problem.conditions
        z0 = conditions.join(start, conditions.geometry.kf, 0.0)
        return self._end_stage(run, problem, z0, label, eps, held)

    def _end_stage(self, run, problem, z, stage, eps, held):
        """
        Move the end conditions from z in `stage`, then free the range (held) or sharpen.

        After the time moved at the guide's range (HELD_RANGE_STAGE) the revolutions are
        searched there and the range found is held (`_hold_the_range`); after a sharpening
        at a held range (a resume in HELD_SHARPENING_STAGE) the range is freed.

        :return: the Solution of `_free_the_range` or `_sharpen`.
        """
        try:
            system = problem.system(z)
        except integrators.IntegrationError as error:
            result = end_conditions.start_failed(run, z, error, stage)
        else:
            result = run.continue_stage(stage, problem, system, z, run.stage_end_tolerance(),
                                        set_up=1)
        if not held:
            return self._sharpen(run, result, problem, eps)
        if result.converged and stage == HELD_RANGE_STAGE:  # searched from the guide's range
            free = self._sharpening_problem(run, eps, self._eps_s_scale())
            costates, k_final, l_t = problem.conditions.split(result.z)
            result = run.search_revolutions(free, free.conditions.join(costates, k_final, l_t))
            return self._hold_the_range(run, result, free, eps)
        return self._free_the_range(run, result, problem, eps)

    def _eps_s_scale(self):
        """Return eps_S / eps^2 of the spec (eps_S follows eps^2 in the sharpening)."""
        solver = self.spec.solver
        return solver['eps_s'] / solver['smoothing'] ** 2

    def _hold_the_range(self, run, result, problem, eps):
        """
        Hold the range a search found at eps, then sharpen there and free it (`_free_the_range`).

        The troughs of the cost along the range at PATH_SMOOTHING are not those of the sharp
        switches: the range found is held while the switches are sharpened to
        solver.smoothing, and freed only there (docs/method.md, "The path in the flight
        time").

        :param result: the free-range ContinuationResult of the search at eps.
        :param problem: the free-range shooting function at eps it solved.
        """
        if not result.converged:
            return self._sharpen(run, result, problem, eps)
        costates, k_final, l_t = problem.conditions.split(result.z)
        run.start_at(end_conditions.revolutions(problem.conditions.geometry, k_final))
        held = self._sharpening_problem(run, eps, self._eps_s_scale(), True)
        free, fixed = problem.conditions, held.conditions
        # The held rows and unknowns are the free ones but the K_f row (H~) and column: the
        # search's Jacobian at the trough, without them, is the held one there (the
        # sharpening starts from it, `_sharpen_to`).
        block = np.ix_([free.rows.index(row) for row in fixed.rows],
                       [free.unknowns.index(name) for name in fixed.unknowns])
        result = dataclasses.replace(result, z=fixed.join(costates, k_final, l_t),
                                     jacobian=result.jacobian[block])
        return dataclasses.replace(self._free_the_range(run, result, held, eps), spec=self.spec)

    def _free_the_range(self, run, result, problem, eps):
        """
        Sharpen a solution at the guide's range to solver.smoothing, free the range, go on.

        The range is freed by the end conditions' stage (a residual homotopy from the
        solution at the held range), then `_sharpen` goes on to solver.final_smoothing.
        """
        solver = self.spec.solver
        result, problem, eps = self._sharpen_to(run, result, problem, eps, solver['smoothing'],
                                                range_held=True)
        if result.converged:
            costates, k_final, l_t = problem.conditions.split(result.z)
            eps_s_scale = self._eps_s_scale()
            problem = self._sharpening_problem(run, eps, eps_s_scale)
            z = problem.conditions.join(costates, k_final, l_t)
            try:
                system = problem.system(z)
            except integrators.IntegrationError as error:
                result = end_conditions.start_failed(run, z, error, end_conditions.STAGE)
            else:
                result = run.continue_stage(end_conditions.STAGE, problem, system, z,
                                            run.stage_end_tolerance(), set_up=1)
        return self._sharpen(run, result, problem, eps)

    def _sharpening_tolerance(self, run, eps):
        """Integrator tolerance of a correction at the smoothing eps (SHARP_SMOOTHING)."""
        coarse = run.coarse.solver['integrator_tolerance']
        if eps < SHARP_SMOOTHING:
            return min(coarse, max(SHARP_TOLERANCE, self.spec.solver['integrator_tolerance']))
        return coarse

    def _sharpening_problem(self, run, eps, eps_s_scale, range_held=False):
        """
        Return the end-conditions shooting function at the smoothing eps, for corrections.

        :param range_held: with the range of the spec's revolutions held fixed.
        """
        tolerance = self._sharpening_tolerance(run, eps)

        def factory(spec):
            if range_held:
                spec = dataclasses.replace(spec, angular_range='fixed')
            return self._end_at(spec.with_solver(integrator_tolerance=tolerance), eps,
                                eps_s_scale)
        return run.problem(factory)

    def _end_at(self, spec, eps, eps_s_scale):
        """Return the end-conditions shooting function of `spec` at the smoothing eps."""
        return ConstantThrustEnd(spec, costate_scale(spec), self.throttle_form(),
                                 self.regularised,
                                 (1.0, 0.0, eps, 0.0, eps_s_scale * eps ** 2, 0.0))

    def end_shooting(self, spec):
        """Return the ConstantThrustEnd (shooting function of the end conditions) for `spec`."""
        return ConstantThrustEnd(spec, costate_scale(spec), self.throttle_form(),
                                 self.regularised, final_path(self.stages()[-1][1]))

    def _continue(self, run, warm, plan):
        """
        Constant-thrust stages from warm costates (plan None: Newton on the final problem).

        Then, when the spec's end conditions are not the paper's, the stage that frees the
        end; the certificate flies the solution reached.
        """
        paper = end_conditions.paper(self.spec)
        label, result, z = 'warm_start', None, None
        early = self._ends_before_sharpening(plan)
        if early:
            label, (w0, w1, eps0, _, eps_s0, eps_s1) = plan[0]
            plan = [(label, (w0, w1, eps0, self._end_smoothing() - eps0, eps_s0, eps_s1))]
        if plan is not None:
            problem = run.problem(self.shooting)
            z = warm[problem.free]
            for label, path in plan:
                problem.set_stage(*path)
                result = run.continue_stage(label, problem, problem.system(), z,
                                            run.stage_end_tolerance())
                if not result.converged:
                    break
                z = result.z
        if early and result.converged:
            return self._smooth_end(run, z)
        if result is None or (result.converged and run.polish and paper):
            problem = run.problem(self.shooting, coarse=False)
            problem.set_stage(*final_path(self.stages()[-1][1]))
            z = warm[problem.free] if z is None else z
            start = (continuation.polish_start(result)
                     if result is not None and result.converged else None)
            label = 'polish' if result is not None else label
            result = run.continue_stage(label, problem, problem.system(), z, None, start=start)
        costates = problem.full_costates(result.z)
        if result.converged and not paper:
            result, problem, free = end_conditions.free_end_stage(run, self.end_shooting,
                                                                  result.z)
            label = run.stages[-1]['stage']
            problem = problem.solved(result.z)
            costates = problem.full_costates(free)
        return self._finish(run, result, problem, costates, label)

    def _warm_end(self, run, warm):
        """
        Continue the end conditions from restart values; None when that does not converge.

        The residual homotopy R(z) - (1 - tau) R(z_warm) from the neighbour's solution: its
        only non-zero rows at tau = 0 are those the neighbour differs in (a fixed time, a
        thrust), so a near neighbour is reached in one step and a farther one in several.
        """
        problem = run.problem(self.end_shooting, coarse=False)
        extras = list(warm[len(COSTATES):])
        conditions = problem.conditions
        k_final = extras.pop(0) if conditions.free_range else conditions.geometry.kf
        l_t = extras.pop(0) if conditions.time_costate else 0.0
        z = conditions.join(warm[problem.free], k_final, l_t)
        try:
            system = problem.system(z)
        except integrators.IntegrationError:
            return None
        result = run.continue_stage('warm_start', problem, system, z, None)
        if not result.converged and result.status not in ('cancelled', 'time_budget'):
            return None
        if result.converged and conditions.free_range:
            result = end_conditions.check_range_minimum(run, conditions, result)
        problem = problem.solved(result.z)
        costates = problem.full_costates(conditions.split(result.z)[0])
        return self._finish(run, result, problem, costates, 'warm_start')

    def _finish(self, run, result, problem, costates, label):
        """Build the Solution of the last stage, certified when it converged."""
        solution = run.solution(result.converged, result.status, run.message(result, label),
                                result.max_residual, result.tau, costates,
                                ConstantThrustTrajectory(problem, costates), finish=False)
        if solution.converged and run.certify:
            started = time.perf_counter()
            solution.certificate = certificate.certify_solution(solution).as_dict()
            run.stats['certificate_time_s'] = time.perf_counter() - started
        solution.stats = run.finish()
        return solution


class FuelOptimal(ConstantThrust):
    """
    Maximum final mass at constant thrust: smoothed bang-bang throttle, integrated in s.

    Stage 1: w = tau, eps = 1 - tau + eps1 tau (Petukhov 2019, eq. 26); stage 2 (when
    solver.final_smoothing < solver.smoothing): w = 1, eps from eps1 to eps2, eps_S scaled
    like eps^2 so that the switches become sharp enough to be flown on/off.
    """

    name = 'fuel_optimal'
    regularised = True

    def throttle_form(self):
        """Return the smoothing of solver.smoothing_function."""
        return self.spec.solver['smoothing_function']

    def stages(self):
        """Return the blend to the smoothed fuel-optimal problem, then the switch sharpening."""
        s = self.spec.solver
        eps1, eps2 = s['smoothing'], s['final_smoothing']
        eps_s_scale = s['eps_s'] / eps1 ** 2
        result = [('power_limited_to_fuel_optimal',
                   (0.0, 1.0, 1.0, eps1 - 1.0, 0.0, eps_s_scale))]
        if eps2 < eps1:
            result.append(('sharpen_switches', (1.0, 0.0, eps1, eps2 - eps1, 0.0, eps_s_scale)))
        return result


class MinimumTime(ConstantThrust):
    """Minimum flight time at full thrust (delta = 1: no switches), integrated in K."""

    name = 'min_time'
    regularised = False
    minimises_time = True

    def throttle_form(self):
        """Full throttle throughout."""
        return 'full'

    def stages(self):
        """One stage: the blend w = tau from the power-limited Hamiltonian."""
        return [('power_limited_to_min_time', (0.0, 1.0, 1.0, 0.0, self.spec.solver['eps_s'],
                                               0.0))]


def smooth_in_range(throttle_form):
    """
    Tell whether the terminal residual is smooth enough in K_f to walk (revolution_search).

    Not with switches: the sharpened switches of the fuel-optimal throttle cross K_f as it
    moves, and the residual is then too steep in K_f (docs/method.md, section 9).
    """
    return throttle_form == 'full'


def final_path(path):
    """Freeze a path at its end point: a warm start or a polish is only corrected by Newton."""
    w0, w1, eps0, eps1, eps_s0, eps_s1 = path
    eps_final = eps0 + eps1
    return (w0 + w1, 0.0, eps_final, 0.0, eps_s0 + eps_s1 * eps_final ** 2, 0.0)


def thrust_screen(spec, trajectory):
    """
    Compare the power-limited transfer's rms acceleration with the thruster's T/m0.

    :return: (ratio, message): ratio = a_rms / (T/m0), and a refusal message when the ratio
        exceeds THRUST_SCREEN_FACTOR (else None).
    """
    end = trajectory.sample([trajectory.geometry.k0, trajectory.geometry.kf])
    units, craft = spec.units, spec.spacecraft
    rms = math.sqrt(2.0 * end['energy'][-1] / end['t'][-1]) * units.acceleration_m_s2
    available = craft.thrust_n / craft.mass_kg
    ratio = rms / available
    if ratio <= THRUST_SCREEN_FACTOR:
        return ratio, None
    if spec.angular_range == 'fixed':
        where, remedy = f'in {spec.revolutions:g} revolutions', 'the revolutions'
    else:  # the range is free: the screen flew the guess
        where, remedy = (f'over the guessed {spec.revolutions:g} revolutions',
                         'another revolutions guess')
    if spec.time_of_flight_days is not None:
        remedy += f' or time_of_flight_days (fixed at {spec.time_of_flight_days:g} days)'
    return ratio, (f'spacecraft.thrust_n: {craft.thrust_n:g} N cannot make this transfer '
                   f'{where}: the power-limited transfer over the same angular range needs '
                   f'an rms acceleration of {rms:.3e} m/s^2, {ratio:.1f} times the '
                   f'{available:.3e} m/s^2 the thrust gives at departure (raise the thrust, '
                   f'or {remedy})')
