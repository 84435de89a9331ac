r"""
Compare two commits (or two settings) of lowthrust on the same cases, interleaved, in one run.

Run from the repository root:

    .venv/bin/python bench/compare.py                           # main against HEAD, cheap cases
    .venv/bin/python bench/compare.py --head . --cases C,F      # main against this work tree
    .venv/bin/python bench/compare.py --base HEAD --head HEAD \\
        --head-set solver.corrector_tolerance=1e-6              # two settings, one commit
    .venv/bin/python bench/compare.py --cases D,OT80 --repeats 1  # the long cases, on request

Each commit is checked out with `git worktree add --detach` into a temporary directory under
/tmp (its .venv a symlink to this tree's), removed at the end; `.` is this work tree as it
is, uncommitted edits included. Every solve runs in a fresh Python subprocess of its tree
(this script with --worker, the tree first on sys.path), so each side compiles its own
integrators, and the compile time is reported apart. Per case the runs alternate base, head,
base, head ... (`--repeats` pairs), so that a change of the machine's load hits both sides
alike; the load average is recorded at every run.

Printed per case: the median wall time of each side (solve minus compile) and their ratio
head/base, the range of the per-pair ratios, propagations with variational equations and
residual-only ones (and the wall time spent in each), continuation steps, and the results
compared: relative difference of the energy cost (power-limited) or of the final mass,
thrust-arc counts. `--base-patch FILE` / `--head-patch FILE` run a Python file in the worker
before the solve (to measure a prototype that monkeypatches the library). Exit status 1 when
a result differs by more than --rtol or a case does not converge on one side.
"""

import argparse
import contextlib
import json
import os
import pathlib
import runpy
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

CASES = {
    'A20': ('seed_om_20rev.yaml', []),
    'A400': ('seed_om_400rev.yaml', []),
    'C': ('seed_ot_20rev.yaml', []),
    'F': ('seed_ot_10rev.yaml', []),
    'MT60': ('seed_mintime_60rev.yaml', []),
    'MT80': ('seed_mintime_80rev.yaml', []),
    'D': ('seed_ot_200rev.yaml', []),
    'OT80': ('seed_mintime_80rev.yaml', ['problem=fuel_optimal']),
    'A1000': ('seed_om_400rev.yaml', ['revolutions=1000']),
    'OT80FREE': ('seed_mintime_80rev.yaml', ['problem=fuel_optimal', 'time_of_flight_days=99.395',
                                             'angular_range=free', 'final_longitude=free']),
    'MTFREE70': ('seed_mintime_60rev.yaml', ['revolutions=70', 'angular_range=free',
                                             'final_longitude=free']),
    'MTFREE60': ('seed_mintime_60rev.yaml', ['revolutions=60', 'angular_range=free',
                                             'final_longitude=free']),
    'MTFREE80': ('seed_mintime_60rev.yaml', ['revolutions=80', 'angular_range=free',
                                             'final_longitude=free']),
    'GTO60': ('gto_geo_mintime.yaml', ['revolutions=60', 'solver.time_budget_s=3600']),
    'GTO80': ('gto_geo_mintime.yaml', ['revolutions=80', 'solver.time_budget_s=3600']),
    'GTO100': ('gto_geo_mintime.yaml', ['revolutions=100', 'solver.time_budget_s=3600']),
    'GTONONE': ('gto_geo_mintime.yaml', ['revolutions=null', 'solver.time_budget_s=3600']),
}
"""Label -> (case file in config/transfers, overrides). The seed cases of bench/run.py, the
80-revolution fuel-optimal case of bench/bench_constant_thrust.py (and at 99.395 days over any
number of revolutions, arriving anywhere: docs/validation.md, "The cheapest transfer in a
given time"), case A at 1000 rev,
minimum time over any number of revolutions on the Fig. 1 data from 60, 70 and 80 (the
search, docs/method.md, section 9) and on the GTO-to-GEO data from 60, 80, 100 and no guess
(which a base that requires `revolutions` refuses)."""
DEFAULT_CASES = ('A20', 'A400', 'C', 'F', 'MT60', 'MT80')
"""The cheap seed cases (about 1 to 15 s each on a quiet machine); D (~120 s), OT80 and A1000
run only when asked for."""
WORKTREE = '.'
"""Revision name of this work tree as it is (no checkout)."""
RESULT_PREFIX = 'COMPARE-RESULT '
"""Marks the worker's JSON line on its stdout."""


