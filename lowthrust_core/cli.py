"""
Command line of lowthrust_core: `python -m lowthrust_core COMMAND ...`.

Commands (argparse subcommands; each is one `add_*_command(subparsers)` function in
`COMMANDS` that sets `handler` on its parser, so `load`, `plot` or `sweep` are added the
same way):

    solve FILE.yaml [--set key.path=value ...] [--json] [--quiet]
    sweep FILE.yaml --revolutions|--thrust-n|--isp-s START:STOP:STEP [--set ...] [--out DIR]
          [--workers N] [--chains M] [--retry-failed] [--quiet]

`solve` reads a transfer specification (the YAML schema of `spec`), applies the overrides,
solves it and prints the summary: with `--json` exactly one JSON object on stdout (the keys
of `Solution.summary()`, non-finite numbers as null), otherwise a readable table, with one
progress line per continuation step on stderr (tau, residual, elapsed time).

`sweep` solves a family by natural-parameter continuation (see `sweep`) and writes, in
`--out DIR` (default the current folder), a CSV, a JSON-lines file of costates and a PNG;
stdout lists the counts and the files, stderr shows a progress bar. A re-run resumes.

Exit status: 0 converged (every member, for sweep); 1 solved but not converged (the reason
on stderr); 2 invalid specification or usage (the field named on stderr); 3 the solver failed
(the reason on stderr); 130 interrupted (Ctrl-C cancels the running solve).
"""

import argparse
import json
import math
import signal
import sys
import time

from . import solver, spec as spec_module

EXIT_CONVERGED = 0
EXIT_NOT_CONVERGED = 1
EXIT_INVALID = 2
EXIT_FAILED = 3
EXIT_INTERRUPTED = 130

SUMMARY_ROWS = (
    ('name', 'name', '{}'),
    ('problem', 'problem', '{}'),
    ('converged', 'converged', '{}'),
    ('status', 'status', '{}'),
    ('message', 'message', '{}'),
    ('max_residual', 'max residual [canonical]', '{:.3e}'),
    ('revolutions', 'revolutions', '{:g}'),
    ('time_of_flight_days', 'time of flight [days]', '{:.6f}'),
    ('energy_cost_m2_s3', 'energy cost J1 [m^2/s^3]', '{:.9g}'),
    ('max_acceleration_m_s2', 'max acceleration [m/s^2]', '{:.6e}'),
    ('final_mass_kg', 'final mass [kg]', '{:.4f}'),
    ('propellant_kg', 'propellant [kg]', '{:.4f}'),
    ('continuation_steps', 'continuation steps', '{}'),
    ('propagations', 'propagations', '{}'),
    ('compile_time_s', 'compile time [s]', '{:.2f}'),
    ('wall_time_s', 'wall time [s]', '{:.2f}'),
)
"""Rows of the human-readable summary: (summary key, label, format)."""


