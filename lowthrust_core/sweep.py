"""
Trade studies: a family of transfers along one parameter, by natural-parameter continuation.

A sweep solves the members of a family (one specification, one swept key: `revolutions`,
`spacecraft.thrust_n` or `spacecraft.isp_s`) in order along the parameter; each converged
member's costates warm-start its neighbour (`solver.solve(..., initial_costates=...)`).

Step halving: when a member fails from its neighbour's costates, the step between the last
converged point and the member is halved (an intermediate point, solved from the same
costates, then the member again from the intermediate's), at most `max_halvings` times. The
intermediate points are internal: only the requested members are recorded (the row counts
them in `intermediate_members`), so the CSV is exactly the requested grid whatever the
history. A member still out of reach is solved cold (`cold_restart`); if that fails too, it
is recorded as failed and the chain carries on from the last converged point it reached.

Parallel: the family is split into contiguous chains (one per worker by default), each
starting cold (or from the nearest member already recorded) and warm inside. Every task
given to the `concurrent.futures.Executor` is one member: `solve_member(task)`, a picklable
module-level function of plain data returning plain data, so any Executor works (a process
pool, or a Dask distributed client's `get_executor()`). The caller alone writes the files.

Output, in `out_dir`, stem `<name>_sweep_<parameter>`: `.csv`, one row per member written as
it finishes (columns `CSV_COLUMNS`), `.jsonl`, one JSON object per member with its costates
(so resumed chains warm-start), and `.png`, final mass and flight time against the
parameter. A re-run with the same output resumes: members recorded with the same
specification (`spec_hash`, which ignores only `name`) are skipped, failed ones too unless
`retry_failed`. At the end the CSV is rewritten sorted, one row per member.
"""

import concurrent.futures
import copy
import csv
import dataclasses
import hashlib
import json
import math
import multiprocessing
import os
import pathlib
import sys
import threading
import time

from . import atomic, solver, spec as spec_module

PARAMETERS = {
    'revolutions': ('revolutions', 'revolutions'),
    'thrust_n': ('spacecraft.thrust_n', 'thrust [N]'),
    'isp_s': ('spacecraft.isp_s', 'specific impulse [s]'),
}
"""Swept parameters: name (the CSV column) -> (dotted key of the specification, axis label)."""

MAX_HALVINGS = 4
"""Default number of times the step to a failing member is halved (down to 1/16)."""
MAX_SOLVES = 12
"""Most solves spent on one member (warm attempts, intermediates, cold restart)."""
SIGNIFICANT_DIGITS = 12
"""Grid values are rounded to this many significant digits (66 + 3 * 0.1 is 66.3)."""

RESULT_COLUMNS = (
    'converged', 'final_mass_kg', 'propellant_kg', 'time_of_flight_days', 'thrust_arcs',
    'wall_time_s', 'status', 'message', 'max_residual', 'propagations', 'solves',
    'intermediate_members', 'warm_started', 'warm_from', 'chain', 'worker', 'spec_hash',
    'family_hash')
"""CSV columns after the swept parameter's own column (its name in PARAMETERS)."""

_SOLVE_LOCK = threading.Lock()
"""The compiled integrators are shared within a process (integrators.py caches them), so two
threads must not propagate at once: in a thread pool, members of one process take turns."""


class SweepError(ValueError):
    """An invalid sweep request (range, parameter or output files)."""


def csv_columns(parameter):
    """Return the CSV header of a sweep over `parameter` (a key of PARAMETERS)."""
    return (parameter,) + RESULT_COLUMNS


def _round(value):
    return float(f'{value:.{SIGNIFICANT_DIGITS}g}')


def parse_range(text):
    """
    Read the members of a sweep from 'START:STOP:STEP' or 'V1,V2,...'.

    START:STOP:STEP includes STOP when it lies on the grid (66:76:0.1 has 101 members); the
    step may be negative for a descending sweep.

    :param text: the range as written on the command line.
    :return: list of floats, in sweep order.
    """
    try:
        if ':' not in text:
            values = [float(part) for part in text.split(',') if part.strip()]
        else:
            start, stop, step = (float(part) for part in text.split(':'))
            values = None
    except ValueError:
        raise SweepError(f'range {text!r}: write START:STOP:STEP or V1,V2,... with numbers'
                         ) from None
    if values is None:
        if not all(math.isfinite(v) for v in (start, stop, step)) or step == 0.0:
            raise SweepError(f'range {text!r}: the step must be finite and non-zero')
        if (stop - start) * step < 0.0:
            raise SweepError(f'range {text!r}: the step goes away from STOP')
        count = int(math.floor((stop - start) / step + 1e-9)) + 1
        values = [_round(start + i * step) for i in range(count)]
    if not values or not all(math.isfinite(v) for v in values):
        raise SweepError(f'range {text!r}: no finite members')
    if len(set(values)) != len(values):
        raise SweepError(f'range {text!r}: repeated members')
    return values


