"""
The plain baseline of bench/run.py computes the same thing as the solver.

Its canonical equations are written by hand in numpy and its Jacobian is a complex step of a
DOP853 integration; on a short arc both must agree with heyoka's variational propagation
`PowerLimitedProblem.shoot`, so that the benchmark's ratio compares equal work.
"""

import importlib.util
import pathlib

import lowthrust_core as lc
from lowthrust_core.power_limited import PowerLimitedProblem
import numpy as np
from numpy.testing import assert_allclose
import pytest

pytestmark = pytest.mark.slow  # the benchmark's baseline

ROOT = pathlib.Path(__file__).resolve().parents[1]


def load_bench():
    spec = importlib.util.spec_from_file_location('bench_run', ROOT / 'bench' / 'run.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_complex_step_baseline_matches_heyoka_variational_equations():
    bench = load_bench()
    spec = lc.load(ROOT / 'config/transfers/seed_om_20rev.yaml', ['revolutions=2'])
    problem = PowerLimitedProblem(spec)
    z = np.array([1.2, 1.4, 0.1, -1.8, -0.1, -0.9])
    y_ref, jac_ref = problem.shoot(z)
    y, jac, evaluations = bench.complex_step_shoot(problem, z, 1e-12)
    assert evaluations > 0
    assert_allclose(y, y_ref, rtol=0, atol=1e-10)
    assert_allclose(jac, jac_ref, rtol=0, atol=1e-9 * np.max(np.abs(jac_ref)))


def test_modes_nest():
    bench = load_bench()
    assert bench.selected('quick', 'quick') and bench.selected('quick', 'full')
    assert not bench.selected('full', 'default') and bench.selected('default', 'full')
    assert {mode for _, _, mode in bench.SEED_CASES} <= set(bench.MODES)
    assert [n for n, _ in bench.SCALING_REVOLUTIONS] == [10, 20, 50, 100, 200, 400, 800]
