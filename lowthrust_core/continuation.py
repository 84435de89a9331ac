"""
Predictor-corrector continuation of a square nonlinear system f(z, tau) = 0 from tau = 0 to 1.

The system is any callable `system(z, tau) -> (f, df/dz, df/dtau)` with f(z0, 0) = 0 at the start
z0 (docs/method.md, section 5). Each step predicts with the tangent dz/dtau = -(df/dz)^-1 df/dtau
(least squares, so a rank-deficient start such as zero costates with the initial node at 0 is
crossed: docs/method.md#zero-costates-give-a-singular-jacobian) and corrects at the new tau by
quasi-Newton iterations (`newton`): residual-only evaluations with Broyden updates of the Jacobian
carried from step to step, a full evaluation (with the variational equations) only when they stop
contracting. A step that fails with a carried Jacobian is retried with one evaluated at the last
point; a step that fails with that is retried at half the size; steps grow after easy corrections.

Non-convergence is a result, not an exception: `ContinuationResult.converged` is False and
`message` says why (step below the minimum, time budget, cancellation, integration failure).
"""

from dataclasses import dataclass
import math
import time

import numpy as np

GROWTH = 2.0
"""Step growth factor after a correction that took at most EASY_ITERATIONS updates
(squared when the predictor alone met the tolerance)."""
EASY_ITERATIONS = 5
"""Quasi-Newton updates of an easy correction (Broyden's method takes some more updates
than Newton's for the same contraction, each a residual-only evaluation)."""
SHRINK = 0.5
"""Step factor after a failed correction."""
QUASI_NEWTON_CONTRACTION = 0.5
"""A quasi-Newton (Broyden) iteration must reduce the residual at least by this factor to go
on without a full evaluation."""
RESIDUAL_BUDGET = 10
"""Residual-only evaluations that slowly contracting quasi-Newton iterations may make since
the last full evaluation before a full one is made: about half the cost of a full one (a
propagation with variational equations costs 15 (power-limited) to 40 (fuel-optimal, 200
revolutions) residual-only ones, docs/benchmarks.md). A constant, not a measured wall time,
so that a solve takes the same path whatever the machine's load."""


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

    @classmethod
    def failed(cls, z, status, message):
        """Return the result of a continuation that stopped at z before its first step."""
        z = np.asarray(z, dtype=float)
        return cls(z, 0.0, False, status, message, math.inf, np.full((len(z), len(z)), np.nan),
                   0, 0, 0)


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


def _broyden(jac, dz, df):
    """Return J with Broyden's rank-one update for the secant pair (dz, df = f(z + dz) - f(z))."""
    return jac + np.outer(df - jac @ dz, dz) / (dz @ dz)


def newton(evaluate, residual_only, z, tau, tolerance, max_iterations, first=None,
           exact=True):
    """
    Newton iterations on f(., tau) from z, quasi-Newton between full evaluations.

    `evaluate` (z, tau) -> (f, J, f_tau) is the full evaluation, `residual_only`
    (z, tau) -> f the residual alone (some 15 to 40 times cheaper for a propagation without
    variational equations). Every update of z is followed by a residual-only evaluation and
    Broyden's update of J (Dennis and Schnabel, Numerical Methods for Unconstrained
    Optimization and Nonlinear Equations, SIAM 1996, section 8.1), for as long as each one
    divides the residual by at least 1/QUASI_NEWTON_CONTRACTION, or at least reduces it while
    fewer than RESIDUAL_BUDGET residual-only evaluations were made since the last full
    evaluation. Otherwise J is evaluated in full at the better of the last two points.
    Iterations stop when max|f| <= tolerance, when a step with a freshly evaluated J does not
    reduce the residual, after max_iterations + 1 full evaluations or
    (max_iterations + 1) * RESIDUAL_BUDGET updates, or when an evaluation fails (non-finite
    values).

    `first`, when given, is (f, J, f_tau) known at z (f None: not yet evaluated); `exact`
    says whether that J was evaluated at z, or is only valid near z (the predictor's, or the
    end of an earlier continuation): the iterations then start without a full evaluation.

    :return: (converged, z, f, J, f_tau, iterations): J that of the last full evaluation
        with the Broyden updates since, f_tau that of the last full evaluation, iterations
        the number of updates of z.
    """
    if first is None:
        f, jac, f_tau = evaluate(z, tau)
    else:
        f, jac, f_tau = first
        f = residual_only(z, tau) if f is None else f
    full = int(first is None or exact)
    fresh, updates, since = full == 1, 0, 0
    residual = _max_abs(f)
    while residual > tolerance:
        if (not np.isfinite(residual) or not np.all(np.isfinite(jac))
                or updates >= (max_iterations + 1) * RESIDUAL_BUDGET):
            break
        step = -np.linalg.lstsq(jac, f, rcond=None)[0]
        f_new = residual_only(z + step, tau)
        residual_new = _max_abs(f_new)
        updates, since = updates + 1, since + 1
        if residual_new < residual and (residual_new < QUASI_NEWTON_CONTRACTION * residual
                                        or since < RESIDUAL_BUDGET):
            jac = _broyden(jac, step, f_new - f)
            z, f, residual, fresh = z + step, f_new, residual_new, False
            continue
        if fresh and not residual_new < residual:
            break
        if residual_new < residual:
            z, f, residual = z + step, f_new, residual_new
        if full > max_iterations:
            break
        f, jac, f_tau = evaluate(z, tau)
        full, fresh, since = full + 1, True, 0
        residual = _max_abs(f)
    return residual <= tolerance, z, f, jac, f_tau, updates


