"""
Size, compile time and cost of the sky models (Sun, Moon, shadow), against their accuracy.

Run from the repository root:

    .venv/bin/python bench/sky_models.py                  # both parts
    .venv/bin/python bench/sky_models.py --part ephemeris  # truncation table only
    .venv/bin/python bench/sky_models.py --part extremal   # Taylor systems only
    .venv/bin/python bench/sky_models.py --part variational  # J2 / sky with variations

Part 1, the truncation of the theories (`ephemeris`): for each threshold of VSOP2013 (the
Sun) and ELP2000 (the Moon), the operation count of the compiled position (the length of
heyoka's decomposition), its compile time, its cost per evaluation (batch of one year
hourly), and its error over 2027 at hourly epochs against the same theory at a fine
threshold (the truncation error: 1e-9 for VSOP2013, 1e-8 for ELP2000) and against pyerfa
(`epv00`, `moon98`, the certificate's).

Part 2, the cost in an extremal: the power-limited canonical equations with the time t and
its costate l_t as states (l_t' = -dH/dt), built here the way `integrators` builds them:
H = nu H1 + sum of the drift terms + l_t dt/dK, with J2 only, then with the Sun, the Moon
and the conical shadow (nu) added one by one and all together, at the module's thresholds,
at the Moon's neighbouring ones, and everything at coarser thresholds. Per system: the
operation count of the Taylor decomposition, the compile time (compact mode, as the
solver), and the wall time and steps of a propagation over 10 revolutions of K (best of
REPEAT interleaved runs). Part 3 (only on request: the sky's variational system compiles
for minutes): J2 alone and the whole sky with the first-order variations in the six initial
costates and l_t, as the solver's shooting propagations. Timings are noisy on a shared
machine: compare ratios within one run, and read the load printed first.
"""

import argparse
import os
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import erfa  # noqa: E402 - the repository root is put on the path first
import heyoka as hy  # noqa: E402
from lowthrust_core import dynamics, ephemeris, epochs, forces, shadow, third_body  # noqa: E402
from lowthrust_core.units import CanonicalUnits  # noqa: E402
import numpy as np  # noqa: E402

HOURS_2027 = 2461406.5 + np.arange(0, 365 * 24 + 1) / 24.0
SUN_THRESHOLDS = (1e-5, 3e-6, 1e-6, 3e-7, 1e-7)
MOON_THRESHOLDS = (1e-4, 3e-5, 1e-5, 3e-6, 1e-6)
FINE = {'sun': 1e-9, 'moon': 1e-8}
REPEAT = 3
TOLERANCE = 1e-14
UNITS = CanonicalUnits(42164e3, 3.986004418e14)
EPOCH = '2027-03-20T12:00:00'
J2_R2 = 1.08262668e-3 * (6378.137 / 42164.0) ** 2


def _position(body, centuries, thresh):
    if body == 'sun':
        return [ephemeris.AU_KM * s for s in ephemeris.sun_position(centuries, thresh)]
    return ephemeris.moon_position(centuries, thresh)


def _erfa_km(body, jd):
    days = jd - epochs.J2000_JD
    return (third_body.erfa_sun_km(days) if body == 'sun' else third_body.erfa_moon_km(days)).T


def _errors(a, b):
    distance = np.linalg.norm(a - b, axis=0)
    return distance.max(), np.sqrt(np.mean(distance ** 2))


def ephemeris_table():
    """Print the truncation table of part 1."""
    centuries = hy.make_vars('centuries')
    argument = ((HOURS_2027 - epochs.J2000_JD) / epochs.DAYS_PER_JULIAN_CENTURY)[None, :]
    print('body  thresh  operations  compile_s  eval_us  trunc_max_km  trunc_rms_km  '
          'erfa_max_km  erfa_rms_km')
    for body, thresholds in (('sun', SUN_THRESHOLDS), ('moon', MOON_THRESHOLDS)):
        fine = hy.cfunc(_position(body, centuries, FINE[body]), [centuries],
                        compact_mode=True)(argument)
        reference = _erfa_km(body, HOURS_2027)
        fine_max, fine_rms = _errors(fine, reference)
        print(f'{body:4s}  {FINE[body]:6.0e}  (reference)  -  -  0  0  {fine_max:.1f}  '
              f'{fine_rms:.1f}')
        for thresh in thresholds:
            start = time.perf_counter()
            function = hy.cfunc(_position(body, centuries, thresh), [centuries])
            compile_s = time.perf_counter() - start
            values = function(argument)
            start = time.perf_counter()
            function(argument)
            eval_us = (time.perf_counter() - start) / argument.size * 1e6
            trunc = _errors(values, fine)
            versus = _errors(values, reference)
            print(f'{body:4s}  {thresh:6.0e}  {len(function.dc):10d}  {compile_s:9.2f}  '
                  f'{eval_us:7.2f}  {trunc[0]:12.1f}  {trunc[1]:12.1f}  {versus[0]:11.1f}  '
                  f'{versus[1]:11.1f}')