def json_safe(value):
    """Return value with non-finite floats replaced by None, recursively (strict JSON)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: json_safe(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(item) for item in value]
    return value


def format_summary(summary):
    """Render a summary dict as aligned 'label: value' lines (None shown as 'n/a')."""
    width = max(len(label) for _, label, _ in SUMMARY_ROWS)
    lines = []
    for key, label, form in SUMMARY_ROWS:
        if key not in summary:
            continue
        value = summary[key]
        text = 'n/a' if value is None else form.format(value)
        lines.append(f'{label:<{width}}  {text}')
    for stage in summary.get('stages') or ():
        lines.append(f'{"stage " + str(stage.get("stage")):<{width}}  '
                     f'{stage.get("status")}, tau {stage.get("tau")}, '
                     f'{stage.get("steps")} steps, {stage.get("propagations")} propagations')
    return '\n'.join(lines)


class ProgressPrinter:
    """Continuation progress hook: one line per accepted step on a stream."""

    def __init__(self, stream, started):
        self.stream = stream
        self.started = started

    def __call__(self, tau, residual, step, stage=None):
        elapsed = time.perf_counter() - self.started
        label = '' if stage is None else f'{stage}  '
        print(f'{label}step {step:3d}  tau {tau:.6f}  residual {residual:.3e}  '
              f'elapsed {elapsed:7.2f} s', file=self.stream, flush=True)


class InterruptFlag:
    """SIGINT handler that asks the running solve to stop (a second Ctrl-C kills)."""

    def __init__(self):
        self.raised = False
        self.previous = None

    def __enter__(self):
        self.previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc):
        signal.signal(signal.SIGINT, self.previous)
        return False

    def _handle(self, signum, frame):
        if self.raised:
            raise KeyboardInterrupt()
        self.raised = True

    def __call__(self):
        return self.raised


def one_line(text):
    """Collapse a message to one line for stderr."""
    return ' '.join(str(text).split())


def run_solve(args, stdout, stderr):
    """Handle `solve`: load, solve, print; return the exit status."""
    try:
        spec = spec_module.load(args.file, args.overrides)
    except spec_module.SpecError as error:
        field = error.field or args.file
        print(f'error: invalid specification: {field}: {one_line(error.reason)}', file=stderr)
        return EXIT_INVALID
    except OSError as error:
        print(f'error: cannot read {args.file}: {one_line(error.strerror or error)}',
              file=stderr)
        return EXIT_INVALID
    started = time.perf_counter()
    progress = None if args.json or args.quiet else ProgressPrinter(stderr, started)
    try:
        with InterruptFlag() as interrupted:
            solution = solver.solve(spec, progress=progress, cancel=interrupted)
            summary = json_safe(solution.summary())
    except KeyboardInterrupt:
        print('error: interrupted', file=stderr)
        return EXIT_INTERRUPTED
    except Exception as error:  # noqa: B902 - any solver failure becomes a one-line reason
        print(f'error: solver failed: {type(error).__name__}: {one_line(error)}', file=stderr)
        return EXIT_FAILED
    if args.json:
        print(json.dumps(summary, allow_nan=False), file=stdout)
    else:
        print(format_summary(summary), file=stdout)
    if summary['converged']:
        return EXIT_CONVERGED
    if interrupted.raised:
        print(f'error: interrupted: {one_line(solution.message)}', file=stderr)
        return EXIT_INTERRUPTED
    print(f'error: not converged ({solution.status}): {one_line(solution.message)}',
          file=stderr)
    return EXIT_NOT_CONVERGED


def add_solve_command(subparsers):
    """Register the `solve` command."""
    parser = subparsers.add_parser(
        'solve', help='solve a transfer specification (YAML) and print its summary',
        description='Solve the transfer of a YAML specification and print its summary.')
    parser.add_argument('file', metavar='FILE.yaml', help='transfer specification')
    parser.add_argument('--set', dest='overrides', action='append', default=[],
                        metavar='key.path=value',
                        help='override one key of the specification, e.g. '
                             'revolutions=50 or solver.integrator_tolerance=1e-12 '
                             '(the value is read as YAML); repeatable')
    parser.add_argument('--json', action='store_true',
                        help='print exactly one JSON object on stdout (no progress lines)')
    parser.add_argument('--quiet', action='store_true',
                        help='no progress lines on stderr')
    parser.set_defaults(handler=run_solve)


def run_sweep(args, stdout, stderr):
    """Handle `sweep`: solve a family along one parameter; return the exit status."""
    from . import sweep
    parameter, text = next((name, getattr(args, name)) for name in sweep.PARAMETERS
                           if getattr(args, name) is not None)
    try:
        spec = spec_module.load(args.file, args.overrides)
        values = sweep.parse_range(text)
        for value in values:
            spec_module.parse(sweep.member_dict(spec.as_dict(), sweep.PARAMETERS[parameter][0],
                                                value))
    except spec_module.SpecError as error:
        field = error.field or args.file
        print(f'error: invalid specification: {field}: {one_line(error.reason)}', file=stderr)
        return EXIT_INVALID
    except sweep.SweepError as error:
        print(f'error: --{parameter.replace("_", "-")}: {one_line(error)}', file=stderr)
        return EXIT_INVALID
    except OSError as error:
        print(f'error: cannot read {args.file}: {one_line(error.strerror or error)}',
              file=stderr)
        return EXIT_INVALID
    if args.workers < 1 or (args.chains is not None and args.chains < 1) \
            or args.max_halvings < 0:
        print('error: --workers and --chains must be at least 1, --max-halvings at least 0',
              file=stderr)
        return EXIT_INVALID
    try:
        result = sweep.run_sweep(spec, parameter, values, out_dir=args.out,
                                 workers=args.workers, chains=args.chains,
                                 progress=not args.quiet, retry_failed=args.retry_failed,
                                 max_halvings=args.max_halvings,
                                 cold_restart=not args.no_cold_restart, plot=not args.no_plot,
                                 stream=stderr)
    except sweep.SweepError as error:
        print(f'error: {one_line(error)}', file=stderr)
        return EXIT_INVALID
    converged = sum(1 for row in result.rows if row['converged'])
    print(f'{len(values)} members: {converged} converged, {len(result.failed)} failed, '
          f'{len(values) - len(result.rows)} not solved; {result.solved} solved in this run '
          f'in {result.wall_time_s:.1f} s', file=stdout)
    for path in (result.csv_path, result.costates_path, result.plot_path):
        if path is not None and path.exists():
            print(path, file=stdout)
    for row in result.failed:
        print(f'error: {parameter} {row[parameter]:g} not converged ({row["status"]}): '
              f'{one_line(row["message"])}', file=stderr)
    if result.interrupted:
        print('error: interrupted; re-run the same command to resume', file=stderr)
        return EXIT_INTERRUPTED
    if result.error is not None:
        print(f'error: executor failed: {one_line(result.error)}; re-run to resume',
              file=stderr)
        return EXIT_FAILED
    return EXIT_CONVERGED if result.converged else EXIT_NOT_CONVERGED


def add_sweep_command(subparsers):
    """Register the `sweep` command."""
    parser = subparsers.add_parser(
        'sweep', help='solve a family of transfers along revolutions, thrust or Isp',
        description='Solve a family of transfers by natural-parameter continuation (each '
                    'converged member warm-starts the next; the step is halved when one '
                    'fails) and write a CSV, the costates (JSON lines) and a plot. A re-run '
                    'with the same output resumes.')
    parser.add_argument('file', metavar='FILE.yaml', help='transfer specification')
    swept = parser.add_mutually_exclusive_group(required=True)
    for name, flag, what in (('revolutions', '--revolutions', 'revolutions'),
                             ('thrust_n', '--thrust-n', 'spacecraft.thrust_n [N]'),
                             ('isp_s', '--isp-s', 'spacecraft.isp_s [s]')):
        swept.add_argument(flag, dest=name, metavar='START:STOP:STEP',
                           help=f'sweep {what}; STOP included when on the grid; or V1,V2,...')
    parser.add_argument('--set', dest='overrides', action='append', default=[],
                        metavar='key.path=value',
                        help='override one key of the specification (as for solve)')
    parser.add_argument('--out', default='.', metavar='DIR',
                        help='output folder (default: the current folder)')
    parser.add_argument('--workers', type=int, default=1, metavar='N',
                        help='processes solving chains side by side (default 1: this '
                             'process)')
    parser.add_argument('--chains', type=int, default=None, metavar='M',
                        help='contiguous chains the family is split into (default: N)')
    parser.add_argument('--max-halvings', type=int, default=4, metavar='H',
                        help='times the step to a failing member is halved (default 4)')
    parser.add_argument('--no-cold-restart', action='store_true',
                        help='do not solve cold a member that halving does not reach')
    parser.add_argument('--retry-failed', action='store_true',
                        help='on resume, solve again the members recorded as failed')
    parser.add_argument('--no-plot', action='store_true', help='do not write the PNG')
    parser.add_argument('--quiet', action='store_true', help='no progress bar on stderr')
    parser.set_defaults(handler=run_sweep)


COMMANDS = [add_solve_command, add_sweep_command]
"""Functions that each register one subcommand; append new ones here."""


def build_parser():
    """Return the argument parser with every command of COMMANDS."""
    parser = argparse.ArgumentParser(
        prog='python -m lowthrust_core',
        description='Optimal many-revolution low-thrust transfers (Petukhov 2019).')
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)
    for add_command in COMMANDS:
        add_command(subparsers)
    return parser


def main(argv=None, stdout=None, stderr=None):
    """Run the command line with argv (default sys.argv[1:]); return the exit status."""
    stdout = sys.stdout if stdout is None else stdout
    stderr = sys.stderr if stderr is None else stderr
    args = build_parser().parse_args(argv)
    return args.handler(args, stdout, stderr)
