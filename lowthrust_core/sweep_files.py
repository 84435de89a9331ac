"""
The files of a sweep: a CSV of one row per member and a JSON-lines file of costates.

In `out_dir`, stem `<name>_sweep_<parameter>` (the layout is in docs/sweeps.md):

- `.csv`: the swept parameter, then `RESULT_COLUMNS`; one row appended (and flushed) as each
  member finishes, so a crash loses at most the members still running. `compact` rewrites it
  sorted, one row per member.
- `.jsonl`: one JSON object per member, `{spec_hash, <parameter>, converged, costates}`,
  written before the member's CSV row, so that a resumed chain warm-starts from it. A line cut
  short by a crash is skipped on reading.

Numbers are written with `repr` (round trip exact); missing ones (a failed member) as empty
cells, read back as None.
"""

import csv
import json
import math
import pathlib

from . import atomic

PARAMETERS = {
    'revolutions': ('revolutions', 'revolutions'),
    'thrust_n': ('spacecraft.thrust_n', 'thrust [N]'),
    'isp_s': ('spacecraft.isp_s', 'specific impulse [s]'),
    'time_of_flight_days': ('time_of_flight_days', 'fixed flight time [days]'),
}
"""Swept parameters: name (the CSV column, `--name` of `lowthrust sweep`) -> (dotted key of
the specification, axis label). Here, below `sweep`, so that the command line's help reads it
without importing the solver; `sweep.PARAMETERS` is this table."""

RESULT_COLUMNS = (
    'converged', 'final_mass_kg', 'propellant_kg', 'time_of_flight_days', 'thrust_arcs',
    'wall_time_s', 'status', 'message', 'max_residual', 'propagations', 'solves',
    'intermediate_members', 'warm_started', 'warm_from', 'certified',
    'certificate_element_error', 'certificate_longitude_error_rad', 'chain', 'worker',
    'spec_hash', 'family_hash')
"""CSV columns after the swept parameter's own column."""

FLOAT_COLUMNS = ('final_mass_kg', 'propellant_kg', 'time_of_flight_days', 'wall_time_s',
                 'max_residual', 'warm_from', 'certificate_element_error',
                 'certificate_longitude_error_rad')
INT_COLUMNS = ('thrust_arcs', 'propagations', 'solves', 'intermediate_members', 'chain',
               'worker')
BOOL_COLUMNS = ('converged', 'warm_started', 'certified')


class SweepError(ValueError):
    """An invalid sweep request (range, parameter or output files)."""


def csv_columns(parameter):
    """Return the CSV header of a sweep over `parameter` (its column name, given once)."""
    return (parameter,) + tuple(column for column in RESULT_COLUMNS if column != parameter)


def _cell(value):
    if value is None:
        return ''
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ''
    return str(value)


def _number(text):
    return None if text in ('', None) else float(text)


def typed_row(row, parameter):
    """Convert a CSV row of strings to typed values (None for empty cells)."""
    typed = dict(row)
    for name in (parameter,) + FLOAT_COLUMNS:
        typed[name] = _number(row[name])
    for name in INT_COLUMNS:
        typed[name] = None if row[name] == '' else int(row[name])
    for name in BOOL_COLUMNS:
        typed[name] = row[name] == 'True'
    return typed


def read_csv(path):
    """
    Read a sweep CSV.

    :return: (parameter, rows): the swept parameter (the first column) and the typed rows in
        file order.
    :raises SweepError: when the header is not a sweep's.
    """
    with open(path, newline='', encoding='utf-8') as stream:
        reader = csv.DictReader(stream)
        names = tuple(reader.fieldnames or ())
        if not names or names != csv_columns(names[0]):
            raise SweepError(f'{path}: not a sweep CSV of this version (its columns differ)')
        return names[0], [typed_row(row, names[0]) for row in reader]


def member_row(parameter, outcome, spec_digest, family_digest):
    """
    Return the CSV row of one member.

    :param outcome: the dict returned by `sweep.solve_member`.
    :param spec_digest: the member's `sweep.spec_hash`.
    :param family_digest: the family's `sweep.family_hash`.
    """
    summary = outcome['summary'] or {}
    certificate = summary.get('certificate') or {}
    row = {
        'converged': outcome['converged'],
        'final_mass_kg': summary.get('final_mass_kg'),
        'propellant_kg': summary.get('propellant_kg'),
        'time_of_flight_days': summary.get('time_of_flight_days'),
        'thrust_arcs': summary.get('thrust_arc_count'),
        'wall_time_s': outcome['wall_time_s'], 'status': outcome['status'],
        'message': ' '.join(str(outcome['message']).split()),
        'max_residual': summary.get('max_residual'), 'propagations': outcome['propagations'],
        'solves': outcome['solves'], 'intermediate_members': outcome['intermediate_members'],
        'warm_started': outcome['warm_started'], 'warm_from': outcome['warm_from'],
        'certified': bool(certificate),
        'certificate_element_error': certificate.get('max_element_error'),
        'certificate_longitude_error_rad': certificate.get('longitude_error_rad'),
        'chain': outcome['chain'], 'worker': outcome['worker'], 'spec_hash': spec_digest,
        'family_hash': family_digest,
    }
    row[parameter] = outcome['value']  # the requested value (a fixed time: the one flown)
    return {column: row[column] for column in csv_columns(parameter)}


class SweepFiles:
    """The CSV and JSON-lines files of a sweep: read for resume, appended as members finish."""

    def __init__(self, out_dir, stem, parameter):
        self.parameter = parameter
        self.columns = csv_columns(parameter)
        self.dir = pathlib.Path(out_dir)
        self.csv_path = self.dir / f'{stem}.csv'
        self.costates_path = self.dir / f'{stem}.jsonl'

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
                rows = [typed_row(row, self.parameter) for row in reader]
        if self.costates_path.exists():
            with open(self.costates_path, encoding='utf-8') as stream:
                for line in stream:
                    try:
                        record = json.loads(line)
                    except ValueError:
                        continue  # a line cut short by a crash
                    records[record.get('spec_hash')] = record
        return rows, records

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
