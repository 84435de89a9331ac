"""The command line's progress bar of a sweep: one line on stderr, redrawn in place on a tty."""

import time


class ProgressBar:
    """
    A one-line progress bar on a stream: redrawn in place on a terminal, else one line each.

    Use as the `progress` hook of `sweep.run_sweep`: `bar(row, done, total)`; `row` is None
    for the first call (the members already recorded) and a CSV row after each member.
    """

    WIDTH = 30
    """Characters of the bar itself."""
    LINE = 150
    """Characters a redrawn line is cut or padded to on a terminal."""

    def __init__(self, stream, parameter, label='members'):
        self.stream = stream
        self.parameter = parameter
        self.label = label
        self.started = time.perf_counter()
        self.done = self.total = self.solved = self.failed = 0
        self.tty = bool(self.stream.isatty())  # every text stream has it (io.IOBase)

    def __call__(self, row, done, total):
        """Draw the state after `row` (None: the start, with `done` members resumed)."""
        self.done, self.total = done, total
        if row is None:
            self.draw('resumed' if done else 'starting')
            return
        self.solved += 1
        self.failed += 0 if row['converged'] else 1
        mass = row['final_mass_kg']
        self.draw(f'{self.parameter} {row[self.parameter]:g}: {row["status"]}'
                  + ('' if mass is None else f', {mass:.4f} kg'))

    def draw(self, text=''):
        """Draw the bar with the elapsed time [s] and an estimate of the time left [s]."""
        fraction = self.done / self.total if self.total else 1.0
        filled = int(round(self.WIDTH * fraction))
        elapsed = time.perf_counter() - self.started
        left = self.total - self.done
        eta = f'{elapsed / self.solved * left:6.0f} s left' if self.solved and left else ''
        failed = f' {self.failed} failed' if self.failed else ''
        line = (f'[{"#" * filled}{"." * (self.WIDTH - filled)}] {self.done}/{self.total} '
                f'{self.label}{failed}  {elapsed:6.0f} s {eta}  {text}')
        if self.tty:
            self.stream.write('\r' + line[:self.LINE].ljust(self.LINE))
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
