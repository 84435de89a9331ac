"""
lowthrust_core: optimal many-revolution low-thrust transfers (Petukhov 2019), no ROS.

Conventions, stated once:

- Interface units: SI, with km and degrees where a key says so (`perigee_altitude_km`,
  `inclination_deg`, `thrust_n`, `isp_s`, `time_of_flight_days`); every unit is in the name.
  g0 = 9.80665 m/s^2.
- Canonical units inside the solver: length DU = GEO radius (6371 + 35793 km), mu = 1,
  mass = initial mass m0, time TU = sqrt(DU^3/mu). `units.CanonicalUnits` is the one place
  where values are converted; `spec.TransferSpec.units` gives the instance of a transfer.
- Elements: modified equinoctial (p, ex, ey, ix, iy, L) of Walker, Ireland, Owens (1985),
  with the solver state (p, ex, ey, ix, iy, L_K), L_K = L - K, and the auxiliary longitude K
  as independent variable (K0 = L0, Kf = K0 + 2 pi revolutions; see `dynamics`).
- Frames: inertial frame of the elements, the mean equator and equinox of J2000 (EME2000)
  for Earth orbits; thrust in the radial / transverse / normal frame of the osculating
  orbit. Pitch is measured in the orbit plane from the transverse direction toward the
  radial one, yaw out of the plane.
- Time: the dynamics run in TDB, the time t [TU] since the departure epoch `epoch_utc` (ISO
  8601, UTC), converted once (`spec.epoch_tdb_jd`); the CCSDS files are in TT.
- Results are objects: `solver.solve` returns a `solution.Solution` with `converged`,
  `status`, `message` and the numbers; a failed solve is a result, not an exception.
  Invalid input raises `spec.SpecError`, whose `field` names the offending key.

The names below are imported on first use (PEP 562 `__getattr__`): `import lowthrust_core`
and the command line (`lowthrust_core.cli`) start without loading the solver and heyoka.
"""

import importlib

_PUBLIC = {'Solution': 'solution', 'SpecError': 'spec', 'TransferSpec': 'spec', 'load': 'spec',
           'parse': 'spec', 'solve': 'solver'}
"""Public name -> the module of lowthrust_core that defines it."""

__all__ = sorted(_PUBLIC)


def __getattr__(name):
    """Return a public name (`lowthrust_core.solve`, ...), importing its module once."""
    if name not in _PUBLIC:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    value = getattr(importlib.import_module(f'.{_PUBLIC[name]}', __name__), name)
    globals()[name] = value
    return value


def __dir__():
    """List the module's names with the public ones not imported yet."""
    return sorted(set(globals()) | set(_PUBLIC))