def _system(sky, thresholds):
    """Canonical equations over (x, lambda, t, l_t) of H = nu H1 + drifts + l_t dt/dK."""
    sun_thresh, moon_thresh = thresholds
    x, lam = dynamics.state_variables()
    x, lam = list(x), list(lam)
    t, l_t = hy.make_vars('t', 'l_t')
    K = hy.time
    names = ['sigma', 'j2_r2'] + list(ephemeris.TIME_PARAMETERS)
    extra = {'sun': ('sun_gm',), 'moon': ('moon_gm',),
             'conical': ('earth_radius_du', 'sun_radius_du', shadow.SMOOTHING)}
    for item in sky:
        names += list(extra[item])
    par = {name: hy.par[i] for i, name in enumerate(names)}
    primer, _ = dynamics.primer_vector(x, lam, K)
    epoch_jc, tu_jc, km_du = (par[n] for n in ephemeris.TIME_PARAMETERS)
    centuries = ephemeris.time_argument(t, epoch_jc, tu_jc)
    sun = [ephemeris.AU_KM * km_du * c for c in ephemeris.sun_position(centuries, sun_thresh)]
    hamiltonian = dynamics.power_limited_hamiltonian(x, lam, K, par['sigma'])
    if 'conical' in sky:
        hamiltonian = shadow.smoothed_factor('conical', third_body.position(x, K), sun,
                                             par['earth_radius_du'], par['sun_radius_du'],
                                             par[shadow.SMOOTHING]) * hamiltonian
    hamiltonian = hamiltonian + forces.J2.drift(x, K, primer, (par['j2_r2'],))
    if 'sun' in sky:
        hamiltonian = hamiltonian + third_body.battin_drift(x, K, primer, sun, par['sun_gm'])
    if 'moon' in sky:
        moon = [km_du * c for c in ephemeris.moon_position(centuries, moon_thresh)]
        hamiltonian = hamiltonian + third_body.battin_drift(x, K, primer, moon, par['moon_gm'])
    hamiltonian = hamiltonian + l_t * dynamics.time_rate(x, K)
    system = dynamics.canonical_equations(hamiltonian, x, lam)
    system += [(t, hy.diff(hamiltonian, l_t)), (l_t, -hy.diff(hamiltonian, t))]
    epoch = epochs.parse_utc(EPOCH)
    spec_values = {'sigma': 1.0, 'j2_r2': J2_R2,
                   'sun_gm': third_body.SUN_GM_M3_S2 / UNITS.mu_m3_s2,
                   'moon_gm': third_body.MOON_GM_M3_S2 / UNITS.mu_m3_s2,
                   'earth_radius_du': shadow.EARTH_RADIUS_KM / 42164.0,
                   'sun_radius_du': shadow.SUN_RADIUS_KM / 42164.0,
                   shadow.SMOOTHING: shadow.CONICAL_SMOOTHING}
    spec_values.update(zip(ephemeris.TIME_PARAMETERS,
                           ephemeris.time_values(epoch.tdb, UNITS)))
    used = names if sky else names[:2]
    return system, [spec_values[name] for name in used]


INITIAL = [0.45, 0.3, 0.1, 0.05, 0.02, 0.0,
           8e-4, 5e-4, -2e-4, 3e-4, -1e-4, 5e-5, 0.0, 1e-5]
"""A GTO-like orbit (p 0.45 DU, e 0.32, i 6 deg) and costates giving a thrust acceleration
of about 1e-3 DU/TU^2 (0.2 mm/s^2); then t = 0 and l_t."""


