"""
A sweep on a Dask cluster through the documented Executor path (docs/sweeps.md).

A `distributed.LocalCluster` of 2 worker processes (one thread each) on the loopback
interface, its client's `get_executor(pure=False)` given to `sweep.run_sweep`: the family
must be the one solved in this process with the same chains, member by member.
"""

import os
import pathlib

from distributed import Client, LocalCluster
import lowthrust_core as lc
from lowthrust_core import sweep
import numpy as np
import pytest

pytestmark = pytest.mark.slow  # a cluster of 2 processes, each compiling the integrators

ROOT = pathlib.Path(__file__).resolve().parents[1]
SEED_20 = ROOT / 'config/transfers/seed_om_20rev.yaml'
VALUES = [3.0, 3.5, 4.0, 4.5]


@pytest.fixture(scope='module')
def client():
    cluster = LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                           host='127.0.0.1', dashboard_address=None)
    with cluster, Client(cluster) as dask_client:
        yield dask_client


def test_dask_workers_give_the_serial_family(client, tmp_path):
    base = lc.load(SEED_20)
    on_cluster = sweep.run_sweep(base, 'revolutions', VALUES, out_dir=tmp_path / 'dask',
                                 executor=client.get_executor(pure=False), chains=2)
    serial = sweep.run_sweep(base, 'revolutions', VALUES, out_dir=tmp_path / 'serial',
                             chains=2)
    assert on_cluster.converged and serial.converged, on_cluster.error
    assert on_cluster.solved == len(VALUES)
    workers = set(client.run(os.getpid).values())
    assert len(workers) == 2
    assert {row['worker'] for row in on_cluster.rows} <= workers
    assert os.getpid() not in workers
    assert [row['chain'] for row in on_cluster.rows] == [0, 0, 1, 1]
    assert [row['warm_from'] for row in on_cluster.rows] == [None, 3.0, None, 4.0]
    np.testing.assert_allclose([row['final_mass_kg'] for row in on_cluster.rows],
                               [row['final_mass_kg'] for row in serial.rows], rtol=0.0,
                               atol=1e-9)
    assert [row['propagations'] for row in on_cluster.rows] == [
        row['propagations'] for row in serial.rows]
