"""
Predictor-corrector continuation of a square nonlinear system f(z, tau) = 0 from tau = 0 to 1.

The system is any callable `system(z, tau) -> (f, df/dz, df/dtau)` with f(z0, 0) = 0 at the
start z0 (docs/method.md, section 5). Each step predicts with the tangent
dz/dtau = -(df/dz)^-1 df/dtau (least squares, so a rank-deficient start such as zero
costates with the initial node at 0 is crossed: docs/method.md, pitfall 2) and corrects
with Newton's method at the new tau. A step whose Newton iterations stop contracting is
retried at half the size; steps grow after easy corrections.

Non-convergence is a result, not an exception: `ContinuationResult.converged` is False and
`message` says why (step below the minimum, time budget, cancellation, integration failure).
"""

from dataclasses import dataclass
import time

import numpy as np

GROWTH = 2.0
"""Step growth factor after a correction that took at most EASY_ITERATIONS iterations
(squared when the predictor alone met the tolerance)."""
EASY_ITERATIONS = 2
SHRINK = 0.5
"""Step factor after a failed correction."""
CONTRACTION = 0.5
"""A Newton iteration must reduce the residual at least by this factor (after the first)."""
CHORD_ITERATIONS = 4
"""Residual-only chord iterations after each Newton update, at most."""
CHORD_CONTRACTION = 0.25
"""A chord iteration must reduce the residual at least by this factor to go on."""


class Cancelled(Exception):
    """Raised inside `continue_to_one` when the cancellation hook says so."""


@dataclass
class ContinuationSettings:
    """
    Numerical settings of the continuation (dimensionless; time budget in seconds).

    Their defaults live in one place, `spec.SOLVER_DEFAULTS`; `solver.continuation_settings`
    builds this from a spec.
    """

    initial_step: float
    min_step: float
    corrector_tolerance: float
    final_tolerance: float
    max_newton_iterations: int
    time_budget_s: float


@dataclass
class ContinuationResult:
    """Outcome of a continuation: the unknowns reached and the reason it stopped."""

    z: np.ndarray
    tau: float
    converged: bool
    status: str
    message: str
    max_residual: float
    jacobian: np.ndarray
    steps: int
    rejected_steps: int
    evaluations: int
    residual_evaluations: int = 0


class _Tracker:
    """Counts system evaluations and enforces the time budget and the cancellation hook."""

    def __init__(self, system, settings, cancel):
        self.system = system
        self.settings = settings
        self.cancel = cancel
        self.started = time.perf_counter()
        self.evaluations = 0
        self.residual_evaluations = 0

    def elapsed_s(self):
        return time.perf_counter() - self.started

    def check(self):
        """
        Raise Cancelled or TimeoutError when the hook or the budget says to stop.

        Called before every evaluation, and after a failed correction: a propagation that
        the solver's step callback interrupted returns non-finite values, which must not be
        mistaken for a divergence.
        """
        if self.cancel is not None and self.cancel():
            raise Cancelled()
        if self.elapsed_s() > self.settings.time_budget_s:
            raise TimeoutError(f'time budget of {self.settings.time_budget_s:g} s exhausted')

    def __call__(self, z, tau):
        self.check()
        self.evaluations += 1
        return self.system(z, tau)

    def residual(self, z, tau):
        """Evaluate f alone through the system's cheaper `residual`, when it has one."""
        self.check()
        self.residual_evaluations += 1
        return self.system.residual(z, tau)


def _max_abs(f):
    return float(np.max(np.abs(f))) if np.all(np.isfinite(f)) else np.inf


def _contracting(residual, previous, iteration):
    """Tell whether Newton iteration `iteration` (0: the start point) is converging."""
    if not np.isfinite(residual):
        return False
    if iteration >= 2:
        return residual <= CONTRACTION * previous
    return iteration == 0 or residual < previous


def newton(evaluate, z, tau, tolerance, max_iterations, residual_only=None, first=None):
    """
    Newton iterations on f(., tau) from z.

    Returns (converged, z, f, J, f_tau, iterations). J and f_tau are those at the returned z.
    `first`, when given, is (f, J, f_tau) already evaluated at z.
    Iterations stop when max|f| <= tolerance, when the residual stops contracting, or when
    the system evaluation fails (non-finite values).

    With `residual_only` (a callable (z, tau) -> f without derivatives, some 20 times cheaper
    than the variational propagation), every Newton update is followed by chord iterations:
    the same Jacobian with residual-only evaluations, as long as each one divides the
    residual by at least 1/CHORD_CONTRACTION. A point that meets the tolerance this way is
    returned with the J and f_tau of the last full evaluation (accurate enough for the next
    predictor).
    """
    previous = np.inf
    f, jac, f_tau = evaluate(z, tau) if first is None else first
    for iteration in range(max_iterations + 1):
        residual = _max_abs(f)
        if residual <= tolerance:
            return True, z, f, jac, f_tau, iteration
        if not _contracting(residual, previous, iteration):
            break
        if iteration == max_iterations or not np.all(np.isfinite(jac)):
            break
        previous = residual
        z = z - np.linalg.lstsq(jac, f, rcond=None)[0]
        for chord in range(CHORD_ITERATIONS if residual_only is not None else 0):
            f_cheap = residual_only(z, tau)
            cheap = _max_abs(f_cheap)
            if cheap <= tolerance:
                return True, z, f_cheap, jac, f_tau, iteration + 1
            if chord == 0 and not _contracting(cheap, previous, iteration + 1):
                return False, z, f_cheap, jac, f_tau, iteration + 1
            if not cheap < CHORD_CONTRACTION * previous:
                break
            previous = cheap
            z = z - np.linalg.lstsq(jac, f_cheap, rcond=None)[0]
        f, jac, f_tau = evaluate(z, tau)
    return False, z, f, jac, f_tau, iteration