def _digest(data):
    text = json.dumps(data, sort_keys=True, separators=(',', ':'))
    return hashlib.sha256(text.encode('utf-8')).hexdigest()[:16]


def member_dict(base, key, value):
    """Return a copy of the specification dict `base` with the dotted `key` set to `value`."""
    data = copy.deepcopy(base)
    spec_module.set_path(data, key, float(value))
    return data


def spec_hash(data):
    """Return the digest of a specification dict that resume matches on (all but `name`)."""
    return _digest({k: v for k, v in data.items() if k != 'name'})


def family_hash(data, key):
    """Return the digest of a specification dict without `name` and the swept `key`."""
    data = member_dict(data, key, 0.0)
    return spec_hash(data)


def split_chains(items, count):
    """Split a list into at most `count` contiguous chains of near-equal length."""
    count = max(1, min(int(count), len(items)))
    size, extra = divmod(len(items), count)
    chains, start = [], 0
    for i in range(count):
        end = start + size + (1 if i < extra else 0)
        chains.append(items[start:end])
        start = end
    return [chain for chain in chains if chain]


def _attempt(data, key, value, costates):
    """Solve one point; return (summary dict or None, costates, propagations, reason)."""
    try:
        spec = spec_module.parse(member_dict(data, key, value))
        solution = solver.solve(spec, initial_costates=costates)
        propagations = int(solution.stats.get('propagations', 0))
        if not solution.converged:
            return None, None, propagations, f'{solution.status}: {solution.message}'
        # Summarise at once: the trajectory samples with the process's cached integrators.
        return solution.summary(), [float(c) for c in solution.costates], propagations, None
    except Exception as error:  # noqa: B902 - a failing member is a result, never lost
        return None, None, 0, f'error: {type(error).__name__}: {error}'


def solve_member(task):
    """
    Solve one member of a family from a neighbour's costates, halving the step on failure.

    A module-level function of plain data, so that any Executor can run it in any process.

    :param task: dict with `spec` (the member's specification dict), `key` (dotted swept
        key), `value`, `warm` (None, or {'value', 'costates'} of a converged neighbour),
        `max_halvings`, `cold_restart`, and `index`, `chain` (passed through).
    :return: dict: `value`, `index`, `chain`, `converged`, `status`, `message`, `summary`
        (Solution.summary() of the converged member, else None), `costates`, `propagations`
        and `solves` (over every attempt), `intermediate_members`, `warm_started`,
        `warm_from`, `wall_time_s`, `worker` (process id), and `anchor`, the last converged
        point reached ({'value', 'costates'} or None) for the next member to start from.
    """
    with _SOLVE_LOCK:
        return _solve_member(task)


