"""
Benchmark suite of lowthrust: seed cases, the power-limited scaling series, a plain baseline.

Run from the repository root after the README's set-up (`make setup`):

    .venv/bin/python bench/run.py            # seed cases but D; OM series 10 ... 400 rev
    .venv/bin/python bench/run.py --quick    # short cases only (about a minute)
    .venv/bin/python bench/run.py --full     # everything: also case D and 800 revolutions

It prints, measured the same way every time, in one process (integrators are compiled on
first use, and the compile time of each solve is its own column):

1. the machine: cores, CPU model, load average, Python, heyoka, numpy and scipy versions;
2. the seed cases: revolutions, wall time of `lowthrust_core.solve`, compile time inside it,
   integrations (propagations with variational equations + residual-only ones), integrator
   steps of the last propagation, continuation steps, converged, final mass;
3. the power-limited (OM, case A) scaling series over 10 ... 800 revolutions, with the wall
   time per revolution, which must not grow with the number of revolutions;
4. one residual + Jacobian evaluation of the 20-revolution OM shooting function at its
   solution, done twice on the same work: heyoka's compiled Taylor integrator of the
   variational equations (`PowerLimitedProblem(spec).shoot(z)`) against a plain approach,
   scipy's DOP853 on the canonical equations written here in numpy, the Jacobian by the
   complex step (6 perturbed copies of the 12 states integrated together), with the
   agreement of the two.

Other processes may load the machine: the load average is printed before and after.
"""

import argparse
import json
import math
import os
import pathlib
import platform
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import heyoka  # noqa: E402 - the repository root is put on the path first
import lowthrust_core as lc  # noqa: E402
from lowthrust_core.power_limited import PowerLimitedProblem  # noqa: E402
import numpy as np  # noqa: E402,I100 - after the path set-up, like lowthrust_core
import scipy  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

TRANSFERS = ROOT / 'config' / 'transfers'
SEED_CASES = (
    ('A20 (OM)', 'seed_om_20rev.yaml', 'quick'),
    ('A400 (OM)', 'seed_om_400rev.yaml', 'default'),
    ('C (OT)', 'seed_ot_20rev.yaml', 'quick'),
    ('F (OT)', 'seed_ot_10rev.yaml', 'quick'),
    ('MT60 (min time)', 'seed_mintime_60rev.yaml', 'default'),
    ('MT80 (min time)', 'seed_mintime_80rev.yaml', 'default'),
    ('D (OT)', 'seed_ot_200rev.yaml', 'full'),
)
"""(label, case file, the shortest mode that runs it): quick < default < full."""
SCALING_CASE = 'seed_om_20rev.yaml'
SCALING_REVOLUTIONS = ((10, 'quick'), (20, 'quick'), (50, 'quick'), (100, 'quick'),
                       (200, 'default'), (400, 'default'), (800, 'full'))
"""Revolutions of the OM scaling series (case A with revolutions overridden) and their mode."""
MODES = ('quick', 'default', 'full')
BASELINE_TOLERANCES = (1e-10, 1e-12, 1e-13)
"""rtol = atol of the DOP853 complex-step baseline (heyoka runs at its own 1e-14)."""
COMPLEX_STEP = 1e-30
"""Imaginary perturbation of the complex step (the derivative is exact to rounding)."""
REPEAT = 5
"""Repetitions of each baseline evaluation; the fastest is kept."""


def machine():
    """Describe the machine and the software versions (dict of strings)."""
    model = platform.processor() or 'unknown'
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as stream:
            for line in stream:
                if line.startswith('model name'):
                    model = line.split(':', 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        'cores (nproc)': str(os.cpu_count()), 'cpu': model,
        'python': platform.python_version(), 'heyoka': heyoka.__version__,
        'numpy': np.__version__, 'scipy': scipy.__version__,
        'platform': platform.platform(),
        'date': time.strftime('%Y-%m-%d %H:%M %Z'),
        'code': code_version(),
    }


