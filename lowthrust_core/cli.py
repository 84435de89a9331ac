"""
Command line of lowthrust_core: `lowthrust COMMAND ...` (`python -m lowthrust_core COMMAND ...`).

`lowthrust` is scripts/lowthrust, which scripts/setup.sh installs as .venv/bin/lowthrust: it
runs the lowthrust_core of the checkout that holds that .venv, from any folder.

Commands (argparse subcommands; each is one `add_*_command(subparsers)` function in
`COMMANDS` that sets `handler` on its parser, so `load`, `plot` or `sweep` are added the
same way):

    solve FILE.yaml [--set key.path=value ...] [--json] [--quiet]
          [--save DIR [--plots] [--epoch ISO]] [--warm-start DIR]
    load DIR [--json] [--certify] [--export [--epoch ISO]]
    plot DIR
    sweep FILE.yaml --revolutions|--thrust-n|--isp-s|--time-of-flight-days START:STOP:STEP
          [--set ...] [--out DIR] [--workers N] [--chains M] [--certify all|final|V1,...]
          [--retry-failed] [--quiet]

`solve` reads a transfer specification (the YAML schema of `spec`), applies the overrides,
solves it and prints the summary: with `--json` exactly one JSON object on stdout (the keys
of `Solution.summary()`, non-finite numbers as null), otherwise a readable table, with one
progress line per continuation step on stderr (tau, residual, elapsed time).

`sweep` solves a family by natural-parameter continuation (see `sweep`) and writes, in
`--out DIR` (default the current folder), a CSV, a JSON-lines file of costates and a PNG
(`plots.plot_sweep`); stdout lists the counts and the files, stderr shows a progress bar
(`progress_bar`). A re-run resumes. docs/sweeps.md is the reference.

Exit status: 0 converged (every member, for sweep); 1 solved but not converged (the reason
on stderr); 2 invalid specification or usage (the field named on stderr); 3 the solver failed
(the reason on stderr); 130 interrupted (Ctrl-C cancels the running solve); 141 the reader
of stdout closed it (a pipe into `head`), quietly.

Solution files (`storage`): `solve --save DIR` also writes the files of
`file_names.SOLUTION_FILES` (summary.json, profile.csv, spec.yaml, costates.json,
switching.csv for fuel-optimal, and the CCSDS OEM and OCM in KVN and XML, `ccsds`, departure
at `--epoch`, TT, default J2000.0) into DIR, replacing DIR whole (crash-safe, see `atomic`),
and with `--plots` the figures of `plots`; `solve --warm-start DIR` starts from the
costates saved in DIR.
`load DIR` prints the saved summary (`--json`: summary.json on one line; `--certify`: also
flies the control of profile.csv to the target; `--export`: writes the CCSDS messages
into DIR again, for example at another `--epoch`); `plot DIR` writes the PNG figures into DIR.
Both exit 0, or 2 when DIR is not a readable solution directory (3 when it cannot be written).

Help texts are built from the tables of the code (`sweep_files.PARAMETERS`,
`file_names.SOLUTION_FILES`). The modules that solve, read files or draw are imported by the
commands that use them, not with this module: `lowthrust --help` imports no numpy.
"""

import argparse
import atexit
import gc
import json
import math
import os
import signal
import sys
import time

from . import ccsds, file_names, progress_bar
from .sweep_files import PARAMETERS as SWEEP_PARAMETERS

EXIT_CONVERGED = 0
EXIT_NOT_CONVERGED = 1
EXIT_INVALID = 2
EXIT_FAILED = 3
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141
"""The reader of stdout went away (a pipe into `head`): 128 + SIGPIPE, as a shell reports."""

