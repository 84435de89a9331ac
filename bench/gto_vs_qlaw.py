r"""
GTO to GEO: pyqlaw's always-thrusting Q-law run and lowthrust's minimum time, in one process.

Run from the repository root with pyqlaw, a benchmark-only dependency, in a venv of its own
that sees the project's packages (its sympy would slow heyoka's import in .venv; the
commands: docs/benchmarks.md, "The search over revolutions"):

    PYTHONPATH=. /tmp/qlaw-venv/bin/python bench/gto_vs_qlaw.py  # guesses 60, 80, 100, none
    PYTHONPATH=. /tmp/qlaw-venv/bin/python bench/gto_vs_qlaw.py --guesses 80 --repeats 2

The data are config/transfers/gto_geo_mintime.yaml (pyqlaw's GTO-to-GEO example: 1000 kg,
0.45 N, exhaust velocity 14.72 km/s = Isp 1500.5124 s x 9.81 m/s^2). pyqlaw runs its Q-law
feedback (Petropoulos' Lyapunov function on the SMA-MEE elements, RK4, no coasting) until
the target's a, f, g, h, k are within its default tolerance; it is run once to compile its
numba kernels and then --repeats times, the median wall time being the reference. lowthrust
solves minimum time over any number of revolutions with a free arrival longitude from each
guess (`none`: the spec without `revolutions`), certified; each is a fresh solve in this
process after one warm-up solve of the power-limited 20-revolution case (which compiles the
common integrators; the min-time ones are compiled inside the first GTO solve, reported
apart). A warm pyqlaw run also goes before and after each solve: on a shared machine the
load moves within a minute, and `x pyqlaw beside` is the ratio to the mean of those two.
Printed: wall times, their ratios to pyqlaw's, flight time, final mass, revolutions.
"""

import argparse
import math
import os
import pathlib
import statistics
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import lowthrust_core as lc  # noqa: E402 - the repository root is put on the path first
import numpy as np  # noqa: E402,I100 - after the path set-up, like lowthrust_core

SPEC = ROOT / 'config' / 'transfers' / 'gto_geo_mintime.yaml'
WARM_UP = ROOT / 'config' / 'transfers' / 'seed_om_20rev.yaml'
G0_QLAW_M_S2 = 9.81
"""g0 of pyqlaw's example (exhaust velocity 14.72 km/s from its Isp)."""
T_STEP = 0.1
"""pyqlaw's fixed RK4 step [time units of the target's orbit, 1/(2 pi) of its period]."""


def qlaw_run(spec):
    """Run pyqlaw on the spec's data; return (wall s, days, final kg, converged)."""
    import pyqlaw
    mu = spec.mu_km3_s2 * 1e9
    length = spec.target_orbit.semi_major_axis_km * 1e3
    time_unit = math.sqrt(length ** 3 / mu)
    mass = spec.spacecraft.mass_kg
    force = mass * length / time_unit ** 2
    exhaust = spec.spacecraft.isp_s * G0_QLAW_M_S2
    start, target = spec.initial_orbit, spec.target_orbit
    oe0 = pyqlaw.kep2mee_with_a(np.array([
        start.semi_major_axis_km * 1e3 / length, start.eccentricity,
        math.radians(start.inclination_deg), math.radians(start.raan_deg),
        math.radians(start.arg_perigee_deg), math.radians(start.true_longitude_deg)]))
    oe_t = pyqlaw.kep2mee_with_a(np.array([
        1.0, max(target.eccentricity, 1e-3), math.radians(target.inclination_deg),
        math.radians(target.raan_deg), math.radians(target.arg_perigee_deg), 0.0]))
    started = time.perf_counter()
    problem = pyqlaw.QLaw(integrator='rk4', elements_type='mee_with_a', verbosity=0)
    problem.set_problem(oe0, oe_t, 1.0, spec.spacecraft.thrust_n / force,
                        spec.spacecraft.thrust_n / exhaust * time_unit / mass,
                        tf_max=10000.0, t_step=T_STEP, woe=[1.0, 1.0, 1.0, 1.0, 1.0])
    problem.solve(eta_a=0.0, eta_r=0.0)
    wall = time.perf_counter() - started
    return (wall, problem.times[-1] * time_unit / 86400.0, problem.masses[-1] * mass,
            bool(problem.converge))