def _solve_member(task):
    started = time.perf_counter()
    data, key, target = task['spec'], task['key'], float(task['value'])
    warm = task.get('warm')
    out = {'value': target, 'index': task.get('index'), 'chain': task.get('chain'),
           'converged': False, 'summary': None, 'costates': None, 'propagations': 0,
           'solves': 0, 'intermediate_members': 0, 'warm_started': False, 'warm_from': None,
           'worker': os.getpid(), 'anchor': warm}
    try:
        spec_module.parse(member_dict(data, key, target))
    except spec_module.SpecError as error:
        out.update(status='invalid', message=f'invalid member: {error}',
                   wall_time_s=time.perf_counter() - started)
        return out
    reasons = []

    def attempt(value, costates):
        summary, found, propagations, reason = _attempt(data, key, value, costates)
        out['solves'] += 1
        out['propagations'] += propagations
        if reason is not None:
            reasons.append(f'{"warm" if costates else "cold"} at {value:.{SIGNIFICANT_DIGITS}g}'
                           f' ({reason})')
        return summary, found

    summary = None
    if warm is not None:
        anchor_value, anchor = float(warm['value']), list(warm['costates'])
        smallest = abs(target - anchor_value) / 2 ** int(task.get('max_halvings', MAX_HALVINGS))
        point = target
        while out['solves'] < MAX_SOLVES - 1:
            found_summary, found = attempt(point, anchor)
            if found is not None:
                source, anchor_value, anchor = anchor_value, point, found
                out['anchor'] = {'value': point, 'costates': found}
                if point == target:
                    summary = found_summary
                    out.update(warm_started=True, warm_from=source)
                    break
                point = target
                continue
            if abs(point - anchor_value) <= smallest * (1.0 + 1e-9):
                break
            point = _round(anchor_value + 0.5 * (point - anchor_value))
            if point == anchor_value:
                break
            out['intermediate_members'] += 1
    if summary is None and (warm is None or task.get('cold_restart', True)):
        summary, found = attempt(target, None)
        if found is not None:
            out['anchor'] = {'value': target, 'costates': found}
    if summary is not None:
        out.update(converged=True, summary=summary, costates=out['anchor']['costates'],
                   status=summary['status'], message=summary['message'])
        if reasons:
            out['message'] = f'{summary["message"]} (after: {"; ".join(reasons)})'
    else:
        out.update(status='failed', message='; '.join(reasons) or 'not attempted')
    out['wall_time_s'] = time.perf_counter() - started
    return out


class InlineExecutor(concurrent.futures.Executor):
    """Executor that runs each task at once in the calling process (one worker)."""

    def submit(self, fn, /, *args, **kwargs):
        """Run fn(*args, **kwargs) now; return a finished Future."""
        future = concurrent.futures.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as error:  # noqa: B902 - delivered through the Future, as a pool does
            future.set_exception(error)
        return future


def process_pool(workers):
    """Return a ProcessPoolExecutor of `workers` processes started by 'spawn'."""
    return concurrent.futures.ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context('spawn'))


def _cell(value):
    if value is None:
        return ''
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ''
    return str(value)


def _number(text):
    return None if text in ('', None) else float(text)


@dataclasses.dataclass
class SweepResult:
    """
    Outcome of `run_sweep`.

    :ivar rows: one dict per requested member (the CSV row, typed), in sweep order; members
        not solved (interrupted) are missing.
    :ivar solved: number of members solved in this run (the others were resumed).
    :ivar csv_path: the CSV file.
    :ivar costates_path: the JSON-lines file of costates.
    :ivar plot_path: the PNG file (None without a plot).
    :ivar interrupted: True when stopped by KeyboardInterrupt before the end.
    :ivar error: why the executor stopped early (None when it did not).
    :ivar wall_time_s: wall time of the run [s].
    """

    rows: list
    solved: int
    csv_path: pathlib.Path
    costates_path: pathlib.Path
    plot_path: pathlib.Path = None
    interrupted: bool = False
    error: str = None
    wall_time_s: float = 0.0

    @property
    def converged(self):
        """Tell whether every requested member is recorded and converged."""
        return (self.error is None and not self.interrupted
                and all(row['converged'] for row in self.rows))

    @property
    def failed(self):
        """Return the rows of the members that did not converge."""
        return [row for row in self.rows if not row['converged']]


