"""
Entry point of the optimiser: solve a TransferSpec, with progress and cancellation hooks.

A solve is a chain of continuation stages (docs/method.md, section 5): the power-limited
problem from zero costates, then, for constant thrust, the homotopy stages of
`constant_thrust`.
The stages run with integrators of tolerance max(solver.integrator_tolerance,
CONTINUATION_TOLERANCE) and stop at the corrector tolerance; a last Newton polish on the
final problem then meets solver.residual_tolerance with the requested integrator tolerance.
The Taylor order, and so the cost of a step, grows with the accuracy asked, while the
number of steps hardly changes: intermediate points need no more than the corrector's
accuracy.
"""

import inspect
import math
import time

import numpy as np

from . import certificate, continuation, integrators
from .constant_thrust import ConstantThrustProblem, ConstantThrustTrajectory, stages
from .power_limited import costate_scale, PowerLimitedProblem, PowerLimitedTrajectory
from .solution import Solution

CONTINUATION_TOLERANCE = 1e-10
"""Integrator tolerance of the continuation stages (the polish uses the requested one)."""

THRUST_SCREEN_FACTOR = 3.0
"""A constant-thrust transfer is refused at once when the power-limited transfer over the same
angular range needs an rms acceleration above this multiple of T/m0. The power-limited
extremal minimises the integral of a^2 dt, which a flyable transfer (|a| <= T/m) can only
raise; the factor leaves room for a longer flight time and the mass loss. Below it, an
infeasible transfer ends as a stalled continuation instead."""


def continuation_settings(spec, time_budget_s=None, final_tolerance=None):
    """Build the ContinuationSettings of the spec's solver section."""
    s = spec.solver
    return continuation.ContinuationSettings(
        initial_step=s['initial_step'], min_step=s['min_step'],
        corrector_tolerance=s['corrector_tolerance'],
        final_tolerance=s['residual_tolerance'] if final_tolerance is None else final_tolerance,
        max_newton_iterations=s['max_newton_iterations'],
        time_budget_s=s['time_budget_s'] if time_budget_s is None else time_budget_s)


