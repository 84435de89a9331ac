"""
Trade studies: a family of transfers along one parameter, by natural-parameter continuation.

A sweep solves the members of a family (one specification, one swept key: `revolutions`,
`spacecraft.thrust_n`, `spacecraft.isp_s` or `time_of_flight_days`, the trade of propellant
against a fixed flight time) in order along the parameter; each converged
member's costates warm-start its neighbour (`solver.solve(..., initial_costates=...)`).

Step halving: when a member fails from its neighbour's costates, the step between the last
converged point and the member is halved (an intermediate point, solved from the same
costates, then the member again from the intermediate's), at most `max_halvings` times. The
intermediate points are internal: only the requested members are recorded (the row counts
them in `intermediate_members`), so the CSV is exactly the requested grid whatever the
history. A member still out of reach is solved cold (`cold_restart`); if that fails too, it
is recorded as failed and the chain carries on from the last converged point it reached.

Certificates: the solver certifies every converged constant-thrust solution (its control
flown again in Cartesian coordinates, `certificate`). A sweep can certify only the final
member and the members asked for (`certify`); the others are solved without it.

Parallel: the family is split into contiguous chains (one per worker by default), each
starting cold (or from the nearest member already recorded) and warm inside. Every task
given to the `concurrent.futures.Executor` is one member: `solve_member(task)`, a picklable
module-level function of plain data returning plain data, so any Executor works (a process
pool, or a Dask distributed client's `get_executor()`). The caller alone writes the files
(`sweep_files`: a CSV row and a costates line per member as it finishes); a re-run with the
same output resumes: members recorded with the same specification (`spec_hash`, which
ignores only `name`) are skipped, failed ones too unless `retry_failed`. The figure of a
sweep is `plots.plot_sweep`; docs/sweeps.md is the reference.
"""

import concurrent.futures
import copy
import dataclasses
import hashlib
import json
import math
import multiprocessing
import os
import pathlib
import threading
import time

from . import solver, spec as spec_module
from .sweep_files import member_row, PARAMETERS, SweepError, SweepFiles

MAX_HALVINGS = 4
"""Default number of times the step to a failing member is halved (down to 1/16)."""
MAX_SOLVES = 12
"""Most solves spent on one member (warm attempts, intermediates, cold restart)."""
FASTEST = 'minimum_time'
"""Key of the minimum-time transfer in the summary of a fixed-time, free-range fuel-optimal
member solved from it (docs/method.md, "The path in the flight time") and in its costates
record: the start of the trade curve of propellant against flight time."""
SIGNIFICANT_DIGITS = 12
"""Grid values are rounded to this many significant digits (66 + 3 * 0.1 is 66.3)."""

_SOLVE_LOCK = threading.Lock()
"""The compiled integrators are shared within a process (integrators.py caches them), so two
threads must not propagate at once: in a thread pool, members of one process take turns."""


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


def _solve(spec, costates, certify):
    """Solve one point with solver.solve; without the certificate unless `certify`."""
    return solver.solve(spec, initial_costates=costates, certify=certify)


def _attempt(data, key, value, costates, certify):
    """Solve one point; return (summary dict or None, costates, propagations, reason)."""
    try:
        spec = spec_module.parse(member_dict(data, key, value))
        solution = _solve(spec, costates, certify)
        propagations = int(solution.stats.get('propagations', 0))
        if not solution.converged:
            return None, None, propagations, f'{solution.status}: {solution.message}'
        # Summarise at once: the trajectory samples with the process's cached integrators.
        return (solution.summary(), [float(c) for c in solution.restart_costates()],
                propagations, None)
    except Exception as error:  # noqa: B902 - a failing member is a result, never lost
        return None, None, 0, f'error: {type(error).__name__}: {error}'