SUMMARY_ROWS = (
    ('name', 'name', '{}'),
    ('problem', 'problem', '{}'),
    ('converged', 'converged', '{}'),
    ('status', 'status', '{}'),
    ('message', 'message', '{}'),
    ('max_residual', 'max residual [canonical]', '{:.3e}'),
    ('revolutions', 'revolutions flown', '{:.6g}'),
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


def format_summary(summary, spec=None):
    """
    Render a summary dict as aligned 'label: value' lines (None shown as 'n/a').

    The rows of SUMMARY_ROWS, then those of `outcome_rows` (`spec`, the TransferSpec solved,
    gives the guess of a free range).
    """
    width = max(len(label) for _, label, _ in SUMMARY_ROWS)
    lines = []
    for key, label, form in SUMMARY_ROWS:
        if key not in summary:
            continue
        value = summary[key]
        text = 'n/a' if value is None else form.format(value)
        if key == 'time_of_flight_days' and summary.get('time_of_flight_fixed'):
            text += ' (fixed)'
        lines.append(f'{label:<{width}}  {text}')
    lines.extend(f'{label:<{width}}  {text}' for label, text in outcome_rows(summary, spec))
    reached = summary.get('reached')
    if not summary.get('converged') and reached:  # where a failed solve stopped
        lines.append(f'{"reached":<{width}}  {reached.get("stage")}, step '
                     f'{reached.get("step")}, tau {reached.get("tau")}')
    for stage in summary.get('stages') or ():
        lines.append(f'{"stage " + str(stage.get("stage")):<{width}}  '
                     f'{stage.get("status")}, tau {stage.get("tau")}, '
                     f'{stage.get("steps")} steps, {stage.get("propagations")} propagations')
    return '\n'.join(lines)


def certificate_text(summary):
    """
    Return the certificate's row: the largest terminal element error and its verdict.

    `certificate 2.1e-08 (passes 1e-06)`, the threshold `certificate.PASS_TOLERANCE` as the
    summary states it, then the arrival longitude error; why there is none otherwise.
    """
    found = summary.get('certificate')
    if not found:
        return ('none: solve certifies converged constant-thrust solutions'
                if summary.get('converged') else 'none: not converged')
    if 'passes' in found:
        verdict = f'{"passes" if found["passes"] else "fails"} {found["tolerance"]:g}'
    else:  # a summary saved before the certificate had a verdict
        verdict = 'no verdict recorded'
    return (f'{found["max_element_error"]:.1e} ({verdict}), '
            f'longitude error {found["longitude_error_rad"]:.1e} rad')


def search_text(search):
    """Return the revolution search's row: troughs located (and passed over), best, range."""
    if 'minima' not in search:  # another record of the search: its plain values as they are
        return ', '.join(f'{key} {value}' for key, value in search.items()
                         if isinstance(value, (int, float, str)))
    minima = search['minima'] or []
    cost_key = 'final_mass_kg' if any('final_mass_kg' in m for m in minima) \
        else 'energy_cost_m2_s3'
    unit = 'kg' if cost_key == 'final_mass_kg' else 'm^2/s^3'
    text = f'{len(minima)} trough{"" if len(minima) == 1 else "s"} met'
    if search.get('skipped_troughs'):
        text += f' (+{search["skipped_troughs"]} provably higher)'
    if minima:
        pick = max if cost_key == 'final_mass_kg' else min
        best = pick(minima, key=lambda m: m.get(cost_key, math.nan))
        text += f', best {best["revolutions"]:.6g} rev ({best.get(cost_key, math.nan):.9g} {unit})'
    walked = search.get('walked_revolutions')
    if walked:
        text += f'; walked {min(walked):.6g} to {max(walked):.6g} rev'
    return text


def outcome_rows(summary, spec=None):
    """
    Return the (label, text) rows that say how the solve went beyond the numbers.

    The guess of a free range (from `spec`), the thrust arcs (constant thrust), the
    certificate with its verdict and the revolution search's outcome
    (`summary['revolution_search']`, labelled with the problem it searched when that is a
    step of the solve, such as the fastest transfer of a solve stopped after its search).
    """
    rows = []
    if spec is not None and spec.angular_range == 'free':
        guess = getattr(spec, 'revolutions', None)
        rows.append(('revolutions guessed', 'none' if guess is None else f'{guess:g} '
                     '(free range: the solver chose the range flown)'))
    if 'thrust_arc_count' in summary:
        rows.append(('thrust arcs', f'{summary["thrust_arc_count"]}'))
    if spec is None or spec.problem != 'power_limited' or summary.get('certificate'):
        rows.append(('certificate', certificate_text(summary)))
    search = summary.get('revolution_search')
    if isinstance(search, dict):
        searched = search.get('problem', summary.get('problem'))
        rows.append(('revolution search' if searched == summary.get('problem')
                     else f'revolution search ({searched})', search_text(search)))
    return rows


class ProgressPrinter:
    """
    Continuation progress hook: one line per accepted step on a stream.

    On a terminal at most one line every INTERVAL_S (the search over revolutions makes
    hundreds of steps). The detail of a globalisation (`solver.solve`, `progress`) is printed
    after the step: the revolutions tried, the cost there, the best so far; the flight time
    of a continuation in time.
    """

    INTERVAL_S = 1.0
    """Shortest time between two lines on a terminal [s]."""
    COSTS = {'final_mass_kg': ('final mass', 'kg', '{:.4f}'),
             'energy_cost_m2_s3': ('J1', 'm^2/s^3', '{:.6g}')}
    """cost_name of the detail -> (label, unit, format)."""

    def __init__(self, stream, started):
        self.stream = stream
        self.started = started
        isatty = getattr(stream, 'isatty', None)
        self.throttled = bool(isatty and isatty())
        self.last = None

    def __call__(self, tau, residual, step, stage=None, propagations=None, detail=None):
        now = time.perf_counter()
        if self.throttled and self.last is not None and now - self.last < self.INTERVAL_S:
            return
        self.last = now
        label = '' if stage is None else f'{stage}  '
        print(f'{label}step {step:3d}  tau {tau:.6f}  residual {residual:.3e}'
              f'{self.detail_text(detail or {})}  elapsed {now - self.started:7.2f} s',
              file=self.stream, flush=True)

    @classmethod
    def detail_text(cls, detail):
        """Return the printed part of a progress detail ('' without one)."""
        def known(key):
            value = detail.get(key)
            return value is not None and value == value  # not None, not NaN
        name, unit, form = cls.COSTS.get(detail.get('cost_name'), ('cost', '', '{:.6g}'))

        def value(key):
            return ' '.join((form.format(detail[key]), unit)).rstrip()
        text = ''
        if known('revolutions'):
            text += f'  rev {detail["revolutions"]:.4f}'
        if known('cost'):
            text += f'  {name} {value("cost")}'
        if known('best_cost') and known('best_revolutions'):
            text += f'  best {value("best_cost")} at {detail["best_revolutions"]:.4f} rev'
        if known('time_of_flight_days'):
            text += f'  time of flight {detail["time_of_flight_days"]:.4f} d'
        return text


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


MAX_REASON_CHARS = 400
"""Longest reason printed on stderr (a huge value in a request is cut, the field is kept)."""


def one_line(text):
    """Collapse a message to one line for stderr, at most MAX_REASON_CHARS characters."""
    text = ' '.join(str(text).split())
    return text if len(text) <= MAX_REASON_CHARS else text[:MAX_REASON_CHARS] + ' ...'


def report_invalid(error, path, stderr):
    """Print a SpecError as one line naming its field (or the file); return EXIT_INVALID."""
    field = ''.join(character if character.isprintable() else repr(character)[1:-1]
                    for character in error.field or str(path))  # a key with a line break
    print(f'error: invalid specification: {one_line(field)}: {one_line(error.reason)}',
          file=stderr)
    return EXIT_INVALID


def run_solve(args, stdout, stderr):
    """Handle `solve`: load, solve, print; return the exit status."""
    from . import solver, spec as spec_module, storage
    try:
        spec = spec_module.load(args.file, args.overrides)
    except spec_module.SpecError as error:
        return report_invalid(error, args.file, stderr)
    except OSError as error:
        print(f'error: cannot read {args.file}: {one_line(error.strerror or error)}',
              file=stderr)
        return EXIT_INVALID
    warm = resume = None
    if (args.plots or args.epoch is not None) and args.save is None:
        print('error: --plots and --epoch need --save DIR', file=stderr)
        return EXIT_INVALID
    epoch = read_epoch(args, stderr)
    if epoch is None:
        return EXIT_INVALID
    if args.warm_start is not None:
        try:
            saved = storage.load(args.warm_start)
            warm, resume = saved.warm_start(spec), saved.resume(spec)
        except (OSError, storage.SolutionFileError) as error:
            print(f'error: cannot warm-start from {args.warm_start}: {one_line(error)}',
                  file=stderr)
            return EXIT_INVALID
    started = time.perf_counter()
    progress = None if args.json or args.quiet else ProgressPrinter(stderr, started)
    try:
        with InterruptFlag() as interrupted:
            solution = solver.solve(spec, progress=progress, cancel=interrupted,
                                    initial_costates=warm, resume=resume)
            summary = storage.json_ready(solution.summary())
    except KeyboardInterrupt:
        print('error: interrupted', file=stderr)
        return EXIT_INTERRUPTED
    except Exception as error:  # noqa: B902 - any solver failure becomes a one-line reason
        print(f'error: solver failed: {type(error).__name__}: {one_line(error)}', file=stderr)
        return EXIT_FAILED
    if args.json:
        print(json.dumps(summary, allow_nan=False), file=stdout)
    else:
        print(format_summary(summary, spec), file=stdout)
    if args.save is not None:
        failed = save_solution(solution, summary, args, epoch, stdout, stderr)
        if failed is not None:
            return failed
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
    width = max(len(name) for name, _ in file_names.SOLUTION_FILES)
    parser = subparsers.add_parser(
        'solve', help='solve a transfer specification (YAML) and print its summary',
        description='Solve the transfer of a YAML specification and print its summary.',
        epilog='files of --save DIR:\n' + '\n'.join(
            f'  {name:<{width}}  {what}' for name, what in file_names.SOLUTION_FILES),
        formatter_class=argparse.RawDescriptionHelpFormatter)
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
    parser.add_argument('--save', metavar='DIR', default=None,
                        help='write the solution files into DIR (DIR is replaced whole): '
                             + ', '.join(name for name, _ in file_names.SOLUTION_FILES))
    parser.add_argument('--plots', action='store_true',
                        help='with --save: also write the PNG figures into DIR')
    add_epoch_option(parser, 'with --save: ')
    parser.add_argument('--warm-start', metavar='DIR', default=None,
                        help='start from the costates of the solution saved in DIR')
    parser.set_defaults(handler=run_solve)


def run_sweep(args, stdout, stderr):
    """Handle `sweep`: solve a family along one parameter; return the exit status."""
    from . import spec as spec_module, sweep
    parameter, text = next((name, getattr(args, name)) for name in SWEEP_PARAMETERS
                           if getattr(args, name) is not None)
    try:
        values = sweep.parse_range(text)
        # The base carries the first member's value: a spec may need the swept key (a free
        # range and a free longitude are valid only with a fixed flight time).
        first = f'{SWEEP_PARAMETERS[parameter][0]}={values[0]!r}'
        spec = spec_module.load(args.file, list(args.overrides) + [first])
        for value in values:
            spec_module.parse(sweep.member_dict(spec.as_dict(), SWEEP_PARAMETERS[parameter][0],
                                                value))
    except spec_module.SpecError as error:
        return report_invalid(error, args.file, stderr)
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
    certify = None
    if args.certify != 'all':
        try:
            certify = [] if args.certify == 'final' else sweep.parse_range(args.certify)
        except sweep.SweepError as error:
            print(f'error: --certify: write all, final or V1,V2,...: {one_line(error)}',
                  file=stderr)
            return EXIT_INVALID
    bar = None if args.quiet else progress_bar.ProgressBar(stderr, parameter)
    try:
        result = sweep.run_sweep(spec, parameter, values, out_dir=args.out,
                                 workers=args.workers, chains=args.chains, progress=bar,
                                 retry_failed=args.retry_failed,
                                 max_halvings=args.max_halvings,
                                 cold_restart=not args.no_cold_restart, certify=certify)
        plot_path = None
        if not args.no_plot and result.rows:
            from . import plots  # matplotlib is imported only when figures are drawn
            plot_path = plots.plot_sweep(result.csv_path, family_digest=result.family_hash,
                                         title=f'{spec.name} ({spec.problem})',
                                         fastest=result.fastest)
    except sweep.SweepError as error:
        print(f'error: {one_line(error)}', file=stderr)
        return EXIT_INVALID
    except OSError as error:
        print(f'error: cannot write in {args.out}: {one_line(error)}', file=stderr)
        return EXIT_FAILED
    finally:
        if bar is not None:
            bar.close()
    converged = sum(1 for row in result.rows if row['converged'])
    print(f'{len(values)} members: {converged} converged, {len(result.failed)} failed, '
          f'{len(values) - len(result.rows)} not solved; {result.solved} solved in this run '
          f'in {result.wall_time_s:.1f} s', file=stdout)
    for path in (result.csv_path, result.costates_path, plot_path):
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
    labels = [label for _, label in SWEEP_PARAMETERS.values()]
    parser = subparsers.add_parser(
        'sweep', help='solve a family of transfers along ' + ', '.join(labels[:-1])
        + ' or ' + labels[-1],
        description='Solve a family of transfers by natural-parameter continuation (each '
                    'converged member warm-starts the next; the step is halved when one '
                    'fails) and write a CSV, the costates (JSON lines) and a plot. A re-run '
                    'with the same output resumes.')
    parser.add_argument('file', metavar='FILE.yaml', help='transfer specification')
    swept = parser.add_mutually_exclusive_group(required=True)
    for name, (key, label) in SWEEP_PARAMETERS.items():
        swept.add_argument('--' + name.replace('_', '-'), dest=name, metavar='START:STOP:STEP',
                           help=f'sweep {key}, the {label}; STOP included when on the grid; '
                                'or V1,V2,...')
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
    parser.add_argument('--certify', default='all', metavar='WHICH',
                        help='members whose constant-thrust solution is certified (flown '
                             'again in Cartesian coordinates): all (default), final (the '
                             'last member only) or V1,V2,... (these and the last)')
    parser.add_argument('--retry-failed', action='store_true',
                        help='on resume, solve again the members recorded as failed')
    parser.add_argument('--no-plot', action='store_true', help='do not write the PNG')
    parser.add_argument('--quiet', action='store_true', help='no progress bar on stderr')
    parser.set_defaults(handler=run_sweep)


def add_epoch_option(parser, prefix):
    """Add --epoch, the departure epoch of the CCSDS messages."""
    parser.add_argument('--epoch', metavar='ISO', default=None,
                        help=f'{prefix}departure epoch of the CCSDS messages, '
                             'YYYY-MM-DDTHH:MM:SS[.ffffff] in TT (default '
                             f'{ccsds.format_epoch(ccsds.DEFAULT_EPOCH)}, J2000.0)')


def read_epoch(args, stderr):
    """Return the datetime of --epoch (the default without it); None (reason on stderr)."""
    if args.epoch is None:
        return ccsds.DEFAULT_EPOCH
    try:
        return ccsds.parse_epoch(args.epoch)
    except ccsds.EpochError as error:
        print(f'error: --epoch: {one_line(error)}', file=stderr)
        return None


def save_solution(solution, summary, args, epoch, stdout, stderr):
    """Write the files (and figures) of `solve --save`; return EXIT_FAILED if that fails."""
    from . import storage
    if args.plots:
        from . import plots  # matplotlib is imported only when figures are drawn
    try:
        directory = storage.save(solution, args.save, summary=summary, epoch=epoch)
        if args.plots:
            plots.plot_saved(storage.load(directory))
    except (OSError, storage.SolutionFileError) as error:
        print(f'error: cannot write {args.save}: {one_line(error)}', file=stderr)
        return EXIT_FAILED
    except Exception as error:  # noqa: B902 - a failed sampling becomes a one-line reason
        print(f'error: cannot sample the solution for {args.save}: {type(error).__name__}: '
              f'{one_line(error)}', file=stderr)
        return EXIT_FAILED
    if not args.json:
        names = sorted(path.name for path in directory.iterdir() if not path.name.startswith('.'))
        print(f'solution files in {directory}: {", ".join(names)}', file=stdout)
    return None


def _load_saved(directory, stderr):
    """Read a solution directory for `load` and `plot`; None (and a reason on stderr) if not."""
    from . import storage
    try:
        return storage.load(directory)
    except (OSError, storage.SolutionFileError) as error:
        print(f'error: cannot read solution directory {directory}: {one_line(error)}',
              file=stderr)
        return None


def run_load(args, stdout, stderr):
    """Handle `load`: read a solution directory and print its summary; return the exit status."""
    from . import replay, storage
    if args.epoch is not None and not args.export:
        print('error: --epoch needs --export', file=stderr)
        return EXIT_INVALID
    epoch = read_epoch(args, stderr)
    saved = None if epoch is None else _load_saved(args.directory, stderr)
    if saved is None:
        return EXIT_INVALID
    if args.export:
        try:
            exported = storage.export_messages(saved, epoch)
        except OSError as error:
            print(f'error: cannot write into {args.directory}: {one_line(error)}',
                  file=stderr)
            return EXIT_FAILED
        if not args.json:
            print('CCSDS messages: ' + ', '.join(str(path) for path in exported), file=stdout)
    summary = dict(saved.summary)
    flown = None
    if args.certify:
        flown = replay.certify_profile(saved).as_dict()
    if args.json:
        if flown is not None:
            summary['profile_certificate'] = flown
        print(json.dumps(storage.json_ready(summary), allow_nan=False), file=stdout)
        return EXIT_CONVERGED
    print(format_summary(summary, saved.spec), file=stdout)
    profile = saved.profile
    width = max(len(label) for _, label, _ in SUMMARY_ROWS)
    rows = [('directory', str(saved.directory)),
            ('profile samples', f'{len(profile)} ({len(profile.columns)} columns, '
                                f'{profile.revolutions[-1]:g} revolutions)'),
            ('costates', ' '.join(f'{c:.12g}' for c in saved.costates))]
    if flown is not None:
        rows.append(('profile.csv flown',
                     f'max element error {flown["max_element_error"]:.3e}, longitude error '
                     f'{flown["longitude_error_rad"]:.3e} rad'))
    for label, text in rows:
        print(f'{label:<{width}}  {text}', file=stdout)
    return EXIT_CONVERGED


def run_plot(args, stdout, stderr):
    """Handle `plot`: write the PNG figures of a solution directory; return the exit status."""
    from . import plots  # matplotlib is imported only when figures are drawn
    saved = _load_saved(args.directory, stderr)
    if saved is None:
        return EXIT_INVALID
    try:
        written = plots.plot_saved(saved)
    except OSError as error:
        print(f'error: cannot write figures into {args.directory}: {one_line(error)}',
              file=stderr)
        return EXIT_FAILED
    for path in written:
        print(path, file=stdout)
    return EXIT_CONVERGED


def add_load_command(subparsers):
    """Register the `load` command."""
    parser = subparsers.add_parser(
        'load', help='print the summary of a saved solution directory',
        description='Read a solution directory written by solve --save and print its summary.')
    parser.add_argument('directory', metavar='DIR', help='solution directory')
    parser.add_argument('--json', action='store_true',
                        help='print summary.json as exactly one JSON object on stdout')
    parser.add_argument('--certify', action='store_true',
                        help='fly the control of profile.csv to the target and report the '
                             'terminal errors')
    parser.add_argument('--export', action='store_true',
                        help='write the CCSDS messages into DIR again: ' + ', '.join(
                            name for name, _, _ in file_names.CCSDS_FILES))
    add_epoch_option(parser, 'with --export: ')
    parser.set_defaults(handler=run_load)


def add_plot_command(subparsers):
    """Register the `plot` command."""
    parser = subparsers.add_parser(
        'plot', help='write the PNG figures of a saved solution directory',
        description='Draw the figures of a solution directory (control, apsides, eccentricity '
                    'and inclination, switching function, projections) as PNGs into it.')
    parser.add_argument('directory', metavar='DIR', help='solution directory')
    parser.set_defaults(handler=run_plot)


COMMANDS = [add_solve_command, add_sweep_command, add_load_command, add_plot_command]
"""Functions that each register one subcommand; append new ones here."""


def build_parser(prog='python -m lowthrust_core'):
    """Return the argument parser with every command of COMMANDS (`prog` names it in usage)."""
    parser = argparse.ArgumentParser(
        prog=prog,
        description='Optimal many-revolution low-thrust transfers (Petukhov 2019).')
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)
    for add_command in COMMANDS:
        add_command(subparsers)
    return parser


def main(argv=None, stdout=None, stderr=None, prog='python -m lowthrust_core'):
    """
    Run the command line with argv (default sys.argv[1:]); return the exit status.

    `prog` is the command's name in usage messages: scripts/lowthrust, installed as
    .venv/bin/lowthrust by scripts/setup.sh, calls main(prog='lowthrust').
    """
    stdout = sys.stdout if stdout is None else stdout
    stderr = sys.stderr if stderr is None else stderr
    # The interpreter's exit collects the garbage of the whole heap, the solver's libraries
    # included (heyoka loads sympy when it is installed): 3.4 s after a solve at load 12,
    # 0.8 s with the heap frozen first (docs/benchmarks.md, start-up). Nothing of lowthrust
    # needs a finaliser to run then (files are written atomically and closed).
    atexit.unregister(gc.freeze)
    atexit.register(gc.freeze)
    args = build_parser(prog).parse_args(argv)
    try:
        return args.handler(args, stdout, stderr)
    except BrokenPipeError:
        # Nothing more can be said on stdout; point it at /dev/null so that the flush at
        # exit does not raise again (Python docs, signal module: "Note on SIGPIPE").
        if stdout is sys.stdout:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
