"""
The contracts between the solver and its problems: what a problem and its extremal give.

A problem is one optimal control problem of the K formulation (docs/method.md). The solver
(`solver.solve`) looks the spec's `problem` up in `problems.REGISTRY`, builds the class with
the spec and calls `solve`; nothing outside the registry decides by the problem's name or
probes a problem for what it can do. To add a problem:

1. Subclass `Problem`. `name` is its key in `problems.REGISTRY` and the value of the spec's
   `problem`; `requires_thruster` tells the spec reader that spacecraft.thrust_n and
   spacecraft.isp_s are required; `minimises_time` that the cost is the flight time (with a
   free final longitude and a free angular range only such a problem has an optimum at a
   free flight time).
2. `unknown_names()`: the names of the shooting unknowns, in the order of the unknowns z;
   `costate_names()`: the names of all the initial costates a Solution stores (its
   `costates`), the unknowns among them. Both come from `integrators.Layout` names.
3. `condition_names()`: the names of the terminal conditions, in the order of the shooting
   residual (same length as the unknowns: the shooting system is square).
4. `solve(run, warm)`: follow the problem's continuation stages through
   `run.continue_stage(label, shooting, system, z0, tolerance)` (a `solver.Run`: it owns the
   time budget, the cancellation, the progress hook and the counters) and return a
   `solution.Solution` built with `run.solution(...)`. A shooting system is a callable
   (z, tau) -> (f, df/dz, df/dtau) with a cheaper `residual(z, tau)` (`continuation`).
   `warm` is None or initial costates of the length `costate_names()` (or those of the
   power-limited problem, six, which every problem can start from).
5. `trajectory(costates, k_final=None, l_t=None)`: the extremal of given initial costates
   (and of the K_f and time costate of a variant of the end conditions), an `Extremal`.
6. Register the class in `problems.REGISTRY`.
"""

import abc

from . import profile


class Extremal(abc.ABC):
    """
    An extremal of a problem, from its initial costates; sampled on request.

    :ivar spec: the TransferSpec.
    :ivar geometry: the boundary data (`power_limited.Geometry`: x0, xf, K0, the K_f flown).
    :ivar time_costate: the constant time costate l_t of a fixed-time problem, or l_t(K0) of
        a clocked one, else None.
    :ivar clocked: whether time and its costate are states (a force depends on time).
    :ivar smoothing: the throttle smoothing eps of a smoothed constant-thrust extremal (the
        point a stopped solve reached may be at a larger one than solver.final_smoothing),
        else None.
    """

    time_costate = None
    clocked = False
    smoothing = None

    def profile_at(self, k):
        """Sample the extremal at the auxiliary longitudes k [rad] as an SI `profile.Profile`."""
        return self.profile_of(self.sample(k))

    def profile_of(self, samples):
        """Convert the canonical samples of `sample` to an SI `profile.Profile`."""
        s = samples
        return profile.build(self.spec.units, s['k'], self.geometry.k0, s['mee_lk'], s['t'],
                             s['accel'], s['mass'], s['throttle'], s.get('shadow'),
                             self.spec.epoch_tdb_jd)

    @abc.abstractmethod
    def sample(self, k):
        """
        Canonical histories at the auxiliary longitudes k [rad].

        :return: dict with 'k', 'mee_lk' (n, 6), 'costates' (n, 6 or 7), 't' [TU], 'accel'
            (n, 3) RTN thrust acceleration [DU/TU^2], 'mass' [m0], 'throttle' in [0, 1];
            'energy' J1 [DU^2/TU^3] where the problem has that cost, 'switching' S where it
            has a switching function.
        """

    @abc.abstractmethod
    def thrust_arcs(self):
        """List the thrust arcs [(K_start, K_end)] [rad], or None when thrust is continuous."""

    @abc.abstractmethod
    def penumbrae(self):
        """List the passages through the shadow's penumbra [(K_in, K_out)] [rad]; [] without."""

    @abc.abstractmethod
    def sample_in_s(self, count):
        """Sample uniform in the regularised variable s (dict), or None when not in s."""

    @abc.abstractmethod
    def control_history(self, samples_per_revolution):
        """Return the control to fly in the certificate: a `certificate.ControlHistory` in SI."""


class Problem(abc.ABC):
    """One optimal control problem for one TransferSpec (rules in the module docstring)."""

    name = None
    requires_thruster = True
    minimises_time = False

    def __init__(self, spec):
        self.spec = spec

    @abc.abstractmethod
    def unknown_names(self):
        """Names of the shooting unknowns, in order."""

    @abc.abstractmethod
    def costate_names(self):
        """Names of the initial costates a Solution stores, in order."""

    @abc.abstractmethod
    def condition_names(self):
        """Names of the terminal conditions, in the order of the shooting residual."""

    @abc.abstractmethod
    def solve(self, run, warm):
        """Solve from cold (warm None) or warm initial costates; return a Solution."""

    @abc.abstractmethod
    def trajectory(self, costates, k_final=None, l_t=None):
        """Return the Extremal of the given initial costates (K_f, l_t of a variant)."""
