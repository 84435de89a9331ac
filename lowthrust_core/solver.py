"""Entry point of the optimiser: solve a TransferSpec, with progress and cancellation hooks."""

import time

import numpy as np

from . import continuation, integrators
from .power_limited import PowerLimitedProblem, PowerLimitedTrajectory
from .solution import Solution


def continuation_settings(spec):
    """Build the ContinuationSettings of the spec's solver section."""
    s = spec.solver
    return continuation.ContinuationSettings(
        initial_step=s['initial_step'], min_step=s['min_step'],
        corrector_tolerance=s['corrector_tolerance'], final_tolerance=s['residual_tolerance'],
        max_newton_iterations=s['max_newton_iterations'], time_budget_s=s['time_budget_s'])


def solve(spec, progress=None, cancel=None, initial_costates=None):
    """
    Solve the transfer `spec`.

    :param spec: a validated TransferSpec.
    :param progress: optional callable(tau, max_residual, step) after each continuation step.
    :param cancel: optional callable() -> bool polled before each propagation.
    :param initial_costates: optional costates (canonical, as in `Solution.costates`) to start
        from, for example a neighbouring solution; zero costates (the Kepler orbit)
        otherwise.

    :return: A Solution; check `converged`, `status` and `message`.

    """
    started = time.perf_counter()
    if spec.problem != 'power_limited':
        raise NotImplementedError(f'problem {spec.problem} is not implemented yet')
    compile_s = sum(integrators.COMPILE_SECONDS.values())
    problem = PowerLimitedProblem(spec)
    free = problem.geometry.free
    z0 = np.zeros(len(free)) if initial_costates is None else np.asarray(
        initial_costates, dtype=float)[free]
    system = problem.homotopy(z0)
    result = continuation.continue_to_one(system, z0, continuation_settings(spec),
                                          progress=progress, cancel=cancel)
    costates = problem.full_costates(result.z)
    stats = {
        'continuation_steps': result.steps, 'rejected_steps': result.rejected_steps,
        'propagations': result.evaluations + 1,
        'integrator_steps_last': int(getattr(problem, 'last_steps', 0)),
        'compile_time_s': sum(integrators.COMPILE_SECONDS.values()) - compile_s,
        'wall_time_s': time.perf_counter() - started,
    }
    return Solution(spec, result.converged, result.status, result.message, result.max_residual,
                    result.tau, costates,
                    PowerLimitedTrajectory(spec, costates, problem.sigma), stats)
