"""Shared pytest configuration and fixtures of the lowthrust tests."""

import os
import shutil
import tempfile

import time

import heyoka as hy
from lowthrust_core import compile_cache, dynamics
from lowthrust_core import spec as spec_module
import pytest


def pytest_configure(config):
    # The session's compiled systems go to a folder of its own (the processes it starts
    # inherit it), not to the user's cache; removed at the end of the session.
    config.lowthrust_cache = tempfile.mkdtemp(prefix='lowthrust-test-cache-')
    os.environ[compile_cache.ENVIRONMENT] = config.lowthrust_cache
    # ament_flake8 and ament_pep257 register their own markers; `linter` comes from
    # ament_lint, which the pip-installed wheels do not bring.
    config.addinivalue_line('markers', 'linter: a code style check (ament_lint)')
    config.addinivalue_line('markers', 'slow: a solve of more than a few seconds, or the '
                            'benchmark (left out by make test-fast)')
    config.addinivalue_line('markers', 'ros: integration test over DDS with a colcon-built '
                            'workspace (deselect with -m "not ros")')


def pytest_unconfigure(config):
    shutil.rmtree(config.lowthrust_cache, ignore_errors=True)


@pytest.fixture(scope='session')
def forward_integrator():
    """Heyoka integrator of (x, t) in K under the constant RTN acceleration par[0:3]."""
    x, _ = dynamics.state_variables()
    t = hy.make_vars('t')
    accel = (hy.par[0], hy.par[1], hy.par[2])
    system = (list(zip(x, dynamics.state_rates(x, hy.time, accel)))
              + [(t, dynamics.time_rate(x, hy.time))])
    return hy.taylor_adaptive(system, [1.0] + [0.0] * 6, tol=1e-15, compact_mode=True,
                              pars=[0.0, 0.0, 0.0])


@pytest.fixture(scope='session')
def ros_install(tmp_path_factory):
    """Build the colcon workspace of the ROS tests, once per session (ros_fixtures)."""
    import ros_fixtures  # Imports rclpy: only for the tests that use it.
    return ros_fixtures.build_install(tmp_path_factory)


class Clock:
    """
    time.perf_counter that jumps past the time budget when told (`run_out`).

    Installed in place of time.perf_counter (every clock of the solver: the continuation's
    budget, the integrator's deadline), so that a time budget ends after a chosen progress
    line as deterministically as a cancel does.
    """

    def __init__(self, real):
        self.real = real
        self.offset = 0.0

    def __call__(self):
        return self.real() + self.offset

    def run_out(self):
        """Move the clock past the end of any budget started before (the largest + 1 s)."""
        self.offset += spec_module.SOLVER_LIMITS['time_budget_s'][1] + 1.0


@pytest.fixture
def budget_clock(monkeypatch):
    """Install a Clock as time.perf_counter for the test (real time until `run_out`)."""
    clock = Clock(time.perf_counter)
    monkeypatch.setattr(time, 'perf_counter', clock)
    return clock
