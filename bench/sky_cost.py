"""
Cost of one propagation under the sky (the Sun, the Moon, the shadow) against J2 alone.

Run from the repository root:

    .venv/bin/python bench/sky_cost.py            # case C, J2 vs J2 + Sun + Moon at 2027-03-20
    .venv/bin/python bench/sky_cost.py --shadow   # ... + the conical shadow
    .venv/bin/python bench/sky_cost.py --before   # ... + the sky with heyoka's var_ode_sys
    .venv/bin/python bench/sky_cost.py --case seed_ot_10rev.yaml --sky third_body.sun=true
    .venv/bin/python bench/sky_cost.py --moon-threshold 1e-5 --costates /tmp/c.npy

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
same-run ratio means something; the CPU time of the propagating thread, less sensitive to
the other jobs, is printed beside the wall time). The spec refuses `eclipses` for now
(docs/validation.md, "The Earth's shadow in the seed cases"): --shadow sets the conical
shadow on the spec directly (`dataclasses.replace`). --moon-threshold flies ELP2000 at
another truncation than `ephemeris.MOON_THRESHOLD`; --costates keeps the J2 solution's
costates in a file (solved once, read by the next runs).
"""

import argparse
import dataclasses
import functools
import os
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import heyoka as hy  # noqa: E402 - the repository root is put on the path first
import lowthrust_core as lc  # noqa: E402
from lowthrust_core import constant_thrust, ephemeris, integrators  # noqa: E402
import numpy as np  # noqa: E402

TRANSFERS = ROOT / 'config' / 'transfers'
EARTH_J2 = 'central_body.j2=1.08262668e-3'
SKY = ('epoch_utc=2027-03-20T12:00:00', 'third_body.sun=true', 'third_body.moon=true')
"""The sky of the default run."""
REPEAT = 3
"""Interleaved repetitions of each propagation; the fastest is kept."""
KINDS = ('end_state', 'terminal_state')


def shooting(spec, costates):
    """
    Return the end conditions' shooting function of a spec, its start and compile time.

    The compile time: that of every system built (or rebuilt) here (`COMPILE_SECONDS`).
    """
    before = dict(integrators.COMPILE_SECONDS)
    shoot = constant_thrust.FuelOptimal(spec).end_shooting(spec)
    z = shoot.conditions.join(costates[shoot.free], shoot.geometry.kf, 0.0)
    shoot.terminal_state(z)  # compiles the extremal too
    shoot.end_state(z)  # and the variational system
    return shoot, z, sum(seconds for key, seconds in integrators.COMPILE_SECONDS.items()
                         if before.get(key) != seconds)


def heyoka_variational(system, arguments, perturbations):
    """Build the variational system as before 2026-12-22: heyoka's var_ode_sys always."""
    return hy.var_ode_sys(system, arguments, order=1)


def operations(shoot):
    """Decomposition lengths of the variational and of the residual-only integrator."""
    extremal = integrators.constant_thrust_extremal(
        shoot.spec.solver['integrator_tolerance'], shoot.form, shoot.regularised,
        shoot.homotopy, shoot.perturbations, shoot.timed)
    return len(shoot.compiled.integrator.decomposition), len(extremal.integrator.decomposition)


def timed(call):
    """Return the wall time [s] and the thread's CPU time [s] of call()."""
    started, cpu = time.perf_counter(), time.thread_time()
    call()
    return time.perf_counter() - started, time.thread_time() - cpu


def j2_costates(spec, path):
    """Return the costates of the J2 solution: solved, or read from `path` if given."""
    if path is not None and os.path.exists(path):
        return np.load(path)
    solution = lc.solve(spec, certify=False)
    print(f'with J2: converged {solution.converged}, '
          f'{solution.summary()["final_mass_kg"]:.4f} kg')
    if path is not None:
        np.save(path, solution.costates)
    return solution.costates


def main():
    """Solve the case with J2, then time the propagations with and without the sky."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--case', default='seed_ot_20rev.yaml')
    parser.add_argument('--sky', action='append', default=None, metavar='KEY=VALUE')
    parser.add_argument('--shadow', action='store_true', help='add the conical shadow')
    parser.add_argument('--before', action='store_true',
                        help="also the sky with heyoka's var_ode_sys (the form before)")
    parser.add_argument('--moon-threshold', type=float, default=None)
    parser.add_argument('--costates', default=None, help='file of the J2 costates (.npy)')
    args = parser.parse_args()
    if args.moon_threshold is not None:
        ephemeris.moon_position = functools.partial(ephemeris.moon_position,
                                                    thresh=args.moon_threshold)
    base = lc.load(TRANSFERS / args.case, [EARTH_J2])
    sky = lc.load(TRANSFERS / args.case, [EARTH_J2, *(args.sky or SKY)])
    if args.shadow:
        sky = dataclasses.replace(sky, eclipses='conical')
    print(f'{args.case}, sky: {", ".join(args.sky or SKY)}'
          f'{", conical shadow" if args.shadow else ""}; Moon at '
          f'{args.moon_threshold or ephemeris.MOON_THRESHOLD:g}')
    costates = j2_costates(base, args.costates)
    systems = {}
    labels = (('j2', base), ('sky', sky)) + ((('sky_before', sky),) if args.before else ())
    for label, spec in labels:
        if label == 'sky_before':
            integrators.constant_thrust_variational.cache_clear()
            explicit, integrators._variational = integrators._variational, heyoka_variational
        started = time.perf_counter()
        shoot, z, compile_s = shooting(spec, costates)
        systems[label] = shoot, z
        build = time.perf_counter() - started
        if label == 'sky_before':
            integrators._variational = explicit
        ops = operations(shoot)
        print(f'{label}: compile {compile_s:.1f} s (with the first runs {build:.1f} s), '
              f'operations {ops[0]} (variational) / {ops[1]} (residual-only)', flush=True)
    best = {}
    for _ in range(REPEAT):
        for label, (shoot, z) in systems.items():
            for kind in KINDS:
                wall, cpu = timed(lambda: getattr(shoot, kind)(z))
                key = (label, kind)
                old = best.get(key, (float('inf'), float('inf'), 0))
                best[key] = (min(old[0], wall), min(old[1], cpu), shoot.last_steps)
    print(f'load average {os.getloadavg()[0]:.2f}')
    for kind in KINDS:
        j2 = best[('j2', kind)]
        for label in systems:
            wall, cpu, steps = best[(label, kind)]
            print(f'{kind} {label}: wall {wall:.3f} s, CPU {cpu:.3f} s, steps {steps}, '
                  f'{1e3 * cpu / steps:.3f} ms CPU/step, ratio to j2 wall {wall / j2[0]:.2f}, '
                  f'CPU {cpu / j2[1]:.2f}')


if __name__ == '__main__':
    main()
