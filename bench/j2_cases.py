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
interleaved runs, with the integrator steps: the J2 terms cost per step. First through the
solver's shooting function (`PowerLimitedProblem.shoot` and `terminal`), then on canonical
equations built here the way `integrators` builds them, for three Hamiltonians: Keplerian,
J2 written out as its definition (`dynamics.drift_hamiltonian` of `forces.J2.rtn`) and J2 in
the compact form the solver compiles (`forces.J2.drift`), with the operation count of each
compiled system (the length of heyoka's decomposition) and the largest difference of the
two J2 forms at the end.
"""

import argparse
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import heyoka as hy  # noqa: E402 - the repository root is put on the path first
import lowthrust_core as lc  # noqa: E402
from lowthrust_core import certificate, dynamics, forces  # noqa: E402
from lowthrust_core.power_limited import PowerLimitedProblem  # noqa: E402
import numpy as np  # noqa: E402,I100 - after the path set-up, like lowthrust_core

TRANSFERS = ROOT / 'config' / 'transfers'
EARTH_J2 = 1.08262668e-3
"""J2 of the Earth (EGM96, with the reference radius 6378.137 km, the spec's default)."""
CASES = {
    'A20': ('seed_om_20rev.yaml', []),
    'A400': ('seed_om_400rev.yaml', []),
    'C': ('seed_ot_20rev.yaml', []),
    'OT80': ('seed_mintime_80rev.yaml', ['problem=fuel_optimal',
                                         'solver.final_smoothing=1e-9']),
    'MT60': ('seed_mintime_60rev.yaml', []),
}
"""Label -> (case file in config/transfers, overrides): the cases of docs/validation.md. The
80-revolution fuel-optimal case sharpens its switches to eps = 1e-9: at the default 1e-8 its
on/off control misses the target by 2e-6 with or without J2
(docs/method.md#a-smoothed-switch-is-not-a-flyable-control)."""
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


def fastest(calls):
    """Run the named calls REPEAT times interleaved; return name -> (fastest s, last result)."""
    best = {}
    for _ in range(REPEAT):
        for name, call in calls.items():
            started = time.perf_counter()
            result = call()
            seconds = time.perf_counter() - started
            best[name] = (min(best.get(name, (seconds,))[0], seconds), result)
    return best


def propagation_costs():
    """Time one propagation of the A20 solution with and without J2, interleaved."""
    keplerian = lc.load(TRANSFERS / 'seed_om_20rev.yaml')
    oblate = lc.load(TRANSFERS / 'seed_om_20rev.yaml', [f'central_body.j2={EARTH_J2!r}'])
    z = lc.solve(keplerian).costates
    problems = {'Kep': PowerLimitedProblem(keplerian), 'J2': PowerLimitedProblem(oblate)}
    best = fastest({(label, kind): (lambda call=call: call(z))
                    for label, problem in problems.items()
                    for kind, call in (('variational', problem.shoot),
                                       ('residual-only', problem.terminal))})
    print('\n## One propagation of the 20-revolution case A solution, fastest of '
          f'{REPEAT} interleaved\n')
    for kind in ('variational', 'residual-only'):
        kep, j2 = best[('Kep', kind)][0], best[('J2', kind)][0]
        print(f'{kind:14s} Keplerian {1e3 * kep:8.2f} ms ({problems["Kep"].last_steps} steps)  '
              f'J2 {1e3 * j2:8.2f} ms ({problems["J2"].last_steps} steps)  '
              f'ratio {j2 / kep:.2f}')
    form_costs(problems['Kep'], forces.J2.values(oblate)[0], z)


def _form_hamiltonian(form, x, lam, K, j2_r2):
    """Power-limited Hamiltonian (sigma = par[0]) plus the J2 term in one of its forms."""
    hamiltonian = dynamics.power_limited_hamiltonian(x, lam, K, hy.par[0])
    if form == 'written out':
        return hamiltonian + dynamics.drift_hamiltonian(x, lam, K,
                                                        forces.J2.rtn(x, K, (j2_r2,)))
    if form == 'compact':
        primer, _ = dynamics.primer_vector(x, lam, K)
        return hamiltonian + forces.J2.drift(x, K, primer, (j2_r2,))
    return hamiltonian


def form_costs(problem, j2_r2, z):
    """Time the canonical equations of the Keplerian and the two J2 forms, interleaved."""
    g = problem.geometry
    tolerance = problem.spec.solver['integrator_tolerance']
    x, lam = dynamics.state_variables()
    start = np.concatenate([g.x0, z])
    seeds = np.concatenate([start, np.vstack([np.zeros((6, 6)), np.eye(6)]).ravel()])
    integrators, sizes = {}, {}
    for form in ('Keplerian', 'written out', 'compact'):
        pars = [problem.sigma] + ([] if form == 'Keplerian' else [j2_r2])
        system = dynamics.canonical_equations(
            _form_hamiltonian(form, x, lam, hy.time, hy.par[1]), x, lam)
        for kind, equations, state in (
                ('variational', hy.var_ode_sys(system, list(lam), order=1), seeds),
                ('residual-only', system, start)):
            ta = hy.taylor_adaptive(equations, state, tol=tolerance, compact_mode=True,
                                    pars=pars)
            integrators[(form, kind)] = (ta, state)
            sizes[(form, kind)] = len(ta.decomposition)

    def propagate(ta, state):
        ta.time, ta.state[:] = g.k0, state
        outcome = ta.propagate_until(g.kf)
        return ta.state[:12].copy(), outcome[3]
    best = fastest({key: (lambda ta=ta, state=state: propagate(ta, state))
                    for key, (ta, state) in integrators.items()})
    print('\n## The same propagation on canonical equations built here, by form of the J2 '
          f'term, fastest of {REPEAT} interleaved\n')
    for kind in ('variational', 'residual-only'):
        base = best[('Keplerian', kind)][0]
        cells = [f'{form} {1e3 * best[(form, kind)][0]:7.2f} ms '
                 f'({sizes[(form, kind)]} ops, {best[(form, kind)][1][1]} steps, '
                 f'ratio {best[(form, kind)][0] / base:.2f})'
                 for form in ('Keplerian', 'written out', 'compact')]
        difference = np.max(np.abs(best[('compact', kind)][1][0]
                                   - best[('written out', kind)][1][0]))
        print(f'{kind:14s} ' + '  '.join(cells) + f'  |compact - written out| {difference:.1e}')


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
