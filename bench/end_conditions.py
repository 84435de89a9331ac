"""
Measure the end-condition variants against the paper's formulation on the paper's cases.

Each row solves one case file with overrides and prints the final mass (or energy), time of
flight, revolutions flown, arrival true longitude, L_K(K_f), time costate, thrust arcs,
residual, certificate errors and wall time. Groups (docs/validation.md, "End conditions"):

- free: case A 20 rev (power-limited), C, F and the 80-rev fuel-optimal case, each in the
  paper's formulation, with a free final longitude and with a free range (fixed arrival);
- mintime: minimum time with free range and free longitude from 60, 70, 80 revolutions
  (mintime71: from 71.8, the best member of the fixed-range family), with the revolutions
  the search walked and the minima it met;
- fixedtime: the 80-rev fuel-optimal case at its free-time optimum and 1 % either side, and
  at 99.395 days with free range and longitude; case A at its free-time optimum;
- j2: the 80-rev fuel-optimal case with J2 at its free-time optimum and 1 % either side.

Usage: .venv/bin/python bench/end_conditions.py [GROUP ...] [--jsonl FILE]
"""

import argparse
import json
import math
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import lowthrust_core as lc  # noqa: E402
from lowthrust_core import certificate  # noqa: E402

CASES = pathlib.Path(__file__).resolve().parents[1] / 'config' / 'transfers'
FO80 = ('seed_mintime_80rev.yaml', ['problem=fuel_optimal'])
J2 = 'central_body.j2=1.08262668e-3'


def solve(name, overrides):
    """Solve one case; return the row of figures (SI, units in the keys)."""
    spec = lc.load(CASES / name, overrides)
    started = time.perf_counter()
    solution = lc.solve(spec)
    wall = time.perf_counter() - started
    summary = solution.summary()
    g = solution.trajectory.geometry
    end = solution.trajectory.sample([g.kf])
    cert = summary.get('certificate') or certificate.certify_solution(solution).as_dict()
    return {
        'case': name, 'overrides': overrides, 'converged': solution.converged,
        'status': solution.status, 'max_residual': solution.max_residual,
        'final_mass_kg': summary['final_mass_kg'],
        'energy_cost_m2_s3': summary['energy_cost_m2_s3'],
        'time_of_flight_days': summary['time_of_flight_days'],
        'revolutions': summary['revolutions'],
        'final_true_longitude_deg': summary['final_true_longitude_deg'],
        'lk_final_deg': math.degrees(end['mee_lk'][-1, 5]),
        'l_lk_final': float(end['costates'][-1, 5]),
        'time_costate': summary.get('time_costate'),
        'thrust_arc_count': summary.get('thrust_arc_count'),
        'certificate_element_error': cert.get('max_element_error'),
        'certificate_longitude_error_rad': cert.get('longitude_error_rad'),
        'propagations': summary['propagations'], 'wall_time_s': wall,
        'revolution_search': solution.stats.get('revolution_search'),
    }


def fo80_time(extra=()):
    """Free-time optimum of the 80-rev fuel-optimal case [days] (solved here)."""
    row = solve(FO80[0], FO80[1] + list(extra))
    return row, row['time_of_flight_days']


def groups(selected):
    """Yield (group, case file, overrides) in order; times are measured on the way."""
    if 'free' in selected:
        for name, base in [('seed_om_20rev.yaml', []), ('seed_ot_20rev.yaml', []),
                           ('seed_ot_10rev.yaml', []), FO80]:
            for extra in ([], ['final_longitude=free'], ['angular_range=free']):
                yield 'free', name, list(base) + extra
    guesses = ((70, 60, 80) if 'mintime' in selected else ()) + (
        (71.8,) if 'mintime71' in selected else ())
    for revolutions in guesses:
        yield 'mintime', 'seed_mintime_60rev.yaml', [
            f'revolutions={revolutions}', 'angular_range=free', 'final_longitude=free']
    if 'fixedtime' in selected:
        yield 'fixedtime', 'seed_om_20rev.yaml', ['time_of_flight_days=26.5786387']
        yield 'fixedtime', FO80[0], FO80[1] + [
            'time_of_flight_days=99.395', 'angular_range=free', 'final_longitude=free']
        yield 'fixedtime-sweep', None, []
    if 'j2' in selected:
        yield 'j2-sweep', None, [J2]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('groups', nargs='*', default=['free', 'mintime', 'fixedtime', 'j2'])
    parser.add_argument('--jsonl', help='append each row to this JSON-lines file')
    args = parser.parse_args(argv)
    out = open(args.jsonl, 'a') if args.jsonl else None

    def emit(group, row):
        row = {'group': group, **row}
        print(json.dumps(row), flush=True)
        if out:
            out.write(json.dumps(row) + '\n')
            out.flush()
    for group, name, overrides in groups(args.groups):
        if group.endswith('-sweep'):
            row, days = fo80_time(overrides)
            emit(group, row)
            for factor in (1.0, 0.99, 1.01):
                emit(group, solve(FO80[0], FO80[1] + overrides
                                  + [f'time_of_flight_days={days * factor!r}']))
            continue
        emit(group, solve(name, overrides))
    return 0


if __name__ == '__main__':
    sys.exit(main())