def continue_to_one(system, z0, settings, progress=None, cancel=None):
    """
    Follow f(z, tau) = 0 from (z0, tau = 0) to tau = 1.

    :param system: callable (z, tau) -> (f, df/dz, df/dtau), numpy arrays, with a method
        `residual(z, tau)` -> f alone (cheaper: no derivatives), `contract.Problem` rule 4.
    :param z0: unknowns at tau = 0, where f(z0, 0) is zero (or is first corrected to zero).
    :param settings: a ContinuationSettings.
    :param progress: optional callable(tau, max_residual, step) called after every accepted step.
    :param cancel: optional callable() -> bool; when it returns True the continuation stops.

    :return: A ContinuationResult; `z` is the last converged point (at `tau`).

    """
    evaluate = _Tracker(system, settings, cancel)
    z = np.asarray(z0, dtype=float)
    tau, step, steps, rejected = 0.0, settings.initial_step, 0, 0
    jac = np.full((len(z), len(z)), np.nan)
    residual = np.inf

    def result(converged, status, message):
        return ContinuationResult(z, tau, converged, status, message, residual, jac, steps,
                                  rejected, evaluate.evaluations, evaluate.residual_evaluations)

    cheap = evaluate.residual

    try:
        ok, z, f, jac, f_tau, _ = newton(evaluate, z, 0.0, settings.corrector_tolerance,
                                         settings.max_newton_iterations)
        residual = np.max(np.abs(f))
        if not ok:
            evaluate.check()
            return result(False, 'start_failed',
                          f'no solution at tau = 0 (residual {residual:.3e})')
        if not np.any(f_tau):
            # The system does not depend on tau (a warm start on the final problem): the
            # solution at tau = 0 is the one at tau = 1, corrected to the final tolerance.
            if residual > settings.final_tolerance:
                ok, z, f, jac, f_tau, _ = newton(evaluate, z, 1.0, settings.final_tolerance,
                                                 settings.max_newton_iterations, cheap,
                                                 first=(f, jac, f_tau))
                residual = _max_abs(f)
            if not ok:
                evaluate.check()
                return result(False, 'stalled', f'Newton stopped at residual {residual:.3e}')
            tau, steps = 1.0, 1
            return result(True, 'converged', f'converged by Newton alone, '
                          f'{evaluate.evaluations} evaluations')
        while True:
            target = min(1.0, tau + step)
            tolerance = (settings.final_tolerance if target == 1.0
                         else settings.corrector_tolerance)
            tangent = -np.linalg.lstsq(jac, f_tau, rcond=None)[0]
            z_guess = z + (target - tau) * tangent
            ok, z_new, f_new, jac_new, f_tau_new, iterations = newton(
                evaluate, z_guess, target, tolerance, settings.max_newton_iterations, cheap)
            if not ok:
                evaluate.check()
                rejected += 1
                step = SHRINK * (target - tau)
                if step < settings.min_step:
                    residual_new = np.max(np.abs(f_new))
                    return result(False, 'stalled',
                                  f'continuation stalled at tau = {tau:.6g}: step below '
                                  f'{settings.min_step:g} (last residual {residual_new:.3e})')
                continue
            z, f, jac, f_tau, tau = z_new, f_new, jac_new, f_tau_new, target
            residual = np.max(np.abs(f))
            steps += 1
            if progress is not None:
                progress(tau, residual, steps)
            if tau == 1.0:
                return result(True, 'converged',
                              f'converged in {steps} steps, {evaluate.evaluations} evaluations '
                              f'(+{evaluate.residual_evaluations} residual-only)')
            if iterations == 0:
                step *= GROWTH ** 2
            elif iterations <= EASY_ITERATIONS:
                step *= GROWTH
    except Cancelled:
        return result(False, 'cancelled', f'cancelled at tau = {tau:.6g}')
    except TimeoutError as error:
        return result(False, 'time_budget', f'{error} at tau = {tau:.6g}')
