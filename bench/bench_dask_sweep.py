"""
Wall time of a sweep on a Dask LocalCluster of 2 worker processes against 1, same run.

Run from the repository root: `python bench/bench_dask_sweep.py [--rounds N]`. The family
(default: the minimum-time family of seed_mintime_60rev.yaml, 66 to 68.5 revolutions, 6
members) is split into 2 chains in both configurations, so both solve exactly the same
tasks (two cold starts, four warm members) and only the number of workers differs. Each run
starts a fresh `LocalCluster(n_workers=N, processes=True, threads_per_worker=1)` on the
loopback interface, outside the timing; its workers compile the heyoka integrators inside
the timed `sweep.run_sweep(..., executor=client.get_executor(pure=False), chains=2)`, as a
new cluster would. Runs alternate 1, 2, 1, 2, ... workers; printed: each run's wall time,
the ratio (2 workers / 1) per round and its median, the largest final-mass difference
between runs, and the pickled size of what was sent per task and returned.
"""

import argparse
import concurrent.futures
import pathlib
import statistics
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cloudpickle  # noqa: E402
from distributed import Client, LocalCluster  # noqa: E402
import lowthrust_core as lc  # noqa: E402 - the repository root is put on the path first
from lowthrust_core import sweep  # noqa: E402

CASE = 'config/transfers/seed_mintime_60rev.yaml'
RANGE = '66:68.5:0.5'
CHAINS = 2


class MeasuringExecutor(concurrent.futures.Executor):
    """Pass tasks to an executor; record the pickled size of each call and of its result."""

    def __init__(self, executor):
        self.executor = executor
        self.sent, self.returned = [], []

    def submit(self, fn, /, *args, **kwargs):
        """Submit fn(*args, **kwargs); record len(cloudpickle.dumps(...)) of call and result."""
        self.sent.append(len(cloudpickle.dumps((fn, args, kwargs))))
        future = self.executor.submit(fn, *args, **kwargs)
        future.add_done_callback(self._record)
        return future

    def _record(self, future):
        if future.exception() is None:
            self.returned.append(len(cloudpickle.dumps(future.result())))


def run(spec, values, workers):
    """Solve the family on a fresh cluster of `workers` processes; return (seconds, result)."""
    with LocalCluster(n_workers=workers, processes=True, threads_per_worker=1,
                      host='127.0.0.1', dashboard_address=None) as cluster, \
            Client(cluster) as client, tempfile.TemporaryDirectory() as out:
        executor = MeasuringExecutor(client.get_executor(pure=False))
        started = time.perf_counter()
        result = sweep.run_sweep(spec, 'revolutions', values, out_dir=out, executor=executor,
                                 chains=CHAINS)
        seconds = time.perf_counter() - started
    return seconds, result, executor


def main(argv=None):
    """Run the interleaved comparison and print it."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--rounds', type=int, default=2, help='pairs of runs (default 2)')
    parser.add_argument('--case', default=CASE, help=f'specification (default {CASE})')
    parser.add_argument('--revolutions', default=RANGE,
                        help=f'members, START:STOP:STEP or V1,V2,... (default {RANGE})')
    args = parser.parse_args(argv)
    spec = lc.load(ROOT / args.case)
    values = sweep.parse_range(args.revolutions)
    print(f'{spec.name} ({spec.problem}), revolutions {args.revolutions}: {len(values)} '
          f'members in {CHAINS} chains', flush=True)
    ratios, masses, sizes = [], [], None
    for number in range(args.rounds):
        seconds = {}
        for workers in (1, 2):
            seconds[workers], result, executor = run(spec, values, workers)
            if not result.converged:
                raise SystemExit(f'not converged with {workers} workers: {result.error} '
                                 f'{[row["message"] for row in result.failed]}')
            masses.append([row['final_mass_kg'] for row in result.rows])
            sizes = (max(executor.sent), max(executor.returned))
            print(f'round {number + 1}: {workers} worker(s) {seconds[workers]:7.1f} s '
                  f'(member times {sum(row["wall_time_s"] for row in result.rows):.1f} s)',
                  flush=True)
        ratios.append(seconds[2] / seconds[1])
        print(f'round {number + 1}: ratio 2 workers / 1 = {ratios[-1]:.3f}', flush=True)
    spread = max(max(m) - min(m) for m in zip(*masses))
    print(f'median ratio 2 workers / 1 over {len(ratios)} rounds: '
          f'{statistics.median(ratios):.3f}')
    print(f'largest final-mass difference between runs: {spread:.2e} kg')
    print(f'pickled per task: at most {sizes[0]} bytes sent, {sizes[1]} bytes returned')


if __name__ == '__main__':
    main()
