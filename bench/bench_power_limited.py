"""
Benchmark of the power-limited (OM) solver on the paper's case A, 20 and 400 revolutions.

Run from the repository root: `python bench/bench_power_limited.py` (or `make bench`).
Compilation of the heyoka integrators is timed first and separately (it happens once per
process and tolerance); then each case is solved with warm integrators and the table gives
the solve wall time, the summary / profile sampling time, propagations, integrator steps per
propagation, continuation steps and the time per propagation. Targets: 20
revolutions <= 5 s, 400 revolutions <= 60 s of solve wall time on this machine.
"""

import argparse
import json
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import lowthrust_core as lc  # noqa: E402 - the repository root is put on the path first
from lowthrust_core import integrators  # noqa: E402

CASES = {
    20: ('config/transfers/seed_om_20rev.yaml', 5.0),
    400: ('config/transfers/seed_om_400rev.yaml', 60.0),
}
"""Revolutions -> (case file, solve wall-time target [s])."""


def compile_integrators(tolerance):
    """Build the power-limited integrators of a tolerance; return their compile times [s]."""
    started = time.perf_counter()
    integrators.power_limited_variational(tolerance)
    integrators.power_limited_extremal(tolerance)
    total = time.perf_counter() - started
    parts = {key[0]: seconds for key, seconds in integrators.COMPILE_SECONDS.items()
             if len(key) > 1 and key[1] == tolerance}
    return total, parts


def bench_case(revolutions, repeat):
    """Solve one case `repeat` times (warm integrators); return the fastest run's figures."""
    path, target = CASES[revolutions]
    spec = lc.load(ROOT / path)
    best = None
    for _ in range(repeat):
        started = time.perf_counter()
        solution = lc.solve(spec)
        solve_s = time.perf_counter() - started
        started = time.perf_counter()
        summary = solution.summary()
        summary_s = time.perf_counter() - started
        if best is None or solve_s < best['solve_wall_s']:
            stats = solution.stats
            best = {
                'revolutions': revolutions, 'converged': bool(solution.converged),
                'max_residual': float(solution.max_residual),
                'solve_wall_s': solve_s, 'target_s': target, 'summary_s': summary_s,
                'propagations': stats['propagations'],
                'steps_per_propagation': stats['integrator_steps_last'],
                'continuation_steps': stats['continuation_steps'],
                'rejected_steps': stats['rejected_steps'],
                'seconds_per_propagation': solve_s / stats['propagations'],
                'energy_cost_m2_s3': summary['energy_cost_m2_s3'],
                'time_of_flight_days': summary['time_of_flight_days'],
            }
    return best


def print_table(compile_s, parts, rows):
    print(f'compile (once per process): {compile_s:.2f} s  '
          + '  '.join(f'{name} {seconds:.2f} s' for name, seconds in sorted(parts.items())))
    header = (f'{"revs":>5} {"conv":>5} {"residual":>9} {"solve s":>8} {"target":>7} '
              f'{"summary s":>9} {"props":>6} {"steps/prop":>10} {"cont":>5} {"rej":>4} '
              f'{"s/prop":>7} {"J1 m2/s3":>12} {"tof d":>9}')
    print(header)
    for r in rows:
        verdict = 'ok' if r['solve_wall_s'] <= r['target_s'] else 'MISS'
        print(f'{r["revolutions"]:>5} {str(r["converged"]):>5} {r["max_residual"]:>9.1e} '
              f'{r["solve_wall_s"]:>8.2f} {verdict + " " + format(r["target_s"], "g"):>7} '
              f'{r["summary_s"]:>9.2f} {r["propagations"]:>6} '
              f'{r["steps_per_propagation"]:>10} {r["continuation_steps"]:>5} '
              f'{r["rejected_steps"]:>4} {r["seconds_per_propagation"]:>7.3f} '
              f'{r["energy_cost_m2_s3"]:>12.9g} {r["time_of_flight_days"]:>9.3f}')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--revolutions', type=int, nargs='+', default=sorted(CASES),
                        choices=sorted(CASES), help='cases to run (default: all)')
    parser.add_argument('--repeat', type=int, default=1, help='runs per case; the fastest '
                        'is reported (default 1)')
    parser.add_argument('--json', action='store_true', help='print one JSON object instead')
    args = parser.parse_args(argv)
    tolerance = lc.load(ROOT / CASES[args.revolutions[0]][0]).solver['integrator_tolerance']
    compile_s, parts = compile_integrators(tolerance)
    rows = [bench_case(revolutions, args.repeat) for revolutions in args.revolutions]
    if args.json:
        print(json.dumps({'compile_s': compile_s, 'compile_parts_s': parts, 'cases': rows}))
    else:
        print_table(compile_s, parts, rows)
    return 0 if all(r['converged'] for r in rows) else 1


if __name__ == '__main__':
    sys.exit(main())