class SweepFiles:
    """The CSV and JSON-lines files of a sweep: read for resume, appended as members finish."""

    def __init__(self, out_dir, stem, parameter):
        self.parameter = parameter
        self.columns = csv_columns(parameter)
        self.dir = pathlib.Path(out_dir)
        self.csv_path = self.dir / f'{stem}.csv'
        self.costates_path = self.dir / f'{stem}.jsonl'
        self.plot_path = self.dir / f'{stem}.png'

    def read(self):
        """Return (rows as typed dicts in file order, {spec_hash: costates record})."""
        rows, records = [], {}
        for path in (self.csv_path, self.costates_path):
            atomic.cut_partial_line(path)  # a last line cut short by a crash
        if self.csv_path.exists():
            with open(self.csv_path, newline='', encoding='utf-8') as stream:
                reader = csv.DictReader(stream)
                if tuple(reader.fieldnames or ()) != self.columns:
                    raise SweepError(f'{self.csv_path} exists with other columns; choose '
                                     f'another output folder')
                rows = [self._typed(row) for row in reader]
        if self.costates_path.exists():
            with open(self.costates_path, encoding='utf-8') as stream:
                for line in stream:
                    try:
                        record = json.loads(line)
                    except ValueError:
                        continue  # a line cut short by a crash
                    records[record.get('spec_hash')] = record
        return rows, records

    def _typed(self, row):
        typed = dict(row)
        for name in (self.parameter, 'final_mass_kg', 'propellant_kg', 'time_of_flight_days',
                     'wall_time_s', 'max_residual', 'warm_from'):
            typed[name] = _number(row[name])
        for name in ('thrust_arcs', 'propagations', 'solves', 'intermediate_members', 'chain',
                     'worker'):
            typed[name] = None if row[name] == '' else int(row[name])
        for name in ('converged', 'warm_started'):
            typed[name] = row[name] == 'True'
        return typed

    def append(self, row, record):
        """Append one member: its costates record first, then its CSV row (flushed)."""
        self.dir.mkdir(parents=True, exist_ok=True)
        with open(self.costates_path, 'a', encoding='utf-8') as stream:
            stream.write(json.dumps(record, allow_nan=False) + '\n')
        new = not self.csv_path.exists() or self.csv_path.stat().st_size == 0
        with open(self.csv_path, 'a', newline='', encoding='utf-8') as stream:
            writer = csv.writer(stream)
            if new:
                writer.writerow(self.columns)
            writer.writerow([_cell(row.get(name)) for name in self.columns])

    def compact(self, order):
        """
        Rewrite both files with one entry per spec_hash (the latest), sorted.

        :param order: callable(row) -> sort key.
        """
        rows, records = self.read()
        latest = {}
        for row in rows:
            latest[row['spec_hash']] = row
        rows = sorted(latest.values(), key=order)
        for path, lines in ((self.csv_path, None), (self.costates_path, records)):
            if not path.exists():
                continue
            with atomic.open_atomic(path, newline='') as stream:
                if lines is None:
                    writer = csv.writer(stream)
                    writer.writerow(self.columns)
                    for row in rows:
                        writer.writerow([_cell(row.get(name)) for name in self.columns])
                else:
                    for row in rows:
                        if row['spec_hash'] in lines:
                            stream.write(json.dumps(lines[row['spec_hash']]) + '\n')
        return rows


class ProgressBar:
    """A one-line progress bar on a stream: redrawn in place on a terminal, else one line each."""

    WIDTH = 30

    def __init__(self, total, done=0, stream=None, label='members'):
        self.total, self.done, self.failed = total, done, 0
        self.stream = sys.stderr if stream is None else stream
        self.label = label
        self.started = time.perf_counter()
        self.solved = 0
        self.tty = bool(getattr(self.stream, 'isatty', lambda: False)())

    def update(self, text=''):
        """Count one more finished member and redraw; `text` describes it."""
        self.done += 1
        self.solved += 1
        self.draw(text)

    def draw(self, text=''):
        """Draw the bar with the elapsed time and an estimate of the time left."""
        fraction = self.done / self.total if self.total else 1.0
        filled = int(round(self.WIDTH * fraction))
        elapsed = time.perf_counter() - self.started
        left = self.total - self.done
        eta = f'{elapsed / self.solved * left:6.0f} s left' if self.solved and left else ''
        failed = f' {self.failed} failed' if self.failed else ''
        line = (f'[{"#" * filled}{"." * (self.WIDTH - filled)}] {self.done}/{self.total} '
                f'{self.label}{failed}  {elapsed:6.0f} s {eta}  {text}')
        if self.tty:
            self.stream.write('\r' + line[:150].ljust(150))
            if self.done >= self.total:
                self.stream.write('\n')
        else:
            self.stream.write(line.rstrip() + '\n')
        self.stream.flush()

    def close(self):
        """End the line on a terminal."""
        if self.tty and self.done < self.total:
            self.stream.write('\n')
            self.stream.flush()


