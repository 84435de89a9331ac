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

import dataclasses
import inspect
import time

import numpy as np

from . import continuation, flight_time_path, integrators, problems, revolution_search
from .solution import Solution

CONTINUATION_TOLERANCE = 1e-10
"""Integrator tolerance of the continuation stages (the polish uses the requested one)."""
STOPS = ('cancelled', 'time_budget')
"""Statuses of a solve stopped from outside (the cancellation hook, the time budget)."""


def continuation_settings(spec, time_budget_s=None, final_tolerance=None):
    """Build the ContinuationSettings of the spec's solver section."""
    s = spec.solver
    return continuation.ContinuationSettings(
        initial_step=s['initial_step'], min_step=s['min_step'],
        corrector_tolerance=s['corrector_tolerance'],
        final_tolerance=s['residual_tolerance'] if final_tolerance is None else final_tolerance,
        max_newton_iterations=s['max_newton_iterations'],
        time_budget_s=s['time_budget_s'] if time_budget_s is None else time_budget_s)


class Run:
    """
    One solve: the spec, its coarse twin, hooks, wall clock, counters over all stages.

    Problems (`contract.Problem.solve`) run their stages through it and build their
    Solution with `solution`.
    """

    def __init__(self, spec, progress, cancel, certify=True, resume=None):
        self.spec = spec
        self.certify = certify
        self.resume = resume
        """Where the warm start of a stopped solve was (`storage.SavedSolution.resume`):
        {'stage', 'smoothing'}, or None (a neighbour, or no warm start)."""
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
        self.progress_detail = {}
        """What a globalisation says of where it is (SI keys, `solve`'s `progress`): set by
        it before each stage it runs, passed to each progress call of that stage."""
        self.reached = {}
        """The last accepted continuation step of the solve, the one of the last progress
        call: `stage`, `step`, `tau` (empty before the first)."""
        self.stop = {}
        """Where the solve was stopped from outside (`STOPS`): `stage`, the stage that was
        running, and `solution`, the first Solution built after the stop (the last converged
        point, as the problem that was running saw it)."""

    def step(self, spec):
        """
        Return a run of another spec as a step of this solve (no certificate).

        It shares this run's clock, budget, hooks, counters and list of stages.
        """
        other = Run(spec, None, self.cancel, certify=False)
        other.progress = self.progress
        other.started, other.interrupt = self.started, self.interrupt
        other.compiled = self.compiled
        other.stats, other.stages = self.stats, self.stages
        other.progress_detail = self.progress_detail
        other.reached, other.stop = self.reached, self.stop
        return other

    def problem(self, factory, coarse=True):
        """
        Build a shooting function of the coarse (continuation) or the requested (polish) spec.

        :param factory: callable spec -> shooting function (with `interrupt`, `last_steps`).
        """
        problem = factory(self.coarse if coarse else self.spec)
        problem.interrupt = self.interrupt
        return problem

    def search_revolutions(self, problem, z0):
        """
        Search the revolution counts of a free range and longitude (`revolution_search`).

        The problems reach the search through the run, so that it sits above them in the
        module graph (docs/architecture.md, "Layers"): it drives their shooting functions.

        :param problem: the free-range, free-longitude shooting function.
        :param z0: its unknowns at the guessed range.
        :return: the ContinuationResult of the free-range conditions at the lowest trough.
        """
        return revolution_search.search(self, problem, z0)

    def start_at(self, revolutions):
        """Start this solve over another range [revolutions] (a free range's guess)."""
        self.spec = dataclasses.replace(self.spec, revolutions=float(revolutions))
        self.coarse = (self.spec.with_solver(integrator_tolerance=CONTINUATION_TOLERANCE)
                       if self.polish else self.spec)

    def follow_flight_time(self, problem, start):
        """
        Continue a fixed-time, free-range problem in the flight time (`flight_time_path`).

        Reached through the run, like `search_revolutions`, so that the continuation sits
        above the problems in the module graph (docs/architecture.md, "Layers").

        :param problem: the fixed-time, free-range, free-longitude shooting function
            (coarse: continuation), its conditions at the requested flight time.
        :param start: the converged minimum-time Solution over free revolutions, or the
            unknowns (numpy array) of a neighbouring solution at another flight time.
        :return: the ContinuationResult at the requested flight time.
        """
        return flight_time_path.follow_from(self, problem, start)

    def stage_end_tolerance(self):
        """Residual tolerance at the end of a continuation stage."""
        return (self.spec.solver['corrector_tolerance'] if self.polish
                else self.spec.solver['residual_tolerance'])

    def continue_stage(self, label, problem, system, z0, final_tolerance, set_up=0,
                       start=None, record=True, initial_step=None):
        """
        Run one continuation stage and count it (set_up: propagations made before).

        :param start: optional (df/dz, df/dtau) valid near z0 (`continuation.continue_to_one`),
            for a polish the Jacobian of the stage that ended at z0
            (`continuation.polish_start`).
        :param record: list it in `stages` (False: the caller records a group of them with
            `record_stage`).
        :param initial_step: first step in tau, when not the spec's solver.initial_step.
        """
        remaining = self.spec.solver['time_budget_s'] - (time.perf_counter() - self.started)
        settings = continuation_settings(self.spec, max(remaining, 1e-3), final_tolerance)
        if initial_step is not None:
            settings = dataclasses.replace(settings, initial_step=initial_step)
        counted = _Counted(system)
        done = (self.stats['propagations'] + self.stats['residual_propagations'] + set_up)

        def stage_progress(tau, residual, step):
            self.report(label, tau, residual, step, done + counted.count)
        result = continuation.continue_to_one(counted, z0, settings, stage_progress,
                                              self.cancel, start)
        reason = self.interrupt.reason
        if not result.converged and reason is not None and result.status != reason:
            # A propagation interrupted by the budget (or the cancellation) fails like a
            # diverging one, a moment before the continuation's own clock runs out.
            result = dataclasses.replace(result, status=reason,
                                         message=f'{reason} at tau = {result.tau:.6g}')
        self.stats['continuation_steps'] += result.steps
        self.stats['rejected_steps'] += result.rejected_steps
        self.stats['propagations'] += result.evaluations + set_up
        self.stats['residual_propagations'] += result.residual_evaluations
        self.stats['integrator_steps_last'] = int(problem.last_steps)
        self.stopped_in(label, result.status)
        if record:
            self.record_stage(label, result.status, result.tau, result.steps,
                              result.evaluations + set_up, result.max_residual,
                              result.rejected_steps, result.residual_evaluations)
        return result

    def stopped_in(self, label, status):
        """Note the stage that was running when the solve was stopped from outside (`STOPS`)."""
        if status in STOPS:
            self.stop.setdefault('stage', label)

    def report(self, label, tau, residual, step, propagations):
        """
        Make one progress call: where the solve is (`reached`), then the hook, with the detail.

        Every progress call of a solve goes through here, so that a stopped solve reports
        the stage, step and tau of its last progress line (`stopped_message`).
        """
        self.reached.update(stage=label, step=int(step), tau=float(tau))
        if self.progress is not None:
            detail = dict(self.progress_detail, elapsed_s=time.perf_counter() - self.started)
            self.progress(tau, residual, step, label, propagations, detail)

    def record_stage(self, label, status, tau, steps, propagations, max_residual,
                     rejected_steps=0, residual_propagations=0):
        """
        List a stage in `stages` (summary JSON: stage, status, tau, steps, ...).

        Its counters are those the stage added to `stats` (docs/solver.md, "Counters"):
        `steps` to continuation_steps, `rejected_steps`, `propagations` (with variational
        equations), `residual_propagations` (without), so that each of them in the stats is
        the sum over the stages.
        """
        self.stages.append({'stage': label, 'status': status, 'tau': float(tau),
                            'steps': int(steps), 'rejected_steps': int(rejected_steps),
                            'propagations': int(propagations),
                            'residual_propagations': int(residual_propagations),
                            'max_residual': float(max_residual)})

    def finish(self):
        """Return the stats, with compile and wall times."""
        self.stats['compile_time_s'] = sum(integrators.COMPILE_SECONDS.values()) - self.compiled
        self.stats['wall_time_s'] = time.perf_counter() - self.started
        self.stats['stages'] = self.stages
        self.stats['reached'] = dict(self.reached) or None
        if 'stage' in self.stop:
            self.stats['stopped_in'] = self.stop['stage']
        return self.stats

    def solution(self, converged, status, message, max_residual, tau, costates, trajectory,
                 finish=True):
        """
        Build the Solution of this run (with its stats unless finish is False).

        A solve stopped from outside (`STOPS`) is the point it had reached when stopped: the
        first Solution built after the stop is kept, with the message of `stopped_message`,
        and returned again by the callers that build theirs after it (a step of the solve
        whose caller then tries another path, which the stop ends at once).
        """
        if not converged and (status in STOPS or self.stop):
            first = self.stop.get('solution')
            if first is None:
                first = Solution(self.spec, False, status, message, max_residual, tau,
                                 np.asarray(costates, dtype=float), trajectory, {})
                self.stop['solution'] = first
            return Solution(self.spec, False, first.status, self.stopped_message(first.status),
                            first.max_residual, self.reached.get('tau', 0.0), first.costates,
                            first.trajectory, self.finish() if finish else {})
        return Solution(self.spec, converged, status, message, max_residual, tau,
                        np.asarray(costates, dtype=float), trajectory,
                        self.finish() if finish else {})

    def stopped_message(self, status):
        """
        Say where a solve stopped from outside was: the stage and tau of the last progress call.

        `<stage> stage of <problem>: <reason> at tau = <tau> (step <n>)`, and when the stop came
        before the first step of the stage that was running, that stage too.
        """
        spec, reached = self.spec, self.reached
        reason = (f'solver.time_budget_s = {spec.solver["time_budget_s"]:g} s exhausted'
                  if status == 'time_budget' else 'cancelled')
        if not reached:
            stage = self.stop.get('stage', 'first')
            return f'{stage} stage of {spec.problem}: {reason} before the first step'
        message = (f'{reached["stage"]} stage of {spec.problem}: {reason} at tau = '
                   f'{reached["tau"]:.6g} (step {reached["step"]})')
        running = self.stop.get('stage')
        if running is not None and running != reached['stage']:
            message += f', before the first step of the {running} stage'
        return message

    def message(self, result, label=None):
        """Say why a solve stopped; for a failure name the stage, and the likely cause."""
        spec = self.spec
        if result.converged:
            stages_done = ', '.join(f'{s["stage"]} ({s["steps"]} steps)' for s in self.stages)
            return (f'converged: {stages_done}; {self.stats["propagations"]} propagations + '
                    f'{self.stats["residual_propagations"]} residual-only{self.start_note()}')
        if result.status in STOPS:
            return self.stopped_message(result.status) + self.start_note()
        label = label or (self.stages[-1]['stage'] if self.stages else 'first')
        message = f'{label} stage of {spec.problem}: {result.message}'
        ratio = self.stats.get('thrust_screen_ratio')
        if ratio is not None and ratio > 1.0:
            message += (f'; the power-limited rms acceleration is {ratio:.2f} times T/m0, so '
                        f'spacecraft.thrust_n may be too low for {binding_limit(spec)}')
        elif (spec.time_of_flight_days is not None and result.status == 'stalled'
              and 'minimum_time' not in self.stats):  # else the time is known feasible
            message += (f'; time_of_flight_days is fixed at {spec.time_of_flight_days:g} days: '
                        'if that is below the flight time of the fastest transfer (problem: '
                        'min_time), no transfer meets it')
        return message + self.start_note()

    def start_note(self):
        """Say where the search over revolutions started ('' when it did not pick one)."""
        start = self.stats.get('revolution_start')
        if start is None:
            return ''
        guess = start['guess_revolutions']
        given = ('no guess' if guess is None else f'the guess {guess:g}')
        return (f'; the search over revolutions started at {start["start_revolutions"]:.4g} '
                f'revolutions ({given})')


