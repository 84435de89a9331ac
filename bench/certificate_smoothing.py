"""
The certificate of the fuel-optimal cases at two final smoothings, solved side by side.

    .venv/bin/python bench/certificate_smoothing.py [--cases C GTO60 ...] [--eps 1e-8 1e-9]

Each case is solved by the CLI (`solve --json`, one process per solve, default settings but
`solver.final_smoothing`) at each smoothing in turn, case by case, so that both see the same
load; one line per solve: converged, final mass, revolutions, thrust arcs, certificate,
wall time and the load average before and after. Set LOWTHRUST_CACHE_DIR to share the
compiled systems between the processes. Measured in docs/validation.md, "The certificate at
the default final smoothing".
"""

import argparse
import json
import os
import subprocess
import sys
import time

SEED_C = 'config/transfers/seed_ot_20rev.yaml'
SEED_F = 'config/transfers/seed_ot_10rev.yaml'
MT60 = 'config/transfers/seed_mintime_60rev.yaml'
MT80 = 'config/transfers/seed_mintime_80rev.yaml'
GTO = 'config/transfers/gto_geo_fixed_time.yaml'
FUEL = ['problem=fuel_optimal']
FREE = ['angular_range=free', 'final_longitude=free']
J2 = ['central_body.j2=1.08262668e-3', 'central_body.j2_radius_km=6378.137']
SHORT = ['spacecraft.mass_kg=1000', 'spacecraft.thrust_n=4', 'spacecraft.isp_s=1800',
         'revolutions=5', 'time_of_flight_days=6.5'] + FREE
CASES = {
    'C': (SEED_C, []),
    'F': (SEED_F, []),
    'OT60': (MT60, FUEL),
    'OT80': (MT80, FUEL),
    'GTO60': (GTO, []),
    'GTO65': (GTO, ['time_of_flight_days=65']),
    'GTO70': (GTO, ['time_of_flight_days=70']),
    'GTO80': (GTO, ['time_of_flight_days=80']),
    'GTO90': (GTO, ['time_of_flight_days=90']),
    'OT80FREE99': (MT80, FUEL + ['time_of_flight_days=99.395'] + FREE),
    'D': ('config/transfers/seed_ot_200rev.yaml', []),
    'CLON': (SEED_C, ['final_longitude=free']),
    'CRANGE': (SEED_C, ['angular_range=free']),
    'FLON': (SEED_F, ['final_longitude=free']),
    'FRANGE': (SEED_F, ['angular_range=free']),
    'OT80LON': (MT80, FUEL + ['final_longitude=free']),
    'OT80RANGE': (MT80, FUEL + ['angular_range=free']),
    'C22.4FREE': (SEED_C, ['time_of_flight_days=22.4'] + FREE),
    'SHORT6.5': (SEED_C, SHORT),
    'CJ2': (SEED_C, J2),
    'OT80J2': (MT80, FUEL + J2),
}


def solve(path, overrides):
    """Solve one case by the CLI; the summary, the wall time [s], the loads before and after."""
    command = [sys.executable, '-m', 'lowthrust_core', 'solve', path, '--json']
    for item in overrides:
        command += ['--set', item]
    load = os.getloadavg()[0]
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    wall = time.perf_counter() - started
    try:
        summary = json.loads(done.stdout)
    except json.JSONDecodeError:
        summary = {'status': f'exit {done.returncode}: {done.stderr.strip()[-200:]}'}
    return summary, wall, load, os.getloadavg()[0]


def row(name, eps, summary, wall, loads):
    """One line of the table."""
    certificate = (summary.get('certificate') or {}).get('max_element_error')
    mass = summary.get('final_mass_kg')
    revolutions = summary.get('revolutions')
    return ' | '.join([
        name, f'{eps:g}', str(summary.get('status')),
        f'{mass:.7f}' if mass is not None else '-',
        f'{revolutions:.4f}' if revolutions is not None else '-',
        str(summary.get('thrust_arc_count', '-')),
        f'{certificate:.2e}' if certificate is not None else '-',
        f'{wall:.1f}', f'{summary.get("wall_time_s", float("nan")):.1f}',
        f'{summary.get("compile_time_s", float("nan")):.1f}',
        f'{loads[0]:.2f}-{loads[1]:.2f}'])


def main():
    """Solve the cases at each smoothing, one line each."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--cases', nargs='+', default=list(CASES), choices=list(CASES))
    parser.add_argument('--eps', nargs='+', type=float, default=[1e-8, 1e-9])
    parser.add_argument('--log', help='append each summary to this JSON-lines file')
    args = parser.parse_args()
    print('case | final smoothing | status | final mass [kg] | rev | arcs | certificate | '
          'wall [s] | solve wall_time_s | compile [s] | load', flush=True)
    for name in args.cases:
        path, overrides = CASES[name]
        for eps in args.eps:
            summary, wall, *loads = solve(path, overrides + [f'solver.final_smoothing={eps}'])
            print(row(name, eps, summary, wall, loads), flush=True)
            if args.log:
                with open(args.log, 'a', encoding='utf-8') as log:
                    log.write(json.dumps({'case': name, 'eps': eps, 'wall_s': wall,
                                          'loads': loads, 'summary': summary}) + '\n')


if __name__ == '__main__':
    main()
