"""
Prototype for lowthrust_core/solver.py: start the polish from the last stage's Jacobian.

Run through bench/compare.py (`--head-patch bench/prototypes/polish_start.py`). The polish
(Newton on the final problem at the requested integrator tolerance) now begins with a full
variational propagation at that tolerance, only for its Jacobian; the continuation that ended
at the same point has one (`ContinuationResult.jacobian`, at the continuation's integrator
tolerance) and the final problem does not depend on tau, so `continuation.continue_to_one(...,
start=(jacobian, zeros))` checks the start by the residual alone and evaluates the Jacobian
only if the quasi-Newton iterations stop contracting. The change in solver.py it stands for:
`Run.continue_stage` takes `start=None` and passes it to `continue_to_one`, and the two
polish calls (`_power_limited`, `_constant_thrust`) pass
`start=(result.jacobian, np.zeros(len(result.z)))` of the stage that ended there; and
`PowerLimitedProblem.__init__` sets `self.last_steps = 0` (as `ConstantThrustProblem` does),
since a polish may now make no variational propagation.
"""

from lowthrust_core import continuation, solver
import numpy as np

RUN = getattr(solver, 'Run', None) or solver._Run
"""The solve-run class of solver.py (`_Run` before the problem registry, `Run` since)."""
_original = RUN.continue_stage


def continue_stage(self, label, problem, system, z0, final_tolerance, set_up=0):
    """Run the stage as `RUN.continue_stage`; a polish starts from the last Jacobian."""
    problem.last_steps = getattr(problem, 'last_steps', 0)
    previous = getattr(self, 'last_result', None)
    if label != 'polish' or previous is None or not previous.converged:
        result = _original(self, label, problem, system, z0, final_tolerance, set_up)
    else:
        start = (previous.jacobian, np.zeros(len(previous.z)))
        call = continuation.continue_to_one

        def with_start(*args, **kwargs):
            return call(*args, start=start, **kwargs)
        continuation.continue_to_one = with_start
        try:
            result = _original(self, label, problem, system, z0, final_tolerance, set_up)
        finally:
            continuation.continue_to_one = call
    self.last_result = result
    return result


RUN.continue_stage = continue_stage
