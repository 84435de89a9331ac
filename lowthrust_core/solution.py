"""Results of a solve: the costates, why it stopped, the summary and the sampled profiles."""

from dataclasses import dataclass, field

import numpy as np

SUMMARY_STEP_DEG = 1.0
"""Sampling step [deg of K] used to evaluate the summary's maxima and integrals."""


@dataclass
class Solution:
    """
    Outcome of `solver.solve` for one TransferSpec.

    :ivar spec: the `spec.TransferSpec` solved.
    :ivar converged: True when the boundary conditions hold to the residual tolerance at tau = 1.
    :ivar status: 'converged', 'stalled', 'time_budget', 'cancelled', 'start_failed', ...
    :ivar message: why the solve stopped, in words.
    :ivar max_residual: largest terminal-condition error [canonical units] at `tau`.
    :ivar tau: continuation parameter reached (1 when converged).
    :ivar costates: initial costates (canonical, solver scaling), length 6 (7 with l_m).
    :ivar trajectory: the `contract.Extremal` of these costates (of the problem's class).
    :ivar stats: counters and timings (steps, evaluations, integrator steps, wall time [s]).
    :ivar certificate: for converged constant-thrust solutions, `certificate.Certificate.as_dict`
        of the bang-bang control flown in Cartesian coordinates in time (else None).

    """

    spec: object
    converged: bool
    status: str
    message: str
    max_residual: float
    tau: float
    costates: np.ndarray
    trajectory: object
    stats: dict = field(default_factory=dict)
    certificate: dict = None

    def restart_costates(self):
        """
        Return the initial costates, then K_f [rad] (a free range) and l_t (a fixed time).

        l_t is also l_t(K0) of a transfer under forces that depend on time.

        What `solver.solve(..., initial_costates=...)` needs to restart the same problem, or a
        neighbour of it, by Newton alone (a sweep's warm start).
        """
        extra = []
        if self.spec.angular_range == 'free':
            extra.append(self.trajectory.geometry.kf)
        if self.spec.time_of_flight_days is not None or self.trajectory.clocked:
            extra.append(self.trajectory.time_costate or 0.0)
        return np.concatenate([self.costates, extra])

    def longitudes(self, step_deg):
        """Uniform grid of K [rad] from K0 to Kf with at most step_deg between samples."""
        g = self.trajectory.geometry
        count = max(2, int(np.ceil((g.kf - g.k0) / np.radians(step_deg))) + 1)
        return np.linspace(g.k0, g.kf, count)

    def profile(self, step_deg=5.0):
        """Sample the transfer history in SI uniformly in K, every step_deg degrees."""
        return self.profile_at(self.longitudes(step_deg))

    def profile_at(self, k):
        """Sample the transfer history in SI at the auxiliary longitudes k [rad]."""
        return self.trajectory.profile_at(k)

    def profile_at_times(self, time_s):
        """
        Sample the transfer history in SI at times since departure time_s [s].

        The longitudes of those times are found by inverting t(K) (monotonic) on a fine
        grid, then refined by Newton steps with dt/dK from the sampled states.
        """
        time_s = np.asarray(time_s, dtype=float)
        fine = self.profile(0.5)
        k = np.interp(time_s, fine.time_s, fine.k_rad)
        for _ in range(3):
            current = self.profile_at(k)
            rate = np.interp(k, fine.k_rad, np.gradient(fine.time_s, fine.k_rad))
            k = k - (current.time_s - time_s) / rate
        return self.profile_at(k)

    def summary(self):
        """
        Return the CLI JSON summary as a dict (SI units in the key names).

        A failed solve reached no transfer of the requested problem: its summary gives only
        what the request fixed (`failed_summary`), never a quantity of the point it stopped at.
        """
        if not self.converged:
            return self.failed_summary()
        spec, units = self.spec, self.spec.units
        fine = self.profile(SUMMARY_STEP_DEG)
        g = self.trajectory.geometry
        samples = self.trajectory.sample(np.array([g.k0, g.kf]))
        final_mass = float(fine.mass_kg[-1])
        has_mass = bool(np.isfinite(final_mass))
        energy = samples.get('energy')
        summary = {
            'name': spec.name,
            'problem': spec.problem,
            'converged': bool(self.converged),
            'status': self.status,
            'message': self.message,
            'max_residual': float(self.max_residual),
            'tau': float(self.tau),
            'revolutions': float(spec.revolutions if spec.angular_range == 'fixed'
                                 else (g.kf - g.k0) / (2.0 * np.pi)),  # the range flown
            'final_true_longitude_deg': float(np.degrees(g.kf + samples['mee_lk'][-1, 5])),
            'time_of_flight_days': float(fine.time_s[-1] / 86400.0),
            'time_of_flight_fixed': spec.time_of_flight_days is not None,
            'energy_cost_m2_s3': (None if energy is None
                                  else float(energy[-1] * units.energy_cost_m2_s3)),
            'max_acceleration_m_s2': float(np.max(fine.acceleration_m_s2)),
            'final_mass_kg': final_mass if has_mass else None,
            'propellant_kg': float(spec.spacecraft.mass_kg - final_mass) if has_mass else None,
            'costates': [float(c) for c in self.costates],
            **{key: self.stats[key] for key in sorted(self.stats)},
        }
        if self.trajectory.time_costate is not None:
            summary['time_costate'] = float(self.trajectory.time_costate)
        if self.certificate is not None:
            summary['certificate'] = self.certificate
        # The certificate's verdict (`certificate.Certificate.passes`), None when not certified.
        summary['certificate_passes'] = (None if self.certificate is None
                                         else self.certificate.get('passes'))
        bounds = self.trajectory.thrust_arcs()
        if bounds is not None:
            arcs = self.thrust_arcs(bounds)
            summary['thrust_arcs'] = arcs
            summary['thrust_arc_count'] = len(arcs)
        if 'shadow' in fine.columns:
            summary.update(eclipse_summary(fine))
        return summary

    def failed_summary(self):
        """
        Return the summary of a solve that did not converge: the keys of `summary`.

        The range and the flight time are the request's when it fixes them
        (`time_of_flight_fixed`), else null, as are the arrival longitude, the costs, the
        mass and the acceleration: the point reached (`reached`: stage, step, tau of the
        last progress call) solves an intermediate problem of the continuation, not the one
        requested. `costates` (and `time_costate`) are that point's, from which
        `restart_costates` resumes; there are no thrust arcs.
        """
        spec = self.spec
        summary = {
            'name': spec.name, 'problem': spec.problem, 'converged': False,
            'status': self.status, 'message': self.message,
            'max_residual': float(self.max_residual), 'tau': float(self.tau),
            'revolutions': float(spec.revolutions) if spec.angular_range == 'fixed' else None,
            'final_true_longitude_deg': None,
            'time_of_flight_days': (None if spec.time_of_flight_days is None
                                    else float(spec.time_of_flight_days)),
            'time_of_flight_fixed': spec.time_of_flight_days is not None,
            'energy_cost_m2_s3': None, 'max_acceleration_m_s2': None,
            'final_mass_kg': None, 'propellant_kg': None,
            'costates': [float(c) for c in self.costates],
            **{key: self.stats[key] for key in sorted(self.stats)},
        }
        if self.trajectory.time_costate is not None:
            summary['time_costate'] = float(self.trajectory.time_costate)
        return summary

    def thrust_arcs(self, bounds=None):
        """
        List the thrust arcs of a constant-thrust solution.

        Each arc gives its start and end in K [deg], in time since departure [days] and in
        revolutions since departure. `bounds`: the extremal's `thrust_arcs()` when already
        located (each call locates the switches again).
        """
        bounds = np.array(self.trajectory.thrust_arcs() if bounds is None else bounds)
        bounds = bounds.reshape(-1)
        if bounds.size == 0:
            return []
        at = self.profile_at(bounds)
        arcs = []
        for i in range(0, len(bounds), 2):
            arcs.append({
                'start_k_deg': float(np.degrees(bounds[i])),
                'end_k_deg': float(np.degrees(bounds[i + 1])),
                'start_time_days': float(at.time_s[i] / 86400.0),
                'end_time_days': float(at.time_s[i + 1] / 86400.0),
                'start_revolutions': float(at.revolutions[i]),
                'end_revolutions': float(at.revolutions[i + 1]),
            })
        return arcs


def eclipse_summary(profile):
    """
    Count the shadow passages of a profile with a shadow factor (nu < 1/2 on its samples).

    :return: dict of `eclipse_count` (passages through the shadow: the eclipse coasts) and
        `time_in_shadow_days`, the integral of 1 - nu over the flight time [days].
    """
    dark = np.asarray(profile.shadow) < 0.5
    starts = int(np.count_nonzero(dark[1:] & ~dark[:-1]) + int(dark[0]))
    lost = 1.0 - np.asarray(profile.shadow)
    seconds = float(np.sum(0.5 * (lost[1:] + lost[:-1]) * np.diff(profile.time_s)))
    return {'eclipse_count': starts, 'time_in_shadow_days': seconds / 86400.0}