class _Run:
    """One solve: the spec, its coarse twin, hooks, wall clock, counters over all stages."""

    def __init__(self, spec, progress, cancel):
        self.spec = spec
        tolerance = spec.solver['integrator_tolerance']
        self.polish = tolerance < CONTINUATION_TOLERANCE
        self.coarse = (spec.with_solver(integrator_tolerance=CONTINUATION_TOLERANCE)
                       if self.polish else spec)
        self.progress = _wrap_progress(progress)
        self.cancel = cancel
        self.started = time.perf_counter()
        self.interrupt = integrators.Interrupt(self.started + spec.solver['time_budget_s'],
                                               cancel)
        self.compiled = sum(integrators.COMPILE_SECONDS.values())
        self.stats = {'continuation_steps': 0, 'rejected_steps': 0, 'propagations': 0,
                      'residual_propagations': 0}
        self.stages = []

    def problem(self, kind, *args, coarse=True):
        """Build a problem of the coarse (continuation) or the requested (polish) spec."""
        problem = kind(self.coarse if coarse else self.spec, *args)
        problem.interrupt = self.interrupt
        return problem

    def stage_end_tolerance(self):
        """Residual tolerance at the end of a continuation stage."""
        return (self.spec.solver['corrector_tolerance'] if self.polish
                else self.spec.solver['residual_tolerance'])

    def continue_stage(self, label, problem, system, z0, final_tolerance, set_up=0):
        """Run one continuation stage and record it (set_up: propagations made before)."""
        remaining = self.spec.solver['time_budget_s'] - (time.perf_counter() - self.started)
        settings = continuation_settings(self.spec, max(remaining, 1e-3), final_tolerance)

        def stage_progress(tau, residual, step):
            self.progress(tau, residual, step, label)
        result = continuation.continue_to_one(
            system, z0, settings, None if self.progress is None else stage_progress, self.cancel)
        self.stats['continuation_steps'] += result.steps
        self.stats['rejected_steps'] += result.rejected_steps
        self.stats['propagations'] += result.evaluations + set_up
        self.stats['residual_propagations'] += result.residual_evaluations
        self.stats['integrator_steps_last'] = int(problem.last_steps)
        self.stages.append({'stage': label, 'status': result.status, 'tau': float(result.tau),
                            'steps': result.steps,
                            'propagations': result.evaluations + set_up,
                            'max_residual': float(result.max_residual)})
        return result

    def finish(self):
        """Return the stats, with compile and wall times."""
        self.stats['compile_time_s'] = sum(integrators.COMPILE_SECONDS.values()) - self.compiled
        self.stats['wall_time_s'] = time.perf_counter() - self.started
        self.stats['stages'] = self.stages
        return self.stats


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
    end = trajectory.sample([trajectory.geometry.k0, trajectory.geometry.kf])
    units, craft = spec.units, spec.spacecraft
    rms = math.sqrt(2.0 * end['energy'][-1] / end['t'][-1]) * units.acceleration_m_s2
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
    :param cancel: optional callable() -> bool, polled during every propagation.
    :param initial_costates: optional costates (canonical, as in `Solution.costates`) to
        start from, for example a neighbouring solution: 6 values start the power-limited
        stage, 7 (with l_m) are corrected by Newton directly on the final constant-thrust
        problem. Without them: zero costates (the Kepler orbit) for the power-limited
        problem, and its solution for the others.
    :return: A Solution; check `converged`, `status` and `message`.
    """
    run = _Run(spec, progress, cancel)
    warm = None if initial_costates is None else np.asarray(initial_costates, dtype=float)
    if spec.problem != 'power_limited' and warm is not None and len(warm) == 7:
        return _constant_thrust(run, warm, None)
    result, problem = _power_limited(run, warm)
    costates = problem.full_costates(result.z)
    trajectory = PowerLimitedTrajectory(spec, costates, problem.sigma)
    if spec.problem == 'power_limited' or not result.converged:
        return Solution(spec, result.converged, result.status,
                        _message('power_limited', spec, result, run), result.max_residual,
                        result.tau if spec.problem == 'power_limited' else 0.0,
                        costates, trajectory, run.finish())
    ratio, refusal = thrust_screen(spec, trajectory)
    run.stats['thrust_screen_ratio'] = ratio
    if refusal is not None:
        return Solution(spec, False, 'infeasible', refusal, result.max_residual, 0.0,
                        np.append(costates, 0.0), trajectory, run.finish())
    # Petukhov's eq. 30 starts from the costates of H = sigma k A.A / 2: twice ours.
    scale = 2.0 if spec.solver['homotopy'] == 'petukhov_eq30' else 1.0
    return _constant_thrust(run, np.append(scale * costates, 0.0), stages(spec))


def _power_limited(run, warm):
    """
    Run the power-limited stage from zero (or warm) costates, then its polish.

    Warm costates are first corrected by Newton alone on the final problem; only when that
    fails does the continuation start from them.
    """
    final = run.spec.problem == 'power_limited'
    problem = run.problem(PowerLimitedProblem)
    z0 = np.zeros(len(problem.geometry.free)) if warm is None else warm[problem.geometry.free]
    polish = run.polish and final
    if warm is not None:
        newton_problem = run.problem(PowerLimitedProblem, coarse=not final)
        result = run.continue_stage('warm_start', newton_problem, newton_problem.fixed_target(),
                                    z0, None if final else run.stage_end_tolerance())
        if result.converged or result.status in ('cancelled', 'time_budget'):
            return result, newton_problem
    try:
        system = problem.homotopy(z0)
    except integrators.IntegrationError as error:
        status = run.interrupt.reason or 'start_failed'
        return continuation.ContinuationResult(
            z0, 0.0, False, status, f'{status} before the first step ({error})', math.inf,
            np.full((len(z0), len(z0)), np.nan), 0, 0, 0), problem
    result = run.continue_stage('power_limited', problem, system, z0,
                                run.stage_end_tolerance(), set_up=1)
    if result.converged and polish:
        problem = run.problem(PowerLimitedProblem, coarse=False)
        result = run.continue_stage('polish', problem, problem.fixed_target(), result.z, None)
    return result, problem


def _constant_thrust(run, warm, plan):
    """Constant-thrust stages from warm costates (plan None: Newton on the final problem)."""
    spec = run.spec
    sigma = costate_scale(spec)
    label, result, z = 'warm_start', None, None
    if plan is not None:
        problem = run.problem(ConstantThrustProblem, sigma)
        z = warm[problem.free]
        for label, path in plan:
            problem.set_stage(*path)
            result = run.continue_stage(label, problem, problem.system(), z,
                                        run.stage_end_tolerance())
            if not result.converged:
                break
            z = result.z
    if result is None or (result.converged and run.polish):
        problem = run.problem(ConstantThrustProblem, sigma, coarse=False)
        problem.set_stage(*_final_problem(stages(spec)[-1][1]))
        z = warm[problem.free] if z is None else z
        label = 'polish' if result is not None else label
        result = run.continue_stage(label, problem, problem.system(), z, None)
    costates = problem.full_costates(result.z)
    solution = Solution(spec, result.converged, result.status,
                        _message(label, spec, result, run), result.max_residual, result.tau,
                        costates, ConstantThrustTrajectory(problem, costates))
    if solution.converged:
        started = time.perf_counter()
        solution.certificate = certificate.certify_solution(solution).as_dict()
        run.stats['certificate_time_s'] = time.perf_counter() - started
    solution.stats = run.finish()
    return solution


def _final_problem(path):
    """Freeze a path at its end point: a warm start is only corrected by Newton."""
    w0, w1, eps0, eps1, eps_s0, eps_s1 = path
    eps_final = eps0 + eps1
    return (w0 + w1, 0.0, eps_final, 0.0, eps_s0 + eps_s1 * eps_final ** 2, 0.0)


def _message(label, spec, result, run):
    """Say why a solve stopped; for a failure name the stage, and the likely cause."""
    if result.converged:
        stages_done = ', '.join(f'{s["stage"]} ({s["steps"]} steps)' for s in run.stages)
        return (f'converged: {stages_done}; {run.stats["propagations"]} propagations + '
                f'{run.stats["residual_propagations"]} residual-only')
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