def code_version():
    """Return the git commit of the repository and whether lowthrust_core has local edits."""
    try:
        commit = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=ROOT,
                                capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(['git', 'status', '--porcelain', '--', 'lowthrust_core'],
                               cwd=ROOT, capture_output=True, text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return 'unknown (no git)'
    if not commit:
        return 'unknown (not a git checkout)'
    return commit + (' with local edits in lowthrust_core' if dirty.strip() else '')


def load_average():
    """Return the 1, 5 and 15 minute load averages as text."""
    try:
        return ' '.join(f'{value:.2f}' for value in os.getloadavg())
    except OSError:
        return 'n/a'


def selected(mode, wanted):
    """Tell whether an item of mode `mode` runs when the user chose `wanted`."""
    return MODES.index(mode) <= MODES.index(wanted)


class Solver:
    """Solve cases once each (the seed table and the scaling series share results)."""

    def __init__(self):
        self.cache = {}

    def run(self, name, overrides=()):
        """Solve a case file with overrides; return a dict of the benchmark's figures."""
        key = (name, tuple(overrides))
        if key not in self.cache:
            spec = lc.load(TRANSFERS / name, list(overrides))
            started = time.perf_counter()
            solution = lc.solve(spec)
            wall = time.perf_counter() - started
            stats = solution.stats
            final = solution.profile_at([solution.trajectory.geometry.kf])
            mass = float(final.mass_kg[-1])
            self.cache[key] = {
                'revolutions': spec.revolutions, 'problem': spec.problem,
                'wall_s': wall, 'compile_s': stats['compile_time_s'],
                'integrations': stats['propagations'] + stats['residual_propagations'],
                'propagations': stats['propagations'],
                'residual_propagations': stats['residual_propagations'],
                'steps_last': stats['integrator_steps_last'],
                'continuation_steps': stats['continuation_steps'],
                'converged': bool(solution.converged),
                'final_mass_kg': mass if math.isfinite(mass) else None,
                'solution': solution,
            }
        return self.cache[key]


def print_table(header, rows):
    """Print rows (lists of strings) under a header, right-aligned in columns."""
    widths = [max(len(header[i]), *(len(row[i]) for row in rows)) for i in range(len(header))]
    print('  '.join(f'{h:>{w}}' for h, w in zip(header, widths)))
    for row in rows:
        print('  '.join(f'{cell:>{w}}' for cell, w in zip(row, widths)))


def seed_table(runner, mode):
    """Solve the seed cases of this mode; print and return their rows."""
    header = ['case', 'revs', 'wall s', 'compile s', 'integrations', 'steps/int',
              'cont. steps', 'converged', 'final mass kg']
    rows, records = [], []
    for label, name, case_mode in SEED_CASES:
        if not selected(case_mode, mode):
            continue
        r = runner.run(name)
        mass = 'n/a' if r['final_mass_kg'] is None else f'{r["final_mass_kg"]:.3f}'
        rows.append([label, f'{r["revolutions"]:g}', f'{r["wall_s"]:.2f}',
                     f'{r["compile_s"]:.2f}',
                     f'{r["integrations"]} ({r["propagations"]}+{r["residual_propagations"]})',
                     f'{r["steps_last"]}', f'{r["continuation_steps"]}',
                     'yes' if r['converged'] else 'NO', mass])
        records.append({'case': label, **{k: v for k, v in r.items() if k != 'solution'}})
        print(f'  ... {label} done in {r["wall_s"]:.1f} s', file=sys.stderr, flush=True)
    print('\n## Seed cases\n')
    print('integrations = propagations with variational equations + residual-only ones; '
          'steps/int = integrator steps of the last propagation')
    print_table(header, rows)
    return records


def scaling_table(runner, mode):
    """Solve the OM scaling series; print and return its rows."""
    header = ['revs', 'wall s', 'compile s', 'wall s/rev', 'integrations', 'ms/rev/int',
              'steps/int', 'steps/rev', 'cont. steps', 'converged']
    rows, records = [], []
    for revolutions, case_mode in SCALING_REVOLUTIONS:
        if not selected(case_mode, mode):
            continue
        overrides = () if revolutions == 20 else (f'revolutions={revolutions}',)
        if revolutions == 400:
            r = runner.run('seed_om_400rev.yaml')
        else:
            r = runner.run(SCALING_CASE, overrides)
        per_rev = (r['wall_s'] - r['compile_s']) / revolutions
        per_rev_integration = per_rev / r['integrations']
        rows.append([f'{revolutions}', f'{r["wall_s"]:.2f}', f'{r["compile_s"]:.2f}',
                     f'{per_rev:.4f}', f'{r["integrations"]}',
                     f'{1e3 * per_rev_integration:.3f}', f'{r["steps_last"]}',
                     f'{r["steps_last"] / revolutions:.1f}', f'{r["continuation_steps"]}',
                     'yes' if r['converged'] else 'NO'])
        records.append({'revolutions': revolutions, 'wall_s_per_revolution': per_rev,
                        'wall_s_per_revolution_integration': per_rev_integration,
                        **{k: v for k, v in r.items() if k != 'solution'}})
        print(f'  ... OM {revolutions} rev done in {r["wall_s"]:.1f} s', file=sys.stderr,
              flush=True)
    print('\n## Power-limited (OM, case A) scaling series\n')
    print('wall s/rev = (wall - compile) / revolutions, it must not grow with revolutions; '
          'ms/rev/int = the same per integration (a case that needs one more continuation '
          'step takes more integrations)')
    print_table(header, rows)
    for key, label, scale, form in (('wall_s_per_revolution', 'wall s/rev', 1.0, '.4f'),
                                    ('wall_s_per_revolution_integration', 'ms/rev/int', 1e3,
                                     '.3f')):
        values = [scale * r[key] for r in records if r['revolutions'] >= 50]
        if len(values) >= 2:
            print(f'{label} from 50 revolutions on: min {min(values):{form}}, '
                  f'max {max(values):{form}}, last/first {values[-1] / values[0]:.2f}')
    return records


def om_canonical_rhs(k, y, sigma):
    """
    Canonical equations of the power-limited problem in K, by hand, complex-safe numpy.

    y holds copies of (p, ex, ey, ix, iy, L_K, lambda) (12 each, concatenated). With
    H = sigma k A.A, k = p^(5/2) / (2 q^4), A = M^T lambda (docs/method.md, sections 1-3):
    dx/dK = dH/dlambda = 2 sigma k M A, dlambda/dK = -dH/dx = -sigma (dk/dx A.A + 2 k g_x)
    with g_x = lambda^T (dM/dx) A, written out below for each element.
    """
    z = y.reshape(-1, 12)
    p, ex, ey, ix, iy, lk = z[:, :6].T
    l_p, l_ex, l_ey, l_ix, l_iy, l_lk = z[:, 6:].T
    lon = k + lk
    c, s = np.cos(lon), np.sin(lon)
    q = 1.0 + ex * c + ey * s
    xi = ix * s - iy * c
    s2 = 1.0 + ix * ix + iy * iy
    q_l = -ex * s + ey * c          # dq/dL_K
    xi_l = ix * c + iy * s          # dxi/dL_K
    node = -ey * l_ex + ex * l_ey + l_lk
    a_r = q * (s * l_ex - c * l_ey)
    a_t = 2.0 * p * l_p + ((q + 1.0) * c + ex) * l_ex + ((q + 1.0) * s + ey) * l_ey
    a_n = xi * node + 0.5 * s2 * (c * l_ix + s * l_iy)
    kk = p ** 2.5 / (2.0 * q ** 4)
    a2 = a_r * a_r + a_t * a_t + a_n * a_n
    factor = 2.0 * sigma * kk
    rates = np.empty_like(z)
    rates[:, 0] = factor * 2.0 * p * a_t
    rates[:, 1] = factor * (q * s * a_r + ((q + 1.0) * c + ex) * a_t - ey * xi * a_n)
    rates[:, 2] = factor * (-q * c * a_r + ((q + 1.0) * s + ey) * a_t + ex * xi * a_n)
    rates[:, 3] = factor * 0.5 * s2 * c * a_n
    rates[:, 4] = factor * 0.5 * s2 * s * a_n
    rates[:, 5] = factor * xi * a_n
    g_p = 2.0 * l_p * a_t
    g_ex = (l_ex * (c * s * a_r + (c * c + 1.0) * a_t)
            + l_ey * (-c * c * a_r + c * s * a_t + xi * a_n))
    g_ey = (l_ex * (s * s * a_r + s * c * a_t - xi * a_n)
            + l_ey * (-s * c * a_r + (s * s + 1.0) * a_t))
    g_ix = (s * node + ix * (c * l_ix + s * l_iy)) * a_n
    g_iy = (-c * node + iy * (c * l_ix + s * l_iy)) * a_n
    g_lk = (l_ex * ((q_l * s + q * c) * a_r + (q_l * c - (q + 1.0) * s) * a_t
                    - ey * xi_l * a_n)
            + l_ey * ((-q_l * c + q * s) * a_r + (q_l * s + (q + 1.0) * c) * a_t
                      + ex * xi_l * a_n)
            + (0.5 * s2 * (-s * l_ix + c * l_iy) + l_lk * xi_l) * a_n)
    dk_dq = -4.0 * kk / q
    rates[:, 6] = -sigma * (2.5 * kk / p * a2 + 2.0 * kk * g_p)
    rates[:, 7] = -sigma * (dk_dq * c * a2 + 2.0 * kk * g_ex)
    rates[:, 8] = -sigma * (dk_dq * s * a2 + 2.0 * kk * g_ey)
    rates[:, 9] = -sigma * (2.0 * kk * g_ix)
    rates[:, 10] = -sigma * (2.0 * kk * g_iy)
    rates[:, 11] = -sigma * (dk_dq * q_l * a2 + 2.0 * kk * g_lk)
    return rates.ravel()


def complex_step_shoot(problem, z, tolerance):
    """
    Terminal elements and Jacobian d x(Kf) / d lambda0 by DOP853 and the complex step.

    :return: (y, jacobian, right-hand-side evaluations), restricted to the free elements.
    """
    g = problem.geometry
    lam0 = problem.full_costates(z)
    copies = []
    for j in g.free:
        lam = lam0.astype(complex)
        lam[j] += 1j * COMPLEX_STEP
        copies.append(np.concatenate([g.x0.astype(complex), lam]))
    result = solve_ivp(om_canonical_rhs, (g.k0, g.kf), np.concatenate(copies), method='DOP853',
                       rtol=tolerance, atol=tolerance, args=(problem.sigma,))
    if not result.success:
        raise RuntimeError(result.message)
    final = result.y[:, -1].reshape(len(g.free), 12)
    y = final[0, :6].real[g.free]
    jacobian = (final[:, :6].imag / COMPLEX_STEP).T[g.free]
    return y, jacobian, result.nfev


def best_of(function, repeat=REPEAT):
    """Run function `repeat` times; return (fastest wall time [s], last result)."""
    best, result = math.inf, None
    for _ in range(repeat):
        started = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - started)
    return best, result