def solve_member(task):
    """
    Solve one member of a family from a neighbour's costates, halving the step on failure.

    A module-level function of plain data, so that any Executor can run it in any process.

    :param task: dict with `spec` (the member's specification dict), `key` (dotted swept
        key), `value`, `warm` (None, or {'value', 'costates'} of a converged neighbour),
        `max_halvings`, `cold_restart`, `certify` (False: the solver skips the certificate
        of a constant-thrust solution), and `index`, `chain` (passed through).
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
    warm, certify = task.get('warm'), task.get('certify', True)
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
        summary, found, propagations, reason = _attempt(data, key, value, costates, certify)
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


@dataclasses.dataclass
class SweepResult:
    """
    Outcome of `run_sweep`.

    :ivar rows: one dict per requested member (the CSV row, typed), in sweep order; members
        not solved (interrupted) are missing.
    :ivar solved: number of members solved in this run (the others were resumed).
    :ivar csv_path: the CSV file.
    :ivar costates_path: the JSON-lines file of costates.
    :ivar family_hash: the family's `family_hash` (the rows of this sweep in the CSV).
    :ivar interrupted: True when stopped by KeyboardInterrupt before the end.
    :ivar error: why the executor stopped early (None when it did not).
    :ivar wall_time_s: wall time of the run [s].
    :ivar fastest: the minimum-time transfer a member of a fixed-time family started from
        (`FASTEST` of its summary: time_of_flight_days, final_mass_kg, revolutions), or None.
    """

    rows: list
    solved: int
    csv_path: pathlib.Path
    costates_path: pathlib.Path
    family_hash: str
    interrupted: bool = False
    error: str = None
    wall_time_s: float = 0.0
    fastest: dict = None

    @property
    def converged(self):
        """Tell whether every requested member is recorded and converged."""
        return (self.error is None and not self.interrupted
                and all(row['converged'] for row in self.rows))

    @property
    def failed(self):
        """Return the rows of the members that did not converge."""
        return [row for row in self.rows if not row['converged']]


def run_sweep(spec, parameter, values, out_dir='.', executor=None, workers=1, chains=None,
              progress=None, retry_failed=False, max_halvings=MAX_HALVINGS, cold_restart=True,
              certify=None, stem=None):
    """
    Solve a family of transfers along one parameter; write the CSV and the costates.

    :param spec: the base TransferSpec (or a specification dict in the YAML schema).
    :param parameter: 'revolutions', 'thrust_n', 'isp_s' or 'time_of_flight_days'.
    :param values: the members' parameter values, in sweep order (see `parse_range`).
    :param out_dir: output folder (created).
    :param executor: any concurrent.futures.Executor (e.g. a Dask client's get_executor());
        None: a spawn process pool of `workers` processes, or this process for one worker.
        An executor passed in is not shut down.
    :param workers: processes of the default pool; also the default number of chains.
    :param chains: number of contiguous chains solved side by side (default: workers).
    :param progress: optional callable(row, done, total): once before the first member with
        row None and `done` the members already recorded, then after each member recorded
        with its CSV row (a dict).
    :param retry_failed: solve again members recorded as failed.
    :param max_halvings: times the step to a failing member may be halved.
    :param cold_restart: solve a member cold when halving does not reach it.
    :param certify: None: every member gets the solver's certificate (constant thrust);
        else the parameter values of the members to certify, besides the final member
        (the last of `values`), which is always certified.
    :param stem: file name stem (default '<name>_sweep_<parameter>').
    :return: a SweepResult.
    """
    started = time.perf_counter()
    if parameter not in PARAMETERS:
        raise SweepError(f'parameter {parameter!r}: sweep one of {", ".join(PARAMETERS)}')
    key = PARAMETERS[parameter][0]
    base = spec.as_dict() if isinstance(spec, spec_module.TransferSpec) else copy.deepcopy(spec)
    spec_module.parse(base)
    members = _members(base, key, values, certify)
    family = _Family(key, parameter, family_hash(base, key),
                     SweepFiles(out_dir, stem or f'{base.get("name", "transfer")}_sweep_'
                                f'{parameter}', parameter),
                     max_halvings, cold_restart, progress)
    files = family.files
    rows, records = files.read()
    recorded = {row['spec_hash']: row for row in rows}
    known = {}
    for member in members:
        record = records.get(member['spec_hash'])
        if record and record.get('converged') and record.get('costates'):
            known[member['value']] = record['costates']
    todo = [m for m in members if m['spec_hash'] not in recorded
            or (retry_failed and not recorded[m['spec_hash']]['converged'])]
    if progress is not None:
        progress(None, len(members) - len(todo), len(members))
    own = executor is None
    if own:
        executor = InlineExecutor() if workers <= 1 else process_pool(workers)
    result = SweepResult([], 0, files.csv_path, files.costates_path, family.digest)
    try:
        _run_chains(executor, split_chains(todo, chains or workers), known, family, result,
                    len(members) - len(todo), len(members))
    except KeyboardInterrupt:
        result.interrupted = True
    finally:
        if own:
            executor.shutdown(wait=not result.interrupted, cancel_futures=True)
    position = {m['spec_hash']: m['index'] for m in members}
    if result.fastest is None:
        result.fastest = next((r[FASTEST] for r in records.values() if FASTEST in r
                               and r.get('spec_hash') in position), None)
    if files.csv_path.exists():
        rows = files.compact(lambda row: (row['family_hash'] != family.digest,
                                          position.get(row['spec_hash'], len(members)),
                                          row[parameter]))
    result.rows = [row for row in rows if row['spec_hash'] in position]
    result.wall_time_s = time.perf_counter() - started
    return result


def _members(base, key, values, certify):
    """List the requested members: index, value, specification dict, spec_hash, certify."""
    if not values:
        raise SweepError('no members to solve')
    certified = None
    if certify is not None:
        certified = {float(v) for v in certify} | {float(values[-1])}
        strangers = sorted(certified - {float(v) for v in values})
        if strangers:
            raise SweepError(f'certify: {", ".join(f"{v:g}" for v in strangers)} not among '
                             f'the members')
    members = []
    for index, value in enumerate(values):
        data = member_dict(base, key, value)
        members.append({'index': index, 'value': float(value), 'spec': data,
                        'spec_hash': spec_hash(data),
                        'certify': certified is None or float(value) in certified})
    return members


@dataclasses.dataclass
class _Family:
    """What the chains of one sweep share: the swept key, its files, settings and hook."""

    key: str
    parameter: str
    digest: str
    files: SweepFiles
    max_halvings: int
    cold_restart: bool
    progress: object


def _nearest(known, value):
    if not known:
        return None
    neighbour = min(known, key=lambda v: abs(v - value))
    return {'value': neighbour, 'costates': known[neighbour]}


def _run_chains(executor, chains, known, family, result, done, total):
    """Submit the first member of every chain, then each chain's next one as one finishes."""
    queues = [list(chain) for chain in chains]
    anchors = [_nearest(known, chain[0]['value']) for chain in queues]
    pending = {}

    def submit(number):
        member = queues[number].pop(0)
        task = {'spec': member['spec'], 'key': family.key, 'value': member['value'],
                'warm': anchors[number], 'max_halvings': family.max_halvings,
                'cold_restart': family.cold_restart, 'certify': member['certify'],
                'index': member['index'], 'chain': number}
        pending[executor.submit(solve_member, task)] = (number, member)

    for number in range(len(queues)):
        submit(number)
    while pending:
        finished, _ = concurrent.futures.wait(list(pending),
                                              return_when=concurrent.futures.FIRST_COMPLETED)
        for future in finished:
            number, member = pending.pop(future)
            try:
                outcome = future.result()
            except Exception as error:  # noqa: B902 - the executor lost the task
                # Not a member's failure: no row, so that a re-run solves it again.
                result.error = f'{type(error).__name__}: {error}'
                continue
            row = member_row(family.parameter, outcome, member['spec_hash'], family.digest)
            record = {'spec_hash': member['spec_hash'], family.parameter: member['value'],
                      'converged': outcome['converged'], 'costates': outcome['costates']}
            fastest = (outcome['summary'] or {}).get(FASTEST)
            if fastest is not None:
                record[FASTEST] = result.fastest = fastest
            family.files.append(row, record)
            result.solved += 1
            done += 1
            if outcome['anchor'] is not None:
                anchors[number] = outcome['anchor']
            if family.progress is not None:
                family.progress(row, done, total)
            if queues[number] and result.error is None:
                submit(number)
