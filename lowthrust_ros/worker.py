"""
The solver worker: one long-lived process that runs `lowthrust_core.solve` for the node.

Why a process: the solve is Python- and LLVM-heavy and holds the GIL, so a thread would
starve the executor (parameter services, cancel, status); a process keeps the node
responsive and keeps the compiled heyoka integrators (cached per process) warm between
requests. The process is started with the `spawn` context (a fresh interpreter, nothing of
rclpy inherited).

Protocol over one duplex pipe, parent -> worker: ('solve', request_id, transfer dict,
sample step [deg]) or ('stop',). Worker -> parent events:

- ('ready', pid)
- ('progress', request_id, {'tau', 'max_residual', 'continuation_step', 'stage',
  'propagations', 'elapsed_s', and the keys of the solver's progress detail but its
  elapsed_s: `revolutions`, `cost`, `cost_name`, `best_revolutions`, `best_cost`,
  `time_of_flight_days`, each only when the solver gives it (`lowthrust_core.solve`)})
- ('done', request_id, outcome, message, summary dict, Profile or None), outcome one of
  'succeeded', 'failed', 'cancelled'.

Cancellation: a byte of shared memory (no lock) that the parent sets and `solve` polls
through its `cancel` hook (after every integrator step). A worker that dies is detected by
the parent (`alive`) and replaced with `restart`.
"""

import multiprocessing
import os
import signal
import time
import traceback

WORKER_NICENESS = 5
"""The worker runs at a lower CPU priority than the node, whose callbacks must stay prompt."""
STOP_TIMEOUT_S = 3.0
"""How long `stop` waits for the worker to leave before terminating it [s]."""


class SolverWorker:
    """Parent-side handle of the worker process (used from one thread only)."""

    def __init__(self):
        self._context = multiprocessing.get_context('spawn')
        self._process = None
        self._connection = None
        self._cancel = None

    def start(self):
        """Start a new worker process (imports lowthrust_core there, in the background)."""
        parent, child = self._context.Pipe(duplex=True)
        # A lock-free shared byte, not an Event: the worker reads it after every integrator
        # step, and a worker killed while holding an Event's lock would leave the node
        # blocked for ever in set() or clear() (seen: SIGKILL during a 400-rev solve).
        self._cancel = self._context.RawValue('b', 0)
        self._process = self._context.Process(target=serve, args=(child, self._cancel),
                                              name='lowthrust_worker', daemon=True)
        self._process.start()
        child.close()
        self._connection = parent

    @property
    def pid(self):
        """Return the process id of the worker, None before start."""
        return None if self._process is None else self._process.pid

    @property
    def alive(self):
        """Tell whether the worker process runs."""
        return self._process is not None and self._process.is_alive()

    @property
    def exitcode(self):
        """Return the exit code of a worker that ended (negative: its signal), else None."""
        return None if self._process is None else self._process.exitcode

    def submit(self, request_id, transfer, sample_step_deg):
        """Send a solve request; the events of it come back through `poll`."""
        self._cancel.value = 0
        self._connection.send(('solve', request_id, transfer, float(sample_step_deg)))

    def cancel(self):
        """Ask the running solve to stop (it returns with outcome 'cancelled')."""
        if self._cancel is not None:
            self._cancel.value = 1

    def poll(self):
        """Return the events that arrived (never blocks for long: reads what is there)."""
        events = []
        try:
            while self._connection is not None and self._connection.poll():
                events.append(self._connection.recv())
        except (EOFError, OSError):
            pass  # The worker died; `alive` says so and the node restarts it.
        return events

    def stop(self, timeout=STOP_TIMEOUT_S):
        """Stop the worker: ask, then terminate, then kill; idempotent."""
        if self._process is None:
            return
        self.cancel()
        try:
            self._connection.send(('stop',))
        except (OSError, ValueError):
            pass
        self._process.join(timeout)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(1.0)
        if self._process.is_alive():
            self._process.kill()
            self._process.join(1.0)
        self._connection.close()
        self._process = self._connection = None

    def restart(self):
        """Replace the worker by a fresh one (after a crash or a cancel that did not stop)."""
        self.stop(timeout=0.5)
        self.start()


def serve(connection, cancel):
    """Worker process main loop: solve requests one at a time until told to stop."""
    # Ctrl-C in a terminal reaches the whole process group; the node stops the worker itself.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        os.nice(WORKER_NICENESS)
    except OSError:
        pass  # Not allowed here: run at the node's priority.
    import lowthrust_core  # noqa: F401 (import heyoka and numpy before the first request)
    connection.send(('ready', os.getpid()))
    while True:
        try:
            message = connection.recv()
        except (EOFError, OSError):
            return  # The node went away.
        if message[0] == 'stop':
            return
        _, request_id, transfer, sample_step_deg = message
        connection.send(solve_request(request_id, transfer, sample_step_deg,
                                      connection.send, lambda: cancel.value != 0))


def solve_request(request_id, transfer, sample_step_deg, send, cancelled):
    """
    Solve one request; return its 'done' event.

    :param request_id: the request id, echoed in every event.
    :param transfer: the transfer specification dict (YAML schema).
    :param sample_step_deg: sampling of the profile [deg of K].
    :param send: callable(event) for progress events.
    :param cancelled: callable() -> bool, polled by the solver.
    :return: ('done', request_id, outcome, message, summary, profile or None).
    """
    import lowthrust_core as lc
    started = time.monotonic()

    def progress(tau, max_residual, step, stage='', propagations=0, detail=None):
        send(('progress', request_id, {
            **{key: value for key, value in (detail or {}).items() if key != 'elapsed_s'},
            'tau': float(tau), 'max_residual': float(max_residual),
            'continuation_step': int(step), 'stage': str(stage),
            'propagations': int(propagations),
            'elapsed_s': time.monotonic() - started}))

    try:
        solution = lc.solve(lc.parse(transfer), progress=progress, cancel=cancelled)
        # A cancelled or failed solve's summary samples nothing (Solution.failed_summary):
        # a cancel is answered within a second even on a long transfer.
        summary = solution.summary()
        if solution.converged:
            return ('done', request_id, 'succeeded', solution.message, summary,
                    solution.profile(sample_step_deg))
        outcome = 'cancelled' if solution.status == 'cancelled' else 'failed'
        return ('done', request_id, outcome, solution.message, summary, None)
    except Exception as error:  # noqa: B902 (any failure is reported, the worker lives on)
        message = f'{type(error).__name__}: {error}'
        return ('done', request_id, 'failed', message,
                {'error': message, 'traceback': traceback.format_exc(limit=8)}, None)
