"""
The registry of problems: the one place where a problem's name selects its implementation.

Each entry follows the contract of `contract.Problem`; the spec reader, the solver, the CLI
and the ROS node's parameters read the names from here.
"""

from .constant_thrust import FuelOptimal, MinimumTime
from .power_limited import PowerLimited

REGISTRY = {problem.name: problem for problem in (PowerLimited, FuelOptimal, MinimumTime)}
"""Problem name (the spec's `problem`) -> its `contract.Problem` class."""


def get(name):
    """Return the Problem class registered as `name` (KeyError naming the known ones)."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise KeyError(f'unknown problem {name!r} (one of {", ".join(REGISTRY)})') from None