def extremal_table():
    """Print the cost table of part 2."""
    chosen = (ephemeris.SUN_THRESHOLD, ephemeris.MOON_THRESHOLD)
    everything = ('sun', 'moon', 'conical')
    cases = [('J2', (), chosen), ('J2+Sun', ('sun',), chosen), ('J2+Moon', ('moon',), chosen),
             ('J2+conical', ('conical',), chosen), ('J2+Sun+Moon+conical', everything, chosen)]
    cases += [(f'J2+Moon@{th:g}', ('moon',), (chosen[0], th)) for th in (1e-5, 1e-6)]
    cases += [(f'all, Sun@{sun:g} Moon@{moon:g}', everything, (sun, moon))
              for sun, moon in ((1e-5, 1e-5), (1e-4, 1e-4))]
    integrators = []
    print('system  operations  build_s  compile_s')
    for label, sky, thresholds in cases:
        start = time.perf_counter()
        system, pars = _system(sky, thresholds)
        build_s = time.perf_counter() - start
        start = time.perf_counter()
        integrator = hy.taylor_adaptive(system, INITIAL, tol=TOLERANCE, compact_mode=True,
                                        pars=pars)
        compile_s = time.perf_counter() - start
        print(f'{label:24s}  {len(integrator.decomposition):8d}  {build_s:6.2f}  '
              f'{compile_s:8.2f}', flush=True)
        integrators.append((label, integrator))
    best = {label: float('inf') for label, _ in integrators}
    steps = {}
    for _ in range(REPEAT):
        for label, integrator in integrators:
            integrator.time = 0.0
            integrator.state[:] = INITIAL
            start = time.perf_counter()
            outcome = integrator.propagate_until(20.0 * np.pi)
            best[label] = min(best[label], time.perf_counter() - start)
            steps[label] = outcome[3]
    print('system  wall_10rev_ms  steps  us_per_step  ratio_to_J2')
    for label, _ in integrators:
        print(f'{label:24s}  {best[label] * 1e3:10.1f}  {steps[label]:6d}  '
              f'{best[label] / steps[label] * 1e6:9.1f}  {best[label] / best["J2"]:6.2f}')


def variational_table():
    """Print part 3: J2 against the whole sky with first-order variations in lambda0, l_t."""
    chosen = (ephemeris.SUN_THRESHOLD, ephemeris.MOON_THRESHOLD)
    integrators = []
    print('variational system  operations  compile_s')
    for label, sky in (('J2', ()), ('J2+Sun+Moon+conical', ('sun', 'moon', 'conical'))):
        system, pars = _system(sky, chosen)
        states = [state for state, _ in system]
        start = time.perf_counter()
        variational = hy.var_ode_sys(system, states[6:12] + [states[13]], order=1)
        integrator = hy.taylor_adaptive(variational, INITIAL, tol=TOLERANCE, compact_mode=True,
                                        pars=pars)
        print(f'{label:24s}  {len(integrator.decomposition):8d}  '
              f'{time.perf_counter() - start:8.2f}', flush=True)
        integrators.append((label, integrator, integrator.state.copy()))
    best, steps = {}, {}
    for _ in range(2):
        for label, integrator, initial in integrators:
            integrator.time = 0.0
            integrator.state[:] = initial
            start = time.perf_counter()
            steps[label] = integrator.propagate_until(20.0 * np.pi)[3]
            best[label] = min(best.get(label, np.inf), time.perf_counter() - start)
    for label, _, _ in integrators:
        print(f'{label:24s}  wall {best[label] * 1e3:.1f} ms, {steps[label]} steps, '
              f'{best[label] / best["J2"]:.2f} x J2')


def main():
    """Run the parts asked for."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--part', choices=('ephemeris', 'extremal', 'variational', 'both'),
                        default='both')
    arguments = parser.parse_args()
    print(f'load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; heyoka '
          f'{hy.__version__}, pyerfa {erfa.__version__}', flush=True)
    if arguments.part in ('ephemeris', 'both'):
        ephemeris_table()
    if arguments.part in ('extremal', 'both'):
        extremal_table()
    if arguments.part == 'variational':
        variational_table()


if __name__ == '__main__':
    main()
