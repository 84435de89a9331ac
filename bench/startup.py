r"""
Start-up cost of the command line: `lowthrust --help`, and a small solve minus its solve time.

Run from the repository root:

    .venv/bin/python bench/startup.py                    # main against this work tree
    .venv/bin/python bench/startup.py --base HEAD~3 --repeats 9

Both sides run as the installed command does (scripts/lowthrust: `python -P -c 'from
lowthrust_core.cli import main ...'` with the side's tree first on PYTHONPATH), each run a
fresh process, interleaved base, head, base, head ... so that a change of the machine's load
hits both alike (checkouts as in bench/compare.py: `git worktree add --detach` under /tmp),
with PYTHONDONTWRITEBYTECODE taken out of their environment, as a user's Python runs: the
first solve of each side writes the bytecode of its modules (__pycache__, git-ignored),
the timed runs read it (compiling lowthrust_core's 27 modules from source costs about
0.05 s a process).
Measured per run, as wall time of the whole process:

- `python -c pass`: the interpreter's own start (site and .pth files), the floor;
- `lowthrust --help`;
- `lowthrust solve config/transfers/seed_om_20rev.yaml --json` minus the summary's
  `wall_time_s` (the solve itself): import, summary, printing and exit around the solve;
  the whole process, and the summary's `wall_time_s` and `compile_time_s`;
- the compile of the 7 systems of a solve of case C (fuel-optimal, 20 revolutions) in a
  new process;
- each of these twice: with the on-disk cache of compiled integrators off
  (`LOWTHRUST_CACHE_DIR=`, a new user's first solve or a side without the cache) and warm
  (a folder of the run's own, filled by one solve of each side before the timed runs; a
  side without `compile_cache` ignores it).

Printed: the median and the smallest of each over `--repeats` runs per side, the ratio
head/base of the medians, and the load average.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

import compare

ROOT = pathlib.Path(__file__).resolve().parents[1]
PYTHON = str(ROOT / '.venv' / 'bin' / 'python')
CASE = 'config/transfers/seed_om_20rev.yaml'
"""The small solve whose start-up and exit are measured (case A, 20 revolutions)."""
ENTRY = 'import sys; from lowthrust_core.cli import main; sys.exit(main(prog="lowthrust"))'
"""What scripts/lowthrust runs."""
COMPILE_C = ('import time\nfrom lowthrust_core import integrators as i\n'
             'started = time.perf_counter()\n'
             'i.power_limited_variational(1e-10)\n'
             'for tolerance in (1e-10, 1e-14):\n'
             '    i.power_limited_extremal(tolerance)\n'
             '    i.constant_thrust_variational(tolerance, "atan", True)\n'
             '    i.constant_thrust_extremal(tolerance, "atan", True)\n'
             'print(time.perf_counter() - started)\n')
"""Build the 7 systems that a solve of case C (seed_ot_20rev.yaml, fuel-optimal) compiles;
print the seconds."""


class Side:
    """One side of the comparison (the attributes `compare.checkouts` fills in)."""

    def __init__(self, label, revision):
        self.label = label
        self.revision = revision
        self.tree = None
        self.commit = None


CACHE_VARIABLE = 'LOWTHRUST_CACHE_DIR'
"""Environment variable of lowthrust_core.compile_cache's folder (empty: off)."""


def timed(command, tree, cache=''):
    """Run a command with `tree` first on PYTHONPATH; return (wall time [s], stdout)."""
    env = {**os.environ, 'PYTHONPATH': str(tree), CACHE_VARIABLE: str(cache)}
    env.pop('PYTHONDONTWRITEBYTECODE', None)  # as a user's Python: bytecode kept and reused
    started = time.perf_counter()
    done = subprocess.run(command, cwd=tree, env=env, capture_output=True, text=True,
                          timeout=600)
    wall = time.perf_counter() - started
    if done.returncode != 0:
        raise RuntimeError(f'{" ".join(command)} in {tree}: exit {done.returncode}: '
                           f'{done.stderr.strip()[-300:]}')
    return wall, done.stdout


def solve(side, cache):
    """Solve CASE on a side with the cache folder `cache` ('' off); return (wall, summary)."""
    wall, out = timed([PYTHON, '-P', '-c', ENTRY, 'solve', CASE, '--json'], side.tree, cache)
    return wall, json.loads(out)


def measure(side, cache):
    """Return one run of each measurement on a side: {name: seconds}."""
    interpreter, _ = timed([PYTHON, '-c', 'pass'], side.tree)
    help_s, _ = timed([PYTHON, '-P', '-c', ENTRY, '--help'], side.tree)
    values = {'python -c pass': interpreter, 'lowthrust --help': help_s}
    for label, folder in (('cache off', ''), ('warm cache', cache)):
        wall, summary = solve(side, folder)
        values.update({f'solve minus wall_time_s, {label}': wall - summary['wall_time_s'],
                       f'solve whole process, {label}': wall,
                       f'solve wall_time_s, {label}': summary['wall_time_s'],
                       f'solve compile_time_s, {label}': summary['compile_time_s']})
    for label, folder in (('cache off', ''), ('warm cache', cache)):
        _, out = timed([PYTHON, '-P', '-c', COMPILE_C], side.tree, folder)
        values[f'compile case C, {label}'] = float(out)
    return values


def main(argv=None):
    """Measure both sides, interleaved; print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--base', default='main', help='base revision (default main)')
    parser.add_argument('--head', default=compare.WORKTREE,
                        help='head revision (default ., this work tree with its edits)')
    parser.add_argument('--repeats', type=int, default=5, help='runs per side')
    args = parser.parse_args(argv)
    sides = [Side('base', args.base), Side('head', args.head)]
    runs = {side.label: [] for side in sides}
    loads = []
    with (compare.checkouts(sides),
          tempfile.TemporaryDirectory(prefix='lowthrust-cache-') as cache):
        for side in sides:
            print(f'{side.label}: {side.revision} ({side.commit})')
            solve(side, cache)  # fills the warm cache (the head's; the base may ignore it)
            timed([PYTHON, '-P', '-c', COMPILE_C], side.tree, cache)
        for _ in range(args.repeats):
            for side in sides:
                loads.append(os.getloadavg()[0])
                runs[side.label].append(measure(side, cache))
    print(f'\n{args.repeats} runs per side, interleaved; load average '
          f'{min(loads):.1f} to {max(loads):.1f}; {os.cpu_count()} cores')
    print(f'{"measurement":<40} {"base median":>11} {"base min":>9} {"head median":>11} '
          f'{"head min":>9} {"head/base":>9}')
    for name in runs['base'][0]:
        base = [run[name] for run in runs['base']]
        head = [run[name] for run in runs['head']]
        print(f'{name:<40} {statistics.median(base):>10.3f}s {min(base):>8.3f}s '
              f'{statistics.median(head):>10.3f}s {min(head):>8.3f}s '
              f'{statistics.median(head) / statistics.median(base):>9.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
