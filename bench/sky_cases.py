"""
Seed cases and the GTO-to-GEO transfer under the real sky (Sun, Moon, shadow), by the CLI.

    .venv/bin/python bench/sky_cases.py [--cases C F GTO-min GTO-75] [--epochs ...]
        [--skies bodies shadow both] [--set KEY=VALUE ...] [--log FILE]

Each case is solved by `solve --json` with default settings (and the `--set` overrides),
one process a solve, at each epoch, under each sky: `bodies` (the Sun and the Moon),
`shadow` (the conical shadow) and `both`; `none` is the solve without them the others are
compared with. The cases: C and F, fuel-optimal at their fixed ranges; `GTO-min`, the
GTO-to-GEO transfer of config/transfers/gto_geo_mintime.yaml in minimum time; `GTO-75`,
config/transfers/gto_geo_fixed_time.yaml fuel-optimal at 75 days; both GTO cases with the
Earth's J2, revolutions and arrival longitude free. One line per solve: status, final mass,
time of flight, revolutions, thrust arcs, eclipse coasts, time in shadow, the certificate
(the Cartesian flight with pyerfa's Sun and Moon and the hard shadow: docs/validation.md),
wall and compile time, the load average before and after. Set LOWTHRUST_CACHE_DIR to share
the compiled systems between the processes. Measured in docs/validation.md, "The Earth's
shadow in the seed cases" and "The GTO-to-GEO transfer under the whole sky".
"""

import argparse
import json

from certificate_smoothing import solve

J2 = 'central_body.j2=1.08262668e-3'
"""The Earth's J2 (the value of spec.py's example), for the GTO cases."""
CASES = {
    'C': ('config/transfers/seed_ot_20rev.yaml', []),
    'F': ('config/transfers/seed_ot_10rev.yaml', []),
    'GTO-min': ('config/transfers/gto_geo_mintime.yaml', [J2]),
    'GTO-75': ('config/transfers/gto_geo_fixed_time.yaml', [J2, 'time_of_flight_days=75']),
}
"""The seed cases C (20 revolutions, 1.5 N) and F (10 revolutions, 3 N); the GTO-to-GEO
transfer (1000 kg, 0.45 N, Isp 1500.5 s) with J2 in minimum time and fuel-optimal at 75
days."""
SKIES = {
    'none': [],
    'bodies': ['third_body.sun=true', 'third_body.moon=true'],
    'shadow': ['eclipses=conical'],
    'both': ['third_body.sun=true', 'third_body.moon=true', 'eclipses=conical'],
}
"""The forces of each sky, as CLI overrides."""


def number(value, form):
    """Format the value, or give - when absent."""
    return '-' if value is None else format(value, form)


def row(name, epoch, sky, summary, wall, loads):
    """Return one line of the table."""
    certificate = summary.get('certificate') or {}
    return ' | '.join([
        name, epoch or '-', sky, str(summary.get('status')),
        number(summary.get('final_mass_kg'), '.5f'),
        number(summary.get('time_of_flight_days'), '.5f'),
        number(summary.get('revolutions'), '.4f'),
        str(summary.get('thrust_arc_count', '-')), str(summary.get('eclipse_count', '-')),
        number(summary.get('time_in_shadow_days'), '.4f'),
        number(certificate.get('max_element_error'), '.2e'),
        number(certificate.get('longitude_error_rad'), '.2e'),
        f'{wall:.1f}', number(summary.get('compile_time_s'), '.1f'),
        f'{loads[0]:.2f}-{loads[1]:.2f}'])


def main():
    """Solve every case at every epoch under every sky, one line each."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--cases', nargs='+', default=list(CASES), choices=list(CASES))
    parser.add_argument('--epochs', nargs='+',
                        default=['2027-03-20T12:00:00', '2027-06-21T12:00:00'])
    parser.add_argument('--skies', nargs='+', default=['bodies', 'shadow', 'both'],
                        choices=list(SKIES))
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='an override for every solve (repeatable)')
    parser.add_argument('--log', help='append each summary to this JSON-lines file')
    args = parser.parse_args()
    print('case | epoch (UTC) | sky | status | final mass [kg] | time of flight [d] | '
          'revolutions | thrust arcs | eclipses | in shadow [d] | certificate | longitude [rad] | '
          'wall [s] | compile [s] | load', flush=True)
    for name in args.cases:
        path, overrides = CASES[name]
        for epoch in args.epochs:
            for sky in args.skies:
                timed = [f'epoch_utc={epoch}'] if sky != 'none' else []
                summary, wall, *loads = solve(path, overrides + timed + SKIES[sky] + args.set)
                print(row(name, epoch if timed else None, sky, summary, wall, loads),
                      flush=True)
                if args.log:
                    with open(args.log, 'a', encoding='utf-8') as log:
                        log.write(json.dumps({'case': name, 'epoch': epoch, 'sky': sky,
                                              'wall_s': wall, 'loads': loads,
                                              'summary': summary}) + '\n')


if __name__ == '__main__':
    main()