def lowthrust_run(guess):
    """Solve the GTO minimum time from a guess (None: no revolutions); return a dict."""
    overrides = [f'revolutions={"null" if guess is None else guess}',
                 'solver.time_budget_s=3600']
    spec = lc.load(SPEC, overrides)
    started = time.perf_counter()
    solution = lc.solve(spec)
    wall = time.perf_counter() - started
    summary = solution.summary()
    start = solution.stats.get('revolution_start', {})
    return {'guess': 'none' if guess is None else f'{guess:g}', 'wall_s': wall,
            'compile_s': solution.stats.get('compile_time_s', 0.0),
            'status': solution.status, 'days': summary['time_of_flight_days'],
            'mass_kg': summary['final_mass_kg'], 'revolutions': summary['revolutions'],
            'start': start.get('start_revolutions'),
            'certificate': (summary.get('certificate') or {}).get('max_element_error'),
            'propagations': (solution.stats['propagations'],
                             solution.stats['residual_propagations'])}


def main(argv=None):
    """Run both and print the table; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--guesses', default='60,80,100,none',
                        help='comma-separated revolutions guesses (none: no guess)')
    parser.add_argument('--repeats', type=int, default=3, help='warm pyqlaw runs')
    args = parser.parse_args(argv)
    guesses = [None if g.strip() == 'none' else float(g) for g in args.guesses.split(',')]
    spec = lc.load(SPEC)
    print(f'# GTO to GEO: pyqlaw 0.2.3 against lowthrust, one process\n\n'
          f'{time.strftime("%Y-%m-%d %H:%M %Z")}, load '
          f'{" ".join(f"{v:.2f}" for v in os.getloadavg())} at start')
    cold = qlaw_run(spec)
    warm = [qlaw_run(spec) for _ in range(args.repeats)]
    reference = statistics.median(run[0] for run in warm)
    _, days, mass, converged = warm[-1]
    print(f'pyqlaw: cold {cold[0]:.2f} s (numba compile), warm median {reference:.2f} s over '
          f'{args.repeats}; {days:.2f} d, {mass:.2f} kg, converged {converged}')
    lc.solve(lc.load(WARM_UP), certify=False)
    print('\n| guess [rev] | start [rev] | status | wall [s] | compile [s] | x pyqlaw | '
          'x pyqlaw beside | days | final mass [kg] | revolutions | certificate | '
          'propagations |')
    print('|---|---|---|---|---|---|---|---|---|---|---|---|')
    before = qlaw_run(spec)[0]
    for guess in guesses:
        row = lowthrust_run(guess)
        after = qlaw_run(spec)[0]  # the load may change: pyqlaw again on either side
        beside = 0.5 * (before + after)
        print(f'| {row["guess"]} | {row["start"]:.2f} | {row["status"]} | {row["wall_s"]:.1f} '
              f'| {row["compile_s"]:.1f} | {row["wall_s"] / reference:.1f} | '
              f'{row["wall_s"] / beside:.1f} ({beside:.2f} s) | '
              f'{row["days"]:.4f} | {row["mass_kg"]:.4f} | {row["revolutions"]:.4f} | '
              f'{row["certificate"]:.1e} | {row["propagations"][0]}+{row["propagations"][1]} |',
              flush=True)
        before = after
    print(f'\nload {" ".join(f"{v:.2f}" for v in os.getloadavg())} at the end')
    return 0


if __name__ == '__main__':
    sys.exit(main())
