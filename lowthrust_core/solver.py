"""Entry point of the optimiser: solve a TransferSpec, with progress and cancellation hooks."""

import inspect
import math
import time

import numpy as np

from . import certificate, continuation, integrators
from .constant_thrust import ConstantThrustProblem, ConstantThrustTrajectory, stages
from .power_limited import PowerLimitedProblem, PowerLimitedTrajectory
from .solution import Solution

THRUST_SCREEN_FACTOR = 3.0
"""A constant-thrust transfer is refused at once when the power-limited transfer over the same
angular range needs an rms acceleration above this multiple of T/m0. The power-limited
extremal minimises the integral of a^2 dt, which a flyable transfer (|a| <= T/m) can only
raise; the factor leaves room for a longer flight time and the mass loss. Below it, an
infeasible transfer ends as a stalled continuation instead."""


def continuation_settings(spec, time_budget_s=None):
    """Build the ContinuationSettings of the spec's solver section."""
    s = spec.solver
    return continuation.ContinuationSettings(
        initial_step=s['initial_step'], min_step=s['min_step'],
        corrector_tolerance=s['corrector_tolerance'], final_tolerance=s['residual_tolerance'],
        max_newton_iterations=s['max_newton_iterations'],
        time_budget_s=s['time_budget_s'] if time_budget_s is None else time_budget_s)


class _Run:
    """Bookkeeping of one solve: wall clock, compile time, counters over all stages."""

    def __init__(self, spec, cancel):
        self.spec = spec
        self.started = time.perf_counter()
        self.interrupt = integrators.Interrupt(self.started + spec.solver['time_budget_s'],
                                               cancel)
        self.compiled = sum(integrators.COMPILE_SECONDS.values())
        self.stats = {'continuation_steps': 0, 'rejected_steps': 0, 'propagations': 0,
                      'residual_propagations': 0}
        self.stages = []

    def remaining_s(self):
        return self.spec.solver['time_budget_s'] - (time.perf_counter() - self.started)

    def record(self, label, result, problem):
        self.stats['continuation_steps'] += result.steps
        self.stats['rejected_steps'] += result.rejected_steps
        self.stats['propagations'] += result.evaluations + 1
        self.stats['residual_propagations'] += result.residual_evaluations
        self.stats['integrator_steps_last'] = int(problem.last_steps)
        self.stages.append({'stage': label, 'status': result.status, 'tau': float(result.tau),
                            'steps': result.steps, 'propagations': result.evaluations + 1,
                            'max_residual': float(result.max_residual)})

    def finish(self):
        self.stats['compile_time_s'] = sum(integrators.COMPILE_SECONDS.values()) - self.compiled
        self.stats['wall_time_s'] = time.perf_counter() - self.started
        self.stats['stages'] = self.stages
        return self.stats


def _continue(run, label, problem, system, z0, progress, cancel):
    settings = continuation_settings(run.spec, max(run.remaining_s(), 1e-3))

    def stage_progress(tau, residual, step):
        progress(tau, residual, step, label)
    result = continuation.continue_to_one(system, z0, settings,
                                          None if progress is None else stage_progress, cancel)
    run.record(label, result, problem)
    return result


def _wrap_progress(progress):
    """Accept progress callbacks of 3 (tau, residual, step) or 4 (+ stage label) arguments."""
    if progress is None:
        return None
    try:
        inspect.signature(progress).bind(0.0, 0.0, 0, '')
    except TypeError:
        return lambda tau, residual, step, label: progress(tau, residual, step)
    return progress


def thrust_screen(spec, trajectory):
    """
    Compare the power-limited transfer's rms acceleration with the thruster's T/m0.

    :return: (ratio, message): ratio = a_rms / (T/m0), and a refusal message when the ratio
        exceeds THRUST_SCREEN_FACTOR (else None).
    """
    samples = trajectory.sample(np.linspace(trajectory.geometry.k0, trajectory.geometry.kf,
                                            max(2, int(360 * spec.revolutions) + 1)))
    units, craft = spec.units, spec.spacecraft
    rms = math.sqrt(2.0 * samples['energy'][-1] / samples['t'][-1]) * units.acceleration_m_s2
    available = craft.thrust_n / craft.mass_kg
    ratio = rms / available
    if ratio <= THRUST_SCREEN_FACTOR:
        return ratio, None
    return ratio, (f'spacecraft.thrust_n: {craft.thrust_n:g} N cannot make this transfer in '
                   f'{spec.revolutions:g} revolutions: the power-limited transfer over the same '
                   f'angular range needs an rms acceleration of {rms:.3e} m/s^2, {ratio:.1f} '
                   f'times the {available:.3e} m/s^2 the thrust gives at departure (raise the '
                   f'thrust or the revolutions)')


