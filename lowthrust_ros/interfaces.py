"""
The typed interfaces of the node (package lowthrust_interfaces): feedback and result messages.

Reference of the fields: docs/ros-interfaces.md and the comments in
lowthrust_interfaces/action/OptimiseTransfer.action. The typed result fields repeat keys of
the summary JSON (`summary_json`); a number the summary leaves out or gives as null (the
energy of a constant-thrust transfer) is NaN, a count it leaves out is 0.

lowthrust_interfaces is optional: a workspace built without it (a plain `colcon build` of
the repository in `src/`, whose crawl stops at the repository's own package.xml) still runs
the node with the standard interfaces. `AVAILABLE` tells whether it was found; when not,
`MISSING` says why and the message classes are None (`workspace.build_command` gives the
command that builds it).
"""

import json
import math
import sys

from trajectory_msgs.msg import JointTrajectory


def _why_missing(error):
    """Say why the import failed: not found, or found only as its source folder."""
    package = sys.modules.get('lowthrust_interfaces')
    if package is not None and getattr(package, '__file__', None) is None:
        # A namespace package: the repository's folder on sys.path (the checkout, put there
        # by scripts/setup.sh), without the generated modules of a build.
        return f'only its source folder {", ".join(package.__path__)} is on sys.path'
    return f'{type(error).__name__}: {error}'


TYPED_CLASSES = ('OptimiseTransfer', 'PlanTransfer', 'ValidateTransfer')
"""The message classes of lowthrust_interfaces, attributes of this module (None if missing)."""


def _load():
    """
    Import the typed interfaces: (dict of the classes, None), or (None, why they are missing).

    A failed import leaves nothing of lowthrust_interfaces in sys.modules, so that a later
    look, after a build was put on sys.path (a test's workspace), finds it.
    """
    try:
        from lowthrust_interfaces.action import OptimiseTransfer
        from lowthrust_interfaces.srv import PlanTransfer, ValidateTransfer
    except ImportError as error:
        missing = _why_missing(error)
        for name in [name for name in sys.modules if name.split('.')[0] ==
                     'lowthrust_interfaces']:
            del sys.modules[name]
        return None, missing
    return {'OptimiseTransfer': OptimiseTransfer, 'PlanTransfer': PlanTransfer,
            'ValidateTransfer': ValidateTransfer}, None


def __getattr__(name):
    """
    Resolve `AVAILABLE`, `MISSING` and the classes of TYPED_CLASSES on use.

    Found once, they are kept (module globals); missing, they are looked for again at the
    next use. AVAILABLE tells whether the generated Python modules of lowthrust_interfaces
    are installed, MISSING why not (None when they are).
    """
    if name not in TYPED_CLASSES + ('AVAILABLE', 'MISSING'):
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    classes, missing = _load()
    if classes is not None:
        globals().update(classes, AVAILABLE=True, MISSING=None)
    if name == 'AVAILABLE':
        return classes is not None
    if name == 'MISSING':
        return missing
    return None if classes is None else classes[name]


TYPED_NAMES = ('~/optimise_transfer', '~/plan_transfer', '~/validate_transfer')
"""The action and the two services that need lowthrust_interfaces."""

NUMBER_FIELDS = ('final_mass_kg', 'propellant_kg', 'time_of_flight_days', 'revolutions',
                 'energy_cost_m2_s3', 'max_residual')
"""Result fields of type float64, named as the summary keys they repeat."""

FEEDBACK_NUMBERS = ('revolutions', 'cost', 'best_revolutions', 'best_cost',
                    'time_of_flight_days')
"""Feedback fields of type float64 from the solver's progress detail (NaN when absent)."""


def _number(values, key):
    value = values.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return math.nan
    return float(value)


def feedback(progress):
    """
    Build the feedback of one continuation step.

    :param progress: the worker's progress values: stage, tau [1], max_residual [canonical],
        propagations (made so far in the solve), elapsed_s [s], and what the solver's
        globalisation says of where it is, each only when it says it: revolutions,
        cost, cost_name, best_revolutions, best_cost, time_of_flight_days
        (lowthrust_ros.worker, `lowthrust_core.solve`'s progress detail).
    """
    msg = __getattr__('OptimiseTransfer').Feedback(
        stage=str(progress.get('stage', '')), tau=float(progress['tau']),
        max_residual=float(progress['max_residual']),
        elapsed_s=float(progress['elapsed_s']),
        propagations=int(progress['propagations']),
        cost_name=str(progress.get('cost_name') or ''))
    for key in FEEDBACK_NUMBERS:
        setattr(msg, key, _number(progress, key))
    return msg


def result(request_id, status, message, values, control=None, elements=None):
    """
    Build the result of a goal.

    :param request_id: the request answered.
    :param status: the solver's status, or busy / invalid / crashed / error.
    :param message: one sentence.
    :param values: the summary values (may be empty: a refused goal); `summary_json` is
        their JSON together with request_id, status and message.
    :param control: the ~/control_profile message of a converged solve, else None.
    :param elements: the ~/osculating_elements message of a converged solve, else None.
    """
    summary = {'request_id': request_id, **values, 'status': status, 'message': message}
    msg = __getattr__('OptimiseTransfer').Result(
        converged=values.get('converged') is True, status=status, message=message,
        request_id=request_id, thrust_arc_count=int(values.get('thrust_arc_count', 0)),
        certificate_passes=values.get('certificate_passes') is True,
        certificate_max_element_error=_number(values.get('certificate') or {},
                                              'max_element_error'),
        summary_json=json.dumps(summary, default=float))
    for key in NUMBER_FIELDS:
        setattr(msg, key, _number(values, key))
    msg.control_profile = control if control is not None else JointTrajectory()
    msg.osculating_elements = elements if elements is not None else JointTrajectory()
    return msg
