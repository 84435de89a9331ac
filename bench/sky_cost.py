"""
Cost of one propagation under the sky (the Sun, the Moon, the shadow) against J2 alone.

Run from the repository root:

    .venv/bin/python bench/sky_cost.py            # case C, J2 vs J2 + Sun + Moon at 2027-03-20
    .venv/bin/python bench/sky_cost.py --shadow   # ... + the conical shadow
    .venv/bin/python bench/sky_cost.py --before   # ... + the sky with heyoka's var_ode_sys
    .venv/bin/python bench/sky_cost.py --case seed_ot_10rev.yaml --sky third_body.sun=true

The case is solved once with J2 only (its fuel-optimal solution); then the shooting function
of the end conditions' stage (`constant_thrust.ConstantThrustEnd`, the one that carries the
sky) is built for the spec with J2 only and for the spec with J2 and the sky, and one
propagation of each (with variational equations: `end_state`; without: `terminal_state`)
from that solution is timed, fastest of REPEAT interleaved runs. With --before, a third
system: the sky's variational equations built by heyoka's `var_ode_sys` as before
2026-12-22 (the solver now builds them from the explicit Jacobian,
`integrators.variational_equations`); its residual-only propagation is the sky's.

Printed: the compile time of each system (every integrator and function the shooting
function builds), the length of heyoka's decomposition of the variational and of the
residual-only integrator (operations), the integrator steps, the wall time per propagation
and per step and the ratio to J2, with the load average (the machine is shared: only the
same-run ratio means something). The spec refuses `eclipses` for now (docs/validation.md,
"The Earth's shadow in the seed cases"): --shadow adds the conical shadow to the sky's
forces directly (`forces.active`), as the tests do.
"""

import argparse
import os
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import heyoka as hy  # noqa: E402 - the repository root is put on the path first
import lowthrust_core as lc  # noqa: E402
from lowthrust_core import constant_thrust, forces, integrators, shadow  # noqa: E402
from lowthrust_core.power_limited import costate_scale  # noqa: E402

TRANSFERS = ROOT / 'config' / 'transfers'
EARTH_J2 = 'central_body.j2=1.08262668e-3'
SKY = ('epoch_utc=2027-03-20T12:00:00', 'third_body.sun=true', 'third_body.moon=true')
"""The sky of the default run."""
REPEAT = 3
"""Interleaved repetitions of each propagation; the fastest is kept."""
KINDS = ('end_state', 'terminal_state')


def shooting(spec, costates):
    """Return the end conditions' shooting function of a spec, its start and compile time."""
    before = sum(integrators.COMPILE_SECONDS.values())
    shoot = constant_thrust.FuelOptimal(spec).end_shooting(spec)
    z = shoot.conditions.join(costates[shoot.free], shoot.geometry.kf, 0.0)
    shoot.terminal_state(z)  # compiles the extremal too
    shoot.end_state(z)  # and the variational system
    return shoot, z, sum(integrators.COMPILE_SECONDS.values()) - before


def heyoka_variational(system, arguments, perturbations):
    """The variational system as before 2026-12-22: heyoka's var_ode_sys for every system."""
    return hy.var_ode_sys(system, arguments, order=1)


def operations(shoot):
    """Decomposition lengths of the variational and of the residual-only integrator."""
    extremal = integrators.constant_thrust_extremal(
        shoot.spec.solver['integrator_tolerance'], shoot.form, shoot.regularised,
        shoot.homotopy, shoot.perturbations, shoot.timed)
    return len(shoot.compiled.integrator.decomposition), len(extremal.integrator.decomposition)


def timed(call):
    """Return the wall time [s] of call(), and its result."""
    started = time.perf_counter()
    result = call()
    return time.perf_counter() - started, result


def main():
    """Solve the case with J2, then time the propagations with and without the sky."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--case', default='seed_ot_20rev.yaml')
    parser.add_argument('--sky', action='append', default=None, metavar='KEY=VALUE')
    parser.add_argument('--shadow', action='store_true', help='add the conical shadow')
    parser.add_argument('--before', action='store_true',
                        help="also the sky with heyoka's var_ode_sys (the form before)")
    args = parser.parse_args()
    if args.shadow:
        steady = forces.active
        forces.active = lambda spec: steady(spec) + ((shadow.Conical,) if spec.time_dependent
                                                     else ())
    base = lc.load(TRANSFERS / args.case, [EARTH_J2])
    sky = lc.load(TRANSFERS / args.case, [EARTH_J2, *(args.sky or SKY)])
    solution = lc.solve(base, certify=False)
    print(f'{args.case} with J2: converged {solution.converged}, '
          f'{solution.summary()["final_mass_kg"]:.4f} kg; sigma {costate_scale(base):.6g}')
    systems = {}
    labels = (('j2', base), ('sky', sky)) + ((('sky_before', sky),) if args.before else ())
    for label, spec in labels:
        if label == 'sky_before':
            integrators.constant_thrust_variational.cache_clear()
            explicit, integrators._variational = integrators._variational, heyoka_variational
        systems[label] = shooting(spec, solution.costates)
        if label == 'sky_before':
            integrators._variational = explicit
        ops = operations(systems[label][0])
        print(f'{label}: compile {systems[label][2]:.1f} s, operations {ops[0]} (variational) '
              f'/ {ops[1]} (residual-only)', flush=True)
    best = {}
    for _ in range(REPEAT):
        for label, (shoot, z, _) in systems.items():
            for kind in KINDS:
                seconds, _ = timed(lambda: getattr(shoot, kind)(z))
                steps = shoot.last_steps
                key = (label, kind)
                best[key] = min(best.get(key, (float('inf'), 0)), (seconds, steps))
    print(f'load average {os.getloadavg()[0]:.2f}')
    for kind in KINDS:
        j2 = best[('j2', kind)]
        for label in systems:
            seconds, steps = best[(label, kind)]
            print(f'{kind} {label}: {seconds:.3f} s, variational steps {steps}, '
                  f'{1e3 * seconds / steps:.3f} ms/step, ratio to j2 {seconds / j2[0]:.2f}')


if __name__ == '__main__':
    main()