def binding_limit(spec):
    """Name what a request fixes that a thrust too low cannot meet: its range, its time."""
    fixed = []
    if spec.angular_range == 'fixed':
        fixed.append(f'revolutions = {spec.revolutions:g}')
    if spec.time_of_flight_days is not None:
        fixed.append(f'time_of_flight_days = {spec.time_of_flight_days:g}')
    return ' and '.join(fixed) if fixed else 'the guessed angular range'


class _Counted:
    """A continuation system that counts its propagations (with and without derivatives)."""

    def __init__(self, system):
        self.system = system
        self.count = 0

    def __call__(self, z, tau):
        self.count += 1
        return self.system(z, tau)

    def residual(self, z, tau):
        self.count += 1
        return self.system.residual(z, tau)


def _wrap_progress(progress):
    """
    Accept progress callbacks of 3 to 6 arguments.

    (tau, residual, step), + the stage label, + the propagations made so far in the solve,
    + the detail dict (`solve`).
    """
    if progress is None:
        return None
    signature = inspect.signature(progress)
    for count in (6, 5, 4, 3):
        try:
            signature.bind(*(0.0, 0.0, 0, '', 0, {})[:count])
        except TypeError:
            continue
        return lambda *values: progress(*values[:count])
    raise TypeError('progress must accept (tau, residual, step[, stage[, propagations'
                    '[, detail]]])')