def _row(parameter, result, spec_digest, family_digest):
    summary = result['summary'] or {}
    return {
        parameter: result['value'], 'converged': result['converged'],
        'final_mass_kg': summary.get('final_mass_kg'),
        'propellant_kg': summary.get('propellant_kg'),
        'time_of_flight_days': summary.get('time_of_flight_days'),
        'thrust_arcs': summary.get('thrust_arc_count'),
        'wall_time_s': result['wall_time_s'], 'status': result['status'],
        'message': ' '.join(str(result['message']).split()),
        'max_residual': summary.get('max_residual'), 'propagations': result['propagations'],
        'solves': result['solves'], 'intermediate_members': result['intermediate_members'],
        'warm_started': result['warm_started'], 'warm_from': result['warm_from'],
        'chain': result['chain'], 'worker': result['worker'], 'spec_hash': spec_digest,
        'family_hash': family_digest,
    }


def run_sweep(spec, parameter, values, out_dir='.', executor=None, workers=1, chains=None,
              progress=True, retry_failed=False, max_halvings=MAX_HALVINGS, cold_restart=True,
              plot=True, stem=None, stream=None):
    """
    Solve a family of transfers along one parameter; write CSV, costates and plot.

    :param spec: the base TransferSpec (or a specification dict in the YAML schema).
    :param parameter: 'revolutions', 'thrust_n' or 'isp_s'.
    :param values: the members' parameter values, in sweep order (see `parse_range`).
    :param out_dir: output folder (created).
    :param executor: any concurrent.futures.Executor (e.g. a Dask client's get_executor());
        None: a spawn process pool of `workers` processes, or this process for one worker.
        An executor passed in is not shut down.
    :param workers: processes of the default pool; also the default number of chains.
    :param chains: number of contiguous chains solved side by side (default: workers).
    :param progress: draw a progress bar on `stream` (default stderr).
    :param retry_failed: solve again members recorded as failed.
    :param max_halvings: times the step to a failing member may be halved.
    :param cold_restart: solve a member cold when halving does not reach it.
    :param plot: write the PNG at the end.
    :param stem: file name stem (default '<name>_sweep_<parameter>').
    :param stream: stream of the progress bar (default sys.stderr).
    :return: a SweepResult.
    """
    started = time.perf_counter()
    if parameter not in PARAMETERS:
        raise SweepError(f'parameter {parameter!r}: sweep one of {", ".join(PARAMETERS)}')
    key = PARAMETERS[parameter][0]
    base = spec.as_dict() if isinstance(spec, spec_module.TransferSpec) else copy.deepcopy(spec)
    spec_module.parse(base)
    members = []
    for index, value in enumerate(values):
        data = member_dict(base, key, value)
        members.append({'index': index, 'value': float(value), 'spec': data,
                        'spec_hash': spec_hash(data)})
    family_digest = family_hash(base, key)
    files = SweepFiles(out_dir, stem or f'{base.get("name", "transfer")}_sweep_{parameter}',
                       parameter)
    rows, records = files.read()
    recorded = {row['spec_hash']: row for row in rows}
    known = {}
    for member in members:
        record = records.get(member['spec_hash'])
        if record and record.get('converged') and record.get('costates'):
            known[member['value']] = record['costates']
    todo = [m for m in members if m['spec_hash'] not in recorded
            or (retry_failed and not recorded[m['spec_hash']]['converged'])]
    bar = None
    if progress:
        bar = ProgressBar(len(members), len(members) - len(todo), stream)
        bar.draw('resumed' if len(todo) < len(members) else 'starting')
    own = executor is None
    if own:
        executor = InlineExecutor() if workers <= 1 else process_pool(workers)
    result = SweepResult([], 0, files.csv_path, files.costates_path)
    try:
        _run_chains(executor, split_chains(todo, chains or workers), known, key, parameter,
                    family_digest, files, bar, result, max_halvings, cold_restart)
    except KeyboardInterrupt:
        result.interrupted = True
    finally:
        if own:
            executor.shutdown(wait=not result.interrupted, cancel_futures=True)
        if bar is not None:
            bar.close()
    position = {m['spec_hash']: m['index'] for m in members}
    if files.csv_path.exists():
        rows = files.compact(lambda row: (row['family_hash'] != family_digest,
                                          position.get(row['spec_hash'], len(members)),
                                          row[parameter]))
    result.rows = [row for row in rows if row['spec_hash'] in position]
    if plot and result.rows:
        result.plot_path = plot_sweep(files.csv_path, files.plot_path, family_digest,
                                      title=f'{base.get("name")} ({base["problem"]})')
    result.wall_time_s = time.perf_counter() - started
    return result


