"""
The typed interfaces of the node (package lowthrust_interfaces): feedback and result messages.

Reference of the fields: docs/ros-interfaces.md and the comments in
lowthrust_interfaces/action/OptimiseTransfer.action. The typed result fields repeat keys of
the summary JSON (`summary_json`); a number the summary leaves out or gives as null (the
energy of a constant-thrust transfer) is NaN, a count it leaves out is 0.
"""

import json
import math

from lowthrust_interfaces.action import OptimiseTransfer
from trajectory_msgs.msg import JointTrajectory

NUMBER_FIELDS = ('final_mass_kg', 'propellant_kg', 'time_of_flight_days', 'revolutions',
                 'energy_cost_m2_s3', 'max_residual')
"""Result fields of type float64, named as the summary keys they repeat."""


def _number(values, key):
    value = values.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return math.nan
    return float(value)


def feedback(progress):
    """
    Build the feedback of one continuation step.

    :param progress: the worker's progress values: stage, tau [1], max_residual [canonical],
        propagations (made so far in the solve), elapsed_s [s] (lowthrust_ros.worker).
    """
    return OptimiseTransfer.Feedback(
        stage=str(progress.get('stage', '')), tau=float(progress['tau']),
        max_residual=float(progress['max_residual']),
        elapsed_s=float(progress['elapsed_s']),
        propagations=int(progress['propagations']))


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
    msg = OptimiseTransfer.Result(
        converged=values.get('converged') is True, status=status, message=message,
        request_id=request_id, thrust_arc_count=int(values.get('thrust_arc_count', 0)),
        summary_json=json.dumps(summary, default=float))
    for key in NUMBER_FIELDS:
        setattr(msg, key, _number(values, key))
    msg.control_profile = control if control is not None else JointTrajectory()
    msg.osculating_elements = elements if elements is not None else JointTrajectory()
    return msg