# ---------------------------------------------------------------- worker (one solve)

def _timed_propagations(timings):
    """Wrap the problems' shoot / terminal methods to add up their wall time [s]."""
    from lowthrust_core import constant_thrust, power_limited
    for module, name in ((power_limited, 'PowerLimitedProblem'),
                         (constant_thrust, 'ConstantThrustProblem')):
        kind = getattr(module, name, None)
        for method, key in (('shoot', 'variational_s'), ('terminal', 'residual_s')):
            original = getattr(kind, method, None)
            if original is None:
                continue

            def timed(*args, _original=original, _key=key, **kwargs):
                started = time.perf_counter()
                try:
                    return _original(*args, **kwargs)
                finally:
                    timings[_key] += time.perf_counter() - started
            setattr(kind, method, timed)


def worker(case, overrides, patch):
    """Solve one case with the library found first on sys.path; print its figures as JSON."""
    import lowthrust_core as lc
    import numpy as np
    if patch:
        runpy.run_path(patch, run_name='compare_patch')
    timings = {'variational_s': 0.0, 'residual_s': 0.0}
    _timed_propagations(timings)
    name, case_overrides = CASES[case]
    spec = lc.load(ROOT / 'config' / 'transfers' / name, case_overrides + overrides)
    from lowthrust_core import solver
    if hasattr(solver, 'import_libraries'):  # imports are start-up (bench/startup.py)
        solver.import_libraries(spec)
    started = time.perf_counter()
    solution = lc.solve(spec)
    wall = time.perf_counter() - started
    stats = solution.stats
    trajectory = solution.trajectory
    g = trajectory.geometry
    end = trajectory.sample(np.array([g.k0, g.kf]))
    energy = end.get('energy')
    arcs = trajectory.thrust_arcs() if hasattr(trajectory, 'thrust_arcs') else None
    mass = float(end['mass'][-1]) * spec.spacecraft.mass_kg
    record = {
        'case': case, 'library': str(pathlib.Path(lc.__file__).parent),
        'converged': bool(solution.converged), 'status': solution.status,
        'wall_s': wall, 'compile_s': stats.get('compile_time_s', 0.0),
        'certificate_s': stats.get('certificate_time_s', 0.0),
        'propagations': stats['propagations'],
        'residual_propagations': stats['residual_propagations'],
        'continuation_steps': stats['continuation_steps'],
        'rejected_steps': stats['rejected_steps'],
        'stages': [(s['stage'], s['steps'], s['propagations']) for s in stats['stages']],
        'energy': None if energy is None else float(energy[-1]),
        'final_mass_kg': mass if np.isfinite(mass) else None,
        'thrust_arcs': None if arcs is None else len(arcs),
        **timings,
    }
    print(RESULT_PREFIX + json.dumps(record), flush=True)


# ---------------------------------------------------------------- driver

class Side:
    """One side of the comparison: a source tree, spec overrides and an optional patch file."""

    def __init__(self, label, revision, overrides, patch):
        self.label = label
        self.revision = revision
        self.overrides = overrides
        self.patch = None if patch is None else str(pathlib.Path(patch).resolve())
        self.tree = None
        self.commit = None

    def describe(self):
        """Return one line: revision, commit, overrides and patch."""
        extra = ''.join(f' --set {o}' for o in self.overrides)
        extra += f' + patch {self.patch}' if self.patch else ''
        return f'{self.label}: {self.revision} ({self.commit}){extra}, tree {self.tree}'


def git(*args, cwd=ROOT):
    """Run git in the repository; return its stdout (raise on failure)."""
    return subprocess.run(['git', *args], cwd=cwd, check=True, capture_output=True,
                          text=True).stdout.strip()


@contextlib.contextmanager
def checkouts(sides):
    """Check each side's revision out into a temporary git worktree (or use this tree)."""
    scratch = pathlib.Path(tempfile.mkdtemp(prefix='lowthrust-compare-', dir='/tmp'))
    made = []
    try:
        for side in sides:
            if side.revision == WORKTREE:
                side.tree = ROOT
                dirty = git('status', '--porcelain', '--', 'lowthrust_core')
                side.commit = git('rev-parse', '--short', 'HEAD') + (' + edits' if dirty else '')
                continue
            side.commit = git('rev-parse', '--short', side.revision)
            side.tree = scratch / f'{side.label}-{side.commit}'
            git('worktree', 'add', '--detach', str(side.tree), side.commit)
            made.append(side.tree)
            (side.tree / '.venv').symlink_to((ROOT / '.venv').resolve())
        yield
    finally:
        for tree in made:
            subprocess.run(['git', 'worktree', 'remove', '--force', str(tree)], cwd=ROOT,
                           capture_output=True)
        shutil.rmtree(scratch, ignore_errors=True)


