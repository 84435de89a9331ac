"""
The paper's cases with and without the Earth's J2, solved interleaved in one process.

Run from the repository root:

    .venv/bin/python bench/j2_cases.py                 # the five cases, then the cost table
    .venv/bin/python bench/j2_cases.py --cases A20 C   # a subset
    .venv/bin/python bench/j2_cases.py --propagations-only

For each case it solves the case file as it is (Keplerian) and with
central_body.j2 = 1.08262668e-3 (the Earth, EGM96), one after the other, and certifies both
solutions in the force model of their spec (`certificate.certify_solution`). It prints one
row per solve: energy cost J1 [m^2/s^3] (power-limited) or final mass [kg], time of flight,
thrust arcs, certificate element error (canonical), propagations (variational +
residual-only), integrator steps of the last propagation, wall and compile time of the solve,
and the ratio of the J2 wall time to the Keplerian one.

Then the cost of one propagation with and without J2 on the same extremal (the 20-revolution
case A solution, power-limited; variational and residual-only), fastest of REPEAT
interleaved runs, with the integrator steps: the J2 terms cost per step.
"""

import argparse
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import lowthrust_core as lc  # noqa: E402 - the repository root is put on the path first
from lowthrust_core import certificate  # noqa: E402
from lowthrust_core.power_limited import PowerLimitedProblem  # noqa: E402

TRANSFERS = ROOT / 'config' / 'transfers'
EARTH_J2 = 1.08262668e-3
"""J2 of the Earth (EGM96, with the reference radius 6378.137 km, the spec's default)."""
CASES = {
    'A20': ('seed_om_20rev.yaml', []),
    'A400': ('seed_om_400rev.yaml', []),
    'C': ('seed_ot_20rev.yaml', []),
    'OT80': ('seed_mintime_80rev.yaml', ['problem=fuel_optimal']),
    'MT60': ('seed_mintime_60rev.yaml', []),
}
"""Label -> (case file in config/transfers, overrides): the cases of docs/validation.md."""
REPEAT = 5
"""Interleaved repetitions of each propagation of the cost table; the fastest is kept."""


def solve_case(label, j2):
    """Solve one case with the given J2 and certify it; return a dict of its figures."""
    name, overrides = CASES[label]
    spec = lc.load(TRANSFERS / name, overrides + [f'central_body.j2={j2!r}'])
    started = time.perf_counter()
    solution = lc.solve(spec)
    wall = time.perf_counter() - started
    summary = solution.summary()
    cert = (certificate.certify_solution(solution).as_dict() if solution.certificate is None
            else solution.certificate)
    stats = solution.stats
    return {
        'case': label, 'j2': j2, 'problem': spec.problem, 'converged': solution.converged,
        'max_residual': solution.max_residual,
        'energy_cost_m2_s3': summary['energy_cost_m2_s3'],
        'final_mass_kg': summary['final_mass_kg'],
        'time_of_flight_days': summary['time_of_flight_days'],
        'thrust_arcs': summary.get('thrust_arc_count'),
        'certificate_error': cert['max_element_error'],
        'propagations': stats['propagations'],
        'residual_propagations': stats['residual_propagations'],
        'steps_last': stats['integrator_steps_last'],
        'wall_s': wall, 'compile_s': stats['compile_time_s'],
    }


def row_text(r, ratio):
    """One printed row of the case table."""
    cost = (f'J1 {r["energy_cost_m2_s3"]:.10g} m^2/s^3' if r['problem'] == 'power_limited'
            else f'm_f {r["final_mass_kg"]:.4f} kg')
    arcs = '-' if r['thrust_arcs'] is None else str(r['thrust_arcs'])
    return (f'{r["case"]:5s} {"J2" if r["j2"] else "Kep":3s} conv {r["converged"]!s:5s} '
            f'res {r["max_residual"]:.1e} {cost:28s} tof {r["time_of_flight_days"]:9.4f} d '
            f'arcs {arcs:>4s} cert {r["certificate_error"]:.1e} '
            f'prop {r["propagations"]}+{r["residual_propagations"]} '
            f'steps {r["steps_last"]} wall {r["wall_s"]:7.2f} s '
            f'(compile {r["compile_s"]:.2f}) {ratio}')


def propagation_costs():
    """Time one propagation of the A20 solution with and without J2, interleaved."""
    keplerian = lc.load(TRANSFERS / 'seed_om_20rev.yaml')
    solution = lc.solve(keplerian)
    problems = {'Kep': PowerLimitedProblem(keplerian),
                'J2': PowerLimitedProblem(lc.load(TRANSFERS / 'seed_om_20rev.yaml',
                                                  [f'central_body.j2={EARTH_J2!r}']))}
    z = solution.costates
    best = {}
    for _ in range(REPEAT):
        for label, problem in problems.items():
            for kind, call in (('variational', problem.shoot),
                               ('residual-only', problem.terminal)):
                started = time.perf_counter()
                call(z)
                seconds = time.perf_counter() - started
                key = (label, kind)
                best[key] = min(best.get(key, seconds), seconds)
    print('\n## One propagation of the 20-revolution case A solution, fastest of '
          f'{REPEAT} interleaved\n')
    for kind in ('variational', 'residual-only'):
        kep, j2 = best[('Kep', kind)], best[('J2', kind)]
        print(f'{kind:14s} Keplerian {1e3 * kep:8.2f} ms ({problems["Kep"].last_steps} steps)  '
              f'J2 {1e3 * j2:8.2f} ms ({problems["J2"].last_steps} steps)  '
              f'ratio {j2 / kep:.2f}')


def main():
    """Run the chosen cases interleaved, then the propagation costs."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--cases', nargs='+', default=list(CASES), choices=list(CASES))
    parser.add_argument('--propagations-only', action='store_true',
                        help='only the cost of one propagation with and without J2')
    args = parser.parse_args()
    print(f'# bench/j2_cases.py, {time.strftime("%Y-%m-%d %H:%M %Z")}, J2 = {EARTH_J2}\n')
    if not args.propagations_only:
        for label in args.cases:
            keplerian = solve_case(label, 0.0)
            print(row_text(keplerian, ''), flush=True)
            oblate = solve_case(label, EARTH_J2)
            print(row_text(oblate, f'J2/Kep wall {oblate["wall_s"] / keplerian["wall_s"]:.2f}'),
                  flush=True)
    propagation_costs()


if __name__ == '__main__':
    main()