def solve(spec, progress=None, cancel=None, initial_costates=None):
    """
    Solve the transfer `spec`.

    :param spec: a validated TransferSpec.
    :param progress: optional callable(tau, max_residual, step[, stage]) after each accepted
        continuation step.
    :param cancel: optional callable() -> bool polled before each propagation.
    :param initial_costates: optional costates (canonical, as in `Solution.costates`) to
        start from, for example a neighbouring solution: 6 values start the power-limited
        stage, 7 (with l_m) are corrected directly on the final constant-thrust problem.
        Without them: zero costates (the Kepler orbit) for the power-limited problem, and
        its solution for the others.
    :return: A Solution; check `converged`, `status` and `message`.
    """
    run = _Run(spec, cancel)
    progress = _wrap_progress(progress)
    om_problem = PowerLimitedProblem(spec)
    om_problem.interrupt = run.interrupt
    free = om_problem.geometry.free
    warm = None if initial_costates is None else np.asarray(initial_costates, dtype=float)
    if spec.problem == 'power_limited' or warm is None or len(warm) == 6:
        z0 = np.zeros(len(free)) if warm is None else warm[free]
        try:
            system = om_problem.homotopy(z0)
        except integrators.IntegrationError as error:
            status = run.interrupt.reason or 'start_failed'
            return Solution(spec, False, status, f'power_limited stage of {spec.problem}: '
                            f'{status} before the first step ({error})', math.inf, 0.0,
                            om_problem.full_costates(z0),
                            PowerLimitedTrajectory(spec, om_problem.full_costates(z0),
                                                   om_problem.sigma), run.finish())
        result = _continue(run, 'power_limited', om_problem, system, z0, progress, cancel)
        costates = om_problem.full_costates(result.z)
        if spec.problem == 'power_limited' or not result.converged:
            trajectory = PowerLimitedTrajectory(spec, costates, om_problem.sigma)
            return Solution(spec, result.converged, result.status,
                            _message('power_limited', spec, result, run), result.max_residual,
                            result.tau if spec.problem == 'power_limited' else 0.0,
                            costates, trajectory, run.finish())
        om_trajectory = PowerLimitedTrajectory(spec, costates, om_problem.sigma)
        ratio, refusal = thrust_screen(spec, om_trajectory)
        run.stats['thrust_screen_ratio'] = ratio
        if refusal is not None:
            return Solution(spec, False, 'infeasible', refusal, result.max_residual, 0.0,
                            np.append(costates, 0.0), om_trajectory, run.finish())
        warm = np.append(costates, 0.0)
    problem = ConstantThrustProblem(spec, om_problem.sigma)
    problem.interrupt = run.interrupt
    z = warm[problem.free]
    plan = stages(spec)
    if initial_costates is not None and len(initial_costates) == 7:
        label, path = plan[-1]
        plan = [(label + '_warm_start', _final_problem(path))]
    for label, path in plan:
        problem.set_stage(*path)
        result = _continue(run, label, problem, problem.system(), z, progress, cancel)
        if not result.converged:
            break
        z = result.z
    costates = problem.full_costates(result.z)
    solution = Solution(spec, result.converged, result.status,
                        _message(label, spec, result, run), result.max_residual, result.tau,
                        costates, ConstantThrustTrajectory(problem, costates), run.finish())
    if solution.converged:
        started = time.perf_counter()
        solution.certificate = certificate.certify_solution(solution).as_dict()
        solution.stats['certificate_time_s'] = time.perf_counter() - started
    return solution


def _final_problem(path):
    """Freeze a path at its end point: a warm start is only corrected by Newton."""
    w0, w1, eps0, eps1, eps_s0, eps_s1 = path
    eps_final = eps0 + eps1
    return (1.0, 0.0, eps_final, 0.0, eps_s0 + eps_s1 * eps_final ** 2, 0.0)


def _message(label, spec, result, run):
    """Say why a solve stopped; for a failure name the stage, and the likely cause."""
    if result.converged:
        return result.message
    if result.status == 'time_budget':
        reason = (f'solver.time_budget_s = {spec.solver["time_budget_s"]:g} s exhausted at '
                  f'tau = {result.tau:.6g}')
    else:
        reason = result.message
    message = f'{label} stage of {spec.problem}: {reason}'
    ratio = run.stats.get('thrust_screen_ratio')
    if ratio is not None and ratio > 1.0 and result.status != 'cancelled':
        message += (f'; the power-limited rms acceleration is {ratio:.2f} times T/m0, so '
                    'spacecraft.thrust_n may be too low for this angular range')
    return message