def import_libraries(spec):
    """
    Import the libraries that the solve of `spec` loads on first use, before its clock starts.

    The constant-thrust problems (those with a thruster) find their switching times with
    scipy's brentq and certify with its solve_ivp: 0.3 to 1 s of import, which a
    power-limited solve does without (docs/benchmarks.md, start-up). Imported here, it stays
    out of `wall_time_s`, as when every module was imported with the solver.
    """
    if problems.get(spec.problem).requires_thruster:
        import scipy.integrate  # noqa: F401
        import scipy.interpolate  # noqa: F401
        import scipy.optimize  # noqa: F401


def solve(spec, progress=None, cancel=None, initial_costates=None, certify=True, resume=None):
    """
    Solve the transfer `spec` with the problem `problems.REGISTRY[spec.problem]`.

    :param spec: a validated TransferSpec.
    :param progress: optional callable(tau, max_residual, step[, stage[, propagations[,
        detail]]]) after each accepted continuation step (propagations: all made so far in
        the solve; detail: a dict with `elapsed_s`, the wall time of the solve so far [s],
        and what the running globalisation says of where it is, in SI: for the search over
        revolutions `revolutions` (the range being tried), `cost` and `cost_name`
        (`final_mass_kg` or `energy_cost_m2_s3`), `best_revolutions` and `best_cost`; for
        a continuation in the flight time `time_of_flight_days`).
    :param cancel: optional callable() -> bool, polled during every propagation.
    :param initial_costates: optional costates (canonical, as in `Solution.costates`) to
        start from, for example a neighbouring solution: 6 values start the power-limited
        stage, 7 (with l_m) are corrected by Newton directly on the final constant-thrust
        problem. Without them: zero costates (the Kepler orbit) for the power-limited
        problem, and its solution for the others.
    :param certify: fly a converged constant-thrust solution's control again
        (`certificate.certify_solution`, in `Solution.certificate`); False skips it.
    :param resume: with `initial_costates` the point of a stopped solve of the same spec,
        where it was (`storage.SavedSolution.resume`: {'stage', 'smoothing'}): a
        fixed-time solve with the range and longitude free continues from that point
        (`constant_thrust.ConstantThrust.solve`). None: the costates are a neighbour's.
    :return: A Solution; check `converged`, `status` and `message`.
    """
    import_libraries(spec)
    run = Run(spec, progress, cancel, certify, resume)
    if initial_costates is None and revolution_search.picks_start(spec):
        run.start_at(revolution_search.start_revolutions(run))
    return problems.get(spec.problem)(run.spec).solve(run, initial_costates)