def run_once(side, case, timeout_s):
    """Solve `case` in a fresh subprocess of the side's tree; return the worker's record."""
    command = [str(ROOT / '.venv' / 'bin' / 'python'), str(pathlib.Path(__file__).resolve()),
               '--worker', case, '--tree', str(side.tree)]
    command += [f'--set={o}' for o in side.overrides]
    command += ['--patch', side.patch] if side.patch else []
    load = os.getloadavg()[0]
    started = time.perf_counter()
    try:
        done = subprocess.run(command, cwd=side.tree, capture_output=True, text=True,
                              timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return {'case': case, 'converged': False, 'status': f'timeout after {timeout_s:g} s',
                'load': load}
    lines = [line for line in done.stdout.splitlines() if line.startswith(RESULT_PREFIX)]
    if done.returncode != 0 or not lines:
        tail = (done.stderr.strip().splitlines() or ['no output'])[-1]
        return {'case': case, 'converged': False, 'status': f'worker failed: {tail}',
                'load': load}
    record = json.loads(lines[-1][len(RESULT_PREFIX):])
    record['load'] = load
    record['process_s'] = time.perf_counter() - started
    return record


def relative(a, b):
    """Return |b - a| / |a| (None when either is missing)."""
    if a is None or b is None:
        return None
    return abs(b - a) / max(abs(a), 1e-300)


def solve_s(record):
    """Wall time of the solve without compiling integrators [s]."""
    return record['wall_s'] - record['compile_s']


def summarise(case, base_runs, head_runs, rtol):
    """Return (row of the table, ok) for one case from its interleaved runs."""
    base, head = base_runs[-1], head_runs[-1]
    failed = [r['status'] for r in base_runs + head_runs if not r['converged']]
    if failed:
        return [case, 'FAILED: ' + '; '.join(sorted(set(failed)))], False
    base_s = statistics.median(solve_s(r) for r in base_runs)
    head_s = statistics.median(solve_s(r) for r in head_runs)
    pairs = [solve_s(h) / solve_s(b) for b, h in zip(base_runs, head_runs)]
    quantity = 'energy' if base['energy'] is not None else 'final_mass_kg'
    difference = relative(base[quantity], head[quantity])
    arcs = f'{base["thrust_arcs"]}/{head["thrust_arcs"]}' if base['thrust_arcs'] else '-'
    same = (difference is not None and difference <= rtol
            and base['thrust_arcs'] == head['thrust_arcs'])
    row = [case, f'{base_s:.2f}', f'{head_s:.2f}', f'{head_s / base_s:.3f}',
           f'{min(pairs):.2f}-{max(pairs):.2f}',
           f'{base["propagations"]}+{base["residual_propagations"]}',
           f'{head["propagations"]}+{head["residual_propagations"]}',
           f'{base["variational_s"]:.1f}/{base["residual_s"]:.1f}',
           f'{head["variational_s"]:.1f}/{head["residual_s"]:.1f}',
           f'{base["continuation_steps"]}/{head["continuation_steps"]}',
           f'{"E" if quantity == "energy" else "m"} {difference:.1e}', arcs,
           f'{min(r["load"] for r in base_runs + head_runs):.1f}-'
           f'{max(r["load"] for r in base_runs + head_runs):.1f}']
    return row, same


def print_table(header, rows):
    """Print rows (lists of strings) under a header, right-aligned in columns."""
    width = max(len(r) for r in rows + [header])
    rows = [r + [''] * (width - len(r)) for r in rows]
    widths = [max(len(str(row[i])) for row in rows + [header]) for i in range(width)]
    for row in [header] + rows:
        print('  '.join(f'{cell:>{w}}' for cell, w in zip(row, widths)).rstrip())


def parse_cases(text):
    """Split a comma-separated list of case labels, checking each one."""
    cases = [c.strip() for c in text.split(',') if c.strip()]
    unknown = [c for c in cases if c not in CASES]
    if unknown:
        raise argparse.ArgumentTypeError(
            f'--cases: unknown case {", ".join(unknown)} (known: {", ".join(CASES)})')
    return cases


def main(argv=None):
    """Run the comparison; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--base', default='main', help='base revision (default main; . = '
                        'this work tree)')
    parser.add_argument('--head', default='HEAD', help='head revision (default HEAD)')
    parser.add_argument('--cases', type=parse_cases, default=list(DEFAULT_CASES),
                        help=f'comma-separated labels of {", ".join(CASES)} (default '
                        f'{",".join(DEFAULT_CASES)})')
    parser.add_argument('--repeats', type=int, default=2, help='base/head pairs per case')
    parser.add_argument('--base-set', action='append', default=[], metavar='KEY=VALUE',
                        help='spec override of the base side (repeatable)')
    parser.add_argument('--head-set', action='append', default=[], metavar='KEY=VALUE',
                        help='spec override of the head side (repeatable)')
    parser.add_argument('--base-patch', metavar='FILE', help='Python file run before the '
                        'base solves')
    parser.add_argument('--head-patch', metavar='FILE', help='Python file run before the '
                        'head solves')
    parser.add_argument('--rtol', type=float, default=1e-9,
                        help='largest relative difference of energy / final mass (1e-9)')
    parser.add_argument('--timeout-s', type=float, default=1800.0, help='per solve')
    parser.add_argument('--json', metavar='FILE', help='also write every run as JSON')
    parser.add_argument('--worker', help=argparse.SUPPRESS)
    parser.add_argument('--tree', help=argparse.SUPPRESS)
    parser.add_argument('--set', action='append', default=[], help=argparse.SUPPRESS)
    parser.add_argument('--patch', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        sys.path.insert(0, args.tree)
        worker(args.worker, args.set, args.patch)
        return 0
    if args.repeats < 1:
        parser.error('--repeats: at least 1')
    # Ctrl-C or a kill ends the runs and still removes the temporary worktrees.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, lambda number, frame: sys.exit(f'stopped by signal {number}'))
    sides = [Side('base', args.base, args.base_set, args.base_patch),
             Side('head', args.head, args.head_set, args.head_patch)]
    print('# lowthrust comparison (bench/compare.py)\n')
    print(f'date {time.strftime("%Y-%m-%d %H:%M %Z")}, {os.cpu_count()} cores, load '
          f'{" ".join(f"{v:.2f}" for v in os.getloadavg())} at start')
    runs = {case: {'base': [], 'head': []} for case in args.cases}
    started = time.perf_counter()
    with checkouts(sides):
        for side in sides:
            print(side.describe())
        for case in args.cases:
            for repeat in range(args.repeats):
                for side in sides:
                    record = run_once(side, case, args.timeout_s)
                    runs[case][side.label].append(record)
                    print(f'  ... {case} {side.label} {repeat + 1}/{args.repeats}: '
                          f'{record.get("wall_s", float("nan")):.1f} s '
                          f'({record["status"]}, load {record["load"]:.1f})',
                          file=sys.stderr, flush=True)
    header = ['case', 'base s', 'head s', 'head/base', 'pairs', 'base props', 'head props',
              'base var/res s', 'head var/res s', 'cont. steps', 'result rel. diff',
              'arcs', 'load']
    rows, ok = [], True
    for case in args.cases:
        row, same = summarise(case, runs[case]['base'], runs[case]['head'], args.rtol)
        rows.append(row)
        ok = ok and same
    print(f'\ns = median wall time of the solve minus compile time, over {args.repeats} '
          'interleaved runs per side; pairs = range of the per-pair ratios head/base; '
          'props = propagations with variational equations + residual-only ones, '
          'var/res s = wall time in each; result rel. diff: E energy cost, m final mass; '
          'arcs = thrust-arc counts base/head; load = 1-min load average at the runs\n')
    print_table(header, rows)
    print(f'\nload {" ".join(f"{v:.2f}" for v in os.getloadavg())} at the end; '
          f'{time.perf_counter() - started:.0f} s; results '
          f'{"the same" if ok else "DIFFER or failed"} (rtol {args.rtol:g})')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump({'sides': [s.describe() for s in sides], 'runs': runs}, stream,
                      indent=1)
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