def baseline_table(runner):
    """Time one residual + Jacobian of OM 20 rev: heyoka against DOP853 and the complex step."""
    solution = runner.run('seed_om_20rev.yaml')['solution']
    spec = solution.spec
    problem = PowerLimitedProblem(spec)
    z = solution.costates[problem.geometry.free]
    problem.shoot(z)  # the integrator is compiled and warm
    heyoka_s, (y_ref, jac_ref) = best_of(lambda: problem.shoot(z))
    header = ['method', 'tolerance', 'wall s', 'ratio to heyoka', 'RHS evals / steps',
              'max |dy|', 'max |dJ|/max |J|']
    rows = [['heyoka Taylor, variational', f'{spec.solver["integrator_tolerance"]:g}',
             f'{heyoka_s:.4f}', '1', f'{problem.last_steps} steps', '-', '-']]
    records = [{'method': 'heyoka', 'wall_s': heyoka_s, 'steps': int(problem.last_steps)}]
    scale = np.max(np.abs(jac_ref))
    for tolerance in BASELINE_TOLERANCES:
        seconds, (y, jac, evaluations) = best_of(
            lambda: complex_step_shoot(problem, z, tolerance), repeat=2)
        dy = float(np.max(np.abs(y - y_ref)))
        dj = float(np.max(np.abs(jac - jac_ref)) / scale)
        rows.append(['scipy DOP853, complex step x6', f'{tolerance:g}', f'{seconds:.4f}',
                     f'{seconds / heyoka_s:.1f}', f'{evaluations} evals', f'{dy:.1e}',
                     f'{dj:.1e}'])
        records.append({'method': 'dop853_complex_step', 'tolerance': tolerance,
                        'wall_s': seconds, 'ratio': seconds / heyoka_s,
                        'rhs_evaluations': int(evaluations), 'max_dy': dy,
                        'max_relative_dj': dj})
    print('\n## One residual + Jacobian of the 20-revolution OM problem (at its solution)\n')
    print(f'same work: x(Kf) and d x(Kf) / d lambda0 ({len(z)} x {len(z)}), fastest of '
          f'{REPEAT} (heyoka) and 2 (DOP853) runs; dy, dJ against heyoka')
    print_table(header, rows)
    return records