def continue_to_one(system, z0, settings, progress=None, cancel=None, start=None):
    """
    Follow f(z, tau) = 0 from (z0, tau = 0) to tau = 1.

    :param system: callable (z, tau) -> (f, df/dz, df/dtau), numpy arrays, with a method
        `residual(z, tau)` -> f alone (cheaper: no derivatives), `contract.Problem` rule 4.
    :param z0: unknowns at tau = 0, where f(z0, 0) is zero (or is first corrected to zero).
    :param settings: a ContinuationSettings.
    :param progress: optional callable(tau, max_residual, step) called after every accepted step.
    :param cancel: optional callable() -> bool; when it returns True the continuation stops.
    :param start: optional (df/dz, df/dtau) valid near z0, for example the `jacobian` of the
        ContinuationResult that ended at z0 and zeros for a system that does not depend on
        tau: the start is then checked by the residual alone.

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
        exact = start is None
        ok, z, f, jac, f_tau, _ = newton(
            evaluate, cheap, z, 0.0, settings.corrector_tolerance,
            settings.max_newton_iterations, None if exact else (None, *start), exact)
        residual = _max_abs(f)
        if not ok:
            evaluate.check()
            return result(False, 'start_failed',
                          f'no solution at tau = 0 (residual {residual:.3e})')
        if not np.any(f_tau):
            # The system does not depend on tau (a warm start on the final problem): the
            # solution at tau = 0 is the one at tau = 1, corrected to the final tolerance.
            if residual > settings.final_tolerance:
                ok, z, f, jac, f_tau, _ = newton(evaluate, cheap, z, 1.0,
                                                 settings.final_tolerance,
                                                 settings.max_newton_iterations,
                                                 (f, jac, f_tau), exact)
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
                evaluate, cheap, z_guess, target, tolerance, settings.max_newton_iterations,
                (None, jac, f_tau), exact=False)
            if not ok:
                evaluate.check()
                rejected += 1
                if not exact:
                    # Retry the same step with the Jacobian evaluated at the last point.
                    f, jac, f_tau = evaluate(z, tau)
                    exact = True
                    if not (np.all(np.isfinite(jac)) and np.all(np.isfinite(f_tau))):
                        evaluate.check()
                        return result(False, 'stalled', f'the Jacobian at tau = {tau:.6g} '
                                      'could not be evaluated (integration failure)')
                    continue
                step = SHRINK * (target - tau)
                if step < settings.min_step:
                    residual_new = _max_abs(f_new)
                    return result(False, 'stalled',
                                  f'continuation stalled at tau = {tau:.6g}: step below '
                                  f'{settings.min_step:g} (last residual {residual_new:.3e})')
                continue
            z, f, jac, f_tau, tau = z_new, f_new, jac_new, f_tau_new, target
            exact = False
            residual = _max_abs(f)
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


def polish_start(result):
    """
    Start of a polish from the stage that ended at its point: (Jacobian, zero df/dtau).

    The polish solves the final problem at the requested integrator tolerance; the stage's
    Jacobian (at the continuation's tolerance) is good enough for its quasi-Newton iterations,
    so its first variational propagation is saved (a full one is made if they stop
    contracting).
    """
    return result.jacobian, np.zeros(len(result.z))
