"""
Size and accuracy of the sky models (Sun, Moon), and the size of the solver's systems with them.

Run from the repository root:

    .venv/bin/python bench/sky_models.py                    # both parts
    .venv/bin/python bench/sky_models.py --part ephemeris   # the models' table only
    .venv/bin/python bench/sky_models.py --part systems     # the systems' sizes only

Part 1, the models (`ephemeris`), over 2027 at hourly epochs: for each threshold of ELP2000
(the Moon) the operation count of the compiled position (the length of heyoka's
decomposition), its compile time, and its error against the same theory at 1e-8 (the
truncation error) and against pyerfa's `moon98` (the certificate's); the largest relative
error of the Moon's tide at GEO distance (20 directions) against moon98's. The Sun: the
ellipse and periodic terms fitted over FIT_DAYS from each epoch of EPOCHS
(`ephemeris.sun_fit`), its operation count, and its error against the theories it is fitted
to and against `epv00`.

Part 2, the solver's systems: the constant-thrust extremal system in s (`integrators`, the
end conditions' stage that carries the sky) with J2 alone and with each sky model added,
its operation count without and with the first-order variational equations (what
`constant_thrust_variational` compiles), and the build time of the variational cfunc (a
proxy of the compile time; bench/sky_cost.py times the real integrators).
"""

import argparse
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import heyoka as hy  # noqa: E402 - the repository root is put on the path first
from lowthrust_core import ephemeris, epochs, integrators, third_body  # noqa: E402
from lowthrust_core import spec as _spec  # noqa: E402, F401 - registers the sky's forces
import numpy as np  # noqa: E402

HOURS_2027 = 2461406.5 + np.arange(0, 365 * 24 + 1) / 24.0
MOON_THRESHOLDS = (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6)
EPOCHS = ('2027-01-01T00:00:00', '2027-03-20T12:00:00', '2027-06-21T12:00:00')
GEO_KM = 42164.0
SYSTEMS = (('j2',), ('j2', 'sun'), ('j2', 'moon'), ('j2', 'shadow_conical'),
           ('j2', 'sun', 'moon', 'shadow_conical'))


def _errors(a, b):
    distance = np.linalg.norm(a - b, axis=0)
    return distance.max(), np.sqrt(np.mean(distance ** 2))


def _tide_error(model, reference):
    """Largest relative error of the Moon's tide at GEO distance (20 random directions)."""
    directions = np.random.default_rng(1).normal(size=(3, 20))
    directions /= np.linalg.norm(directions, axis=0)
    worst = 0.0
    for k in range(directions.shape[1]):
        r = GEO_KM * directions[:, k:k + 1]
        ours = third_body.battin_inertial(r, model, 1.0)
        theirs = third_body.battin_inertial(r, reference, 1.0)
        worst = max(worst, float(np.max(np.linalg.norm(ours - theirs, axis=0)
                                        / np.linalg.norm(theirs, axis=0))))
    return worst


def ephemeris_table():
    """Print part 1."""
    centuries = hy.make_vars('centuries')
    days = HOURS_2027 - epochs.J2000_JD
    argument = (days / epochs.DAYS_PER_JULIAN_CENTURY)[None, :]
    reference = third_body.erfa_moon_km(days).T
    fine = hy.cfunc(ephemeris.moon_position(centuries, 1e-8), [centuries])(argument)
    print('Moon thresh  operations  compile_s  trunc_max_km  trunc_rms_km  erfa_max_km  '
          'erfa_rms_km  tide_rel')
    for thresh in MOON_THRESHOLDS:
        start = time.perf_counter()
        function = hy.cfunc(ephemeris.moon_position(centuries, thresh), [centuries])
        compile_s = time.perf_counter() - start
        values = function(argument)
        trunc, versus = _errors(values, fine), _errors(values, reference)
        print(f'{thresh:6.0e}  {len(function.dc):10d}  {compile_s:9.2f}  {trunc[0]:12.1f}  '
              f'{trunc[1]:12.1f}  {versus[0]:11.1f}  {versus[1]:11.1f}  '
              f'{_tide_error(values, reference):.2e}', flush=True)
    t = hy.make_vars('t')
    count = len(ephemeris.SUN_PARAMETERS)
    ellipse = hy.cfunc(ephemeris.sun_ellipse(t, [hy.par[i] for i in range(count)]), [t])
    print(f'Sun: {len(ellipse.dc)} operations, {count} parameters; fitted over '
          f'{ephemeris.FIT_DAYS:.0f} d')
    print('epoch  fit_s  theory_max_km  theory_rms_km  erfa_max_km  erfa_rms_km  erfa_max_rad')
    for epoch_utc in EPOCHS:
        epoch = epochs.parse_utc(epoch_utc)
        start = time.perf_counter()
        ephemeris.sun_fit(epoch.tdb)
        fit_s = time.perf_counter() - start
        window = np.arange(0.0, ephemeris.FIT_DAYS, 1.0 / 24.0)
        ours = ephemeris.sun_km(epoch.tdb, window)
        theory = ephemeris._theory_sun()(
            ((epoch.tdb - epochs.J2000_JD + window) / epochs.DAYS_PER_JULIAN_CENTURY)[None, :])
        erfa_sun = third_body.erfa_sun_km(epoch.tdb - epochs.J2000_JD + window).T
        versus_theory = _errors(ours, theory * ephemeris.AU_KM)
        versus_erfa = _errors(ours, erfa_sun)
        angle = np.max(np.linalg.norm(ours - erfa_sun, axis=0)
                       / np.linalg.norm(erfa_sun, axis=0))
        print(f'{epoch_utc}  {fit_s:5.2f}  {versus_theory[0]:13.0f}  {versus_theory[1]:13.0f}  '
              f'{versus_erfa[0]:11.0f}  {versus_erfa[1]:11.0f}  {angle:.2e}')


def systems_table():
    """Print part 2."""
    print('system  operations  variational_operations  variational_build_s')
    for key in SYSTEMS:
        system = integrators._constant_thrust_system('atan', True, 'hamiltonian', key)[0]
        layout = integrators.constant_thrust_layout(True, key)
        variables = [v for v, _ in system]
        arguments = [variables[layout.index(name)] if name in layout.states
                     else layout.par(name) for name in layout.arguments]
        plain = hy.cfunc([rhs for _, rhs in system], vars=variables)
        start = time.perf_counter()
        variational = hy.var_ode_sys(system, arguments, order=1).sys
        function = hy.cfunc([rhs for _, rhs in variational], vars=[v for v, _ in variational])
        print(f'{"+".join(key):28s}  {len(plain.dc):8d}  {len(function.dc):10d}  '
              f'{time.perf_counter() - start:8.1f}', flush=True)


def main():
    """Print the parts asked for."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--part', choices=('ephemeris', 'systems'), default=None)
    args = parser.parse_args()
    if args.part in (None, 'ephemeris'):
        ephemeris_table()
    if args.part in (None, 'systems'):
        systems_table()


if __name__ == '__main__':
    main()