def main(argv=None):
    """Run the benchmark; return the exit status (1 when a case did not converge)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    size = parser.add_mutually_exclusive_group()
    size.add_argument('--quick', action='store_true',
                      help='short cases only: A20, C, F, OM series up to 100 revolutions')
    size.add_argument('--full', action='store_true',
                      help='also case D (200 revolutions, fuel-optimal) and OM 800 revolutions')
    parser.add_argument('--json', metavar='FILE', default=None,
                        help='also write the figures as JSON into FILE')
    args = parser.parse_args(argv)
    mode = 'quick' if args.quick else 'full' if args.full else 'default'
    started = time.perf_counter()
    print(f'# lowthrust benchmark (bench/run.py, mode {mode})\n')
    info = machine()
    for key, value in info.items():
        print(f'{key:<14} {value}')
    print(f'{"load average":<14} {load_average()} (1, 5, 15 min) at start')
    runner = Solver()
    seeds = seed_table(runner, mode)
    scaling = scaling_table(runner, mode)
    baseline = baseline_table(runner)
    total = time.perf_counter() - started
    print(f'\nload average at the end: {load_average()}; benchmark wall time {total:.0f} s')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump({'mode': mode, 'machine': info, 'seed_cases': seeds,
                       'scaling': scaling, 'baseline': baseline}, stream, indent=1)
    converged = all(r['converged'] for r in seeds + scaling)
    return 0 if converged else 1


if __name__ == '__main__':
    sys.exit(main())