def _nearest(known, value):
    if not known:
        return None
    neighbour = min(known, key=lambda v: abs(v - value))
    return {'value': neighbour, 'costates': known[neighbour]}


def _run_chains(executor, chains, known, key, parameter, family_digest, files, bar, result,
                max_halvings, cold_restart):
    """Submit the first member of every chain, then each chain's next one as one finishes."""
    queues = [list(chain) for chain in chains]
    anchors = [_nearest(known, chain[0]['value']) for chain in queues]
    pending = {}

    def submit(number):
        member = queues[number].pop(0)
        task = {'spec': member['spec'], 'key': key, 'value': member['value'],
                'warm': anchors[number], 'max_halvings': max_halvings,
                'cold_restart': cold_restart, 'index': member['index'], 'chain': number}
        pending[executor.submit(solve_member, task)] = (number, member)

    for number in range(len(queues)):
        submit(number)
    while pending:
        done, _ = concurrent.futures.wait(list(pending),
                                          return_when=concurrent.futures.FIRST_COMPLETED)
        for future in done:
            number, member = pending.pop(future)
            try:
                outcome = future.result()
            except Exception as error:  # noqa: B902 - the executor lost the task
                # Not a member's failure: no row, so that a re-run solves it again.
                result.error = f'{type(error).__name__}: {error}'
                continue
            row = _row(parameter, outcome, member['spec_hash'], family_digest)
            files.append(row, {'spec_hash': member['spec_hash'], parameter: member['value'],
                               'converged': outcome['converged'],
                               'costates': outcome['costates']})
            result.solved += 1
            if outcome['anchor'] is not None:
                anchors[number] = outcome['anchor']
            if bar is not None:
                bar.failed += 0 if outcome['converged'] else 1
                mass = row['final_mass_kg']
                bar.update(f'{parameter} {member["value"]:g}: {outcome["status"]}'
                           + ('' if mass is None else f', {mass:.4f} kg'))
            if queues[number] and result.error is None:
                submit(number)


def plot_sweep(csv_path, png_path=None, family_digest=None, title=None):
    """
    Plot final mass and flight time against the swept parameter from a sweep CSV.

    :param csv_path: the CSV written by `run_sweep` (the parameter is its first column).
    :param png_path: output PNG (default: the CSV path with suffix .png).
    :param family_digest: plot only rows of this family_hash (default: the first row's).
    :param title: figure title.
    :return: the PNG path.
    """
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot

    csv_path = pathlib.Path(csv_path)
    png_path = csv_path.with_suffix('.png') if png_path is None else pathlib.Path(png_path)
    with open(csv_path, newline='', encoding='utf-8') as stream:
        reader = csv.DictReader(stream)
        parameter = reader.fieldnames[0]
        rows = list(reader)
    if family_digest is None and rows:
        family_digest = rows[0]['family_hash']
    rows = sorted((r for r in rows if r['family_hash'] == family_digest),
                  key=lambda r: float(r[parameter]))
    good = [r for r in rows if r['converged'] == 'True' and r['time_of_flight_days']]
    bad = [float(r[parameter]) for r in rows if r['converged'] != 'True']
    x = [float(r[parameter]) for r in good]
    figure, axes = pyplot.subplots(2, 1, sharex=True, figsize=(9, 6.5))
    panels = (('final_mass_kg', 'final mass [kg]'), ('time_of_flight_days', 'flight time [days]'))
    for axis, (column, label) in zip(axes, panels):
        pairs = [(xi, float(r[column])) for xi, r in zip(x, good) if r[column]]
        if pairs:
            axis.plot(*zip(*pairs), '.-', markersize=4, linewidth=0.8)
        for value in bad:
            axis.axvline(value, color='tab:red', linewidth=0.8, alpha=0.6)
        axis.set_ylabel(label)
        axis.grid(True, alpha=0.3)
    axes[-1].set_xlabel(PARAMETERS.get(parameter, (None, parameter))[1])
    failed = f', {len(bad)} failed (red)' if bad else ''
    axes[0].set_title(f'{title or csv_path.stem}: {len(good)} members{failed}')
    figure.tight_layout()
    figure.savefig(png_path, dpi=120)
    pyplot.close(figure)
    return png_path
