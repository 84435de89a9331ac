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
(docs/method.md, pitfall 1), by a homotopy that is canonical at every tau.

Stage 1 (both problems): w = tau and, for fuel-optimal, eps = 1 - tau + eps1 tau (eq. 26).
Stage 2 (fuel-optimal, when solver.final_smoothing < solver.smoothing): w = 1 and
eps = eps1 + (eps2 - eps1) tau, with eps_S scaled like eps^2, so that the switches become
sharp enough to be flown on/off (docs/method.md, pitfall 5).

Fuel-optimal extremals are integrated in the regularised variable s, dK/ds =
sqrt(S^2 + eps_S), up to the event K(s) = Kf; the Jacobian of the terminal values is corrected
for the moving end point: dy/dz = Phi_y - F_y (dK/dz) / (dK/ds)
(docs/method.md, pitfall 4).
Minimum-time extremals have no switches and are integrated in K.
"""

import numpy as np
from scipy.optimize import brentq

from . import integrators
from .integrators import CT_PARAMETERS, reset
from .power_limited import Geometry

S_LIMIT = 1e15
"""Upper bound of the regularised variable s: the event K(s) = Kf always comes first."""
LM_INDEX = 6
"""Index of l_m among the seven costates (lambda, l_m)."""


class ConstantThrustProblem:
    """Shooting function of the blended constant-thrust problem for one TransferSpec."""

    def __init__(self, spec, sigma):
        self.spec = spec
        self.geometry = Geometry(spec)
        self.minimum_time = spec.problem == 'min_time'
        self.form = 'full' if self.minimum_time else spec.solver['smoothing_function']
        self.regularised = not self.minimum_time
        self.homotopy = spec.solver['homotopy']
        units, craft = spec.units, spec.spacecraft
        self.free = self.geometry.free + [LM_INDEX]
        self.rows = self.geometry.free + [LM_INDEX]
        self.pars = dict.fromkeys(CT_PARAMETERS, 0.0)
        self.pars.update(sigma=sigma, thrust=craft.thrust_n / units.force_n,
                         exhaust_velocity=units.exhaust_velocity(craft.isp_s),
                         k_final=self.geometry.kf)
        self.integrator, self.rhs = integrators.constant_thrust_variational(
            spec.solver['integrator_tolerance'], self.form, self.regularised, self.homotopy)
        self.target = np.concatenate([self.geometry.xf, [0.0]])[self.rows]
        self.last_steps = 0
        self.interrupt = integrators.NO_INTERRUPT

    def set_stage(self, w0, w1, eps0, eps1, eps_s0, eps_s1):
        """Choose the homotopy path: w = w0 + w1 tau, eps = eps0 + eps1 tau, eps_S."""
        self.pars.update(w0=w0, w1=w1, eps0=eps0, eps1=eps1, eps_s0=eps_s0, eps_s1=eps_s1)

    def parameters(self, tau):
        """Runtime parameter vector at continuation parameter tau."""
        return [tau if name == 'tau' else self.pars[name] for name in CT_PARAMETERS]

    def full_costates(self, z):
        """Seven costates (lambda, l_m) from the unknowns z."""
        costates = np.zeros(7)
        costates[self.free] = z
        return costates

    def initial_state(self, costates):
        """Extremal state at departure: x0, m0 = 1, costates (and K0 when regularised)."""
        g = self.geometry
        state = np.concatenate([g.x0, [1.0], costates])
        return np.append(state, g.k0) if self.regularised else state

    def shoot(self, z, tau):
        """Terminal values y = (x(Kf)[free], l_m(Kf)), dy/dz and dy/dtau."""
        g = self.geometry
        state0 = self.initial_state(self.full_costates(z))
        n, n_args = len(state0), 8
        sensitivities = np.zeros((n, n_args))
        sensitivities[7:14, :7] = np.eye(7)
        ta = reset(self.integrator, np.concatenate([state0, sensitivities.ravel()]),
                   0.0 if self.regularised else g.k0, self.parameters(tau))
        self.last_steps = self._propagate(ta)
        final = ta.state[:n].copy()
        phi = ta.state[n:].reshape(n, n_args)
        if self.regularised:
            rate = self.rhs(final, pars=np.array(self.parameters(tau))[:self.rhs.nparams])
            phi = phi - np.outer(rate, phi[-1]) / rate[-1]
        index = self.geometry.free + [13]
        jac = phi[np.ix_(index, self.free)]
        return final[index], jac, phi[index, 7]

    def terminal(self, z, tau):
        """Return the terminal values y alone, without variational equations (cheaper)."""
        g = self.geometry
        ta, _ = integrators.constant_thrust_extremal(
            self.spec.solver['integrator_tolerance'], self.form, self.regularised, self.homotopy)
        state0 = self.initial_state(self.full_costates(z))
        reset(ta, np.append(state0, 0.0), 0.0 if self.regularised else g.k0,
              self.parameters(tau))
        self._propagate(ta)
        return ta.state[g.free + [13]].copy()

    def _propagate(self, ta):
        """Propagate a reset integrator to K = Kf (event in s, or end time in K); steps taken."""
        g = self.geometry
        if self.regularised:
            outcome = ta.propagate_until(S_LIMIT, max_steps=g.max_steps, callback=self.interrupt)
            if int(outcome[0]) != -1:
                raise integrators.IntegrationError(
                    f'fuel-optimal propagation ended with {outcome[0]} before K = Kf')
        else:
            outcome = ta.propagate_until(g.kf, max_steps=g.max_steps, callback=self.interrupt)
            integrators.check_outcome(outcome, 'minimum-time propagation')
        return outcome[3]

    def system(self):
        """Return the continuation system: f = y - y_target with df/dz and df/dtau."""
        return _FixedTargetSystem(self)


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


def stages(spec):
    """Homotopy stages [(label, (w0, w1, eps0, eps1, eps_s0, eps_s1))] for this spec."""
    s = spec.solver
    if spec.problem == 'min_time':
        return [('power_limited_to_min_time', (0.0, 1.0, 1.0, 0.0, s['eps_s'], 0.0))]
    eps1, eps2 = s['smoothing'], s['final_smoothing']
    eps_s_scale = s['eps_s'] / eps1 ** 2
    result = [('power_limited_to_fuel_optimal', (0.0, 1.0, 1.0, eps1 - 1.0, 0.0, eps_s_scale))]
    if eps2 < eps1:
        result.append(('sharpen_switches', (1.0, 0.0, eps1, eps2 - eps1, 0.0, eps_s_scale)))
    return result


class ConstantThrustTrajectory:
    """The constant-thrust extremal of given costates at the end of the homotopy."""

    def __init__(self, problem, costates):
        self.spec = problem.spec
        self.geometry = problem.geometry
        self.regularised = problem.regularised
        self.parameters = problem.parameters(1.0)
        self.costates = np.asarray(costates, dtype=float)
        self.integrator, self.outputs = integrators.constant_thrust_extremal(
            self.spec.solver['integrator_tolerance'], problem.form, problem.regularised,
            problem.homotopy)
        self._dense = None

    def _propagate(self):
        """Dense output of the whole extremal (cached): heyoka continuous output in s or K."""
        if self._dense is None:
            g = self.geometry
            state = np.concatenate([g.x0, [1.0], self.costates])
            if self.regularised:
                state = np.append(state, g.k0)
            ta = reset(self.integrator, np.append(state, 0.0),
                       0.0 if self.regularised else g.k0, self.parameters)
            end = S_LIMIT if self.regularised else g.kf
            outcome = ta.propagate_until(end, max_steps=g.max_steps, c_output=True)
            expected = -1 if self.regularised else int(integrators.hy.taylor_outcome.time_limit)
            if int(outcome[0]) != expected:
                raise integrators.IntegrationError(f'extremal stopped with {outcome[0]}')
            dense, end = outcome[4], ta.time
            grid = np.append(dense.times[:-1], end)
            self._dense = (dense, end, grid, dense(grid)[:, -2 if self.regularised else 0])
        return self._dense[:2]

    def _step_grid(self):
        """Independent variable at the integrator's steps, and K there (K-mode: K twice)."""
        self._propagate()
        grid = self._dense[2]
        return grid, (self._dense[3] if self.regularised else grid)

    def _states_at(self, k):
        """States (n, 16 or 15) at longitudes k: invert K(s) on the dense output when in s."""
        dense, end = self._propagate()
        k = np.asarray(k, dtype=float)
        if not self.regularised:
            return dense(k), k
        grid, k_grid = self._step_grid()
        s = np.interp(k, k_grid, grid)
        for _ in range(4):
            states = dense(np.clip(s, 0.0, end))
            rate = self._stretch(states)
            s = s - (states[:, 14] - k) / rate
        return dense(np.clip(s, 0.0, end)), k

    def _stretch(self, states):
        """dK/ds = sqrt(S^2 + eps_S) at the given states."""
        values = self._evaluate_outputs(states, states[:, 14])
        p = dict(zip(CT_PARAMETERS, self.parameters))
        eps = p['eps0'] + p['eps1']
        return np.sqrt(values[0] ** 2 + p['eps_s0'] + p['eps_s1'] * eps ** 2)

    def _evaluate_outputs(self, states, k):
        n = 15 if self.regularised else 14
        pars = np.tile(np.array(self.parameters)[:self.outputs.nparams, None], (1, len(states)))
        if self.regularised:
            return self.outputs(states[:, :n].T.copy(), pars=pars)
        return self.outputs(states[:, :n].T.copy(), pars=pars, time=np.asarray(k))

    def sample(self, k):
        """Canonical histories at longitudes k: states, t, accel, mass, throttle, S."""
        states, k = self._states_at(k)
        switching, throttle, *direction = self._evaluate_outputs(states, k)
        thrust = dict(zip(CT_PARAMETERS, self.parameters))['thrust']
        mass = states[:, 6]
        accel = (throttle * thrust / mass)[:, None] * np.array(direction).T
        return {'k': k, 'mee_lk': states[:, :6], 'costates': states[:, 7:14], 't': states[:, -1],
                'accel': accel, 'mass': mass, 'throttle': throttle, 'switching': switching}

    def thrust_arcs(self):
        """
        List the thrust arcs [(K_start, K_end)] [rad]: where S > 0.

        Sign changes of S are looked for between the integrator's steps in s (the
        regularisation crowds steps around every switch, so none is stepped over) and
        located by Brent's method on the dense output, to the integrator's accuracy.
        """
        g = self.geometry
        if not self.regularised:
            return [(g.k0, g.kf)]
        dense, _ = self._propagate()
        grid, _ = self._step_grid()
        on = self._switching(dense(grid)) > 0.0
        edges = []
        for i in np.flatnonzero(on[1:] != on[:-1]):
            s = brentq(lambda s: self._switching(dense(np.array([s])))[0], grid[i],
                       grid[i + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps)
            edges.append(float(dense(np.array([s]))[0, 14]))
        bounds = ([g.k0] if on[0] else []) + edges + ([g.kf] if on[-1] else [])
        return list(zip(bounds[0::2], bounds[1::2]))

    def _switching(self, states):
        """Return the switching function S at states of the regularised extremal."""
        return self._evaluate_outputs(states, states[:, 14])[0]

    # Sampling in the regularised variable s, for the switching-function figures and
    # switching.csv of `storage` and `plots` (docs/files.md); kept apart from the solver's code.
    def sample_in_s(self, count):
        """
        Sample S, the throttle and K uniformly in the regularised variable s (fuel-optimal).

        s is the solver's independent variable, dK/ds = sqrt(S^2 + eps_S), s = 0 at
        departure; the samples come from the dense output of the extremal.

        :param count: number of samples from s = 0 to the final s (K = Kf), count >= 2.
        :return: dict of 's', 'k' [rad], 'switching' S and 'throttle' (arrays of count), or
            None when the extremal is integrated in K (minimum time: no s).
        """
        if not self.regularised:
            return None
        dense, end = self._propagate()
        s = np.linspace(0.0, end, count)
        states = dense(s)
        switching, throttle, *_ = self._evaluate_outputs(states, states[:, 14])
        return {'s': s, 'k': states[:, 14], 'switching': switching, 'throttle': throttle}
