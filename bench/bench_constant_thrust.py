"""
Benchmark and acceptance figures of the constant-thrust solvers (fuel-optimal, minimum-time).

Run from the repository root: `python bench/bench_constant_thrust.py [--cases C F ...]`.
For each case it solves from cold integrators' second use (compile time is reported
separately), and prints: converged, max residual, wall time, compile time, propagations
(variational + residual-only), integrator steps of the last propagation, continuation steps,
final mass, time of flight, thrust arcs, the fraction of 1-deg samples with a throttle
strictly between 0.01 and 0.99, and the bang-bang certificate (terminal element error, final
mass difference to the solver). Targets: C <= 30 s, F <= 30 s, D <= 300 s.
"""

import argparse
import json
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import lowthrust_core as lc  # noqa: E402 - the repository root is put on the path first
import numpy as np  # noqa: E402,I100 - after the path set-up, like lowthrust_core

CASES = {
    'C': ('seed_ot_20rev.yaml', [], 30.0),
    'F': ('seed_ot_10rev.yaml', [], 30.0),
    'D': ('seed_ot_200rev.yaml', [], 300.0),
    'MT60': ('seed_mintime_60rev.yaml', [], None),
    'MT80': ('seed_mintime_80rev.yaml', [], None),
    'OT60': ('seed_mintime_60rev.yaml', ['problem=fuel_optimal'], None),
    'OT80': ('seed_mintime_80rev.yaml', ['problem=fuel_optimal'], None),
}
"""Label -> (case file in config/transfers, overrides, wall-time target [s] or None)."""


def bench_case(label, extra_overrides):
    """Solve one case; return a dict of its figures."""
    name, overrides, target = CASES[label]
    spec = lc.load(ROOT / 'config' / 'transfers' / name, overrides + extra_overrides)
    started = time.perf_counter()
    solution = lc.solve(spec)
    wall = time.perf_counter() - started
    summary = solution.summary()
    throttle = solution.profile(1.0).throttle
    certificate = summary.get('certificate') or {}
    stats = solution.stats
    return {
        'case': label, 'problem': spec.problem, 'revolutions': spec.revolutions,
        'converged': solution.converged, 'max_residual': solution.max_residual,
        'wall_s': wall, 'target_s': target, 'compile_s': stats['compile_time_s'],
        'certificate_s': stats.get('certificate_time_s'),
        'propagations': stats['propagations'],
        'residual_propagations': stats['residual_propagations'],
        'steps_last': stats['integrator_steps_last'],
        'continuation_steps': stats['continuation_steps'],
        'rejected_steps': stats['rejected_steps'],
        'final_mass_kg': summary['final_mass_kg'],
        'time_of_flight_days': summary['time_of_flight_days'],
        'thrust_arcs': summary.get('thrust_arc_count'),
        'intermediate_throttle_fraction': float(np.mean((throttle > 0.01) & (throttle < 0.99))),
        'certificate_element_error': certificate.get('max_element_error'),
        'certificate_mass_error_kg': (None if not certificate else
                                      abs(certificate['final_mass_kg']
                                          - summary['final_mass_kg'])),
        'message': solution.message,
    }


def main():
    """Run the chosen cases and print one line each (and JSON with --json)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--cases', nargs='+', default=['C', 'F', 'MT60', 'MT80', 'OT60',
                                                       'OT80'], choices=sorted(CASES))
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='override applied to every case, e.g. solver.eps_s=1e-12')
    parser.add_argument('--json', action='store_true', help='print the figures as JSON')
    args = parser.parse_args()
    rows = []
    for label in args.cases:
        row = bench_case(label, args.set)
        rows.append(row)
        if not args.json:
            print(f"{row['case']:5s} {row['problem']:13s} rev {row['revolutions']:6g} "
                  f"conv {row['converged']!s:5s} res {row['max_residual']:.1e} "
                  f"wall {row['wall_s']:7.1f} s (target {row['target_s']}) "
                  f"compile {row['compile_s']:.1f} s cert {row['certificate_s'] or 0:.1f} s "
                  f"prop {row['propagations']}+{row['residual_propagations']} "
                  f"steps/prop {row['steps_last']} cont {row['continuation_steps']}"
                  f"(-{row['rejected_steps']}) m_f {row['final_mass_kg']:.4f} kg "
                  f"tof {row['time_of_flight_days']:.4f} d arcs {row['thrust_arcs']} "
                  f"mid-throttle {row['intermediate_throttle_fraction']:.4f} "
                  f"cert err {row['certificate_element_error']} "
                  f"cert dm {row['certificate_mass_error_kg']}", flush=True)
    if args.json:
        print(json.dumps(rows, indent=1))


if __name__ == '__main__':
    main()
